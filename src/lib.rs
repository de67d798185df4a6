//! relief: a headless renderer of normal-mapped meshes on explicit Vulkan.
//!
//! The mesh carries a MikkTSpace tangent per vertex; the vertex shader builds the tangent-space
//! matrix `mTbn` in view space, and the fragment shader, when `useNormalTexture` is set, takes
//! N = normalize(mTbn · (2·texel − 1)) from the normal map for all its lighting.
//!
//! ```no_run
//! use relief::{load_obj, FrameDesc, Renderer, RendererDesc};
//!
//! # fn main() -> relief::Result<()> {
//! let mut renderer = Renderer::new(&RendererDesc::default())?;
//! let scene = load_obj("model.obj".as_ref())?;
//! let mesh = renderer.upload_mesh(&scene.mesh)?;
//! let material = renderer.upload_material(&scene.material)?;
//! let frame = FrameDesc {
//!     draw: Some((mesh, material)),
//!     ..FrameDesc::framing(&scene.mesh, 512, 512)
//! };
//! let image = renderer.render(&frame)?; // an image::RgbaImage
//! image.save("frame.png").ok();
//! # Ok(())
//! # }
//! ```
//!
//! Modules: [`scene`] is plain data (meshes, materials, OBJ loading, camera) with no Vulkan;
//! `gpu` is the Vulkan layer; [`Renderer`] ties them together; [`compare`] measures images.

pub mod chart;
pub mod compare;
mod error;
mod gpu;
mod method;
mod renderer;
pub mod scene;
pub mod stability;
pub mod study;

pub use error::{Error, Result};
pub use gpu::context::{list_devices, DeviceInfo, ValidationLog, LOADER_ENV};
pub use method::Method;
pub use renderer::{
    DeviceSelector, FrameDesc, MaterialHandle, MeasuredFrame, MeshHandle, Renderer, RendererDesc,
};
pub use scene::{default_scene, load_obj, Camera, Light, LoadedObj, MaterialDesc, Mesh, NormalY};
/// The versions of `glam` and `image` in relief's API (`Mat4`, `Vec3`, `RgbaImage`).
pub use {glam, image};
