//! An OBJ's materials: its MTL statements as relief's material descriptions, the same
//! content under two names made one, and the part of the mesh each draws.

use std::{collections::HashMap, path::Path};

use super::{FileSource, Library, MeshPart};
use crate::{
    error::{Error, Result},
    scene::{
        files::shown,
        material::{MaterialDesc, PbrFactors, TextureSource},
        mtl::{MtlMaterial, TextureRef},
    },
};

/// Which description (an index) each of tobj's material ids draws with.
pub(super) type GroupOf = HashMap<Option<usize>, usize>;

/// Each material the faces use (`ids`, tobj's material ids), described, and which of the
/// descriptions each id draws with: a material with the same content as an earlier one (one
/// defined twice under two names, as exporters do: "Material.001") draws as that one, in one
/// draw.
pub(super) fn distinct_materials(
    ids: &[Option<usize>],
    all: &[(&Library, &MtlMaterial)],
    files: &dyn FileSource,
) -> Result<(Vec<MaterialDesc>, GroupOf)> {
    let mut descs: Vec<MaterialDesc> = Vec::new();
    let mut group = HashMap::with_capacity(ids.len());
    for id in ids {
        let desc = match id.and_then(|id| all.get(id)) {
            Some((library, mtl)) => material_from_mtl(mtl, &library.path, files)?,
            None => MaterialDesc::default(),
        };
        let same = descs.iter().position(|d| *d == desc);
        group.insert(*id, same.unwrap_or(descs.len()));
        if same.is_none() {
            descs.push(desc);
        }
    }
    Ok((descs, group))
}

/// One part (a range of indices) per material that has faces left after merging.
pub(super) fn parts_by_material(
    path: &Path,
    descs: Vec<MaterialDesc>,
    group_sizes: &[usize],
) -> Result<(Vec<MaterialDesc>, Vec<MeshPart>)> {
    let mut parts = Vec::with_capacity(descs.len());
    let mut materials = Vec::with_capacity(descs.len());
    let mut start = 0u32;
    for (material, &size) in descs.into_iter().zip(group_sizes) {
        let size = u32::try_from(size).map_err(|_| Error::Mesh {
            path: shown(path),
            message: "over 2^32 face corners".into(),
        })?;
        if size == 0 {
            continue;
        }
        parts.push(MeshPart {
            material: materials.len(),
            indices: start..start + size,
        });
        materials.push(material);
        start += size;
    }
    Ok((materials, parts))
}

fn material_from_mtl(
    mtl: &MtlMaterial,
    mtl_path: &Path,
    files: &dyn FileSource,
) -> Result<MaterialDesc> {
    let dir = mtl_path.parent().unwrap_or(Path::new(""));
    let texture =
        |reference: Option<&TextureRef>, keyword: &str| -> Result<Option<TextureSource>> {
            let Some(reference) = reference else {
                return Ok(None);
            };
            let path = dir.join(&reference.file);
            if !files.has_texture(&path) {
                return Err(Error::Texture {
                    path: shown(&path),
                    message: format!(
                        "not found (named by {} line {}, {keyword})",
                        shown(mtl_path).display(),
                        reference.line
                    ),
                });
            }
            Ok(Some(files.texture(path)))
        };
    let defaults = MaterialDesc::default();
    let (pbr, pbr_maps) = if mtl.uses_pbr() {
        pbr_from_mtl(mtl, &texture)?
    } else {
        (None, crate::scene::PbrMaps::default())
    };
    // `norm` is a normal map; `bump`/`map_Bump` may be one or a height map (decided by the
    // image when it is decoded).
    let (normal_map, bump_multiplier) = match (&mtl.normal_texture, &mtl.bump_texture) {
        (Some(norm), _) => (texture(Some(norm), "norm")?, None),
        (None, Some(bump)) => (texture(Some(bump), "map_Bump")?, Some(bump.bump_multiplier)),
        (None, None) => (None, None),
    };
    Ok(MaterialDesc {
        albedo: texture(mtl.diffuse_texture.as_ref(), "map_Kd")?,
        normal_map,
        bump_multiplier,
        base_color: mtl.diffuse.unwrap_or(defaults.base_color),
        specular: mtl.specular.unwrap_or(defaults.specular),
        shininess: mtl
            .shininess
            .filter(|s| *s > 0.0)
            .unwrap_or(defaults.shininess),
        pbr,
        pbr_maps,
        ..defaults
    })
}

/// Finds an MTL texture statement's file: `None` for no statement.
type TextureLookup<'a> = dyn Fn(Option<&TextureRef>, &str) -> Result<Option<TextureSource>> + 'a;

/// The MTL PBR extension's factors and maps: `Pr` and `Pm` (1 where only a map is given;
/// else roughness from `Ns`, metallic 0), `map_Pr` and `map_Pm` packed into one map, `Ke`
/// times `map_Ke` (white where only the map is given).
fn pbr_from_mtl(
    mtl: &MtlMaterial,
    texture: &TextureLookup<'_>,
) -> Result<(Option<PbrFactors>, crate::scene::PbrMaps)> {
    let map = |reference: Option<&TextureRef>, keyword: &str| {
        Ok::<_, Error>(texture(reference, keyword)?.map(crate::scene::MapRef::new))
    };
    let maps = crate::scene::PbrMaps {
        roughness: map(mtl.roughness_texture.as_ref(), "map_Pr")?,
        metallic: map(mtl.metallic_texture.as_ref(), "map_Pm")?,
        emissive: map(mtl.emissive_texture.as_ref(), "map_Ke")?,
        ..crate::scene::PbrMaps::default()
    };
    let shininess = mtl
        .shininess
        .filter(|s| *s > 0.0)
        .unwrap_or(MaterialDesc::default().shininess);
    let factors = PbrFactors {
        metallic: mtl
            .metallic
            .unwrap_or(if maps.metallic.is_some() { 1.0 } else { 0.0 }),
        roughness: mtl.roughness.unwrap_or(if maps.roughness.is_some() {
            1.0
        } else {
            PbrFactors::from_blinn_phong(shininess).roughness
        }),
        emissive: mtl.emissive.unwrap_or(if maps.emissive.is_some() {
            [1.0; 3]
        } else {
            [0.0; 3]
        }),
    };
    Ok((Some(factors), maps))
}

#[cfg(test)]
mod tests {
    #[test]
    fn materials_of_the_same_content_draw_as_one() {
        // "light" differs from "white" only in what relief does not read (Ka), as in the
        // Cornell box of tinyobjloader's models.
        let mtl =
            "newmtl white\nKd 1 1 1\nnewmtl red\nKd 1 0 0\nnewmtl light\nKa 20 20 20\nKd 1 1 1\n";
        let quad = |x: i32, material: &str| {
            format!(
                "usemtl {material}\nv {x} 0 0\nv {} 0 0\nv {} 1 0\nv {x} 1 0\nf -4 -3 -2 -1\n",
                x + 1,
                x + 1
            )
        };
        let obj = format!(
            "mtllib m.mtl\n{}{}{}",
            quad(0, "white"),
            quad(2, "red"),
            quad(4, "light")
        );
        let files = [("m.mtl", mtl.as_bytes())];
        let loaded =
            super::super::load_obj_in_memory(std::path::Path::new("m.obj"), obj.as_bytes(), &files)
                .expect("load");
        assert_eq!(loaded.materials.len(), 2, "{:?}", loaded.materials);
        let sizes: Vec<_> = loaded.parts.iter().map(|p| p.indices.len()).collect();
        assert_eq!(
            sizes,
            [12, 6],
            "white and light in one part, red in another"
        );
        assert_eq!(loaded.materials[1].base_color, [1.0, 0.0, 0.0]);
    }
}
