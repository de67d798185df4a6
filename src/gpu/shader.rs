//! SPIR-V modules compiled from `shaders/` by `build.rs` and embedded in the binary.

use ash::vk;

use super::context::Context;
use crate::error::{Result, VkResultExt};

/// A vertex and fragment shader pair.
#[derive(Clone, Copy)]
pub struct Variant {
    pub name: &'static str,
    pub vertex: &'static [u8],
    pub fragment: &'static [u8],
}

/// `shaders/mesh.vert` and `mesh.frag`: the frame alone.
pub const MESH: Variant = Variant {
    name: "mesh",
    vertex: include_bytes!(concat!(env!("OUT_DIR"), "/mesh.vert.spv")),
    fragment: include_bytes!(concat!(env!("OUT_DIR"), "/mesh.frag.spv")),
};

/// The same with `AUX_TARGETS`: also writes the float normal and position targets.
pub const MESH_AUX: Variant = Variant {
    name: "mesh with normal targets",
    vertex: include_bytes!(concat!(env!("OUT_DIR"), "/mesh.vert.aux.spv")),
    fragment: include_bytes!(concat!(env!("OUT_DIR"), "/mesh.frag.aux.spv")),
};

/// Creates a shader module from SPIR-V bytes.
///
/// # Errors
/// Malformed SPIR-V (not a multiple of four bytes, wrong magic) or a failed module creation.
pub fn create_shader_module(
    context: &Context,
    name: &str,
    bytes: &[u8],
) -> Result<vk::ShaderModule> {
    // read_spv copies into aligned words; casting the &[u8] would be unsound when misaligned.
    let words = ash::util::read_spv(&mut std::io::Cursor::new(bytes)).map_err(|e| {
        crate::Error::Unsupported(format!("embedded SPIR-V {name} is malformed: {e}"))
    })?;
    let info = vk::ShaderModuleCreateInfo::default().code(&words);
    // SAFETY: the words are SPIR-V that naga validated at build time.
    let module = unsafe { context.device.create_shader_module(&info, None) }
        .during("vkCreateShaderModule")?;
    context.set_name(module, name);
    Ok(module)
}
