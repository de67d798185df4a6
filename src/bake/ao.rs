//! Ambient occlusion for `relief bake --ao`: how much of the sky each texel's point on the
//! high mesh sees, for glTF's occlusionTexture (linear, in the red channel).
//!
//! Cosine-weighted rays over the high normal's hemisphere (a Hammersley set, turned by a
//! fixed per-texel offset so neighbouring texels do not share one pattern), each up to
//! `distance`: the share that meets no high triangle is the texel's value. The same inputs
//! always give the same map.

use glam::Vec3;
use image::{GrayImage, Luma};

use super::rays::Target;

/// What `--ao` casts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AoSettings {
    /// Rays per texel.
    pub samples: u32,
    /// How far a ray looks for an occluder (model units).
    pub distance: f32,
}

/// The unoccluded share at `point` (on the high surface, unit `normal`) for texel `texel`.
pub fn occlusion_at(
    target: &Target,
    point: Vec3,
    normal: Vec3,
    texel: usize,
    settings: &AoSettings,
) -> f32 {
    let (tangent, bitangent) = normal.any_orthonormal_pair();
    // Off the surface by a hair of the reach, so the ray does not meet its own triangle.
    let origin = point + normal * (settings.distance * 1e-3);
    let half = 0.5 * settings.distance * (1.0 - 1e-3);
    let (shift_u, shift_v) = texel_shift(texel);
    let n = settings.samples.max(1);
    let open = (0..n)
        .filter(|&i| {
            let u = ((i as f32 + 0.5) / n as f32 + shift_u).fract();
            let v = (radical_inverse(i) + shift_v).fract();
            // Cosine-weighted: a point of the unit disc lifted onto the hemisphere.
            let (r, phi) = (u.sqrt(), std::f32::consts::TAU * v);
            let d = tangent * (r * phi.cos())
                + bitangent * (r * phi.sin())
                + normal * (1.0 - u).max(0.0).sqrt();
            target
                .nearest_on_segment(origin + d * half, d, half, |_| true)
                .is_none()
        })
        .count();
    open as f32 / n as f32
}

/// The AO map from each texel's value (`None`: not covered), padded like the normal map.
pub fn encode(size: u32, values: &[f32]) -> GrayImage {
    GrayImage::from_fn(size, size, |x, y| {
        let v = values[(y * size + x) as usize];
        Luma([(v * 255.0).round().clamp(0.0, 255.0) as u8])
    })
}

/// Van der Corput's radical inverse in base 2: the second coordinate of Hammersley's set.
fn radical_inverse(i: u32) -> f32 {
    i.reverse_bits() as f32 * (1.0 / 4_294_967_296.0)
}

/// A fixed offset in [0, 1)² per texel (a hash of its index).
fn texel_shift(texel: usize) -> (f32, f32) {
    let mut h = (texel as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    h ^= h >> 29;
    h = h.wrapping_mul(0xbf58_476d_1ce4_e5b9);
    h ^= h >> 32;
    let unit = |bits: u64| (bits & 0xff_ffff) as f32 / 16_777_216.0;
    (unit(h), unit(h >> 24))
}
