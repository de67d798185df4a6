//! Plain scene data with no Vulkan in it: meshes with tangents, materials and textures, the
//! camera and light, OBJ loading, and generated content. Tests of this module need no device.

// Generated content for measurement (the study, the stability suite, the reference and bake)
// and for the tools that write the default scene: not part of the engine's API.
#[cfg(feature = "measure")]
pub mod analytic;
mod camera;
mod environment;
mod files;
mod gltf;
mod load;
mod material;
mod mesh;
mod model;
mod mtl;
mod obj;
mod obj_text;
#[cfg(feature = "measure")]
pub mod procedural;

use std::path::{Path, PathBuf};

pub use camera::{
    Camera, Light, LightKind, DEFAULT_AMBIENT, DEFAULT_LIGHT_DIRECTION, DEFAULT_VIEW_DIRECTION,
    MAX_LIGHTS,
};
pub use environment::{
    brdf_table, Environment, PrefilteredEnvironment, BRDF_TABLE_SIZE, IRRADIANCE_FACE_SIZE,
    PREFILTER_REVISION, SPECULAR_FACE_SIZE, SPECULAR_LEVELS,
};
// For the GPU prefilter (renderer/prefilter.rs), which sums as the CPU's does.
pub(crate) use environment::{irradiance_from_rows, FlatChain, LevelParams, PREFILTER_SAMPLES};
// For the CPU reference, which samples the cube and shades as the prefilter integrates.
#[cfg(feature = "measure")]
pub(crate) use environment::{face_point, visibility_smith};
pub use files::InputLimits;
pub use load::{load_model, load_model_bytes};
pub(crate) use material::srgb_decode;
pub use material::srgb_encode;
pub use material::{
    AlphaMode, Filter, MapRef, MaterialDesc, NormalChannels, NormalMips, NormalY, PbrFactors,
    PbrMaps, PreparedMaterial, Rgba16Image, SamplerDesc, Texels, TextureSource, UvSet, UvTransform,
    Wrap, MAX_TEXTURE_SIDE,
};
pub(crate) use mesh::{bounds_corners, ClosedPieces};
pub use mesh::{
    order_for_overdraw, Mesh, Reordered, Triangles, Vertex, Winding, OVERDRAW_KEPT_AT_MOST,
};
pub use model::{Model, ModelCamera, ModelDraw, ModelOptions, Shading, TriangleOrder};
pub use mtl::texture_file_name;
pub use obj::{load_obj, load_obj_bytes, load_obj_in_memory, load_obj_with, LoadedObj, MeshPart};

use crate::error::Result;

/// The default scene's files, as `cargo run --example make_default_scene` writes them.
pub const DEFAULT_SCENE_FILES: [(&str, &[u8]); 4] = [
    ("cube.obj", include_bytes!("../../assets/cube.obj")),
    ("cube.mtl", include_bytes!("../../assets/cube.mtl")),
    (
        "bricks-albedo.png",
        include_bytes!("../../assets/bricks-albedo.png"),
    ),
    (
        "bricks-normal.png",
        include_bytes!("../../assets/bricks-normal.png"),
    ),
];

struct Embedded;

impl Embedded {
    fn find(path: &Path) -> Option<&'static [u8]> {
        let name = path.file_name()?.to_str()?;
        DEFAULT_SCENE_FILES
            .iter()
            .find(|(file, _)| *file == name)
            .map(|(_, bytes)| *bytes)
    }
}

impl obj::FileSource for Embedded {
    fn read(&self, path: &Path, _kind: files::InputKind) -> Result<Vec<u8>> {
        Embedded::find(path)
            .map(<[u8]>::to_vec)
            .ok_or_else(|| crate::Error::Io {
                path: path.to_owned(),
                cause: std::io::ErrorKind::NotFound.into(),
            })
    }
    fn has_texture(&self, path: &Path) -> bool {
        Embedded::find(path).is_some()
    }
    fn texture(&self, path: PathBuf) -> TextureSource {
        let name = path.display().to_string();
        match Embedded::find(&path) {
            Some(bytes) => TextureSource::Memory {
                name,
                bytes: bytes.into(),
            },
            // Not reachable with the files above; decoding will report the name.
            None => TextureSource::File(path),
        }
    }
}

/// The default scene (a low-poly brick cube with albedo and normal map), from the copies
/// embedded in the binary: it needs no files at run time.
///
/// # Errors
/// Only if the embedded files are broken, which the tests rule out.
pub fn default_scene() -> Result<LoadedObj> {
    obj::load_obj_from(Path::new("assets/cube.obj"), &Embedded)
}
