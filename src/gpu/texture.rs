//! Textures: sampled images with every mip level, filled from a staging buffer by `upload`.
//! The levels are made on the CPU (`scene::Texels::mip_chain`): lavapipe builds GPU blits from
//! shaders it compiles on first use, which cost 125 ms at start-up, and CPU levels are the same
//! bytes on every driver.

use ash::vk;

use super::{
    command::{barrier, ImageBarrier},
    context::Context,
    image::{Image, ImageDesc},
};
use crate::error::{Error, Result};

/// Creation parameters for a texture.
pub struct TextureDesc<'a> {
    pub name: &'a str,
    /// Size of level 0; level i is max(1, size >> i).
    pub width: u32,
    pub height: u32,
    pub format: vk::Format,
    /// 1, or 6 for a cube (each level then holds the six faces in layer order).
    pub layers: u32,
    /// Tightly packed levels, level 0 first.
    pub levels: Vec<&'a [u8]>,
}

/// Creates the image a texture's levels are copied into.
///
/// # Errors
/// A size over the device limit, no levels, or a failed image creation.
pub fn create_texture(context: &mut Context, desc: &TextureDesc<'_>) -> Result<Image> {
    let (width, height, levels) = (desc.width, desc.height, desc.levels.len());
    let max = context.limits.max_image_dimension2_d;
    if width == 0 || height == 0 || width > max || height > max || levels == 0 {
        return Err(Error::Unsupported(format!(
            "texture {} is {width}x{height} with {levels} levels; the device takes 1..={max} per side",
            desc.name
        )));
    }
    Image::create(
        context,
        &ImageDesc {
            name: desc.name,
            width,
            height,
            format: desc.format,
            usage: vk::ImageUsageFlags::SAMPLED | vk::ImageUsageFlags::TRANSFER_DST,
            aspect: vk::ImageAspectFlags::COLOR,
            mip_levels: levels as u32,
            layers: desc.layers,
            samples: vk::SampleCountFlags::TYPE_1,
            host_readable: false,
        },
    )
}

/// The copy regions of a texture's levels, each at its offset in the staging buffer.
pub fn level_regions(desc: &TextureDesc<'_>, offsets: &[usize]) -> Vec<vk::BufferImageCopy> {
    let mut regions = Vec::with_capacity(desc.levels.len());
    for (level, &offset) in offsets.iter().enumerate().take(desc.levels.len()) {
        regions.push(vk::BufferImageCopy {
            buffer_offset: offset as u64,
            buffer_row_length: 0,
            buffer_image_height: 0,
            image_subresource: vk::ImageSubresourceLayers {
                aspect_mask: vk::ImageAspectFlags::COLOR,
                mip_level: level as u32,
                base_array_layer: 0,
                layer_count: desc.layers,
            },
            image_offset: vk::Offset3D::default(),
            image_extent: vk::Extent3D {
                width: (desc.width >> level).max(1),
                height: (desc.height >> level).max(1),
                depth: 1,
            },
        });
    }
    regions
}

/// Records the copy of every level from `staging` and leaves the image in
/// SHADER_READ_ONLY_OPTIMAL for the fragment shader.
pub fn record_texture_copy(
    device: &ash::Device,
    cmd: vk::CommandBuffer,
    staging: vk::Buffer,
    image: &Image,
    regions: &[vk::BufferImageCopy],
) {
    use vk::{AccessFlags2 as A, ImageLayout as L, PipelineStageFlags2 as S};
    let transition = |old_layout, new_layout, src: (S, A), dst: (S, A)| ImageBarrier {
        image: image.raw,
        range: image.all_levels(),
        old_layout,
        new_layout,
        src_stage: src.0,
        src_access: src.1,
        dst_stage: dst.0,
        dst_access: dst.1,
    };
    let copy = (S::COPY, A::TRANSFER_WRITE);
    barrier(
        device,
        cmd,
        &[transition(
            L::UNDEFINED,
            L::TRANSFER_DST_OPTIMAL,
            (S::NONE, A::NONE),
            copy,
        )],
        &[],
    );
    // SAFETY: the command buffer is recording; every region lies inside the staging buffer
    // and inside its mip level of the image, which is in TRANSFER_DST_OPTIMAL.
    unsafe {
        device.cmd_copy_buffer_to_image(cmd, staging, image.raw, L::TRANSFER_DST_OPTIMAL, regions)
    };
    let sampled = (S::FRAGMENT_SHADER, A::SHADER_SAMPLED_READ);
    barrier(
        device,
        cmd,
        &[transition(
            L::TRANSFER_DST_OPTIMAL,
            L::SHADER_READ_ONLY_OPTIMAL,
            copy,
            sampled,
        )],
        &[],
    );
}
