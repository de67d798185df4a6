//! The pixel-by-pixel judgement: each device pixel against the reference's range for its
//! class, the error mask, and the fuzzy compare and FLIP as second opinions.

use image::{Rgba, RgbaImage};

use super::{Comparison, PixelFailure, INTERIOR_THRESHOLD, MAX_LISTED_FAILURES};
use crate::{
    error::Result,
    reference::{PixelClass, Reference},
};

/// The CTS error-mask colours.
pub(super) const GREEN: Rgba<u8> = Rgba([0, 255, 0, 255]);
pub(super) const RED: Rgba<u8> = Rgba([255, 0, 0, 255]);
pub(super) const YELLOW: Rgba<u8> = Rgba([255, 255, 0, 255]);

fn within(value: u8, low: u8, high: u8, threshold: u8) -> bool {
    value >= low.saturating_sub(threshold) && value <= high.saturating_add(threshold)
}

fn matches(a: Rgba<u8>, low: Rgba<u8>, high: Rgba<u8>, threshold: u8) -> bool {
    (0..3).all(|c| within(a[c], low[c], high[c], threshold))
}

/// Whether `got` is a colour the reference allows at a pixel: one of its candidates
/// (single-sample edge pixels), or within its low..high range, ± `t`.
fn fits(reference: &Reference, (x, y): (u32, u32), got: Rgba<u8>, t: u8) -> bool {
    let index = y * reference.color.width() + x;
    match reference.candidates.get(&index) {
        Some(each) => each.iter().any(|&(l, h)| matches(got, l, h, t)),
        None => matches(
            got,
            *reference.low.get_pixel(x, y),
            *reference.high.get_pixel(x, y),
            t,
        ),
    }
}

/// Compares a device's frame with the reference; returns the numbers and the error mask
/// (green passed, yellow passed by the position-deviation allowance, red failed).
///
/// # Errors
/// When the sizes differ.
pub fn compare(reference: &Reference, result: &RgbaImage) -> Result<(Comparison, RgbaImage)> {
    crate::compare::same_size(&reference.color, result)?;
    let (width, height) = result.dimensions();
    let t = INTERIOR_THRESHOLD;
    let mut c = Comparison::default();
    let mut mask = RgbaImage::from_pixel(width, height, GREEN);
    for y in 0..height {
        for x in 0..width {
            let index = (y * width + x) as usize;
            let got = *result.get_pixel(x, y);
            let want = *reference.color.get_pixel(x, y);
            let ok = match reference.class[index] {
                PixelClass::Interior => {
                    c.covered += 1;
                    c.interior += 1;
                    let difference = (0..3).map(|k| got[k].abs_diff(want[k])).max().unwrap_or(0);
                    c.interior_max_difference = c.interior_max_difference.max(difference);
                    let (low, high) = (
                        *reference.low.get_pixel(x, y),
                        *reference.high.get_pixel(x, y),
                    );
                    let ok = matches(got, low, high, t);
                    c.interior_failed += usize::from(!ok);
                    ok
                }
                PixelClass::Background => {
                    c.background += 1;
                    let ok = matches(got, want, want, 1);
                    c.background_failed += usize::from(!ok);
                    ok
                }
                PixelClass::Edge => {
                    c.covered += 1;
                    c.edge += 1;
                    if fits(reference, (x, y), got, t) {
                        true
                    } else {
                        let neighbour = (-1i64..=1).any(|dy| {
                            (-1i64..=1).any(|dx| {
                                let (nx, ny) = (i64::from(x) + dx, i64::from(y) + dy);
                                let outside = nx < 0
                                    || ny < 0
                                    || nx >= i64::from(width)
                                    || ny >= i64::from(height);
                                !outside
                                    && (dx, dy) != (0, 0)
                                    && fits(reference, (nx as u32, ny as u32), got, t)
                            })
                        });
                        if neighbour {
                            c.edge_by_deviation += 1;
                            mask.put_pixel(x, y, YELLOW);
                            continue;
                        }
                        c.edge_failed += 1;
                        false
                    }
                }
            };
            if !ok {
                mask.put_pixel(x, y, RED);
                if c.failures.len() < MAX_LISTED_FAILURES {
                    let rgb = |p: Rgba<u8>| [p[0], p[1], p[2]];
                    c.failures.push(PixelFailure {
                        x,
                        y,
                        class: reference.class[index],
                        got: rgb(got),
                        want: rgb(want),
                        low: rgb(*reference.low.get_pixel(x, y)),
                        high: rgb(*reference.high.get_pixel(x, y)),
                    });
                }
            }
        }
    }
    c.fuzzy = fuzzy_compare(&reference.color, result);
    c.flip_mean = crate::compare::flip_mean(&reference.color, result)?;
    Ok((c, mask))
}

/// A fuzzy compare after tcuFuzzyImageCompare: both images blurred by the kernel
/// {0.1, 0.8, 0.1} in x and y; each pixel of one matched to the best of the other's 3×3
/// neighbourhood, both ways; channel differences under 4 steps ignored; the error is the
/// mean of (difference / 255)⁴ summed over the channels, scaled by 2⁴ so that a pixel off
/// by half the range scores 1 (the CTS's own scaling; its docs: valid images score under
/// 0.01, thresholds 0.02-0.05).
pub fn fuzzy_compare(a: &RgbaImage, b: &RgbaImage) -> f32 {
    let (width, height) = a.dimensions();
    let blur = |image: &RgbaImage| -> Vec<[f32; 3]> {
        let at = |x: i64, y: i64| {
            let x = x.clamp(0, i64::from(width) - 1) as u32;
            let y = y.clamp(0, i64::from(height) - 1) as u32;
            let p = image.get_pixel(x, y);
            [f32::from(p[0]), f32::from(p[1]), f32::from(p[2])]
        };
        let kernel = [(-1, 0.1f32), (0, 0.8), (1, 0.1)];
        let mut horizontal = vec![[0.0f32; 3]; (width * height) as usize];
        for y in 0..i64::from(height) {
            for x in 0..i64::from(width) {
                let mut sum = [0.0; 3];
                for (d, w) in kernel {
                    let p = at(x + d, y);
                    (0..3).for_each(|c| sum[c] += p[c] * w);
                }
                horizontal[(y * i64::from(width) + x) as usize] = sum;
            }
        }
        let h_at = |x: i64, y: i64| {
            let y = y.clamp(0, i64::from(height) - 1);
            horizontal[(y * i64::from(width) + x) as usize]
        };
        (0..i64::from(height))
            .flat_map(|y| (0..i64::from(width)).map(move |x| (x, y)))
            .map(|(x, y)| {
                let mut sum = [0.0; 3];
                for (d, w) in kernel {
                    let p = h_at(x, y + d);
                    (0..3).for_each(|c| sum[c] += p[c] * w);
                }
                sum
            })
            .collect()
    };
    let (ba, bb) = (blur(a), blur(b));
    let one_way = |from: &[[f32; 3]], to: &[[f32; 3]]| -> f64 {
        let mut total = 0.0f64;
        for y in 0..height as i64 {
            for x in 0..width as i64 {
                let p = from[(y * i64::from(width) + x) as usize];
                let mut best = f64::INFINITY;
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        let (nx, ny) = (x + dx, y + dy);
                        if nx < 0 || ny < 0 || nx >= i64::from(width) || ny >= i64::from(height) {
                            continue;
                        }
                        let q = to[(ny * i64::from(width) + nx) as usize];
                        let error: f64 = (0..3)
                            .map(|c| {
                                let d = (p[c] - q[c]).abs();
                                if d < 4.0 {
                                    0.0
                                } else {
                                    (f64::from(d) / 255.0 * 2.0).powi(4)
                                }
                            })
                            .sum();
                        best = best.min(error);
                    }
                }
                total += best;
            }
        }
        total / f64::from(width * height)
    };
    one_way(&ba, &bb).max(one_way(&bb, &ba)) as f32
}
