//! Recording into an engine's command buffer ([`Renderer::record`]): the frame's draws go
//! into a command buffer and image the engine owns and submits. Per-frame data lives in a
//! ring of buffers whose slot the engine chooses ([`Renderer::begin_frame`]), so frames in
//! flight on the engine's side never see their buffers overwritten. No readback, fence or
//! queue submission here.

use ash::vk;

use super::{slot::FrameBuffers, srgb_to_linear, uniforms::FrameUniforms, FrameDesc, Renderer};
use crate::{
    error::{Error, Result},
    gpu::{
        command::barrier,
        context::Context,
        format::{color_numeric_class, NumericClass, EXTERNAL_DEPTH_FORMATS},
        frame::{self, Attachments, ColorAttachment, DepthAttachment, DrawState, TargetKey},
        image::Image,
        pipeline::MeshPipeline,
    },
};

/// What the rendering does with the target's contents first.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TargetLoad {
    /// Clear the colour to the frame's background and the engine's depth to 1.0: the same
    /// image as [`Renderer::render`].
    #[default]
    Clear,
    /// Draw over what the colour (and the engine's depth) already hold.
    Load,
}

/// A depth image the engine owns, for relief's draws to test against and write.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ExternalDepth {
    /// A view of the depth aspect (`ImageAspectFlags::DEPTH` only) of a 2D image made with
    /// `DEPTH_STENCIL_ATTACHMENT` usage.
    pub view: vk::ImageView,
    /// The image's format: depth-only (`D32_SFLOAT`, `X8_D24_UNORM_PACK32`, `D16_UNORM`) or
    /// depth-stencil (`D24_UNORM_S8_UINT`, `D32_SFLOAT_S8_UINT`). relief attaches the depth
    /// aspect alone: a stencil is neither read, written nor transitioned, and stays in the
    /// engine's layout (separateDepthStencilLayouts).
    pub format: vk::Format,
}

/// The image (views) an engine has relief render into. See [`Renderer::record`] for the
/// layouts and accesses they must be in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ExternalTarget {
    /// A view of a 2D image at least the frame's size, made with `COLOR_ATTACHMENT` usage.
    pub color: vk::ImageView,
    /// Its format. An `_SRGB` format stores what [`Renderer::render`] returns (relief's
    /// shaders write linear light); the device must support it as a colour attachment.
    pub color_format: vk::Format,
    /// Samples per pixel of `color` (and of the depth image): must equal the frame's
    /// `FrameDesc::samples`, which the pipeline is built for.
    pub samples: u32,
    /// With `samples` > 1: a single-sample view of the same format and size that the samples
    /// are averaged into at the end of rendering. `None` leaves them in `color` only.
    pub resolve: Option<vk::ImageView>,
    /// The engine's depth image; `None` has relief use a depth image of its own, cleared
    /// each frame.
    pub depth: Option<ExternalDepth>,
    pub load: TargetLoad,
}

/// What one ring slot holds: the frame's buffers, and the depth image used when the engine
/// gives none (made for the size, samples and format last asked for).
struct RingSlot {
    buffers: FrameBuffers,
    depth: Option<(TargetKey, vk::Format, Image)>,
}

/// The ring `record` writes, one slot per engine frame index, each made on first use.
#[derive(Default)]
pub(super) struct Ring {
    slots: Vec<Option<RingSlot>>,
    /// The slot `begin_frame` chose, and whether a frame was recorded into it since.
    current: Option<(usize, bool)>,
}

impl RingSlot {
    /// relief's own depth image for a frame of `key` in `format`, made anew when the last one
    /// was for another.
    ///
    /// # Safety
    /// No command buffer recorded with this slot is pending.
    unsafe fn own_depth(
        &mut self,
        context: &mut Context,
        key: TargetKey,
        format: vk::Format,
    ) -> Result<&Image> {
        let current = self
            .depth
            .as_ref()
            .is_some_and(|(k, f, _)| *k == key && *f == format);
        if !current {
            if let Some((_, _, old)) = self.depth.take() {
                // SAFETY: the caller's promise.
                unsafe { old.destroy(context) };
            }
            let image = frame::create_depth_image(context, &key, format)?;
            self.depth = Some((key, format, image));
        }
        self.depth
            .as_ref()
            .map(|(_, _, image)| image)
            .ok_or_else(|| Error::Internal("a ring slot's depth image was not made".into()))
    }
}

impl Ring {
    pub fn new(size: usize) -> Self {
        Ring {
            slots: (0..size).map(|_| None).collect(),
            current: None,
        }
    }

    /// # Safety
    /// No command buffer recorded with a slot may be pending.
    pub unsafe fn destroy(self, context: &mut Context, pipeline: &MeshPipeline) {
        for slot in self.slots.into_iter().flatten() {
            // SAFETY: the caller's promise.
            unsafe {
                slot.buffers.destroy(context, pipeline);
                if let Some((_, _, depth)) = slot.depth {
                    depth.destroy(context);
                }
            }
        }
    }
}

impl Renderer {
    /// Chooses the ring slot the next [`Renderer::record`] writes its frame's uniforms and
    /// per-draw records into: the engine's frame index, `0..frames_in_flight`. One frame is
    /// recorded per `begin_frame`.
    ///
    /// # Safety
    /// Every command buffer that an earlier `record` with this `index` wrote into has
    /// finished executing (the engine waited for that frame's fence), or will never be
    /// submitted (it was reset or freed): beginning the slot rewrites the buffers and may
    /// update the descriptor set such a command buffer uses.
    ///
    /// # Errors
    /// An index outside the ring, a renderer lost earlier, or a failed allocation of the
    /// slot's buffers (made the first time an index is used).
    pub unsafe fn begin_frame(&mut self, index: usize) -> Result<()> {
        // A failed begin_frame leaves no slot chosen: a `record` after it is refused rather
        // than written into the slot of the frame before.
        self.ring.current = None;
        self.check_usable()?;
        let size = self.ring.slots.len();
        let Some(entry) = self.ring.slots.get_mut(index) else {
            return Err(Error::InvalidInput(format!(
                "frame index {index}: the ring has {size} slots (frames_in_flight); use 0..{size}"
            )));
        };
        if entry.is_none() {
            let name = format!("record ring slot {index}");
            let buffers = FrameBuffers::create(&mut self.context, &self.pipeline, &name)?;
            *entry = Some(RingSlot {
                buffers,
                depth: None,
            });
        }
        self.ring.current = Some((index, false));
        Ok(())
    }

    /// Records the frame's draws into the engine's command buffer, rendering into the
    /// engine's image: one dynamic-rendering scope that clears (or loads) the target, draws
    /// and, with a resolve view, resolves. The frame's data goes into the ring slot chosen
    /// by [`Renderer::begin_frame`]. Nothing is submitted, waited for or read back.
    ///
    /// The synchronisation contract (relief records no barrier on the engine's images):
    ///
    /// | image | when | layout | stage | access |
    /// |---|---|---|---|---|
    /// | colour, resolve | before | `COLOR_ATTACHMENT_OPTIMAL` | `COLOR_ATTACHMENT_OUTPUT` | earlier writes made available and visible to `COLOR_ATTACHMENT_WRITE` (and `_READ` with [`TargetLoad::Load`]) |
    /// | colour, resolve | after | `COLOR_ATTACHMENT_OPTIMAL` | written in `COLOR_ATTACHMENT_OUTPUT` | `COLOR_ATTACHMENT_WRITE`: the engine's next barrier has these as its source scope |
    /// | engine's depth | before | `DEPTH_ATTACHMENT_OPTIMAL` | `EARLY_FRAGMENT_TESTS \| LATE_FRAGMENT_TESTS` | visible to `DEPTH_STENCIL_ATTACHMENT_READ \| _WRITE` |
    /// | engine's depth | after | `DEPTH_ATTACHMENT_OPTIMAL` | written in `EARLY_ \| LATE_FRAGMENT_TESTS` | `DEPTH_STENCIL_ATTACHMENT_WRITE` |
    ///
    /// With [`TargetLoad::Clear`] the images' contents before do not matter (they may come
    /// from `UNDEFINED` into those layouts); with [`TargetLoad::Load`] relief draws over them.
    /// An engine's depth is always tested and written. Only the render area (`frame.width` ×
    /// `frame.height` from the origin) is touched, and of a depth-stencil image only the depth
    /// aspect: the stencil is never attached and stays in the engine's layout. Every image
    /// belongs to the renderer's queue family (relief records no ownership transfer). The
    /// ring holds `frames_in_flight` slots, one frame each: an engine that draws two views a
    /// frame needs twice as many. docs/interop.md has the whole contract.
    ///
    /// relief's own depth image (when `target.depth` is `None`) gets its barrier inside the
    /// recording. The host writes to the ring slot happen before `record` returns, so the
    /// engine's `vkQueueSubmit` makes them visible to the device.
    ///
    /// `record` leaves the command buffer's bound state changed: the graphics pipeline,
    /// descriptor sets 0, 1 and (with an environment) 2, vertex buffer 0, the index buffer, the cull mode, the depth
    /// test enable, the viewport and the scissor are relief's afterwards. The engine binds its
    /// own again.
    ///
    /// # Safety
    /// - `cmd` is a primary command buffer of the renderer's device in the recording state,
    ///   outside any render pass or rendering scope; it is submitted, if at all, to a queue
    ///   of the renderer's queue family, and finished before the ring slot is begun again,
    ///   before a mesh, material or environment it draws with is destroyed and before the
    ///   renderer drops;
    /// - the target's views belong to the device, are of 2D images at least
    ///   `frame.width` × `frame.height` with the usages, format and samples
    ///   [`ExternalTarget`] names, owned by the renderer's queue family (exclusive sharing
    ///   needs no transfer then), and in the states the table gives; they stay alive until
    ///   `cmd` has finished.
    ///
    /// # Errors
    /// No `begin_frame` since the last `record`, anything [`Renderer::submit`] refuses, a
    /// colour or depth format the device cannot attach, a resolve view on a single-sample
    /// target, a null view, or a failed pipeline or buffer creation.
    pub unsafe fn record(
        &mut self,
        frame: &FrameDesc,
        cmd: vk::CommandBuffer,
        target: &ExternalTarget,
    ) -> Result<()> {
        self.check_usable()?;
        let index = self.begun_ring_slot()?;
        let samples = self.validate_frame(frame)?;
        let depth_format = self.check_target(frame, target)?;
        let (kind, alpha) = self.variant_key(frame, false)?;
        let environment = self.frame_environment(frame, kind)?;
        let pipelines = self.pipeline_for(
            (kind, alpha, Self::sky_tone(frame)),
            samples,
            target.color_format,
            depth_format,
        )?;
        // The engine's depth holds the engine's geometry: every draw is tested against it.
        let own_depth_image = target.depth.is_none();
        let (records, calls, paths, order) = self.draw_calls(frame, own_depth_image)?;
        self.note_path(kind, paths, order);
        let key = TargetKey {
            width: frame.width,
            height: frame.height,
            samples,
            color_format: target.color_format,
            aux: false,
            // Only a depth image is made for an engine's frame: nothing is read back.
            read_in_place: false,
        };
        let slot = self.ring.slots[index]
            .as_mut()
            .ok_or_else(|| Error::Internal("a begun ring slot was never made".into()))?;
        // SAFETY: begin_frame's promise: no command buffer recorded with this ring slot is
        // pending, so nothing reads its buffers or set.
        unsafe {
            slot.buffers
                .reserve_draws(&mut self.context, records.len())?;
            slot.buffers.write(&FrameUniforms::new(frame), &records)?;
        }
        let clearing = target.load == TargetLoad::Clear;
        // Everything is decided before the first command goes into the engine's buffer, so
        // that an error leaves it as it was.
        let (depth, depth_barrier) = match target.depth {
            Some(external) => (
                DepthAttachment {
                    view: external.view,
                    clear: clearing,
                    store: true,
                },
                None,
            ),
            None => {
                // SAFETY: begin_frame's promise: no command buffer of this slot is pending.
                let own = unsafe { slot.own_depth(&mut self.context, key, depth_format) }?;
                (
                    DepthAttachment {
                        view: own.view,
                        clear: true,
                        store: false,
                    },
                    Some(frame::depth_to_attachment(own)),
                )
            }
        };
        let clear = [srgb_to_linear(frame.background)];
        let colors = [ColorAttachment {
            view: target.color,
            resolve: target.resolve,
        }];
        let attachments = Attachments {
            extent: vk::Extent2D {
                width: frame.width,
                height: frame.height,
            },
            colors: &colors,
            clear_colors: clearing.then_some(&clear[..]),
            store_multisampled: true,
            depth,
        };
        let draw = DrawState {
            depth_pipeline: pipelines.depth,
            pipeline: pipelines.shade,
            mask_pipeline: pipelines.mask,
            blend_pipeline: pipelines.blend,
            layout: self.pipeline.layout,
            frame_set: slot.buffers.frame_set,
            draw_stride: super::uniforms::draw_stride(&self.context.limits) as u32,
            environment_set: environment,
            sky_pipeline: pipelines.sky,
            draws: &calls,
        };
        let device = &self.context.device;
        if let Some(depth_barrier) = depth_barrier {
            barrier(device, cmd, &[depth_barrier], &[]);
        }
        // SAFETY: the caller's promise: `cmd` is recording outside any rendering scope and
        // the engine's views are in the states of the contract; relief's own depth image was
        // moved to DEPTH_ATTACHMENT_OPTIMAL just above. Pipeline, sets and buffers stay alive
        // until `cmd` finishes (the caller's promise about destroying and dropping).
        unsafe { frame::record_rendering(device, cmd, &attachments, &draw) };
        self.ring.current = Some((index, true));
        Ok(())
    }

    /// The ring slot `begin_frame` chose, when no frame was recorded into it since.
    fn begun_ring_slot(&self) -> Result<usize> {
        match self.ring.current {
            Some((index, false)) => Ok(index),
            Some((index, true)) => Err(Error::InvalidInput(format!(
                "a frame was already recorded into ring slot {index}; call begin_frame for \
                 the next one"
            ))),
            None => Err(Error::InvalidInput(
                "record before any begin_frame: choose a ring slot first".into(),
            )),
        }
    }

    /// Checks an engine's target against the device; returns the depth format to draw with.
    fn check_target(&self, frame: &FrameDesc, target: &ExternalTarget) -> Result<vk::Format> {
        use vk::FormatFeatureFlags as F;
        let name = &self.context.info.name;
        if target.color == vk::ImageView::null()
            || target.resolve == Some(vk::ImageView::null())
            || target
                .depth
                .is_some_and(|d| d.view == vk::ImageView::null())
        {
            return Err(Error::InvalidInput(
                "the external target has a null image view".into(),
            ));
        }
        // The sky is drawn over the whole frame before the draws, with no depth test: it
        // would wipe out what a loaded target holds.
        if Self::sky_tone(frame).is_some() && target.load != TargetLoad::Clear {
            return Err(Error::InvalidInput(
                "an environment drawn behind the model replaces what the target holds: record \
                 it into a cleared target (TargetLoad::Clear)"
                    .into(),
            ));
        }
        let attachable = |format: vk::Format, feature: F| {
            self.context.optimal_features(format).contains(feature)
        };
        if !attachable(target.color_format, F::COLOR_ATTACHMENT) {
            return Err(Error::Unsupported(format!(
                "{name} cannot render to {:?} as a colour attachment",
                target.color_format
            )));
        }
        // The shaders write floats: an integer attachment would take undefined values, and
        // an AVERAGE resolve of one is invalid.
        if color_numeric_class(target.color_format) == NumericClass::Integer {
            return Err(Error::Unsupported(format!(
                "{:?}: relief's shaders write float colour; use a UNORM, SRGB or SFLOAT format",
                target.color_format
            )));
        }
        if target.samples != frame.samples {
            return Err(Error::InvalidInput(format!(
                "the external target has {} samples and the frame {}: they must be equal",
                target.samples, frame.samples
            )));
        }
        if target.resolve.is_some() && frame.samples == 1 {
            return Err(Error::InvalidInput(
                "a resolve view on a single-sample target: resolving needs samples > 1".into(),
            ));
        }
        let Some(depth) = target.depth else {
            return Ok(self.depth_format);
        };
        if !EXTERNAL_DEPTH_FORMATS.contains(&depth.format) {
            return Err(Error::Unsupported(format!(
                "depth format {:?}: relief draws into one of {EXTERNAL_DEPTH_FORMATS:?}",
                depth.format,
            )));
        }
        if !attachable(depth.format, F::DEPTH_STENCIL_ATTACHMENT) {
            return Err(Error::Unsupported(format!(
                "depth format {:?}: {name} cannot use it as a depth attachment",
                depth.format,
            )));
        }
        Ok(depth.format)
    }
}
