//! Wavefront OBJ and MTL loading through tobj, into a [`Mesh`] and a [`MaterialDesc`].
//!
//! What tobj leaves to its caller (measured, see shared/design/testing.md): texture options stay
//! in MTL file names (`-bm 1.0 bump.png`), `norm` lands in `unknown_param`, a missing MTL comes
//! back as an `Err` beside good models, and debug builds can panic on some malformed indices.
//! All four are handled here.

use std::{
    cell::RefCell,
    io::{BufReader, Cursor},
    panic::{catch_unwind, AssertUnwindSafe},
    path::{Path, PathBuf},
};

use super::{
    material::{MaterialDesc, TextureSource},
    mesh::{Mesh, Triangles},
};
use crate::error::{Error, Result};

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

impl LoadedObj {
    /// One draw per part, given the uploaded mesh and materials (in `materials`' order).
    pub fn draws(
        &self,
        mesh: crate::MeshHandle,
        materials: &[crate::MaterialHandle],
    ) -> Vec<crate::Draw> {
        self.parts
            .iter()
            .filter_map(|part| {
                Some(crate::Draw {
                    indices: Some(part.indices.clone()),
                    ..crate::Draw::new(mesh, *materials.get(part.material)?)
                })
            })
            .collect()
    }
}

/// Reads files for the loader; the embedded default scene supplies its own.
pub(crate) trait FileSource {
    fn read(&self, path: &Path) -> std::io::Result<Vec<u8>>;
    fn texture(&self, path: PathBuf) -> TextureSource;
}

struct Disk;

impl FileSource for Disk {
    fn read(&self, path: &Path) -> std::io::Result<Vec<u8>> {
        std::fs::read(path)
    }
    fn texture(&self, path: PathBuf) -> TextureSource {
        TextureSource::File(path)
    }
}

/// Loads an OBJ file, its MTL and the texture paths the MTL names (relative to the MTL).
///
/// # Errors
/// [`Error::Io`] when the file cannot be read, [`Error::Mesh`] when it is malformed or has no
/// triangles, or when its MTL exists but cannot be read or parsed. A missing MTL is a warning.
pub fn load_obj(path: &Path) -> Result<LoadedObj> {
    load_obj_from(path, &Disk)
}

/// Loads OBJ text held in memory; `path` names it in messages and anchors relative MTL paths
/// (which are read from disk).
///
/// # Errors
/// As [`load_obj`].
pub fn load_obj_bytes(path: &Path, bytes: &[u8]) -> Result<LoadedObj> {
    struct InMemory<'a> {
        path: &'a Path,
        bytes: &'a [u8],
    }
    impl FileSource for InMemory<'_> {
        fn read(&self, path: &Path) -> std::io::Result<Vec<u8>> {
            if path == self.path {
                Ok(self.bytes.to_vec())
            } else {
                std::fs::read(path)
            }
        }
        fn texture(&self, path: PathBuf) -> TextureSource {
            TextureSource::File(path)
        }
    }
    load_obj_from(path, &InMemory { path, bytes })
}

pub(crate) fn load_obj_from(path: &Path, files: &dyn FileSource) -> Result<LoadedObj> {
    let bytes = files.read(path).map_err(|source| Error::Io {
        path: path.to_owned(),
        cause: source,
    })?;
    let mesh_error = |message: String| Error::Mesh {
        path: path.to_owned(),
        message,
    };
    check_face_indices(&bytes).map_err(mesh_error)?;
    let base = path.parent().unwrap_or(Path::new("")).to_owned();
    let warnings = RefCell::new(Vec::new());
    let mtl_failure: RefCell<Option<Error>> = RefCell::new(None);
    let mtl_dir = RefCell::new(base.clone());
    let load_mtl = |name: &Path| -> tobj::MTLLoadResult {
        let mtl_path = base.join(name);
        match files.read(&mtl_path) {
            Ok(text) => {
                let parsed = tobj::load_mtl_buf(&mut BufReader::new(Cursor::new(text)));
                match &parsed {
                    Ok(_) => *mtl_dir.borrow_mut() = mtl_path.parent().unwrap_or(&base).to_owned(),
                    Err(e) => {
                        mtl_failure.borrow_mut().get_or_insert(Error::Mesh {
                            path: mtl_path.clone(),
                            message: format!("malformed MTL: {e}"),
                        });
                    }
                }
                parsed
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                warnings.borrow_mut().push(format!(
                    "{}: material library not found; rendering without it",
                    mtl_path.display()
                ));
                Err(tobj::LoadError::OpenFileFailed)
            }
            Err(source) => {
                mtl_failure.borrow_mut().get_or_insert(Error::Io {
                    path: mtl_path.clone(),
                    cause: source,
                });
                Err(tobj::LoadError::OpenFileFailed)
            }
        }
    };
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    // tobj 4.0.5 overflows on some malformed face indices (`f 3/-13/1`) and panics in debug
    // builds; that is malformed input, not a bug of ours, so it becomes an error here.
    let loaded = catch_unwind(AssertUnwindSafe(|| {
        tobj::load_obj_buf(&mut BufReader::new(Cursor::new(&bytes)), &options, load_mtl)
    }))
    .map_err(|_| mesh_error("malformed OBJ (the parser failed on its face indices)".into()))?;
    let (models, materials) = loaded.map_err(|e| mesh_error(format!("malformed OBJ: {e}")))?;
    if let Some(error) = mtl_failure.into_inner() {
        return Err(error);
    }
    let mut warnings = warnings.into_inner();
    let materials = materials.unwrap_or_default();

    // Group the faces by material (tobj starts a model at each `usemtl`), so that each
    // material is one range of indices and one draw.
    let mut ids: Vec<Option<usize>> = models.iter().map(|m| m.mesh.material_id).collect();
    ids.sort_unstable_by_key(|id| id.map_or(usize::MAX, |i| i));
    ids.dedup();
    let mut grouped: Vec<&tobj::Model> = Vec::with_capacity(models.len());
    let mut group_sizes = Vec::with_capacity(ids.len());
    for id in &ids {
        let group: Vec<&tobj::Model> = models
            .iter()
            .filter(|m| m.mesh.material_id == *id)
            .collect();
        group_sizes.push(
            group
                .iter()
                .map(|m| m.mesh.indices.len() / 3 * 3)
                .sum::<usize>(),
        );
        grouped.extend(group);
    }
    let mesh = merge_models(&grouped).map_err(mesh_error)?;
    let mtl_dir = mtl_dir.into_inner();
    let mut parts = Vec::with_capacity(ids.len());
    let mut loaded_materials = Vec::with_capacity(ids.len());
    let mut start = 0u32;
    for (id, size) in ids.iter().zip(group_sizes) {
        let size = u32::try_from(size).map_err(|_| mesh_error("over 2^32 face corners".into()))?;
        if size == 0 {
            continue;
        }
        let material = match id.and_then(|id| materials.get(id)) {
            Some(mtl) => material_from_mtl(mtl, &mtl_dir, files, &mut warnings),
            None => MaterialDesc::default(),
        };
        parts.push(MeshPart {
            material: loaded_materials.len(),
            indices: start..start + size,
        });
        loaded_materials.push(material);
        start += size;
    }
    Ok(LoadedObj {
        mesh,
        materials: loaded_materials,
        parts,
        warnings,
    })
}

/// Checks that every face index refers to a `v`, `vt` or `vn` defined before it (OBJ indices
/// are 1-based; negative ones count back from the last). tobj 4.0.5 does this too, but its
/// arithmetic on out-of-range relative indices overflows first and panics in debug builds.
fn check_face_indices(bytes: &[u8]) -> std::result::Result<(), String> {
    let mut counts = [0i64; 3]; // v, vt, vn
    for (number, line) in bytes.split(|&b| b == b'\n').enumerate() {
        let line = String::from_utf8_lossy(line);
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => counts[0] += 1,
            Some("vt") => counts[1] += 1,
            Some("vn") => counts[2] += 1,
            Some("f") => {
                for corner in words {
                    for (kind, index) in corner.split('/').enumerate().take(3) {
                        if index.is_empty() {
                            continue;
                        }
                        let Ok(index) = index.parse::<i64>() else {
                            return Err(format!(
                                "line {}: face index {index:?} is not a number",
                                number + 1
                            ));
                        };
                        let count = counts[kind];
                        if index == 0 || index > count || index < -count {
                            let what = ["vertex", "texture coordinate", "normal"][kind];
                            return Err(format!(
                                "line {}: {what} index {index} is out of range ({count} defined before it)",
                                number + 1
                            ));
                        }
                    }
                }
            }
            _ => {}
        }
    }
    Ok(())
}

/// Concatenates every model's triangles; normals are kept only if every model has them.
fn merge_models(models: &[&tobj::Model]) -> std::result::Result<Mesh, String> {
    let all_have_normals = models.iter().all(|m| !m.mesh.normals.is_empty());
    let mut triangles = Triangles {
        normals: all_have_normals.then(Vec::new),
        ..Default::default()
    };
    for model in models {
        let mesh = &model.mesh;
        let triangle_indices = &mesh.indices[..mesh.indices.len() / 3 * 3];
        for &index in triangle_indices {
            let i = index as usize;
            let position = triple(&mesh.positions, i).ok_or("face index out of range")?;
            if position.iter().any(|c| !c.is_finite()) {
                return Err(format!("vertex {} has a non-finite coordinate", i + 1));
            }
            triangles.positions.push(position);
            if let Some(normals) = &mut triangles.normals {
                // A face without normal indices in a file that has normals: a zero normal,
                // repaired to the face normal by Mesh::from_triangles.
                normals.push(triple(&mesh.normals, i).unwrap_or([0.0; 3]));
            }
            let uv = match mesh.texcoords.get(2 * i..2 * i + 2) {
                Some(uv) => [uv[0], uv[1]],
                None => [0.0, 0.0],
            };
            triangles.uvs.push(uv);
        }
    }
    if triangles.positions.is_empty() {
        return Err("no triangles (no faces, or only points and lines)".into());
    }
    Ok(Mesh::from_triangles(&triangles))
}

fn triple(values: &[f32], i: usize) -> Option<[f32; 3]> {
    values.get(3 * i..3 * i + 3).map(|v| [v[0], v[1], v[2]])
}

fn material_from_mtl(
    mtl: &tobj::Material,
    dir: &Path,
    files: &dyn FileSource,
    warnings: &mut Vec<String>,
) -> MaterialDesc {
    let mut texture = |spec: Option<&String>| -> Option<TextureSource> {
        let spec = spec?;
        match texture_file_name(spec) {
            Some(name) => Some(files.texture(dir.join(name))),
            None => {
                warnings.push(format!(
                    "MTL texture statement {spec:?} names no file; ignored"
                ));
                None
            }
        }
    };
    let defaults = MaterialDesc::default();
    MaterialDesc {
        albedo: texture(mtl.diffuse_texture.as_ref()),
        // `map_Bump` / `bump` are mapped by tobj; `norm` is left in unknown_param.
        normal_map: texture(
            mtl.normal_texture
                .as_ref()
                .or(mtl.unknown_param.get("norm")),
        ),
        normal_y: defaults.normal_y,
        normal_channels: defaults.normal_channels,
        normal_mips: defaults.normal_mips,
        base_color: mtl.diffuse.unwrap_or(defaults.base_color),
        specular: mtl.specular.unwrap_or(defaults.specular),
        shininess: mtl
            .shininess
            .filter(|s| *s > 0.0)
            .unwrap_or(defaults.shininess),
    }
}

/// The file name in an MTL texture statement, without its options (`-bm 1.5 a b.png` gives
/// `a b.png`; options may also follow the name).
pub fn texture_file_name(spec: &str) -> Option<String> {
    // Options and how many values each takes (MTL spec; -o, -s and -t take one to three).
    fn arity(option: &str) -> Option<(usize, usize)> {
        Some(match option {
            "-blendu" | "-blendv" | "-cc" | "-clamp" | "-bm" | "-boost" | "-texres"
            | "-imfchan" | "-type" | "-colorspace" => (1, 1),
            "-mm" => (2, 2),
            "-o" | "-s" | "-t" => (1, 3),
            _ => return None,
        })
    }
    let words: Vec<&str> = spec.split_whitespace().collect();
    let mut name = Vec::new();
    let mut i = 0;
    while i < words.len() {
        if let Some((required, most)) = arity(words[i]) {
            i += 1 + required;
            let mut extra = required;
            while extra < most && words.get(i).is_some_and(|w| w.parse::<f32>().is_ok()) {
                i += 1;
                extra += 1;
            }
        } else {
            name.push(words[i]);
            i += 1;
        }
    }
    (!name.is_empty()).then(|| name.join(" "))
}

#[cfg(test)]
mod tests {
    use super::texture_file_name;

    #[test]
    fn texture_options_are_stripped() {
        let cases = [
            ("bump.png", "bump.png"),
            ("-bm 1.0 bump.png", "bump.png"),
            ("-imfchan r bumpmap2.jpg -bm 1.5", "bumpmap2.jpg"),
            ("-o 0.1 0.2 -s 2 tex.png", "tex.png"),
            ("-o 1 tex.png", "tex.png"),
            ("-mm 0 1 my texture.png", "my texture.png"),
        ];
        for (spec, name) in cases {
            assert_eq!(texture_file_name(spec).as_deref(), Some(name), "{spec}");
        }
        assert_eq!(texture_file_name("-bm 2"), None);
    }
}
