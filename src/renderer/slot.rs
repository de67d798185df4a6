//! A frame slot: what one frame in flight owns (command buffer and fence, uniform and draw
//! buffers with their descriptor set, timestamp queries, render targets with readbacks), and
//! its lifecycle as types. An [`IdleSlot`] (its last frame waited for, or none yet) is the
//! only state in which the slot may be written, given a target or freed; submitting consumes
//! it and gives an [`InFlightSlot`]; waiting gives the idle slot back, or a [`StuckSlot`]
//! when the wait failed and the frame may still run, which keeps every resource alive.
//! The buffers are their own type: the ring that `Renderer::record` writes has them too.

use std::sync::Weak;

use ash::vk;
use gpu_allocator::MemoryLocation;

use super::uniforms::{DrawUniforms, FrameUniforms};
use crate::{
    error::{Error, Result},
    gpu::{
        buffer::{Buffer, BufferDesc},
        command::Commands,
        context::Context,
        descriptor::{self, SetKind},
        frame::{RenderTarget, TargetKey},
        pipeline::MeshPipeline,
        query::TimestampPool,
    },
};

/// Render targets a slot keeps, so that frames of alternating kinds (sizes, sample counts,
/// measurement targets) do not rebuild them; the least recently used goes first.
const TARGETS_KEPT: usize = 4;

/// The frame a slot is rendering.
pub(super) struct InFlight {
    pub serial: u64,
    /// Index into the slot's targets.
    pub target: usize,
    /// Alive while the caller holds the frame's `Pending`.
    pub waiter: Weak<()>,
}

/// What the shaders read of one frame: the frame uniforms and the per-draw records, with the
/// frame set that points at them. Owned by a frame slot or by a slot of the record ring.
pub(super) struct FrameBuffers {
    frame_uniforms: Buffer,
    /// `None` only while `create` runs or between dropping a small buffer and making a bigger one.
    draw_buffer: Option<Buffer>,
    draw_capacity: usize,
    /// Bytes from one record to the next (`uniforms::draw_stride`).
    draw_stride: usize,
    pub frame_set: vk::DescriptorSet,
}

impl FrameBuffers {
    pub fn create(context: &mut Context, pipeline: &MeshPipeline, name: &str) -> Result<Self> {
        let frame_uniforms = Buffer::create(
            context,
            &BufferDesc {
                name: &format!("{name} uniforms"),
                size: size_of::<FrameUniforms>() as u64,
                usage: vk::BufferUsageFlags::STORAGE_BUFFER,
                location: MemoryLocation::CpuToGpu,
            },
        )?;
        let mut buffers = FrameBuffers {
            frame_uniforms,
            draw_buffer: None,
            draw_capacity: 0,
            draw_stride: super::uniforms::draw_stride(&context.limits),
            frame_set: vk::DescriptorSet::null(),
        };
        let made = descriptor::allocate(context, pipeline, SetKind::Frame).and_then(|set| {
            buffers.frame_set = set;
            // SAFETY: nothing was submitted with these buffers yet.
            unsafe { buffers.reserve_draws(context, 16) }
        });
        match made {
            Ok(()) => Ok(buffers),
            Err(e) => {
                // SAFETY: nothing was submitted.
                unsafe { buffers.destroy(context, pipeline) };
                Err(e)
            }
        }
    }

    /// Makes room for `draws` records in the draw buffer and points the frame set at it.
    ///
    /// # Safety
    /// No pending submission may read the buffers or use the set.
    pub unsafe fn reserve_draws(&mut self, context: &mut Context, draws: usize) -> Result<()> {
        if draws <= self.draw_capacity && self.draw_buffer.is_some() {
            return Ok(());
        }
        let capacity = draws.next_power_of_two().max(16);
        if let Some(old) = self.draw_buffer.take() {
            // SAFETY: the caller's promise: no pending frame reads the buffer.
            unsafe { old.destroy(context) };
            self.draw_capacity = 0;
        }
        let buffer = Buffer::create(
            context,
            &BufferDesc {
                name: "draw records",
                size: (capacity * self.draw_stride) as u64,
                usage: vk::BufferUsageFlags::STORAGE_BUFFER,
                location: MemoryLocation::CpuToGpu,
            },
        )?;
        // SAFETY: the caller's promise: no pending command buffer uses the set.
        unsafe {
            descriptor::write_frame_set(
                context,
                self.frame_set,
                self.frame_uniforms.raw,
                buffer.raw,
                size_of::<DrawUniforms>() as u64,
            )
        };
        self.draw_buffer = Some(buffer);
        self.draw_capacity = capacity;
        Ok(())
    }

    /// Writes the frame's uniforms and draw records.
    ///
    /// # Safety
    /// No pending submission may read the buffers.
    pub unsafe fn write(&mut self, frame: &FrameUniforms, draws: &[DrawUniforms]) -> Result<()> {
        let not_mapped = || Error::Internal("frame buffers are not host-visible".into());
        let uniforms = self.frame_uniforms.mapped_mut().ok_or_else(not_mapped)?;
        uniforms.copy_from_slice(frame.as_bytes());
        let stride = self.draw_stride;
        let records = self
            .draw_buffer
            .as_mut()
            .and_then(Buffer::mapped_mut)
            .ok_or_else(not_mapped)?;
        if draws.len() * stride > records.len() {
            return Err(Error::Internal(
                "draw records over the reserved room".into(),
            ));
        }
        for (record, room) in draws.iter().zip(records.chunks_exact_mut(stride)) {
            let bytes = super::uniforms::draw_bytes(std::slice::from_ref(record));
            room[..bytes.len()].copy_from_slice(bytes);
        }
        Ok(())
    }

    /// # Safety
    /// No pending submission may read the buffers or use the set.
    pub unsafe fn destroy(self, context: &mut Context, pipeline: &MeshPipeline) {
        // SAFETY: the caller's promise: nothing uses them.
        unsafe {
            if let Some(buffer) = self.draw_buffer {
                buffer.destroy(context);
            }
            self.frame_uniforms.destroy(context);
            descriptor::free(context, pipeline, self.frame_set);
        }
    }
}

/// Everything one frame slot owns, whatever its state.
struct SlotParts {
    commands: Commands,
    buffers: FrameBuffers,
    /// Two timestamps around the frame's rendering; `None` when the queue has none.
    timestamps: Option<TimestampPool>,
    /// Most recently used last.
    targets: Vec<RenderTarget>,
}

impl SlotParts {
    /// # Safety
    /// No submission of the slot may be pending.
    unsafe fn destroy(self, context: &mut Context, pipeline: &MeshPipeline) {
        // SAFETY: the caller's promise: nothing of the slot is in use.
        unsafe {
            for target in self.targets {
                target.destroy(context);
            }
            self.buffers.destroy(context, pipeline);
            if let Some(timestamps) = self.timestamps {
                timestamps.destroy(context);
            }
            self.commands.destroy(context);
        }
    }
}

/// What a frame's commands use of its slot, for recording them.
pub(super) struct SlotResources<'a> {
    pub target: &'a RenderTarget,
    pub frame_set: vk::DescriptorSet,
    pub timestamps: Option<vk::QueryPool>,
}

/// A slot with no frame pending: its last frame was waited for, or it never rendered.
pub(super) struct IdleSlot(SlotParts);

/// A slot whose frame was submitted and not yet waited for.
pub(super) struct InFlightSlot {
    parts: SlotParts,
    pub frame: InFlight,
}

/// A slot whose submission or wait failed fatally: its frame may still run, so everything
/// of it stays alive until the device is idle (or is leaked with a lost device).
pub(super) struct StuckSlot(SlotParts);

/// What [`IdleSlot::submit`] gives: the slot in flight, or the slot back (idle when nothing
/// was queued, stuck when the error is fatal) with the error.
pub(super) enum Submitted {
    InFlight(InFlightSlot),
    Failed(Slot, Error),
}

/// What [`InFlightSlot::wait`] gives: the idle slot and its frame, or the stuck slot with
/// the (fatal) error.
pub(super) enum Waited {
    Idle(IdleSlot, InFlight),
    Stuck(StuckSlot, Error),
}

/// A slot in one of its states, as the renderer keeps it.
pub(super) enum Slot {
    Idle(IdleSlot),
    InFlight(InFlightSlot),
    Stuck(StuckSlot),
}

impl IdleSlot {
    pub fn create(context: &mut Context, pipeline: &MeshPipeline, index: usize) -> Result<Self> {
        let name = format!("frame slot {index}");
        let commands = Commands::create(context, &name)?;
        let buffers = match FrameBuffers::create(context, pipeline, &name) {
            Ok(buffers) => buffers,
            Err(e) => {
                // SAFETY: nothing was submitted.
                unsafe { commands.destroy(context) };
                return Err(e);
            }
        };
        let mut parts = SlotParts {
            commands,
            buffers,
            timestamps: None,
            targets: Vec::new(),
        };
        match TimestampPool::create(context, &name) {
            Ok(timestamps) => parts.timestamps = timestamps,
            Err(e) => {
                // SAFETY: nothing was submitted.
                unsafe { parts.destroy(context, pipeline) };
                return Err(e);
            }
        }
        Ok(IdleSlot(parts))
    }

    /// Writes the frame's uniforms and draw records (making room for them) and finds or
    /// makes its render target; returns the target's index.
    pub fn prepare(
        &mut self,
        context: &mut Context,
        (key, depth_format): (TargetKey, vk::Format),
        frame: &FrameUniforms,
        draws: &[DrawUniforms],
    ) -> Result<usize> {
        let parts = &mut self.0;
        // SAFETY: the slot is idle: no pending submission reads its buffers or set.
        unsafe {
            parts.buffers.reserve_draws(context, draws.len())?;
            parts.buffers.write(frame, draws)?;
        }
        if let Some(i) = parts.targets.iter().position(|t| t.key == key) {
            let target = parts.targets.remove(i);
            parts.targets.push(target);
        } else {
            if parts.targets.len() >= TARGETS_KEPT {
                let oldest = parts.targets.remove(0);
                // SAFETY: the slot is idle: no pending frame uses its targets.
                unsafe { oldest.destroy(context) };
            }
            let target = RenderTarget::create(context, key, depth_format)?;
            parts.targets.push(target);
        }
        Ok(parts.targets.len() - 1)
    }

    /// A render target of the slot, to read after its frame.
    pub fn target(&self, index: usize) -> Result<&RenderTarget> {
        self.0
            .targets
            .get(index)
            .ok_or_else(|| Error::Internal(format!("frame slot has no target {index}")))
    }

    /// Records the frame with `record` and submits it; the slot is in flight afterwards.
    /// `frame.target` indexes the slot's targets ([`IdleSlot::prepare`]'s answer).
    ///
    /// # Safety
    /// Everything `record` uses besides the slot's own resources stays alive until the frame
    /// is waited for.
    ///
    /// A failed submission gives the slot back with the error: idle when nothing was
    /// queued, stuck when the error is fatal (a lost device: whether anything was queued is
    /// unknown).
    pub unsafe fn submit(
        self,
        context: &Context,
        frame: InFlight,
        record: impl FnOnce(&ash::Device, vk::CommandBuffer, &SlotResources<'_>),
    ) -> Submitted {
        let parts = self.0;
        let Some(target) = parts.targets.get(frame.target) else {
            let e = Error::Internal(format!("frame slot has no target {}", frame.target));
            return Submitted::Failed(Slot::Idle(IdleSlot(parts)), e);
        };
        let resources = SlotResources {
            target,
            frame_set: parts.buffers.frame_set,
            timestamps: parts.timestamps.as_ref().map(|t| t.raw),
        };
        // SAFETY: the slot is idle, so its command buffer is not pending; its own resources
        // live in the slot, which stays alive (in flight or stuck) until waited for; the rest
        // is the caller's promise.
        let submitted = unsafe {
            parts
                .commands
                .submit(context, "submitting a frame", |device, cmd| {
                    record(device, cmd, &resources)
                })
        };
        match submitted {
            Ok(()) => Submitted::InFlight(InFlightSlot { parts, frame }),
            Err(e) if e.is_fatal() => Submitted::Failed(Slot::Stuck(StuckSlot(parts)), e),
            Err(e) => Submitted::Failed(Slot::Idle(IdleSlot(parts)), e),
        }
    }

    /// GPU time of the slot's last frame, in ms, when the queue has timestamps.
    ///
    /// # Errors
    /// A failed `vkGetQueryPoolResults`.
    pub fn gpu_ms(&self, context: &Context) -> Result<Option<f64>> {
        match &self.0.timestamps {
            // SAFETY: an idle slot's last frame was waited for, and it wrote both queries.
            Some(pool) => unsafe { pool.elapsed_ms(context) }.map(Some),
            None => Ok(None),
        }
    }
}

impl InFlightSlot {
    /// Waits for the frame's fence: the slot is idle again, or stuck (with the error, always
    /// fatal) when the wait failed.
    pub fn wait(self, context: &Context) -> Waited {
        match self.parts.commands.wait(context, "a frame to finish") {
            Ok(()) => Waited::Idle(IdleSlot(self.parts), self.frame),
            Err(e) => Waited::Stuck(StuckSlot(self.parts), e),
        }
    }
}

impl Slot {
    /// The slot's frame number when one is in flight.
    pub fn serial(&self) -> Option<u64> {
        match self {
            Slot::InFlight(slot) => Some(slot.frame.serial),
            _ => None,
        }
    }

    /// Destroys the slot in whatever state it is.
    ///
    /// # Safety
    /// The device is idle (relief's queue is, on a borrowed device) or lost: no submission of
    /// the slot is pending any more.
    pub unsafe fn destroy(self, context: &mut Context, pipeline: &MeshPipeline) {
        let parts = match self {
            Slot::Idle(IdleSlot(parts))
            | Slot::InFlight(InFlightSlot { parts, .. })
            | Slot::Stuck(StuckSlot(parts)) => parts,
        };
        // SAFETY: the caller's promise.
        unsafe { parts.destroy(context, pipeline) };
    }
}
