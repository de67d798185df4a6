//! Image comparison for tests, goldens and studies: exact bytes, per-channel difference, and
//! FLIP (NVIDIA's perceptual difference, through the pure-Rust `flip-rs` port).
//!
//! Verdicts follow VK-GL-CTS: `Pass` for identical bytes, `QualityWarning` when the images
//! differ but within tolerance, `Fail` otherwise.

use std::path::Path;

use image::{Rgba, RgbaImage};

use crate::error::{Error, Result};

/// How two images of the same size differ.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Difference {
    /// Largest absolute difference of any channel of any pixel (0-255).
    pub max_channel: u8,
    /// Pixels whose RGBA bytes differ at all.
    pub differing_pixels: usize,
    /// Mean FLIP error over the image (0 = identical, 1 = as different as can be).
    pub flip_mean: f32,
}

/// CTS-style outcome of a comparison.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    Pass,
    QualityWarning,
    Fail,
}

/// Largest per-channel difference between two images of equal size.
///
/// # Errors
/// [`Error::InvalidInput`] when the sizes differ.
pub fn max_channel_difference(a: &RgbaImage, b: &RgbaImage) -> Result<u8> {
    same_size(a, b)?;
    Ok(a.as_raw()
        .iter()
        .zip(b.as_raw())
        .map(|(x, y)| x.abs_diff(*y))
        .max()
        .unwrap_or(0))
}

/// An error unless the two images have the same size.
///
/// # Errors
/// [`Error::InvalidInput`] naming both sizes.
pub fn same_size(a: &RgbaImage, b: &RgbaImage) -> Result<()> {
    if a.dimensions() != b.dimensions() {
        return Err(Error::InvalidInput(format!(
            "images differ in size: {:?} and {:?}",
            a.dimensions(),
            b.dimensions()
        )));
    }
    Ok(())
}

/// Mean FLIP error of `test` against `reference` (RGB, sRGB-encoded; alpha ignored), at the
/// default viewing distance (0.7 m from a 0.7 m wide 3840-pixel monitor, 67 pixels a degree).
///
/// # Errors
/// Images of different sizes.
pub fn flip_mean(reference: &RgbaImage, test: &RgbaImage) -> Result<f32> {
    same_size(reference, test)?;
    let rgb = |image: &RgbaImage| {
        let pixels = image.pixels().flat_map(|p| [p[0], p[1], p[2]]).collect();
        flip_rs::RgbImage::new(image.width() as usize, image.height() as usize, pixels)
    };
    let flip_error = |e: flip_rs::FlipError| Error::Internal(format!("FLIP: {e}"));
    let map = flip_rs::ldr_flip(
        &rgb(reference).map_err(flip_error)?,
        &rgb(test).map_err(flip_error)?,
        flip_rs::DEFAULT_PPD,
    )
    .map_err(flip_error)?;
    Ok(map.statistics().mean)
}

/// Mean of (R + G + B) / 3 over a rectangle of pixels (0-255).
pub fn mean_brightness(image: &RgbaImage, x: std::ops::Range<u32>, y: std::ops::Range<u32>) -> f64 {
    let (mut sum, mut count) = (0.0, 0.0);
    for py in y {
        for px in x.clone() {
            let p = image.get_pixel(px, py);
            sum += (f64::from(p[0]) + f64::from(p[1]) + f64::from(p[2])) / 3.0;
            count += 1.0;
        }
    }
    sum / f64::max(count, 1.0)
}

/// Peak signal-to-noise ratio of `test` against `reference` over RGB, in dB; infinite when
/// the images are identical.
///
/// # Errors
/// Images of different sizes.
pub fn psnr(reference: &RgbaImage, test: &RgbaImage) -> Result<f64> {
    same_size(reference, test)?;
    let (mut sum, mut count) = (0.0f64, 0usize);
    for (a, b) in reference.pixels().zip(test.pixels()) {
        for c in 0..3 {
            let d = f64::from(a[c]) - f64::from(b[c]);
            sum += d * d;
            count += 1;
        }
    }
    let mse = sum / count.max(1) as f64;
    Ok(if mse == 0.0 {
        f64::INFINITY
    } else {
        10.0 * (255.0f64 * 255.0 / mse).log10()
    })
}

/// Mean, 95th percentile and maximum of a set of angles in degrees (zeros when empty).
pub fn angle_statistics(mut degrees: Vec<f32>) -> (f32, f32, f32) {
    if degrees.is_empty() {
        return (0.0, 0.0, 0.0);
    }
    degrees.sort_by(f32::total_cmp);
    let mean = degrees.iter().map(|d| f64::from(*d)).sum::<f64>() / degrees.len() as f64;
    let p95 = degrees[((degrees.len() - 1) as f64 * 0.95).round() as usize];
    (mean as f32, p95, degrees[degrees.len() - 1])
}

/// The angle between two directions in degrees (they need not be unit length).
pub fn angle_degrees(a: glam::Vec3, b: glam::Vec3) -> f32 {
    let cos = a
        .normalize_or_zero()
        .dot(b.normalize_or_zero())
        .clamp(-1.0, 1.0);
    // acos loses precision near 0°, where the errors of interest live: use atan2 instead.
    let sin = a.normalize_or_zero().cross(b.normalize_or_zero()).length();
    sin.atan2(cos).to_degrees()
}

/// Measures every [`Difference`] figure.
///
/// # Errors
/// Images of different sizes.
pub fn difference(reference: &RgbaImage, test: &RgbaImage) -> Result<Difference> {
    let max_channel = max_channel_difference(reference, test)?;
    let differing_pixels = reference
        .pixels()
        .zip(test.pixels())
        .filter(|(a, b)| a != b)
        .count();
    let flip_mean = if differing_pixels == 0 {
        0.0
    } else {
        flip_mean(reference, test)?
    };
    Ok(Difference {
        max_channel,
        differing_pixels,
        flip_mean,
    })
}

/// Compares a frame with a golden: exact bytes required when `exact` (the golden was recorded
/// on this driver), otherwise a FLIP mean of at most `flip_tolerance`.
///
/// # Errors
/// Images of different sizes.
pub fn against_golden(
    actual: &RgbaImage,
    golden: &RgbaImage,
    exact: bool,
    flip_tolerance: f32,
) -> Result<(Verdict, Difference)> {
    let difference = difference(golden, actual)?;
    let verdict = if difference.differing_pixels == 0 {
        Verdict::Pass
    } else if !exact && difference.flip_mean <= flip_tolerance {
        Verdict::QualityWarning
    } else {
        Verdict::Fail
    };
    Ok((verdict, difference))
}

/// Writes `actual`, `expected` and an amplified difference side by side as `<stem>-*.png` in
/// `dir`, for a failed comparison to be looked at.
///
/// # Errors
/// The files cannot be written.
pub fn write_failure_images(
    dir: &Path,
    stem: &str,
    actual: &RgbaImage,
    expected: &RgbaImage,
) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|source| Error::Output {
        path: dir.to_owned(),
        message: source.to_string(),
    })?;
    let diff = RgbaImage::from_fn(actual.width(), actual.height(), |x, y| {
        let (a, e) = (actual.get_pixel(x, y), expected.get_pixel_checked(x, y));
        let e = e.copied().unwrap_or(Rgba([0, 0, 0, 255]));
        let d = |c: usize| a[c].abs_diff(e[c]).saturating_mul(8);
        Rgba([d(0), d(1), d(2), 255])
    });
    for (suffix, image) in [("actual", actual), ("expected", expected), ("diff", &diff)] {
        let path = dir.join(format!("{stem}-{suffix}.png"));
        image.save(&path).map_err(|e| Error::Output {
            path: path.clone(),
            message: e.to_string(),
        })?;
    }
    Ok(())
}

/// What decides the low bits of a CPU driver's frame besides the driver itself: lavapipe
/// (and SwiftShader) compile shaders for the host processor, so the same driver string gives
/// frames that differ by a step in a few thousand pixels between processors (measured: the
/// default scene's golden, recorded on another machine, differs in 3,593 pixels by one step
/// on an AMD EPYC family 25 model 17, with AVX-512 or with `GALLIUM_OVERRIDE_CPU_CAPS=avx`).
/// LLVM tunes for the host CPU model and uses its instruction-set extensions, and
/// approximate instructions such as `rsqrtps` differ between vendors, so the fingerprint is
/// the vendor, family and model with the extensions, plus a `GALLIUM_OVERRIDE_CPU_CAPS`
/// that narrows them. An exact comparison holds only between frames of one fingerprint (and
/// one driver string); "unknown" (no `/proc/cpuinfo`) matches nothing.
pub fn cpu_fingerprint() -> String {
    let Ok(info) = std::fs::read_to_string("/proc/cpuinfo") else {
        return "unknown".into();
    };
    let field = |name: &str| {
        info.lines()
            .find(|line| line.split(':').next().is_some_and(|key| key.trim() == name))
            .and_then(|line| line.split_once(':'))
            .map(|(_, value)| value.trim().to_owned())
            .unwrap_or_else(|| "?".into())
    };
    // The extensions LLVM's x86 back end selects instructions from (Mesa passes them on).
    const EXTENSIONS: [&str; 14] = [
        "sse4_1",
        "sse4_2",
        "avx",
        "avx2",
        "fma",
        "f16c",
        "avx512f",
        "avx512dq",
        "avx512bw",
        "avx512vl",
        "avx512cd",
        "avx512vbmi",
        "avx512ifma",
        "avx512_vnni",
    ];
    let flags = field("flags");
    let present: Vec<&str> = EXTENSIONS
        .into_iter()
        .filter(|extension| flags.split_whitespace().any(|flag| flag == *extension))
        .collect();
    let mut fingerprint = format!(
        "{} family {} model {} | {}",
        field("vendor_id"),
        field("cpu family"),
        field("model"),
        present.join(" ")
    );
    if let Ok(caps) = std::env::var("GALLIUM_OVERRIDE_CPU_CAPS") {
        fingerprint.push_str(&format!(" | GALLIUM_OVERRIDE_CPU_CAPS={caps}"));
    }
    fingerprint
}
