//! Texture upload: pixels through a staging buffer into a device image, with a mip chain made
//! by linear blits on the GPU (in linear space for sRGB formats, as the spec defines blits).

use ash::vk;
use gpu_allocator::MemoryLocation;

use super::{
    buffer::{Buffer, BufferDesc},
    command::{barrier, Commands, ImageBarrier},
    context::Context,
    image::{Image, ImageDesc},
};
use crate::error::{Error, Result};

fn level_range(level: u32) -> vk::ImageSubresourceRange {
    vk::ImageSubresourceRange {
        aspect_mask: vk::ImageAspectFlags::COLOR,
        base_mip_level: level,
        level_count: 1,
        base_array_layer: 0,
        layer_count: 1,
    }
}

/// The number of mip levels for a full chain down to 1×1.
pub fn full_mip_count(width: u32, height: u32) -> u32 {
    32 - width.max(height).max(1).leading_zeros()
}

fn can_blit(context: &Context, format: vk::Format) -> bool {
    // SAFETY: a plain query on the live instance's physical device.
    let properties = unsafe {
        context
            .instance()
            .get_physical_device_format_properties(context.physical_device, format)
    };
    properties.optimal_tiling_features.contains(
        vk::FormatFeatureFlags::BLIT_SRC
            | vk::FormatFeatureFlags::BLIT_DST
            | vk::FormatFeatureFlags::SAMPLED_IMAGE_FILTER_LINEAR,
    )
}

/// Creation parameters for a texture.
pub struct TextureDesc<'a> {
    pub name: &'a str,
    pub width: u32,
    pub height: u32,
    pub format: vk::Format,
    /// Make a full mip chain (when the format can be blitted).
    pub mipmapped: bool,
}

/// Uploads tightly packed pixels as a sampled texture, left in SHADER_READ_ONLY_OPTIMAL.
///
/// # Errors
/// A size over the device limit, or a failed allocation or submission.
pub fn upload_texture(
    context: &mut Context,
    commands: &Commands,
    desc: &TextureDesc<'_>,
    pixels: &[u8],
) -> Result<Image> {
    let &TextureDesc {
        name,
        width,
        height,
        format,
        mipmapped,
    } = desc;
    let max = context.limits.max_image_dimension2_d;
    if width == 0 || height == 0 || width > max || height > max {
        return Err(Error::Unsupported(format!(
            "texture {name} is {width}x{height}; the device takes 1..={max} per side"
        )));
    }
    let mip_levels = if mipmapped && can_blit(context, format) {
        full_mip_count(width, height)
    } else {
        1
    };
    let mut staging = Buffer::create(
        context,
        &BufferDesc {
            name: &format!("{name} staging"),
            size: pixels.len() as u64,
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
    mapped.copy_from_slice(pixels);
    let image = Image::create(
        context,
        &ImageDesc {
            name,
            width,
            height,
            format,
            usage: vk::ImageUsageFlags::SAMPLED
                | vk::ImageUsageFlags::TRANSFER_DST
                | vk::ImageUsageFlags::TRANSFER_SRC,
            aspect: vk::ImageAspectFlags::COLOR,
            mip_levels,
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
        record_upload(device, cmd, staging.raw, &image);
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

fn record_upload(device: &ash::Device, cmd: vk::CommandBuffer, staging: vk::Buffer, image: &Image) {
    use vk::{AccessFlags2 as A, ImageLayout as L, PipelineStageFlags2 as S};
    barrier(
        device,
        cmd,
        &[ImageBarrier {
            image: image.raw,
            range: image.all_levels(),
            old_layout: L::UNDEFINED,
            new_layout: L::TRANSFER_DST_OPTIMAL,
            src_stage: S::NONE,
            src_access: A::NONE,
            dst_stage: S::COPY | S::BLIT,
            dst_access: A::TRANSFER_WRITE,
        }],
        &[],
    );
    let region = image.level0_copy();
    // SAFETY: the command buffer is recording; the buffer holds width*height*4 bytes.
    unsafe {
        device.cmd_copy_buffer_to_image(cmd, staging, image.raw, L::TRANSFER_DST_OPTIMAL, &[region])
    };
    let to_shader = |level: u32, old_layout, src_stage, src_access| ImageBarrier {
        image: image.raw,
        range: level_range(level),
        old_layout,
        new_layout: L::SHADER_READ_ONLY_OPTIMAL,
        src_stage,
        src_access,
        dst_stage: S::FRAGMENT_SHADER,
        dst_access: A::SHADER_SAMPLED_READ,
    };
    let (mut width, mut height) = (image.width as i32, image.height as i32);
    for level in 1..image.mip_levels {
        barrier(
            device,
            cmd,
            &[ImageBarrier {
                image: image.raw,
                range: level_range(level - 1),
                old_layout: L::TRANSFER_DST_OPTIMAL,
                new_layout: L::TRANSFER_SRC_OPTIMAL,
                src_stage: S::COPY | S::BLIT,
                src_access: A::TRANSFER_WRITE,
                dst_stage: S::BLIT,
                dst_access: A::TRANSFER_READ,
            }],
            &[],
        );
        let (next_width, next_height) = ((width / 2).max(1), (height / 2).max(1));
        let subresource = |mip_level| vk::ImageSubresourceLayers {
            aspect_mask: vk::ImageAspectFlags::COLOR,
            mip_level,
            base_array_layer: 0,
            layer_count: 1,
        };
        let blit = vk::ImageBlit {
            src_subresource: subresource(level - 1),
            src_offsets: [
                vk::Offset3D::default(),
                vk::Offset3D {
                    x: width,
                    y: height,
                    z: 1,
                },
            ],
            dst_subresource: subresource(level),
            dst_offsets: [
                vk::Offset3D::default(),
                vk::Offset3D {
                    x: next_width,
                    y: next_height,
                    z: 1,
                },
            ],
        };
        // SAFETY: level-1 is in TRANSFER_SRC and level in TRANSFER_DST, both inside the image.
        unsafe {
            device.cmd_blit_image(
                cmd,
                image.raw,
                L::TRANSFER_SRC_OPTIMAL,
                image.raw,
                L::TRANSFER_DST_OPTIMAL,
                &[blit],
                vk::Filter::LINEAR,
            )
        };
        barrier(
            device,
            cmd,
            &[to_shader(
                level - 1,
                L::TRANSFER_SRC_OPTIMAL,
                S::BLIT,
                A::TRANSFER_READ,
            )],
            &[],
        );
        (width, height) = (next_width, next_height);
    }
    barrier(
        device,
        cmd,
        &[to_shader(
            image.mip_levels - 1,
            L::TRANSFER_DST_OPTIMAL,
            S::COPY | S::BLIT,
            A::TRANSFER_WRITE,
        )],
        &[],
    );
}
