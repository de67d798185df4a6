//! The offscreen frame's images: colour and depth targets (multisampled ones resolved into
//! the single-sample colour target), optional float normal and position targets, and their
//! host-visible readback buffers (or, on a CPU device, targets the host reads in place).

use ash::vk;
use gpu_allocator::MemoryLocation;

use super::{
    buffer::{Buffer, BufferDesc},
    context::Context,
    image::{Image, ImageDesc},
};
use crate::error::{Error, Result};

/// Colour target format: sRGB, so shaders write linear light and the bytes read back are the
/// sRGB-encoded values a PNG stores.
pub const COLOR_FORMAT: vk::Format = vk::Format::R8G8B8A8_SRGB;
/// Float targets for measurement: the shading normal and the object-space position.
pub const AUX_FORMAT: vk::Format = vk::Format::R32G32B32A32_SFLOAT;
const AUX_BYTES_PER_PIXEL: u64 = 16;
/// The colour target of linear frames (`Renderer::submit_linear`): the shaders' linear light
/// as f32, for 16-bit and float outputs.
pub const LINEAR_FORMAT: vk::Format = vk::Format::R32G32B32A32_SFLOAT;
/// Readback is 4 bytes a pixel, rows tightly packed (bufferRowLength = 0): any width works.
pub const BYTES_PER_PIXEL: u64 = 4;

/// The depth formats relief can use, best first (the spec guarantees one of the first two).
pub const DEPTH_FORMATS: [vk::Format; 3] = [
    vk::Format::D32_SFLOAT,
    vk::Format::X8_D24_UNORM_PACK32,
    vk::Format::D16_UNORM,
];

/// What a render target is made for: frames of equal keys share one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TargetKey {
    pub width: u32,
    pub height: u32,
    pub samples: vk::SampleCountFlags,
    /// [`COLOR_FORMAT`] or [`LINEAR_FORMAT`] (or an engine's format, for depth alone).
    pub color_format: vk::Format,
    /// With the float normal and position targets.
    pub aux: bool,
    /// Let the host read the targets in place where the device allows it
    /// (`Context::reads_targets_in_place`), rather than copy them to readback buffers.
    pub read_in_place: bool,
}

fn attachment(
    context: &mut Context,
    name: &str,
    key: &TargetKey,
    format: vk::Format,
    samples: vk::SampleCountFlags,
    usage: vk::ImageUsageFlags,
    host_readable: bool,
) -> Result<Image> {
    let aspect = if DEPTH_FORMATS.contains(&format) {
        vk::ImageAspectFlags::DEPTH
    } else {
        vk::ImageAspectFlags::COLOR
    };
    Image::create(
        context,
        &ImageDesc {
            name,
            width: key.width,
            height: key.height,
            format,
            usage,
            aspect,
            layers: 1,
            mip_levels: 1,
            samples,
            host_readable,
        },
    )
}

/// A colour target and how the host reads it: in place, or from the host-visible buffer it
/// is copied into.
pub struct ReadbackImage {
    /// Single-sample: read in place (host-readable) or copied to the readback buffer.
    pub image: Image,
    /// Drawn into and resolved into `image` when the frame is multisampled.
    pub(crate) multisampled: Option<Image>,
    /// The buffer `image` is copied into; `None` when `image` is host-readable.
    pub(crate) readback: Option<Buffer>,
    /// Bytes of one pixel of `image`.
    bytes_per_pixel: usize,
}

/// A frame's pixels as the host reads them: `height` rows of `row_bytes`, each `row_pitch`
/// bytes after the last.
pub struct HostPixels<'a> {
    pub bytes: &'a [u8],
    pub row_pitch: usize,
    pub row_bytes: usize,
    pub height: usize,
}

impl HostPixels<'_> {
    /// The rows packed tightly into `out` (emptied first), one copy, reusing its memory.
    pub fn pack_into(&self, out: &mut Vec<u8>) {
        out.clear();
        out.reserve(self.row_bytes * self.height);
        if self.row_pitch == self.row_bytes {
            out.extend_from_slice(&self.bytes[..self.row_bytes * self.height]);
            return;
        }
        for row in self.bytes.chunks(self.row_pitch).take(self.height) {
            out.extend_from_slice(&row[..self.row_bytes]);
        }
    }
}

impl ReadbackImage {
    /// A single-sample image the host reads (in place, when `key.read_in_place` and the
    /// device reads this format so; else through a readback buffer) and, with `samples` > 1,
    /// the multisampled image drawn into and resolved into it.
    fn create(
        context: &mut Context,
        name: &str,
        key: &TargetKey,
        format: vk::Format,
        bytes_per_pixel: u64,
    ) -> Result<Self> {
        let single = vk::SampleCountFlags::TYPE_1;
        let in_place =
            key.read_in_place && context.reads_targets_in_place(format, key.width, key.height);
        let usage = match in_place {
            true => vk::ImageUsageFlags::COLOR_ATTACHMENT,
            false => vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::TRANSFER_SRC,
        };
        let image = attachment(context, name, key, format, single, usage, in_place)?;
        let mut target = ReadbackImage {
            image,
            multisampled: None,
            readback: None,
            bytes_per_pixel: bytes_per_pixel as usize,
        };
        let made = (|| {
            if key.samples != single {
                target.multisampled = Some(attachment(
                    context,
                    &format!("{name}, multisampled"),
                    key,
                    format,
                    key.samples,
                    vk::ImageUsageFlags::COLOR_ATTACHMENT
                        | vk::ImageUsageFlags::TRANSIENT_ATTACHMENT,
                    false,
                )?);
            }
            if !in_place {
                target.readback = Some(Buffer::create(
                    context,
                    &BufferDesc {
                        name: &format!("{name} readback"),
                        size: u64::from(key.width) * u64::from(key.height) * bytes_per_pixel,
                        usage: vk::BufferUsageFlags::TRANSFER_DST,
                        location: MemoryLocation::GpuToCpu,
                    },
                )?);
            }
            Ok(())
        })();
        match made {
            Ok(()) => Ok(target),
            Err(e) => {
                // SAFETY: nothing was submitted that uses the target.
                unsafe { target.destroy(context) };
                Err(e)
            }
        }
    }

    /// Whether the host reads `image` itself, with no copy.
    pub(crate) fn in_place(&self) -> bool {
        self.readback.is_none()
    }

    /// The frame's pixels, once its fence was waited on.
    ///
    /// # Errors
    /// [`Error::Internal`] if the memory is not mapped or smaller than the frame.
    pub fn pixels(&self) -> Result<HostPixels<'_>> {
        let row_bytes = self.image.width as usize * self.bytes_per_pixel;
        let height = self.image.height as usize;
        let (bytes, row_pitch) = match &self.readback {
            Some(buffer) => (buffer.mapped(), row_bytes),
            None => match self.image.mapped() {
                Some(mapped) => (Some(mapped.bytes), mapped.row_pitch),
                None => (None, row_bytes),
            },
        };
        let bytes = bytes
            .ok_or_else(|| Error::Internal("a colour target's memory is not mapped".into()))?;
        let needed = row_pitch * height.saturating_sub(1) + row_bytes;
        if row_pitch < row_bytes || bytes.len() < needed {
            return Err(Error::Internal(format!(
                "a colour target's memory holds {} bytes, not {height} rows of {row_bytes} \
                 every {row_pitch}",
                bytes.len()
            )));
        }
        Ok(HostPixels {
            bytes,
            row_pitch,
            row_bytes,
            height,
        })
    }

    /// The image the draws write: the multisampled one when there is one.
    pub(crate) fn drawn(&self) -> &Image {
        self.multisampled.as_ref().unwrap_or(&self.image)
    }

    /// # Safety
    /// No pending submission may use the images or the buffer.
    unsafe fn destroy(self, context: &mut Context) {
        // SAFETY: the caller's promise, for each part.
        unsafe {
            self.image.destroy(context);
            if let Some(image) = self.multisampled {
                image.destroy(context);
            }
            if let Some(readback) = self.readback {
                readback.destroy(context);
            }
        }
    }
}

/// Colour and depth targets of one key, the float targets when measuring, and readbacks.
pub struct RenderTarget {
    pub key: TargetKey,
    pub color: ReadbackImage,
    /// `None` only while `create` runs.
    depth: Option<Image>,
    /// Shading normal and object position, RGBA32F, for measurement.
    pub aux: Vec<ReadbackImage>,
}

impl RenderTarget {
    /// # Errors
    /// A failed image or buffer creation.
    pub fn create(context: &mut Context, key: TargetKey, depth_format: vk::Format) -> Result<Self> {
        let bytes_per_pixel = match key.color_format {
            LINEAR_FORMAT => AUX_BYTES_PER_PIXEL,
            _ => BYTES_PER_PIXEL,
        };
        let color = ReadbackImage::create(
            context,
            "colour target",
            &key,
            key.color_format,
            bytes_per_pixel,
        )?;
        let mut target = RenderTarget {
            key,
            color,
            depth: None,
            aux: Vec::new(),
        };
        let made = (|| {
            target.depth = Some(create_depth_image(context, &key, depth_format)?);
            if key.aux {
                for name in ["normal target", "position target"] {
                    let aux = ReadbackImage::create(
                        context,
                        name,
                        &key,
                        AUX_FORMAT,
                        AUX_BYTES_PER_PIXEL,
                    )?;
                    target.aux.push(aux);
                }
            }
            Ok(())
        })();
        match made {
            Ok(()) => Ok(target),
            Err(e) => {
                // SAFETY: nothing was submitted that uses the target.
                unsafe { target.destroy(context) };
                Err(e)
            }
        }
    }

    /// Destroys every image and buffer.
    ///
    /// # Safety
    /// No pending submission may use the target (its frame's fence was waited on).
    pub unsafe fn destroy(self, context: &mut Context) {
        // SAFETY: the caller's promise, for each part.
        unsafe {
            self.color.destroy(context);
            if let Some(depth) = self.depth {
                depth.destroy(context);
            }
            for aux in self.aux {
                aux.destroy(context);
            }
        }
    }

    pub(crate) fn depth(&self) -> &Image {
        self.depth
            .as_ref()
            .expect("RenderTarget::create returns only complete targets")
    }

    pub(crate) fn color_images(&self) -> impl Iterator<Item = &ReadbackImage> {
        std::iter::once(&self.color).chain(&self.aux)
    }
}

/// A depth attachment of a frame's size and samples.
///
/// # Errors
/// A failed image creation.
pub fn create_depth_image(
    context: &mut Context,
    key: &TargetKey,
    format: vk::Format,
) -> Result<Image> {
    attachment(
        context,
        "depth target",
        key,
        format,
        key.samples,
        vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT,
        false,
    )
}
