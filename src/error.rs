//! The crate's one error type. Every variant names the file, the device or the operation that
//! failed, so that the CLI can print it on one line and exit non-zero.

use std::path::PathBuf;

use ash::vk;

/// Everything that can go wrong in relief.
///
/// Each message is complete on one line (the underlying cause is part of it), so variants
/// carry their cause as a plain field rather than as a `source()` chain that would repeat it.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The Vulkan loader library could not be opened.
    #[error("cannot load the Vulkan loader ({0}); install it with: apt-get install libvulkan1")]
    LoaderMissing(String),
    /// The loader found no Vulkan device (no ICD, or none usable).
    #[error("no Vulkan device found{0}; for a CPU device install mesa-vulkan-drivers (lavapipe)")]
    NoDevice(String),
    /// `--device` named a device that is not there.
    #[error("no Vulkan device matches {wanted:?}; available: {available}")]
    DeviceNotFound { wanted: String, available: String },
    /// Validation was asked for and the layer is not installed.
    #[error(
        "VK_LAYER_KHRONOS_validation is not installed; apt-get install vulkan-validationlayers"
    )]
    ValidationLayerMissing,
    /// The device lacks something relief needs.
    #[error("{0}")]
    Unsupported(String),
    /// A Vulkan call failed.
    #[error("{op} failed: {result}")]
    Vulkan {
        op: &'static str,
        result: vk::Result,
    },
    /// The device was lost (driver crash or reset); nothing on it can be used any more.
    #[error("Vulkan device lost during {0}")]
    DeviceLost(&'static str),
    /// A fence did not signal in time: the GPU hung or the frame is far too heavy.
    #[error("timed out waiting for {0}")]
    Timeout(&'static str),
    /// gpu-allocator could not place a resource.
    #[error("GPU memory for {name}: {cause}")]
    Allocation {
        name: String,
        cause: gpu_allocator::AllocationError,
    },
    /// A mesh file (OBJ) could not be read or makes no sense.
    #[error("{}: {message}", path.display())]
    Mesh { path: PathBuf, message: String },
    /// A texture file could not be read, decoded, or is too large.
    #[error("{}: {message}", path.display())]
    Texture { path: PathBuf, message: String },
    /// A file could not be read or written.
    #[error("{}: {cause}", path.display())]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
    /// A frame size the device cannot render.
    #[error("frame size {width}x{height}: {reason}")]
    InvalidSize {
        width: u32,
        height: u32,
        reason: String,
    },
    /// A parameter that makes no sense (camera, light, size).
    #[error("{0}")]
    InvalidInput(String),
    /// A handle that does not belong to this renderer, or was destroyed.
    #[error("{0}")]
    InvalidHandle(&'static str),
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// Maps a failed Vulkan call to an [`Error`], keeping the operation's name. Device loss and
/// timeouts get their own variants: callers treat them differently from ordinary failures.
pub(crate) trait VkResultExt<T> {
    fn during(self, op: &'static str) -> Result<T>;
}

impl<T> VkResultExt<T> for std::result::Result<T, vk::Result> {
    fn during(self, op: &'static str) -> Result<T> {
        self.map_err(|result| match result {
            vk::Result::ERROR_DEVICE_LOST => Error::DeviceLost(op),
            vk::Result::TIMEOUT => Error::Timeout(op),
            result => Error::Vulkan { op, result },
        })
    }
}
