//! SPIR-V modules compiled from `shaders/` by `build.rs` and embedded in the binary, and the
//! block sizes naga measured in them.

use ash::vk;

use super::context::Context;
use crate::error::{Error, Result, VkResultExt};

/// The sizes of the shaders' blocks and vertex inputs, measured by build.rs.
pub mod layout {
    include!(concat!(env!("OUT_DIR"), "/layout.rs"));
}

/// Which shader pair (and so which pipeline kind): build.rs writes one key per variant it
/// compiles, so a variant that was not compiled is a lookup that fails, never a misspelt name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum VariantKey {
    /// The method (`Method::shader_code`) a compile-time constant (`FIXED_METHOD`): what
    /// frames use; `one_light` for frames of exactly one light (the light loop's length a
    /// constant too), `directional` for frames whose lights are all directional (no
    /// point-light branch), `pbr` for frames whose materials are PBR.
    Method {
        code: u32,
        one_light: bool,
        directional: bool,
        /// glTF's metallic-roughness BRDF in place of Blinn-Phong (not for the vertex method).
        pbr: bool,
        /// With PBR: the metallic-roughness, occlusion and emissive maps are sampled.
        pbr_maps: bool,
        /// The variant of the masked and blended draws: glTF's MASK discards below the
        /// cutoff, BLEND writes the base colour's alpha.
        alpha_modes: bool,
        /// With PBR: the ambient light comes from an environment (set 2).
        environment: bool,
        /// The tone curve (`ToneCurve::shader_code`), 0 for none.
        tone: u32,
    },
    /// Every method in one pipeline, chosen by the `shadingMethod` uniform: kept to measure
    /// against (`relief bench --compare-variants`).
    UniformMethod,
    /// The uniform-method variant that also writes the float normal and position targets.
    Aux,
    /// The environment drawn behind the model (sky.vert, sky.frag) with a tone curve
    /// (`ToneCurve::shader_code`).
    Sky { tone: u32 },
}

impl VariantKey {
    /// This variant for the masked and blended draws (the same for the other kinds, which
    /// draw no such materials).
    #[must_use]
    pub fn with_alpha_modes(mut self) -> Self {
        if let Self::Method { alpha_modes, .. } = &mut self {
            *alpha_modes = true;
        }
        self
    }
}

/// A vertex and fragment shader pair.
#[derive(Clone, Copy)]
pub struct Variant {
    pub key: VariantKey,
    pub name: &'static str,
    pub vertex: &'static [u8],
    pub fragment: &'static [u8],
}

/// Every variant build.rs compiled: one per method code (the method a compile-time constant,
/// measured 12-23% faster on lavapipe than reading it from a uniform, README), then the
/// uniform-method one and the one with the float normal and position targets.
const VARIANTS: &[Variant] = include!(concat!(env!("OUT_DIR"), "/variants.rs"));
include!(concat!(env!("OUT_DIR"), "/modules.rs"));

/// The compute shaders, one module each (`PREFILTER`: shaders/prefilter.comp).
pub mod compute {
    include!(concat!(env!("OUT_DIR"), "/compute.rs"));
}

/// The shaders' `METHOD_*` codes, generated from `src/method_table.rs` by build.rs. Every
/// row's code is here; Rust reads only those it branches on (the CPU reference).
#[allow(dead_code)]
pub mod method_codes {
    include!(concat!(env!("OUT_DIR"), "/method_codes.rs"));
}

/// The compiled variant of this key.
///
/// # Errors
/// [`Error::Internal`] when build.rs compiled none (a bug).
pub fn find(key: VariantKey) -> Result<Variant> {
    VARIANTS
        .iter()
        .find(|v| v.key == key)
        .copied()
        .ok_or_else(|| Error::Internal(format!("no shader variant {key:?}")))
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
