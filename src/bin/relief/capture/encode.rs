//! Output formats and encoding: the `--format` and `--png-compression` choices, a rendered
//! frame's pixels, and their PNG, EXR, raw RGBA and YUV4MPEG2 encodings.

use anyhow::bail;
use image::{Rgba32FImage, RgbaImage};

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum Format {
    Png,
    Png16,
    Exr,
    Rgba,
    Y4m,
}

impl Format {
    /// Whether the frame is rendered into the float target.
    pub(super) fn linear(self) -> bool {
        matches!(self, Format::Png16 | Format::Exr)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum PngCompression {
    None,
    Fastest,
    Fast,
    Balanced,
}

impl PngCompression {
    fn png(self) -> png::Compression {
        match self {
            PngCompression::None => png::Compression::NoCompression,
            PngCompression::Fastest => png::Compression::Fastest,
            PngCompression::Fast => png::Compression::Fast,
            PngCompression::Balanced => png::Compression::Balanced,
        }
    }
}

/// A rendered frame on its way to the encoders.
pub(super) enum Pixels {
    Srgb8(RgbaImage),
    Linear(Rgba32FImage),
}

/// Encodes one frame: PNG with the png crate's fast (fdeflate) compression and adaptive
/// filtering, EXR with image's encoder, raw bytes as they are.
pub(super) fn encode(
    pixels: &Pixels,
    format: Format,
    compression: PngCompression,
) -> anyhow::Result<Vec<u8>> {
    let png = |width: u32, height: u32, depth: png::BitDepth, data: &[u8]| {
        let mut bytes = Vec::new();
        let mut encoder = png::Encoder::new(&mut bytes, width, height);
        encoder.set_color(png::ColorType::Rgba);
        encoder.set_depth(depth);
        encoder.set_compression(compression.png());
        encoder.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
        let mut writer = encoder.write_header()?;
        writer.write_image_data(data)?;
        writer.finish()?;
        anyhow::Ok(bytes)
    };
    match (pixels, format) {
        (Pixels::Srgb8(image), Format::Png) => png(
            image.width(),
            image.height(),
            png::BitDepth::Eight,
            image.as_raw(),
        ),
        (Pixels::Srgb8(image), Format::Rgba) => Ok(image.as_raw().clone()),
        (Pixels::Srgb8(image), Format::Y4m) => Ok(y4m_frame(image)),
        (Pixels::Linear(image), Format::Png16) => {
            let mut data = Vec::with_capacity(image.as_raw().len() * 2);
            for (i, &value) in image.as_raw().iter().enumerate() {
                // Colour sRGB-encoded as an 8-bit PNG is, alpha linear; PNG is big-endian.
                let encoded = if i % 4 == 3 {
                    value
                } else {
                    relief::scene::srgb_encode(value)
                };
                let word = (encoded.clamp(0.0, 1.0) * 65535.0).round() as u16;
                data.extend_from_slice(&word.to_be_bytes());
            }
            png(image.width(), image.height(), png::BitDepth::Sixteen, &data)
        }
        (Pixels::Linear(image), Format::Exr) => {
            let mut bytes = std::io::Cursor::new(Vec::new());
            image::DynamicImage::ImageRgba32F(image.clone())
                .write_to(&mut bytes, image::ImageFormat::OpenExr)?;
            Ok(bytes.into_inner())
        }
        _ => bail!("internal: {format:?} from the wrong target"),
    }
}

/// One YUV4MPEG2 frame, 4:4:4, BT.709 limited range (what the header says).
pub(super) fn y4m_frame(image: &RgbaImage) -> Vec<u8> {
    let pixels = (image.width() * image.height()) as usize;
    let mut bytes = Vec::with_capacity(6 + pixels * 3);
    bytes.extend_from_slice(b"FRAME\n");
    let (mut y, mut cb, mut cr) = (
        Vec::with_capacity(pixels),
        Vec::with_capacity(pixels),
        Vec::with_capacity(pixels),
    );
    for p in image.pixels() {
        let [r, g, b] = [p[0], p[1], p[2]].map(|c| f32::from(c) / 255.0);
        let luma = 0.2126 * r + 0.7152 * g + 0.0722 * b;
        let to_byte = |v: f32| v.round().clamp(0.0, 255.0) as u8;
        y.push(to_byte(16.0 + 219.0 * luma));
        cb.push(to_byte(128.0 + 224.0 * (b - luma) / 1.8556));
        cr.push(to_byte(128.0 + 224.0 * (r - luma) / 1.5748));
    }
    bytes.extend_from_slice(&y);
    bytes.extend_from_slice(&cb);
    bytes.extend_from_slice(&cr);
    bytes
}

/// A frame rate as the y4m header's ratio: the NTSC rates (29.97 is 30000:1001) exactly,
/// others to a thousandth.
pub(super) fn y4m_rate(fps: f64) -> (u64, u64) {
    let ntsc = (fps * 1.001).round();
    // A whole rate is 1e-3 × itself away from its NTSC neighbour: never within 5e-4 of it.
    if ntsc >= 1.0 && (ntsc / 1.001 - fps).abs() < 5e-4 {
        return (ntsc as u64 * 1000, 1001);
    }
    // fps is in (0, 10000] (checked with the flags).
    let scaled = ((fps * 1000.0).round() as u64).max(1);
    let divisor = gcd(scaled, 1000);
    (scaled / divisor, 1000 / divisor)
}

pub(super) fn gcd(a: u64, b: u64) -> u64 {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}
