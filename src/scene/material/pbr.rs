//! glTF's material beyond the lesson's: the metallic-roughness factors and maps, texture
//! transforms and the alpha mode.

use super::{InputLimits, SamplerDesc, TextureSource, UvSet};

/// glTF's alphaMode, as far as relief draws it ([`MaterialDesc::alpha`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum AlphaMode {
    /// The alpha is ignored.
    #[default]
    Opaque,
    /// MASK: a fragment whose alpha is below `cutoff` is discarded, the rest are opaque.
    /// Masked draws are drawn after the opaque ones, outside the depth pre-pass.
    Mask { cutoff: f32 },
    /// BLEND: "over" what is behind, premultiplied, depth tested but not written; blended
    /// draws come last, farthest first (by the middle of each draw's depth range).
    Blend,
}

/// KHR_texture_transform: a texture's coordinates scaled, then rotated, then offset, in
/// glTF's UV space (v down, (0, 0) the image's upper-left corner). The default is the
/// identity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UvTransform {
    pub offset: [f32; 2],
    /// Radians; as the Khronos sample viewer, Babylon and Blender turn it (glTF#1563).
    pub rotation: f32,
    pub scale: [f32; 2],
}

impl Default for UvTransform {
    fn default() -> Self {
        UvTransform {
            offset: [0.0; 2],
            rotation: 0.0,
            scale: [1.0; 2],
        }
    }
}

impl UvTransform {
    /// The rows of the 2×3 matrix: u′ = row 0 · (u, v, 1), v′ = row 1 · (u, v, 1), that is
    /// u′ = sx cos θ u + sy sin θ v + ox, v′ = −sx sin θ u + sy cos θ v + oy.
    pub fn rows(&self) -> [[f32; 3]; 2] {
        let (sin, cos) = self.rotation.sin_cos();
        let ([sx, sy], [ox, oy]) = (self.scale, self.offset);
        if self.rotation == 0.0 {
            // Exactly the identity's rows when nothing is set (no cos 0 rounding).
            return [[sx, 0.0, ox], [0.0, sy, oy]];
        }
        [[sx * cos, sy * sin, ox], [-sx * sin, sy * cos, oy]]
    }

    /// Every component finite.
    pub fn is_finite(&self) -> bool {
        self.rotation.is_finite() && self.offset.iter().chain(&self.scale).all(|c| c.is_finite())
    }
}

/// A texture, the UV set it reads and how it is sampled.
#[derive(Clone, Debug, PartialEq)]
pub struct MapRef {
    pub source: TextureSource,
    pub uv: UvSet,
    pub sampler: SamplerDesc,
    pub transform: UvTransform,
}

impl MapRef {
    /// `source` read through the first UV set with relief's default sampler.
    pub fn new(source: TextureSource) -> MapRef {
        MapRef {
            source,
            uv: UvSet::First,
            sampler: SamplerDesc::default(),
            transform: UvTransform::default(),
        }
    }
}

/// glTF's textures beside the base colour and the normal map ([`MaterialDesc::pbr_maps`]),
/// each optional. Each multiplies its factors as glTF says.
#[derive(Clone, Debug, PartialEq)]
pub struct PbrMaps {
    /// metallicRoughnessTexture, linear: blue times metallicFactor, green times
    /// roughnessFactor.
    pub metallic_roughness: Option<MapRef>,
    /// occlusionTexture, linear: red, as 1 + strength · (red − 1), scales the ambient
    /// (indirect) light only, never a light's.
    pub occlusion: Option<MapRef>,
    /// occlusionTexture.strength, 0 to 1 (default 1).
    pub occlusion_strength: f32,
    /// emissiveTexture, sRGB: its colour times the emissive factor.
    pub emissive: Option<MapRef>,
    /// Grey roughness and metallic maps (an MTL's `map_Pr` and `map_Pm`), read where
    /// `metallic_roughness` is `None`: their red channels are packed into its green and
    /// blue when the material is prepared (the smaller resized to the larger's size; a
    /// missing one white).
    pub roughness: Option<MapRef>,
    pub metallic: Option<MapRef>,
}

impl Default for PbrMaps {
    fn default() -> Self {
        PbrMaps {
            metallic_roughness: None,
            occlusion: None,
            occlusion_strength: 1.0,
            emissive: None,
            roughness: None,
            metallic: None,
        }
    }
}

impl PbrMaps {
    /// The three maps in the order [`PreparedMaterial::pbr_maps`] holds them, each with
    /// whether it is sampled through an sRGB view.
    /// The metallic-roughness slot is the packed map, or the grey map it is packed from
    /// (whose UV set, sampler and transform it takes).
    pub fn slots(&self) -> [(Option<&MapRef>, bool); 3] {
        let packed = self
            .metallic_roughness
            .as_ref()
            .or(self.roughness.as_ref())
            .or(self.metallic.as_ref());
        [
            (packed, false),
            (self.occlusion.as_ref(), false),
            (self.emissive.as_ref(), true),
        ]
    }

    /// Whether any map is given.
    pub fn any(&self) -> bool {
        self.slots().iter().any(|(map, _)| map.is_some())
    }
}

/// glTF's metallic-roughness material constants ([`MaterialDesc::pbr`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PbrFactors {
    /// metallicFactor, 0 (dielectric, f0 = 0.04) to 1 (metal, f0 = baseColor).
    pub metallic: f32,
    /// roughnessFactor (perceptual: GGX's alpha is its square), from 0 (floored at 0.045)
    /// to 1.
    pub roughness: f32,
    /// Linear emissive colour: emissiveFactor times KHR_materials_emissive_strength.
    pub emissive: [f32; 3],
}

impl Default for PbrFactors {
    /// glTF's defaults: a fully metallic, fully rough material that emits nothing.
    fn default() -> Self {
        PbrFactors {
            metallic: 1.0,
            roughness: 1.0,
            emissive: [0.0; 3],
        }
    }
}

impl PbrFactors {
    /// The dielectric a Blinn-Phong material reads as: metallic 0, the roughness whose GGX
    /// peak matches the exponent's (alpha² = 2 / (n + 2), roughness = √alpha).
    pub fn from_blinn_phong(shininess: f32) -> PbrFactors {
        PbrFactors {
            metallic: 0.0,
            roughness: (2.0 / (shininess.max(0.0) + 2.0))
                .sqrt()
                .sqrt()
                .clamp(0.0, 1.0),
            emissive: [0.0; 3],
        }
    }
}

/// A metallic-roughness map (green roughness, blue metallic) from grey maps' red channels,
/// at the larger one's size (the other resized, bilinear); a missing one is white.
///
/// # Errors
/// Why, when the packed map and its mips would exceed the texture cap (each map fits, but
/// a wide one and a tall one make a large square).
pub(super) fn pack_metallic_roughness(
    roughness: Option<image::RgbaImage>,
    metallic: Option<image::RgbaImage>,
    limits: &InputLimits,
) -> std::result::Result<image::RgbaImage, String> {
    let size = |m: &Option<image::RgbaImage>| m.as_ref().map_or((1, 1), |i| i.dimensions());
    let ((rw, rh), (mw, mh)) = (size(&roughness), size(&metallic));
    let (width, height) = (rw.max(mw), rh.max(mh));
    // Four bytes a texel, a third more for the mips.
    let bytes = u64::from(width) * u64::from(height) * 4 * 4 / 3;
    if bytes > limits.texture_bytes {
        return Err(format!(
            "packed into one {width}x{height} metallic-roughness map, {} MiB with its mips: \
             over the {} MiB texture cap (give the two maps one size)",
            bytes >> 20,
            limits.texture_bytes >> 20
        ));
    }
    let fit = |m: Option<image::RgbaImage>| {
        m.map(|image| {
            if image.dimensions() == (width, height) {
                image
            } else {
                image::imageops::resize(
                    &image,
                    width,
                    height,
                    image::imageops::FilterType::Triangle,
                )
            }
        })
    };
    let (roughness, metallic) = (fit(roughness), fit(metallic));
    let red =
        |m: &Option<image::RgbaImage>, x, y| m.as_ref().map_or(255, |i| i.get_pixel(x, y).0[0]);
    Ok(image::RgbaImage::from_fn(width, height, |x, y| {
        image::Rgba([0, red(&roughness, x, y), red(&metallic, x, y), 255])
    }))
}
