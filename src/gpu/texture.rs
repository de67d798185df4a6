//! Texture upload: every mip level through one staging buffer into a device image, in one
//! submission. The levels are made on the CPU (`scene::Texels::mip_chain`): lavapipe builds
//! GPU blits from shaders it compiles on first use, which cost 125 ms at start-up, and CPU
//! levels are the same bytes on every driver.

use ash::vk;
use gpu_allocator::MemoryLocation;

use super::{
    buffer::{Buffer, BufferDesc},
    command::{barrier, Commands, ImageBarrier},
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
}

/// Uploads tightly packed mip levels (level 0 first) as a sampled texture, left in
/// SHADER_READ_ONLY_OPTIMAL.
///
/// # Errors
/// A size over the device limit, no levels, or a failed allocation or submission.
pub fn upload_texture(
    context: &mut Context,
    commands: &Commands,
    desc: &TextureDesc<'_>,
    levels: &[&[u8]],
) -> Result<Image> {
    let &TextureDesc {
        name,
        width,
        height,
        format,
    } = desc;
    let max = context.limits.max_image_dimension2_d;
    if width == 0 || height == 0 || width > max || height > max || levels.is_empty() {
        return Err(Error::Unsupported(format!(
            "texture {name} is {width}x{height} with {} levels; the device takes 1..={max} per side",
            levels.len()
        )));
    }
    let total: usize = levels.iter().map(|l| l.len()).sum();
    let mut staging = Buffer::create(
        context,
        &BufferDesc {
            name: &format!("{name} staging"),
            size: total as u64,
            usage: vk::BufferUsageFlags::TRANSFER_SRC,
            location: MemoryLocation::CpuToGpu,
        },
    )?;
    let Some(mapped) = staging.mapped_mut() else {
        staging.destroy(context);
        return Err(Error::Unsupported(
            "staging memory is not host-visible".into(),
        ));
    };
    let mut regions = Vec::with_capacity(levels.len());
    let mut offset = 0;
    for (level, bytes) in levels.iter().enumerate() {
        mapped[offset..offset + bytes.len()].copy_from_slice(bytes);
        regions.push(vk::BufferImageCopy {
            buffer_offset: offset as u64,
            buffer_row_length: 0,
            buffer_image_height: 0,
            image_subresource: vk::ImageSubresourceLayers {
                aspect_mask: vk::ImageAspectFlags::COLOR,
                mip_level: level as u32,
                base_array_layer: 0,
                layer_count: 1,
            },
            image_offset: vk::Offset3D::default(),
            image_extent: vk::Extent3D {
                width: (width >> level).max(1),
                height: (height >> level).max(1),
                depth: 1,
            },
        });
        offset += bytes.len();
    }
    let image = Image::create(
        context,
        &ImageDesc {
            name,
            width,
            height,
            format,
            usage: vk::ImageUsageFlags::SAMPLED | vk::ImageUsageFlags::TRANSFER_DST,
            aspect: vk::ImageAspectFlags::COLOR,
            mip_levels: levels.len() as u32,
        },
    );
    let image = match image {
        Ok(image) => image,
        Err(e) => {
            staging.destroy(context);
            return Err(e);
        }
    };
    let submitted = commands.submit_and_wait(context, "texture upload", |device, cmd| {
        record_upload(device, cmd, staging.raw, &image, &regions);
    });
    staging.destroy(context);
    match submitted {
        Ok(()) => Ok(image),
        Err(e) => {
            image.destroy(context);
            Err(e)
        }
    }
}

fn record_upload(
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
