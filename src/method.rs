//! Shading methods: where the shading normal comes from. One enum over the one table in
//! `method_table.rs`, which `build.rs` also reads to compile a shader variant per method.

use std::{fmt, str::FromStr};

use crate::method_table::{MethodRow, METHOD_TABLE};

/// How a frame is shaded.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Method {
    /// Lighting per vertex, interpolated (Gouraud); no normal map.
    Vertex,
    /// Per-fragment lighting with the interpolated vertex normal (useNormalTexture = 0).
    Fragment,
    /// Normal map with vertex tangents and the handedness sign: the lesson's mTbn. The default.
    #[default]
    Tangent,
    /// Normal map with a tangent frame from screen-space derivatives (no tangent attribute).
    Derivative,
    /// A dense mesh with per-fragment lighting and no normal map: detail as geometry. The
    /// renderer shades it as `Fragment`; the difference is the mesh the caller draws.
    Geometry,
    /// The lesson's listing, literally, kept for comparison: the tangent through `mNormal`
    /// with w = 1, bitangent = cross(N, T) without the handedness sign, no back-face flip,
    /// no horizon check, an unclamped two-channel decode. `mNormal` is the 4×4 inverse
    /// transpose of the model-view, which keeps translation out of xyz even with w = 1.
    Lesson,
    /// The lesson with `mNormal` = the model-view itself (what many programs pass for rigid
    /// motion): with w = 1 the translation leaks into the tangent.
    LessonModelView,
}

impl Method {
    pub const ALL: [Method; 7] = [
        Method::Vertex,
        Method::Fragment,
        Method::Tangent,
        Method::Derivative,
        Method::Geometry,
        Method::Lesson,
        Method::LessonModelView,
    ];

    fn row(self) -> &'static MethodRow {
        // `ALL` and `METHOD_TABLE` list the methods in the same order (checked below).
        &METHOD_TABLE[self as usize]
    }

    /// The method's name on the command line and in CSV files.
    pub fn name(self) -> &'static str {
        self.row().name
    }

    /// Whether the method samples the normal map (the lesson's `useNormalTexture`).
    pub fn uses_normal_map(self) -> bool {
        self.row().uses_normal_map
    }

    /// The shaders' method code (`FIXED_METHOD`, `shadingMethod`).
    pub(crate) fn shader_code(self) -> u32 {
        self.row().code
    }

    /// The method's colour in charts, sRGB.
    pub fn chart_color(self) -> [u8; 3] {
        self.row().color
    }
}

// The enum and the table must agree: each variant's discriminant is its row.
const _: () = {
    let mut i = 0;
    while i < Method::ALL.len() {
        assert!(Method::ALL[i] as usize == i);
        i += 1;
    }
    assert!(Method::ALL.len() == METHOD_TABLE.len());
};

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == text)
            .ok_or_else(|| {
                let names: Vec<_> = Method::ALL.iter().map(|m| m.name()).collect();
                format!("unknown method {text:?}; one of {}", names.join(", "))
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_follow_the_table() {
        for (method, row) in Method::ALL.iter().zip(&METHOD_TABLE) {
            assert_eq!(method.name(), row.name);
            assert_eq!(method.name().parse::<Method>(), Ok(*method));
        }
    }
}

/// The BRDF a measuring run (the stability suite, the study) shades with.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Brdf {
    /// The lesson's Blinn-Phong.
    #[default]
    BlinnPhong,
    /// glTF's metallic-roughness BRDF (GGX): the run's grey material turned dielectric,
    /// its roughness Blinn-Phong's exponent's equivalent ([`Brdf::shade`]), its lights in
    /// glTF's units and Khronos PBR Neutral ([`Brdf::frame`]). The vertex method, which PBR
    /// refuses, is not run.
    Ggx,
}

impl Brdf {
    pub const ALL: [Brdf; 2] = [Brdf::BlinnPhong, Brdf::Ggx];

    pub fn name(self) -> &'static str {
        match self {
            Brdf::BlinnPhong => "blinn-phong",
            Brdf::Ggx => "ggx",
        }
    }

    /// `material` as this shading draws it: under GGX a dielectric of its base colour, with
    /// the roughness of its Blinn-Phong exponent.
    pub(crate) fn shade(self, material: crate::scene::MaterialDesc) -> crate::scene::MaterialDesc {
        match self {
            Brdf::BlinnPhong => material,
            Brdf::Ggx => crate::scene::MaterialDesc {
                pbr: Some(crate::scene::PbrFactors {
                    metallic: 0.0,
                    roughness: roughness_for_exponent(material.shininess),
                    emissive: [0.0; 3],
                }),
                ..material
            },
        }
    }

    /// `frame` as a frame of this BRDF is drawn: under GGX its lights in glTF's units (lux,
    /// candela: π times the Blinn-Phong light, so that a white surface facing one shows
    /// white under either, as the CLI's default light does) and Khronos PBR Neutral, PBR
    /// frames' default tone curve (without one, GGX's narrow highlights clip at 1).
    pub(crate) fn frame(self, frame: &crate::FrameDesc) -> crate::FrameDesc {
        match self {
            Brdf::BlinnPhong => frame.clone(),
            Brdf::Ggx => crate::FrameDesc {
                lights: frame
                    .lights
                    .iter()
                    .map(|light| crate::Light {
                        intensity: light.intensity * std::f32::consts::PI,
                        ..*light
                    })
                    .collect(),
                tone: crate::Tone {
                    curve: crate::ToneCurve::KhrPbrNeutral,
                    ..frame.tone
                },
                ..frame.clone()
            },
        }
    }

    /// What a stability row's method name carries after it when shaded this way.
    pub fn suffix(self) -> &'static str {
        match self {
            Brdf::BlinnPhong => "",
            Brdf::Ggx => "+ggx",
        }
    }
}

/// The GGX roughness whose lobe matches Blinn-Phong's exponent `n`: the distribution's peak
/// and width agree for α² = 2 / (n + 2) (Walter et al. 2007), and glTF's roughness is √α.
pub fn roughness_for_exponent(n: f32) -> f32 {
    (2.0 / (n + 2.0)).powf(0.25)
}
