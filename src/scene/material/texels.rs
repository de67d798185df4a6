//! Decoded texels: 8 or 16 bits a channel, their mip chains in linear light or not, height
//! maps turned into normal maps, and the sRGB transfer functions they filter through.

use std::borrow::Cow;

use image::RgbaImage;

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
