//! Buffers and their memory: vertex, index and uniform buffers on the device, staging and
//! readback buffers in host-visible memory.

use ash::vk;
use gpu_allocator::{
    vulkan::{Allocation, AllocationCreateDesc, AllocationScheme},
    MemoryLocation,
};

use super::context::Context;
use crate::error::{Error, Result, VkResultExt};

/// Creation parameters for a [`Buffer`].
pub struct BufferDesc<'a> {
    pub name: &'a str,
    pub size: u64,
    pub usage: vk::BufferUsageFlags,
    pub location: MemoryLocation,
}

/// A buffer with its own allocation.
pub struct Buffer {
    pub raw: vk::Buffer,
    pub size: u64,
    allocation: Option<Allocation>,
}

impl Buffer {
    /// # Errors
    /// A failed `vkCreateBuffer`, allocation or bind.
    pub fn create(context: &mut Context, desc: &BufferDesc<'_>) -> Result<Self> {
        let info = vk::BufferCreateInfo::default()
            .size(desc.size.max(1))
            .usage(desc.usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        // SAFETY: the device is live and info is fully initialised.
        let raw = unsafe { context.device.create_buffer(&info, None) }.during("vkCreateBuffer")?;
        // SAFETY: raw was just created on this device.
        let requirements = unsafe { context.device.get_buffer_memory_requirements(raw) };
        let allocation = context.allocator().allocate(&AllocationCreateDesc {
            name: desc.name,
            requirements,
            location: desc.location,
            linear: true,
            allocation_scheme: AllocationScheme::GpuAllocatorManaged,
        });
        let allocation = match allocation {
            Ok(allocation) => allocation,
            Err(source) => {
                // SAFETY: raw is unused and has no memory bound.
                unsafe { context.device.destroy_buffer(raw, None) };
                return Err(Error::allocation(desc.name, source));
            }
        };
        let buffer = Buffer {
            raw,
            size: desc.size,
            allocation: Some(allocation),
        };
        let allocation = buffer.allocation.as_ref().expect("set above");
        // SAFETY: memory and offset come from an allocation made for these requirements.
        let bound = unsafe {
            context
                .device
                .bind_buffer_memory(raw, allocation.memory(), allocation.offset())
        };
        if let Err(result) = bound {
            // SAFETY: the buffer was never used by a command buffer.
            unsafe { buffer.destroy(context) };
            return Err(result).during("vkBindBufferMemory");
        }
        context.set_name(raw, desc.name);
        Ok(buffer)
    }

    /// The mapped bytes of a host-visible buffer (`None` for device-local memory).
    pub fn mapped(&self) -> Option<&[u8]> {
        self.allocation
            .as_ref()
            .and_then(|a| a.mapped_slice())
            .map(|s| &s[..self.size as usize])
    }

    /// The mapped bytes of a host-visible buffer, for writing.
    pub fn mapped_mut(&mut self) -> Option<&mut [u8]> {
        let size = self.size as usize;
        self.allocation
            .as_mut()
            .and_then(|a| a.mapped_slice_mut())
            .map(|s| &mut s[..size])
    }

    /// Destroys the buffer and frees its memory.
    ///
    /// # Safety
    /// The GPU must be done with the buffer: every submission that used it has completed (its
    /// fence signalled and was waited on), and no command buffer still to be submitted uses it.
    pub unsafe fn destroy(mut self, context: &mut Context) {
        // SAFETY: the caller guarantees no pending GPU work uses the buffer.
        unsafe { context.device.destroy_buffer(self.raw, None) };
        if let Some(allocation) = self.allocation.take() {
            if let Err(e) = context.allocator().free(allocation) {
                context
                    .validation_log()
                    .push(format!("[relief] freeing a buffer: {e}"));
            }
        }
    }
}
