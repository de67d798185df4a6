//! The engine's frames in flight: what its target is (TargetOptions), its images, command
//! buffers, fences and readback buffer (EngineFrames), and the readback's decoding.

use relief::{ash::vk, image::RgbaImage, ExternalDepth, ExternalTarget, TargetLoad};

use super::{AnyResult, Engine, FRAMES_IN_FLIGHT, SIZE, TARGET_FORMAT};

/// What the engine's target is: relief's default (one sample, relief's own depth), or a
/// multisampled colour resolved into the image read back, with the engine's own depth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetOptions {
    pub samples: u32,
    pub engine_depth: bool,
    /// The engine's depth format (depth-only or depth-stencil).
    pub depth_format: vk::Format,
    /// The engine draws before relief: it fills its images with these values and relief
    /// loads them ([`TargetLoad::Load`]). Single-sample targets with the engine's depth only.
    pub drawn_before: Option<DrawnBefore>,
}

/// What the engine's images hold before relief's pass loads them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DrawnBefore {
    /// Linear colour (the target is sRGB: the byte read back is its encoding).
    pub color: [f32; 4],
    pub depth: f32,
    /// Kept by relief, which never attaches the stencil.
    pub stencil: u32,
}

impl Default for TargetOptions {
    fn default() -> Self {
        TargetOptions {
            samples: 1,
            engine_depth: false,
            depth_format: vk::Format::D32_SFLOAT,
            drawn_before: None,
        }
    }
}

/// One engine frame as read back: the colour, and with a single-sample engine depth, the
/// depth (as 0..1 values) and the stencil (where the format has one).
#[derive(Clone, Debug)]
pub struct EngineReadback {
    pub color: RgbaImage,
    pub depth: Option<Vec<f32>>,
    pub stencil: Option<Vec<u8>>,
}

pub(super) fn has_stencil(format: vk::Format) -> bool {
    matches!(
        format,
        vk::Format::D24_UNORM_S8_UINT
            | vk::Format::D32_SFLOAT_S8_UINT
            | vk::Format::D16_UNORM_S8_UINT
    )
}

fn is_depth(format: vk::Format) -> bool {
    has_stencil(format)
        || matches!(
            format,
            vk::Format::D32_SFLOAT | vk::Format::X8_D24_UNORM_PACK32 | vk::Format::D16_UNORM
        )
}

/// The aspects of the whole image, for barriers that move all of it.
pub(super) fn all_aspects(format: vk::Format) -> vk::ImageAspectFlags {
    match (is_depth(format), has_stencil(format)) {
        (true, true) => vk::ImageAspectFlags::DEPTH | vk::ImageAspectFlags::STENCIL,
        (true, false) => vk::ImageAspectFlags::DEPTH,
        _ => vk::ImageAspectFlags::COLOR,
    }
}

/// Bytes per texel of the depth aspect copied to a buffer, and its decoding to 0..1.
fn decode_depth(format: vk::Format, bytes: &[u8]) -> Vec<f32> {
    match format {
        vk::Format::D16_UNORM | vk::Format::D16_UNORM_S8_UINT => bytes
            .chunks_exact(2)
            .map(|b| f32::from(u16::from_le_bytes([b[0], b[1]])) / 65535.0)
            .collect(),
        vk::Format::X8_D24_UNORM_PACK32 | vk::Format::D24_UNORM_S8_UINT => bytes
            .chunks_exact(4)
            .map(|b| {
                (u32::from_le_bytes([b[0], b[1], b[2], b[3]]) & 0xff_ffff) as f32 / 16_777_215.0
            })
            .collect(),
        _ => bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect(),
    }
}

fn depth_texel_bytes(format: vk::Format) -> u64 {
    match format {
        vk::Format::D16_UNORM | vk::Format::D16_UNORM_S8_UINT => 2,
        _ => 4,
    }
}

/// Where the readback buffer holds each aspect: colour, then depth, then stencil.
const COLOR_BYTES: u64 = SIZE as u64 * SIZE as u64 * 4;
pub(super) const DEPTH_OFFSET: u64 = COLOR_BYTES;
pub(super) const STENCIL_OFFSET: u64 = DEPTH_OFFSET + COLOR_BYTES;
const READBACK_BYTES: u64 = STENCIL_OFFSET + SIZE as u64 * SIZE as u64;

/// An image of the engine's with its memory and view.
pub(super) struct EngineImage {
    pub(super) image: vk::Image,
    memory: vk::DeviceMemory,
    pub(super) view: vk::ImageView,
}

/// One frame in flight of the engine: its target images, host-visible copy, command buffer
/// and fence.
pub(super) struct EngineFrame {
    /// Single-sample: what is read back (the resolve target when multisampled).
    pub(super) color: EngineImage,
    pub(super) multisampled: Option<EngineImage>,
    pub(super) depth: Option<EngineImage>,
    pub(super) readback: vk::Buffer,
    readback_memory: vk::DeviceMemory,
    pub(super) cmd: vk::CommandBuffer,
    pub(super) fence: vk::Fence,
    /// Which of the caller's frames was last submitted with it.
    pub(super) submitted: Option<usize>,
}

/// The engine's per-frame objects and the command pool their buffers come from.
pub(super) struct EngineFrames<'a> {
    engine: &'a Engine,
    options: TargetOptions,
    pool: vk::CommandPool,
    pub(super) frames: Vec<EngineFrame>,
}

impl<'a> EngineFrames<'a> {
    pub(super) fn new(engine: &'a Engine, options: TargetOptions) -> AnyResult<Self> {
        let device = &engine.device;
        let pool_info = vk::CommandPoolCreateInfo::default()
            .queue_family_index(engine.queue_family)
            .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER);
        // SAFETY: the device is live.
        let pool = unsafe { device.create_command_pool(&pool_info, None) }?;
        let mut frames = EngineFrames {
            engine,
            options,
            pool,
            frames: Vec::new(),
        };
        for _ in 0..FRAMES_IN_FLIGHT {
            let frame = frames.make_frame()?;
            frames.frames.push(frame);
        }
        Ok(frames)
    }

    fn make_image(
        &self,
        format: vk::Format,
        usage: vk::ImageUsageFlags,
        samples: u32,
    ) -> AnyResult<EngineImage> {
        let device = &self.engine.device;
        let image_info = vk::ImageCreateInfo::default()
            .image_type(vk::ImageType::TYPE_2D)
            .format(format)
            .extent(vk::Extent3D {
                width: SIZE,
                height: SIZE,
                depth: 1,
            })
            .mip_levels(1)
            .array_layers(1)
            .samples(vk::SampleCountFlags::from_raw(samples))
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(usage);
        // A depth-stencil image's view is of its depth aspect alone: what relief attaches.
        let aspect = match is_depth(format) {
            true => vk::ImageAspectFlags::DEPTH,
            false => vk::ImageAspectFlags::COLOR,
        };
        // SAFETY: calls on the engine's live device with fully built infos; the objects are
        // destroyed in `Drop for EngineFrames`.
        unsafe {
            let image = device.create_image(&image_info, None)?;
            let needs = device.get_image_memory_requirements(image);
            let memory = device.allocate_memory(
                &vk::MemoryAllocateInfo::default()
                    .allocation_size(needs.size)
                    .memory_type_index(self.engine.memory_type(
                        needs.memory_type_bits,
                        vk::MemoryPropertyFlags::DEVICE_LOCAL,
                    )?),
                None,
            )?;
            device.bind_image_memory(image, memory, 0)?;
            let view = device.create_image_view(
                &vk::ImageViewCreateInfo::default()
                    .image(image)
                    .view_type(vk::ImageViewType::TYPE_2D)
                    .format(format)
                    .subresource_range(range(aspect)),
                None,
            )?;
            Ok(EngineImage {
                image,
                memory,
                view,
            })
        }
    }

    fn make_frame(&self) -> AnyResult<EngineFrame> {
        let engine = self.engine;
        let device = &engine.device;
        let usage = vk::ImageUsageFlags::COLOR_ATTACHMENT;
        let transfer = vk::ImageUsageFlags::TRANSFER_SRC | vk::ImageUsageFlags::TRANSFER_DST;
        let color = self.make_image(TARGET_FORMAT, usage | transfer, 1)?;
        let samples = self.options.samples;
        let multisampled = match samples {
            1 => None,
            _ => Some(self.make_image(TARGET_FORMAT, usage, samples)?),
        };
        let depth = match self.options.engine_depth {
            true => Some(self.make_image(
                self.options.depth_format,
                vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT | transfer,
                samples,
            )?),
            false => None,
        };
        let buffer_info = vk::BufferCreateInfo::default()
            .size(READBACK_BYTES)
            .usage(vk::BufferUsageFlags::TRANSFER_DST);
        // SAFETY: as in make_image.
        unsafe {
            let readback = device.create_buffer(&buffer_info, None)?;
            let needs = device.get_buffer_memory_requirements(readback);
            let readback_memory = device.allocate_memory(
                &vk::MemoryAllocateInfo::default()
                    .allocation_size(needs.size)
                    .memory_type_index(engine.memory_type(
                        needs.memory_type_bits,
                        vk::MemoryPropertyFlags::HOST_VISIBLE
                            | vk::MemoryPropertyFlags::HOST_COHERENT,
                    )?),
                None,
            )?;
            device.bind_buffer_memory(readback, readback_memory, 0)?;
            let cmd = device.allocate_command_buffers(
                &vk::CommandBufferAllocateInfo::default()
                    .command_pool(self.pool)
                    .level(vk::CommandBufferLevel::PRIMARY)
                    .command_buffer_count(1),
            )?[0];
            let fence = device.create_fence(&vk::FenceCreateInfo::default(), None)?;
            Ok(EngineFrame {
                color,
                multisampled,
                depth,
                readback,
                readback_memory,
                cmd,
                fence,
                submitted: None,
            })
        }
    }

    /// Waits for the frame's last submission and returns which frame it was and its images.
    pub(super) fn finish(&mut self, slot: usize) -> AnyResult<Option<(usize, EngineReadback)>> {
        let device = &self.engine.device;
        let reads_depth = self.options.engine_depth && self.options.samples == 1;
        let depth_format = self.options.depth_format;
        let frame = &mut self.frames[slot];
        let Some(index) = frame.submitted.take() else {
            return Ok(None);
        };
        let size = READBACK_BYTES;
        // SAFETY: the fence was submitted; once it signals the copy is done and visible to
        // the host (the command buffer ends with a HOST barrier), so the mapping can be read.
        let bytes = unsafe {
            device.wait_for_fences(&[frame.fence], true, 10_000_000_000)?;
            device.reset_fences(&[frame.fence])?;
            let mapped =
                device.map_memory(frame.readback_memory, 0, size, vk::MemoryMapFlags::empty())?;
            let bytes = std::slice::from_raw_parts(mapped as *const u8, size as usize).to_vec();
            device.unmap_memory(frame.readback_memory);
            bytes
        };
        let texels = (SIZE * SIZE) as usize;
        let color = RgbaImage::from_raw(SIZE, SIZE, bytes[..COLOR_BYTES as usize].to_vec())
            .ok_or("readback of the wrong size")?;
        let depth_bytes =
            &bytes[DEPTH_OFFSET as usize..][..texels * depth_texel_bytes(depth_format) as usize];
        let stencil_bytes = &bytes[STENCIL_OFFSET as usize..][..texels];
        Ok(Some((
            index,
            EngineReadback {
                color,
                depth: reads_depth.then(|| decode_depth(depth_format, depth_bytes)),
                stencil: (reads_depth && has_stencil(depth_format)).then(|| stencil_bytes.to_vec()),
            },
        )))
    }
}

impl Drop for EngineFrames<'_> {
    fn drop(&mut self) {
        let device = &self.engine.device;
        // SAFETY: every frame is waited for before the frames drop (or was never submitted);
        // waiting again costs nothing.
        unsafe {
            let _ = device.queue_wait_idle(self.engine.queue);
            for frame in self.frames.drain(..) {
                device.destroy_fence(frame.fence, None);
                device.destroy_buffer(frame.readback, None);
                device.free_memory(frame.readback_memory, None);
                let images = [Some(frame.color), frame.multisampled, frame.depth];
                for image in images.into_iter().flatten() {
                    device.destroy_image_view(image.view, None);
                    device.destroy_image(image.image, None);
                    device.free_memory(image.memory, None);
                }
            }
            device.destroy_command_pool(self.pool, None);
        }
    }
}

pub(super) fn range(aspect_mask: vk::ImageAspectFlags) -> vk::ImageSubresourceRange {
    vk::ImageSubresourceRange {
        aspect_mask,
        base_mip_level: 0,
        level_count: 1,
        base_array_layer: 0,
        layer_count: 1,
    }
}

/// The target relief renders into for an engine frame.
pub(super) fn external_target(frame: &EngineFrame, options: &TargetOptions) -> ExternalTarget {
    let samples = options.samples;
    let drawn = frame.multisampled.as_ref().unwrap_or(&frame.color);
    ExternalTarget {
        color: drawn.view,
        color_format: TARGET_FORMAT,
        samples,
        resolve: frame.multisampled.as_ref().map(|_| frame.color.view),
        depth: frame.depth.as_ref().map(|depth| ExternalDepth {
            view: depth.view,
            format: options.depth_format,
        }),
        load: match options.drawn_before {
            Some(_) => TargetLoad::Load,
            None => TargetLoad::Clear,
        },
    }
}
