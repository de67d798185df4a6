//! relief as a pass inside an engine's frame. The "engine" here owns everything Vulkan: its
//! instance (with the Khronos validation layer and synchronisation validation when asked),
//! device, queue, target images, command buffers and fences, with two frames in flight.
//! relief borrows the device ([`Renderer::from_raw`]) and only records its draws into the
//! engine's command buffers ([`Renderer::record`]); the engine submits them and reads its
//! images back itself.
//!
//! `cargo run --example engine_interop` writes `interop-0.png` … `interop-3.png`;
//! `cargo run --release --example engine_interop -- --bench` prints what `record` costs on
//! the CPU for 1 and 1,000 draws, against the owned path's `submit`.
//! `tests/interop.rs` runs the same code and checks every frame equals `Renderer::render`.

use std::{
    error::Error,
    ffi::c_void,
    sync::{Arc, Mutex},
    time::Instant,
};

use relief::{
    ash::{self, vk},
    glam::{DMat4, DVec3, Quat},
    image::RgbaImage,
    Draw, EnabledFeatures, ExternalDepth, ExternalTarget, FrameDesc, RawVulkan, Renderer,
    TargetLoad,
};

pub type AnyResult<T> = Result<T, Box<dyn Error>>;

/// The engine's frames in flight, and relief's ring size to match.
pub const FRAMES_IN_FLIGHT: usize = 2;
/// The engine's target: what `Renderer::render` reads back, so the bytes compare.
pub const TARGET_FORMAT: vk::Format = vk::Format::R8G8B8A8_SRGB;
pub const SIZE: u32 = 128;

/// Messages of the validation layer, kept by the engine's debug messenger.
type Messages = Mutex<Vec<String>>;

unsafe extern "system" fn on_message(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    _types: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user_data: *mut c_void,
) -> vk::Bool32 {
    if data.is_null() || user_data.is_null() {
        return vk::FALSE;
    }
    // SAFETY: user_data is the engine's `Arc<Messages>`, alive until after the instance.
    let messages = unsafe { &*(user_data as *const Messages) };
    // SAFETY: the layer passes valid callback data for the duration of the call.
    let text = unsafe { (*data).message_as_c_str() }
        .map(|m| m.to_string_lossy().into_owned())
        .unwrap_or_default();
    if let Ok(mut messages) = messages.lock() {
        messages.push(format!("[{severity:?}] {text}"));
    }
    vk::FALSE
}

/// The engine's own Vulkan: instance, messenger, device and one graphics queue.
pub struct Engine {
    entry: ash::Entry,
    instance: ash::Instance,
    messenger: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    physical_device: vk::PhysicalDevice,
    device: ash::Device,
    queue_family: u32,
    queue: vk::Queue,
    features: EnabledFeatures,
    messages: Arc<Messages>,
}

impl Engine {
    /// Creates the engine's instance and device on the first device with a graphics queue,
    /// enabling the Vulkan 1.2 and 1.3 features in `features` (and no others).
    pub fn new(validation: bool, features: EnabledFeatures) -> AnyResult<Engine> {
        // SAFETY: the system's Vulkan loader; its initialisers are sound.
        let entry = unsafe { ash::Entry::load() }?;
        let messages = Arc::new(Messages::default());
        let app = vk::ApplicationInfo::default()
            .application_name(c"an engine")
            .api_version(vk::API_VERSION_1_3);
        let layers = [c"VK_LAYER_KHRONOS_validation".as_ptr()];
        let extensions = [ash::ext::debug_utils::NAME.as_ptr()];
        let checks = [vk::ValidationFeatureEnableEXT::SYNCHRONIZATION_VALIDATION];
        let mut checks = vk::ValidationFeaturesEXT::default().enabled_validation_features(&checks);
        let messenger_info = || {
            vk::DebugUtilsMessengerCreateInfoEXT::default()
                .message_severity(
                    vk::DebugUtilsMessageSeverityFlagsEXT::WARNING
                        | vk::DebugUtilsMessageSeverityFlagsEXT::ERROR,
                )
                .message_type(
                    vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                        | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION,
                )
                .pfn_user_callback(Some(on_message))
                .user_data(Arc::as_ptr(&messages) as *mut c_void)
        };
        // Chained to the instance's creation, it also hears creation and destruction.
        let mut instance_messenger = messenger_info();
        let mut info = vk::InstanceCreateInfo::default().application_info(&app);
        if validation {
            info = info
                .enabled_layer_names(&layers)
                .enabled_extension_names(&extensions)
                .push_next(&mut checks)
                .push_next(&mut instance_messenger);
        }
        // SAFETY: every pointer in info refers to locals that outlive the call.
        let instance = unsafe { entry.create_instance(&info, None) }?;
        let messenger = if validation {
            let loader = ash::ext::debug_utils::Instance::new(&entry, &instance);
            // SAFETY: user_data points into `messages`, which the engine keeps.
            let raw = unsafe { loader.create_debug_utils_messenger(&messenger_info(), None) }?;
            Some((loader, raw))
        } else {
            None
        };
        // SAFETY: plain queries on the live instance.
        let physical_devices = unsafe { instance.enumerate_physical_devices() }?;
        let (physical_device, queue_family) = physical_devices
            .iter()
            .find_map(|&pd| {
                // SAFETY: pd belongs to the instance.
                let families = unsafe { instance.get_physical_device_queue_family_properties(pd) };
                let family = families
                    .iter()
                    .position(|f| f.queue_flags.contains(vk::QueueFlags::GRAPHICS))?;
                Some((pd, family as u32))
            })
            .ok_or("no device with a graphics queue")?;
        let priorities = [1.0];
        let queues = [vk::DeviceQueueCreateInfo::default()
            .queue_family_index(queue_family)
            .queue_priorities(&priorities)];
        let mut enabled12 = vk::PhysicalDeviceVulkan12Features::default()
            .separate_depth_stencil_layouts(features.separate_depth_stencil_layouts);
        let mut enabled13 = vk::PhysicalDeviceVulkan13Features::default()
            .dynamic_rendering(features.dynamic_rendering)
            .synchronization2(features.synchronization2);
        let device_info = vk::DeviceCreateInfo::default()
            .queue_create_infos(&queues)
            .push_next(&mut enabled12)
            .push_next(&mut enabled13);
        // SAFETY: the physical device is live; the features asked for are all optional.
        let device = unsafe { instance.create_device(physical_device, &device_info, None) }?;
        // SAFETY: queue 0 of the family was asked for.
        let queue = unsafe { device.get_device_queue(queue_family, 0) };
        Ok(Engine {
            entry,
            instance,
            messenger,
            physical_device,
            device,
            queue_family,
            queue,
            features,
            messages,
        })
    }

    /// What relief borrows.
    pub fn raw(&self) -> RawVulkan {
        RawVulkan {
            entry: self.entry.clone(),
            instance: self.instance.clone(),
            instance_api_version: vk::API_VERSION_1_3,
            physical_device: self.physical_device,
            device: self.device.clone(),
            queue_family: self.queue_family,
            queue: self.queue,
            enabled_features: self.features,
        }
    }

    /// A renderer on the engine's device with a ring of `FRAMES_IN_FLIGHT` slots.
    pub fn renderer(&self) -> relief::Result<Renderer> {
        // SAFETY: the handles are live and outlive the renderer (every caller drops it before
        // the engine); the queue is used by one thread; record's command buffers are waited
        // for before the renderer drops (`render_frames` waits for all of its frames).
        unsafe { Renderer::from_raw(self.raw(), FRAMES_IN_FLIGHT) }
    }

    /// Destroys the device, the messenger and the instance, and returns every message the
    /// validation layer gave, objects still alive on the device included.
    pub fn destroy(self) -> Vec<String> {
        // SAFETY: the engine's own objects; nothing is pending (every frame was waited for),
        // and relief, which borrowed the device, was dropped first.
        unsafe {
            self.device.destroy_device(None);
            if let Some((loader, messenger)) = &self.messenger {
                loader.destroy_debug_utils_messenger(*messenger, None);
            }
            self.instance.destroy_instance(None);
        }
        let messages = match self.messages.lock() {
            Ok(messages) => messages.clone(),
            Err(poisoned) => poisoned.into_inner().clone(),
        };
        messages
    }

    fn memory_type(&self, bits: u32, flags: vk::MemoryPropertyFlags) -> AnyResult<u32> {
        // SAFETY: a plain query.
        let props = unsafe {
            self.instance
                .get_physical_device_memory_properties(self.physical_device)
        };
        (0..props.memory_type_count)
            .find(|&i| {
                bits & (1 << i) != 0
                    && props.memory_types[i as usize]
                        .property_flags
                        .contains(flags)
            })
            .ok_or_else(|| format!("no memory type with {flags:?}").into())
    }
}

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

fn has_stencil(format: vk::Format) -> bool {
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
fn all_aspects(format: vk::Format) -> vk::ImageAspectFlags {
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
const DEPTH_OFFSET: u64 = COLOR_BYTES;
const STENCIL_OFFSET: u64 = DEPTH_OFFSET + COLOR_BYTES;
const READBACK_BYTES: u64 = STENCIL_OFFSET + SIZE as u64 * SIZE as u64;

/// An image of the engine's with its memory and view.
struct EngineImage {
    image: vk::Image,
    memory: vk::DeviceMemory,
    view: vk::ImageView,
}

/// One frame in flight of the engine: its target images, host-visible copy, command buffer
/// and fence.
struct EngineFrame {
    /// Single-sample: what is read back (the resolve target when multisampled).
    color: EngineImage,
    multisampled: Option<EngineImage>,
    depth: Option<EngineImage>,
    readback: vk::Buffer,
    readback_memory: vk::DeviceMemory,
    cmd: vk::CommandBuffer,
    fence: vk::Fence,
    /// Which of the caller's frames was last submitted with it.
    submitted: Option<usize>,
}

/// The engine's per-frame objects and the command pool their buffers come from.
struct EngineFrames<'a> {
    engine: &'a Engine,
    options: TargetOptions,
    pool: vk::CommandPool,
    frames: Vec<EngineFrame>,
}

impl<'a> EngineFrames<'a> {
    fn new(engine: &'a Engine, options: TargetOptions) -> AnyResult<Self> {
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
    fn finish(&mut self, slot: usize) -> AnyResult<Option<(usize, EngineReadback)>> {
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

fn range(aspect_mask: vk::ImageAspectFlags) -> vk::ImageSubresourceRange {
    vk::ImageSubresourceRange {
        aspect_mask,
        base_mip_level: 0,
        level_count: 1,
        base_array_layer: 0,
        layer_count: 1,
    }
}

/// The target relief renders into for an engine frame.
fn external_target(frame: &EngineFrame, options: &TargetOptions) -> ExternalTarget {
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
            let regions = [copy(vk::ImageAspectFlags::DEPTH, DEPTH_OFFSET)];
            device.cmd_copy_image_to_buffer(
                frame.cmd,
                depth.image,
                source,
                frame.readback,
                &regions,
            );
            if has_stencil(options.depth_format) && options.drawn_before.is_some() {
                let regions = [copy(vk::ImageAspectFlags::STENCIL, STENCIL_OFFSET)];
                device.cmd_copy_image_to_buffer(
                    frame.cmd,
                    depth.image,
                    source,
                    frame.readback,
                    &regions,
                );
            }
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

fn median_ms(mut samples: Vec<f64>) -> f64 {
    samples.sort_by(f64::total_cmp);
    samples[samples.len() / 2]
}

/// CPU time of `record` (begin_frame + record into an engine command buffer) and of the
/// owned path's `submit`, for 1 and 1,000 draws, median of 200 after 20.
fn bench(engine: &Engine) -> AnyResult<()> {
    let device = &engine.device;
    let frames = EngineFrames::new(engine, TargetOptions::default())?;
    let frame = &frames.frames[0];
    let mut borrowed = engine.renderer()?;
    let mut owned = Renderer::new(&relief::RendererDesc::default())?;
    println!("draws\trecord_ms\towned_submit_ms\tdevice");
    for draws in [1, 1000] {
        let borrowed_frame = orbit_frames(&mut borrowed, 1, draws)?.remove(0);
        let owned_frame = orbit_frames(&mut owned, 1, draws)?.remove(0);
        let (mut record_ms, mut submit_ms) = (Vec::new(), Vec::new());
        for run in 0..220 {
            // SAFETY: the buffer is never submitted; reset between recordings.
            let took = unsafe {
                device.reset_command_buffer(frame.cmd, vk::CommandBufferResetFlags::empty())?;
                device.begin_command_buffer(frame.cmd, &vk::CommandBufferBeginInfo::default())?;
                let start = Instant::now();
                borrowed.begin_frame(0)?;
                borrowed.record(
                    &borrowed_frame,
                    frame.cmd,
                    &external_target(frame, &TargetOptions::default()),
                )?;
                let took = start.elapsed();
                device.end_command_buffer(frame.cmd)?;
                took
            };
            // The owned path: wait for the frame first, so only the submit call is timed.
            let start = Instant::now();
            let pending = owned.submit(&owned_frame)?;
            let submitted = start.elapsed();
            owned.wait(pending)?;
            if run >= 20 {
                record_ms.push(took.as_secs_f64() * 1e3);
                submit_ms.push(submitted.as_secs_f64() * 1e3);
            }
        }
        println!(
            "{}\t{:.4}\t{:.4}\t{}",
            borrowed_frame.draws.len(),
            median_ms(record_ms),
            median_ms(submit_ms),
            owned.device_info().name
        );
    }
    Ok(())
}

fn main() -> AnyResult<()> {
    let features = EnabledFeatures {
        dynamic_rendering: true,
        synchronization2: true,
        separate_depth_stencil_layouts: true,
    };
    let validation = std::env::var_os("RELIEF_EXAMPLE_VALIDATION").is_some();
    let engine = Engine::new(validation, features)?;
    let outcome = if std::env::args().any(|a| a == "--bench") {
        bench(&engine)
    } else {
        engine
            .renderer()
            .map_err(Into::into)
            .and_then(|mut renderer| {
                let descs = orbit_frames(&mut renderer, 4, 2)?;
                let images =
                    render_frames(&engine, &mut renderer, &descs, TargetOptions::default())?;
                for (i, image) in images.iter().enumerate() {
                    image.save(format!("interop-{i}.png"))?;
                }
                println!("wrote interop-0.png … interop-{}.png", images.len() - 1);
                Ok(())
            })
    };
    for message in engine.destroy() {
        eprintln!("validation: {message}");
    }
    outcome
}
