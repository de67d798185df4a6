//! SPIR-V modules compiled from `shaders/` by `build.rs` and embedded in the binary.

use ash::vk;

use super::context::Context;
use crate::error::{Result, VkResultExt};

/// `shaders/mesh.vert` as SPIR-V.
pub const MESH_VERT: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/mesh.vert.spv"));
/// `shaders/mesh.frag` as SPIR-V.
pub const MESH_FRAG: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/mesh.frag.spv"));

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
