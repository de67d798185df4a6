//! SPIR-V modules compiled from `shaders/` by `build.rs` and embedded in the binary, and the
//! block sizes naga measured in them.

use ash::vk;

use super::context::Context;
use crate::error::{Error, Result, VkResultExt};

/// The sizes of the shaders' blocks and vertex inputs, measured by build.rs.
pub mod layout {
    include!(concat!(env!("OUT_DIR"), "/layout.rs"));
}

/// A vertex and fragment shader pair.
#[derive(Clone, Copy)]
pub struct Variant {
    /// `method<code>`, `uniform` or `aux` (build.rs).
    pub suffix: &'static str,
    pub name: &'static str,
    pub vertex: &'static [u8],
    pub fragment: &'static [u8],
}

/// Every variant build.rs compiled: one per method code (the method a compile-time constant,
/// measured 12-23% faster on lavapipe than reading it from a uniform, README), then the
/// uniform-method one and the one with the float normal and position targets.
const VARIANTS: &[Variant] = include!(concat!(env!("OUT_DIR"), "/variants.rs"));

fn find(suffix: &str) -> Result<Variant> {
    VARIANTS
        .iter()
        .find(|v| v.suffix == suffix)
        .copied()
        .ok_or_else(|| Error::Internal(format!("no shader variant {suffix}")))
}

/// The variant for a `Method::shader_code`, for frames of any number of lights or (with
/// `one_light`) of exactly one, of any kind or (with `directional`) directional only.
pub fn for_method(code: u32, one_light: bool, directional: bool) -> Result<Variant> {
    let lights = if one_light { ".light1" } else { "" };
    let kinds = if directional { ".directional" } else { "" };
    find(&format!("method{code}{lights}{kinds}"))
}

/// Every method in one pipeline, chosen by the `shadingMethod` uniform (for measurement).
pub fn uniform_method() -> Result<Variant> {
    find("uniform")
}

/// The uniform-method variant that also writes the float normal and position targets.
pub fn aux() -> Result<Variant> {
    find("aux")
}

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
    let words = ash::util::read_spv(&mut std::io::Cursor::new(bytes))
        .map_err(|e| Error::Internal(format!("embedded SPIR-V {name} is malformed: {e}")))?;
    let info = vk::ShaderModuleCreateInfo::default().code(&words);
    // SAFETY: the words are SPIR-V that naga validated at build time.
    let module = unsafe { context.device.create_shader_module(&info, None) }
        .during("vkCreateShaderModule")?;
    context.set_name(module, name);
    Ok(module)
}
