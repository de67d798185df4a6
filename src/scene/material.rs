//! Materials and textures as plain data: where the pixels come from, and how they decode.

use std::{
    borrow::Cow,
    io::Cursor,
    path::{Path, PathBuf},
};

use image::RgbaImage;

use super::files::{read_capped, shown, InputKind, InputLimits};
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

/// The sRGB transfer function: linear light in [0, 1] to its encoded value, as an sRGB
/// target stores it (relief's 16-bit PNG output uses it on the linear frame).
pub fn srgb_encode(v: f32) -> f32 {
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
        let scale = match self {
            Texels::Rgba8(_) => 255.0,
            Texels::Rgba16(_) => 65535.0,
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
        // Level 0 is read from the texels themselves: a float copy of it would take four
        // times the texture's memory. Each smaller level keeps its unrounded floats.
        let source = |x: u32, y: u32| -> [f32; 4] {
            let raw: [f32; 4] = match self {
                Texels::Rgba8(image) => image.get_pixel(x, y).0.map(f32::from),
                Texels::Rgba16(image) => image.get_pixel(x, y).0.map(f32::from),
            };
            std::array::from_fn(|c| to_filter(c, raw[c]))
        };
        let mut level: Option<Vec<[f32; 4]>> = None;
        let (mut w, mut h) = (width, height);
        let mut chain = vec![self.clone()];
        while w > 1 || h > 1 {
            let (next_w, next_h) = ((w / 2).max(1), (h / 2).max(1));
            let at = |x: u32, y: u32| {
                let (x, y) = (x.min(w - 1), y.min(h - 1));
                match &level {
                    Some(level) => level[(y * w + x) as usize],
                    None => source(x, y),
                }
            };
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
            (level, w, h) = (Some(next), next_w, next_h);
        }
        chain
    }

    /// Whether every texel is grey (red = green = blue): a height map, not a normal map.
    pub fn is_grey(&self) -> bool {
        match self {
            Texels::Rgba8(image) => image.pixels().all(|p| p[0] == p[1] && p[1] == p[2]),
            Texels::Rgba16(image) => image.pixels().all(|p| p[0] == p[1] && p[1] == p[2]),
        }
    }

    /// The mean z of the texels read as normals (2·blue − 1): near 1 for a tangent-space map.
    pub fn mean_normal_z(&self) -> f32 {
        let (sum, count) = match self {
            Texels::Rgba8(image) => (
                image.pixels().map(|p| f64::from(p[2]) / 255.0).sum::<f64>(),
                image.pixels().len(),
            ),
            Texels::Rgba16(image) => (
                image
                    .pixels()
                    .map(|p| f64::from(p[2]) / 65535.0)
                    .sum::<f64>(),
                image.pixels().len(),
            ),
        };
        (2.0 * sum / count.max(1) as f64 - 1.0) as f32
    }

    /// A grey height map (red channel, 0 to 1) as a tangent-space normal map: n =
    /// normalize(−m·∂h/∂x, m·∂h/∂y, 1) with central differences in texels (wrapping, as the
    /// sampler repeats), y up the image (+V). Eight bits a channel.
    pub fn height_to_normals(&self, multiplier: f32) -> Texels {
        let (width, height) = self.dimensions();
        let heights: Vec<f32> = match self {
            Texels::Rgba8(image) => image.pixels().map(|p| f32::from(p[0]) / 255.0).collect(),
            Texels::Rgba16(image) => image.pixels().map(|p| f32::from(p[0]) / 65535.0).collect(),
        };
        let at = |x: i64, y: i64| {
            let x = x.rem_euclid(i64::from(width)) as u32;
            let y = y.rem_euclid(i64::from(height)) as u32;
            heights[(y * width + x) as usize]
        };
        Texels::Rgba8(RgbaImage::from_fn(width, height, |x, y| {
            let (x, y) = (i64::from(x), i64::from(y));
            let dx = (at(x + 1, y) - at(x - 1, y)) * 0.5;
            // Rows grow downwards; +V is up the image.
            let dy = (at(x, y - 1) - at(x, y + 1)) * 0.5;
            let n = glam::Vec3::new(-multiplier * dx, -multiplier * dy, 1.0).normalize();
            let encode = |c: f32| ((c * 0.5 + 0.5).clamp(0.0, 1.0) * 255.0).round() as u8;
            image::Rgba([encode(n.x), encode(n.y), encode(n.z), 255])
        }))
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

    /// Decodes the texture to RGBA8 (see [`TextureSource::decode_texels`]).
    ///
    /// # Errors
    /// As [`TextureSource::decode_texels`].
    pub fn decode(&self, max_side: u32, limits: &InputLimits) -> Result<RgbaImage> {
        Ok(match self.decode_texels(max_side, limits)? {
            Texels::Rgba8(image) => image,
            Texels::Rgba16(image) => image::DynamicImage::ImageRgba16(image).to_rgba8(),
        })
    }

    /// Decodes the texture keeping 16 bits a channel where the file (or source) has them.
    /// Before any pixel is decoded, the header's size is checked against `max_side` and the
    /// decoded bytes with their mip chain against `limits.texture_bytes`; a file is read
    /// only if it is a regular file within that cap. A JPEG without its end-of-image marker
    /// (truncated) is refused, as a truncated PNG is.
    ///
    /// # Errors
    /// [`Error::Texture`] naming the file: unreadable, undecodable, truncated or too large.
    pub fn decode_texels(&self, max_side: u32, limits: &InputLimits) -> Result<Texels> {
        let fail = |message: String| Error::Texture {
            path: shown(&self.name()),
            message,
        };
        let texels = match self {
            TextureSource::Pixels { image, .. } => Texels::Rgba8(image.clone()),
            TextureSource::Pixels16 { image, .. } => Texels::Rgba16(image.clone()),
            TextureSource::File(path) => {
                let bytes = read_capped(path, InputKind::Texture, limits).map_err(|e| match e {
                    Error::Io { cause, .. } => fail(cause.to_string()),
                    other => other,
                })?;
                decode_bytes(&bytes, max_side, limits).map_err(fail)?
            }
            TextureSource::Memory { bytes, .. } => {
                decode_bytes(bytes, max_side, limits).map_err(fail)?
            }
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

/// Bytes the decoded texels of a `width`×`height` image take with their mip chain (a chain
/// adds a third).
fn decoded_bytes(width: u32, height: u32, bytes_per_texel: u64) -> u64 {
    (u64::from(width) * u64::from(height) * bytes_per_texel).saturating_mul(4) / 3
}

fn decode_bytes(
    bytes: &[u8],
    max_side: u32,
    limits: &InputLimits,
) -> std::result::Result<Texels, String> {
    use image::ImageDecoder as _;
    let reader = image::ImageReader::new(Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| e.to_string())?;
    let format = reader.format();
    if !matches!(
        format,
        Some(image::ImageFormat::Png) | Some(image::ImageFormat::Jpeg)
    ) {
        return Err("not a PNG or JPEG image".into());
    }
    if format == Some(image::ImageFormat::Jpeg) {
        // zune-jpeg fills a truncated scan with grey and succeeds: look for the end marker.
        let tail = &bytes[bytes.len().saturating_sub(4096)..];
        if !tail.windows(2).any(|w| w == [0xff, 0xd9]) {
            return Err("truncated JPEG (no end-of-image marker)".into());
        }
    }
    // Only the header is read here, so an oversized image is refused before it is decoded.
    let mut decoder = reader.into_decoder().map_err(|e| e.to_string())?;
    let (width, height) = decoder.dimensions();
    if width > max_side || height > max_side {
        return Err(format!(
            "{width}x{height} texture; the device takes at most {max_side}x{max_side}"
        ));
    }
    let color = decoder.color_type();
    let sixteen_bit = color.bytes_per_pixel() / color.channel_count() > 1;
    let needed = decoded_bytes(width, height, if sixteen_bit { 8 } else { 4 });
    if needed > limits.texture_bytes {
        return Err(format!(
            "{width}x{height} texture needs {} MiB decoded with its mips, over the limit of {} MiB (--max-texture-mib raises it)",
            needed.div_ceil(1 << 20),
            limits.texture_bytes >> 20
        ));
    }
    let mut image_limits = image::Limits::default();
    image_limits.max_image_width = Some(max_side);
    image_limits.max_image_height = Some(max_side);
    // Room for the decoded pixels at their own depth plus the decoder's buffers.
    image_limits.max_alloc = Some(u64::from(width) * u64::from(height) * 8 + (64 << 20));
    decoder
        .set_limits(image_limits)
        .map_err(|e| e.to_string())?;
    let decoded = image::DynamicImage::from_decoder(decoder).map_err(|e| e.to_string())?;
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

/// Which texture coordinate set of the mesh a texture reads.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum UvSet {
    /// [`crate::scene::Vertex::uv`] (OBJ's `vt`, glTF's TEXCOORD_0). The default.
    #[default]
    First,
    /// [`crate::scene::Vertex::uv1`] (glTF's TEXCOORD_1).
    Second,
}

/// How a texture coordinate outside [0, 1] wraps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Wrap {
    #[default]
    Repeat,
    MirroredRepeat,
    ClampToEdge,
}

/// Nearest texel or bilinear blend of four.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Filter {
    Nearest,
    #[default]
    Linear,
}

/// How a texture is sampled: glTF's sampler. The default is relief's: repeating, trilinear.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SamplerDesc {
    pub wrap_u: Wrap,
    pub wrap_v: Wrap,
    /// Filter when magnified.
    pub mag: Filter,
    /// Filter within a mip level when minified.
    pub min: Filter,
    /// Between mip levels; `None` reads only the full-size level (glTF's `NEAREST` and
    /// `LINEAR` minification filters).
    pub mipmap: Option<Filter>,
}

impl Default for SamplerDesc {
    fn default() -> Self {
        SamplerDesc {
            wrap_u: Wrap::Repeat,
            wrap_v: Wrap::Repeat,
            mag: Filter::Linear,
            min: Filter::Linear,
            mipmap: Some(Filter::Linear),
        }
    }
}

/// A material: albedo and normal textures (optional) and Blinn-Phong parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct MaterialDesc {
    /// Albedo texture, decoded as sRGB. White when absent.
    pub albedo: Option<TextureSource>,
    /// Tangent-space normal map, decoded as UNORM (never sRGB). Flat when absent.
    pub normal_map: Option<TextureSource>,
    /// Set when the normal map is the MTL's `bump`/`map_Bump`, which by the format is a
    /// height map: a grey image there is turned into a normal map (central differences in
    /// texels, times this `-bm` multiplier). `None`: the map is a normal map.
    pub bump_multiplier: Option<f32>,
    pub normal_y: NormalY,
    pub normal_channels: NormalChannels,
    pub normal_mips: NormalMips,
    /// Linear colour multiplying the albedo (MTL `Kd`).
    pub base_color: [f32; 3],
    /// Linear specular colour (MTL `Ks`).
    pub specular: [f32; 3],
    /// Blinn-Phong exponent (MTL `Ns`).
    pub shininess: f32,
    /// The texture coordinate set each texture reads.
    pub albedo_uv: UvSet,
    pub normal_uv: UvSet,
    /// How each texture is sampled.
    pub albedo_sampler: SamplerDesc,
    pub normal_sampler: SamplerDesc,
    /// Multiplies the map's x and y before the normal is renormalised (glTF's
    /// `normalTexture.scale`); 1 leaves the map as it is.
    pub normal_scale: f32,
    /// Whether back faces are drawn (lit from their own side). `false` culls them, as glTF's
    /// `doubleSided: false` asks; OBJ has no such flag and is drawn double-sided.
    pub double_sided: bool,
}

impl Default for MaterialDesc {
    fn default() -> Self {
        MaterialDesc {
            albedo: None,
            normal_map: None,
            bump_multiplier: None,
            normal_y: NormalY::Up,
            normal_channels: NormalChannels::Rgb,
            normal_mips: NormalMips::Toksvig,
            base_color: [1.0; 3],
            specular: [0.25; 3],
            shininess: 32.0,
            albedo_uv: UvSet::First,
            normal_uv: UvSet::First,
            albedo_sampler: SamplerDesc::default(),
            normal_sampler: SamplerDesc::default(),
            normal_scale: 1.0,
            double_sided: true,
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
    /// What preparing noticed, one line each (a height map converted, a map that does not
    /// look like a normal map), for the caller to show as warnings.
    pub notes: Vec<String>,
}

impl MaterialDesc {
    /// Decodes the textures (albedo to 8-bit sRGB; the normal map keeping 16 bits where it
    /// has them: 8 bits cannot hold 0, 128 is +0.0039) and makes their mip chains.
    ///
    /// # Errors
    /// [`Error::Texture`] naming the file: unreadable, undecodable or too large.
    pub fn prepare(&self) -> Result<PreparedMaterial> {
        self.prepare_with(&InputLimits::default())
    }

    /// [`MaterialDesc::prepare`] with other caps on the textures' sizes.
    ///
    /// # Errors
    /// As [`MaterialDesc::prepare`].
    pub fn prepare_with(&self, limits: &InputLimits) -> Result<PreparedMaterial> {
        let mut notes = Vec::new();
        let albedo = self
            .albedo
            .as_ref()
            .map(|t| t.decode(MAX_TEXTURE_SIDE, limits))
            .transpose()?
            .map(|pixels| Texels::Rgba8(pixels).mip_chain(true));
        let normal_map = match &self.normal_map {
            Some(source) => {
                let texels = source.decode_texels(MAX_TEXTURE_SIDE, limits)?;
                let name = shown(&source.name());
                let texels = match self.bump_multiplier {
                    Some(multiplier) if texels.is_grey() => {
                        notes.push(format!(
                            "{}: a grey bump map, read as a height map and turned into a normal map (-bm {multiplier})",
                            name.display()
                        ));
                        texels.height_to_normals(multiplier)
                    }
                    _ => {
                        let z = texels.mean_normal_z();
                        if z < 0.5 {
                            notes.push(format!(
                                "{}: does not look like a tangent-space normal map (mean z {z:.2}, expected near 1)",
                                name.display()
                            ));
                        }
                        texels
                    }
                };
                Some(match self.normal_mips {
                    NormalMips::Off => vec![texels],
                    NormalMips::Renormalized | NormalMips::Toksvig => texels.mip_chain(false),
                })
            }
            None => None,
        };
        Ok(PreparedMaterial {
            desc: self.clone(),
            albedo,
            normal_map,
            notes,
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

    #[test]
    fn grey_height_ramp_becomes_normals_tilted_downhill() {
        // Height rising to +x by 4/255 a texel, bm 8: slope 0.125, the normal tilts to -x by
        // atan(0.125) = 7.2°, with no y part; a flat height gives (128, 128, 255).
        let ramp = Texels::Rgba8(RgbaImage::from_fn(64, 8, |x, _| {
            let h = (x * 4).min(255) as u8;
            image::Rgba([h, h, h, 255])
        }));
        assert!(ramp.is_grey());
        let normals = ramp.height_to_normals(8.0);
        assert!(!normals.is_grey());
        let Texels::Rgba8(image) = normals else {
            panic!("8-bit normals")
        };
        let n = image.get_pixel(20, 4).0;
        let decode = |c: u8| f32::from(c) / 255.0 * 2.0 - 1.0;
        let tilt = decode(n[0]).atan2(decode(n[2])).to_degrees();
        let expected = (8.0f32 * 4.0 / 255.0).atan().to_degrees();
        assert!((tilt + expected).abs() < 0.6, "tilt {tilt}° from {n:?}");
        assert!(decode(n[1]).abs() < 0.01, "{n:?}");
        let flat = Texels::Rgba8(RgbaImage::from_pixel(4, 4, image::Rgba([90, 90, 90, 255])));
        let Texels::Rgba8(flat) = flat.height_to_normals(1.0) else {
            panic!("8-bit normals")
        };
        assert_eq!(flat.get_pixel(1, 1).0, [128, 128, 255, 255]);
    }
}
