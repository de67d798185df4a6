//! The least any renderer on this machine's Vulkan pays before its first frame: load the
//! loader, create an instance (no layers, no extensions), find the first device and create
//! it with one queue, then tear down. No renderer, no scene, no frame. Time the whole process
//! (`hyperfine -N target/release/examples/driver_floor`) beside `relief render` and the wgpu
//! peer: the gap between the floor and a renderer is all the renderer can cut.

use ash::vk;

fn main() -> Result<(), String> {
    // SAFETY: the loader is loaded once and outlives every handle made from it (they are all
    // destroyed below, before `entry` drops).
    let entry = unsafe { ash::Entry::load() }.map_err(|e| format!("Vulkan loader: {e}"))?;
    let app = vk::ApplicationInfo::default().api_version(vk::API_VERSION_1_3);
    let info = vk::InstanceCreateInfo::default().application_info(&app);
    // SAFETY: `info` and what it points to live across the call.
    let instance = unsafe { entry.create_instance(&info, None) }
        .map_err(|e| format!("vkCreateInstance: {e}"))?;
    let result = create_device(&instance);
    // SAFETY: the device (if any) was destroyed in create_device; nothing else uses the
    // instance.
    unsafe { instance.destroy_instance(None) };
    let name = result?;
    eprintln!("driver_floor: created and destroyed {name}");
    Ok(())
}

/// Creates the first device with one queue of family 0 and destroys it; returns its name.
fn create_device(instance: &ash::Instance) -> Result<String, String> {
    // SAFETY: the instance is live.
    let physical = unsafe { instance.enumerate_physical_devices() }
        .map_err(|e| format!("vkEnumeratePhysicalDevices: {e}"))?
        .into_iter()
        .next()
        .ok_or("no Vulkan device")?;
    // SAFETY: `physical` came from this instance.
    let properties = unsafe { instance.get_physical_device_properties(physical) };
    let name = properties.device_name_as_c_str().map_or_else(
        |_| "a device".to_owned(),
        |n| n.to_string_lossy().into_owned(),
    );
    let priorities = [1.0];
    let queues = [vk::DeviceQueueCreateInfo::default()
        .queue_family_index(0)
        .queue_priorities(&priorities)];
    let info = vk::DeviceCreateInfo::default().queue_create_infos(&queues);
    // SAFETY: `physical` is a device of this instance, and every driver has queue family 0.
    let device = unsafe { instance.create_device(physical, &info, None) }
        .map_err(|e| format!("vkCreateDevice: {e}"))?;
    // SAFETY: nothing was submitted to the device.
    unsafe { device.destroy_device(None) };
    Ok(name)
}
