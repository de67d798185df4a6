//! Materials: base colour, normal map and their samplers and UV sets, images read as
//! texture sources, and glTF's default material.

use ::gltf::{
    json::Value,
    texture::{MagFilter, MinFilter, WrappingMode},
};

use super::{Failure, Loader};
use crate::scene::{
    files::shown,
    material::{
        AlphaMode, Filter, MapRef, MaterialDesc, PbrFactors, SamplerDesc, TextureSource, UvSet,
        UvTransform, Wrap,
    },
};

impl Loader<'_> {
    pub(super) fn texture(
        &mut self,
        texture: &::gltf::Texture<'_>,
    ) -> std::result::Result<TextureSource, Failure> {
        let index = texture.source().index();
        if let Some(source) = self.textures.get(&index) {
            return Ok(source.clone());
        }
        let json = &self.document.as_json().images[index];
        let what = format!("images[{index}]");
        let check_type = |mime: &str| match mime {
            "image/png" | "image/jpeg" => Ok(()),
            other => Err(format!(
                "{what} is {other}; relief decodes PNG and JPEG images"
            )),
        };
        let name = format!("{} {what}", shown(self.path).display());
        let source = match (&json.buffer_view, &json.uri) {
            (Some(view), _) => {
                let mime = json.mime_type.as_ref().map(|m| m.0.as_str());
                check_type(
                    mime.ok_or_else(|| format!("{what} has a bufferView and no mimeType"))?,
                )?;
                let view = self
                    .document
                    .views()
                    .nth(view.value())
                    .ok_or_else(|| format!("{what}: no bufferViews[{}]", view.value()))?;
                let start = view.offset();
                let bytes =
                    self.buffers[view.buffer().index()][start..start + view.length()].to_vec();
                TextureSource::Memory {
                    name,
                    bytes: bytes.into(),
                }
            }
            (None, Some(uri)) if uri.starts_with("data:") => {
                let mime = uri[5..].split([';', ',']).next().unwrap_or("");
                check_type(mime)?;
                TextureSource::Memory {
                    name,
                    bytes: self.read_uri(uri, &what, None)?.into(),
                }
            }
            (None, Some(uri)) => {
                if let Some(mime) = json.mime_type.as_ref() {
                    check_type(&mime.0)?;
                }
                let path = self.resolve(uri, &what)?;
                if !path.is_file() {
                    return Err(format!("{what}: {} is not there", shown(&path).display()));
                }
                TextureSource::File(path)
            }
            (None, None) => return Err(format!("{what} has neither a uri nor a bufferView")),
        };
        self.textures.insert(index, source.clone());
        Ok(source)
    }

    pub(super) fn load_materials(&mut self) -> std::result::Result<(), Failure> {
        let document = self.document;
        let mut unshaded = false;
        for material in document.materials() {
            let what = format!(
                "materials[{}]{}",
                material.index().unwrap_or(0),
                material
                    .name()
                    .map(|n| format!(" ({n})"))
                    .unwrap_or_default()
            );
            let pbr = material.pbr_metallic_roughness();
            let strength = material.emissive_strength().unwrap_or(1.0);
            let mut desc = MaterialDesc {
                base_color: {
                    let [r, g, b, _] = pbr.base_color_factor();
                    [r, g, b]
                },
                double_sided: material.double_sided(),
                unlit: material.unlit(),
                // Kept for `Shading::Pbr` (`Model::apply_shading` drops it for Blinn-Phong).
                pbr: Some(PbrFactors {
                    metallic: pbr.metallic_factor(),
                    roughness: pbr.roughness_factor(),
                    emissive: material.emissive_factor().map(|c| c * strength),
                }),
                ..MaterialDesc::default()
            };
            if let Some(info) = pbr.base_color_texture() {
                desc.albedo = Some(self.texture(&info.texture())?);
                (desc.albedo_uv, desc.albedo_transform) = texture_transform(
                    info.extension_value(TRANSFORM),
                    info.tex_coord(),
                    &format!("{what} baseColorTexture"),
                )?;
                desc.albedo_sampler = sampler(&info.texture().sampler());
            }
            if let Some(normal) = material.normal_texture() {
                desc.normal_map = Some(self.texture(&normal.texture())?);
                (desc.normal_uv, desc.normal_transform) = texture_transform(
                    normal.extension_value(TRANSFORM),
                    normal.tex_coord(),
                    &format!("{what} normalTexture"),
                )?;
                desc.normal_sampler = sampler(&normal.texture().sampler());
                desc.normal_scale = normal.scale();
            }
            if let Some(cutoff) = material.alpha_cutoff().filter(|c| *c < 0.0) {
                return Err(format!("{what}: alphaCutoff {cutoff} is below 0"));
            }
            desc.base_alpha = pbr.base_color_factor()[3];
            desc.alpha = match material.alpha_mode() {
                ::gltf::material::AlphaMode::Opaque => AlphaMode::Opaque,
                ::gltf::material::AlphaMode::Mask => AlphaMode::Mask {
                    cutoff: material.alpha_cutoff().unwrap_or(0.5),
                },
                ::gltf::material::AlphaMode::Blend => AlphaMode::Blend,
            };
            // The maps' files are resolved only for PBR, which shades them; Blinn-Phong
            // ignores them (with the warning below), present or not.
            let has_maps = pbr.metallic_roughness_texture().is_some()
                || material.occlusion_texture().is_some()
                || material.emissive_texture().is_some();
            if self.pbr() {
                self.pbr_maps(&material, &mut desc, &what)?;
            }
            unshaded |= !self.pbr()
                && (has_maps
                    || pbr.metallic_factor() != 1.0
                    || pbr.roughness_factor() != 1.0
                    || material.emissive_factor() != [0.0; 3]);
            self.model.materials.push(desc);
        }
        if unshaded {
            self.warn("metallic-roughness, occlusion and emissive are not shaded by relief's Blinn-Phong; they are ignored (--shading pbr shades them)".into());
        }
        Ok(())
    }

    /// The metallic-roughness, occlusion and emissive textures, with their UV sets and
    /// samplers, and the occlusion's strength (refused outside [0, 1]).
    fn pbr_maps(
        &mut self,
        material: &::gltf::Material<'_>,
        desc: &mut MaterialDesc,
        what: &str,
    ) -> std::result::Result<(), Failure> {
        let pbr = material.pbr_metallic_roughness();
        let mut map = |texture: ::gltf::Texture<'_>, tex_coord: u32, ext: Option<&Value>, which| {
            let (uv, transform) = texture_transform(ext, tex_coord, &format!("{what} {which}"))?;
            Ok::<_, Failure>(MapRef {
                source: self.texture(&texture)?,
                uv,
                sampler: sampler(&texture.sampler()),
                transform,
            })
        };
        if let Some(info) = pbr.metallic_roughness_texture() {
            let ext = info.extension_value(TRANSFORM);
            let texture = map(
                info.texture(),
                info.tex_coord(),
                ext,
                "metallicRoughnessTexture",
            )?;
            desc.pbr_maps.metallic_roughness = Some(texture);
        }
        if let Some(info) = material.emissive_texture() {
            let ext = info.extension_value(TRANSFORM);
            let texture = map(info.texture(), info.tex_coord(), ext, "emissiveTexture")?;
            desc.pbr_maps.emissive = Some(texture);
        }
        if let Some(info) = material.occlusion_texture() {
            let strength = info.strength();
            if !(0.0..=1.0).contains(&strength) {
                return Err(format!(
                    "{what}: occlusionTexture.strength {strength} is outside 0 to 1"
                ));
            }
            let ext = info.extension_value(TRANSFORM);
            let texture = map(info.texture(), info.tex_coord(), ext, "occlusionTexture")?;
            desc.pbr_maps.occlusion = Some(texture);
            desc.pbr_maps.occlusion_strength = strength;
        }
        Ok(())
    }

    /// glTF's default material: white, no textures, single-sided.
    pub(super) fn default_material(&mut self) -> usize {
        *self.default_material.get_or_insert_with(|| {
            self.model.materials.push(MaterialDesc {
                double_sided: false,
                ..MaterialDesc::default()
            });
            self.model.materials.len() - 1
        })
    }
}

/// The name of KHR_texture_transform in a textureInfo's extensions.
const TRANSFORM: &str = "KHR_texture_transform";

/// A textureInfo's UV set and KHR_texture_transform (its `texCoord` overrides the
/// textureInfo's), each value checked: `offset` and `scale` two finite numbers, `rotation`
/// one.
fn texture_transform(
    ext: Option<&Value>,
    tex_coord: u32,
    what: &str,
) -> std::result::Result<(UvSet, UvTransform), Failure> {
    let Some(ext) = ext else {
        return Ok((uv_set(tex_coord, what)?, UvTransform::default()));
    };
    let bad = |field: &str, want: &str| format!("{what}: {TRANSFORM}.{field} must be {want}");
    let number = |v: &Value, field: &str| {
        v.as_f64()
            .map(|x| x as f32)
            .filter(|x| x.is_finite())
            .ok_or_else(|| bad(field, "a finite number"))
    };
    let pair = |field: &str, default: [f32; 2]| match ext.get(field) {
        None => Ok(default),
        Some(Value::Array(items)) if items.len() == 2 => {
            Ok([number(&items[0], field)?, number(&items[1], field)?])
        }
        Some(_) => Err(bad(field, "an array of two numbers")),
    };
    let transform = UvTransform {
        offset: pair("offset", [0.0; 2])?,
        rotation: ext
            .get("rotation")
            .map_or(Ok(0.0), |v| number(v, "rotation"))?,
        scale: pair("scale", [1.0; 2])?,
    };
    let tex_coord = match ext.get("texCoord") {
        None => tex_coord,
        Some(v) => v
            .as_u64()
            .and_then(|n| u32::try_from(n).ok())
            .ok_or_else(|| bad("texCoord", "a non-negative integer"))?,
    };
    Ok((uv_set(tex_coord, what)?, transform))
}

pub(super) fn uv_set(tex_coord: u32, what: &str) -> std::result::Result<UvSet, Failure> {
    match tex_coord {
        0 => Ok(UvSet::First),
        1 => Ok(UvSet::Second),
        n => Err(format!(
            "{what}: a texture reads TEXCOORD_{n}; relief reads TEXCOORD_0 and TEXCOORD_1"
        )),
    }
}

pub(super) fn sampler(sampler: &::gltf::texture::Sampler<'_>) -> SamplerDesc {
    let wrap = |mode| match mode {
        WrappingMode::Repeat => Wrap::Repeat,
        WrappingMode::MirroredRepeat => Wrap::MirroredRepeat,
        WrappingMode::ClampToEdge => Wrap::ClampToEdge,
    };
    let default = SamplerDesc::default();
    let (min, mipmap) = match sampler.min_filter() {
        None => (default.min, default.mipmap),
        Some(MinFilter::Nearest) => (Filter::Nearest, None),
        Some(MinFilter::Linear) => (Filter::Linear, None),
        Some(MinFilter::NearestMipmapNearest) => (Filter::Nearest, Some(Filter::Nearest)),
        Some(MinFilter::LinearMipmapNearest) => (Filter::Linear, Some(Filter::Nearest)),
        Some(MinFilter::NearestMipmapLinear) => (Filter::Nearest, Some(Filter::Linear)),
        Some(MinFilter::LinearMipmapLinear) => (Filter::Linear, Some(Filter::Linear)),
    };
    SamplerDesc {
        wrap_u: wrap(sampler.wrap_s()),
        wrap_v: wrap(sampler.wrap_t()),
        mag: match sampler.mag_filter() {
            Some(MagFilter::Nearest) => Filter::Nearest,
            Some(MagFilter::Linear) | None => Filter::Linear,
        },
        min,
        mipmap,
    }
}
