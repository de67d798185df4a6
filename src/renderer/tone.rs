//! Exposure and tone curves: what a frame's linear colour goes through before it is written
//! (mesh.frag runs the same curves; the CPU reference calls these).

use glam::{Mat3, Vec3};

/// A tone curve: how linear HDR colour is brought into [0, 1] before the sRGB encoding.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum ToneCurve {
    /// None: the linear colour as it is, clipped by the target (Blinn-Phong's default).
    #[default]
    None,
    /// Khronos PBR Neutral (KhronosGroup/ToneMapping): colours in [0.08, 0.8] come out 0.04
    /// darker and otherwise unchanged, brighter ones roll off without a hue shift. The
    /// default for PBR frames in the CLI, as in the Khronos sample viewer.
    KhrPbrNeutral,
    /// ACES as Stephen Hill's fit, with the Khronos sample viewer's exposure boost (the
    /// colour divided by 0.6 first): what glTF's Render Fidelity scenarios use.
    AcesHill,
}

impl ToneCurve {
    /// The code the shaders' variants are compiled for (build.rs: `TONE_CURVE`).
    pub(crate) fn shader_code(self) -> u32 {
        match self {
            ToneCurve::None => 0,
            ToneCurve::KhrPbrNeutral => 1,
            ToneCurve::AcesHill => 2,
        }
    }
}

/// Exposure and tone curve of a frame ([`FrameDesc::tone`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Tone {
    pub curve: ToneCurve,
    /// Exposure in stops: the linear colour is multiplied by 2^exposure before the curve.
    /// 0 (the default) leaves it as it is; -16 to 16.
    pub exposure: f32,
}

impl Tone {
    /// The largest exposure, in stops either way.
    pub const MAX_EXPOSURE: f32 = 16.0;

    /// The linear factor the colour is multiplied by.
    pub(crate) fn scale(self) -> f32 {
        self.exposure.exp2()
    }
}

impl Tone {
    /// A linear colour as mesh.frag writes it: times the exposure's factor, through the
    /// curve. For colours rendered untoned (an EXR capture) and toned afterwards.
    pub fn apply(self, linear: Vec3) -> Vec3 {
        let color = linear * self.scale();
        match self.curve {
            ToneCurve::None => color,
            ToneCurve::KhrPbrNeutral => khr_pbr_neutral(color),
            ToneCurve::AcesHill => aces_hill(color),
        }
    }
}

/// Khronos PBR Neutral (KhronosGroup/ToneMapping `PBR_Neutral/pbrNeutral.glsl`).
fn khr_pbr_neutral(mut color: Vec3) -> Vec3 {
    const START_COMPRESSION: f32 = 0.8 - 0.04;
    const DESATURATION: f32 = 0.15;
    let x = color.min_element();
    let offset = if x < 0.08 { x - 6.25 * x * x } else { 0.04 };
    color -= Vec3::splat(offset);
    let peak = color.max_element();
    if peak < START_COMPRESSION {
        return color;
    }
    let d = 1.0 - START_COMPRESSION;
    let new_peak = 1.0 - d * d / (peak + d - START_COMPRESSION);
    color *= new_peak / peak;
    let g = 1.0 - 1.0 / (DESATURATION * (peak - new_peak) + 1.0);
    color.lerp(Vec3::splat(new_peak), g)
}

/// ACES, Stephen Hill's fit with the Khronos sample viewer's exposure boost (÷ 0.6).
fn aces_hill(color: Vec3) -> Vec3 {
    // Column-major, as in mesh.frag.
    let input = Mat3::from_cols_array(&[
        0.59719, 0.07600, 0.02840, 0.35458, 0.90834, 0.13383, 0.04823, 0.01566, 0.83777,
    ]);
    let output = Mat3::from_cols_array(&[
        1.60475, -0.10208, -0.00327, -0.53108, 1.10813, -0.07276, -0.07367, -0.00605, 1.07602,
    ]);
    let c = input * (color / 0.6);
    let fitted = (c * (c + 0.0245786) - 0.000090537) / (c * (0.983729 * c + 0.432951) + 0.238081);
    (output * fitted).clamp(Vec3::ZERO, Vec3::ONE)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neutral_takes_0_04_off_the_mid_range_and_rolls_off_the_highlights() {
        // KhronosGroup/ToneMapping's README: c - 0.04 exactly for components in [0.08, 0.8].
        let mid = khr_pbr_neutral(Vec3::new(0.1, 0.5, 0.79));
        assert!(
            (mid - Vec3::new(0.06, 0.46, 0.75)).abs().max_element() < 1e-6,
            "{mid}"
        );
        // Bright colours stay below 1 and keep their order; white goes towards white.
        let bright = khr_pbr_neutral(Vec3::new(4.0, 2.0, 1.0));
        assert!(bright.max_element() < 1.0 && bright.x > bright.y && bright.y > bright.z);
        let white = khr_pbr_neutral(Vec3::splat(100.0));
        assert!(white.min_element() > 0.99, "{white}");
        assert_eq!(khr_pbr_neutral(Vec3::ZERO), Vec3::ZERO);
    }

    #[test]
    fn aces_maps_black_to_black_and_saturates_to_white() {
        assert!(aces_hill(Vec3::ZERO).max_element() < 1e-3);
        assert!(aces_hill(Vec3::splat(1000.0)).min_element() > 0.99);
        // Mid grey 0.18, boosted by 1/0.6, lands near 0.3 (Hill's fit of the RRT and ODT).
        let grey = aces_hill(Vec3::splat(0.18));
        assert!(
            (grey.x - grey.z).abs() < 0.01 && grey.x > 0.2 && grey.x < 0.4,
            "{grey}"
        );
    }

    #[test]
    fn exposure_is_a_factor_of_two_per_stop() {
        let tone = Tone {
            curve: ToneCurve::None,
            exposure: -1.0,
        };
        assert_eq!(tone.apply(Vec3::ONE), Vec3::splat(0.5));
    }
}
