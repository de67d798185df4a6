//! Wavefront OBJ and MTL loading into a [`Mesh`] with one index range per material.
//!
//! The OBJ text is checked and normalised first (`obj_text`: line numbers in every error,
//! attributes one per corner, vertex data before faces), the MTL libraries are parsed here
//! (`mtl`), and tobj then triangulates and packs the normalised text, whose one `mtllib` this
//! loader answers with the parsed materials. Inputs are read only from regular files and
//! only up to their caps ([`InputLimits`]).

use std::{
    io::{BufReader, Cursor},
    path::{Path, PathBuf},
};

use materials::{distinct_materials, parts_by_material};

use super::{
    files::{looks_like, read_capped, shown, InputKind, InputLimits},
    material::{MaterialDesc, TextureSource},
    mesh::{Mesh, Triangles},
    mtl::{parse_mtl, MtlMaterial},
    obj_text::{normalize, MATERIALS_LIBRARY},
};
use crate::error::{Error, Result};

mod materials;

/// A loaded OBJ: its geometry merged into one mesh with one index range per material, its
/// materials, and what was skipped.
#[derive(Debug)]
pub struct LoadedObj {
    pub mesh: Mesh,
    /// The materials the faces use, in the order of `parts`; one default material when the
    /// file names none.
    pub materials: Vec<MaterialDesc>,
    /// Each material's triangles: consecutive ranges of `mesh.indices`, together all of them.
    pub parts: Vec<MeshPart>,
    /// Things that did not stop loading (a missing MTL), one per line.
    pub warnings: Vec<String>,
}

/// The triangles of a mesh drawn with one material.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MeshPart {
    /// Index into `LoadedObj::materials`.
    pub material: usize,
    /// A range of the mesh's indices (a whole number of triangles).
    pub indices: std::ops::Range<u32>,
}

/// Reads files for the loader; the embedded default scene and in-memory loads supply their own.
pub(crate) trait FileSource {
    fn read(&self, path: &Path, kind: InputKind) -> Result<Vec<u8>>;
    fn texture(&self, path: PathBuf) -> TextureSource;
    /// Whether a texture the MTL names is there (checked at load, so that the error can name
    /// the MTL line that asked for it).
    fn has_texture(&self, path: &Path) -> bool;
}

struct Disk(InputLimits);

impl FileSource for Disk {
    fn read(&self, path: &Path, kind: InputKind) -> Result<Vec<u8>> {
        read_capped(path, kind, &self.0)
    }
    fn texture(&self, path: PathBuf) -> TextureSource {
        TextureSource::File(path)
    }
    fn has_texture(&self, path: &Path) -> bool {
        path.is_file()
    }
}

/// Loads an OBJ file, its MTL libraries and the texture paths they name (relative to each
/// MTL), with the default [`InputLimits`].
///
/// # Errors
/// [`Error::Io`] when a file cannot be read, [`Error::Mesh`] naming the file and line when
/// the OBJ or an MTL is malformed or the OBJ has no triangles, [`Error::Texture`] naming the
/// MTL line of a missing texture, [`Error::InvalidInput`] for a file over its cap or not a
/// regular file. A missing MTL is a warning.
pub fn load_obj(path: &Path) -> Result<LoadedObj> {
    load_obj_with(path, &InputLimits::default())
}

/// [`load_obj`] with other caps on the files' sizes.
///
/// # Errors
/// As [`load_obj`].
pub fn load_obj_with(path: &Path, limits: &InputLimits) -> Result<LoadedObj> {
    load_obj_from(path, &Disk(*limits))
}

/// Loads OBJ text held in memory; `path` names it in messages and anchors relative MTL paths
/// (which are read from disk).
///
/// # Errors
/// As [`load_obj`].
pub fn load_obj_bytes(path: &Path, bytes: &[u8]) -> Result<LoadedObj> {
    load_obj_in_memory(path, bytes, &[])
}

/// Loads an OBJ and the files it names all from memory: `files` maps names (as the OBJ and
/// MTL write them, relative to `path`'s directory) to contents; names not among them are
/// read from disk. For fuzzing and tests.
///
/// # Errors
/// As [`load_obj`].
pub fn load_obj_in_memory(path: &Path, obj: &[u8], files: &[(&str, &[u8])]) -> Result<LoadedObj> {
    struct InMemory<'a> {
        path: &'a Path,
        obj: &'a [u8],
        files: &'a [(&'a str, &'a [u8])],
    }
    impl InMemory<'_> {
        fn find(&self, path: &Path) -> Option<&[u8]> {
            let dir = self.path.parent().unwrap_or(Path::new(""));
            self.files
                .iter()
                .find(|(name, _)| dir.join(name) == path)
                .map(|(_, bytes)| *bytes)
        }
    }
    impl FileSource for InMemory<'_> {
        fn read(&self, path: &Path, kind: InputKind) -> Result<Vec<u8>> {
            if path == self.path {
                return Ok(self.obj.to_vec());
            }
            match self.find(path) {
                Some(bytes) => Ok(bytes.to_vec()),
                None => read_capped(path, kind, &InputLimits::default()),
            }
        }
        fn texture(&self, path: PathBuf) -> TextureSource {
            match self.find(&path) {
                Some(bytes) => TextureSource::Memory {
                    name: path.display().to_string(),
                    bytes: bytes.to_vec().into(),
                },
                None => TextureSource::File(path),
            }
        }
        fn has_texture(&self, path: &Path) -> bool {
            self.find(path).is_some() || path.is_file()
        }
    }
    load_obj_from(path, &InMemory { path, obj, files })
}

/// Loads an OBJ whose text was already read (to tell its format from its content); the
/// files it names are read from disk within `limits`.
pub(crate) fn load_obj_bytes_with(
    path: &Path,
    bytes: &[u8],
    limits: &InputLimits,
) -> Result<LoadedObj> {
    struct Preloaded<'a> {
        path: &'a Path,
        bytes: &'a [u8],
        disk: Disk,
    }
    impl FileSource for Preloaded<'_> {
        fn read(&self, path: &Path, kind: InputKind) -> Result<Vec<u8>> {
            if path == self.path {
                return Ok(self.bytes.to_vec());
            }
            self.disk.read(path, kind)
        }
        fn texture(&self, path: PathBuf) -> TextureSource {
            self.disk.texture(path)
        }
        fn has_texture(&self, path: &Path) -> bool {
            self.disk.has_texture(path)
        }
    }
    load_obj_from(
        path,
        &Preloaded {
            path,
            bytes,
            disk: Disk(*limits),
        },
    )
}

/// One material as loaded: its library's directory (textures are relative to it) and name.
struct Library {
    path: PathBuf,
    materials: Vec<MtlMaterial>,
}

pub(crate) fn load_obj_from(path: &Path, files: &dyn FileSource) -> Result<LoadedObj> {
    let bytes = files.read(path, InputKind::Obj)?;
    let mesh_error = |message: String| Error::Mesh {
        path: shown(path),
        message,
    };
    if let Some(kind) = looks_like(&bytes) {
        return Err(mesh_error(format!("is {kind}, not an OBJ file")));
    }
    let normalized = normalize(path, &bytes)?;
    drop(bytes);
    let mut warnings = normalized.warnings;
    let libraries = read_libraries(path, &normalized.mtllibs, files, &mut warnings)?;
    // Every material by name, the first definition winning (as tinyobjloader does).
    let mut all: Vec<(&Library, &MtlMaterial)> = Vec::new();
    for library in &libraries {
        for material in &library.materials {
            if !all.iter().any(|(_, m)| m.name == material.name) {
                all.push((library, material));
            }
        }
    }
    for (name, line) in &normalized.usemtl {
        if !all.iter().any(|(_, m)| &m.name == name) {
            warnings.push(format!(
                "{}: line {line}: usemtl {name:?} names a material no library defines; drawn with the default material",
                shown(path).display()
            ));
        }
    }
    let models = parse_normalized(path, &normalized.text, &all)?;
    // Group the faces by material (tobj starts a model at each `usemtl`), so that each
    // material is one range of indices and one draw.
    let mut ids: Vec<Option<usize>> = models
        .iter()
        .filter(|m| !m.mesh.indices.is_empty())
        .map(|m| m.mesh.material_id)
        .collect();
    ids.sort_unstable_by_key(|id| id.map_or(usize::MAX, |i| i));
    ids.dedup();
    let (descs, group_of) = distinct_materials(&ids, &all, files)?;
    let mut groups: Vec<Vec<&tobj::Model>> = vec![Vec::new(); descs.len()];
    for model in &models {
        if let Some(&group) = group_of.get(&model.mesh.material_id) {
            groups[group].push(model);
        }
    }
    let (mesh, group_sizes, dropped) = merge_models(&groups).map_err(mesh_error)?;
    check_bounds(&mesh).map_err(mesh_error)?;
    if dropped.duplicates + dropped.degenerate > 0 {
        warnings.push(format!(
            "{}: {} duplicated and {} zero-area triangles dropped",
            shown(path).display(),
            dropped.duplicates,
            dropped.degenerate
        ));
    }
    let (materials, parts) = parts_by_material(path, descs, &group_sizes)?;
    Ok(LoadedObj {
        mesh,
        materials,
        parts,
        warnings,
    })
}

/// The material libraries the OBJ names, read and parsed; a missing one is a warning.
fn read_libraries(
    path: &Path,
    mtllibs: &[(String, usize)],
    files: &dyn FileSource,
    warnings: &mut Vec<String>,
) -> Result<Vec<Library>> {
    let base = path.parent().unwrap_or(Path::new("")).to_owned();
    let mut libraries = Vec::new();
    for (name, line) in mtllibs {
        let mtl_path = base.join(name);
        match files.read(&mtl_path, InputKind::Mtl) {
            Ok(text) => {
                let (materials, mtl_warnings) = parse_mtl(&mtl_path, &text)?;
                warnings.extend(mtl_warnings);
                libraries.push(Library {
                    path: mtl_path,
                    materials,
                });
            }
            Err(Error::Io { cause, .. }) if cause.kind() == std::io::ErrorKind::NotFound => {
                warnings.push(format!(
                    "{}: line {line}: material library {} not found; rendering without it",
                    shown(path).display(),
                    shown(&mtl_path).display()
                ));
            }
            Err(e) => return Err(e),
        }
    }
    Ok(libraries)
}

/// The normalised OBJ text through tobj, with the materials by name.
fn parse_normalized(
    path: &Path,
    text: &str,
    all: &[(&Library, &MtlMaterial)],
) -> Result<Vec<tobj::Model>> {
    let tobj_materials: Vec<tobj::Material> = all
        .iter()
        .map(|(_, m)| tobj::Material {
            name: m.name.clone(),
            ..tobj::Material::default()
        })
        .collect();
    let load_mtl = |name: &Path| -> tobj::MTLLoadResult {
        if name == Path::new(MATERIALS_LIBRARY) {
            let names = all
                .iter()
                .enumerate()
                .map(|(i, (_, m))| (m.name.clone(), i));
            Ok((tobj_materials.clone(), names.collect()))
        } else {
            Err(tobj::LoadError::OpenFileFailed)
        }
    };
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    // The normalised text has only statements checked above; a tobj panic would be a bug of
    // ours, but it must not reach the user as one.
    let loaded = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        tobj::load_obj_buf(
            &mut BufReader::new(Cursor::new(text.as_bytes())),
            &options,
            load_mtl,
        )
    }))
    .map_err(|_| Error::Internal(format!("{}: the OBJ parser failed", shown(path).display())))?;
    let (models, _) = loaded.map_err(|e| Error::Mesh {
        path: shown(path),
        message: format!("malformed OBJ: {e}"),
    })?;
    Ok(models)
}

/// The mesh must fit the camera's arithmetic: its coordinates squared stay finite in f32.
fn check_bounds(mesh: &Mesh) -> std::result::Result<(), String> {
    const LARGEST: f32 = 1e15;
    let (min, max) = mesh.bounds();
    if min.abs().max_element() > LARGEST || max.abs().max_element() > LARGEST {
        return Err(format!(
            "the mesh's bounds ({min} to {max}) are too large to frame; relief takes coordinates up to {LARGEST:e}"
        ));
    }
    Ok(())
}

/// Triangles dropped while merging: they draw nothing (zero area) or nothing more (an exact
/// copy of an earlier triangle of the same material), and many copies sharing edges make
/// tangent generation slow.
#[derive(Default)]
struct Dropped {
    duplicates: usize,
    degenerate: usize,
}

/// A triangle's corners as bits, rotated so that the smallest corner comes first: equal
/// for the same triangle with the same winding, whichever corner it starts at.
fn triangle_key(corners: [[u32; 8]; 3]) -> [[u32; 8]; 3] {
    let first = (0..3).min_by_key(|&i| corners[i]).unwrap_or(0);
    [0, 1, 2].map(|k| corners[(first + k) % 3])
}

/// Concatenates each group's triangles (group by group, each group one material), dropping
/// zero-area and duplicated triangles; returns the mesh and each group's corner count.
/// Normals are kept only if every model has them.
fn merge_models(
    groups: &[Vec<&tobj::Model>],
) -> std::result::Result<(Mesh, Vec<usize>, Dropped), String> {
    let all_have_normals = groups.iter().flatten().all(|m| !m.mesh.normals.is_empty());
    let mut triangles = Triangles {
        normals: all_have_normals.then(Vec::new),
        ..Default::default()
    };
    let mut dropped = Dropped::default();
    let mut sizes = Vec::with_capacity(groups.len());
    for group in groups {
        let start = triangles.positions.len();
        let mut seen = std::collections::HashSet::new();
        for model in group {
            let mesh = &model.mesh;
            for triangle in mesh.indices.chunks_exact(3) {
                let mut corners = [([0.0f32; 3], [0.0f32; 3], [0.0f32; 2]); 3];
                for (corner, &index) in corners.iter_mut().zip(triangle) {
                    let i = index as usize;
                    let position = triple(&mesh.positions, i).ok_or("face index out of range")?;
                    if position.iter().any(|c| !c.is_finite()) {
                        return Err(format!("vertex {} has a non-finite coordinate", i + 1));
                    }
                    // A face without normal indices in a file that has normals: a zero
                    // normal, repaired to the face normal by Mesh::from_triangles.
                    let normal = triple(&mesh.normals, i).unwrap_or([0.0; 3]);
                    let uv = match mesh.texcoords.get(2 * i..2 * i + 2) {
                        Some(uv) => [uv[0], uv[1]],
                        None => [0.0, 0.0],
                    };
                    *corner = (position, normal, uv);
                }
                let [a, b, c] = corners.map(|(p, _, _)| glam::Vec3::from(p));
                if (b - a).cross(c - a).length_squared() == 0.0 {
                    dropped.degenerate += 1;
                    continue;
                }
                let bits = corners.map(|(p, n, uv)| {
                    let mut key = [0u32; 8];
                    for (slot, v) in key.iter_mut().zip(p.iter().chain(&n).chain(&uv)) {
                        *slot = (v + 0.0).to_bits();
                    }
                    key
                });
                if !seen.insert(triangle_key(bits)) {
                    dropped.duplicates += 1;
                    continue;
                }
                for (position, normal, uv) in corners {
                    triangles.positions.push(position);
                    if let Some(normals) = &mut triangles.normals {
                        normals.push(normal);
                    }
                    triangles.uvs.push(uv);
                }
            }
        }
        sizes.push(triangles.positions.len() - start);
    }
    if triangles.positions.is_empty() {
        return Err(format!(
            "no triangles: every face has zero area ({} dropped)",
            dropped.degenerate + dropped.duplicates
        ));
    }
    Ok((Mesh::from_triangles(&triangles), sizes, dropped))
}

fn triple(values: &[f32], i: usize) -> Option<[f32; 3]> {
    values.get(3 * i..3 * i + 3).map(|v| [v[0], v[1], v[2]])
}
