//! The offscreen frame: colour and depth targets, the host-visible readback buffer, and the
//! recording of one frame (clear, draw, copy the colour target into the readback buffer).

use ash::vk;
use gpu_allocator::MemoryLocation;

use super::{
    buffer::{Buffer, BufferDesc},
    command::{barrier, ImageBarrier},
    context::Context,
    image::{Image, ImageDesc},
    pipeline::MeshPipeline,
};
use crate::error::Result;

/// Colour target format: sRGB, so shaders write linear light and the bytes read back are the
/// sRGB-encoded values a PNG stores.
pub const COLOR_FORMAT: vk::Format = vk::Format::R8G8B8A8_SRGB;
/// Readback is 4 bytes a pixel, rows tightly packed (bufferRowLength = 0): any width works.
pub const BYTES_PER_PIXEL: u64 = 4;

/// The depth formats relief can use, best first (the spec guarantees one of the first two).
pub const DEPTH_FORMATS: [vk::Format; 3] = [
    vk::Format::D32_SFLOAT,
    vk::Format::X8_D24_UNORM_PACK32,
    vk::Format::D16_UNORM,
];

/// Colour and depth targets of one size, with the buffer the colour target is copied into.
pub struct RenderTarget {
    pub color: Image,
    pub depth: Image,
    pub readback: Buffer,
}

impl RenderTarget {
    /// # Errors
    /// A failed image or buffer creation.
    pub fn create(
        context: &mut Context,
        width: u32,
        height: u32,
        depth_format: vk::Format,
    ) -> Result<Self> {
        let color = Image::create(
            context,
            &ImageDesc {
                name: "colour target",
                width,
                height,
                format: COLOR_FORMAT,
                usage: vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::TRANSFER_SRC,
                aspect: vk::ImageAspectFlags::COLOR,
                mip_levels: 1,
            },
        )?;
        let depth = Image::create(
            context,
            &ImageDesc {
                name: "depth target",
                width,
                height,
                format: depth_format,
                usage: vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT,
                aspect: vk::ImageAspectFlags::DEPTH,
                mip_levels: 1,
            },
        );
        let depth = match depth {
            Ok(depth) => depth,
            Err(e) => {
                color.destroy(context);
                return Err(e);
            }
        };
        let readback = Buffer::create(
            context,
            &BufferDesc {
                name: "readback buffer",
                size: u64::from(width) * u64::from(height) * BYTES_PER_PIXEL,
                usage: vk::BufferUsageFlags::TRANSFER_DST,
                location: MemoryLocation::GpuToCpu,
            },
        );
        match readback {
            Ok(readback) => Ok(RenderTarget {
                color,
                depth,
                readback,
            }),
            Err(e) => {
                color.destroy(context);
                depth.destroy(context);
                Err(e)
            }
        }
    }

    pub fn width(&self) -> u32 {
        self.color.width
    }

    pub fn height(&self) -> u32 {
        self.color.height
    }

    /// Destroys the targets and the readback buffer. The GPU must be done with them.
    pub fn destroy(self, context: &mut Context) {
        self.color.destroy(context);
        self.depth.destroy(context);
        self.readback.destroy(context);
    }
}

/// One indexed draw with its bound resources.
pub struct DrawCall<'a> {
    pub pipeline: &'a MeshPipeline,
    pub descriptor_set: vk::DescriptorSet,
    pub vertex_buffer: vk::Buffer,
    pub index_buffer: vk::Buffer,
    pub index_count: u32,
}

/// Records a whole frame: clear to `clear` (linear RGBA), draw, copy to the readback buffer.
pub fn record_frame(
    device: &ash::Device,
    cmd: vk::CommandBuffer,
    target: &RenderTarget,
    clear: [f32; 4],
    draw: Option<&DrawCall<'_>>,
) {
    use vk::{AccessFlags2 as A, ImageLayout as L, PipelineStageFlags2 as S};
    let depth_tests = S::EARLY_FRAGMENT_TESTS | S::LATE_FRAGMENT_TESTS;
    // The previous frame copied the colour target and wrote the depth target: wait on both
    // before this frame's clears (write-after-read and write-after-write hazards).
    barrier(
        device,
        cmd,
        &[
            ImageBarrier {
                image: target.color.raw,
                range: target.color.all_levels(),
                old_layout: L::UNDEFINED,
                new_layout: L::COLOR_ATTACHMENT_OPTIMAL,
                src_stage: S::COPY,
                src_access: A::NONE,
                dst_stage: S::COLOR_ATTACHMENT_OUTPUT,
                dst_access: A::COLOR_ATTACHMENT_WRITE,
            },
            ImageBarrier {
                image: target.depth.raw,
                range: target.depth.all_levels(),
                old_layout: L::UNDEFINED,
                new_layout: L::DEPTH_ATTACHMENT_OPTIMAL,
                src_stage: depth_tests,
                src_access: A::DEPTH_STENCIL_ATTACHMENT_WRITE,
                dst_stage: depth_tests,
                dst_access: A::DEPTH_STENCIL_ATTACHMENT_READ | A::DEPTH_STENCIL_ATTACHMENT_WRITE,
            },
        ],
        &[],
    );
    let extent = vk::Extent2D {
        width: target.width(),
        height: target.height(),
    };
    let color_attachments = [vk::RenderingAttachmentInfo::default()
        .image_view(target.color.view)
        .image_layout(L::COLOR_ATTACHMENT_OPTIMAL)
        .load_op(vk::AttachmentLoadOp::CLEAR)
        .store_op(vk::AttachmentStoreOp::STORE)
        .clear_value(vk::ClearValue {
            color: vk::ClearColorValue { float32: clear },
        })];
    let depth_attachment = vk::RenderingAttachmentInfo::default()
        .image_view(target.depth.view)
        .image_layout(L::DEPTH_ATTACHMENT_OPTIMAL)
        .load_op(vk::AttachmentLoadOp::CLEAR)
        .store_op(vk::AttachmentStoreOp::DONT_CARE)
        .clear_value(vk::ClearValue {
            depth_stencil: vk::ClearDepthStencilValue {
                depth: 1.0,
                stencil: 0,
            },
        });
    let rendering = vk::RenderingInfo::default()
        .render_area(extent.into())
        .layer_count(1)
        .color_attachments(&color_attachments)
        .depth_attachment(&depth_attachment);
    // SAFETY: the command buffer is recording and the attachments are in the layouts named.
    unsafe { device.cmd_begin_rendering(cmd, &rendering) };
    if let Some(draw) = draw {
        record_draw(device, cmd, extent, draw);
    }
    // SAFETY: rendering was begun above in this command buffer.
    unsafe { device.cmd_end_rendering(cmd) };
    barrier(
        device,
        cmd,
        &[ImageBarrier {
            image: target.color.raw,
            range: target.color.all_levels(),
            old_layout: L::COLOR_ATTACHMENT_OPTIMAL,
            new_layout: L::TRANSFER_SRC_OPTIMAL,
            src_stage: S::COLOR_ATTACHMENT_OUTPUT,
            src_access: A::COLOR_ATTACHMENT_WRITE,
            dst_stage: S::COPY,
            dst_access: A::TRANSFER_READ,
        }],
        &[],
    );
    let region = vk::BufferImageCopy {
        buffer_offset: 0,
        buffer_row_length: 0,
        buffer_image_height: 0,
        image_subresource: vk::ImageSubresourceLayers {
            aspect_mask: vk::ImageAspectFlags::COLOR,
            mip_level: 0,
            base_array_layer: 0,
            layer_count: 1,
        },
        image_offset: vk::Offset3D::default(),
        image_extent: vk::Extent3D {
            width: extent.width,
            height: extent.height,
            depth: 1,
        },
    };
    // SAFETY: the image is in TRANSFER_SRC_OPTIMAL; the buffer holds width*height*4 bytes.
    unsafe {
        device.cmd_copy_image_to_buffer(
            cmd,
            target.color.raw,
            L::TRANSFER_SRC_OPTIMAL,
            target.readback.raw,
            &[region],
        )
    };
    let to_host = vk::BufferMemoryBarrier2::default()
        .buffer(target.readback.raw)
        .offset(0)
        .size(vk::WHOLE_SIZE)
        .src_stage_mask(S::COPY)
        .src_access_mask(A::TRANSFER_WRITE)
        .dst_stage_mask(S::HOST)
        .dst_access_mask(A::HOST_READ)
        .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED);
    barrier(device, cmd, &[], &[to_host]);
}

fn record_draw(
    device: &ash::Device,
    cmd: vk::CommandBuffer,
    extent: vk::Extent2D,
    draw: &DrawCall<'_>,
) {
    let viewport = vk::Viewport {
        x: 0.0,
        y: 0.0,
        width: extent.width as f32,
        height: extent.height as f32,
        min_depth: 0.0,
        max_depth: 1.0,
    };
    // SAFETY: the command buffer is inside a rendering scope compatible with the pipeline; the
    // buffers and the descriptor set are live until the frame's fence signals.
    unsafe {
        device.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, draw.pipeline.raw);
        device.cmd_set_viewport(cmd, 0, &[viewport]);
        device.cmd_set_scissor(cmd, 0, &[extent.into()]);
        device.cmd_bind_descriptor_sets(
            cmd,
            vk::PipelineBindPoint::GRAPHICS,
            draw.pipeline.layout,
            0,
            &[draw.descriptor_set],
            &[],
        );
        device.cmd_bind_vertex_buffers(cmd, 0, &[draw.vertex_buffer], &[0]);
        device.cmd_bind_index_buffer(cmd, draw.index_buffer, 0, vk::IndexType::UINT32);
        device.cmd_draw_indexed(cmd, draw.index_count, 1, 0, 0, 0);
    }
}
