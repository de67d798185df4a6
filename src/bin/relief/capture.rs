//! `relief capture`: image sequences along a camera path, pipelined. The main thread keeps
//! `--in-flight` frames on the GPU; `--jobs` threads encode; one writer thread puts the frames
//! out in order, each file through a temporary and a rename. Credits bound the frames between
//! rendering and writing, so memory stays a few frames whatever the disk does.

use std::{
    collections::BTreeMap,
    io::{IsTerminal as _, Write as _},
    path::{Path, PathBuf},
    sync::{mpsc, Arc, Mutex},
    time::{Duration, Instant},
};

use anyhow::{bail, Context as _};
use glam::Vec3;
use image::{Rgba32FImage, RgbaImage};
use relief::{FrameDesc, LightKind, Pending, Renderer, RendererDesc};

use crate::{
    camera_path::{self, Interpolation, Keyframe, Orbit, Shot},
    scene_args::{
        fit_depth_range, load_scene, parse_size, save_pipeline_cache, Loaded, SceneArgs, Size,
    },
};

#[derive(clap::Args)]
pub(crate) struct CaptureArgs {
    #[command(flatten)]
    pub(crate) scene: SceneArgs,
    /// Frame size.
    #[arg(long, value_parser = parse_size, value_name = "WxH", default_value = "512x512", allow_hyphen_values = true)]
    pub(crate) size: Size,
    /// Where frames go: a pattern with one %d or %0Nd for the frame number (frames/%04d.png),
    /// or - for raw frames on stdout (--format rgba or y4m). Missing directories are made.
    #[arg(long, short, value_name = "PATTERN")]
    pub(crate) out: String,
    /// png: 8-bit sRGB; png16: 16-bit sRGB from a float target; exr: 32-bit float linear
    /// colour; rgba: raw RGBA8 frames; y4m: YUV4MPEG2 4:4:4 (BT.709, limited range).
    /// Default: from the pattern's extension (.png, .exr), rgba for -.
    #[arg(long, value_enum)]
    pub(crate) format: Option<Format>,
    /// N frames on a circle around the model, starting from the default view.
    #[arg(long, value_name = "N", conflicts_with = "path")]
    pub(crate) orbit: Option<usize>,
    /// Orbit: degrees above the horizontal plane. Default: the default view's.
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub(crate) elevation: Option<f64>,
    /// Orbit: distance from the model's centre. Default: the default view's.
    #[arg(long, value_name = "DISTANCE")]
    pub(crate) radius: Option<f64>,
    /// Orbit: times round.
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    pub(crate) turns: f64,
    /// Keyframes (CSV: time,eye_x,eye_y,eye_z,target_x,target_y,target_z[,light_x,light_y,
    /// light_z]; or a JSON array of {time, eye, target, light}), sampled at --fps.
    #[arg(long, value_name = "FILE")]
    pub(crate) path: Option<PathBuf>,
    /// Frames per second along --path (and in the y4m header).
    #[arg(long, default_value_t = 30.0)]
    pub(crate) fps: f64,
    /// Path: the first frame's time, in the keyframes' seconds. Default: the first keyframe.
    #[arg(long, value_name = "SECONDS", allow_hyphen_values = true)]
    pub(crate) start: Option<f64>,
    /// Path: the last frame's time at most. Default: the last keyframe.
    #[arg(long, value_name = "SECONDS", allow_hyphen_values = true)]
    pub(crate) end: Option<f64>,
    /// Path: how eye positions are interpolated (view and light directions are slerped).
    #[arg(long, value_enum, default_value = "catmull-rom")]
    pub(crate) interpolation: Interpolation,
    /// Frames in flight on the GPU.
    #[arg(long, value_name = "N", default_value_t = 2)]
    pub(crate) in_flight: usize,
    /// Encoder threads. Default: the cores left over from the driver (all but one, at least 1).
    #[arg(long, value_name = "N")]
    pub(crate) jobs: Option<usize>,
    /// Render frames I, I+N, I+2N, ... of the sequence (I from 0), e.g. --shard $INDEX/$COUNT.
    #[arg(long, value_name = "I/N", value_parser = parse_shard)]
    pub(crate) shard: Option<Shard>,
    /// Skip frames whose files exist and are complete (a PNG's IEND trailer, an EXR that
    /// decodes).
    #[arg(long)]
    pub(crate) resume: bool,
    /// No progress and no summary; errors only.
    #[arg(long, short)]
    pub(crate) quiet: bool,
    /// PNG compression: fast (fdeflate, adaptive filter: the default), fastest (fdeflate, Up
    /// filter: about a third less encoding time, files about a quarter larger), none (stored:
    /// almost no encoding time, files about five times larger), balanced (zlib: about 10%
    /// smaller than fast, encoding several times slower).
    #[arg(long, value_enum, default_value = "fast")]
    pub(crate) png_compression: PngCompression,
    /// Do not sync each frame to the disk before renaming it into place: faster, but a file
    /// system that reports errors only at write-back (NFS, quotas) or a power cut can then
    /// leave a short frame (which --resume finds).
    #[arg(long)]
    pub(crate) no_sync: bool,
    /// Also write a JSON sidecar beside the frames (capture.json, or
    /// capture-shard-I-of-N.json): per frame its number, time, camera, light, file and timings.
    #[arg(long)]
    pub(crate) sidecar: bool,
}

/// The most frames one run plans (over nine hours at 30 fps): the plan is kept in memory.
const MOST_FRAMES: usize = 1_000_000;
/// The most encoder threads: each can hold a frame and its encoding.
const MOST_JOBS: usize = 64;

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
    fn linear(self) -> bool {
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

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Shard {
    pub(crate) index: usize,
    pub(crate) count: usize,
}

pub(crate) fn parse_shard(text: &str) -> Result<Shard, String> {
    let (index, count) = text
        .split_once('/')
        .ok_or_else(|| format!("{text:?} is not I/N, e.g. 0/4"))?;
    let number = |s: &str| {
        s.trim()
            .parse::<usize>()
            .map_err(|e| format!("{s:?} in {text:?}: {e}"))
    };
    let (index, count) = (number(index)?, number(count)?);
    if count == 0 {
        return Err(format!("{text:?}: the shard count must be at least 1"));
    }
    if index >= count {
        return Err(format!(
            "{text:?}: the shard index counts from 0 and must be below the count {count}"
        ));
    }
    Ok(Shard { index, count })
}

/// Where frame k goes.
#[derive(Clone, Debug, PartialEq, Eq)]
enum Output {
    Stdout,
    /// `prefix`, the number padded to `width` digits, `suffix`; a pattern with no `%d` is a
    /// single file (`width` None).
    Files {
        prefix: String,
        width: Option<usize>,
        suffix: String,
    },
}

impl Output {
    fn parse(pattern: &str) -> anyhow::Result<Output> {
        if pattern == "-" {
            return Ok(Output::Stdout);
        }
        if pattern.is_empty() {
            bail!("--out is empty: give a pattern such as frames/%04d.png, or -");
        }
        let mut found = None;
        let bytes = pattern.as_bytes();
        let mut i = 0;
        while i < bytes.len() {
            if bytes[i] == b'%' {
                let digits = bytes[i + 1..]
                    .iter()
                    .take_while(|b| b.is_ascii_digit())
                    .count();
                let end = i + 1 + digits;
                if bytes.get(end) != Some(&b'd') {
                    bail!("--out {pattern:?}: only %d or %0Nd may follow a %");
                }
                if found.is_some() {
                    bail!("--out {pattern:?}: more than one %d; give the frame number once");
                }
                let digits = &pattern[i + 1..end];
                let width = match digits {
                    "" => 0,
                    _ => digits.parse::<usize>().unwrap_or(usize::MAX),
                };
                if width > 20 {
                    bail!("--out {pattern:?}: %0{width}d pads to more digits than a number has");
                }
                found = Some((i, end + 1, width));
                i = end + 1;
            } else {
                i += 1;
            }
        }
        Ok(match found {
            Some((start, end, width)) => Output::Files {
                prefix: pattern[..start].to_owned(),
                width: Some(width),
                suffix: pattern[end..].to_owned(),
            },
            None => Output::Files {
                prefix: pattern.to_owned(),
                width: None,
                suffix: String::new(),
            },
        })
    }

    fn file(&self, index: usize) -> Option<PathBuf> {
        match self {
            Output::Stdout => None,
            Output::Files {
                prefix,
                width: Some(width),
                suffix,
            } => Some(PathBuf::from(format!("{prefix}{index:0width$}{suffix}"))),
            Output::Files { prefix, .. } => Some(PathBuf::from(prefix)),
        }
    }
}

/// The format: the flag, else the pattern's extension, else rgba on stdout; checked against
/// the output.
fn choose_format(flag: Option<Format>, output: &Output, pattern: &str) -> anyhow::Result<Format> {
    if *output == Output::Stdout {
        return match flag.unwrap_or(Format::Rgba) {
            format @ (Format::Rgba | Format::Y4m) => Ok(format),
            other => bail!("--out - writes raw frames: --format rgba or y4m, not {other:?}"),
        };
    }
    let extension = Path::new(pattern)
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase());
    let from_name = match extension.as_deref() {
        Some("png") => Some(Format::Png),
        Some("exr") => Some(Format::Exr),
        _ => None,
    };
    match (flag, from_name) {
        (Some(Format::Rgba | Format::Y4m), _) => {
            bail!("--format rgba and y4m go to stdout: give --out -")
        }
        (Some(format @ (Format::Png | Format::Png16)), Some(Format::Png))
        | (Some(format @ Format::Exr), Some(Format::Exr))
        | (None, Some(format)) => Ok(format),
        (Some(format), _) => bail!(
            "--out {pattern:?}: the name must end in .{} for --format {format:?}",
            if format == Format::Exr { "exr" } else { "png" }
        ),
        (None, None) => bail!("--out {pattern:?}: end it in .png or .exr, or give --format"),
    }
}

/// One frame of the sequence: its number and camera.
#[derive(Clone, Copy, Debug)]
struct PlannedFrame {
    index: usize,
    shot: Shot,
}

/// The camera path the flags give, checked before the device starts.
enum CameraPath {
    Keyframes {
        keys: Vec<Keyframe>,
        start: f64,
        count: usize,
    },
    Orbit {
        frames: usize,
    },
}

impl CameraPath {
    fn from_args(args: &CaptureArgs) -> anyhow::Result<CameraPath> {
        if !(args.fps.is_finite() && args.fps > 0.0 && args.fps <= 10_000.0) {
            bail!(
                "--fps {}: must be a positive number, at most 10000",
                args.fps
            );
        }
        if let Some(elevation) = args.elevation {
            if !(elevation.is_finite() && elevation.abs() < 90.0) {
                bail!("--elevation {elevation}: must be strictly between -90 and 90 degrees");
            }
        }
        if let Some(radius) = args.radius {
            if !(radius.is_finite() && radius > 0.0) {
                bail!("--radius {radius}: must be a positive distance");
            }
        }
        if !args.turns.is_finite() {
            bail!("--turns {}: must be a finite number", args.turns);
        }
        if let Some(path) = &args.path {
            let keys: Vec<Keyframe> = camera_path::read_keyframes(path)?;
            let (first, last) = (keys[0].time, keys[keys.len() - 1].time);
            let start = args.start.unwrap_or(first);
            let end = args.end.unwrap_or(last);
            if !(start.is_finite() && end.is_finite()) {
                bail!("--start and --end must be finite numbers of seconds");
            }
            if end < start {
                bail!("--end {end} is before --start {start}");
            }
            if start < first || end > last {
                bail!(
                    "--start {start} to --end {end} leaves the path's keyframes ({first} to \
                     {last} s)"
                );
            }
            let Some(count) = camera_path::frame_count(start, end, args.fps, MOST_FRAMES) else {
                bail!(
                    "{start} to {end} s at {} fps is more than {MOST_FRAMES} frames, the most \
                     one run captures (split it with --start and --end)",
                    args.fps
                );
            };
            return Ok(CameraPath::Keyframes { keys, start, count });
        }
        let Some(frames) = args.orbit else {
            bail!("give a camera path: --orbit N (frames around the model) or --path FILE");
        };
        if frames == 0 {
            bail!("--orbit 0: an orbit has at least 1 frame");
        }
        if frames > MOST_FRAMES {
            bail!("--orbit {frames}: at most {MOST_FRAMES} frames in one run");
        }
        if args.start.is_some() || args.end.is_some() {
            bail!("--start and --end sample a --path; an orbit has --orbit N frames");
        }
        Ok(CameraPath::Orbit { frames })
    }

    fn frame_count(&self) -> usize {
        match self {
            CameraPath::Keyframes { count, .. } => *count,
            CameraPath::Orbit { frames } => *frames,
        }
    }

    /// Every frame's camera (every shard's); an orbit starts from the base frame's view.
    fn shots(&self, args: &CaptureArgs, base: &FrameDesc) -> Vec<Shot> {
        match self {
            CameraPath::Keyframes { keys, start, count } => (0..*count)
                .map(|k| camera_path::sample(keys, start + k as f64 / args.fps, args.interpolation))
                .collect(),
            CameraPath::Orbit { frames } => {
                let offset = (base.camera.eye - base.camera.target).as_dvec3();
                let up = base.camera.up.as_dvec3().normalize_or_zero();
                let default_elevation = offset
                    .normalize_or_zero()
                    .dot(up)
                    .clamp(-1.0, 1.0)
                    .asin()
                    .to_degrees();
                let orbit = Orbit {
                    frames: *frames,
                    target: base.camera.target,
                    up: base.camera.up,
                    start_eye: base.camera.eye,
                    elevation_degrees: args.elevation.unwrap_or(default_elevation),
                    radius: args.radius.unwrap_or(offset.length()),
                    turns: args.turns,
                };
                (0..*frames)
                    .map(|k| Shot {
                        // An orbit's clock is the frame rate's, as the y4m header says.
                        time: k as f64 / args.fps,
                        ..orbit.shot(k)
                    })
                    .collect()
            }
        }
    }
}

/// The frame description of one planned frame, checked (camera, light kind).
fn frame_for(
    base: &FrameDesc,
    planned: &PlannedFrame,
    bounds: (Vec3, Vec3),
) -> anyhow::Result<FrameDesc> {
    let shot = &planned.shot;
    let mut frame = base.clone();
    frame.camera.eye = shot.eye;
    frame.camera.target = shot.target;
    fit_depth_range(&mut frame.camera, bounds);
    let at = || format!("frame {} (time {} s)", planned.index, shot.time);
    if let Some(direction) = shot.light {
        match frame.lights.first_mut().map(|l| &mut l.kind) {
            Some(LightKind::Directional { direction: d }) => *d = direction,
            _ => bail!(
                "{}: the path sets a light direction: the first light must be directional",
                at()
            ),
        }
    }
    frame
        .camera
        .validate()
        .map_err(|e| anyhow::anyhow!("{}: {e}", at()))?;
    Ok(frame)
}

/// Whether a file from an earlier run is whole and what this run would write: a PNG's
/// signature, its header's size, bit depth and RGBA colour type, and its IEND trailer; an
/// EXR of the size that decodes.
fn complete(path: &Path, format: Format, size: Size) -> bool {
    const IEND: [u8; 12] = [0, 0, 0, 0, b'I', b'E', b'N', b'D', 0xAE, 0x42, 0x60, 0x82];
    const SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1A, b'\n'];
    match format {
        Format::Png | Format::Png16 => {
            use std::io::{Read as _, Seek as _, SeekFrom};
            let Ok(mut file) = std::fs::File::open(path) else {
                return false;
            };
            // Signature, IHDR length and type, width, height, bit depth, colour type.
            let (mut head, mut tail) = ([0u8; 26], [0u8; 12]);
            if file.read_exact(&mut head).is_err()
                || file.seek(SeekFrom::End(-12)).is_err()
                || file.read_exact(&mut tail).is_err()
            {
                return false;
            }
            let word = |at: usize| {
                u32::from_be_bytes([head[at], head[at + 1], head[at + 2], head[at + 3]])
            };
            let depth = if format == Format::Png16 { 16 } else { 8 };
            head[..8] == SIGNATURE
                && &head[12..16] == b"IHDR"
                && (word(16), word(20)) == (size.width, size.height)
                && head[24] == depth
                && head[25] == 6
                && tail == IEND
        }
        // EXR has no trailer: a file that decodes whole is complete.
        Format::Exr => image::open(path)
            .is_ok_and(|image| (image.width(), image.height()) == (size.width, size.height)),
        Format::Rgba | Format::Y4m => false,
    }
}

/// Removes the temporaries an interrupted run left beside the frames this run will write
/// (`.NAME.*.tmp`, see `write_frame`).
fn sweep_temporaries(output: &Output, planned: &[PlannedFrame]) {
    let mut by_dir: BTreeMap<PathBuf, std::collections::HashSet<String>> = BTreeMap::new();
    for frame in planned {
        let Some(path) = output.file(frame.index) else {
            continue;
        };
        let dir = path
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .map_or_else(|| PathBuf::from("."), Path::to_owned);
        if let Some(name) = path.file_name() {
            by_dir
                .entry(dir)
                .or_default()
                .insert(name.to_string_lossy().into_owned());
        }
    }
    for (dir, names) in by_dir {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            let stale = name
                .strip_prefix('.')
                .and_then(|rest| rest.strip_suffix(".tmp"))
                .and_then(|rest| rest.rsplit_once('.').map(|(frame, _)| frame))
                .and_then(|rest| rest.rsplit_once('.').map(|(frame, _)| frame))
                .is_some_and(|frame| names.contains(frame));
            if stale {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
}

/// Makes the directories of the output and checks they take a file, before any frame.
fn check_writable(output: &Output) -> anyhow::Result<()> {
    let Some(first) = output.file(0) else {
        return Ok(());
    };
    let dir = match first.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir.to_owned(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let probe = dir.join(format!(".relief-capture-probe.{}", std::process::id()));
    std::fs::write(&probe, b"").with_context(|| format!("{}: cannot write here", dir.display()))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// A rendered frame on its way to the encoders.
enum Pixels {
    Srgb8(RgbaImage),
    Linear(Rgba32FImage),
}

struct Rendered {
    /// Position in this run's order (frames are written in it).
    order: usize,
    frame: PlannedFrame,
    pixels: Pixels,
    render: Duration,
    readback: Duration,
}

struct Encoded {
    order: usize,
    frame: PlannedFrame,
    bytes: Vec<u8>,
    render: Duration,
    readback: Duration,
    encode: Duration,
}

/// Encodes one frame: PNG with the png crate's fast (fdeflate) compression and adaptive
/// filtering, EXR with image's encoder, raw bytes as they are.
fn encode(pixels: &Pixels, format: Format, compression: PngCompression) -> anyhow::Result<Vec<u8>> {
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
fn y4m_frame(image: &RgbaImage) -> Vec<u8> {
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
fn y4m_rate(fps: f64) -> (u64, u64) {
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

fn gcd(a: u64, b: u64) -> u64 {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

/// Writes `bytes` to `path` through a temporary file in the same directory (made if
/// missing), synced, and a rename: an interrupted or failed run never leaves a partial
/// frame, and an error that a file system reports only when the data reaches it (a full
/// NFS share, a quota) fails the run instead of leaving a short file renamed into place.
/// `sync: false` skips the sync, for speed on local disks.
fn write_frame(path: &Path, bytes: &[u8], sync: bool) -> anyhow::Result<()> {
    let dir = match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .with_context(|| format!("{}: not a file name", path.display()))?;
    let temporary = crate::scene_args::temporary_beside(dir, name);
    let written = std::fs::create_dir_all(dir)
        .and_then(|()| {
            std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&temporary)
        })
        .and_then(|mut file| {
            file.write_all(bytes)?;
            if sync {
                file.sync_data()?;
            }
            Ok(())
        })
        .and_then(|()| std::fs::rename(&temporary, path));
    if let Err(e) = written {
        let _ = std::fs::remove_file(&temporary);
        return Err(anyhow::Error::from(e).context(format!("writing {}", path.display())));
    }
    Ok(())
}

/// Per-stage time, summed over frames (encode and write over their threads).
#[derive(Debug, Default)]
struct Timers {
    render: Duration,
    readback: Duration,
    encode: Duration,
    write: Duration,
}

/// What the writer reports per frame, for the sidecar.
#[derive(Debug, serde::Serialize)]
struct SidecarFrame {
    frame: usize,
    time: f64,
    eye: [f32; 3],
    target: [f32; 3],
    light: Option<[f32; 3]>,
    file: Option<String>,
    render_ms: f64,
    readback_ms: f64,
    encode_ms: f64,
}

/// Shows progress: a bar on a terminal, a line every second otherwise, nothing when quiet.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    quiet: bool,
    total: usize,
    started: Instant,
    last_line: Instant,
}

impl Progress {
    fn new(total: usize, quiet: bool) -> Self {
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let bar = indicatif::ProgressBar::new(total as u64);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:30}] {pos}/{len} frames, {per_sec}, ETA {eta}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            bar
        });
        Progress {
            bar,
            quiet,
            total,
            started: Instant::now(),
            last_line: Instant::now(),
        }
    }

    fn written(&mut self, done: usize) {
        if let Some(bar) = &self.bar {
            bar.set_position(done as u64);
        } else if !self.quiet
            && (self.last_line.elapsed() >= Duration::from_secs(1) || done == self.total)
        {
            let seconds = self.started.elapsed().as_secs_f64();
            eprintln!(
                "relief: {done}/{} frames, {:.1} fps",
                self.total,
                done as f64 / seconds.max(1e-9)
            );
            self.last_line = Instant::now();
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

pub(crate) fn run(args: &CaptureArgs) -> anyhow::Result<()> {
    // Everything that can be known before the device starts is checked first.
    let output = Output::parse(&args.out)?;
    let format = choose_format(args.format, &output, &args.out)?;
    if !(1..=8).contains(&args.in_flight) {
        bail!("--in-flight {}: 1 to 8 frames", args.in_flight);
    }
    let jobs = match args.jobs {
        Some(jobs) if !(1..=MOST_JOBS).contains(&jobs) => {
            bail!("--jobs {jobs}: 1 to {MOST_JOBS} encoder threads")
        }
        Some(jobs) => jobs,
        None => {
            std::thread::available_parallelism().map_or(1, |n| n.get().saturating_sub(1).max(1))
        }
    };
    if output == Output::Stdout && args.resume {
        bail!("--resume needs frames in files; stdout cannot be resumed");
    }
    if output == Output::Stdout && args.sidecar {
        bail!("--sidecar writes beside the frames; with --out - there are no frames on disk");
    }
    let camera_path = CameraPath::from_args(args)?;
    if matches!(output, Output::Files { width: None, .. }) && camera_path.frame_count() > 1 {
        bail!(
            "--out {:?} has no %d for the frame number, and the capture has {} frames",
            args.out,
            camera_path.frame_count()
        );
    }
    check_writable(&output)?;
    let Loaded {
        mut renderer,
        frame: base,
        bounds,
    } = load_scene(
        &args.scene,
        args.size.width,
        args.size.height,
        RendererDesc {
            frames_in_flight: args.in_flight,
            ..RendererDesc::default()
        },
    )?;
    let shots = camera_path.shots(args, &base);
    let shard = args.shard.unwrap_or(Shard { index: 0, count: 1 });
    let mut skipped = 0;
    let planned: Vec<PlannedFrame> = shots
        .iter()
        .enumerate()
        .filter(|(index, _)| index % shard.count == shard.index)
        .map(|(index, shot)| PlannedFrame { index, shot: *shot })
        .filter(|frame| {
            let done = args.resume
                && output
                    .file(frame.index)
                    .is_some_and(|path| complete(&path, format, args.size));
            skipped += usize::from(done);
            !done
        })
        .collect();
    // Every frame's camera and light are checked before the first frame is rendered; the
    // descriptions are made again one by one as they render, not kept.
    for frame in &planned {
        frame_for(&base, frame, bounds)?;
    }
    if args.resume {
        sweep_temporaries(&output, &planned);
    }
    let log = renderer.validation_log();
    let started = Instant::now();
    let (timers, written, sidecar) = pipeline(
        &mut renderer,
        &planned,
        &|frame: &PlannedFrame| frame_for(&base, frame, bounds),
        &Pipeline {
            output: &output,
            format,
            compression: args.png_compression,
            jobs,
            size: args.size,
            fps: args.fps,
            quiet: args.quiet,
            sidecar: args.sidecar,
            sync: !args.no_sync,
        },
    )?;
    let seconds = started.elapsed().as_secs_f64();
    save_pipeline_cache(&mut renderer);
    drop(renderer);
    crate::scene_args::check_validation(&log)?;
    if args.sidecar {
        write_sidecar(&output, args.shard, sidecar, !args.no_sync)?;
    }
    if !args.quiet {
        let s = |d: Duration| d.as_secs_f64();
        eprintln!(
            "relief: captured {written} frames{} in {seconds:.2} s ({:.1} fps); render {:.2} s, \
             readback {:.2} s, encode {:.2} s on {jobs} thread(s), write {:.2} s",
            if skipped > 0 {
                format!(" ({skipped} complete already, skipped)")
            } else {
                String::new()
            },
            written as f64 / seconds.max(1e-9),
            s(timers.render),
            s(timers.readback),
            s(timers.encode),
            s(timers.write),
        );
    }
    Ok(())
}

/// Writes the sidecar; a resumed run keeps the entries of the frames it skipped.
fn write_sidecar(
    output: &Output,
    shard: Option<Shard>,
    frames: Vec<SidecarFrame>,
    sync: bool,
) -> anyhow::Result<()> {
    let first = output.file(0).context("a sidecar needs frames in files")?;
    let dir = first
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = match shard {
        Some(Shard { index, count }) if count > 1 => {
            format!("capture-shard-{index}-of-{count}.json")
        }
        _ => "capture.json".to_owned(),
    };
    let path = dir.join(name);
    let mut entries: BTreeMap<usize, serde_json::Value> = BTreeMap::new();
    // An earlier run's entries (a file that does not parse is replaced).
    if let Ok(text) = std::fs::read(&path) {
        if let Ok(serde_json::Value::Array(old)) = serde_json::from_slice(&text) {
            for entry in old {
                if let Some(frame) = entry.get("frame").and_then(serde_json::Value::as_u64) {
                    entries.insert(frame as usize, entry);
                }
            }
        }
    }
    for frame in frames {
        entries.insert(frame.frame, serde_json::to_value(&frame)?);
    }
    let all: Vec<serde_json::Value> = entries.into_values().collect();
    let json = serde_json::to_vec_pretty(&all)?;
    write_frame(&path, &json, sync)
}

/// What the stages share.
struct Pipeline<'a> {
    output: &'a Output,
    format: Format,
    compression: PngCompression,
    jobs: usize,
    size: Size,
    fps: f64,
    quiet: bool,
    sidecar: bool,
    /// Sync each frame's data before its rename (`--no-sync` turns it off).
    sync: bool,
}

/// Renders, encodes and writes the frames; returns the stage timers, the frames written
/// and the sidecar entries.
fn pipeline(
    renderer: &mut Renderer,
    planned: &[PlannedFrame],
    describe: &dyn Fn(&PlannedFrame) -> anyhow::Result<FrameDesc>,
    config: &Pipeline<'_>,
) -> anyhow::Result<(Timers, usize, Vec<SidecarFrame>)> {
    let (format, compression) = (config.format, config.compression);
    // Frames between the GPU and the disk at once: enough to keep every encoder busy.
    let credits_total = 2 * config.jobs + renderer.frames_in_flight(); // jobs ≤ 64, slots ≤ 8
    let (credit_tx, credit_rx) = mpsc::sync_channel::<()>(credits_total);
    for _ in 0..credits_total {
        credit_tx.send(()).context("internal: credits")?;
    }
    let (job_tx, job_rx) = mpsc::sync_channel::<Rendered>(config.jobs);
    let job_rx = Arc::new(Mutex::new(job_rx));
    let (encoded_tx, encoded_rx) = mpsc::channel::<anyhow::Result<Encoded>>();
    let mut progress = Progress::new(planned.len(), config.quiet);

    std::thread::scope(|scope| {
        for _ in 0..config.jobs {
            let job_rx = Arc::clone(&job_rx);
            let encoded_tx = encoded_tx.clone();
            let spawned = std::thread::Builder::new()
                .name("relief encoder".into())
                .spawn_scoped(scope, move || loop {
                    let job = match job_rx.lock() {
                        Ok(receiver) => receiver.recv(),
                        Err(_) => return,
                    };
                    let Ok(job) = job else { return };
                    let start = Instant::now();
                    let result = encode(&job.pixels, format, compression).map(|bytes| Encoded {
                        order: job.order,
                        frame: job.frame,
                        bytes,
                        render: job.render,
                        readback: job.readback,
                        encode: start.elapsed(),
                    });
                    let failed = result.is_err();
                    if encoded_tx.send(result).is_err() || failed {
                        return;
                    }
                });
            if let Err(e) = spawned {
                // The encoders already started stop when the job sender goes.
                drop(job_tx);
                return Err(anyhow::Error::from(e).context("starting an encoder thread"));
            }
        }
        // Only the encoders hold the job receiver: when they all stop, the renderer's next
        // send fails instead of blocking for ever.
        drop(job_rx);
        drop(encoded_tx);
        let writer = std::thread::Builder::new()
            .name("relief writer".into())
            .spawn_scoped(scope, move || {
                let mut stdout = std::io::stdout().lock();
                write_in_order(
                    encoded_rx,
                    credit_tx,
                    config,
                    &mut progress,
                    planned.len(),
                    &mut stdout,
                )
            });

        let writer = match writer {
            Ok(writer) => writer,
            Err(e) => {
                drop(job_tx);
                return Err(anyhow::Error::from(e).context("starting the writer thread"));
            }
        };
        let rendered = render_all(renderer, planned, describe, format, &job_tx, &credit_rx);
        drop(job_tx);
        let written = writer
            .join()
            .map_err(|_| anyhow::anyhow!("internal: the writer thread panicked"))?;
        // When the renderer stopped because the encoders or the writer did, their error is the
        // cause; otherwise the renderer's is (the writer then only sees frames missing).
        let (render, readback) = match rendered {
            Err(e) if e.downcast_ref::<Downstream>().is_some() => {
                written?;
                return Err(e);
            }
            rendered => rendered?,
        };
        let (timers, count, sidecar) = written?;
        Ok((
            Timers {
                render,
                readback,
                ..timers
            },
            count,
            sidecar,
        ))
    })
}

/// The renderer stopped because a later stage did: that stage's error says why.
#[derive(Debug)]
struct Downstream(&'static str);

impl std::fmt::Display for Downstream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "internal: {}", self.0)
    }
}

impl std::error::Error for Downstream {}

/// The main thread's part: keeps frames in flight and hands each finished one on.
fn render_all(
    renderer: &mut Renderer,
    planned: &[PlannedFrame],
    describe: &dyn Fn(&PlannedFrame) -> anyhow::Result<FrameDesc>,
    format: Format,
    jobs: &mpsc::SyncSender<Rendered>,
    credits: &mpsc::Receiver<()>,
) -> anyhow::Result<(Duration, Duration)> {
    let (mut render, mut readback) = (Duration::ZERO, Duration::ZERO);
    let mut in_flight: std::collections::VecDeque<(usize, Pending, Duration)> = Default::default();
    let slots = renderer.frames_in_flight();
    let mut hand_on = |renderer: &mut Renderer, order: usize, pending: Pending, took: Duration| {
        let start = Instant::now();
        let pixels = if format.linear() {
            Pixels::Linear(renderer.wait_linear(pending)?)
        } else {
            Pixels::Srgb8(renderer.wait(pending)?)
        };
        let waited = start.elapsed();
        readback += waited;
        // A credit per frame between here and the disk; none left means the writer stopped.
        if credits.recv().is_err() {
            return Err(Downstream("the writer stopped").into());
        }
        let job = Rendered {
            order,
            frame: planned[order],
            pixels,
            render: took,
            readback: waited,
        };
        if jobs.send(job).is_err() {
            return Err(Downstream("the encoders stopped").into());
        }
        anyhow::Ok(())
    };
    for (order, frame) in planned.iter().enumerate() {
        let desc = describe(frame)?;
        let desc = &desc;
        if in_flight.len() == slots {
            let (oldest, pending, took) = in_flight.pop_front().context("internal: queue")?;
            hand_on(renderer, oldest, pending, took)?;
        }
        let start = Instant::now();
        let pending = if format.linear() {
            renderer.submit_linear(desc)?
        } else {
            renderer.submit(desc)?
        };
        let took = start.elapsed();
        render += took;
        in_flight.push_back((order, pending, took));
    }
    while let Some((order, pending, took)) = in_flight.pop_front() {
        hand_on(renderer, order, pending, took)?;
    }
    Ok((render, readback))
}

/// The writer thread: puts encoded frames out in order, returning a credit for each.
/// `stream` takes the frames of `--out -` (stdout; a buffer in the tests).
fn write_in_order(
    encoded: mpsc::Receiver<anyhow::Result<Encoded>>,
    credits: mpsc::SyncSender<()>,
    config: &Pipeline<'_>,
    progress: &mut Progress,
    total: usize,
    stream: &mut dyn std::io::Write,
) -> anyhow::Result<(Timers, usize, Vec<SidecarFrame>)> {
    let mut timers = Timers::default();
    let mut waiting: BTreeMap<usize, Encoded> = BTreeMap::new();
    let mut next = 0;
    let mut sidecar = Vec::new();
    let result = (|| {
        for message in encoded {
            let frame = message?;
            waiting.insert(frame.order, frame);
            while let Some(frame) = waiting.remove(&next) {
                let start = Instant::now();
                let file = config.output.file(frame.frame.index);
                match &file {
                    Some(path) => write_frame(path, &frame.bytes, config.sync)?,
                    None => {
                        if next == 0 && config.format == Format::Y4m {
                            let Size { width, height } = config.size;
                            let (num, den) = y4m_rate(config.fps);
                            writeln!(stream, "YUV4MPEG2 W{width} H{height} F{num}:{den} Ip A1:1 C444 XCOLORRANGE=LIMITED")
                                .context("writing to stdout")?;
                        }
                        stream
                            .write_all(&frame.bytes)
                            .context("writing to stdout")?;
                    }
                }
                timers.write += start.elapsed();
                timers.encode += frame.encode;
                if config.sidecar {
                    sidecar.push(SidecarFrame {
                        frame: frame.frame.index,
                        time: frame.frame.shot.time,
                        eye: frame.frame.shot.eye.to_array(),
                        target: frame.frame.shot.target.to_array(),
                        light: frame.frame.shot.light.map(|l| l.to_array()),
                        file: file.map(|p| p.display().to_string()),
                        render_ms: frame.render.as_secs_f64() * 1e3,
                        readback_ms: frame.readback.as_secs_f64() * 1e3,
                        encode_ms: frame.encode.as_secs_f64() * 1e3,
                    });
                }
                next += 1;
                progress.written(next);
                // The renderer may have finished and dropped its receiver: not an error.
                let _ = credits.send(());
            }
        }
        stream.flush().context("writing to stdout")?;
        if next != total {
            bail!("internal: {next} of {total} frames written");
        }
        anyhow::Ok(())
    })();
    progress.finish();
    result.map(|()| (timers, next, sidecar))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Raw 1×1 frames to a stream.
    fn stdout_config() -> Pipeline<'static> {
        Pipeline {
            output: &Output::Stdout,
            format: Format::Rgba,
            compression: PngCompression::Fast,
            jobs: 2,
            size: Size {
                width: 1,
                height: 1,
            },
            fps: 30.0,
            quiet: true,
            sidecar: false,
            sync: false,
        }
    }

    fn encoded(order: usize) -> Encoded {
        Encoded {
            order,
            frame: PlannedFrame {
                index: order,
                shot: Shot {
                    time: 0.0,
                    eye: Vec3::ONE,
                    target: Vec3::ZERO,
                    light: None,
                },
            },
            bytes: vec![order as u8; 3],
            render: Duration::ZERO,
            readback: Duration::ZERO,
            encode: Duration::ZERO,
        }
    }

    #[test]
    fn frames_finished_out_of_order_are_written_in_order() {
        let config = stdout_config();
        let (tx, rx) = mpsc::channel();
        for order in [2, 0, 3, 1] {
            tx.send(Ok(encoded(order))).expect("send");
        }
        drop(tx);
        let (credit_tx, credit_rx) = mpsc::sync_channel(8);
        let mut stream = Vec::new();
        let mut progress = Progress::new(4, true);
        let (_, written, _) =
            write_in_order(rx, credit_tx, &config, &mut progress, 4, &mut stream).expect("written");
        assert_eq!(written, 4);
        assert_eq!(stream, [0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3, 3]);
        assert_eq!(credit_rx.try_iter().count(), 4, "a credit back per frame");
    }

    #[test]
    fn a_frame_missing_or_failed_is_an_error_not_a_short_sequence() {
        let config = stdout_config();
        let (tx, rx) = mpsc::channel();
        tx.send(Ok(encoded(0))).expect("send");
        tx.send(Err(anyhow::anyhow!("encoding frame 1 failed")))
            .expect("send");
        drop(tx);
        let (credit_tx, _credit_rx) = mpsc::sync_channel(8);
        let mut progress = Progress::new(3, true);
        let error = write_in_order(rx, credit_tx, &config, &mut progress, 3, &mut Vec::new())
            .expect_err("a failed frame");
        assert!(
            error.to_string().contains("encoding frame 1 failed"),
            "{error}"
        );
    }

    #[test]
    fn y4m_is_bt709_limited_range() {
        let colours = [
            [0, 0, 0],
            [255, 255, 255],
            [255, 0, 0],
            [0, 255, 0],
            [0, 0, 255],
        ];
        let mut image = RgbaImage::new(5, 1);
        for (x, rgb) in colours.iter().enumerate() {
            image.put_pixel(x as u32, 0, image::Rgba([rgb[0], rgb[1], rgb[2], 255]));
        }
        let frame = y4m_frame(&image);
        assert_eq!(&frame[..6], b"FRAME\n");
        let (y, cb, cr) = (&frame[6..11], &frame[11..16], &frame[16..21]);
        // BT.709 limited range: black 16/128/128, white 235/128/128, the primaries' values
        // from the standard's matrix (Y = 16 + 219 Kr·R..., Cb/Cr span 16..240).
        assert_eq!(y, [16, 235, 63, 173, 32]);
        assert_eq!(cb, [128, 128, 102, 42, 240]);
        assert_eq!(cr, [128, 128, 240, 26, 118]);
    }

    #[test]
    fn output_patterns_number_frames() {
        let files = Output::parse("out/f%05d.png").expect("pattern");
        assert_eq!(files.file(42), Some(PathBuf::from("out/f00042.png")));
        let plain = Output::parse("f%d.exr").expect("pattern");
        assert_eq!(plain.file(1234), Some(PathBuf::from("f1234.exr")));
        assert_eq!(Output::parse("-").expect("stdout"), Output::Stdout);
        assert!(Output::parse("f%x.png").is_err());
        assert!(Output::parse("f%99d.png").is_err());
        assert_eq!(y4m_rate(29.97), (30000, 1001));
        assert_eq!(y4m_rate(30.0), (30, 1));
        assert_eq!(y4m_rate(12.5), (25, 2));
        assert_eq!(parse_shard("2/3"), Ok(Shard { index: 2, count: 3 }));
        assert!(parse_shard("3/3").is_err() && parse_shard("0/0").is_err());
    }
}
