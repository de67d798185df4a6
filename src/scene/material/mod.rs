//! Materials and textures as plain data: where the pixels come from, and how they decode.

use std::path::Path;

use super::files::{shown, InputLimits};
#[cfg(doc)]
use crate::error::Error;
use crate::error::Result;

mod pbr;
mod source;
mod texels;

pub use pbr::{AlphaMode, MapRef, PbrFactors, PbrMaps, UvTransform};

pub use source::TextureSource;
pub(crate) use texels::srgb_decode;
pub use texels::{srgb_encode, Rgba16Image, Texels};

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
    /// KHR_texture_transform of each texture (the identity by default).
    pub albedo_transform: UvTransform,
    pub normal_transform: UvTransform,
    /// Multiplies the map's x and y before the normal is renormalised (glTF's
    /// `normalTexture.scale`); 1 leaves the map as it is.
    pub normal_scale: f32,
    /// Whether back faces are drawn (lit from their own side). `false` culls them, as glTF's
    /// `doubleSided: false` asks; OBJ has no such flag and is drawn double-sided.
    pub double_sided: bool,
    /// glTF's metallic-roughness factors: `Some` shades the material with glTF's BRDF
    /// (Appendix B) instead of Blinn-Phong (`specular` and `shininess` are then unused), with
    /// `base_color` as baseColorFactor. Every draw of a frame shades one way.
    pub pbr: Option<PbrFactors>,
    /// glTF's metallic-roughness, occlusion and emissive textures, read when `pbr` is set.
    pub pbr_maps: PbrMaps,
    /// KHR_materials_unlit: the base colour (factor times texture) is the colour shown, no
    /// light, ambient or emission added; exposure and the tone curve still apply. In either
    /// shading.
    pub unlit: bool,
    /// How the base colour's alpha (the albedo texture's alpha times `base_alpha`) is
    /// used: ignored (the default), a cutoff below which fragments are discarded, or the
    /// coverage the colour is blended with.
    pub alpha: AlphaMode,
    /// glTF's baseColorFactor alpha (1 by default).
    pub base_alpha: f32,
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
            albedo_transform: UvTransform::default(),
            normal_transform: UvTransform::default(),
            normal_scale: 1.0,
            double_sided: true,
            pbr: None,
            pbr_maps: PbrMaps::default(),
            unlit: false,
            alpha: AlphaMode::Opaque,
            base_alpha: 1.0,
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
    /// The metallic-roughness, occlusion and emissive maps' levels ([`PbrMaps::slots`]'
    /// order); `None`: white, which leaves the factors as they are.
    pub pbr_maps: [Option<Vec<Texels>>; 3],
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
        let mut pbr_maps = [None, None, None];
        if self.pbr.is_some() {
            let maps = &self.pbr_maps;
            // Slot 0 is the packed map: decoded below when it is packed from grey maps.
            let packing = maps.metallic_roughness.is_none()
                && (maps.roughness.is_some() || maps.metallic.is_some());
            for (k, (slot, (map, srgb))) in pbr_maps.iter_mut().zip(maps.slots()).enumerate() {
                if k == 0 && packing {
                    continue;
                }
                if let Some(map) = map {
                    let pixels = map.source.decode(MAX_TEXTURE_SIDE, limits)?;
                    *slot = Some(Texels::Rgba8(pixels).mip_chain(srgb));
                }
            }
            if packing {
                let decode = |map: &Option<MapRef>| {
                    map.as_ref()
                        .map(|m| m.source.decode(MAX_TEXTURE_SIDE, limits))
                        .transpose()
                };
                let packed = pbr::pack_metallic_roughness(
                    decode(&maps.roughness)?,
                    decode(&maps.metallic)?,
                    limits,
                )
                .map_err(|message| crate::error::Error::Texture {
                    path: maps
                        .roughness
                        .iter()
                        .chain(&maps.metallic)
                        .map(|m| shown(&m.source.name()).display().to_string())
                        .collect::<Vec<_>>()
                        .join(" and ")
                        .into(),
                    message,
                })?;
                pbr_maps[0] = Some(Texels::Rgba8(packed).mip_chain(false));
            }
        }
        Ok(PreparedMaterial {
            desc: self.clone(),
            albedo,
            normal_map,
            pbr_maps,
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
    use image::RgbaImage;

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
    fn texture_transforms_scale_then_turn_then_move() {
        // The identity's rows are exact; a quarter turn takes u = (1, 0) to (0, -1), the
        // sample viewer's sign (u' = cos u + sin v, v' = -sin u + cos v).
        assert_eq!(
            UvTransform::default().rows(),
            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
        );
        let turn = UvTransform {
            rotation: std::f32::consts::FRAC_PI_2,
            scale: [2.0, 3.0],
            offset: [0.5, 0.25],
        };
        let [r0, r1] = turn.rows();
        let at = |u: f32, v: f32| (r0[0] * u + r0[1] * v + r0[2], r1[0] * u + r1[1] * v + r1[2]);
        let (u, v) = at(1.0, 0.0);
        assert!((u - 0.5).abs() < 1e-6 && (v + 1.75).abs() < 1e-6, "{u} {v}");
        let (u, v) = at(0.0, 1.0);
        assert!((u - 3.5).abs() < 1e-6 && (v - 0.25).abs() < 1e-6, "{u} {v}");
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
