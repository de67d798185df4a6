//! Primitives built into meshes: attributes read and checked, indices turned into a
//! triangle list, and the vertices assembled with the file's tangents or generated ones.

use ::gltf::mesh::{Mode, Reader};
use glam::Vec3;

use super::{
    accessors::{check_attribute, check_indices},
    Failure, Loader,
};
use crate::scene::{
    material::UvSet,
    mesh::{Mesh, Vertex},
};

impl Loader<'_> {
    /// The model's mesh for a primitive, built the first time a node draws it; `None` for a
    /// primitive that draws no triangles (points, lines).
    pub(super) fn primitive_mesh(
        &mut self,
        mesh: &::gltf::Mesh<'_>,
        primitive: &::gltf::Primitive<'_>,
    ) -> std::result::Result<Option<usize>, Failure> {
        let key = (mesh.index(), primitive.index());
        if let Some(index) = self.meshes.get(&key) {
            return Ok(*index);
        }
        let what = format!("meshes[{}].primitives[{}]", key.0, key.1);
        let built = match primitive.mode() {
            Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan => {
                let material = primitive
                    .material()
                    .index()
                    .and_then(|m| self.model.materials.get(m));
                let tangent_set = material.map_or(UvSet::First, |m| m.normal_uv);
                let mesh = self.build_mesh(primitive, tangent_set, &what)?;
                self.model.meshes.push(mesh);
                Some(self.model.meshes.len() - 1)
            }
            mode => {
                self.warn(format!("{what}: mode {mode:?} draws no triangles; skipped"));
                None
            }
        };
        self.meshes.insert(key, built);
        Ok(built)
    }

    fn build_mesh(
        &self,
        primitive: &::gltf::Primitive<'_>,
        tangent_set: UvSet,
        what: &str,
    ) -> std::result::Result<Mesh, Failure> {
        for (semantic, accessor) in primitive.attributes() {
            check_attribute(&semantic, &accessor, what)?;
        }
        if let Some(indices) = primitive.indices() {
            check_indices(&indices, what)?;
        }
        let reader = primitive.reader(|buffer| self.buffers.get(buffer.index()).map(Vec::as_slice));
        let attributes = read_attributes(&reader, primitive, what)?;
        let triangles =
            self.read_triangles(&reader, primitive, attributes.positions.len(), what)?;
        Ok(assemble(attributes, triangles, tangent_set))
    }

    /// The primitive's triangles as a list of indices below `vertex_count`, counted against
    /// the cap on triangle corners over every mesh.
    fn read_triangles<'a, 's, F>(
        &self,
        reader: &Reader<'a, 's, F>,
        primitive: &::gltf::Primitive<'_>,
        vertex_count: usize,
        what: &str,
    ) -> std::result::Result<Vec<u32>, Failure>
    where
        F: Clone + Fn(::gltf::Buffer<'a>) -> Option<&'s [u8]>,
    {
        let missing = |part: &str| format!("{what}: cannot read {part}");
        let list: Vec<u32> = match reader.read_indices() {
            Some(indices) => indices.into_u32().collect(),
            None => (0..vertex_count as u32).collect(),
        };
        if primitive.indices().is_some() && list.is_empty() {
            return Err(missing("its indices"));
        }
        if let Some(bad) = list.iter().find(|&&i| i as usize >= vertex_count) {
            return Err(format!(
                "{what}: index {bad} is past the {vertex_count} vertices"
            ));
        }
        let triangles = triangle_list(&list, primitive.mode());
        let most = (self.options.limits.obj_bytes / 16).max(1);
        let corners = self.corners.get() + triangles.len() as u64;
        if corners > most {
            return Err(format!(
                "{what}: the meshes reach {corners} triangle corners in all, over the limit of {most} (--max-obj-mib raises it)"
            ));
        }
        self.corners.set(corners);
        Ok(triangles)
    }
}

/// A primitive's vertex attributes, read and checked: finite, normals of some length, every
/// one with POSITION's count.
struct Attributes {
    positions: Vec<[f32; 3]>,
    normals: Option<Vec<[f32; 3]>>,
    tangents: Option<Vec<[f32; 4]>>,
    uvs0: Option<Vec<[f32; 2]>>,
    uvs1: Option<Vec<[f32; 2]>>,
}

/// The primitive's positions, all finite.
fn read_positions<'a, 's, F>(
    reader: &Reader<'a, 's, F>,
    primitive: &::gltf::Primitive<'_>,
    what: &str,
) -> std::result::Result<Vec<[f32; 3]>, Failure>
where
    F: Clone + Fn(::gltf::Buffer<'a>) -> Option<&'s [u8]>,
{
    let positions: Vec<[f32; 3]> = match reader.read_positions() {
        Some(positions) => positions.collect(),
        None if primitive.get(&::gltf::Semantic::Positions).is_some() => {
            return Err(format!("{what}: POSITION has no bufferView (all zeros)"))
        }
        None => return Err(format!("{what} has no POSITION")),
    };
    if positions.iter().flatten().any(|c| !c.is_finite()) {
        return Err(format!("{what}: POSITION holds a value that is not finite"));
    }
    Ok(positions)
}

fn read_attributes<'a, 's, F>(
    reader: &Reader<'a, 's, F>,
    primitive: &::gltf::Primitive<'_>,
    what: &str,
) -> std::result::Result<Attributes, Failure>
where
    F: Clone + Fn(::gltf::Buffer<'a>) -> Option<&'s [u8]>,
{
    let positions = read_positions(reader, primitive, what)?;
    let vertex_count = positions.len();
    let same_count = |name: &str, len: usize| {
        if len == vertex_count {
            Ok(())
        } else {
            Err(format!(
                "{what}: {name} has {len} elements, POSITION {vertex_count}"
            ))
        }
    };
    let normals: Option<Vec<[f32; 3]>> = reader.read_normals().map(Iterator::collect);
    let tangents: Option<Vec<[f32; 4]>> = reader.read_tangents().map(Iterator::collect);
    if let Some(normals) = &normals {
        if !normals.iter().flatten().all(|c| c.is_finite())
            || normals
                .iter()
                .any(|n| Vec3::from(*n).length_squared() < 1e-12)
        {
            return Err(format!(
                "{what}: NORMAL holds a value that is not finite or has no length"
            ));
        }
    }
    if tangents
        .as_ref()
        .is_some_and(|t| !t.iter().flatten().all(|c| c.is_finite()))
    {
        return Err(format!("{what}: TANGENT holds a value that is not finite"));
    }
    // glTF's v runs down the image; relief's (OBJ's) up.
    let read_uvs = |set: u32| -> Option<Vec<[f32; 2]>> {
        reader
            .read_tex_coords(set)
            .map(|uvs| uvs.into_f32().map(|[u, v]| [u, 1.0 - v]).collect())
    };
    let uvs0 = read_uvs(0);
    let uvs1 = read_uvs(1);
    for (set, uvs) in [(0, &uvs0), (1, &uvs1)] {
        if uvs
            .as_ref()
            .is_some_and(|uvs| !uvs.iter().flatten().all(|c| c.is_finite()))
        {
            return Err(format!(
                "{what}: TEXCOORD_{set} holds a value that is not finite"
            ));
        }
    }
    for (name, len) in [
        ("NORMAL", normals.as_ref().map(Vec::len)),
        ("TANGENT", tangents.as_ref().map(Vec::len)),
        ("TEXCOORD_0", uvs0.as_ref().map(Vec::len)),
        ("TEXCOORD_1", uvs1.as_ref().map(Vec::len)),
    ] {
        if let Some(len) = len {
            same_count(name, len)?;
        }
    }
    Ok(Attributes {
        positions,
        normals,
        tangents,
        uvs0,
        uvs1,
    })
}

/// The mesh: the file's vertices as they are when it supplies normals and tangents, else
/// corners with flat normals where it has none and tangents generated for `tangent_set`.
fn assemble(attributes: Attributes, triangles: Vec<u32>, tangent_set: UvSet) -> Mesh {
    let Attributes {
        positions,
        normals,
        tangents,
        uvs0,
        uvs1,
    } = attributes;
    let vertex_count = positions.len();
    let zeros = vec![[0.0f32; 2]; vertex_count];
    let uvs0 = uvs0.unwrap_or_else(|| zeros.clone());
    let uvs1 = uvs1.unwrap_or(zeros);
    if let (Some(normals), Some(tangents)) = (&normals, &tangents) {
        // Supplied tangents are used as given: the map was baked against them.
        let vertices = (0..vertex_count)
            .map(|i| {
                let [x, y, z, w] = tangents[i];
                Vertex {
                    position: positions[i],
                    normal: normals[i],
                    uv: uvs0[i],
                    tangent: [x, y, z, if w < 0.0 { -1.0 } else { 1.0 }],
                    uv1: uvs1[i],
                }
            })
            .collect();
        return Mesh {
            vertices,
            indices: triangles,
        };
    }
    let corner = |values: &Vec<[f32; 2]>| -> Vec<[f32; 2]> {
        triangles.iter().map(|&i| values[i as usize]).collect()
    };
    let corner_positions: Vec<[f32; 3]> =
        triangles.iter().map(|&i| positions[i as usize]).collect();
    let corner_normals = match &normals {
        Some(normals) => triangles.iter().map(|&i| normals[i as usize]).collect(),
        // No normals: flat ones, and any tangents ignored (glTF 2.0, "Meshes").
        None => corner_positions
            .chunks_exact(3)
            .flat_map(|t| {
                let [a, b, c] = [t[0], t[1], t[2]].map(Vec3::from);
                [(b - a).cross(c - a).normalize_or_zero().to_array(); 3]
            })
            .collect(),
    };
    Mesh::from_corners(
        &corner_positions,
        corner_normals,
        (&corner(&uvs0), &corner(&uvs1)),
        tangent_set,
    )
}

/// Triangles as a list, from a list, a strip or a fan (glTF 2.0, "Topology Types").
pub(super) fn triangle_list(indices: &[u32], mode: Mode) -> Vec<u32> {
    let n = indices.len();
    match mode {
        Mode::TriangleStrip => (0..n.saturating_sub(2))
            .flat_map(|i| {
                let odd = i % 2;
                [indices[i], indices[i + 1 + odd], indices[i + 2 - odd]]
            })
            .collect(),
        Mode::TriangleFan => (0..n.saturating_sub(2))
            .flat_map(|i| [indices[i + 1], indices[i + 2], indices[0]])
            .collect(),
        _ => indices[..n / 3 * 3].to_vec(),
    }
}
