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

mod frames;
mod record;

use std::{
    error::Error,
    ffi::c_void,
    sync::{Arc, Mutex},
    time::Instant,
};

use relief::{
    ash::{self, vk},
    EnabledFeatures, RawVulkan, Renderer,
};

use frames::{external_target, EngineFrames};
pub use frames::{DrawnBefore, EngineReadback, TargetOptions};
pub use record::{orbit_frames, render_frames, render_frames_read};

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
        let mut physical_devices = unsafe { instance.enumerate_physical_devices() }?;
        // The device RELIEF_DEVICE names, as relief would pick it (the loader lists devices
        // in the same order for every instance).
        let wanted = relief::DeviceSelector::from_env()?;
        if wanted != relief::DeviceSelector::Default {
            let index = wanted
                .position_in(&relief::list_devices()?)
                .ok_or(format!("RELIEF_DEVICE names no device: {wanted:?}"))?;
            physical_devices = physical_devices.get(index).into_iter().copied().collect();
        }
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

    /// Whether the device can make an optimal-tiling depth attachment of `format`.
    pub fn supports_depth(&self, format: vk::Format) -> bool {
        // SAFETY: a plain query on the engine's live instance.
        let properties = unsafe {
            self.instance
                .get_physical_device_format_properties(self.physical_device, format)
        };
        properties
            .optimal_tiling_features
            .contains(vk::FormatFeatureFlags::DEPTH_STENCIL_ATTACHMENT)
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
