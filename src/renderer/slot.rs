//! A frame slot: what one frame in flight owns (command buffer and fence, uniform and draw
//! buffers with their descriptor set, timestamp queries, render targets with readbacks).
//! The buffers are their own type: the ring that `Renderer::record` writes has them too.
//! Nothing in a slot is written or freed while its frame is in flight: the renderer retires
//! the slot (waits for its fence) first.

use std::sync::Weak;

use ash::vk;
use gpu_allocator::MemoryLocation;

use super::uniforms::{DrawUniforms, FrameUniforms};
use crate::{
    error::{Error, Result, VkResultExt},
    gpu::{
        buffer::{Buffer, BufferDesc},
        command::Commands,
        context::Context,
        frame::{RenderTarget, TargetKey},
        pipeline::{MeshPipeline, DRAW_BUFFER_BINDING, FRAME_UNIFORM_BINDING},
    },
};

/// Render targets a slot keeps, so that frames of alternating kinds (sizes, sample counts,
/// measurement targets) do not rebuild them; the least recently used goes first.
const TARGETS_KEPT: usize = 4;

/// The frame a slot is rendering.
pub(super) struct InFlight {
    pub serial: u64,
    /// Index into `FrameSlot::targets`.
    pub target: usize,
    /// Alive while the caller holds the frame's `Pending`.
    pub waiter: Weak<()>,
}

pub(super) struct FrameSlot {
    pub commands: Commands,
    pub buffers: FrameBuffers,
    /// Two timestamps around the frame's rendering; null when the queue has none.
    pub timestamps: vk::QueryPool,
    /// Most recently used last.
    pub targets: Vec<RenderTarget>,
    pub in_flight: Option<InFlight>,
}

/// What the shaders read of one frame: the frame uniforms and the per-draw records, with the
/// frame set that points at them. Owned by a frame slot or by a slot of the record ring.
pub(super) struct FrameBuffers {
    frame_uniforms: Buffer,
    /// `None` only while `create` runs or between dropping a small buffer and making a bigger one.
    draw_buffer: Option<Buffer>,
    draw_capacity: usize,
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
            frame_set: vk::DescriptorSet::null(),
        };
        let made = (|| {
            let layouts = [pipeline.frame_set_layout];
            let info = vk::DescriptorSetAllocateInfo::default()
                .descriptor_pool(pipeline.descriptor_pool)
                .set_layouts(&layouts);
            // SAFETY: pool and layout are live; the pool is only used through `&mut Renderer`.
            buffers.frame_set = unsafe { context.device.allocate_descriptor_sets(&info) }
                .during("vkAllocateDescriptorSets")?[0];
            buffers.reserve_draws(context, 16)
        })();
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
    /// No pending submission may read the buffers, as for every method that writes them.
    pub fn reserve_draws(&mut self, context: &mut Context, draws: usize) -> Result<()> {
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
                size: (capacity * size_of::<DrawUniforms>()) as u64,
                usage: vk::BufferUsageFlags::STORAGE_BUFFER,
                location: MemoryLocation::CpuToGpu,
            },
        )?;
        let uniform_info = [vk::DescriptorBufferInfo {
            buffer: self.frame_uniforms.raw,
            offset: 0,
            range: vk::WHOLE_SIZE,
        }];
        let draw_info = [vk::DescriptorBufferInfo {
            buffer: buffer.raw,
            offset: 0,
            range: vk::WHOLE_SIZE,
        }];
        let writes = [
            vk::WriteDescriptorSet::default()
                .dst_set(self.frame_set)
                .dst_binding(FRAME_UNIFORM_BINDING)
                .descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
                .buffer_info(&uniform_info),
            vk::WriteDescriptorSet::default()
                .dst_set(self.frame_set)
                .dst_binding(DRAW_BUFFER_BINDING)
                .descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
                .buffer_info(&draw_info),
        ];
        // SAFETY: no pending command buffer uses the set (the caller's promise).
        unsafe { context.device.update_descriptor_sets(&writes, &[]) };
        self.draw_buffer = Some(buffer);
        self.draw_capacity = capacity;
        Ok(())
    }

    /// Writes the frame's uniforms and draw records. No pending submission may read them.
    pub fn write(&mut self, frame: &FrameUniforms, draws: &[DrawUniforms]) -> Result<()> {
        let not_mapped = || Error::Internal("frame buffers are not host-visible".into());
        let uniforms = self.frame_uniforms.mapped_mut().ok_or_else(not_mapped)?;
        uniforms.copy_from_slice(frame.as_bytes());
        let bytes = super::uniforms::draw_bytes(draws);
        let records = self
            .draw_buffer
            .as_mut()
            .and_then(Buffer::mapped_mut)
            .ok_or_else(not_mapped)?;
        records[..bytes.len()].copy_from_slice(bytes);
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
            if self.frame_set != vk::DescriptorSet::null() {
                if let Err(e) = context
                    .device
                    .free_descriptor_sets(pipeline.descriptor_pool, &[self.frame_set])
                {
                    context
                        .validation_log()
                        .push(format!("[relief] freeing a frame set: {e}"));
                }
            }
        }
    }
}

impl FrameSlot {
    pub fn create(
        context: &mut Context,
        pipeline: &MeshPipeline,
        index: usize,
    ) -> Result<FrameSlot> {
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
        let mut slot = FrameSlot {
            commands,
            buffers,
            timestamps: vk::QueryPool::null(),
            targets: Vec::new(),
            in_flight: None,
        };
        if context.timestamp_valid_bits > 0 {
            let info = vk::QueryPoolCreateInfo::default()
                .query_type(vk::QueryType::TIMESTAMP)
                .query_count(2);
            // SAFETY: the device is live.
            match unsafe { context.device.create_query_pool(&info, None) }
                .during("vkCreateQueryPool")
            {
                Ok(pool) => slot.timestamps = pool,
                Err(e) => {
                    // SAFETY: nothing was submitted.
                    unsafe { slot.destroy(context, pipeline) };
                    return Err(e);
                }
            }
        }
        Ok(slot)
    }

    /// The index of a render target for `key`, made if the slot has none. The slot must be idle.
    pub fn target(
        &mut self,
        context: &mut Context,
        key: TargetKey,
        depth_format: vk::Format,
    ) -> Result<usize> {
        if let Some(i) = self.targets.iter().position(|t| t.key == key) {
            let target = self.targets.remove(i);
            self.targets.push(target);
        } else {
            if self.targets.len() >= TARGETS_KEPT {
                let oldest = self.targets.remove(0);
                // SAFETY: the slot is idle: no pending frame uses its targets.
                unsafe { oldest.destroy(context) };
            }
            self.targets
                .push(RenderTarget::create(context, key, depth_format)?);
        }
        Ok(self.targets.len() - 1)
    }

    /// GPU time between the two timestamps of the slot's last frame, in ms.
    pub fn gpu_ms(&self, context: &Context) -> Result<Option<f64>> {
        if self.timestamps == vk::QueryPool::null() {
            return Ok(None);
        }
        let mut ticks = [0u64; 2];
        // SAFETY: both queries were written by the submission whose fence was waited on.
        unsafe {
            context.device.get_query_pool_results(
                self.timestamps,
                0,
                &mut ticks,
                vk::QueryResultFlags::TYPE_64,
            )
        }
        .during("vkGetQueryPoolResults")?;
        let bits = context.timestamp_valid_bits;
        let mask = if bits >= 64 {
            u64::MAX
        } else {
            (1u64 << bits) - 1
        };
        let elapsed = (ticks[1] & mask).wrapping_sub(ticks[0] & mask) & mask;
        Ok(Some(
            elapsed as f64 * f64::from(context.limits.timestamp_period) * 1e-6,
        ))
    }

    /// Destroys everything the slot owns.
    ///
    /// # Safety
    /// The slot's frame must not be in flight (the device is idle or its fence was waited on).
    pub unsafe fn destroy(self, context: &mut Context, pipeline: &MeshPipeline) {
        // SAFETY: the caller's promise: nothing of the slot is in use.
        unsafe {
            for target in self.targets {
                target.destroy(context);
            }
            self.buffers.destroy(context, pipeline);
            context.device.destroy_query_pool(self.timestamps, None);
            self.commands.destroy(context);
        }
    }
}
