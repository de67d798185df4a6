//! The `relief` command line: a thin driver over the library.

use std::{
    path::{Path, PathBuf},
    process::ExitCode,
};

use anyhow::{bail, Context as _};
use clap::{Parser, Subcommand, ValueEnum};
use glam::Vec3;
use relief::{DeviceSelector, FrameDesc, LoadedObj, NormalY, Renderer, RendererDesc};

/// `println!` that stops quietly when stdout is closed (`relief devices | head -1`) instead of
/// panicking on the broken pipe.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = writeln!(std::io::stdout(), $($arg)*) {
            if e.kind() == std::io::ErrorKind::BrokenPipe {
                std::process::exit(0);
            }
        }
    }};
}

mod measure;

#[derive(Parser)]
#[command(
    name = "relief",
    version,
    about = "Headless normal-mapped mesh renderer on Vulkan",
    long_about = "Headless normal-mapped mesh renderer on Vulkan.\n\nWith no subcommand, relief \
                  runs `render`: `relief` alone renders the built-in brick cube to frame.png.",
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    render: RenderArgs,
}

#[derive(Subcommand)]
enum Command {
    /// Render a mesh (or, with no MODEL, the built-in brick cube) to a PNG. The default command.
    Render(RenderArgs),
    /// List the Vulkan devices, with the index and name `--device` takes.
    Devices,
    /// Time frames (render + readback into host memory) and print the medians.
    Bench(BenchArgs),
    /// Speed against accuracy: every method on analytic surfaces, at rising tessellation and
    /// normal-map size; writes DIR/study.csv and the charts.
    Study(StudyArgs),
    /// Where normal mapping breaks: every failure case for every method; writes
    /// DIR/stability.csv and a contact sheet per case (DIR/<case>.png).
    Stability(StabilityArgs),
}

#[derive(clap::Args)]
struct StabilityArgs {
    /// Directory for stability.csv and the contact sheets (created if missing).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Run only these cases (comma-separated); default: all.
    #[arg(long, value_delimiter = ',', value_name = "CASE,...")]
    case: Vec<String>,
    #[command(flatten)]
    gpu: DeviceArgs,
}

#[derive(clap::Args)]
struct StudyArgs {
    /// The small sweep (128² frames, maps up to 256², geometry up to 33k triangles): under a
    /// minute; what CI runs. Without it, the full sweep (256², maps to 2048², 1M triangles).
    #[arg(long)]
    quick: bool,
    /// Directory for study.csv, convergence.txt and the charts (created if missing).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Bits per channel of the baked normal maps (UNORM).
    #[arg(long, value_name = "8|16", default_value_t = 8, value_parser = parse_map_bits)]
    map_bits: u8,
    #[command(flatten)]
    gpu: DeviceArgs,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Size {
    width: u32,
    height: u32,
}

fn parse_size(text: &str) -> Result<Size, String> {
    let (w, h) = text
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("{text:?} is not WIDTHxHEIGHT, e.g. 512x512"))?;
    let side = |s: &str| {
        s.trim()
            .parse::<u32>()
            .map_err(|e| format!("{s:?} in {text:?}: {e}"))
    };
    Ok(Size {
        width: side(w)?,
        height: side(h)?,
    })
}

fn parse_vec3(text: &str) -> Result<Vec3, String> {
    let parts: Vec<f32> = text
        .split(',')
        .map(|p| p.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{text:?} is not X,Y,Z: {e}"))?;
    match parts[..] {
        [x, y, z] if parts.iter().all(|c| c.is_finite()) => Ok(Vec3::new(x, y, z)),
        _ => Err(format!("{text:?} is not three finite numbers X,Y,Z")),
    }
}

fn parse_map_bits(text: &str) -> Result<u8, String> {
    match text {
        "8" => Ok(8),
        "16" => Ok(16),
        _ => Err(format!("{text:?}: maps are 8 or 16 bits a channel")),
    }
}

fn parse_rgb8(text: &str) -> Result<[u8; 4], String> {
    let parts: Vec<u8> = text
        .split(',')
        .map(|p| p.trim().parse::<u8>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{text:?} is not R,G,B bytes (0-255): {e}"))?;
    match parts[..] {
        [r, g, b] => Ok([r, g, b, 255]),
        _ => Err(format!("{text:?} is not three bytes R,G,B")),
    }
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum NormalYArg {
    /// Green is +V (OpenGL, Blender, glTF): the default.
    Up,
    /// Green is −V (DirectX).
    Down,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum NormalChannelsArg {
    Rgb,
    Rg,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum NormalMipsArg {
    Off,
    Renormalized,
    Toksvig,
}

#[derive(clap::Args)]
struct DeviceArgs {
    /// Vulkan device: an index or part of a name from `relief devices`. Default: the first
    /// hardware GPU, else the first device (lavapipe on a machine without a GPU).
    #[arg(long, value_name = "NAME|INDEX")]
    device: Option<DeviceSelector>,
    /// Enable VK_LAYER_KHRONOS_validation with synchronization validation; any warning or
    /// error it reports is printed and makes the exit status non-zero.
    #[arg(long)]
    validate: bool,
}

#[derive(clap::Args)]
struct SceneArgs {
    /// OBJ file to render. Without it, the built-in default scene (a brick cube).
    model: Option<PathBuf>,
    /// Normal map (tangent space, UNORM) to use instead of the MTL's map_Bump/bump/norm.
    #[arg(long, value_name = "PATH")]
    normal_map: Option<PathBuf>,
    /// Albedo texture (sRGB) to use instead of the MTL's map_Kd.
    #[arg(long, value_name = "PATH")]
    albedo: Option<PathBuf>,
    /// Shade with the interpolated vertex normal (useNormalTexture = 0); same as
    /// `--method fragment`.
    #[arg(long)]
    no_normal_map: bool,
    /// Shading method: vertex (Gouraud), fragment (vertex normal per pixel), tangent (normal
    /// map with vertex tangents, the default), derivative (normal map with a screen-space
    /// frame), geometry (per-pixel, no map: for dense meshes), lesson and lesson-mv (the
    /// lesson's literal listing, with mNormal the inverse transpose or the model-view; kept
    /// to show where it fails, see docs/stability.md).
    #[arg(long, default_value = "tangent", value_name = "METHOD")]
    method: relief::Method,
    /// What the normal map's channels hold: rgb (x, y, z), or rg (x, y; z rebuilt).
    #[arg(long, value_enum, default_value = "rgb")]
    normal_channels: NormalChannelsArg,
    /// Normal map filtering at a distance: off (no mips), renormalized (mips), toksvig (mips
    /// and a specular lobe widened by the averaged normal's length: the stablest, measured).
    #[arg(long, value_enum, default_value = "toksvig")]
    normal_mips: NormalMipsArg,
    /// Normal map green-channel convention.
    #[arg(long, value_enum, value_name = "up|down", default_value = "up")]
    normal_y: NormalYArg,
    /// Camera position, world space. Default: framing the mesh from above, right and front.
    #[arg(long, value_parser = parse_vec3, value_name = "X,Y,Z", allow_hyphen_values = true)]
    eye: Option<Vec3>,
    /// Point the camera looks at. Default: the centre of the mesh's bounds.
    #[arg(long, value_parser = parse_vec3, value_name = "X,Y,Z", allow_hyphen_values = true)]
    target: Option<Vec3>,
    /// Vertical field of view in degrees.
    #[arg(long, value_name = "DEGREES", default_value_t = 35.0)]
    fov: f32,
    /// Direction towards the directional light, world space.
    #[arg(long, value_parser = parse_vec3, value_name = "X,Y,Z", allow_hyphen_values = true, default_value = "-0.55,0.75,0.45")]
    light_dir: Vec3,
    /// Light colour and intensity, linear.
    #[arg(long, value_parser = parse_vec3, value_name = "R,G,B", default_value = "1,1,1")]
    light_color: Vec3,
    /// Ambient light, linear, as a fraction of the albedo.
    #[arg(long, value_name = "FRACTION", default_value_t = 0.08)]
    ambient: f32,
    /// Background colour as sRGB bytes.
    #[arg(long, value_parser = parse_rgb8, value_name = "R,G,B", default_value = "24,26,31")]
    background: [u8; 4],
    #[command(flatten)]
    gpu: DeviceArgs,
}

#[derive(clap::Args)]
struct RenderArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// Frame size.
    #[arg(long, value_parser = parse_size, value_name = "WxH", default_value = "512x512")]
    size: Size,
    /// Output PNG. Written whole or not at all.
    #[arg(long, short, value_name = "PATH", default_value = "frame.png")]
    out: PathBuf,
    /// Instead of MODEL: on the analytic "bumps" surface, measure the study's configurations,
    /// pick the cheapest (frame time) whose mean normal error is at most DEG, render it, and
    /// say what it chose and what geometry alone would cost.
    #[arg(long, value_name = "DEG", conflicts_with = "model")]
    max_error: Option<f32>,
}

#[derive(clap::Args)]
struct BenchArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// Frame sizes to time, comma-separated.
    #[arg(long, value_parser = parse_size, value_delimiter = ',', value_name = "WxH,...", default_value = "512x512,1024x1024")]
    sizes: Vec<Size>,
    /// Timed frames per size.
    #[arg(long, default_value_t = 200)]
    frames: usize,
    /// Untimed frames first, per size.
    #[arg(long, default_value_t = 20)]
    warmup: usize,
    /// Also time the tangent method's own pipeline (method compiled in as a constant, what
    /// relief uses) against the one pipeline that reads the method from a uniform, interleaved
    /// in blocks of 10 frames, and print both medians and their ratio.
    #[arg(long)]
    compare_variants: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let command = cli.command.unwrap_or(Command::Render(cli.render));
    let result = match command {
        Command::Render(args) => render(&args),
        Command::Devices => devices(),
        Command::Bench(args) => measure::bench(&args),
        Command::Study(args) => measure::study(&args),
        Command::Stability(args) => measure::stability(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let chain: Vec<String> = e.chain().map(ToString::to_string).collect();
            eprintln!("relief: error: {}", chain.join(": "));
            ExitCode::FAILURE
        }
    }
}

fn devices() -> anyhow::Result<()> {
    for device in relief::list_devices()? {
        out!("{device}");
    }
    Ok(())
}

/// A renderer with the scene loaded, and the frame that shows it.
struct Loaded {
    renderer: Renderer,
    frame: FrameDesc,
}

fn load_scene(args: &SceneArgs, width: u32, height: u32) -> anyhow::Result<Loaded> {
    let LoadedObj {
        mesh,
        mut material,
        warnings,
    } = match &args.model {
        Some(path) => relief::load_obj(path)?,
        None => relief::default_scene()?,
    };
    for warning in warnings {
        eprintln!("relief: warning: {warning}");
    }
    if let Some(path) = &args.albedo {
        material.albedo = Some(relief::scene::TextureSource::File(path.clone()));
    }
    if let Some(path) = &args.normal_map {
        material.normal_map = Some(relief::scene::TextureSource::File(path.clone()));
    }
    material.normal_channels = match args.normal_channels {
        NormalChannelsArg::Rgb => relief::scene::NormalChannels::Rgb,
        NormalChannelsArg::Rg => relief::scene::NormalChannels::Rg,
    };
    material.normal_mips = match args.normal_mips {
        NormalMipsArg::Off => relief::scene::NormalMips::Off,
        NormalMipsArg::Renormalized => relief::scene::NormalMips::Renormalized,
        NormalMipsArg::Toksvig => relief::scene::NormalMips::Toksvig,
    };
    material.normal_y = match args.normal_y {
        NormalYArg::Up => NormalY::Up,
        NormalYArg::Down => NormalY::Down,
    };
    let mut renderer = new_renderer(&args.gpu)?;
    let mesh_handle = renderer.upload_mesh(&mesh)?;
    let material_handle = renderer.upload_material(&material)?;
    let mut frame = FrameDesc::framing(&mesh, width, height);
    frame.draw = Some((mesh_handle, material_handle));
    frame.method = if args.no_normal_map {
        relief::Method::Fragment
    } else {
        args.method
    };
    frame.background = args.background;
    frame.light.direction = args.light_dir;
    frame.light.color = args.light_color;
    frame.light.ambient = Vec3::splat(args.ambient);
    let (min, max) = mesh.bounds();
    if args.fov != frame.camera.fov_y_degrees {
        frame.camera.fov_y_degrees = args.fov;
    }
    if let Some(target) = args.target {
        frame.camera.target = target;
    }
    if let Some(eye) = args.eye {
        frame.camera.eye = eye;
    }
    if args.eye.is_some() || args.target.is_some() {
        // Keep the whole mesh between the planes from wherever the camera now is.
        let center = (min + max) * 0.5;
        let radius = ((max - min).length() * 0.5).max(1e-3);
        let distance = (frame.camera.eye - center).length();
        frame.camera.far = distance + radius * 1.5;
        frame.camera.near = (distance - radius * 1.5).max(frame.camera.far * 1e-4);
    }
    Ok(Loaded { renderer, frame })
}

/// A renderer on the device the flags name, with validation if asked.
fn new_renderer(gpu: &DeviceArgs) -> anyhow::Result<Renderer> {
    Ok(Renderer::new(&RendererDesc {
        device: gpu.device.clone().unwrap_or_default(),
        validation: gpu.validate,
    })?)
}

/// Reports validation messages; an error if there were any.
fn check_validation(log: &relief::ValidationLog) -> anyhow::Result<()> {
    let messages = log.messages();
    for message in &messages {
        eprintln!("relief: validation: {message}");
    }
    if !messages.is_empty() {
        bail!(
            "the validation layer reported {} message(s)",
            messages.len()
        );
    }
    Ok(())
}

fn render(args: &RenderArgs) -> anyhow::Result<()> {
    if let Some(max_error) = args.max_error {
        return measure::render_least_model(args, max_error);
    }
    let format = png_output(&args.out)?;
    let Loaded { renderer, frame } = load_scene(&args.scene, args.size.width, args.size.height)?;
    render_and_write(renderer, &frame, &args.out, format)
}

/// Renders the frame, tears the renderer down (so that validation hears about leaks), and
/// only then writes the PNG.
fn render_and_write(
    mut renderer: Renderer,
    frame: &FrameDesc,
    out: &Path,
    format: image::ImageFormat,
) -> anyhow::Result<()> {
    let log = renderer.validation_log();
    let image = renderer.render(frame)?;
    drop(renderer);
    check_validation(&log)?;
    write_atomically(out, |file| {
        image
            .write_to(&mut std::io::BufWriter::new(file), format)
            .map_err(anyhow::Error::from)
    })?;
    out!(
        "wrote {} ({}x{})",
        out.display(),
        image.width(),
        image.height()
    );
    Ok(())
}

/// The output must be a PNG; checked before any rendering.
fn png_output(path: &Path) -> anyhow::Result<image::ImageFormat> {
    image::ImageFormat::from_path(path)
        .ok()
        .filter(|f| *f == image::ImageFormat::Png)
        .with_context(|| format!("{}: the output must be a .png file", path.display()))
}

/// Writes through a temporary file in the same directory and renames it into place, so that
/// a failure never leaves a partial file at `path`.
fn write_atomically(
    path: &Path,
    write: impl FnOnce(&std::fs::File) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let dir = match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .with_context(|| format!("{}: not a file name", path.display()))?;
    let temporary = dir.join(format!(
        ".{}.{}.tmp",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = std::fs::File::create(&temporary)
        .map_err(anyhow::Error::from)
        .and_then(|file| {
            write(&file)?;
            file.sync_all()?;
            Ok(())
        })
        .and_then(|()| std::fs::rename(&temporary, path).map_err(anyhow::Error::from));
    if result.is_err() {
        let _ = std::fs::remove_file(&temporary);
    }
    result.with_context(|| format!("writing {}", path.display()))
}
