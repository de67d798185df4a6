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

mod cases;
mod judge;
mod run;

use glam::DMat4;
use image::RgbaImage;

pub use cases::{cases, shared_diagonal};
pub use judge::{compare, fuzzy_compare};
pub use run::run_case;

use crate::{
    error::Result,
    reference::Reference,
    scene::{MaterialDesc, Mesh},
    FrameDesc,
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
    /// The failed pixels, in scan order, the first [`MAX_LISTED_FAILURES`] of them.
    pub failures: Vec<PixelFailure>,
}

/// How many failed pixels a comparison lists (it counts them all).
pub const MAX_LISTED_FAILURES: usize = 64;

/// One failed pixel: where, its class, what the device gave, the reference's own colour and
/// the range it allowed there (before the threshold).
#[derive(Clone, Debug, PartialEq)]
pub struct PixelFailure {
    pub x: u32,
    pub y: u32,
    pub class: crate::reference::PixelClass,
    pub got: [u8; 3],
    pub want: [u8; 3],
    pub low: [u8; 3],
    pub high: [u8; 3],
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

/// One case's scene: meshes, materials, and the draws that place them in its frame.
pub struct CaseScene {
    pub meshes: Vec<Mesh>,
    pub materials: Vec<MaterialDesc>,
    /// (mesh, material, model matrix, index range)
    pub draws: Vec<(usize, usize, DMat4, Option<std::ops::Range<u32>>)>,
    /// Size, camera, lights, method, samples (its own draws are ignored; its environment's
    /// handle is a placeholder for `environment`'s, with the intensity and rotation to use).
    pub frame: FrameDesc,
    /// The panorama lighting the frame when it has an environment.
    pub environment: Option<crate::Environment>,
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

#[cfg(test)]
mod tests {
    use image::Rgba;

    use super::*;
    use crate::reference::PixelClass;
    use judge::{GREEN, RED, YELLOW};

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
