//! The offscreen frame: colour and depth targets, optional float normal and position targets,
//! host-visible readback buffers, and the recording of one frame (clear, draw, copy back).

use ash::vk;
use gpu_allocator::MemoryLocation;

use super::{
    buffer::{Buffer, BufferDesc},
    command::{barrier, ImageBarrier},
    context::Context,
    image::{Image, ImageDesc},
};
use crate::error::Result;

/// Colour target format: sRGB, so shaders write linear light and the bytes read back are the
/// sRGB-encoded values a PNG stores.
pub const COLOR_FORMAT: vk::Format = vk::Format::R8G8B8A8_SRGB;
/// Float targets for measurement: the shading normal and the object-space position.
pub const AUX_FORMAT: vk::Format = vk::Format::R32G32B32A32_SFLOAT;
const AUX_BYTES_PER_PIXEL: u64 = 16;
/// Readback is 4 bytes a pixel, rows tightly packed (bufferRowLength = 0): any width works.
pub const BYTES_PER_PIXEL: u64 = 4;

/// The depth formats relief can use, best first (the spec guarantees one of the first two).
pub const DEPTH_FORMATS: [vk::Format; 3] = [
    vk::Format::D32_SFLOAT,
    vk::Format::X8_D24_UNORM_PACK32,
    vk::Format::D16_UNORM,
];

/// An image with the host-visible buffer it is copied into.
pub struct ReadbackImage {
    pub image: Image,
    pub readback: Buffer,
}

impl ReadbackImage {
    fn create(
        context: &mut Context,
        name: &str,
        width: u32,
        height: u32,
        format: vk::Format,
        bytes_per_pixel: u64,
    ) -> Result<Self> {
        let image = Image::create(
            context,
            &ImageDesc {
                name,
                width,
                height,
                format,
                usage: vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::TRANSFER_SRC,
                aspect: vk::ImageAspectFlags::COLOR,
                mip_levels: 1,
            },
        )?;
        let readback = Buffer::create(
            context,
            &BufferDesc {
                name: &format!("{name} readback"),
                size: u64::from(width) * u64::from(height) * bytes_per_pixel,
                usage: vk::BufferUsageFlags::TRANSFER_DST,
                location: MemoryLocation::GpuToCpu,
            },
        );
        match readback {
            Ok(readback) => Ok(ReadbackImage { image, readback }),
            Err(e) => {
                image.destroy(context);
                Err(e)
            }
        }
    }

    fn destroy(self, context: &mut Context) {
        self.image.destroy(context);
        self.readback.destroy(context);
    }
}

/// Colour and depth targets of one size, the float targets when measuring, and readbacks.
pub struct RenderTarget {
    pub color: ReadbackImage,
    pub depth: Image,
    /// Shading normal and object position, RGBA32F, for measurement.
    pub aux: Option<[ReadbackImage; 2]>,
}

impl RenderTarget {
    /// # Errors
    /// A failed image or buffer creation.
    pub fn create(
        context: &mut Context,
        width: u32,
        height: u32,
        depth_format: vk::Format,
        with_aux: bool,
    ) -> Result<Self> {
        let color = ReadbackImage::create(
            context,
            "colour target",
            width,
            height,
            COLOR_FORMAT,
            BYTES_PER_PIXEL,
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
        let mut target = match depth {
            Ok(depth) => RenderTarget {
                color,
                depth,
                aux: None,
            },
            Err(e) => {
                color.destroy(context);
                return Err(e);
            }
        };
        if with_aux {
            let aux = ReadbackImage::create(
                context,
                "normal target",
                width,
                height,
                AUX_FORMAT,
                AUX_BYTES_PER_PIXEL,
            )
            .and_then(|normal| {
                match ReadbackImage::create(
                    context,
                    "position target",
                    width,
                    height,
                    AUX_FORMAT,
                    AUX_BYTES_PER_PIXEL,
                ) {
                    Ok(position) => Ok([normal, position]),
                    Err(e) => {
                        normal.destroy(context);
                        Err(e)
                    }
                }
            });
            match aux {
                Ok(aux) => target.aux = Some(aux),
                Err(e) => {
                    target.destroy(context);
                    return Err(e);
                }
            }
        }
        Ok(target)
    }

    pub fn width(&self) -> u32 {
        self.color.image.width
    }

    pub fn height(&self) -> u32 {
        self.color.image.height
    }

    /// Destroys every image and buffer. The GPU must be done with them.
    pub fn destroy(self, context: &mut Context) {
        self.color.destroy(context);
        self.depth.destroy(context);
        for aux in self.aux.into_iter().flatten() {
            aux.destroy(context);
        }
    }

    fn color_images(&self) -> impl Iterator<Item = &ReadbackImage> {
        std::iter::once(&self.color).chain(self.aux.iter().flatten())
    }
}

/// One indexed draw with its bound resources.
pub struct DrawCall {
    /// A pipeline of `MeshPipeline` matching the target's attachments.
    pub pipeline: vk::Pipeline,
    pub layout: vk::PipelineLayout,
    pub descriptor_set: vk::DescriptorSet,
    pub vertex_buffer: vk::Buffer,
    pub index_buffer: vk::Buffer,
    pub index_count: u32,
}

/// Records a whole frame: clear to `clear` (linear RGBA), draw, copy every target to its
/// readback buffer. With `timestamps`, queries 0 and 1 bracket the rendering.
pub fn record_frame(
    device: &ash::Device,
    cmd: vk::CommandBuffer,
    target: &RenderTarget,
    clear: [f32; 4],
    draw: Option<&DrawCall>,
    timestamps: Option<vk::QueryPool>,
) {
    use vk::{AccessFlags2 as A, ImageLayout as L, PipelineStageFlags2 as S};
    let depth_tests = S::EARLY_FRAGMENT_TESTS | S::LATE_FRAGMENT_TESTS;
    // The previous frame copied the colour targets and wrote the depth target: wait on both
    // before this frame's clears (write-after-read and write-after-write hazards).
    let mut to_attachment: Vec<ImageBarrier> = target
        .color_images()
        .map(|color| ImageBarrier {
            image: color.image.raw,
            range: color.image.all_levels(),
            old_layout: L::UNDEFINED,
            new_layout: L::COLOR_ATTACHMENT_OPTIMAL,
            src_stage: S::COPY,
            src_access: A::NONE,
            dst_stage: S::COLOR_ATTACHMENT_OUTPUT,
            dst_access: A::COLOR_ATTACHMENT_WRITE,
        })
        .collect();
    to_attachment.push(ImageBarrier {
        image: target.depth.raw,
        range: target.depth.all_levels(),
        old_layout: L::UNDEFINED,
        new_layout: L::DEPTH_ATTACHMENT_OPTIMAL,
        src_stage: depth_tests,
        src_access: A::DEPTH_STENCIL_ATTACHMENT_WRITE,
        dst_stage: depth_tests,
        dst_access: A::DEPTH_STENCIL_ATTACHMENT_READ | A::DEPTH_STENCIL_ATTACHMENT_WRITE,
    });
    barrier(device, cmd, &to_attachment, &[]);
    if let Some(pool) = timestamps {
        // SAFETY: outside any rendering scope; the pool has two queries and the previous
        // frame's results were read after its fence.
        unsafe {
            device.cmd_reset_query_pool(cmd, pool, 0, 2);
            device.cmd_write_timestamp2(cmd, S::ALL_COMMANDS, pool, 0);
        }
    }
    let extent = vk::Extent2D {
        width: target.width(),
        height: target.height(),
    };
    let color_attachments: Vec<_> = target
        .color_images()
        .enumerate()
        .map(|(i, color)| {
            let value = if i == 0 { clear } else { [0.0; 4] };
            vk::RenderingAttachmentInfo::default()
                .image_view(color.image.view)
                .image_layout(L::COLOR_ATTACHMENT_OPTIMAL)
                .load_op(vk::AttachmentLoadOp::CLEAR)
                .store_op(vk::AttachmentStoreOp::STORE)
                .clear_value(vk::ClearValue {
                    color: vk::ClearColorValue { float32: value },
                })
        })
        .collect();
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
    if let Some(pool) = timestamps {
        // SAFETY: query 1 was reset above and is written once.
        unsafe { device.cmd_write_timestamp2(cmd, S::ALL_GRAPHICS, pool, 1) };
    }
    let to_transfer: Vec<ImageBarrier> = target
        .color_images()
        .map(|color| ImageBarrier {
            image: color.image.raw,
            range: color.image.all_levels(),
            old_layout: L::COLOR_ATTACHMENT_OPTIMAL,
            new_layout: L::TRANSFER_SRC_OPTIMAL,
            src_stage: S::COLOR_ATTACHMENT_OUTPUT,
            src_access: A::COLOR_ATTACHMENT_WRITE,
            dst_stage: S::COPY,
            dst_access: A::TRANSFER_READ,
        })
        .collect();
    barrier(device, cmd, &to_transfer, &[]);
    let mut to_host = Vec::new();
    for color in target.color_images() {
        let region = color.image.level0_copy();
        // SAFETY: the image is in TRANSFER_SRC_OPTIMAL; the buffer holds a whole tight copy.
        unsafe {
            device.cmd_copy_image_to_buffer(
                cmd,
                color.image.raw,
                L::TRANSFER_SRC_OPTIMAL,
                color.readback.raw,
                &[region],
            )
        };
        to_host.push(
            vk::BufferMemoryBarrier2::default()
                .buffer(color.readback.raw)
                .offset(0)
                .size(vk::WHOLE_SIZE)
                .src_stage_mask(S::COPY)
                .src_access_mask(A::TRANSFER_WRITE)
                .dst_stage_mask(S::HOST)
                .dst_access_mask(A::HOST_READ)
                .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED),
        );
    }
    barrier(device, cmd, &[], &to_host);
}

fn record_draw(
    device: &ash::Device,
    cmd: vk::CommandBuffer,
    extent: vk::Extent2D,
    draw: &DrawCall,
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
        device.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, draw.pipeline);
        device.cmd_set_viewport(cmd, 0, &[viewport]);
        device.cmd_set_scissor(cmd, 0, &[extent.into()]);
        device.cmd_bind_descriptor_sets(
            cmd,
            vk::PipelineBindPoint::GRAPHICS,
            draw.layout,
            0,
            &[draw.descriptor_set],
            &[],
        );
        device.cmd_bind_vertex_buffers(cmd, 0, &[draw.vertex_buffer], &[0]);
        device.cmd_bind_index_buffer(cmd, draw.index_buffer, 0, vk::IndexType::UINT32);
        device.cmd_draw_indexed(cmd, draw.index_count, 1, 0, 0, 0);
    }
}
