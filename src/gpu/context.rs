//! The one owner of the Vulkan instance, debug messenger, physical device, device, queue and
//! memory allocator. Every other GPU object is created from a `&mut Context` and destroyed
//! through it before the context drops; `Drop for Context` writes the teardown order down.

use std::{ffi::CStr, mem::ManuallyDrop, sync::Arc};

use ash::vk;
use gpu_allocator::vulkan::{Allocator, AllocatorCreateDesc};

pub use super::device::{DeviceInfo, DeviceSelector};
pub use super::messenger::ValidationLog;
use super::{
    device::{choose, enumerate, graphics_queue_family, version_string},
    messenger::{messenger_desc, Messenger},
    pipeline_cache::CacheIdentity,
};
use crate::error::{Error, Result, VkResultExt};

const VALIDATION_LAYER: &CStr = c"VK_LAYER_KHRONOS_validation";

/// Environment variable naming the Vulkan loader library to open instead of `libvulkan.so.1`.
pub const LOADER_ENV: &str = "RELIEF_VULKAN_LOADER";

/// Creation parameters for a [`Context`].
#[derive(Clone, Debug, Default)]
pub struct ContextDesc {
    pub device: DeviceSelector,
    /// Enable `VK_LAYER_KHRONOS_validation` with synchronization validation.
    pub validation: bool,
}

/// Instance, device, queue and allocator, owned together.
pub struct Context {
    // Kept alive for the instance's function pointers; never used after creation otherwise.
    _entry: ash::Entry,
    instance: ash::Instance,
    messenger: Option<Messenger>,
    log: Arc<ValidationLog>,
    pub(crate) physical_device: vk::PhysicalDevice,
    pub(crate) info: DeviceInfo,
    pub(crate) limits: vk::PhysicalDeviceLimits,
    /// What names and checks the device's pipeline cache on disk.
    pub(crate) cache_identity: CacheIdentity,
    pub(crate) device: ash::Device,
    pub(crate) queue: vk::Queue,
    pub(crate) queue_family: u32,
    /// Valid bits of the queue's timestamps; 0 when it cannot time GPU work.
    pub(crate) timestamp_valid_bits: u32,
    debug_names: Option<ash::ext::debug_utils::Device>,
    allocator: ManuallyDrop<Allocator>,
    /// How long a fence wait may take before it is reported as [`Error::Timeout`].
    pub(crate) fence_timeout: std::time::Duration,
    /// Set when the device was lost: `Drop` then leaks the device, the allocator and the
    /// instance on purpose instead of destroying objects a lost device may still use.
    pub(crate) leak_on_drop: bool,
    /// The instance and device belong to the caller ([`Context::from_raw`]): `Drop` frees
    /// only the allocator and never destroys them.
    borrowed: bool,
    /// A `VkResult` the next fence wait returns instead of waiting (0: none), to test what
    /// relief does when a wait fails ([`crate::Renderer::inject_wait_failure`]).
    #[cfg(feature = "measure")]
    injected_wait_failure: std::sync::atomic::AtomicI32,
}

/// The Vulkan 1.3 features a borrowed device was created with, as the caller enabled them
/// in `VkPhysicalDeviceVulkan13Features` (Vulkan cannot be asked which were enabled).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EnabledFeatures {
    pub dynamic_rendering: bool,
    pub synchronization2: bool,
    /// `VkPhysicalDeviceVulkan12Features::separateDepthStencilLayouts` (core in 1.2, which
    /// every 1.2 device supports): relief moves depth images to `DEPTH_ATTACHMENT_OPTIMAL`.
    pub separate_depth_stencil_layouts: bool,
}

/// Vulkan objects an engine owns and lends to relief: see [`crate::Renderer::from_raw`].
#[derive(Clone)]
pub struct RawVulkan {
    /// The loader the instance was made with; relief keeps a clone (it holds the library open).
    pub entry: ash::Entry,
    pub instance: ash::Instance,
    /// The `apiVersion` the instance was created with (`VkApplicationInfo::apiVersion`).
    pub instance_api_version: u32,
    pub physical_device: vk::PhysicalDevice,
    pub device: ash::Device,
    /// The queue family of `queue`; it must support graphics.
    pub queue_family: u32,
    /// The queue relief submits its uploads (and owned-path frames) to.
    pub queue: vk::Queue,
    /// What the device was created with; relief needs dynamicRendering and synchronization2.
    pub enabled_features: EnabledFeatures,
}

/// The fence timeout a context starts with: a frame or upload that takes longer has hung.
pub const DEFAULT_FENCE_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(60);

/// Opens the Vulkan loader: `$RELIEF_VULKAN_LOADER` if set, else the system's `libvulkan.so.1`.
fn load_entry() -> Result<ash::Entry> {
    let entry = match std::env::var_os(LOADER_ENV) {
        // SAFETY: loading a shared library runs its initialisers; the Vulkan loader's are sound,
        // and a path the user names is theirs to trust.
        Some(path) => unsafe { ash::Entry::load_from(&path) }
            .map_err(|e| Error::LoaderMissing(format!("{}: {e}", path.to_string_lossy()))),
        // SAFETY: as above, for the system loader.
        None => unsafe { ash::Entry::load() }.map_err(|e| Error::LoaderMissing(e.to_string())),
    }?;
    Ok(entry)
}

fn create_instance(
    entry: &ash::Entry,
    validation: bool,
    log: &Arc<ValidationLog>,
) -> Result<ash::Instance> {
    // SAFETY: a plain query on a loaded entry.
    let layers = unsafe { entry.enumerate_instance_layer_properties() }
        .during("vkEnumerateInstanceLayerProperties")?;
    let has_layer = layers
        .iter()
        .any(|l| l.layer_name_as_c_str() == Ok(VALIDATION_LAYER));
    if validation && !has_layer {
        return Err(Error::ValidationLayerMissing);
    }
    let app_info = vk::ApplicationInfo::default()
        .application_name(c"relief")
        .engine_name(c"relief")
        .api_version(vk::API_VERSION_1_3);
    let layer_names = [VALIDATION_LAYER.as_ptr()];
    let extension_names = [ash::ext::debug_utils::NAME.as_ptr()];
    let enabled_features = [vk::ValidationFeatureEnableEXT::SYNCHRONIZATION_VALIDATION];
    let mut validation_features =
        vk::ValidationFeaturesEXT::default().enabled_validation_features(&enabled_features);
    let mut messenger_info = messenger_desc(log);
    let mut create_info = vk::InstanceCreateInfo::default().application_info(&app_info);
    if validation {
        // The messenger chained here also hears instance creation and destruction.
        create_info = create_info
            .enabled_layer_names(&layer_names)
            .enabled_extension_names(&extension_names)
            .push_next(&mut validation_features)
            .push_next(&mut messenger_info);
    }
    // SAFETY: every pointer in create_info refers to locals that outlive the call.
    unsafe { entry.create_instance(&create_info, None) }.map_err(|result| match result {
        vk::Result::ERROR_INCOMPATIBLE_DRIVER => {
            Error::NoDevice(" (the Vulkan loader found no driver)".into())
        }
        result => Error::vulkan("vkCreateInstance", result),
    })
}

/// relief's memory allocator on a device (its own, or a borrowed one).
fn create_allocator(
    instance: &ash::Instance,
    device: &ash::Device,
    physical_device: vk::PhysicalDevice,
) -> Result<Allocator> {
    Allocator::new(&AllocatorCreateDesc {
        instance: instance.clone(),
        device: device.clone(),
        physical_device,
        debug_settings: Default::default(),
        buffer_device_address: false,
        allocation_sizes: Default::default(),
    })
    .map_err(|source| Error::allocation("allocator", source))
}

/// Lists the Vulkan devices the loader sees, in the order `--device INDEX` uses.
///
/// # Errors
/// [`Error::LoaderMissing`] without a loader, [`Error::NoDevice`] when it finds no driver.
pub fn list_devices() -> Result<Vec<DeviceInfo>> {
    let entry = load_entry()?;
    let log = Arc::new(ValidationLog::default());
    let instance = create_instance(&entry, false, &log)?;
    let devices = enumerate(&instance);
    // SAFETY: nothing was created from the instance; physical devices need no destruction.
    unsafe { instance.destroy_instance(None) };
    Ok(devices?.into_iter().map(|(_, info)| info).collect())
}

impl Context {
    /// Opens the loader, creates the instance (with validation if asked), picks a device and
    /// creates it with one graphics queue and a memory allocator.
    ///
    /// # Errors
    /// A missing loader, layer or device, or a failed Vulkan call, each as its own [`Error`].
    pub fn new(desc: &ContextDesc) -> Result<Self> {
        let entry = load_entry()?;
        let log = Arc::new(ValidationLog::default());
        let instance = create_instance(&entry, desc.validation, &log)?;
        // From here on, a failure must destroy what was made: `Partial` does that on drop.
        let mut partial = Partial {
            instance: Some(instance),
            messenger: None,
            device: None,
        };
        let instance = partial.instance.as_ref().expect("just set");
        if desc.validation {
            let loader = ash::ext::debug_utils::Instance::new(&entry, instance);
            // SAFETY: the create info's user_data points into `log`, which the context keeps.
            let raw = unsafe { loader.create_debug_utils_messenger(&messenger_desc(&log), None) }
                .during("vkCreateDebugUtilsMessengerEXT")?;
            partial.messenger = Some(Messenger { loader, raw });
        }
        let devices = enumerate(instance)?;
        let (physical_device, info) = choose(&devices, &desc.device)?;
        let (queue_family, timestamp_valid_bits) = graphics_queue_family(instance, physical_device)
            .ok_or_else(|| {
                Error::Unsupported(format!("device {}: no graphics queue", info.name))
            })?;
        // SAFETY: physical_device belongs to this live instance.
        let limits = unsafe { instance.get_physical_device_properties(physical_device) }.limits;

        let mut features12 = vk::PhysicalDeviceVulkan12Features::default();
        let mut features13 = vk::PhysicalDeviceVulkan13Features::default();
        let mut features = vk::PhysicalDeviceFeatures2::default()
            .push_next(&mut features12)
            .push_next(&mut features13);
        // SAFETY: as above; the instance is 1.3, so the 1.2 and 1.3 feature structs are valid
        // to chain.
        unsafe { instance.get_physical_device_features2(physical_device, &mut features) };
        if features13.dynamic_rendering == vk::FALSE
            || features13.synchronization2 == vk::FALSE
            || features12.separate_depth_stencil_layouts == vk::FALSE
        {
            return Err(Error::Unsupported(format!(
                "device {}: needs dynamicRendering, synchronization2 and \
                 separateDepthStencilLayouts",
                info.name
            )));
        }
        let priorities = [1.0];
        let queue_infos = [vk::DeviceQueueCreateInfo::default()
            .queue_family_index(queue_family)
            .queue_priorities(&priorities)];
        let mut enable12 =
            vk::PhysicalDeviceVulkan12Features::default().separate_depth_stencil_layouts(true);
        let mut enable13 = vk::PhysicalDeviceVulkan13Features::default()
            .dynamic_rendering(true)
            .synchronization2(true);
        let device_info = vk::DeviceCreateInfo::default()
            .queue_create_infos(&queue_infos)
            .push_next(&mut enable12)
            .push_next(&mut enable13);
        // SAFETY: the physical device is live and supports every feature enabled above.
        let device = unsafe { instance.create_device(physical_device, &device_info, None) }
            .during("vkCreateDevice")?;
        partial.device = Some(device.clone());
        // SAFETY: queue 0 of queue_family was requested in device_info.
        let queue = unsafe { device.get_device_queue(queue_family, 0) };
        let allocator = create_allocator(instance, &device, physical_device)?;
        let debug_names = partial
            .messenger
            .is_some()
            .then(|| ash::ext::debug_utils::Device::new(instance, &device));
        let cache_identity = CacheIdentity::of(instance, physical_device);
        let (instance, messenger) = partial.release();
        Ok(Context {
            _entry: entry,
            instance,
            messenger,
            log,
            physical_device,
            info,
            limits,
            cache_identity,
            device,
            queue,
            queue_family,
            timestamp_valid_bits,
            debug_names,
            allocator: ManuallyDrop::new(allocator),
            fence_timeout: DEFAULT_FENCE_TIMEOUT,
            leak_on_drop: false,
            #[cfg(feature = "measure")]
            injected_wait_failure: std::sync::atomic::AtomicI32::new(0),
            borrowed: false,
        })
    }

    /// A context on an engine's instance and device: relief makes only its allocator.
    ///
    /// # Safety
    /// As [`crate::Renderer::from_raw`]: the handles are valid and outlive the context, and
    /// `queue` is not used by another thread while the context submits to it or drops.
    ///
    /// # Errors
    /// [`Error::Unsupported`] naming what the device or instance lacks (Vulkan 1.3, a
    /// graphics queue family, dynamicRendering, synchronization2), or a failed allocator.
    pub unsafe fn from_raw(raw: RawVulkan) -> Result<Self> {
        let RawVulkan {
            entry,
            instance,
            instance_api_version,
            physical_device,
            device,
            queue_family,
            queue,
            enabled_features,
        } = raw;
        let needs = |what: String| Err(Error::Unsupported(format!("the borrowed device: {what}")));
        if instance_api_version < vk::API_VERSION_1_3 {
            return needs(format!(
                "the instance was created for Vulkan {}; relief needs apiVersion 1.3",
                version_string(instance_api_version)
            ));
        }
        if queue == vk::Queue::null() || device.handle() == vk::Device::null() {
            return Err(Error::InvalidInput(
                "the borrowed device or queue is a null handle".into(),
            ));
        }
        let devices = enumerate(&instance)?;
        let Some((_, info)) = devices.iter().find(|(pd, _)| *pd == physical_device) else {
            return Err(Error::InvalidInput(
                "the borrowed physical device is not one of the instance's".into(),
            ));
        };
        if let Err(why) = &info.usable {
            return needs(format!("{}: {why}", info.name));
        }
        // SAFETY: physical_device belongs to this live instance (found among its devices).
        let families =
            unsafe { instance.get_physical_device_queue_family_properties(physical_device) };
        let Some(family) = families.get(queue_family as usize) else {
            return needs(format!(
                "queue family {queue_family} does not exist ({} has {})",
                info.name,
                families.len()
            ));
        };
        if !family.queue_flags.contains(vk::QueueFlags::GRAPHICS) {
            return needs(format!("queue family {queue_family} has no graphics"));
        }
        let missing: Vec<&str> = [
            (enabled_features.dynamic_rendering, "dynamicRendering"),
            (enabled_features.synchronization2, "synchronization2"),
            (
                enabled_features.separate_depth_stencil_layouts,
                "separateDepthStencilLayouts",
            ),
        ]
        .into_iter()
        .filter(|(enabled, _)| !enabled)
        .map(|(_, name)| name)
        .collect();
        if !missing.is_empty() {
            return needs(format!(
                "created without {} (VkPhysicalDeviceVulkan13Features, \
                 VkPhysicalDeviceVulkan12Features); relief needs dynamicRendering, \
                 synchronization2 and separateDepthStencilLayouts enabled",
                missing.join(" and ")
            ));
        }
        // SAFETY: as above.
        let limits = unsafe { instance.get_physical_device_properties(physical_device) }.limits;
        let cache_identity = CacheIdentity::of(&instance, physical_device);
        let allocator = create_allocator(&instance, &device, physical_device)?;
        Ok(Context {
            _entry: entry,
            instance,
            messenger: None,
            log: Arc::new(ValidationLog::default()),
            physical_device,
            info: info.clone(),
            limits,
            cache_identity,
            device,
            queue,
            queue_family,
            timestamp_valid_bits: family.timestamp_valid_bits,
            debug_names: None,
            allocator: ManuallyDrop::new(allocator),
            fence_timeout: DEFAULT_FENCE_TIMEOUT,
            leak_on_drop: false,
            #[cfg(feature = "measure")]
            injected_wait_failure: std::sync::atomic::AtomicI32::new(0),
            borrowed: true,
        })
    }

    /// Whether the device is an engine's ([`Context::from_raw`]).
    pub(crate) fn is_borrowed(&self) -> bool {
        self.borrowed
    }

    /// Makes the next fence wait fail with `result` without waiting.
    #[cfg(feature = "measure")]
    pub(crate) fn inject_wait_failure(&self, result: vk::Result) {
        self.injected_wait_failure
            .store(result.as_raw(), std::sync::atomic::Ordering::Relaxed);
    }

    /// The injected wait failure, if one is set; clears it.
    #[cfg(feature = "measure")]
    pub(crate) fn take_injected_wait_failure(&self) -> Option<vk::Result> {
        let raw = self
            .injected_wait_failure
            .swap(0, std::sync::atomic::Ordering::Relaxed);
        (raw != 0).then(|| vk::Result::from_raw(raw))
    }

    /// Waits until relief's submissions are done: the whole device when relief owns it,
    /// the one queue relief submits to when the device is borrowed (the engine may be using
    /// its other queues).
    pub(crate) fn wait_idle(&self) -> Result<()> {
        if self.borrowed {
            // SAFETY: the queue is relief's to use during this call (from_raw's contract).
            unsafe { self.device.queue_wait_idle(self.queue) }.during("vkQueueWaitIdle")
        } else {
            // SAFETY: the device is live; the renderer's `&mut` access synchronises its queue.
            unsafe { self.device.device_wait_idle() }.during("vkDeviceWaitIdle")
        }
    }

    /// The device in use.
    pub fn device_info(&self) -> &DeviceInfo {
        &self.info
    }

    /// The validation layer's warnings and errors; shared, so it can be read after teardown.
    pub fn validation_log(&self) -> Arc<ValidationLog> {
        Arc::clone(&self.log)
    }

    /// What the device can do with a format in optimal tiling.
    pub(crate) fn optimal_features(&self, format: vk::Format) -> vk::FormatFeatureFlags {
        // SAFETY: a plain query on the live instance's physical device.
        unsafe {
            self.instance
                .get_physical_device_format_properties(self.physical_device, format)
        }
        .optimal_tiling_features
    }

    /// Whether a colour target of this format and size can be a linear image in host memory
    /// that the host reads in place, without a copy into a readback buffer. Only on a CPU
    /// device: there all memory is the host's and the rasteriser writes any layout alike, so
    /// the copy is one more pass over the frame for nothing (lavapipe, cube at 1024²: 9.9
    /// against 9.3 ms a frame). A GPU renders fastest into its own tiled memory and copies
    /// out of it.
    pub(crate) fn reads_targets_in_place(
        &self,
        format: vk::Format,
        width: u32,
        height: u32,
    ) -> bool {
        // SAFETY: plain queries on the live instance's physical device.
        let (properties, features, image) = unsafe {
            (
                self.instance
                    .get_physical_device_properties(self.physical_device),
                self.instance
                    .get_physical_device_format_properties(self.physical_device, format),
                self.instance.get_physical_device_image_format_properties(
                    self.physical_device,
                    format,
                    vk::ImageType::TYPE_2D,
                    vk::ImageTiling::LINEAR,
                    vk::ImageUsageFlags::COLOR_ATTACHMENT,
                    vk::ImageCreateFlags::empty(),
                ),
            )
        };
        properties.device_type == vk::PhysicalDeviceType::CPU
            && features
                .linear_tiling_features
                .contains(vk::FormatFeatureFlags::COLOR_ATTACHMENT)
            && image.is_ok_and(|limits| {
                limits.max_extent.width >= width && limits.max_extent.height >= height
            })
    }

    pub(crate) fn allocator(&mut self) -> &mut Allocator {
        &mut self.allocator
    }

    /// Gives an object a name that validation messages will show. A no-op without validation.
    pub(crate) fn set_name<H: vk::Handle>(&self, handle: H, name: &str) {
        let Some(debug_names) = &self.debug_names else {
            return;
        };
        let Ok(name) = std::ffi::CString::new(name) else {
            return;
        };
        let info = vk::DebugUtilsObjectNameInfoEXT::default()
            .object_handle(handle)
            .object_name(&name);
        // SAFETY: the handle is a live object of this device; naming is externally synchronised
        // by `&self` being the only path to the device's objects.
        if let Err(e) = unsafe { debug_names.set_debug_utils_object_name(&info) } {
            self.log
                .push(format!("[relief] naming {name:?} failed: {e}"));
        }
    }
}

impl Drop for Context {
    /// Teardown order: wait for the GPU (relief's queue only, on a borrowed device); check
    /// that no allocation is live (gpu-allocator frees leaks silently, so they are reported
    /// to the validation log here); drop the allocator, which frees its memory blocks on the
    /// device; destroy the device (the validation layer reports any object still alive,
    /// VUID-vkDestroyDevice-device-00378); destroy the messenger, which must outlive the
    /// device to hear those reports; destroy the instance. A borrowed device and instance
    /// stop after the allocator: they are the engine's to destroy.
    fn drop(&mut self) {
        if self.leak_on_drop {
            // A lost device may still be using its objects; destroying them is not worth the
            // risk in a process that goes on. The validation log says so.
            self.log.push(
                "[relief] device lost: the device, its memory and the instance are leaked on purpose"
                    .into(),
            );
            return;
        }
        // The renderer waited already; a context can also be dropped without one (a failed
        // creation), and a second wait on an idle queue costs nothing.
        if let Err(e) = self.wait_idle() {
            self.log.push(format!("[relief] at teardown: {e}"));
        }
        let report = self.allocator.generate_report();
        for leak in &report.allocations {
            self.log.push(format!(
                "[error] gpu-allocator: allocation {:?} ({} bytes) still live at teardown",
                leak.name, leak.size
            ));
        }
        // SAFETY: the allocator is dropped exactly once, here, and never used again.
        unsafe { ManuallyDrop::drop(&mut self.allocator) };
        if self.borrowed {
            // The device and instance are the engine's: it destroys them.
            return;
        }
        // SAFETY: the GPU is idle and the allocator, the last user of the device, is gone.
        unsafe { self.device.destroy_device(None) };
        if let Some(messenger) = self.messenger.take() {
            // SAFETY: the messenger belongs to this instance and nothing uses it any more.
            unsafe {
                messenger
                    .loader
                    .destroy_debug_utils_messenger(messenger.raw, None)
            };
        }
        // SAFETY: every child of the instance (device, messenger) is destroyed above.
        unsafe { self.instance.destroy_instance(None) };
    }
}

/// What `Context::new` has created so far; destroys it in order if creation fails midway.
struct Partial {
    instance: Option<ash::Instance>,
    messenger: Option<Messenger>,
    device: Option<ash::Device>,
}

impl Partial {
    fn release(mut self) -> (ash::Instance, Option<Messenger>) {
        self.device = None;
        let instance = self.instance.take().expect("instance set before release");
        (instance, self.messenger.take())
    }
}

impl Drop for Partial {
    fn drop(&mut self) {
        if let Some(device) = self.device.take() {
            // SAFETY: creation failed after the device; nothing else was made on it.
            unsafe { device.destroy_device(None) };
        }
        if let Some(instance) = self.instance.take() {
            if let Some(messenger) = self.messenger.take() {
                // SAFETY: the messenger is a child of this instance and unused.
                unsafe {
                    messenger
                        .loader
                        .destroy_debug_utils_messenger(messenger.raw, None)
                };
            }
            // SAFETY: its children are destroyed above.
            unsafe { instance.destroy_instance(None) };
        }
    }
}
