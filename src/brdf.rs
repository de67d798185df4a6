//! The BRDF a measuring run shades with (the stability suite, the study): the lesson's
//! Blinn-Phong, or glTF's GGX, with the material and frame each makes of the run's own.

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
