//! What relief needs to know about a `VkFormat` beyond its name: pure mapping functions, no
//! device (the role of wgpu-hal's `conv.rs`).

use ash::vk;

/// The numeric class of a colour format's components, as the spec's format tables give it:
/// what a fragment shader's output is converted to when it writes the attachment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NumericClass {
    /// UNORM, SNORM, USCALED, SSCALED, UFLOAT, SFLOAT, SRGB: a float output is written.
    Float,
    /// UINT or SINT: a float output leaves the attachment undefined, and an AVERAGE resolve
    /// of it is invalid.
    Integer,
}

/// Every core colour format whose components are UINT or SINT (Vulkan 1.3, "Formats"),
/// packed ones included: a suffix test on the name misses `A2B10G10R10_UINT_PACK32`.
const INTEGER_COLOR_FORMATS: [vk::Format; 42] = {
    use vk::Format as F;
    [
        F::R8_UINT,
        F::R8_SINT,
        F::R8G8_UINT,
        F::R8G8_SINT,
        F::R8G8B8_UINT,
        F::R8G8B8_SINT,
        F::B8G8R8_UINT,
        F::B8G8R8_SINT,
        F::R8G8B8A8_UINT,
        F::R8G8B8A8_SINT,
        F::B8G8R8A8_UINT,
        F::B8G8R8A8_SINT,
        F::A8B8G8R8_UINT_PACK32,
        F::A8B8G8R8_SINT_PACK32,
        F::A2R10G10B10_UINT_PACK32,
        F::A2R10G10B10_SINT_PACK32,
        F::A2B10G10R10_UINT_PACK32,
        F::A2B10G10R10_SINT_PACK32,
        F::R16_UINT,
        F::R16_SINT,
        F::R16G16_UINT,
        F::R16G16_SINT,
        F::R16G16B16_UINT,
        F::R16G16B16_SINT,
        F::R16G16B16A16_UINT,
        F::R16G16B16A16_SINT,
        F::R32_UINT,
        F::R32_SINT,
        F::R32G32_UINT,
        F::R32G32_SINT,
        F::R32G32B32_UINT,
        F::R32G32B32_SINT,
        F::R32G32B32A32_UINT,
        F::R32G32B32A32_SINT,
        F::R64_UINT,
        F::R64_SINT,
        F::R64G64_UINT,
        F::R64G64_SINT,
        F::R64G64B64_UINT,
        F::R64G64B64_SINT,
        F::R64G64B64A64_UINT,
        F::R64G64B64A64_SINT,
    ]
};

/// The numeric class of a colour format's components.
pub fn color_numeric_class(format: vk::Format) -> NumericClass {
    match INTEGER_COLOR_FORMATS.contains(&format) {
        true => NumericClass::Integer,
        false => NumericClass::Float,
    }
}

/// The depth formats an engine's depth image may have for [`crate::Renderer::record`]:
/// depth-only ones and the combined depth-stencil ones engines use. relief attaches only
/// the depth aspect (no stencil attachment), so the stencil keeps the engine's values and
/// layout (separateDepthStencilLayouts, required by relief).
pub const EXTERNAL_DEPTH_FORMATS: [vk::Format; 5] = [
    vk::Format::D32_SFLOAT,
    vk::Format::X8_D24_UNORM_PACK32,
    vk::Format::D16_UNORM,
    vk::Format::D24_UNORM_S8_UINT,
    vk::Format::D32_SFLOAT_S8_UINT,
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn packed_and_wide_integer_formats_are_integer() {
        for format in [
            vk::Format::A2B10G10R10_UINT_PACK32,
            vk::Format::A2R10G10B10_SINT_PACK32,
            vk::Format::A8B8G8R8_UINT_PACK32,
            vk::Format::R8G8B8A8_UINT,
            vk::Format::R64_SINT,
        ] {
            assert_eq!(
                color_numeric_class(format),
                NumericClass::Integer,
                "{format:?}"
            );
        }
    }

    #[test]
    fn float_normalised_and_srgb_formats_are_float() {
        for format in [
            vk::Format::R8G8B8A8_SRGB,
            vk::Format::R8G8B8A8_UNORM,
            vk::Format::A2B10G10R10_UNORM_PACK32,
            vk::Format::B10G11R11_UFLOAT_PACK32,
            vk::Format::R16G16B16A16_SFLOAT,
            vk::Format::R8G8B8A8_SNORM,
        ] {
            assert_eq!(
                color_numeric_class(format),
                NumericClass::Float,
                "{format:?}"
            );
        }
    }

    /// Every format whose name says UINT or SINT in its components is in the table; the
    /// depth-stencil formats (whose stencil is UINT) are not colour formats.
    #[test]
    fn the_table_holds_every_integer_colour_format_by_name() {
        for raw in 1..=184 {
            let format = vk::Format::from_raw(raw);
            let name = format!("{format:?}");
            let integer = (name.contains("_UINT") || name.contains("_SINT"))
                && !name.starts_with('S')
                && !name.starts_with('D');
            assert_eq!(
                color_numeric_class(format) == NumericClass::Integer,
                integer,
                "{name}"
            );
        }
    }
}
