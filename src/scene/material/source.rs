//! Texture sources: where a texture's bytes come from (a file, memory, pixels), and their
//! decoding within the caps, the header checked before any pixel is decoded.

use std::{borrow::Cow, io::Cursor, path::PathBuf};

use image::RgbaImage;

use super::{Rgba16Image, Texels};
use crate::{
    error::{Error, Result},
    scene::files::{read_capped, shown, InputKind, InputLimits},
};

/// Where a texture's encoded bytes (PNG, JPEG) come from.
#[derive(Clone, Debug, PartialEq)]
pub enum TextureSource {
    File(PathBuf),
    /// Bytes in memory, with a name for messages.
    Memory {
        name: String,
        bytes: Cow<'static, [u8]>,
    },
    /// Already decoded pixels (top row first).
    Pixels {
        name: String,
        image: RgbaImage,
    },
    /// Already decoded 16-bit pixels (top row first), for normal maps finer than 8 bits.
    Pixels16 {
        name: String,
        image: Rgba16Image,
    },
}

impl TextureSource {
    /// A name for messages: the path, or the given name.
    pub fn name(&self) -> PathBuf {
        match self {
            TextureSource::File(path) => path.clone(),
            TextureSource::Memory { name, .. }
            | TextureSource::Pixels { name, .. }
            | TextureSource::Pixels16 { name, .. } => PathBuf::from(name),
        }
    }

    /// Decodes the texture to RGBA8 (see [`TextureSource::decode_texels`]).
    ///
    /// # Errors
    /// As [`TextureSource::decode_texels`].
    pub fn decode(&self, max_side: u32, limits: &InputLimits) -> Result<RgbaImage> {
        Ok(match self.decode_texels(max_side, limits)? {
            Texels::Rgba8(image) => image,
            Texels::Rgba16(image) => image::DynamicImage::ImageRgba16(image).to_rgba8(),
        })
    }

    /// Decodes the texture keeping 16 bits a channel where the file (or source) has them.
    /// Before any pixel is decoded, the header's size is checked against `max_side` and the
    /// decoded bytes with their mip chain against `limits.texture_bytes`; a file is read
    /// only if it is a regular file within that cap. A JPEG without its end-of-image marker
    /// (truncated) is refused, as a truncated PNG is.
    ///
    /// # Errors
    /// [`Error::Texture`] naming the file: unreadable, undecodable, truncated or too large.
    pub fn decode_texels(&self, max_side: u32, limits: &InputLimits) -> Result<Texels> {
        let fail = |message: String| Error::Texture {
            path: shown(&self.name()),
            message,
        };
        let texels = match self {
            TextureSource::Pixels { image, .. } => Texels::Rgba8(image.clone()),
            TextureSource::Pixels16 { image, .. } => Texels::Rgba16(image.clone()),
            TextureSource::File(path) => {
                let bytes = read_capped(path, InputKind::Texture, limits).map_err(|e| match e {
                    Error::Io { cause, .. } => fail(cause.to_string()),
                    other => other,
                })?;
                decode_bytes(&bytes, max_side, limits).map_err(fail)?
            }
            TextureSource::Memory { bytes, .. } => {
                decode_bytes(bytes, max_side, limits).map_err(fail)?
            }
        };
        let (width, height) = texels.dimensions();
        if width == 0 || height == 0 || width > max_side || height > max_side {
            return Err(fail(format!(
                "{width}x{height} texture; the device takes at most {max_side}x{max_side}"
            )));
        }
        Ok(texels)
    }
}

/// Bytes the decoded texels of a `width`×`height` image take with their mip chain (a chain
/// adds a third).
fn decoded_bytes(width: u32, height: u32, bytes_per_texel: u64) -> u64 {
    (u64::from(width) * u64::from(height) * bytes_per_texel).saturating_mul(4) / 3
}

fn decode_bytes(
    bytes: &[u8],
    max_side: u32,
    limits: &InputLimits,
) -> std::result::Result<Texels, String> {
    use image::ImageDecoder as _;
    let reader = image::ImageReader::new(Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| e.to_string())?;
    let format = reader.format();
    if !matches!(
        format,
        Some(image::ImageFormat::Png) | Some(image::ImageFormat::Jpeg)
    ) {
        return Err("not a PNG or JPEG image".into());
    }
    if format == Some(image::ImageFormat::Jpeg) {
        // zune-jpeg fills a truncated scan with grey and succeeds: look for the end marker.
        let tail = &bytes[bytes.len().saturating_sub(4096)..];
        if !tail.windows(2).any(|w| w == [0xff, 0xd9]) {
            return Err("truncated JPEG (no end-of-image marker)".into());
        }
    }
    // Only the header is read here, so an oversized image is refused before it is decoded.
    let mut decoder = reader.into_decoder().map_err(|e| e.to_string())?;
    let (width, height) = decoder.dimensions();
    if width > max_side || height > max_side {
        return Err(format!(
            "{width}x{height} texture; the device takes at most {max_side}x{max_side}"
        ));
    }
    let color = decoder.color_type();
    let sixteen_bit = color.bytes_per_pixel() / color.channel_count() > 1;
    let needed = decoded_bytes(width, height, if sixteen_bit { 8 } else { 4 });
    if needed > limits.texture_bytes {
        return Err(format!(
            "{width}x{height} texture needs {} MiB decoded with its mips, over the limit of {} MiB (--max-texture-mib raises it)",
            needed.div_ceil(1 << 20),
            limits.texture_bytes >> 20
        ));
    }
    let mut image_limits = image::Limits::default();
    image_limits.max_image_width = Some(max_side);
    image_limits.max_image_height = Some(max_side);
    // Room for the decoded pixels at their own depth plus the decoder's buffers.
    image_limits.max_alloc = Some(u64::from(width) * u64::from(height) * 8 + (64 << 20));
    decoder
        .set_limits(image_limits)
        .map_err(|e| e.to_string())?;
    let decoded = image::DynamicImage::from_decoder(decoder).map_err(|e| e.to_string())?;
    Ok(if sixteen_bit {
        Texels::Rgba16(decoded.to_rgba16())
    } else {
        Texels::Rgba8(decoded.to_rgba8())
    })
}
