//! `--cpu-caps`: lavapipe compiles shaders with LLVM for the host processor, so the same
//! driver gives other low bits on another instruction set (measured: 3,593 pixels of the
//! default scene differ by one step between AVX-512 and AVX2 machines). Mesa reads
//! `GALLIUM_OVERRIDE_CPU_CAPS` once, when the driver loads; relief sets it before any Vulkan
//! call, so every processor with at least the pinned set renders the same code path.

use std::sync::OnceLock;

use anyhow::bail;

/// The instruction sets lavapipe can be pinned to (Mesa's names).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum CpuCaps {
    /// SSE4.1: every x86-64 processor since 2008 (Intel Penryn, AMD Bulldozer).
    #[value(name = "sse4.1")]
    Sse41,
    /// AVX (without AVX2 or FMA): x86-64 processors since 2011 (Intel Sandy Bridge, AMD
    /// Bulldozer).
    #[value(name = "avx")]
    Avx,
}

impl CpuCaps {
    fn mesa_name(self) -> &'static str {
        match self {
            CpuCaps::Sse41 => "sse4.1",
            CpuCaps::Avx => "avx",
        }
    }
}

static PINNED: OnceLock<CpuCaps> = OnceLock::new();

/// Pins lavapipe's instruction set for this process. Call before any Vulkan call and before
/// any thread starts (the environment is process-wide, and Mesa reads it once).
pub(crate) fn pin(caps: CpuCaps) {
    std::env::set_var("GALLIUM_OVERRIDE_CPU_CAPS", caps.mesa_name());
    let _ = PINNED.set(caps);
}

/// Refuses a pin on a device that does not read it (any driver but lavapipe): frames would
/// not be what `--cpu-caps` promises.
pub(crate) fn check_device(device: &relief::DeviceInfo) -> anyhow::Result<()> {
    if let Some(caps) = PINNED.get() {
        if !device.name.starts_with("llvmpipe") {
            bail!(
                "--cpu-caps {} pins lavapipe's instruction set (GALLIUM_OVERRIDE_CPU_CAPS); {} does not read it",
                caps.mesa_name(),
                device.name
            );
        }
    }
    Ok(())
}
