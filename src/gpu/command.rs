//! Command recording and submission, and the one place barriers are written.
//!
//! relief keeps one command buffer and one fence: every submission (an upload or a frame) is
//! recorded, submitted with the fence and waited on before the next. No `vkDeviceWaitIdle`.

use ash::vk;

use super::context::Context;
use crate::error::{Result, VkResultExt};

/// How long a submission may take before it is reported as a hang instead of waited on forever.
const FENCE_TIMEOUT_NS: u64 = 60_000_000_000;

/// A reusable command buffer with the fence that tells when its work is done.
pub struct Commands {
    pool: vk::CommandPool,
    buffer: vk::CommandBuffer,
    fence: vk::Fence,
}

impl Commands {
    /// # Errors
    /// A failed pool, buffer or fence creation.
    pub fn create(context: &Context) -> Result<Self> {
        let device = &context.device;
        let pool_info = vk::CommandPoolCreateInfo::default()
            .queue_family_index(context.queue_family)
            .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER);
        // SAFETY: the device is live.
        let pool = unsafe { device.create_command_pool(&pool_info, None) }
            .during("vkCreateCommandPool")?;
        let alloc_info = vk::CommandBufferAllocateInfo::default()
            .command_pool(pool)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        // SAFETY: the pool was just created on this device.
        let buffers = unsafe { device.allocate_command_buffers(&alloc_info) };
        let fence = buffers.and_then(|buffers| {
            // SAFETY: the device is live.
            let fence = unsafe { device.create_fence(&vk::FenceCreateInfo::default(), None) }?;
            Ok((buffers[0], fence))
        });
        match fence {
            Ok((buffer, fence)) => {
                context.set_name(pool, "command pool");
                context.set_name(fence, "submission fence");
                Ok(Commands {
                    pool,
                    buffer,
                    fence,
                })
            }
            Err(result) => {
                // SAFETY: nothing recorded or submitted yet; destroying the pool frees its buffers.
                unsafe { device.destroy_command_pool(pool, None) };
                Err(result).during("creating the command buffer and fence")
            }
        }
    }

    /// Records `record` into the command buffer, submits it and waits for the fence.
    ///
    /// # Errors
    /// A failed record, submit or wait; a wait over a minute is [`crate::Error::Timeout`].
    pub fn submit_and_wait(
        &self,
        context: &Context,
        what: &'static str,
        record: impl FnOnce(&ash::Device, vk::CommandBuffer),
    ) -> Result<()> {
        let device = &context.device;
        let begin = vk::CommandBufferBeginInfo::default()
            .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
        // SAFETY: the previous submission's fence was waited on, so the buffer is not pending.
        unsafe { device.begin_command_buffer(self.buffer, &begin) }
            .during("vkBeginCommandBuffer")?;
        record(device, self.buffer);
        // SAFETY: the buffer is in the recording state.
        unsafe { device.end_command_buffer(self.buffer) }.during("vkEndCommandBuffer")?;
        // SAFETY: the fence is unsignalled or was signalled by a completed submission.
        unsafe { device.reset_fences(&[self.fence]) }.during("vkResetFences")?;
        let buffers = [self.buffer];
        let submit = vk::SubmitInfo::default().command_buffers(&buffers);
        // SAFETY: the queue is only used from `&mut Renderer`, so access is externally synchronised.
        unsafe { device.queue_submit(context.queue, &[submit], self.fence) }.during(what)?;
        // SAFETY: the fence belongs to this device.
        unsafe { device.wait_for_fences(&[self.fence], true, FENCE_TIMEOUT_NS) }.during(what)
    }

    /// Destroys the fence and the pool (and with it the command buffer). The GPU must be idle.
    pub fn destroy(&self, context: &Context) {
        // SAFETY: every submission was waited on; nothing is pending.
        unsafe { context.device.destroy_fence(self.fence, None) };
        // SAFETY: as above; the buffer is freed with its pool.
        unsafe { context.device.destroy_command_pool(self.pool, None) };
    }
}

/// One image layout transition with its synchronisation scope.
pub struct ImageBarrier {
    pub image: vk::Image,
    pub range: vk::ImageSubresourceRange,
    pub old_layout: vk::ImageLayout,
    pub new_layout: vk::ImageLayout,
    pub src_stage: vk::PipelineStageFlags2,
    pub src_access: vk::AccessFlags2,
    pub dst_stage: vk::PipelineStageFlags2,
    pub dst_access: vk::AccessFlags2,
}

/// Records image barriers and, optionally, one buffer barrier, with synchronization2.
pub fn barrier(
    device: &ash::Device,
    command_buffer: vk::CommandBuffer,
    images: &[ImageBarrier],
    buffers: &[vk::BufferMemoryBarrier2<'_>],
) {
    let image_barriers: Vec<_> = images
        .iter()
        .map(|b| {
            vk::ImageMemoryBarrier2::default()
                .image(b.image)
                .subresource_range(b.range)
                .old_layout(b.old_layout)
                .new_layout(b.new_layout)
                .src_stage_mask(b.src_stage)
                .src_access_mask(b.src_access)
                .dst_stage_mask(b.dst_stage)
                .dst_access_mask(b.dst_access)
                .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        })
        .collect();
    let dependency = vk::DependencyInfo::default()
        .image_memory_barriers(&image_barriers)
        .buffer_memory_barriers(buffers);
    // SAFETY: the command buffer is recording; the images and buffers are live.
    unsafe { device.cmd_pipeline_barrier2(command_buffer, &dependency) };
}
