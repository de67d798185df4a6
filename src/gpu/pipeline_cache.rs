//! The Vulkan pipeline cache kept on disk between runs, so that a process does not compile
//! the same pipelines again: one file per device and driver version, written whole or not
//! at all, checked before the driver sees it and ignored (with a note) when it does not fit.

use std::path::{Path, PathBuf};

use ash::vk;

use crate::error::{Error, Result};

/// What a cache belongs to: the device, its driver, and the driver's cache format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CacheIdentity {
    pub device_uuid: [u8; 16],
    pub pipeline_cache_uuid: [u8; 16],
    pub vendor_id: u32,
    pub device_id: u32,
    pub driver_version: u32,
}

impl CacheIdentity {
    /// Reads the identity of a physical device.
    pub fn of(instance: &ash::Instance, physical_device: vk::PhysicalDevice) -> Self {
        let mut id = vk::PhysicalDeviceIDProperties::default();
        let mut properties = vk::PhysicalDeviceProperties2::default().push_next(&mut id);
        // SAFETY: physical_device belongs to the live 1.3 instance; the ID properties are core
        // 1.1.
        unsafe { instance.get_physical_device_properties2(physical_device, &mut properties) };
        let properties = properties.properties;
        CacheIdentity {
            device_uuid: id.device_uuid,
            pipeline_cache_uuid: properties.pipeline_cache_uuid,
            vendor_id: properties.vendor_id,
            device_id: properties.device_id,
            driver_version: properties.driver_version,
        }
    }

    /// The cache's file in `dir`: named by device UUID and driver version.
    pub fn file_in(&self, dir: &Path) -> PathBuf {
        let uuid: String = self
            .device_uuid
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        dir.join(format!("pipelines-{uuid}-{:08x}.bin", self.driver_version))
    }
}

/// relief's frame around the driver's data: magic, length and checksum, so that a truncated
/// or damaged file is caught before the driver parses it.
const MAGIC: &[u8; 8] = b"RELIEFPC";
const FRAME_BYTES: usize = 8 + 8 + 8;
/// A cache larger than this is not relief's (relief's pipelines take well under 1 MiB).
const MOST_BYTES: u64 = 64 << 20;

/// FNV-1a, 64-bit: a stable checksum (std's hasher may change between Rust releases).
fn checksum(data: &[u8]) -> u64 {
    data.iter().fold(0xcbf2_9ce4_8422_2325, |hash, &byte| {
        (hash ^ u64::from(byte)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// The driver's data in a cache file, or why it cannot be used. A missing file is
/// `Ok(None)`: nothing to say.
pub fn load(path: &Path, identity: &CacheIdentity) -> std::result::Result<Option<Vec<u8>>, String> {
    let shown = path.display();
    let file = match std::fs::File::open(path) {
        Ok(file) => file,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(format!("{shown}: {e}")),
    };
    let mut bytes = Vec::new();
    use std::io::Read as _;
    file.take(MOST_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| format!("{shown}: {e}"))?;
    if bytes.len() as u64 > MOST_BYTES {
        return Err(format!("{shown}: larger than {} MiB", MOST_BYTES >> 20));
    }
    let damaged = || format!("{shown}: not a complete relief pipeline cache");
    if bytes.len() < FRAME_BYTES || &bytes[..8] != MAGIC {
        return Err(damaged());
    }
    let word = |at: usize| u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap_or([0; 8]));
    let (length, sum) = (word(8), word(16));
    let data = &bytes[FRAME_BYTES..];
    if length != data.len() as u64 || sum != checksum(data) {
        return Err(damaged());
    }
    check_header(data, identity).map_err(|why| format!("{shown}: {why}"))?;
    Ok(Some(data.to_vec()))
}

/// Checks `VkPipelineCacheHeaderVersionOne` against the device, as the spec lays it out.
fn check_header(data: &[u8], identity: &CacheIdentity) -> std::result::Result<(), String> {
    if data.len() < 32 {
        return Err("the driver's header is cut short".into());
    }
    let u32_at =
        |at: usize| u32::from_le_bytes([data[at], data[at + 1], data[at + 2], data[at + 3]]);
    let (header_length, version) = (u32_at(0), u32_at(4));
    if header_length < 32
        || header_length as usize > data.len()
        || version != vk::PipelineCacheHeaderVersion::ONE.as_raw() as u32
    {
        return Err("an unknown cache header".into());
    }
    if u32_at(8) != identity.vendor_id
        || u32_at(12) != identity.device_id
        || data[16..32] != identity.pipeline_cache_uuid
    {
        return Err("made by another device or driver".into());
    }
    Ok(())
}

/// Writes the driver's data to `path` through a temporary file and a rename, so that an
/// interrupted write leaves the old cache (or none), never a partial one.
pub fn save(path: &Path, data: &[u8]) -> Result<()> {
    let output = |message: String| Error::Output {
        path: path.to_owned(),
        message,
    };
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| output(format!("creating the directory: {e}")))?;
    let mut bytes = Vec::with_capacity(FRAME_BYTES + data.len());
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&(data.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&checksum(data).to_le_bytes());
    bytes.extend_from_slice(data);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let temporary = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let written =
        std::fs::write(&temporary, &bytes).and_then(|()| std::fs::rename(&temporary, path));
    if let Err(e) = written {
        let _ = std::fs::remove_file(&temporary);
        return Err(output(e.to_string()));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn identity() -> CacheIdentity {
        CacheIdentity {
            device_uuid: [7; 16],
            pipeline_cache_uuid: [9; 16],
            vendor_id: 0x10005,
            device_id: 0,
            driver_version: 1,
        }
    }

    fn driver_data(identity: &CacheIdentity) -> Vec<u8> {
        let mut data = Vec::new();
        data.extend_from_slice(&32u32.to_le_bytes());
        data.extend_from_slice(&1u32.to_le_bytes());
        data.extend_from_slice(&identity.vendor_id.to_le_bytes());
        data.extend_from_slice(&identity.device_id.to_le_bytes());
        data.extend_from_slice(&identity.pipeline_cache_uuid);
        data.extend_from_slice(b"pipelines");
        data
    }

    #[test]
    fn a_saved_cache_loads_and_a_damaged_or_foreign_one_is_refused() {
        let dir = std::env::temp_dir().join(format!("relief-cache-test-{}", std::process::id()));
        let identity = identity();
        let path = identity.file_in(&dir);
        assert_eq!(load(&path, &identity), Ok(None), "no file: nothing to say");
        let data = driver_data(&identity);
        save(&path, &data).expect("saved");
        assert_eq!(load(&path, &identity), Ok(Some(data.clone())));
        let other = CacheIdentity {
            pipeline_cache_uuid: [1; 16],
            ..identity
        };
        let refused = load(&path, &other).expect_err("another driver's cache");
        assert!(refused.contains("another device or driver"), "{refused}");
        // Cut short, and one byte changed: the frame catches both.
        let bytes = std::fs::read(&path).expect("read");
        std::fs::write(&path, &bytes[..bytes.len() - 3]).expect("write");
        assert!(load(&path, &identity)
            .expect_err("cut")
            .contains("not a complete"));
        let mut flipped = bytes.clone();
        let last = flipped.len() - 1;
        flipped[last] ^= 1;
        std::fs::write(&path, &flipped).expect("write");
        assert!(load(&path, &identity)
            .expect_err("flipped")
            .contains("not a complete"));
        std::fs::write(&path, b"garbage").expect("write");
        assert!(load(&path, &identity).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
