//! Timestamp queries: two around a frame's rendering, read after its fence, for the frame's
//! GPU time. A queue without timestamps (`timestampValidBits` 0) has no pool.

use ash::vk;

use super::context::Context;
use crate::error::{Result, VkResultExt};

/// A pool of the two timestamps of one frame slot.
pub struct TimestampPool {
    pub raw: vk::QueryPool,
}

impl TimestampPool {
    /// A pool of two timestamps, or `None` when the queue cannot time work.
    ///
    /// # Errors
    /// A failed `vkCreateQueryPool`.
    pub fn create(context: &Context, name: &str) -> Result<Option<TimestampPool>> {
        if context.timestamp_valid_bits == 0 {
            return Ok(None);
        }
        let info = vk::QueryPoolCreateInfo::default()
            .query_type(vk::QueryType::TIMESTAMP)
            .query_count(2);
        // SAFETY: the device is live.
        let raw =
            unsafe { context.device.create_query_pool(&info, None) }.during("vkCreateQueryPool")?;
        context.set_name(raw, &format!("{name} timestamps"));
        Ok(Some(TimestampPool { raw }))
    }

    /// The time between the two timestamps, in ms.
    ///
    /// # Safety
    /// Both queries were written by a submission whose fence was waited on.
    ///
    /// # Errors
    /// A failed `vkGetQueryPoolResults`.
    pub unsafe fn elapsed_ms(&self, context: &Context) -> Result<f64> {
        let mut ticks = [0u64; 2];
        // SAFETY: the caller's promise: the results are available.
        unsafe {
            context.device.get_query_pool_results(
                self.raw,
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
        Ok(elapsed as f64 * f64::from(context.limits.timestamp_period) * 1e-6)
    }

    /// # Safety
    /// No pending submission may use the pool.
    pub unsafe fn destroy(self, context: &Context) {
        // SAFETY: the caller's promise.
        unsafe { context.device.destroy_query_pool(self.raw, None) };
    }
}
