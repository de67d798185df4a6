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

macro_rules! variant {
    ($name:expr, $suffix:literal) => {
        Variant {
            name: $name,
            vertex: include_bytes!(concat!(env!("OUT_DIR"), "/mesh.vert", $suffix, ".spv")),
            fragment: include_bytes!(concat!(env!("OUT_DIR"), "/mesh.frag", $suffix, ".spv")),
        }
    };
}

/// One variant per shading method, the method a compile-time constant (`FIXED_METHOD`):
/// measured 17-24% faster on lavapipe than reading it from a uniform (README, speed).
const METHODS: [Variant; 6] = [
    variant!("mesh, vertex method", ".vertex"),
    variant!("mesh, fragment method", ".fragment"),
    variant!("mesh, tangent method", ".tangent"),
    variant!("mesh, derivative method", ".derivative"),
    variant!("mesh, lesson method", ".lesson"),
    variant!(
        "mesh, lesson method with the model-view as mNormal",
        ".lesson-mv"
    ),
];

/// The variant for a `Method::shader_code`.
pub fn for_method(code: u32) -> Option<Variant> {
    METHODS.get(code as usize).copied()
}

/// Every method in one pipeline, chosen by the `shadingMethod` uniform (for measurement).
pub const MESH_UNIFORM: Variant = variant!("mesh, method from a uniform", ".uniform");

/// The uniform-method variant that also writes the float normal and position targets.
pub const MESH_AUX: Variant = variant!("mesh with normal targets", ".aux");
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
