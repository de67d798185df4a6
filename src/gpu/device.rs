//! The physical devices: listing them with what relief needs to know (name, type, driver,
//! API version, whether relief can use it), choosing one by `--device`, and its graphics
//! queue family. No logical device is made here (`context.rs` does that).

use std::{fmt, str::FromStr};

use ash::vk;

use crate::error::{Error, Result, VkResultExt};

/// Which physical device to use.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum DeviceSelector {
    /// The first hardware GPU if there is one, else the first device (lavapipe on a CPU machine).
    #[default]
    Default,
    /// The device at this index in `relief devices`.
    Index(usize),
    /// The first device whose name or driver contains this text, ignoring case;
    /// `lavapipe` (Mesa's Vulkan driver) also finds the device it names `llvmpipe`.
    Name(String),
}

/// The environment variable (`RELIEF_DEVICE`) the tests, `relief` and the scripts choose a device by, as
/// `--device` does (an index or part of a name).
pub(crate) const DEVICE_VARIABLE: &str = "RELIEF_DEVICE";

impl DeviceSelector {
    /// The device `RELIEF_DEVICE` names; `Default` when it is unset or empty. relief's
    /// own `Renderer::new` never reads it: a test harness or a tool opts in.
    ///
    /// # Errors
    /// When it is set to text that is not valid Unicode.
    pub fn from_env() -> std::result::Result<DeviceSelector, String> {
        match std::env::var(DEVICE_VARIABLE) {
            Ok(text) if text.trim().is_empty() => Ok(DeviceSelector::Default),
            Ok(text) => text.parse(),
            Err(std::env::VarError::NotPresent) => Ok(DeviceSelector::Default),
            Err(std::env::VarError::NotUnicode(_)) => {
                Err(format!("{DEVICE_VARIABLE} is not valid Unicode"))
            }
        }
    }

    /// Where in `devices` (as [`crate::list_devices`] lists them) the device this selector
    /// chooses is, if it is there: what an engine that makes its own device uses to honour
    /// `--device` or `RELIEF_DEVICE`.
    pub fn position_in(&self, devices: &[DeviceInfo]) -> Option<usize> {
        match self {
            DeviceSelector::Default => devices
                .iter()
                .position(|d| d.device_type.ends_with("GPU") && d.usable.is_ok())
                .or_else(|| devices.iter().position(|d| d.usable.is_ok()))
                .or(if devices.is_empty() { None } else { Some(0) }),
            DeviceSelector::Index(index) => (*index < devices.len()).then_some(*index),
            DeviceSelector::Name(name) => devices.iter().position(|d| Self::names(name, d)),
        }
    }

    /// Whether a device is the one this name chooses (ignoring case, in its name or driver).
    fn names(wanted: &str, info: &DeviceInfo) -> bool {
        let wanted = wanted.to_lowercase();
        let found = |text: &str| text.to_lowercase().contains(&wanted);
        found(&info.name)
            || found(&info.driver)
            || (wanted == "lavapipe" && info.name.to_lowercase().contains("llvmpipe"))
    }
}

impl FromStr for DeviceSelector {
    type Err = String;
    fn from_str(text: &str) -> std::result::Result<Self, Self::Err> {
        if text.trim().is_empty() {
            return Err(
                "an empty device name; give an index or part of a name from `relief devices`"
                    .into(),
            );
        }
        Ok(match text.parse::<usize>() {
            Ok(index) => DeviceSelector::Index(index),
            Err(_) => DeviceSelector::Name(text.to_owned()),
        })
    }
}

/// What a device is, as `relief devices` prints it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DeviceInfo {
    pub index: usize,
    pub name: String,
    pub device_type: String,
    /// Vulkan version the device supports, e.g. "1.3.230".
    pub api_version: String,
    /// Driver name and version string, e.g. "llvmpipe: Mesa 22.3.6 (LLVM 15.0.6)". Goldens record it.
    pub driver: String,
    /// Whether relief can run on it (Vulkan 1.3 with a graphics queue), or why not.
    pub usable: std::result::Result<(), String>,
}

impl fmt::Display for DeviceInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}: {} ({}, Vulkan {}, {})",
            self.index, self.name, self.device_type, self.api_version, self.driver
        )?;
        if let Err(why) = &self.usable {
            write!(f, " [unusable: {why}]")?;
        }
        Ok(())
    }
}

pub(crate) fn version_string(version: u32) -> String {
    format!(
        "{}.{}.{}",
        vk::api_version_major(version),
        vk::api_version_minor(version),
        vk::api_version_patch(version)
    )
}

/// The first queue family with graphics, and its timestamp valid bits.
pub(crate) fn graphics_queue_family(
    instance: &ash::Instance,
    physical_device: vk::PhysicalDevice,
) -> Option<(u32, u32)> {
    // SAFETY: physical_device was enumerated from this live instance.
    let families = unsafe { instance.get_physical_device_queue_family_properties(physical_device) };
    let index = families
        .iter()
        .position(|f| f.queue_flags.contains(vk::QueueFlags::GRAPHICS))?;
    Some((
        u32::try_from(index).ok()?,
        families[index].timestamp_valid_bits,
    ))
}

pub(crate) fn describe(
    instance: &ash::Instance,
    index: usize,
    physical_device: vk::PhysicalDevice,
) -> DeviceInfo {
    let mut driver = vk::PhysicalDeviceDriverProperties::default();
    let mut properties = vk::PhysicalDeviceProperties2::default().push_next(&mut driver);
    // SAFETY: physical_device belongs to this live instance; the instance is Vulkan 1.3, so
    // vkGetPhysicalDeviceProperties2 and the driver-properties struct (core 1.2) are available.
    unsafe { instance.get_physical_device_properties2(physical_device, &mut properties) };
    let properties = properties.properties;
    let name = properties
        .device_name_as_c_str()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|_| "unnamed device".into());
    let driver_name = driver
        .driver_name_as_c_str()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let driver_info = driver
        .driver_info_as_c_str()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let device_type = match properties.device_type {
        vk::PhysicalDeviceType::DISCRETE_GPU => "discrete GPU",
        vk::PhysicalDeviceType::INTEGRATED_GPU => "integrated GPU",
        vk::PhysicalDeviceType::VIRTUAL_GPU => "virtual GPU",
        vk::PhysicalDeviceType::CPU => "CPU",
        _ => "other",
    };
    let usable = if properties.api_version < vk::API_VERSION_1_3 {
        Err("needs Vulkan 1.3 (dynamic rendering, synchronization2)".to_owned())
    } else if graphics_queue_family(instance, physical_device).is_none() {
        Err("no graphics queue".to_owned())
    } else {
        Ok(())
    };
    DeviceInfo {
        index,
        name,
        device_type: device_type.to_owned(),
        api_version: version_string(properties.api_version),
        // SwiftShader gives no driver info: its name alone, with no dangling separator.
        driver: if driver_info.trim().is_empty() {
            driver_name
        } else {
            format!("{driver_name}: {driver_info}")
        },
        usable,
    }
}

pub(crate) fn enumerate(instance: &ash::Instance) -> Result<Vec<(vk::PhysicalDevice, DeviceInfo)>> {
    // SAFETY: a plain query on a live instance.
    let physical_devices =
        unsafe { instance.enumerate_physical_devices() }.during("vkEnumeratePhysicalDevices")?;
    Ok(physical_devices
        .into_iter()
        .enumerate()
        .map(|(index, pd)| (pd, describe(instance, index, pd)))
        .collect())
}

pub(crate) fn choose(
    devices: &[(vk::PhysicalDevice, DeviceInfo)],
    selector: &DeviceSelector,
) -> Result<(vk::PhysicalDevice, DeviceInfo)> {
    let available = || {
        devices
            .iter()
            .map(|(_, d)| format!("{}: {}", d.index, d.name))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let infos: Vec<DeviceInfo> = devices.iter().map(|(_, d)| d.clone()).collect();
    let found = selector.position_in(&infos).and_then(|i| devices.get(i));
    let Some((physical_device, info)) = found else {
        if devices.is_empty() {
            return Err(Error::NoDevice(String::new()));
        }
        let wanted = match selector {
            DeviceSelector::Index(i) => i.to_string(),
            DeviceSelector::Name(n) => n.clone(),
            DeviceSelector::Default => String::new(),
        };
        return Err(Error::DeviceNotFound {
            wanted,
            available: available(),
        });
    };
    if let Err(why) = &info.usable {
        return Err(Error::Unsupported(format!("device {}: {why}", info.name)));
    }
    Ok((*physical_device, info.clone()))
}
