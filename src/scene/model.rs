//! A scene as the renderer draws it, whatever file it came from: meshes, materials, and the
//! draws that place them (one per OBJ material, one per glTF primitive and node), with the
//! glTF file's cameras. [`load_model`] chooses the format by the file's content.

use std::{ops::Range, path::Path};

use glam::{DMat4, DVec3, Vec3};

use super::{
    files::{looks_like, read_capped, InputKind, InputLimits},
    gltf::load_gltf_bytes,
    material::MaterialDesc,
    mesh::Mesh,
    obj::{load_obj_bytes_with, LoadedObj},
};
use crate::error::Result;

/// A loaded scene: meshes and materials by index, and the draws that place them.
#[derive(Debug, Default)]
pub struct Model {
    pub meshes: Vec<Mesh>,
    pub materials: Vec<MaterialDesc>,
    pub draws: Vec<ModelDraw>,
    /// The file's cameras where it has them (glTF), by their index in the file; `None` for
    /// one that is orthographic, unusable (a warning says why) or placed by no node.
    pub cameras: Vec<Option<ModelCamera>>,
    /// Things that did not stop loading, one per line.
    pub warnings: Vec<String>,
}

/// One draw of a [`Model`]: a mesh (or a range of its indices) with a material, placed.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelDraw {
    /// Index into [`Model::meshes`].
    pub mesh: usize,
    /// Index into [`Model::materials`].
    pub material: usize,
    /// A range of the mesh's indices; `None`: all of them.
    pub indices: Option<Range<u32>>,
    /// Object to world, in f64 (a glTF node's world matrix).
    pub model: DMat4,
}

/// A perspective camera from the file, placed in the world by its node.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelCamera {
    pub name: Option<String>,
    pub eye: DVec3,
    /// Unit direction the camera looks in (the node's −Z).
    pub forward: DVec3,
    /// The node's +Y.
    pub up: DVec3,
    pub fov_y_degrees: f32,
    pub near: f32,
    /// `None`: an infinite projection in the file; relief fits a far plane to the scene.
    pub far: Option<f32>,
}

/// How a model file is read.
#[derive(Clone, Debug, Default)]
pub struct ModelOptions {
    pub limits: InputLimits,
    /// The glTF scene to draw; `None`: the file's default scene (or its first).
    pub scene: Option<usize>,
    /// Whether a glTF file may name buffers and images outside its own folder (an absolute
    /// path, or `..` leading out). Off by default: a file from elsewhere must not read the
    /// machine's other files.
    pub allow_outside: bool,
}

impl From<LoadedObj> for Model {
    fn from(obj: LoadedObj) -> Model {
        let draws = obj
            .parts
            .iter()
            .map(|part| ModelDraw {
                mesh: 0,
                material: part.material,
                indices: Some(part.indices.clone()),
                model: DMat4::IDENTITY,
            })
            .collect();
        Model {
            meshes: vec![obj.mesh],
            materials: obj.materials,
            draws,
            cameras: Vec::new(),
            warnings: obj.warnings,
        }
    }
}

impl Model {
    /// The world-space bounds (min, max) of every draw; both zero when there are none.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let mut min = DVec3::splat(f64::INFINITY);
        let mut max = DVec3::splat(f64::NEG_INFINITY);
        for draw in &self.draws {
            let Some(mesh) = self.meshes.get(draw.mesh) else {
                continue;
            };
            if mesh.vertices.is_empty() {
                continue;
            }
            let (lo, hi) = mesh.bounds();
            for k in 0..8 {
                let pick = |bit: u32, a: f32, b: f32| f64::from(if k & bit == 0 { a } else { b });
                let corner = DVec3::new(
                    pick(1, lo.x, hi.x),
                    pick(2, lo.y, hi.y),
                    pick(4, lo.z, hi.z),
                );
                let world = draw.model.transform_point3(corner);
                min = min.min(world);
                max = max.max(world);
            }
        }
        if min.x > max.x {
            return (Vec3::ZERO, Vec3::ZERO);
        }
        (min.as_vec3(), max.as_vec3())
    }

    /// The renderer's draws, given the uploaded meshes and materials in this model's order.
    pub fn frame_draws(
        &self,
        meshes: &[crate::MeshHandle],
        materials: &[crate::MaterialHandle],
    ) -> Vec<crate::Draw> {
        self.draws
            .iter()
            .filter_map(|draw| {
                Some(crate::Draw {
                    model: draw.model,
                    indices: draw.indices.clone(),
                    ..crate::Draw::new(*meshes.get(draw.mesh)?, *materials.get(draw.material)?)
                })
            })
            .collect()
    }
}

/// Loads an OBJ (with its MTL and textures) or a glTF 2.0 file (`.gltf` with its buffers and
/// images, or `.glb`), told apart by the file's first bytes, not its name (a glb named
/// `.obj` loads as glTF; a file named `.glb` or `.gltf` is only ever read as glTF).
///
/// # Errors
/// As [`crate::scene::load_obj`] for an OBJ; for glTF, [`crate::Error::Mesh`] naming the
/// file and the part of it at fault (chunk, accessor, buffer, image, node).
pub fn load_model(path: &Path, options: &ModelOptions) -> Result<Model> {
    let bytes = read_capped(path, InputKind::Obj, &options.limits)?;
    load_model_bytes(path, &bytes, options)
}

/// [`load_model`] of a file already in memory: `path` names it in messages and anchors the
/// relative paths it names (an MTL, textures, glTF buffers and images), which are read from
/// disk.
///
/// # Errors
/// As [`load_model`].
pub fn load_model_bytes(path: &Path, bytes: &[u8], options: &ModelOptions) -> Result<Model> {
    // By content first; a file named .glb or .gltf that is not one gets the glTF loader's
    // error ("not a binary glTF", a JSON error), never an OBJ parser's.
    let named_gltf = path.extension().is_some_and(|extension| {
        extension.eq_ignore_ascii_case("glb") || extension.eq_ignore_ascii_case("gltf")
    });
    let kind = looks_like(bytes).filter(|kind| kind.contains("glTF"));
    if named_gltf {
        load_gltf_bytes(path, bytes, options)
    } else if let Some(kind) = kind {
        // Named otherwise (model.obj): say why it was read as glTF.
        load_gltf_bytes(path, bytes, options).map_err(|e| match e {
            crate::Error::Mesh { path, message } => crate::Error::Mesh {
                path,
                message: format!("read as {kind}, by its content: {message}"),
            },
            other => other,
        })
    } else {
        load_obj_bytes_with(path, bytes, &options.limits).map(Model::from)
    }
}
