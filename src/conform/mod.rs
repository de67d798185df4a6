//! Conformance as the Vulkan CTS judges it: relief's cases rendered on a device and on the
//! CPU [`reference`](crate::reference), compared pixel by pixel with the reference's own
//! certainty, and a verdict per case (`Pass`, `Fail`, `QualityWarning`, `NotSupported`) with
//! the numbers behind it.
//!
//! - **Interior** pixels (the colour is determined up to the texture filtering precision the
//!   spec allows) must lie within the reference's range per channel, ± [`INTERIOR_THRESHOLD`]
//!   (tcuImageCompare's intThresholdCompare, around a range instead of one value).
//! - **Edge** pixels pass when each channel lies within the range of colours the candidate
//!   triangles and the background can give (± the threshold), or else when a reference pixel
//!   within one pixel matches (intThresholdPositionDeviationCompare, deviation 1).
//! - **Background** pixels must be the clear colour.
//! - A CTS-style fuzzy compare and the FLIP mean are second opinions: over their bounds a
//!   passing case is a `QualityWarning`.

use crate::Measure as _;
mod cases;

use glam::DMat4;
use image::{Rgba, RgbaImage};

pub use cases::{cases, shared_diagonal};

use crate::{
    error::Result,
    reference::{self, PixelClass, Reference, ReferenceDraw, Settings},
    scene::{MaterialDesc, Mesh},
    Draw, FrameDesc, Renderer,
};

/// Per-channel tolerance on interior pixels, in 8-bit sRGB steps, on top of the range the
/// reference derives for each pixel from the precision the spec allows texture sampling:
/// λ within ±0.5 (ρ may be approximated between max(|∂u|, |∂v|) and |∂u| + |∂v|), filter
/// weights to `subTexelPrecisionBits` (2⁻⁸ of the blended texels' spread per axis on lavapipe),
/// the blend between mip levels to `mipmapPrecisionBits` (at least 4), and the filtered
/// value returned at the format's precision (one step); that range is carried through the
/// shading by evaluating it at each corner of the normal map's and the albedo's ranges.
/// What is left is
/// - 1 step for the final sRGB encode and its rounding (the spec allows the conversion
///   ±0.6 ULP), and
/// - 1 step for the shading arithmetic: GLSL's `pow`, `normalize`, `inversesqrt` have 2-3 ULP
///   of relative error (about 2⁻²¹), under a step even where the Blinn-Phong exponent
///   amplifies it.
///
/// 2 in all. On lavapipe every case passes at 1 as well (measured); a broken normal map
/// moves interior colours by tens of steps (see the mutant tests).
pub const INTERIOR_THRESHOLD: u8 = 2;
/// Second opinions: a passing case over these is a `QualityWarning`.
pub const FUZZY_LIMIT: f32 = 0.05;
pub const FLIP_LIMIT: f32 = 0.05;

/// The CTS's outcomes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Verdict {
    Pass,
    Fail,
    QualityWarning,
    NotSupported,
}

impl Verdict {
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Pass => "Pass",
            Verdict::Fail => "Fail",
            Verdict::QualityWarning => "QualityWarning",
            Verdict::NotSupported => "NotSupported",
        }
    }
}

/// The numbers behind a verdict.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Comparison {
    pub covered: usize,
    pub interior: usize,
    pub interior_failed: usize,
    /// Largest channel difference on interior pixels.
    pub interior_max_difference: u8,
    pub edge: usize,
    /// Edge pixels outside their candidates' range that a neighbour within one pixel matched.
    pub edge_by_deviation: usize,
    pub edge_failed: usize,
    pub background: usize,
    pub background_failed: usize,
    pub fuzzy: f32,
    pub flip_mean: f32,
}

impl Comparison {
    pub fn failed_pixels(&self) -> usize {
        self.interior_failed + self.edge_failed + self.background_failed
    }

    pub fn verdict(&self) -> Verdict {
        if self.failed_pixels() > 0 {
            Verdict::Fail
        } else if self.fuzzy > FUZZY_LIMIT || self.flip_mean > FLIP_LIMIT {
            Verdict::QualityWarning
        } else {
            Verdict::Pass
        }
    }

    /// Which comparison caught a difference, for reports: the first that failed.
    pub fn caught_by(&self) -> &'static str {
        if self.interior_failed > 0 {
            "interior threshold"
        } else if self.edge_failed > 0 {
            "edge coverage"
        } else if self.background_failed > 0 {
            "background"
        } else if self.fuzzy > FUZZY_LIMIT {
            "fuzzy compare"
        } else if self.flip_mean > FLIP_LIMIT {
            "FLIP"
        } else {
            "none"
        }
    }
}

/// The CTS error-mask colours.
const GREEN: Rgba<u8> = Rgba([0, 255, 0, 255]);
const RED: Rgba<u8> = Rgba([255, 0, 0, 255]);
const YELLOW: Rgba<u8> = Rgba([255, 255, 0, 255]);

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

/// One case's scene: meshes, materials, and the draws that place them in its frame.
pub struct CaseScene {
    pub meshes: Vec<Mesh>,
    pub materials: Vec<MaterialDesc>,
    /// (mesh, material, model matrix, index range)
    pub draws: Vec<(usize, usize, DMat4, Option<std::ops::Range<u32>>)>,
    /// Size, camera, lights, method, samples (its own draws are ignored).
    pub frame: FrameDesc,
}

/// A named case.
pub struct Case {
    pub name: &'static str,
    pub what: &'static str,
    pub build: fn() -> Result<CaseScene>,
}

/// A case's outcome.
pub struct CaseResult {
    pub name: &'static str,
    pub what: &'static str,
    pub verdict: Verdict,
    pub comparison: Comparison,
    /// Why it was not run, for `NotSupported`.
    pub note: String,
    pub result: Option<RgbaImage>,
    pub reference: Option<Reference>,
    pub mask: Option<RgbaImage>,
    pub seconds: f64,
}

impl CaseResult {
    /// A case that could not be run (its upload or render failed): a Fail, with why.
    pub fn failed_to_run(case: &Case, note: String) -> CaseResult {
        CaseResult {
            name: case.name,
            what: case.what,
            verdict: Verdict::Fail,
            comparison: Comparison::default(),
            note,
            result: None,
            reference: None,
            mask: None,
            seconds: 0.0,
        }
    }
}

/// Renders a case on the device and on the reference (with `settings`' faults, if any) and
/// compares them.
///
/// # Errors
/// A failed render, upload or texture decode.
pub fn run_case(
    renderer: &mut Renderer,
    case: &Case,
    faults: reference::Faults,
) -> Result<CaseResult> {
    let start = std::time::Instant::now();
    let scene = (case.build)()?;
    let prepared = scene
        .materials
        .iter()
        .map(MaterialDesc::prepare)
        .collect::<Result<Vec<_>>>()?;
    let not_supported = |note: String| CaseResult {
        name: case.name,
        what: case.what,
        verdict: Verdict::NotSupported,
        comparison: Comparison::default(),
        note,
        result: None,
        reference: None,
        mask: None,
        seconds: start.elapsed().as_secs_f64(),
    };
    if !renderer
        .supported_sample_counts()
        .contains(&scene.frame.samples)
    {
        return Ok(not_supported(format!(
            "{} samples are not supported by {}",
            scene.frame.samples,
            renderer.device_info().name
        )));
    }
    if scene.frame.samples > 1 && !renderer.standard_sample_locations() {
        return Ok(not_supported(format!(
            "{} does not use the standard sample locations the reference samples at",
            renderer.device_info().name
        )));
    }
    let (sub_texel_bits, mipmap_bits) = renderer.texel_precision_bits();
    let settings = Settings {
        sub_pixel_bits: renderer.sub_pixel_precision_bits(),
        // As the device reports them (the spec's minimum is 4 for both).
        precision: reference::Precision {
            sub_texel_bits,
            mipmap_bits,
        },
        faults,
    };
    let draws: Vec<ReferenceDraw<'_>> = scene
        .draws
        .iter()
        .map(|(mesh, material, model, indices)| ReferenceDraw {
            mesh: &scene.meshes[*mesh],
            material: &prepared[*material],
            model: *model,
            indices: indices.clone(),
        })
        .collect();
    let reference = match reference::render(&scene.frame, &draws, &settings) {
        Ok(reference) => reference,
        Err(crate::Error::Unsupported(why)) => return Ok(not_supported(why)),
        Err(e) => return Err(e),
    };
    let meshes: Vec<&Mesh> = scene.meshes.iter().collect();
    let (mesh_handles, material_handles) =
        renderer.upload_scene(&meshes, &prepared.iter().collect::<Vec<_>>())?;
    let frame = FrameDesc {
        draws: scene
            .draws
            .iter()
            .map(|(mesh, material, model, indices)| Draw {
                model: *model,
                indices: indices.clone(),
                ..Draw::new(mesh_handles[*mesh], material_handles[*material])
            })
            .collect(),
        ..scene.frame.clone()
    };
    let rendered = renderer.render(&frame);
    for handle in mesh_handles {
        renderer.destroy_mesh(handle)?;
    }
    for handle in material_handles {
        renderer.destroy_material(handle)?;
    }
    let result = rendered?;
    let (comparison, mask) = compare(&reference, &result)?;
    Ok(CaseResult {
        name: case.name,
        what: case.what,
        verdict: comparison.verdict(),
        comparison,
        note: String::new(),
        result: Some(result),
        reference: Some(reference),
        mask: Some(mask),
        seconds: start.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(width: u32, height: u32, rgb: [u8; 3]) -> RgbaImage {
        RgbaImage::from_pixel(width, height, Rgba([rgb[0], rgb[1], rgb[2], 255]))
    }

    /// A reference of one colour: interior everywhere but an edge column at x = 4 whose
    /// candidates span `edge_low..edge_high`, and a background column at x = 7.
    fn reference() -> Reference {
        let (width, height) = (8, 4);
        let mut color = flat(width, height, [100, 100, 100]);
        let mut low = color.clone();
        let mut high = color.clone();
        let mut class = vec![PixelClass::Interior; (width * height) as usize];
        for y in 0..height {
            class[(y * width + 4) as usize] = PixelClass::Edge;
            low.put_pixel(4, y, Rgba([20, 20, 20, 255]));
            high.put_pixel(4, y, Rgba([100, 100, 100, 255]));
            class[(y * width + 7) as usize] = PixelClass::Background;
            for image in [&mut color, &mut low, &mut high] {
                image.put_pixel(7, y, Rgba([20, 20, 20, 255]));
            }
        }
        Reference {
            color,
            class,
            low,
            high,
            candidates: Default::default(),
        }
    }

    #[test]
    fn interior_pixels_pass_within_the_threshold_and_fail_beyond() {
        let reference = reference();
        let (c, _) = compare(&reference, &reference.color).expect("same size");
        assert_eq!(c.verdict(), Verdict::Pass);
        assert_eq!((c.interior, c.edge, c.background), (24, 4, 4));
        let mut result = reference.color.clone();
        result.put_pixel(1, 1, Rgba([100 + INTERIOR_THRESHOLD, 100, 100, 255]));
        assert_eq!(
            compare(&reference, &result).expect("size").0.verdict(),
            Verdict::Pass
        );
        result.put_pixel(1, 1, Rgba([101 + INTERIOR_THRESHOLD, 100, 100, 255]));
        let (c, mask) = compare(&reference, &result).expect("size");
        assert_eq!(
            (c.verdict(), c.interior_failed, c.caught_by()),
            (Verdict::Fail, 1, "interior threshold")
        );
        assert_eq!(*mask.get_pixel(1, 1), RED);
        assert_eq!(*mask.get_pixel(0, 0), GREEN);
    }

    #[test]
    fn edge_pixels_pass_inside_their_candidates_or_a_neighbours_and_fail_otherwise() {
        let reference = reference();
        let mut result = reference.color.clone();
        // Between the candidates: passes as it is.
        result.put_pixel(4, 0, Rgba([50, 50, 50, 255]));
        // Below every candidate here and next door: fails.
        result.put_pixel(4, 1, Rgba([0, 0, 0, 255]));
        let (c, mask) = compare(&reference, &result).expect("size");
        assert_eq!((c.edge_failed, c.edge_by_deviation), (1, 0));
        assert_eq!(*mask.get_pixel(4, 1), RED);
        // A colour only the background next door can give: passes by the position deviation.
        let mut reference = reference;
        for image in [
            &mut reference.low,
            &mut reference.high,
            &mut reference.color,
        ] {
            image.put_pixel(5, 2, Rgba([200, 200, 200, 255]));
        }
        let mut result = reference.color.clone();
        result.put_pixel(4, 2, Rgba([200, 200, 200, 255]));
        let (c, mask) = compare(&reference, &result).expect("size");
        assert_eq!((c.edge_failed, c.edge_by_deviation), (0, 1));
        assert_eq!(*mask.get_pixel(4, 2), YELLOW);
    }

    #[test]
    fn the_background_must_be_the_clear_colour() {
        let reference = reference();
        let mut result = reference.color.clone();
        result.put_pixel(7, 3, Rgba([60, 20, 20, 255]));
        let (c, _) = compare(&reference, &result).expect("size");
        assert_eq!((c.background_failed, c.caught_by()), (1, "background"));
    }

    #[test]
    fn a_single_sample_edge_pixel_must_be_one_candidate_not_a_mix() {
        // Red or green may win; yellow (red's red and green's green) is in their box but is
        // neither.
        let mut reference = reference();
        let (red, green) = (Rgba([200, 20, 20, 255]), Rgba([20, 200, 20, 255]));
        reference
            .candidates
            .insert(4, vec![(red, red), (green, green)]);
        reference.low.put_pixel(4, 0, Rgba([20, 20, 20, 255]));
        reference.high.put_pixel(4, 0, Rgba([200, 200, 20, 255]));
        let mut result = reference.color.clone();
        result.put_pixel(4, 0, green);
        assert_eq!(compare(&reference, &result).expect("size").0.edge_failed, 0);
        result.put_pixel(4, 0, Rgba([200, 200, 20, 255]));
        assert_eq!(compare(&reference, &result).expect("size").0.edge_failed, 1);
    }

    #[test]
    fn fuzzy_compare_ignores_noise_and_scores_real_differences() {
        let a = flat(32, 32, [120, 120, 120]);
        let mut noisy = a.clone();
        for (i, p) in noisy.pixels_mut().enumerate() {
            p[0] = p[0].wrapping_add((i % 3) as u8);
        }
        assert_eq!(fuzzy_compare(&a, &noisy), 0.0);
        // A shape moved by one pixel matches its neighbour: still small.
        let mut square = a.clone();
        let mut moved = a.clone();
        for y in 8..24 {
            for x in 8..24 {
                square.put_pixel(x, y, Rgba([250, 250, 250, 255]));
                moved.put_pixel(x + 1, y, Rgba([250, 250, 250, 255]));
            }
        }
        assert!(fuzzy_compare(&square, &moved) < 0.01);
        // Half the image changed by half the range: far over the limit.
        let mut half = a.clone();
        for y in 0..16 {
            for x in 0..32 {
                half.put_pixel(x, y, Rgba([250, 120, 120, 255]));
            }
        }
        assert!(
            fuzzy_compare(&a, &half) > FUZZY_LIMIT,
            "{}",
            fuzzy_compare(&a, &half)
        );
    }

    #[test]
    fn there_are_at_least_thirty_cases_with_distinct_names() {
        let cases = cases();
        let mut names: Vec<&str> = cases.iter().map(|c| c.name).collect();
        names.sort_unstable();
        names.dedup();
        assert!(names.len() >= 30 && names.len() == cases.len());
    }
}
