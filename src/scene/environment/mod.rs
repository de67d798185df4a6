//! Image-based light's source: an equirectangular environment of linear radiance, from a
//! Radiance `.hdr` or OpenEXR file, or made in code (a studio, a uniform field), checked as
//! it is made. `prefilter` turns it into what the shader samples.
//!
//! The panorama's convention is the Khronos sample viewer's and glTF-IBL-Sampler's
//! (docs/pbr.md): +Y up, the image's top row looks up, its centre column looks along +X,
//! u = 3/4 along +Z; direction d is at u = 1/2 + atan2(d.z, d.x) / 2π, v = acos(d.y) / π.

mod brdf_table;
mod prefilter;

use std::path::Path;

use glam::Vec3;

#[cfg(feature = "measure")]
pub(crate) use brdf_table::visibility_smith;
pub use brdf_table::{brdf_table, BRDF_TABLE_SIZE};
#[cfg(feature = "measure")]
pub(crate) use prefilter::face_point;
pub(crate) use prefilter::{
    irradiance_from_rows, FlatChain, LevelParams, SAMPLES as PREFILTER_SAMPLES,
};
pub use prefilter::{
    PrefilteredEnvironment, IRRADIANCE_FACE_SIZE, PREFILTER_REVISION, SPECULAR_FACE_SIZE,
    SPECULAR_LEVELS,
};

use super::files::{read_capped, shown, InputKind};
use super::InputLimits;
use crate::error::{Error, Result};

/// The narrowest panorama taken: 8×4 texels.
const MIN_WIDTH: u32 = 8;

/// An equirectangular panorama of linear RGB radiance, twice as wide as it is high, rows top
/// (looking up) to bottom.
#[derive(Clone, Debug, PartialEq)]
pub struct Environment {
    width: u32,
    height: u32,
    texels: Vec<[f32; 3]>,
}

impl Environment {
    /// A panorama from its texels, checked: 2:1, at least 8×4, every texel finite and not
    /// negative.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] naming what is wrong (the first bad texel by row and column).
    pub fn from_texels(width: u32, height: u32, texels: Vec<[f32; 3]>) -> Result<Environment> {
        check_size(width, height).map_err(Error::InvalidInput)?;
        if texels.len() as u64 != u64::from(width) * u64::from(height) {
            return Err(Error::InvalidInput(format!(
                "a {width}x{height} environment needs {} texels; {} given",
                u64::from(width) * u64::from(height),
                texels.len()
            )));
        }
        check_texels(width, &texels).map_err(Error::InvalidInput)?;
        Ok(Environment {
            width,
            height,
            texels,
        })
    }

    /// The same radiance from every direction: what the furnace test lights with.
    pub fn uniform(radiance: Vec3) -> Environment {
        let texel = radiance.max(Vec3::ZERO).to_array();
        // 64×32: the spherical harmonics' quadrature over rows is within 0.03 % of exact.
        Environment {
            width: 64,
            height: 32,
            texels: vec![texel; 64 * 32],
        }
    }

    /// A photographer's studio made in code, for models that bring no environment: a grey
    /// cyclorama darker below the horizon, a large soft key light above and to the left of
    /// +Z (where relief's default camera looks from), a dimmer fill on the right and a rim
    /// light behind. Every light is a smooth bump of a few degrees or more, so a mirror shows
    /// softboxes and a rough surface no fireflies.
    pub fn studio() -> Environment {
        let (width, height) = (512u32, 256u32);
        // (direction, radiance, angular radius in radians)
        let lights = [
            (Vec3::new(-0.55, 0.65, 0.52), Vec3::splat(9.0), 0.30),
            (Vec3::new(0.8, 0.25, 0.55), Vec3::new(2.4, 2.5, 2.7), 0.40),
            (Vec3::new(0.2, 0.45, -0.87), Vec3::new(3.2, 3.1, 3.0), 0.22),
        ]
        .map(|(d, radiance, radius)| (d.normalize(), radiance, radius));
        let mut texels = Vec::with_capacity((width * height) as usize);
        for row in 0..height {
            for column in 0..width {
                let d = panorama_direction(width, height, column, row);
                // The cyclorama: 0.5 overhead, 0.35 at the horizon, 0.12 on the floor.
                let up = d.y;
                let wall = if up >= 0.0 {
                    0.35 + 0.15 * up
                } else {
                    0.12 + 0.23 * (1.0 + up).powi(8)
                };
                let mut radiance = Vec3::splat(wall);
                for (axis, light, radius) in lights {
                    let angle = d.dot(axis).clamp(-1.0, 1.0).acos();
                    let t = (angle / radius).min(1.0);
                    // A smooth cap: full at the centre, 0 at the radius.
                    let falloff = (1.0 - t * t).powi(2);
                    radiance += light * falloff;
                }
                texels.push(radiance.to_array());
            }
        }
        Environment {
            width,
            height,
            texels,
        }
    }

    /// A panorama file's bytes, read as [`Environment::load`] reads them: a regular file of
    /// at most `limits.texture_bytes` (for callers that key a cache by its content).
    ///
    /// # Errors
    /// [`Error::Io`] or [`Error::InvalidInput`] naming the file.
    pub fn read_file(path: &Path, limits: &InputLimits) -> Result<Vec<u8>> {
        read_capped(path, InputKind::Texture, limits)
    }

    /// Reads a Radiance `.hdr` or OpenEXR `.exr` panorama (by its extension), bounded like
    /// textures: the file and its decoded texels by `limits.texture_bytes`.
    ///
    /// # Errors
    /// [`Error::Texture`] naming the file: unreadable, truncated, not 2:1, too large, or
    /// holding NaN, infinite or negative radiance.
    pub fn load(path: &Path, limits: &InputLimits) -> Result<Environment> {
        let bytes = read_capped(path, InputKind::Texture, limits)?;
        Environment::load_bytes(&bytes, path, limits)
    }

    /// As [`Environment::load`], for a file's bytes already read (`path` names it in
    /// messages and gives its format by extension).
    ///
    /// # Errors
    /// As [`Environment::load`].
    pub fn load_bytes(bytes: &[u8], path: &Path, limits: &InputLimits) -> Result<Environment> {
        let fail = |message: String| Error::Texture {
            path: shown(path),
            message: format!("environment: {message}"),
        };
        let format = match path.extension().and_then(|e| e.to_str()) {
            Some(e) if e.eq_ignore_ascii_case("hdr") => image::ImageFormat::Hdr,
            Some(e) if e.eq_ignore_ascii_case("exr") => image::ImageFormat::OpenExr,
            _ => {
                return Err(fail(
                    "not a .hdr (Radiance) or .exr (OpenEXR) file by its name".into(),
                ))
            }
        };
        let (width, height, texels) = decode(bytes, format, limits).map_err(fail)?;
        check_texels(width, &texels).map_err(fail)?;
        Ok(Environment {
            width,
            height,
            texels,
        })
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    /// The texels, rows top to bottom.
    pub fn texels(&self) -> &[[f32; 3]] {
        &self.texels
    }
}

fn check_size(width: u32, height: u32) -> std::result::Result<(), String> {
    if width < MIN_WIDTH || u64::from(width) != 2 * u64::from(height) {
        return Err(format!(
            "an equirectangular environment is twice as wide as high and at least \
             {MIN_WIDTH}x{}; this one is {width}x{height}",
            MIN_WIDTH / 2
        ));
    }
    Ok(())
}

/// The first texel that is not finite or is negative, by row and column.
fn check_texels(width: u32, texels: &[[f32; 3]]) -> std::result::Result<(), String> {
    let bad = texels
        .iter()
        .position(|t| t.iter().any(|c| !c.is_finite() || *c < 0.0));
    match bad {
        None => Ok(()),
        Some(i) => {
            let (row, column) = (i / width as usize, i % width as usize);
            Err(format!(
                "texel at row {row}, column {column} is {:?}: radiance must be finite and not negative",
                texels[i]
            ))
        }
    }
}

/// Decodes a panorama, refusing it by its header before its texels when it is the wrong
/// shape or too large.
fn decode(
    bytes: &[u8],
    format: image::ImageFormat,
    limits: &InputLimits,
) -> std::result::Result<(u32, u32, Vec<[f32; 3]>), String> {
    use image::ImageDecoder as _;
    let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes));
    reader.set_format(format);
    let mut decoder = reader.into_decoder().map_err(|e| e.to_string())?;
    let (width, height) = decoder.dimensions();
    check_size(width, height)?;
    // At the peak: the decoded f32 image, its texels, the prefilter's copy of them and its
    // half-size levels: 40 bytes a texel.
    let texels = u64::from(width).saturating_mul(u64::from(height));
    let needed = texels.saturating_mul(40);
    if needed > limits.texture_bytes {
        return Err(format!(
            "{width}x{height} needs {} MiB to decode and prefilter, over the limit of {} MiB (--max-texture-mib raises it)",
            needed.div_ceil(1 << 20),
            limits.texture_bytes >> 20
        ));
    }
    let mut image_limits = image::Limits::default();
    image_limits.max_alloc = Some(texels.saturating_mul(16).saturating_add(64 << 20));
    decoder
        .set_limits(image_limits)
        .map_err(|e| e.to_string())?;
    let decoded = image::DynamicImage::from_decoder(decoder).map_err(|e| e.to_string())?;
    let rgb = decoded.into_rgb32f();
    let texels = rgb.pixels().map(|p| p.0).collect();
    Ok((width, height, texels))
}

/// The direction the centre of a panorama texel looks along.
pub(crate) fn panorama_direction(width: u32, height: u32, column: u32, row: u32) -> Vec3 {
    let u = (column as f32 + 0.5) / width as f32;
    let v = (row as f32 + 0.5) / height as f32;
    let phi = (u - 0.5) * std::f32::consts::TAU;
    let theta = v * std::f32::consts::PI;
    Vec3::new(
        theta.sin() * phi.cos(),
        theta.cos(),
        theta.sin() * phi.sin(),
    )
}
