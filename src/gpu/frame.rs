//! The recording of one offscreen frame: clear, draws, resolve, copy back (the targets it
//! records into are `target.rs`'s), and the one rendering scope `Renderer::record` puts into
//! an engine's command buffer.

use ash::vk;

pub use super::target::{
    create_depth_image, HostPixels, RenderTarget, TargetKey, AUX_FORMAT, COLOR_FORMAT,
    DEPTH_FORMATS, LINEAR_FORMAT,
};
use super::{
    command::{barrier, buffer_barrier, ImageBarrier},
    image::Image,
};

/// One draw: its material's set, its buffers, its index ranges and the faces each culls, and
/// its slot in the frame's draw buffer (drawn as its first instance: mesh.vert's DRAW).
pub struct DrawCall {
    pub material_set: vk::DescriptorSet,
    pub vertex_buffer: vk::Buffer,
    pub index_buffer: vk::Buffer,
    /// Drawn in this order: one part for most draws; an open mesh's closed pieces, culled,
    /// apart from its open ones; an open part twice when its faces towards the camera go
    /// first (`Measure::use_fronts_first`).
    pub parts: Vec<DrawPart>,
    pub draw_index: u32,
    /// Whether the draw tests depth (not for a lone convex mesh, whose fragments never meet).
    pub depth_test: bool,
    /// Opaque, or drawn with `DrawState::mask_pipeline` (glTF's MASK) or
    /// `DrawState::blend_pipeline` (BLEND): after every opaque draw, in that order, and not in
    /// the depth pre-pass (whose vertex-only pipeline would write holes' and glass's depth).
    pub alpha: AlphaPass,
}

/// One `vkCmdDrawIndexed` of a draw: an index range and the faces it culls.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DrawPart {
    pub first_index: u32,
    pub index_count: u32,
    /// The faces to cull: the inward ones of closed pieces seen from outside, the back ones
    /// of a single-sided material, else none.
    pub cull: vk::CullModeFlags,
}

/// Which pipeline of a frame a draw is drawn with; draws come in this order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum AlphaPass {
    Opaque,
    Masked,
    Blended,
}

impl AlphaPass {
    /// The pass of a material's alpha mode.
    pub fn of(mode: crate::scene::AlphaMode) -> AlphaPass {
        match mode {
            crate::scene::AlphaMode::Opaque => AlphaPass::Opaque,
            crate::scene::AlphaMode::Mask { .. } => AlphaPass::Masked,
            crate::scene::AlphaMode::Blend => AlphaPass::Blended,
        }
    }
}

/// What the draws of a frame bind.
pub struct DrawState<'a> {
    /// The depth pre-pass's pipeline (`DepthPass::Prepass`) of the same variant, if the
    /// frame has one.
    pub depth_pipeline: Option<vk::Pipeline>,
    /// A pipeline of `MeshPipeline` matching the attachments' formats and samples.
    pub pipeline: vk::Pipeline,
    /// The alpha-mask variant's pipeline (depth LESS and written, with or without the
    /// pre-pass), when the frame has masked draws.
    pub mask_pipeline: Option<vk::Pipeline>,
    /// The same variant blending (depth LESS, not written), when it has blended draws.
    pub blend_pipeline: Option<vk::Pipeline>,
    pub layout: vk::PipelineLayout,
    /// The frame set: frame uniforms and draw buffer.
    pub frame_set: vk::DescriptorSet,
    /// Bytes from one draw record to the next: draw k binds the frame set at offset k times
    /// this (its record is the shaders' `drawBlock.draws[0]`).
    pub draw_stride: u32,
    /// The environment set, for a variant that samples one or a frame that shows it.
    pub environment_set: Option<vk::DescriptorSet>,
    /// The environment drawn behind the model (`DepthPass::Sky`), before the draws.
    pub sky_pipeline: Option<vk::Pipeline>,
    pub draws: &'a [DrawCall],
}

/// Everything one owned frame's commands use.
pub struct FrameCommands<'a> {
    pub target: &'a RenderTarget,
    /// Linear RGBA the colour target is cleared to.
    pub clear: [f32; 4],
    pub draw: DrawState<'a>,
    /// Queries 0 and 1 bracket the rendering when given.
    pub timestamps: Option<vk::QueryPool>,
}

/// A colour attachment of one rendering scope.
pub struct ColorAttachment {
    pub view: vk::ImageView,
    /// The single-sample view the samples of a multisampled `view` are averaged into.
    pub resolve: Option<vk::ImageView>,
}

/// The depth attachment of one rendering scope, in `DEPTH_ATTACHMENT_OPTIMAL`.
pub struct DepthAttachment {
    pub view: vk::ImageView,
    /// Clear to 1.0, or load what it holds (an engine's depth pre-pass).
    pub clear: bool,
    /// Keep the depth for later passes (an engine's image) or drop it (relief's own).
    pub store: bool,
}

/// The attachments of one rendering scope and what happens to them.
pub struct Attachments<'a> {
    pub extent: vk::Extent2D,
    pub colors: &'a [ColorAttachment],
    /// Linear clear colours, one per colour attachment; `None` loads what they hold.
    pub clear_colors: Option<&'a [[f32; 4]]>,
    /// Keep the multisampled colour once resolved (an engine's image) or drop it (relief's
    /// own: the resolve is what is read back).
    pub store_multisampled: bool,
    pub depth: DepthAttachment,
}

/// The barrier that makes a depth image ready for a frame that clears it: the previous
/// frame's depth writes come first (write-after-write), its contents are discarded.
pub fn depth_to_attachment(depth: &Image) -> ImageBarrier {
    use vk::{AccessFlags2 as A, ImageLayout as L, PipelineStageFlags2 as S};
    let depth_tests = S::EARLY_FRAGMENT_TESTS | S::LATE_FRAGMENT_TESTS;
    ImageBarrier {
        image: depth.raw,
        range: depth.all_levels(),
        old_layout: L::UNDEFINED,
        new_layout: L::DEPTH_ATTACHMENT_OPTIMAL,
        src_stage: depth_tests,
        src_access: A::DEPTH_STENCIL_ATTACHMENT_WRITE,
        dst_stage: depth_tests,
        dst_access: A::DEPTH_STENCIL_ATTACHMENT_READ | A::DEPTH_STENCIL_ATTACHMENT_WRITE,
    }
}

/// Records a whole frame: clear, draw, resolve (multisampled), copy every target to its
/// readback buffer.
pub fn record_frame(device: &ash::Device, cmd: vk::CommandBuffer, frame: &FrameCommands<'_>) {
    use vk::PipelineStageFlags2 as S;
    let target = frame.target;
    barrier(device, cmd, &to_attachments(target), &[]);
    if let Some(pool) = frame.timestamps {
        // SAFETY: outside any rendering scope; the pool has two queries and the previous
        // frame's results were read after its fence.
        unsafe {
            device.cmd_reset_query_pool(cmd, pool, 0, 2);
            device.cmd_write_timestamp2(cmd, S::ALL_COMMANDS, pool, 0);
        }
    }
    let colors: Vec<ColorAttachment> = target
        .color_images()
        .map(|color| ColorAttachment {
            view: color.drawn().view,
            resolve: color.multisampled.as_ref().map(|_| color.image.view),
        })
        .collect();
    let mut clears = vec![[0.0; 4]; colors.len()];
    clears[0] = frame.clear;
    let attachments = Attachments {
        extent: vk::Extent2D {
            width: target.key.width,
            height: target.key.height,
        },
        colors: &colors,
        clear_colors: Some(&clears),
        store_multisampled: false,
        depth: DepthAttachment {
            view: target.depth().view,
            clear: true,
            store: false,
        },
    };
    // SAFETY: the command buffer is recording (record_frame's caller); the barriers above put
    // every attachment in the layout named; the renderer keeps what the draws use alive.
    unsafe { record_rendering(device, cmd, &attachments, &frame.draw) };
    if let Some(pool) = frame.timestamps {
        // SAFETY: query 1 was reset above and is written once.
        unsafe { device.cmd_write_timestamp2(cmd, S::ALL_GRAPHICS, pool, 1) };
    }
    record_readback(device, cmd, target);
}

/// The barriers that put every attachment of the target in its attachment layout.
fn to_attachments(target: &RenderTarget) -> Vec<ImageBarrier> {
    use vk::{AccessFlags2 as A, ImageLayout as L, PipelineStageFlags2 as S};
    let to_attachment = |image: &Image| ImageBarrier {
        image: image.raw,
        range: image.all_levels(),
        old_layout: L::UNDEFINED,
        new_layout: L::COLOR_ATTACHMENT_OPTIMAL,
        // The previous frame on this target copied from it (write-after-read); one read in
        // place was read by the host after its fence, which orders it before this submission.
        src_stage: S::COPY,
        src_access: A::NONE,
        dst_stage: S::COLOR_ATTACHMENT_OUTPUT,
        dst_access: A::COLOR_ATTACHMENT_WRITE,
    };
    let mut barriers: Vec<ImageBarrier> = Vec::new();
    for color in target.color_images() {
        barriers.push(to_attachment(&color.image));
        if let Some(multisampled) = &color.multisampled {
            barriers.push(ImageBarrier {
                // The previous frame resolved from it (write-after-write on the attachment).
                src_stage: S::COLOR_ATTACHMENT_OUTPUT,
                src_access: A::COLOR_ATTACHMENT_WRITE,
                ..to_attachment(multisampled)
            });
        }
    }
    barriers.push(depth_to_attachment(target.depth()));
    barriers
}

/// After the rendering: each colour target to the host, read in place or copied into its
/// readback buffer.
fn record_readback(device: &ash::Device, cmd: vk::CommandBuffer, target: &RenderTarget) {
    use vk::{AccessFlags2 as A, ImageLayout as L, PipelineStageFlags2 as S};
    // The resolve is part of the colour attachment output stage (and writes), like the draws.
    // A target read in place goes to the host as it is (GENERAL: the layout the host may
    // read a linear image in); the others are copied into their readback buffers first.
    let rendered = |image: &Image, new_layout, dst_stage, dst_access| ImageBarrier {
        image: image.raw,
        range: image.all_levels(),
        old_layout: L::COLOR_ATTACHMENT_OPTIMAL,
        new_layout,
        src_stage: S::COLOR_ATTACHMENT_OUTPUT,
        src_access: A::COLOR_ATTACHMENT_WRITE,
        dst_stage,
        dst_access,
    };
    let after_rendering: Vec<ImageBarrier> = target
        .color_images()
        .map(|color| match color.in_place() {
            true => rendered(&color.image, L::GENERAL, S::HOST, A::HOST_READ),
            false => rendered(
                &color.image,
                L::TRANSFER_SRC_OPTIMAL,
                S::COPY,
                A::TRANSFER_READ,
            ),
        })
        .collect();
    barrier(device, cmd, &after_rendering, &[]);
    let mut to_host = Vec::new();
    for color in target.color_images() {
        let Some(readback) = &color.readback else {
            continue;
        };
        let region = color.image.level0_copy();
        // SAFETY: the image is in TRANSFER_SRC_OPTIMAL; the buffer holds a whole tight copy.
        unsafe {
            device.cmd_copy_image_to_buffer(
                cmd,
                color.image.raw,
                L::TRANSFER_SRC_OPTIMAL,
                readback.raw,
                &[region],
            )
        };
        to_host.push(buffer_barrier(
            readback.raw,
            (S::COPY, A::TRANSFER_WRITE),
            (S::HOST, A::HOST_READ),
        ));
    }
    if !to_host.is_empty() {
        barrier(device, cmd, &[], &to_host);
    }
}

/// Records one rendering scope: begin (clearing or loading), the draws, end (resolving
/// multisampled colour).
///
/// # Safety
/// `cmd` is a command buffer of the device in the recording state, outside any rendering
/// scope; the attachments' views are live, in the layouts `Attachments` names and made
/// visible to the attachment stages; the draws' pipeline, sets and buffers stay alive until
/// the command buffer has finished.
pub unsafe fn record_rendering(
    device: &ash::Device,
    cmd: vk::CommandBuffer,
    attachments: &Attachments<'_>,
    draw: &DrawState<'_>,
) {
    use vk::ImageLayout as L;
    let load = |clear: bool| match clear {
        true => vk::AttachmentLoadOp::CLEAR,
        false => vk::AttachmentLoadOp::LOAD,
    };
    let store = |keep: bool| match keep {
        true => vk::AttachmentStoreOp::STORE,
        false => vk::AttachmentStoreOp::DONT_CARE,
    };
    let color_attachments: Vec<_> = attachments
        .colors
        .iter()
        .enumerate()
        .map(|(i, color)| {
            let value = attachments
                .clear_colors
                .map_or([0.0; 4], |clears| clears[i]);
            let info = vk::RenderingAttachmentInfo::default()
                .image_view(color.view)
                .image_layout(L::COLOR_ATTACHMENT_OPTIMAL)
                .load_op(load(attachments.clear_colors.is_some()))
                .clear_value(vk::ClearValue {
                    color: vk::ClearColorValue { float32: value },
                });
            match color.resolve {
                // The samples are averaged into the single-sample image at the end of
                // rendering.
                Some(resolve) => info
                    .store_op(store(attachments.store_multisampled))
                    .resolve_mode(vk::ResolveModeFlags::AVERAGE)
                    .resolve_image_view(resolve)
                    .resolve_image_layout(L::COLOR_ATTACHMENT_OPTIMAL),
                None => info.store_op(vk::AttachmentStoreOp::STORE),
            }
        })
        .collect();
    let depth = &attachments.depth;
    let depth_attachment = vk::RenderingAttachmentInfo::default()
        .image_view(depth.view)
        .image_layout(L::DEPTH_ATTACHMENT_OPTIMAL)
        .load_op(load(depth.clear))
        .store_op(store(depth.store))
        .clear_value(vk::ClearValue {
            depth_stencil: vk::ClearDepthStencilValue {
                depth: 1.0,
                stencil: 0,
            },
        });
    let rendering = vk::RenderingInfo::default()
        .render_area(attachments.extent.into())
        .layer_count(1)
        .color_attachments(&color_attachments)
        .depth_attachment(&depth_attachment);
    // SAFETY: the caller's promise: recording, outside a rendering scope, layouts as named.
    unsafe { device.cmd_begin_rendering(cmd, &rendering) };
    if !draw.draws.is_empty() || draw.sky_pipeline.is_some() {
        record_draws(device, cmd, attachments.extent, draw);
    }
    // SAFETY: rendering was begun above in this command buffer.
    unsafe { device.cmd_end_rendering(cmd) };
}

/// The environment behind the model: one triangle over the frame, before the draws (which
/// set their own cull mode and depth test after it).
fn record_sky(device: &ash::Device, cmd: vk::CommandBuffer, sky: vk::Pipeline) {
    let graphics = vk::PipelineBindPoint::GRAPHICS;
    // SAFETY: inside the frame's rendering scope; the sky pipeline matches its attachments
    // and shares the layout, whose sets 0 and 2 (all it reads) are bound.
    unsafe { device.cmd_bind_pipeline(cmd, graphics, sky) };
    // SAFETY: both are dynamic states of the pipeline bound above.
    unsafe { device.cmd_set_cull_mode(cmd, vk::CullModeFlags::NONE) };
    // SAFETY: as above.
    unsafe { device.cmd_set_depth_test_enable(cmd, false) };
    // SAFETY: the pipeline takes no vertex input: three vertices from gl_VertexIndex.
    unsafe { device.cmd_draw(cmd, 3, 1, 0, 0) };
}

/// Binds the pipeline and the frame set once, then per draw only what changes: the material
/// set and the buffers when they differ from the previous draw's, and the draw index.
fn record_draws(
    device: &ash::Device,
    cmd: vk::CommandBuffer,
    extent: vk::Extent2D,
    frame: &DrawState<'_>,
) {
    let viewport = vk::Viewport {
        x: 0.0,
        y: 0.0,
        width: extent.width as f32,
        height: extent.height as f32,
        min_depth: 0.0,
        max_depth: 1.0,
    };
    let graphics = vk::PipelineBindPoint::GRAPHICS;
    // SAFETY: the command buffer is inside a rendering scope compatible with the pipeline; the
    // frame set is live until the frame's fence signals.
    unsafe {
        device.cmd_set_viewport(cmd, 0, &[viewport]);
        device.cmd_set_scissor(cmd, 0, &[extent.into()]);
        bind_draw_record(device, cmd, frame, 0);
        if let Some(set) = frame.environment_set {
            device.cmd_bind_descriptor_sets(
                cmd,
                graphics,
                frame.layout,
                crate::gpu::pipeline::ENVIRONMENT_SET,
                &[set],
                &[],
            );
        }
    }
    if let Some(sky) = frame.sky_pipeline {
        record_sky(device, cmd, sky);
    }
    let mut bound_material = vk::DescriptorSet::null();
    // The frame set was bound above at draw 0's record.
    let mut bound_record = 0;
    let mut bound_vertices = vk::Buffer::null();
    let mut bound_indices = vk::Buffer::null();
    // Dynamic state, set before the first draw and then when it changes.
    let mut bound_cull: Option<vk::CullModeFlags> = None;
    let mut bound_depth_test: Option<bool> = None;
    // Twice: the depth pre-pass, then the shading pass. Both pipelines share the layout, so
    // sets and buffers stay bound across the switch.
    let passes = frame.depth_pipeline.map(|depth| (depth, false)).into_iter();
    for (pipeline, shading) in passes.chain([(frame.pipeline, true)]) {
        // SAFETY: as above; both pipelines match the rendering scope's attachments.
        unsafe { device.cmd_bind_pipeline(cmd, graphics, pipeline) };
        let mut bound_pass = AlphaPass::Opaque;
        for draw in frame.draws {
            if draw.alpha != AlphaPass::Opaque && !shading {
                continue;
            }
            if draw.alpha != bound_pass {
                bound_pass = draw.alpha;
                let pipeline = match draw.alpha {
                    AlphaPass::Opaque => Some(frame.pipeline),
                    AlphaPass::Masked => frame.mask_pipeline,
                    AlphaPass::Blended => frame.blend_pipeline,
                };
                if let Some(pipeline) = pipeline {
                    // SAFETY: as above; the alpha pipelines share the layout.
                    unsafe { device.cmd_bind_pipeline(cmd, graphics, pipeline) };
                }
            }
            // SAFETY: as above; the material set and the buffers are live until the frame's
            // fence signals (the renderer does not destroy them while a frame is in flight).
            unsafe {
                // The pre-pass's vertex shader reads no material.
                if shading && draw.material_set != bound_material {
                    device.cmd_bind_descriptor_sets(
                        cmd,
                        graphics,
                        frame.layout,
                        crate::gpu::pipeline::MATERIAL_SET,
                        &[draw.material_set],
                        &[],
                    );
                    bound_material = draw.material_set;
                }
                if draw.draw_index != bound_record {
                    bind_draw_record(device, cmd, frame, draw.draw_index);
                    bound_record = draw.draw_index;
                }
                if bound_depth_test != Some(draw.depth_test) {
                    device.cmd_set_depth_test_enable(cmd, draw.depth_test);
                    bound_depth_test = Some(draw.depth_test);
                }
                if draw.vertex_buffer != bound_vertices {
                    device.cmd_bind_vertex_buffers(cmd, 0, &[draw.vertex_buffer], &[0]);
                    bound_vertices = draw.vertex_buffer;
                }
                if draw.index_buffer != bound_indices {
                    device.cmd_bind_index_buffer(cmd, draw.index_buffer, 0, vk::IndexType::UINT32);
                    bound_indices = draw.index_buffer;
                }
                for part in &draw.parts {
                    if bound_cull != Some(part.cull) {
                        device.cmd_set_cull_mode(cmd, part.cull);
                        bound_cull = Some(part.cull);
                    }
                    // One instance; the record is the one bound above.
                    device.cmd_draw_indexed(cmd, part.index_count, 1, part.first_index, 0, 0);
                }
            }
        }
    }
}

/// Binds the frame set with draw `draw_index`'s record at its dynamic offset: the shaders
/// read the record at a constant index (lavapipe loads one read at the instance index lane
/// by lane, for every vertex).
///
/// # Safety
/// `cmd` is recording, and the frame set and layout are live until it completes.
unsafe fn bind_draw_record(
    device: &ash::Device,
    cmd: vk::CommandBuffer,
    frame: &DrawState<'_>,
    draw_index: u32,
) {
    // SAFETY: the caller's promise.
    unsafe {
        device.cmd_bind_descriptor_sets(
            cmd,
            vk::PipelineBindPoint::GRAPHICS,
            frame.layout,
            crate::gpu::pipeline::FRAME_SET,
            &[frame.frame_set],
            &[draw_index * frame.draw_stride],
        );
    }
}
