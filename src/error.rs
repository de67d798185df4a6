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
    /// The device lacks something relief needs (a format, a sample count, a feature).
    #[error("{0}")]
    Unsupported(String),
    /// A Vulkan call failed. `code` is the `VkResult` value, `result` its name; relief's API
    /// keeps ash's types out of its errors so that they are not part of its semver.
    #[error("{op} failed: {result}")]
    Vulkan {
        op: &'static str,
        result: String,
        code: i32,
    },
    /// The device was lost (driver crash or reset); nothing on it can be used any more. The
    /// renderer is lost from then on: every later call returns [`Error::Lost`].
    #[error("Vulkan device lost during {0}")]
    DeviceLost(&'static str),
    /// A fence did not signal in time: the GPU hung or the frame is far too heavy. The
    /// renderer is lost from then on: every later call returns [`Error::Lost`].
    #[error("timed out waiting for {0}")]
    Timeout(&'static str),
    /// Waiting for a fence failed for another reason (`VK_ERROR_OUT_OF_HOST_MEMORY`,
    /// `VK_ERROR_OUT_OF_DEVICE_MEMORY`): the work may still be running, so nothing it uses
    /// can be freed or reused. The renderer is lost from then on, as after a timeout.
    #[error("waiting for {op} failed: {result}; its work may still be running on the device")]
    WaitFailed { op: &'static str, result: String },
    /// An earlier timeout or device loss left the renderer unusable; drop it and make another.
    #[error("the renderer is unusable after an earlier failure: {0}")]
    Lost(String),
    /// The allocator could not place a resource.
    #[error("GPU memory for {name}: {cause}")]
    Allocation { name: String, cause: String },
    /// A mesh file (OBJ) could not be read or makes no sense.
    #[error("{}: {message}", path.display())]
    Mesh { path: PathBuf, message: String },
    /// A texture file could not be read, decoded, or is too large.
    #[error("{}: {message}", path.display())]
    Texture { path: PathBuf, message: String },
    /// A file could not be read.
    #[error("{}: {cause}", path.display())]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
    /// An output (PNG, CSV, chart) could not be made or written.
    #[error("{}: {message}", path.display())]
    Output { path: PathBuf, message: String },
    /// A frame size the device cannot render.
    #[error("frame size {width}x{height}: {reason}")]
    InvalidSize {
        width: u32,
        height: u32,
        reason: String,
    },
    /// A parameter that makes no sense (camera, light, size, sample count).
    #[error("{0}")]
    InvalidInput(String),
    /// A handle that does not belong to this renderer, or was destroyed.
    #[error("{0}")]
    InvalidHandle(String),
    /// A bug in relief itself (an invariant broken); please report it.
    #[error("internal error (a bug in relief): {0}")]
    Internal(String),
}

impl Error {
    /// Whether the error leaves the renderer unusable (a timeout, a failed wait or a lost
    /// device): work may still be pending on the device.
    pub fn is_fatal(&self) -> bool {
        matches!(
            self,
            Error::DeviceLost(_) | Error::Timeout(_) | Error::WaitFailed { .. } | Error::Lost(_)
        )
    }

    pub(crate) fn vulkan(op: &'static str, result: vk::Result) -> Error {
        Error::Vulkan {
            op,
            result: format!("{result}"),
            code: result.as_raw(),
        }
    }

    pub(crate) fn allocation(name: &str, cause: impl std::fmt::Display) -> Error {
        Error::Allocation {
            name: name.to_owned(),
            cause: cause.to_string(),
        }
    }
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
            result => Error::vulkan(op, result),
        })
    }
}
