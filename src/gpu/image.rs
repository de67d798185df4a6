//! Images with one view each (colour targets, depth targets, textures with mip chains), and
//! the samplers materials ask for.

use ash::vk;
use gpu_allocator::{
    vulkan::{Allocation, AllocationCreateDesc, AllocationScheme},
    MemoryLocation,
};

use super::context::Context;
use crate::error::{Error, Result, VkResultExt};

/// Creation parameters for an [`Image`].
pub struct ImageDesc<'a> {
    pub name: &'a str,
    pub width: u32,
    pub height: u32,
    pub format: vk::Format,
    pub usage: vk::ImageUsageFlags,
    pub aspect: vk::ImageAspectFlags,
    pub mip_levels: u32,
    /// 1, or 6 for a cube (`CUBE_COMPATIBLE`, viewed as a cube: the environment).
    pub layers: u32,
    /// Samples per pixel: 1 for textures and resolve targets, more for multisampled targets.
    pub samples: vk::SampleCountFlags,
    /// Linear tiling in host-visible memory, mapped, for the host to read in place
    /// (`Context::reads_targets_in_place` says where that is worth it); else optimal tiling
    /// in device memory.
    pub host_readable: bool,
}

/// A 2D image (or cube) in device memory with a view over all its mip levels and layers.
pub struct Image {
    pub raw: vk::Image,
    pub view: vk::ImageView,
    pub width: u32,
    pub height: u32,
    pub aspect: vk::ImageAspectFlags,
    pub mip_levels: u32,
    pub layers: u32,
    allocation: Option<Allocation>,
    /// Where level 0 lies in the mapped memory of a host-readable image.
    host_layout: Option<vk::SubresourceLayout>,
}

/// The pixels of a host-readable image's level 0, as mapped: `height` rows, each
/// `row_pitch` bytes apart.
pub struct MappedPixels<'a> {
    pub bytes: &'a [u8],
    pub row_pitch: usize,
}

impl Image {
    /// # Errors
    /// A failed image creation, allocation, bind or view creation.
    pub fn create(context: &mut Context, desc: &ImageDesc<'_>) -> Result<Self> {
        let cube = desc.layers == 6;
        let info = vk::ImageCreateInfo::default()
            .flags(match cube {
                true => vk::ImageCreateFlags::CUBE_COMPATIBLE,
                false => vk::ImageCreateFlags::empty(),
            })
            .image_type(vk::ImageType::TYPE_2D)
            .format(desc.format)
            .extent(vk::Extent3D {
                width: desc.width,
                height: desc.height,
                depth: 1,
            })
            .mip_levels(desc.mip_levels)
            .array_layers(desc.layers)
            .samples(desc.samples)
            .tiling(match desc.host_readable {
                true => vk::ImageTiling::LINEAR,
                false => vk::ImageTiling::OPTIMAL,
            })
            .usage(desc.usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        // SAFETY: the device is live and info is fully initialised.
        let raw = unsafe { context.device.create_image(&info, None) }.during("vkCreateImage")?;
        let mut image = Image {
            raw,
            view: vk::ImageView::null(),
            width: desc.width,
            height: desc.height,
            aspect: desc.aspect,
            mip_levels: desc.mip_levels,
            layers: desc.layers,
            allocation: None,
            host_layout: None,
        };
        if let Err(e) = image.bind_and_view(context, desc) {
            // SAFETY: the image was never used by a command buffer.
            unsafe { image.destroy(context) };
            return Err(e);
        }
        Ok(image)
    }

    fn bind_and_view(&mut self, context: &mut Context, desc: &ImageDesc<'_>) -> Result<()> {
        // SAFETY: raw was just created on this device.
        let requirements = unsafe { context.device.get_image_memory_requirements(self.raw) };
        let allocation = context
            .allocator()
            .allocate(&AllocationCreateDesc {
                name: desc.name,
                requirements,
                location: match desc.host_readable {
                    true => MemoryLocation::GpuToCpu,
                    false => MemoryLocation::GpuOnly,
                },
                linear: desc.host_readable,
                allocation_scheme: AllocationScheme::GpuAllocatorManaged,
            })
            .map_err(|source| Error::allocation(desc.name, source))?;
        let allocation = self.allocation.insert(allocation);
        // SAFETY: memory and offset come from an allocation made for these requirements.
        unsafe {
            context
                .device
                .bind_image_memory(self.raw, allocation.memory(), allocation.offset())
        }
        .during("vkBindImageMemory")?;
        if desc.host_readable {
            let level0 = vk::ImageSubresource {
                aspect_mask: desc.aspect,
                mip_level: 0,
                array_layer: 0,
            };
            // SAFETY: a linear image of this device, bound to memory.
            let layout = unsafe {
                context
                    .device
                    .get_image_subresource_layout(self.raw, level0)
            };
            self.host_layout = Some(layout);
        }
        let view_info = vk::ImageViewCreateInfo::default()
            .image(self.raw)
            .view_type(match desc.layers {
                6 => vk::ImageViewType::CUBE,
                _ => vk::ImageViewType::TYPE_2D,
            })
            .format(desc.format)
            .subresource_range(self.all_levels());
        // SAFETY: the image is live and bound to memory.
        self.view = unsafe { context.device.create_image_view(&view_info, None) }
            .during("vkCreateImageView")?;
        context.set_name(self.raw, desc.name);
        context.set_name(self.view, desc.name);
        Ok(())
    }

    /// The subresource range covering every mip level.
    pub fn all_levels(&self) -> vk::ImageSubresourceRange {
        vk::ImageSubresourceRange {
            aspect_mask: self.aspect,
            base_mip_level: 0,
            level_count: self.mip_levels,
            base_array_layer: 0,
            layer_count: self.layers,
        }
    }

    /// A copy between mip level 0 and a buffer holding it tightly packed (row length 0: any
    /// width works, whatever the row pitch of the image's own memory).
    pub fn level0_copy(&self) -> vk::BufferImageCopy {
        vk::BufferImageCopy {
            buffer_offset: 0,
            buffer_row_length: 0,
            buffer_image_height: 0,
            image_subresource: vk::ImageSubresourceLayers {
                aspect_mask: self.aspect,
                mip_level: 0,
                base_array_layer: 0,
                layer_count: 1,
            },
            image_offset: vk::Offset3D::default(),
            image_extent: vk::Extent3D {
                width: self.width,
                height: self.height,
                depth: 1,
            },
        }
    }

    /// Level 0 of a host-readable image as mapped (`None` for others). Read it only once the
    /// device's writes are done and made visible to the host (the frame's fence).
    pub fn mapped(&self) -> Option<MappedPixels<'_>> {
        let layout = self.host_layout?;
        let bytes = self.allocation.as_ref()?.mapped_slice()?;
        let start = usize::try_from(layout.offset).ok()?;
        let end = start.checked_add(usize::try_from(layout.size).ok()?)?;
        Some(MappedPixels {
            bytes: bytes.get(start..end)?,
            row_pitch: usize::try_from(layout.row_pitch).ok()?,
        })
    }

    /// Destroys the view and the image and frees the memory.
    ///
    /// # Safety
    /// The GPU must be done with the image: every submission that used it has completed (its
    /// fence signalled and was waited on), and no command buffer still to be submitted uses it.
    pub unsafe fn destroy(mut self, context: &mut Context) {
        if self.view != vk::ImageView::null() {
            // SAFETY: the caller guarantees no pending GPU work uses the view.
            unsafe { context.device.destroy_image_view(self.view, None) };
        }
        // SAFETY: as above, for the image.
        unsafe { context.device.destroy_image(self.raw, None) };
        if let Some(allocation) = self.allocation.take() {
            if let Err(e) = context.allocator().free(allocation) {
                context
                    .validation_log()
                    .push(format!("[relief] freeing an image: {e}"));
            }
        }
    }
}
