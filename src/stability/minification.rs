//! Case 10: a high-frequency normal map minified on a receding plane under slow camera
//! motion; flicker and specular aliasing against a supersampled reference, for no mips,
//! renormalised mips and Toksvig.

use glam::Vec3;
use image::{Rgba, RgbaImage};

use super::{
    metrics::mean_abs_difference,
    scenes::{in_units_of, material},
    Bound, CaseReport, DEFAULT_METHOD, SIZE,
};
use crate::{
    error::Result,
    scene::{procedural, Camera, Light, MaterialDesc, Mesh, NormalMips, Triangles},
    Draw, FrameDesc, Method, Renderer,
};

pub(super) const MOTION_FRAMES: usize = 60;
pub(super) const SUPERSAMPLE: u32 = 4;

/// A plane receding to the horizon, tiled 24 times with fine bumps; the camera drifts slowly.
pub(crate) fn receding_frame(t: usize, size: u32) -> FrameDesc {
    let drift = t as f32 * 0.004;
    FrameDesc {
        tone: Default::default(),
        environment: None,
        width: size,
        height: size,
        background: [0, 0, 0, 255],
        camera: Camera {
            eye: Vec3::new(drift, 0.35, 2.0),
            target: Vec3::new(drift, 0.0, -6.0),
            up: Vec3::Y,
            fov_y_degrees: 50.0,
            near: 0.1,
            far: 40.0,
        },
        // Low light behind the plane, towards the camera: bright, sparkling specular.
        lights: vec![Light::directional(Vec3::new(0.0, 0.35, -1.0), Vec3::ONE)],
        ambient: Vec3::splat(0.04),
        method: DEFAULT_METHOD,
        samples: 1,
        draws: Vec::new(),
    }
}

pub(crate) fn receding_plane() -> Mesh {
    let tiles = 24.0;
    let positions = [
        [-6.0, 0.0, 2.0],
        [6.0, 0.0, 2.0],
        [6.0, 0.0, -30.0],
        [-6.0, 0.0, -30.0],
    ];
    let uvs = [
        [0.0, 0.0],
        [tiles * 12.0 / 32.0, 0.0],
        [tiles * 12.0 / 32.0, tiles],
        [0.0, tiles],
    ];
    let order = [0, 1, 2, 0, 2, 3];
    Mesh::from_triangles(&Triangles {
        positions: order.iter().map(|&i| positions[i]).collect(),
        normals: Some(vec![[0.0, 1.0, 0.0]; 6]),
        uvs: order.iter().map(|&i| uvs[i]).collect(),
    })
}

pub(crate) fn fine_bumps() -> RgbaImage {
    procedural::normal_map_from_height(128, 0.02, |u, v| {
        let (su, sv) = (
            (u * 8.0 * std::f32::consts::TAU).sin(),
            (v * 8.0 * std::f32::consts::TAU).sin(),
        );
        (su * sv) * 0.5
    })
}

pub(super) fn box_downsample(image: &RgbaImage, factor: u32) -> RgbaImage {
    RgbaImage::from_fn(image.width() / factor, image.height() / factor, |x, y| {
        let mut sum = [0u32; 4];
        for dy in 0..factor {
            for dx in 0..factor {
                let p = image.get_pixel(x * factor + dx, y * factor + dy);
                for c in 0..4 {
                    sum[c] += u32::from(p[c]);
                }
            }
        }
        let n = factor * factor;
        Rgba(sum.map(|s| ((s + n / 2) / n) as u8))
    })
}

/// Renders the 60-frame drift; returns the frames.
pub(super) fn motion(
    renderer: &mut Renderer,
    material: &MaterialDesc,
    method: Method,
    size: u32,
) -> Result<Vec<RgbaImage>> {
    let pbr = material.pbr.is_some();
    let mesh = renderer.upload_mesh(&receding_plane())?;
    let material = renderer.upload_material(material)?;
    let frames = (0..MOTION_FRAMES)
        .map(|t| {
            let frame = FrameDesc {
                method,
                draws: vec![Draw::new(mesh, material)],
                ..receding_frame(t, size)
            };
            renderer.render(&in_units_of(&frame, pbr))
        })
        .collect::<Result<Vec<_>>>();
    renderer.destroy_mesh(mesh)?;
    renderer.destroy_material(material)?;
    frames
}

/// Mean absolute change from one frame to the next, per channel value.
pub(super) fn flicker(frames: &[RgbaImage]) -> f64 {
    let changes: Vec<f64> = frames
        .windows(2)
        .map(|w| mean_abs_difference(&w[0], &w[1]))
        .collect();
    changes.iter().sum::<f64>() / changes.len().max(1) as f64
}

pub(super) fn minification(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    let map = fine_bumps();
    let brdf = report.brdf;
    let with_mips = |normal_mips| {
        brdf.shade(MaterialDesc {
            normal_mips,
            specular: [0.6; 3],
            shininess: 64.0,
            ..material(Some(map.clone()))
        })
    };
    // The reference: 4×4 supersampled, full-resolution texels, then box-filtered.
    let reference: Vec<RgbaImage> = motion(
        renderer,
        &with_mips(NormalMips::Off),
        DEFAULT_METHOD,
        SIZE * SUPERSAMPLE,
    )?
    .iter()
    .map(|f| box_downsample(f, SUPERSAMPLE))
    .collect();
    let reference_flicker = flicker(&reference);
    let mut variants: Vec<(String, Method, NormalMips)> = vec![
        (
            format!("{DEFAULT_METHOD}+mips-off"),
            DEFAULT_METHOD,
            NormalMips::Off,
        ),
        (
            format!("{DEFAULT_METHOD}+mips-renormalized"),
            DEFAULT_METHOD,
            NormalMips::Renormalized,
        ),
    ];
    variants.extend(
        report
            .methods()
            .into_iter()
            .map(|m| (m.name().to_owned(), m, NormalMips::default())),
    );
    for (name, method, mips) in variants {
        let frames = motion(renderer, &with_mips(mips), method, SIZE)?;
        let excess = flicker(&frames) - reference_flicker;
        let error = frames
            .iter()
            .zip(&reference)
            .map(|(f, r)| mean_abs_difference(f, r))
            .sum::<f64>()
            / frames.len() as f64;
        // Bounds, set from a full run (docs/stability.md): flicker at most 0.25 levels a channel
        // above the supersampled reference's (mips off: +0.67), and a mean error against it of
        // at most 6 levels (Toksvig 5.39, renormalised mips 6.06, no mips 6.05, no map 12-15).
        report.push(name.clone(), "flicker_excess", excess, Bound::AtMost(0.25));
        report.push(
            name.clone(),
            "mean_error_vs_supersampled",
            error,
            Bound::AtMost(6.0),
        );
        report
            .images
            .push((name, frames[MOTION_FRAMES / 2].clone()));
    }
    report.images.insert(
        0,
        ("supersampled".into(), reference[MOTION_FRAMES / 2].clone()),
    );
    Ok(())
}
