//! relief: a headless renderer of normal-mapped meshes on explicit Vulkan.
//!
//! The mesh carries a MikkTSpace tangent per vertex; the vertex shader builds the tangent-space
//! matrix `mTbn` in view space, and the fragment shader, when `useNormalTexture` is set, takes
//! N = normalize(mTbn · (2·texel − 1)) from the normal map for all its lighting.
//!
//! ```no_run
//! use relief::{load_obj, Draw, FrameDesc, Renderer, RendererDesc};
//!
//! # fn main() -> relief::Result<()> {
//! let scene = load_obj("model.obj".as_ref())?;
//! // Decode the textures and make their mip chains before the device exists.
//! let materials = scene
//!     .materials
//!     .iter()
//!     .map(|m| m.prepare())
//!     .collect::<relief::Result<Vec<_>>>()?;
//! let mut renderer = Renderer::new(&RendererDesc::default())?;
//! let (meshes, materials) = renderer.upload_scene(&[&scene.mesh], &materials.iter().collect::<Vec<_>>())?;
//! let frame = FrameDesc {
//!     draws: Draw::for_obj(&scene, meshes[0], &materials), // one draw per material
//!     ..FrameDesc::framing(&scene.mesh, 512, 512)
//! };
//! let image = renderer.render(&frame)?; // an image::RgbaImage
//! image.save("frame.png").ok();
//! # Ok(())
//! # }
//! ```
//!
//! A glTF scene (or an OBJ) of many meshes and nodes loads with [`load_model`] into a
//! [`Model`], which [`Draw::for_model`] turns into one draw per primitive and node.
//!
//! Modules: [`scene`] is plain data (meshes, materials, OBJ and glTF loading, camera) with no
//! Vulkan;
//! `gpu` is the Vulkan layer; [`Renderer`] ties them together; [`compare`] measures images.

#[cfg(feature = "bake")]
pub mod bake;
#[cfg(feature = "measure")]
mod brdf;
#[cfg(feature = "measure")]
pub mod chart;
#[cfg(feature = "measure")]
pub mod compare;
#[cfg(feature = "measure")]
pub mod conform;
mod error;
mod gpu;
mod method;
mod method_table;
#[cfg(feature = "measure")]
pub mod reference;
mod renderer;
pub mod scene;
#[cfg(feature = "measure")]
pub mod stability;
#[cfg(feature = "measure")]
pub mod study;

pub use error::{Error, Result};
pub use gpu::context::{
    list_devices, DeviceInfo, EnabledFeatures, RawVulkan, ValidationLog, LOADER_ENV,
};
pub use method::Method;
#[cfg(feature = "measure")]
pub use renderer::measure::{Measure, MeasuredFrame};
pub use renderer::{
    DeviceSelector, Draw, DrawOrder, DrawPath, EnvironmentHandle, EnvironmentLight, ExternalDepth,
    ExternalTarget, Faces, FrameDesc, FramePath, MaterialHandle, MeshHandle, Pending, Renderer,
    RendererDesc, TargetLoad, Tone, ToneCurve,
};
pub use scene::{
    default_scene, load_model, load_obj, Camera, Environment, Light, LightKind, LoadedObj,
    MaterialDesc, Mesh, Model, ModelOptions, NormalY, PrefilteredEnvironment, PreparedMaterial,
};
/// The versions of `glam`, `image` and `ash` in relief's API (`Mat4`, `Vec3`, `RgbaImage`,
/// and the Vulkan handles of [`Renderer::from_raw`] and [`Renderer::record`]).
pub use {ash, glam, image};
