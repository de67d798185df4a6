//! Command recording and submission, and the one place barriers are written.
//!
//! A `Commands` is one command buffer with the fence that tells when its last submission is
//! done. The renderer keeps one for uploads (submitted and waited on at once) and one per frame
//! slot (submitted, waited on later). No `vkDeviceWaitIdle` except at teardown.

use ash::vk;

use super::context::Context;
use crate::error::{Error, Result, VkResultExt};

/// Why [`Commands::submit_and_wait`] failed, and whether its work may still run.
#[derive(Debug)]
pub enum SubmitWaitError {
    /// Recording or submitting failed: nothing was queued, and what it would have used can
    /// be freed at once.
    NotQueued(Error),
    /// The wait failed (a timeout, a lost device, out of memory while waiting): the work may
    /// still be pending, so everything it uses must be kept until the device is idle. The
    /// error is fatal ([`Error::is_fatal`]).
    MayBePending(Error),
}

/// A failed fence wait as an error, always fatal: after any failed wait the work may still be
/// pending.
fn wait_error(what: &'static str, result: vk::Result) -> Error {
    match result {
        vk::Result::ERROR_DEVICE_LOST => Error::DeviceLost(what),
        vk::Result::TIMEOUT => Error::Timeout(what),
        result => Error::WaitFailed {
            op: what,
            result: format!("{result}"),
        },
    }
}

/// A reusable command buffer with the fence that tells when its work is done.
pub struct Commands {
    pool: vk::CommandPool,
    buffer: vk::CommandBuffer,
    fence: vk::Fence,
}

impl Commands {
    /// # Errors
    /// A failed pool, buffer or fence creation.
    pub fn create(context: &Context, name: &str) -> Result<Self> {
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
                context.set_name(pool, &format!("{name} command pool"));
                context.set_name(buffer, &format!("{name} command buffer"));
                context.set_name(fence, &format!("{name} fence"));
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

    /// Records `record` into the command buffer and submits it with the fence, without waiting.
    ///
    /// # Safety
    /// The previous submission of this buffer must have completed (its fence waited on), and
    /// every resource `record` uses must stay alive until this submission's fence signals.
    ///
    /// # Errors
    /// A failed record or submit.
    pub unsafe fn submit(
        &self,
        context: &Context,
        what: &'static str,
        record: impl FnOnce(&ash::Device, vk::CommandBuffer),
    ) -> Result<()> {
        let device = &context.device;
        let begin = vk::CommandBufferBeginInfo::default()
            .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
        // SAFETY: the caller guarantees the buffer is not pending.
        unsafe { device.begin_command_buffer(self.buffer, &begin) }
            .during("vkBeginCommandBuffer")?;
        record(device, self.buffer);
        // SAFETY: the buffer is in the recording state.
        unsafe { device.end_command_buffer(self.buffer) }.during("vkEndCommandBuffer")?;
        // SAFETY: the fence's last submission completed (the caller's promise).
        unsafe { device.reset_fences(&[self.fence]) }.during("vkResetFences")?;
        let buffers = [self.buffer];
        let submit = vk::SubmitInfo::default().command_buffers(&buffers);
        // SAFETY: the queue is only used from `&mut Renderer`, so access is externally synchronised.
        unsafe { device.queue_submit(context.queue, &[submit], self.fence) }.during(what)
    }

    /// Waits for the last submission's fence, at most the context's fence timeout.
    ///
    /// # Errors
    /// Always fatal ([`Error::is_fatal`]), since the work may still be pending after any
    /// failed wait: [`Error::Timeout`] when the fence did not signal in time,
    /// [`Error::DeviceLost`], or [`Error::WaitFailed`] (out of host or device memory).
    pub fn wait(&self, context: &Context, what: &'static str) -> Result<()> {
        let timeout = u64::try_from(context.fence_timeout.as_nanos()).unwrap_or(u64::MAX);
        // A failure injected by a test (`Measure::inject_wait_failure`) returns at once; an
        // engine's build (no `measure`) has no hook on this path.
        #[cfg(feature = "measure")]
        if let Some(result) = context.take_injected_wait_failure() {
            return Err(wait_error(what, result));
        }
        // SAFETY: the fence belongs to this device.
        unsafe { context.device.wait_for_fences(&[self.fence], true, timeout) }
            .map_err(|result| wait_error(what, result))
    }

    /// Records, submits and waits: for uploads.
    ///
    /// # Safety
    /// As [`Commands::submit`].
    ///
    /// # Errors
    /// [`SubmitWaitError::NotQueued`] when recording or submitting failed (nothing pending);
    /// [`SubmitWaitError::MayBePending`] when the wait failed: the resources the work uses
    /// must then be kept until the device is idle, and this buffer never submitted again.
    pub unsafe fn submit_and_wait(
        &self,
        context: &Context,
        what: &'static str,
        record: impl FnOnce(&ash::Device, vk::CommandBuffer),
    ) -> std::result::Result<(), SubmitWaitError> {
        // SAFETY: the caller's promise, passed on.
        match unsafe { self.submit(context, what, record) } {
            // A lost device at submission: whether anything was queued is unknown.
            Err(e) if e.is_fatal() => Err(SubmitWaitError::MayBePending(e)),
            Err(e) => Err(SubmitWaitError::NotQueued(e)),
            Ok(()) => self
                .wait(context, what)
                .map_err(SubmitWaitError::MayBePending),
        }
    }

    /// Destroys the fence and the pool (and with it the command buffer).
    ///
    /// # Safety
    /// No submission of this buffer may be pending (the device is idle, or its fence was
    /// waited on).
    pub unsafe fn destroy(self, context: &Context) {
        // SAFETY: the caller guarantees nothing is pending.
        unsafe { context.device.destroy_fence(self.fence, None) };
        // SAFETY: as above; the buffer is freed with its pool.
        unsafe { context.device.destroy_command_pool(self.pool, None) };
    }
}

/// A pipeline stage and the accesses in it: one side of a barrier.
pub type Scope = (vk::PipelineStageFlags2, vk::AccessFlags2);

/// A barrier over the whole of `buffer`, from one scope to another, on one queue family.
pub fn buffer_barrier(
    buffer: vk::Buffer,
    (src_stage, src_access): Scope,
    (dst_stage, dst_access): Scope,
) -> vk::BufferMemoryBarrier2<'static> {
    vk::BufferMemoryBarrier2::default()
        .buffer(buffer)
        .size(vk::WHOLE_SIZE)
        .src_stage_mask(src_stage)
        .src_access_mask(src_access)
        .dst_stage_mask(dst_stage)
        .dst_access_mask(dst_access)
        .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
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
