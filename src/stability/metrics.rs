//! What the cases measure on a picture or a normal target.

use glam::Vec3;
use image::RgbaImage;

use crate::{compare, MeasuredFrame};

/// Largest and mean channel difference between the image and its left-right mirror.
pub(super) fn asymmetry(image: &RgbaImage) -> (f64, f64) {
    let (w, h) = image.dimensions();
    let (mut max, mut sum, mut count) = (0u8, 0.0, 0.0);
    for y in 0..h {
        for x in 0..w / 2 {
            let (a, b) = (image.get_pixel(x, y), image.get_pixel(w - 1 - x, y));
            for c in 0..3 {
                let d = a[c].abs_diff(b[c]);
                max = max.max(d);
                sum += f64::from(d);
                count += 1.0;
            }
        }
    }
    (f64::from(max), sum / count)
}

/// Covered pixels whose shading normal is not finite.
pub(super) fn non_finite(measured: &MeasuredFrame) -> f64 {
    measured
        .normals
        .iter()
        .zip(&measured.positions)
        .filter(|(n, p)| p[3] > 0.5 && !(n[0].is_finite() && n[1].is_finite() && n[2].is_finite()))
        .count() as f64
}

/// Mean angle in degrees between two renders' shading normals where both cover the pixel.
pub(super) fn mean_angle(a: &MeasuredFrame, b: &MeasuredFrame) -> f64 {
    let angles: Vec<f32> = a
        .normals
        .iter()
        .zip(&b.normals)
        .zip(a.positions.iter().zip(&b.positions))
        .filter(|(_, (p, q))| p[3] > 0.5 && q[3] > 0.5)
        .map(|((m, n), _)| {
            compare::angle_degrees(Vec3::new(m[0], m[1], m[2]), Vec3::new(n[0], n[1], n[2]))
        })
        .collect();
    let mean = compare::angle_statistics(angles).0;
    f64::from(mean)
}

pub(super) fn mean_abs_difference(a: &RgbaImage, b: &RgbaImage) -> f64 {
    let total: f64 = a
        .as_raw()
        .iter()
        .zip(b.as_raw())
        .map(|(x, y)| f64::from(x.abs_diff(*y)))
        .sum();
    total / a.as_raw().len() as f64
}

pub(super) fn max_difference(a: &RgbaImage, b: &RgbaImage) -> f64 {
    f64::from(compare::max_channel_difference(a, b).unwrap_or(u8::MAX))
}
