//! The engine's recording: its barriers and copies around relief's pass (record_before,
//! record_after, record_engine_frame), its frame loop (render_frames, render_frames_read)
//! and the frames it renders (orbit_frames).

use relief::{
    ash::{self, vk},
    glam::{DMat4, DVec3, Quat},
    image::RgbaImage,
    Draw, FrameDesc, Renderer,
};

use super::frames::{
    all_aspects, external_target, has_stencil, range, EngineFrame, EngineFrames, EngineReadback,
    TargetOptions, DEPTH_OFFSET, STENCIL_OFFSET,
};
use super::{AnyResult, Engine, FRAMES_IN_FLIGHT, SIZE};

/// One image barrier of the engine's, over `aspect`.
#[allow(clippy::too_many_arguments)]
fn image_barrier(
    image: vk::Image,
    aspect: vk::ImageAspectFlags,
    old: vk::ImageLayout,
    new: vk::ImageLayout,
    src_stage: vk::PipelineStageFlags2,
    src_access: vk::AccessFlags2,
    dst_stage: vk::PipelineStageFlags2,
    dst_access: vk::AccessFlags2,
) -> vk::ImageMemoryBarrier2<'static> {
    vk::ImageMemoryBarrier2::default()
        .image(image)
        .subresource_range(range(aspect))
        .old_layout(old)
        .new_layout(new)
        .src_stage_mask(src_stage)
        .src_access_mask(src_access)
        .dst_stage_mask(dst_stage)
        .dst_access_mask(dst_access)
}

/// The engine's work before relief: its images into the states relief's contract asks for
/// and, with `drawn_before`, filled with its values (as if it had drawn into them).
///
/// # Safety
/// `cmd` is recording, outside any rendering scope; the images are live.
unsafe fn record_before(device: &ash::Device, frame: &EngineFrame, options: &TargetOptions) {
    use vk::{AccessFlags2 as A, ImageLayout as L, PipelineStageFlags2 as S};
    let depth_tests = S::EARLY_FRAGMENT_TESTS | S::LATE_FRAGMENT_TESTS;
    let (color_aspect, depth_aspect) = (vk::ImageAspectFlags::COLOR, vk::ImageAspectFlags::DEPTH);
    let depth_all = all_aspects(options.depth_format);
    let mut first = Vec::new();
    let mut then = Vec::new();
    match options.drawn_before {
        None => {
            // COLOR_ATTACHMENT_OPTIMAL, ready for COLOR_ATTACHMENT_OUTPUT writes (the last
            // frame on the image copied from it: write after read), and the depth in
            // DEPTH_ATTACHMENT_OPTIMAL after the last frame's depth writes and copy.
            first.push(image_barrier(
                frame.color.image,
                color_aspect,
                L::UNDEFINED,
                L::COLOR_ATTACHMENT_OPTIMAL,
                S::COPY,
                A::NONE,
                S::COLOR_ATTACHMENT_OUTPUT,
                A::COLOR_ATTACHMENT_WRITE,
            ));
            if let Some(multisampled) = &frame.multisampled {
                first.push(image_barrier(
                    multisampled.image,
                    color_aspect,
                    L::UNDEFINED,
                    L::COLOR_ATTACHMENT_OPTIMAL,
                    S::COLOR_ATTACHMENT_OUTPUT,
                    A::COLOR_ATTACHMENT_WRITE,
                    S::COLOR_ATTACHMENT_OUTPUT,
                    A::COLOR_ATTACHMENT_WRITE,
                ));
            }
            if let Some(depth) = &frame.depth {
                first.push(image_barrier(
                    depth.image,
                    depth_aspect,
                    L::UNDEFINED,
                    L::DEPTH_ATTACHMENT_OPTIMAL,
                    depth_tests | S::COPY,
                    A::DEPTH_STENCIL_ATTACHMENT_WRITE,
                    depth_tests,
                    A::DEPTH_STENCIL_ATTACHMENT_READ | A::DEPTH_STENCIL_ATTACHMENT_WRITE,
                ));
            }
        }
        Some(before) => {
            let to_clear = |image, aspect| {
                image_barrier(
                    image,
                    aspect,
                    L::UNDEFINED,
                    L::TRANSFER_DST_OPTIMAL,
                    S::COPY,
                    A::NONE,
                    S::CLEAR,
                    A::TRANSFER_WRITE,
                )
            };
            first.push(to_clear(frame.color.image, color_aspect));
            then.push(image_barrier(
                frame.color.image,
                color_aspect,
                L::TRANSFER_DST_OPTIMAL,
                L::COLOR_ATTACHMENT_OPTIMAL,
                S::CLEAR,
                A::TRANSFER_WRITE,
                S::COLOR_ATTACHMENT_OUTPUT,
                A::COLOR_ATTACHMENT_READ | A::COLOR_ATTACHMENT_WRITE,
            ));
            if let Some(depth) = &frame.depth {
                first.push(to_clear(depth.image, depth_all));
                then.push(image_barrier(
                    depth.image,
                    depth_aspect,
                    L::TRANSFER_DST_OPTIMAL,
                    L::DEPTH_ATTACHMENT_OPTIMAL,
                    S::CLEAR,
                    A::TRANSFER_WRITE,
                    depth_tests,
                    A::DEPTH_STENCIL_ATTACHMENT_READ | A::DEPTH_STENCIL_ATTACHMENT_WRITE,
                ));
                if has_stencil(options.depth_format) {
                    // The stencil waits in its own layout while relief draws: relief never
                    // attaches it (separateDepthStencilLayouts).
                    then.push(image_barrier(
                        depth.image,
                        vk::ImageAspectFlags::STENCIL,
                        L::TRANSFER_DST_OPTIMAL,
                        L::TRANSFER_SRC_OPTIMAL,
                        S::CLEAR,
                        A::TRANSFER_WRITE,
                        S::COPY,
                        A::TRANSFER_READ,
                    ));
                }
            }
            // SAFETY: the caller's promise; the images were moved to TRANSFER_DST_OPTIMAL.
            unsafe {
                device.cmd_pipeline_barrier2(
                    frame.cmd,
                    &vk::DependencyInfo::default().image_memory_barriers(&first),
                );
                first.clear();
                let color = vk::ClearColorValue {
                    float32: before.color,
                };
                device.cmd_clear_color_image(
                    frame.cmd,
                    frame.color.image,
                    L::TRANSFER_DST_OPTIMAL,
                    &color,
                    &[range(color_aspect)],
                );
                if let Some(depth) = &frame.depth {
                    let value = vk::ClearDepthStencilValue {
                        depth: before.depth,
                        stencil: before.stencil,
                    };
                    device.cmd_clear_depth_stencil_image(
                        frame.cmd,
                        depth.image,
                        L::TRANSFER_DST_OPTIMAL,
                        &value,
                        &[range(depth_all)],
                    );
                }
            }
        }
    }
    first.extend(then);
    // SAFETY: the caller's promise.
    unsafe {
        device.cmd_pipeline_barrier2(
            frame.cmd,
            &vk::DependencyInfo::default().image_memory_barriers(&first),
        )
    };
}

/// The engine's work after relief: every image it reads back copied into the readback
/// buffer, made visible to the host.
///
/// # Safety
/// As [`record_before`], after relief's pass.
unsafe fn record_after(device: &ash::Device, frame: &EngineFrame, options: &TargetOptions) {
    use vk::{AccessFlags2 as A, ImageLayout as L, PipelineStageFlags2 as S};
    let depth_tests = S::EARLY_FRAGMENT_TESTS | S::LATE_FRAGMENT_TESTS;
    // After relief: written in COLOR_ATTACHMENT_OUTPUT, still COLOR_ATTACHMENT_OPTIMAL; the
    // depth written in the fragment tests, still DEPTH_ATTACHMENT_OPTIMAL.
    let mut after = vec![image_barrier(
        frame.color.image,
        vk::ImageAspectFlags::COLOR,
        L::COLOR_ATTACHMENT_OPTIMAL,
        L::TRANSFER_SRC_OPTIMAL,
        S::COLOR_ATTACHMENT_OUTPUT,
        A::COLOR_ATTACHMENT_WRITE,
        S::COPY,
        A::TRANSFER_READ,
    )];
    let depth = frame.depth.as_ref().filter(|_| options.samples == 1);
    if let Some(depth) = depth {
        after.push(image_barrier(
            depth.image,
            vk::ImageAspectFlags::DEPTH,
            L::DEPTH_ATTACHMENT_OPTIMAL,
            L::TRANSFER_SRC_OPTIMAL,
            depth_tests,
            A::DEPTH_STENCIL_ATTACHMENT_WRITE,
            S::COPY,
            A::TRANSFER_READ,
        ));
    }
    let copy = |aspect_mask, offset| {
        vk::BufferImageCopy::default()
            .buffer_offset(offset)
            .image_subresource(vk::ImageSubresourceLayers {
                aspect_mask,
                mip_level: 0,
                base_array_layer: 0,
                layer_count: 1,
            })
            .image_extent(vk::Extent3D {
                width: SIZE,
                height: SIZE,
                depth: 1,
            })
    };
    let to_host = [vk::BufferMemoryBarrier2::default()
        .buffer(frame.readback)
        .size(vk::WHOLE_SIZE)
        .src_stage_mask(S::COPY)
        .src_access_mask(A::TRANSFER_WRITE)
        .dst_stage_mask(S::HOST)
        .dst_access_mask(A::HOST_READ)];
    // SAFETY: the caller's promise; each image is in TRANSFER_SRC_OPTIMAL when copied (the
    // stencil since `record_before`, which runs only with a drawn-before stencil).
    unsafe {
        device.cmd_pipeline_barrier2(
            frame.cmd,
            &vk::DependencyInfo::default().image_memory_barriers(&after),
        );
        let color = copy(vk::ImageAspectFlags::COLOR, 0);
        let source = L::TRANSFER_SRC_OPTIMAL;
        device.cmd_copy_image_to_buffer(
            frame.cmd,
            frame.color.image,
            source,
            frame.readback,
            &[color],
        );
        if let Some(depth) = depth {
            let mut regions = vec![copy(vk::ImageAspectFlags::DEPTH, DEPTH_OFFSET)];
            if has_stencil(options.depth_format) && options.drawn_before.is_some() {
                regions.push(copy(vk::ImageAspectFlags::STENCIL, STENCIL_OFFSET));
            }
            device.cmd_copy_image_to_buffer(
                frame.cmd,
                depth.image,
                source,
                frame.readback,
                &regions,
            );
        }
        device.cmd_pipeline_barrier2(
            frame.cmd,
            &vk::DependencyInfo::default().buffer_memory_barriers(&to_host),
        );
    }
}

/// Records one engine frame: its own barriers into the states relief's contract asks for,
/// relief's pass, its own barrier out of them, and the copies back to the host.
///
/// # Safety
/// The frame's last submission has finished; `renderer` is on the engine's device.
unsafe fn record_engine_frame(
    device: &ash::Device,
    renderer: &mut Renderer,
    frame: &EngineFrame,
    options: &TargetOptions,
    ring_slot: usize,
    desc: &FrameDesc,
) -> AnyResult<()> {
    // SAFETY: the caller's promise (the buffer is not pending); all objects are live.
    unsafe {
        device.begin_command_buffer(
            frame.cmd,
            &vk::CommandBufferBeginInfo::default()
                .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT),
        )?;
        record_before(device, frame, options);
        renderer.begin_frame(ring_slot)?;
        renderer.record(desc, frame.cmd, &external_target(frame, options))?;
        record_after(device, frame, options);
        device.end_command_buffer(frame.cmd)?;
    }
    Ok(())
}

/// Renders every frame through relief's `record` with `FRAMES_IN_FLIGHT` frames in flight on
/// the engine's side, and returns the images in order. Every frame is waited for on return,
/// on success or failure.
pub fn render_frames(
    engine: &Engine,
    renderer: &mut Renderer,
    descs: &[FrameDesc],
    options: TargetOptions,
) -> AnyResult<Vec<RgbaImage>> {
    let frames = render_frames_read(engine, renderer, descs, options)?;
    Ok(frames.into_iter().map(|frame| frame.color).collect())
}

/// As [`render_frames`], with the engine's depth and stencil read back too.
pub fn render_frames_read(
    engine: &Engine,
    renderer: &mut Renderer,
    descs: &[FrameDesc],
    options: TargetOptions,
) -> AnyResult<Vec<EngineReadback>> {
    if options.drawn_before.is_some() && (options.samples != 1 || !options.engine_depth) {
        return Err("drawn_before needs a single-sample target with the engine's depth".into());
    }
    let device = &engine.device;
    let mut frames = EngineFrames::new(engine, options)?;
    let mut images: Vec<Option<EngineReadback>> = vec![None; descs.len()];
    let mut finish = |frames: &mut EngineFrames, slot: usize| -> AnyResult<()> {
        if let Some((index, image)) = frames.finish(slot)? {
            images[index] = Some(image);
        }
        Ok(())
    };
    for (index, desc) in descs.iter().enumerate() {
        let slot = index % FRAMES_IN_FLIGHT;
        // The engine's frame loop: wait for this slot's last frame before reusing anything
        // of it, relief's ring slot of the same index included.
        finish(&mut frames, slot)?;
        let frame = &frames.frames[slot];
        // SAFETY: the slot's last submission finished above; the renderer is on this device.
        unsafe { record_engine_frame(device, renderer, frame, &options, slot, desc) }?;
        let cmds = [frame.cmd];
        let submit = vk::SubmitInfo::default().command_buffers(&cmds);
        // SAFETY: the engine's queue, used by this thread only; the buffer is recorded.
        unsafe { device.queue_submit(engine.queue, &[submit], frame.fence) }?;
        frames.frames[slot].submitted = Some(index);
    }
    for slot in 0..FRAMES_IN_FLIGHT {
        finish(&mut frames, slot)?;
    }
    images
        .into_iter()
        .enumerate()
        .map(|(i, image)| image.ok_or_else(|| format!("frame {i} was never read").into()))
        .collect()
}

/// The default scene uploaded to `renderer`, and `count` frames of it: two draws (the cube
/// and a smaller copy beside it) seen from cameras turning around them.
pub fn orbit_frames(
    renderer: &mut Renderer,
    count: usize,
    draws: usize,
) -> AnyResult<Vec<FrameDesc>> {
    let scene = relief::default_scene()?;
    let materials = scene
        .materials
        .iter()
        .map(|m| m.prepare())
        .collect::<relief::Result<Vec<_>>>()?;
    let prepared: Vec<_> = materials.iter().collect();
    let (meshes, materials) = renderer.upload_scene(&[&scene.mesh], &prepared)?;
    let cube = Draw::for_obj(&scene, meshes[0], &materials);
    let mut base = FrameDesc::framing(&scene.mesh, SIZE, SIZE);
    base.draws = (0..draws)
        .flat_map(|i| {
            // The first draw is the cube where it was modelled; the others smaller copies on
            // a ring around it.
            let model = match i {
                0 => DMat4::IDENTITY,
                _ => {
                    let angle = i as f64 * 2.399;
                    let offset = DVec3::new(angle.cos(), 0.3 * (i % 7) as f64 - 0.9, angle.sin());
                    DMat4::from_translation(offset * 1.6) * DMat4::from_scale(DVec3::splat(0.3))
                }
            };
            cube.iter().map(move |draw| Draw {
                model,
                ..draw.clone()
            })
        })
        .collect();
    Ok((0..count)
        .map(|i| {
            let mut frame = base.clone();
            let offset = frame.camera.eye - frame.camera.target;
            frame.camera.eye = frame.camera.target + Quat::from_rotation_y(i as f32 * 0.4) * offset;
            frame.camera.far *= 2.0;
            frame
        })
        .collect())
}
