//! Texture sampling as the Vulkan spec defines it ("Texel Filtering", "Level-of-Detail
//! Operation"): LOD from the coordinate's screen-space derivatives, magnification at λ ≤ 0,
//! bilinear within a level, linear (or nearest) between levels, the sampler's wrap modes,
//! sRGB decode of each texel before filtering. In f32; the spec's own freedom (8-bit weight
//! precision, LOD approximations) is the comparison's tolerance, not modelled here.

use glam::{Vec2, Vec4};

use crate::scene::{srgb_decode, Filter, SamplerDesc, Texels, Wrap};

/// A texture as the device holds it: its levels, whether it is sampled through an sRGB view.
pub(crate) struct Texture<'a> {
    pub levels: std::borrow::Cow<'a, [Texels]>,
    pub srgb: bool,
    pub sampler: SamplerDesc,
}

impl Texture<'_> {
    /// A 1×1 texture of one colour (the renderer's stand-ins for missing textures).
    pub fn solid(rgba: [u8; 4], srgb: bool) -> Texture<'static> {
        Texture {
            levels: std::borrow::Cow::Owned(vec![Texels::Rgba8(image::RgbaImage::from_pixel(
                1,
                1,
                image::Rgba(rgba),
            ))]),
            srgb,
            sampler: SamplerDesc::default(),
        }
    }

    fn texel(&self, level: usize, x: i64, y: i64) -> Vec4 {
        let texels = &self.levels[level];
        let (w, h) = texels.dimensions();
        let x = wrap(x, i64::from(w), self.sampler.wrap_u) as u32;
        let y = wrap(y, i64::from(h), self.sampler.wrap_v) as u32;
        let raw: [f32; 4] = match texels {
            Texels::Rgba8(image) => image.get_pixel(x, y).0.map(|c| f32::from(c) / 255.0),
            Texels::Rgba16(image) => image.get_pixel(x, y).0.map(|c| f32::from(c) / 65535.0),
        };
        let decode = |c: f32| if self.srgb { srgb_decode(c) } else { c };
        Vec4::new(decode(raw[0]), decode(raw[1]), decode(raw[2]), raw[3])
    }

    /// The filtered value in one level, and how far a device keeping its filter weights to
    /// `weight_bits` may be from it (the spread of the texels blended times 2^-bits, per axis).
    fn filtered(&self, level: usize, uv: Vec2, filter: Filter, weight_bits: u32) -> (Vec4, Vec4) {
        let (w, h) = self.levels[level].dimensions();
        // Far outside [0, 1] the wrap gives the same texels; kept in range for the integers.
        let (u, v) = (
            uv.x.clamp(-1e6, 1e6) * w as f32,
            uv.y.clamp(-1e6, 1e6) * h as f32,
        );
        match filter {
            Filter::Nearest => (
                self.texel(level, u.floor() as i64, v.floor() as i64),
                Vec4::ZERO,
            ),
            Filter::Linear => {
                let (u, v) = (u - 0.5, v - 0.5);
                let (i, j) = (u.floor(), v.floor());
                let (a, b) = (u - i, v - j);
                let (i, j) = (i as i64, j as i64);
                let quad = [
                    self.texel(level, i, j),
                    self.texel(level, i + 1, j),
                    self.texel(level, i, j + 1),
                    self.texel(level, i + 1, j + 1),
                ];
                let top = quad[0] * (1.0 - a) + quad[1] * a;
                let bottom = quad[2] * (1.0 - a) + quad[3] * a;
                let spread = quad.iter().copied().fold(Vec4::NEG_INFINITY, Vec4::max)
                    - quad.iter().copied().fold(Vec4::INFINITY, Vec4::min);
                let weight_error = 2.0 * (-(weight_bits as f32)).exp2();
                // A filtered result may come back at the format's own precision (llvmpipe's
                // 8-bit path does): one step of it either way.
                let step = match &self.levels[level] {
                    Texels::Rgba8(_) => 1.0 / 255.0,
                    Texels::Rgba16(_) => 1.0 / 65535.0,
                };
                let format_error = if weight_bits >= 64 { 0.0 } else { step };
                (
                    top * (1.0 - b) + bottom * b,
                    spread * weight_error + Vec4::splat(format_error),
                )
            }
        }
    }

    /// The value at level of detail λ, and its allowed error from the filter weights and the
    /// mip blend kept to `mipmap_bits`.
    fn at_lod(&self, uv: Vec2, lambda: f32, precision: Precision) -> (Vec4, Vec4) {
        let top = (self.levels.len() - 1) as f32;
        if lambda.is_nan() || lambda <= 0.0 {
            return self.filtered(0, uv, self.sampler.mag, precision.sub_texel_bits);
        }
        let bits = precision.sub_texel_bits;
        match self.sampler.mipmap {
            // The renderer's maxLod 0.25 with nearest mip selection: level 0 only.
            None => self.filtered(0, uv, self.sampler.min, bits),
            Some(Filter::Nearest) => {
                let level = (lambda + 0.5).ceil() - 1.0;
                self.filtered(level.clamp(0.0, top) as usize, uv, self.sampler.min, bits)
            }
            Some(Filter::Linear) => {
                let d = lambda.min(top);
                let low = d.floor();
                let high = (low + 1.0).min(top);
                let t = d - low;
                let (a, a_error) = self.filtered(low as usize, uv, self.sampler.min, bits);
                if high == low {
                    return (a, a_error);
                }
                let (b, b_error) = self.filtered(high as usize, uv, self.sampler.min, bits);
                let blend_error = (b - a).abs() * (-(precision.mipmap_bits as f32)).exp2();
                (a * (1.0 - t) + b * t, a_error.max(b_error) + blend_error)
            }
        }
    }

    /// The level of detail of a sample at `uv` whose screen derivatives are `dx`, `dy`.
    fn lambda(&self, dx: Vec2, dy: Vec2) -> f32 {
        let (w, h) = self.levels[0].dimensions();
        let size = Vec2::new(w as f32, h as f32);
        (dx * size).length().max((dy * size).length()).log2()
    }

    /// Samples at `uv` (screen derivatives `dx`, `dy`) with `lod_bias` added to λ (0 but in
    /// an injected fault).
    pub fn sample(&self, uv: Vec2, dx: Vec2, dy: Vec2, lod_bias: f32) -> Vec4 {
        self.at_lod(uv, self.lambda(dx, dy) + lod_bias, Precision::EXACT)
            .0
    }

    /// The lowest and highest value (per channel) a conforming device may return: λ within
    /// ±0.5 (the spec lets ρ be approximated between max(|∂u|, |∂v|) and |∂u| + |∂v|, a factor
    /// of √2 either way), filter weights and the mip blend to the device's precision.
    pub fn sample_range(
        &self,
        uv: Vec2,
        dx: Vec2,
        dy: Vec2,
        lod_bias: f32,
        precision: Precision,
    ) -> (Vec4, Vec4) {
        let lambda = self.lambda(dx, dy) + lod_bias;
        let mut lods = vec![lambda - 0.5, lambda, lambda + 0.5];
        // The value is piecewise linear in λ between whole levels (and at the magnification
        // switch, 0): its extremes are at the ends or at those breakpoints.
        let mut whole = (lambda - 0.5).ceil();
        while whole < lambda + 0.5 {
            lods.push(whole);
            whole += 1.0;
        }
        let (mut low, mut high) = (Vec4::INFINITY, Vec4::NEG_INFINITY);
        for lod in lods {
            let (value, error) = self.at_lod(uv, lod, precision);
            low = low.min(value - error);
            high = high.max(value + error);
        }
        (low, high)
    }
}

/// The device's filtering precision (its `subTexelPrecisionBits` and `mipmapPrecisionBits`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Precision {
    pub sub_texel_bits: u32,
    pub mipmap_bits: u32,
}

impl Precision {
    /// No error: the nominal value.
    const EXACT: Precision = Precision {
        sub_texel_bits: 64,
        mipmap_bits: 64,
    };
}

fn wrap(i: i64, size: i64, mode: Wrap) -> i64 {
    match mode {
        Wrap::Repeat => i.rem_euclid(size),
        Wrap::ClampToEdge => i.clamp(0, size - 1),
        Wrap::MirroredRepeat => {
            let period = i.rem_euclid(2 * size);
            if period < size {
                period
            } else {
                2 * size - 1 - period
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn checker() -> Texture<'static> {
        let image = image::RgbaImage::from_fn(4, 4, |x, y| {
            let v = if (x + y) % 2 == 0 { 255 } else { 0 };
            image::Rgba([v, v, v, 255])
        });
        let levels = Texels::Rgba8(image).mip_chain(false);
        Texture {
            levels: std::borrow::Cow::Owned(levels),
            srgb: false,
            sampler: SamplerDesc::default(),
        }
    }

    #[test]
    fn magnified_texels_blend_and_minified_ones_average() {
        let texture = checker();
        let tiny = Vec2::splat(1e-4);
        // At a texel centre: that texel.
        let centre = texture.sample(Vec2::new(0.125, 0.125), tiny, tiny, 0.0);
        assert!((centre.x - 1.0).abs() < 1e-6);
        // Between two texels: half of each.
        let between = texture.sample(Vec2::new(0.25, 0.125), tiny, tiny, 0.0);
        assert!((between.x - 0.5).abs() < 1e-6);
        // One screen pixel per texture: the 1×1 level, the average.
        let minified = texture.sample(
            Vec2::splat(0.3),
            Vec2::new(1.0, 0.0),
            Vec2::new(0.0, 1.0),
            0.0,
        );
        // The 1×1 level holds 128/255: the mean of 0 and 255, rounded.
        assert!((minified.x - 128.0 / 255.0).abs() < 1e-6, "{minified}");
    }

    #[test]
    fn wrap_modes_follow_the_spec() {
        assert_eq!(wrap(-1, 4, Wrap::Repeat), 3);
        assert_eq!(wrap(4, 4, Wrap::ClampToEdge), 3);
        assert_eq!(wrap(4, 4, Wrap::MirroredRepeat), 3);
        assert_eq!(wrap(-1, 4, Wrap::MirroredRepeat), 0);
    }
}
