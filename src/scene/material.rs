//! Materials and textures as plain data: where the pixels come from, and how they decode.

use std::{
    borrow::Cow,
    io::Cursor,
    path::{Path, PathBuf},
};

use image::RgbaImage;

use crate::error::{Error, Result};

/// Where a texture's encoded bytes (PNG, JPEG) come from.
#[derive(Clone, Debug, PartialEq)]
pub enum TextureSource {
    File(PathBuf),
    /// Bytes in memory, with a name for messages.
    Memory {
        name: String,
        bytes: Cow<'static, [u8]>,
    },
    /// Already decoded pixels (top row first).
    Pixels {
        name: String,
        image: RgbaImage,
    },
    /// Already decoded 16-bit pixels (top row first), for normal maps finer than 8 bits.
    Pixels16 {
        name: String,
        image: Rgba16Image,
    },
}

/// The sRGB transfer function's inverse: an encoded value in [0, 1] to linear light.
pub(crate) fn srgb_decode(v: f32) -> f32 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

fn srgb_encode(v: f32) -> f32 {
    if v <= 0.003_130_8 {
        v * 12.92
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

/// RGBA with 16 bits a channel.
pub type Rgba16Image = image::ImageBuffer<image::Rgba<u16>, Vec<u16>>;

/// Decoded texels at the depth they were stored with.
#[derive(Clone, Debug, PartialEq)]
pub enum Texels {
    Rgba8(RgbaImage),
    Rgba16(Rgba16Image),
}

impl Texels {
    pub fn dimensions(&self) -> (u32, u32) {
        match self {
            Texels::Rgba8(image) => image.dimensions(),
            Texels::Rgba16(image) => image.dimensions(),
        }
    }

    /// This image followed by each half-size level down to 1×1: 2×2 box averages (the edge
    /// texel repeated where a side is odd), computed in linear light when `srgb`, each level
    /// from the unrounded one above. Normals are averaged, not renormalised: the shortened
    /// average is what Toksvig's specular adjustment reads.
    pub fn mip_chain(&self, srgb: bool) -> Vec<Texels> {
        let (width, height) = self.dimensions();
        let (scale, texels): (f32, Vec<[f32; 4]>) = match self {
            Texels::Rgba8(image) => (255.0, image.pixels().map(|p| p.0.map(f32::from)).collect()),
            Texels::Rgba16(image) => (
                65535.0,
                image.pixels().map(|p| p.0.map(f32::from)).collect(),
            ),
        };
        let to_filter = |c: usize, v: f32| {
            let v = v / scale;
            if srgb && c < 3 {
                srgb_decode(v)
            } else {
                v
            }
        };
        let from_filter = |c: usize, v: f32| {
            let v = if srgb && c < 3 { srgb_encode(v) } else { v };
            (v.clamp(0.0, 1.0) * scale).round()
        };
        let mut level: Vec<[f32; 4]> = texels
            .iter()
            .map(|t| std::array::from_fn(|c| to_filter(c, t[c])))
            .collect();
        let (mut w, mut h) = (width, height);
        let mut chain = vec![self.clone()];
        while w > 1 || h > 1 {
            let (next_w, next_h) = ((w / 2).max(1), (h / 2).max(1));
            let at = |x: u32, y: u32| level[(y.min(h - 1) * w + x.min(w - 1)) as usize];
            let next: Vec<[f32; 4]> = (0..next_w * next_h)
                .map(|i| {
                    let (x, y) = (2 * (i % next_w), 2 * (i / next_w));
                    let quad = [at(x, y), at(x + 1, y), at(x, y + 1), at(x + 1, y + 1)];
                    std::array::from_fn(|c| quad.iter().map(|t| t[c]).sum::<f32>() * 0.25)
                })
                .collect();
            let quantised = next
                .iter()
                .map(|t| std::array::from_fn::<f32, 4, _>(|c| from_filter(c, t[c])));
            chain.push(match self {
                Texels::Rgba8(_) => Texels::Rgba8(
                    RgbaImage::from_raw(
                        next_w,
                        next_h,
                        quantised.flatten().map(|v| v as u8).collect(),
                    )
                    .expect("sized above"),
                ),
                Texels::Rgba16(_) => Texels::Rgba16(
                    Rgba16Image::from_raw(
                        next_w,
                        next_h,
                        quantised.flatten().map(|v| v as u16).collect(),
                    )
                    .expect("sized above"),
                ),
            });
            (level, w, h) = (next, next_w, next_h);
        }
        chain
    }

    /// The same texels at 8 bits a channel (rounded), for devices that cannot filter 16.
    pub fn to_rgba8(&self) -> Texels {
        match self {
            Texels::Rgba8(image) => Texels::Rgba8(image.clone()),
            Texels::Rgba16(image) => {
                Texels::Rgba8(image::DynamicImage::ImageRgba16(image.clone()).to_rgba8())
            }
        }
    }

    /// Tightly packed little-endian bytes, as the GPU reads them.
    pub fn bytes(&self) -> Cow<'_, [u8]> {
        match self {
            Texels::Rgba8(image) => Cow::Borrowed(image.as_raw()),
            Texels::Rgba16(image) => Cow::Owned(
                image
                    .as_raw()
                    .iter()
                    .flat_map(|c| c.to_le_bytes())
                    .collect(),
            ),
        }
    }
}

impl TextureSource {
    /// A name for messages: the path, or the given name.
    pub fn name(&self) -> PathBuf {
        match self {
            TextureSource::File(path) => path.clone(),
            TextureSource::Memory { name, .. }
            | TextureSource::Pixels { name, .. }
            | TextureSource::Pixels16 { name, .. } => PathBuf::from(name),
        }
    }

    /// Decodes the texture to RGBA8, refusing images wider or taller than `max_side` before any
    /// pixel is decoded (image's default limits cap only the allocation, not the size).
    ///
    /// # Errors
    /// [`Error::Texture`] naming the file: unreadable, undecodable, or too large.
    pub fn decode(&self, max_side: u32) -> Result<RgbaImage> {
        Ok(match self.decode_texels(max_side)? {
            Texels::Rgba8(image) => image,
            Texels::Rgba16(image) => image::DynamicImage::ImageRgba16(image).to_rgba8(),
        })
    }

    /// Decodes the texture keeping 16 bits a channel where the file (or source) has them.
    ///
    /// # Errors
    /// As [`TextureSource::decode`].
    pub fn decode_texels(&self, max_side: u32) -> Result<Texels> {
        let fail = |message: String| Error::Texture {
            path: self.name(),
            message,
        };
        let texels = match self {
            TextureSource::Pixels { image, .. } => Texels::Rgba8(image.clone()),
            TextureSource::Pixels16 { image, .. } => Texels::Rgba16(image.clone()),
            TextureSource::File(path) => {
                let bytes = std::fs::read(path).map_err(|e| fail(e.to_string()))?;
                decode_bytes(&bytes, max_side).map_err(fail)?
            }
            TextureSource::Memory { bytes, .. } => decode_bytes(bytes, max_side).map_err(fail)?,
        };
        let (width, height) = texels.dimensions();
        if width == 0 || height == 0 || width > max_side || height > max_side {
            return Err(fail(format!(
                "{width}x{height} texture; the device takes at most {max_side}x{max_side}"
            )));
        }
        Ok(texels)
    }
}

fn decode_bytes(bytes: &[u8], max_side: u32) -> std::result::Result<Texels, String> {
    let reader = || {
        image::ImageReader::new(Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| e.to_string())
    };
    let header = reader()?;
    if header.format().is_none() {
        return Err("not a PNG or JPEG image".into());
    }
    // Only the header is read here, so an oversized image is refused before it is decoded.
    let (width, height) = header.into_dimensions().map_err(|e| e.to_string())?;
    if width > max_side || height > max_side {
        return Err(format!(
            "{width}x{height} texture; the device takes at most {max_side}x{max_side}"
        ));
    }
    let mut decoder = reader()?;
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(max_side);
    limits.max_image_height = Some(max_side);
    // Room for RGBA16 pixels of this size plus the decoder's own buffers.
    limits.max_alloc = Some(u64::from(width) * u64::from(height) * 8 + (64 << 20));
    decoder.limits(limits);
    let decoded = decoder.decode().map_err(|e| e.to_string())?;
    let sixteen_bit = decoded.color().bytes_per_pixel() / decoded.color().channel_count() > 1;
    Ok(if sixteen_bit {
        Texels::Rgba16(decoded.to_rgba16())
    } else {
        Texels::Rgba8(decoded.to_rgba8())
    })
}

/// Which way a normal map's green channel points.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum NormalY {
    /// Green is +V (up in the image): OpenGL, Blender, glTF. The default.
    #[default]
    Up,
    /// Green is −V: DirectX, Unreal.
    Down,
}

/// What a normal map's channels hold.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum NormalChannels {
    /// x, y, z in red, green, blue. The default.
    #[default]
    Rgb,
    /// x and y only (BC5/RG-style); z is rebuilt as sqrt(max(0, 1 − x² − y²)).
    Rg,
}

/// How a normal map is filtered at a distance.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum NormalMips {
    /// No mip chain: every sample reads full-resolution texels (aliases under minification).
    Off,
    /// A box-filtered mip chain, the sampled normal renormalised.
    Renormalized,
    /// As `Renormalized`, and the specular lobe widened by the averaged normal's length
    /// (Toksvig 2005), so that minified bumps do not sparkle. The default, measured the
    /// stablest (docs/stability.md, case 10).
    #[default]
    Toksvig,
}

/// A material: albedo and normal textures (optional) and Blinn-Phong parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct MaterialDesc {
    /// Albedo texture, decoded as sRGB. White when absent.
    pub albedo: Option<TextureSource>,
    /// Tangent-space normal map, decoded as UNORM (never sRGB). Flat when absent.
    pub normal_map: Option<TextureSource>,
    pub normal_y: NormalY,
    pub normal_channels: NormalChannels,
    pub normal_mips: NormalMips,
    /// Linear colour multiplying the albedo (MTL `Kd`).
    pub base_color: [f32; 3],
    /// Linear specular colour (MTL `Ks`).
    pub specular: [f32; 3],
    /// Blinn-Phong exponent (MTL `Ns`).
    pub shininess: f32,
}

impl Default for MaterialDesc {
    fn default() -> Self {
        MaterialDesc {
            albedo: None,
            normal_map: None,
            normal_y: NormalY::Up,
            normal_channels: NormalChannels::Rgb,
            normal_mips: NormalMips::Toksvig,
            base_color: [1.0; 3],
            specular: [0.25; 3],
            shininess: 32.0,
        }
    }
}

/// The largest texture side relief decodes: Vulkan devices take at most this (lavapipe's and
/// most GPUs' `maxImageDimension2D`); a device with a smaller limit refuses at upload.
pub const MAX_TEXTURE_SIDE: u32 = 16384;

/// A material with its textures decoded and their mip chains made, on the CPU: what a
/// renderer uploads. Preparing before the device exists makes a bad texture fail first.
#[derive(Clone, Debug, PartialEq)]
pub struct PreparedMaterial {
    /// The constants (the texture sources name the files in messages).
    pub desc: MaterialDesc,
    /// The albedo's levels, full size first; `None`: white.
    pub albedo: Option<Vec<Texels>>,
    /// The normal map's levels (one when `normal_mips` is `Off`); `None`: flat.
    pub normal_map: Option<Vec<Texels>>,
}

impl MaterialDesc {
    /// Decodes the textures (albedo to 8-bit sRGB; the normal map keeping 16 bits where it
    /// has them: 8 bits cannot hold 0, 128 is +0.0039) and makes their mip chains.
    ///
    /// # Errors
    /// [`Error::Texture`] naming the file: unreadable, undecodable or too large.
    pub fn prepare(&self) -> Result<PreparedMaterial> {
        let albedo = self
            .albedo
            .as_ref()
            .map(|t| t.decode(MAX_TEXTURE_SIDE))
            .transpose()?
            .map(|pixels| Texels::Rgba8(pixels).mip_chain(true));
        let normal_map = self
            .normal_map
            .as_ref()
            .map(|t| t.decode_texels(MAX_TEXTURE_SIDE))
            .transpose()?
            .map(|texels| match self.normal_mips {
                NormalMips::Off => vec![texels],
                NormalMips::Renormalized | NormalMips::Toksvig => texels.mip_chain(false),
            });
        Ok(PreparedMaterial {
            desc: self.clone(),
            albedo,
            normal_map,
        })
    }

    /// A material whose textures are files.
    pub fn with_files(albedo: Option<&Path>, normal_map: Option<&Path>) -> Self {
        MaterialDesc {
            albedo: albedo.map(|p| TextureSource::File(p.to_owned())),
            normal_map: normal_map.map(|p| TextureSource::File(p.to_owned())),
            ..MaterialDesc::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mip_chain_sizes_values_and_colour_space() {
        let flat = Texels::Rgba8(RgbaImage::from_pixel(
            5,
            3,
            image::Rgba([128, 128, 255, 255]),
        ));
        let chain = flat.mip_chain(false);
        let sizes: Vec<_> = chain.iter().map(Texels::dimensions).collect();
        assert_eq!(sizes, [(5, 3), (2, 1), (1, 1)]);
        assert!(chain
            .iter()
            .all(|level| level.bytes().chunks(4).all(|t| t == [128, 128, 255, 255])));
        // Black and white texels average to mid-grey in linear light: sRGB 188, not 128.
        let checker = Texels::Rgba8(RgbaImage::from_fn(2, 2, |x, y| {
            let v = if (x + y) % 2 == 0 { 255 } else { 0 };
            image::Rgba([v, v, v, 255])
        }));
        assert_eq!(
            checker.mip_chain(true)[1].bytes()[..4],
            [188, 188, 188, 255]
        );
        assert_eq!(
            checker.mip_chain(false)[1].bytes()[..4],
            [128, 128, 128, 255]
        );
    }
}
