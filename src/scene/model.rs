//! A scene as the renderer draws it, whatever file it came from: meshes, materials, and the
//! draws that place them (one per OBJ material, one per glTF primitive and node), with the
//! glTF file's cameras: plain data, which `load.rs` fills from either format and
//! [`crate::Draw::for_model`] turns into the renderer's draws.

use std::ops::Range;

use glam::{DMat4, DVec3, Vec3};

use super::{
    files::InputLimits,
    material::{MaterialDesc, PbrFactors},
    mesh::{order_for_overdraw, Mesh, Reordered, OVERDRAW_KEPT_AT_MOST},
    obj::LoadedObj,
};

/// A loaded scene: meshes and materials by index, and the draws that place them.
#[derive(Debug, Default)]
pub struct Model {
    pub meshes: Vec<Mesh>,
    pub materials: Vec<MaterialDesc>,
    pub draws: Vec<ModelDraw>,
    /// The file's cameras where it has them (glTF), by their index in the file; `None` for
    /// one that is orthographic, unusable (a warning says why) or placed by no node.
    pub cameras: Vec<Option<ModelCamera>>,
    /// The file's lights (glTF's KHR_lights_punctual), placed in the world by their nodes,
    /// in the order the scene's nodes are walked; empty for an OBJ.
    pub lights: Vec<crate::scene::Light>,
    /// Things that did not stop loading, one per line.
    pub warnings: Vec<String>,
    /// The file asks for PBR: a glTF file, or an MTL using the PBR extension (`Pr`, `Pm`,
    /// `map_Pr`, `map_Pm`). [`Shading::Auto`] shades the model with PBR then.
    pub pbr_authored: bool,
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
    /// The order the triangles are drawn in: by default a mesh whose overdraw the order cuts
    /// is put in it ([`Model::order_for_overdraw`]).
    pub triangle_order: TriangleOrder,
    /// How the materials are shaded: as the file asks (the default), Blinn-Phong, or glTF's
    /// metallic-roughness BRDF ([`MaterialDesc::pbr`]): glTF's factors and maps, an MTL's PBR
    /// extension, and for other OBJ materials Kd as the base colour, metallic 0 and the
    /// roughness of Ns.
    pub shading: Shading,
}

/// How a model's materials are shaded ([`ModelOptions::shading`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Shading {
    /// PBR for glTF files and for an OBJ whose MTL uses the PBR extension
    /// ([`Model::pbr_authored`]), Blinn-Phong for the other OBJ files.
    #[default]
    Auto,
    BlinnPhong,
    Pbr,
}

/// The order a model's triangles are drawn in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TriangleOrder {
    /// meshoptimizer's overdraw order for each draw where it cuts the overdraw to
    /// [`OVERDRAW_KEPT_AT_MOST`] of the file order's or less, the file's order for the rest.
    #[default]
    Auto,
    /// The file's order.
    File,
    /// meshoptimizer's overdraw order for every draw (for measuring).
    Overdraw,
}

impl From<LoadedObj> for Model {
    fn from(obj: LoadedObj) -> Model {
        // An OBJ material has PBR factors only where its MTL uses the PBR extension.
        let pbr_authored = obj.materials.iter().any(|m| m.pbr.is_some());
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
            lights: Vec::new(),
            warnings: obj.warnings,
            pbr_authored,
        }
    }
}

impl Model {
    /// Shades every material one way: PBR keeps glTF's factors and reads a Blinn-Phong
    /// material (an OBJ's) as the dielectric of its exponent ([`PbrFactors::from_blinn_phong`]);
    /// Blinn-Phong drops the factors; `Auto` is PBR where the file asked for it. Returns
    /// the shading chosen (`BlinnPhong` or `Pbr`).
    pub fn apply_shading(&mut self, shading: Shading) -> Shading {
        let shading = match shading {
            Shading::Auto if self.pbr_authored => Shading::Pbr,
            Shading::Auto => Shading::BlinnPhong,
            chosen => chosen,
        };
        for material in &mut self.materials {
            material.pbr = match shading {
                Shading::BlinnPhong | Shading::Auto => None,
                Shading::Pbr => Some(
                    material
                        .pbr
                        .unwrap_or_else(|| PbrFactors::from_blinn_phong(material.shininess)),
                ),
            };
        }
        shading
    }

    /// Puts each draw's triangles in meshoptimizer's overdraw order where that cuts their
    /// overdraw (meshoptimizer's measure) to [`OVERDRAW_KEPT_AT_MOST`] of the file order's or
    /// less ([`TriangleOrder::Auto`]), or everywhere ([`TriangleOrder::Overdraw`]). Each
    /// distinct range of a mesh is ordered on its own; a mesh whose draws' ranges overlap is
    /// left as it is. Returns what was measured for each range tried.
    pub fn order_for_overdraw(&mut self, order: TriangleOrder) -> Vec<Reordered> {
        let keep_at_most = match order {
            TriangleOrder::Auto => OVERDRAW_KEPT_AT_MOST,
            TriangleOrder::File => return Vec::new(),
            TriangleOrder::Overdraw => f32::INFINITY,
        };
        let mut done = Vec::new();
        for (index, mesh) in self.meshes.iter_mut().enumerate() {
            let whole = 0..mesh.indices.len() as u32;
            let mut ranges: Vec<Range<u32>> = self
                .draws
                .iter()
                .filter(|draw| draw.mesh == index)
                .map(|draw| draw.indices.clone().unwrap_or(whole.clone()))
                .collect();
            ranges.sort_by_key(|r| (r.start, r.end));
            ranges.dedup();
            if ranges.windows(2).any(|pair| pair[1].start < pair[0].end) {
                continue;
            }
            done.extend(
                ranges
                    .into_iter()
                    .filter_map(|range| order_for_overdraw(mesh, range, keep_at_most)),
            );
        }
        done
    }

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
            for corner in super::bounds_corners((lo.as_dvec3(), hi.as_dvec3())) {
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
}
