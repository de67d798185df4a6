//! The `relief` command line: a thin driver over the library.

use std::{
    path::{Path, PathBuf},
    process::ExitCode,
    time::Instant,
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
        Command::Bench(args) => bench(&args),
        Command::Study(args) => study(&args),
        Command::Stability(args) => stability(&args),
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
    let mut renderer = Renderer::new(&RendererDesc {
        device: args.gpu.device.clone().unwrap_or_default(),
        validation: args.gpu.validate,
    })?;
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
        return render_least_model(args, max_error);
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

fn time_frames(
    renderer: &mut Renderer,
    frame: &FrameDesc,
    count: usize,
) -> relief::Result<Vec<f64>> {
    (0..count)
        .map(|_| {
            let start = Instant::now();
            renderer
                .render(frame)
                .map(|_| start.elapsed().as_secs_f64() * 1e3)
        })
        .collect()
}

fn print_timing(label: &str, times: &mut [f64]) -> f64 {
    times.sort_by(f64::total_cmp);
    let at = |q: f64| times[((times.len() - 1) as f64 * q).round() as usize];
    out!(
        "{:>11} {:>7} {:>10.3} {:>10.3} {:>10.3} {:>10.1}",
        label,
        times.len(),
        at(0.5),
        at(0.1),
        at(0.9),
        1e3 / at(0.5)
    );
    at(0.5)
}

/// Uniform against compiled-in method, side by side in one run: blocks of 10 frames each,
/// alternating, so that machine noise falls on both alike.
fn compare_variants(
    renderer: &mut Renderer,
    frame: &mut FrameDesc,
    args: &BenchArgs,
) -> anyhow::Result<()> {
    frame.method = relief::Method::Tangent;
    out!("tangent method: shadingMethod uniform vs compiled constant (blocks of 10, interleaved)");
    for size in &args.sizes {
        frame.width = size.width;
        frame.height = size.height;
        let (mut uniform, mut fixed) = (Vec::new(), Vec::new());
        for block in 0..args.frames.div_ceil(10) * 2 {
            let fixed_block = block % 2 == 1;
            renderer.use_uniform_method_pipeline(!fixed_block);
            if block < 2 {
                time_frames(renderer, frame, args.warmup)?;
            }
            let times = time_frames(renderer, frame, 10)?;
            if fixed_block {
                &mut fixed
            } else {
                &mut uniform
            }
            .extend(times);
        }
        renderer.use_uniform_method_pipeline(false);
        let label = format!("{}x{}", size.width, size.height);
        let u = print_timing(&format!("{label} uniform"), &mut uniform);
        let f = print_timing(&format!("{label} constant"), &mut fixed);
        out!("{label}: constant / uniform = {:.3}", f / u);
    }
    Ok(())
}

fn bench(args: &BenchArgs) -> anyhow::Result<()> {
    if args.frames == 0 {
        bail!("--frames must be at least 1");
    }
    let first = args.sizes.first().context("--sizes is empty")?;
    let Loaded {
        mut renderer,
        mut frame,
    } = load_scene(&args.scene, first.width, first.height)?;
    let log = renderer.validation_log();
    out!(
        "device: {} ({})",
        renderer.device_info().name,
        renderer.device_info().driver
    );
    out!("frame = record + submit + fence wait + copy of the readback into host memory");
    out!(
        "{:>11} {:>7} {:>10} {:>10} {:>10} {:>10}",
        "size",
        "frames",
        "median ms",
        "p10 ms",
        "p90 ms",
        "fps"
    );
    for size in &args.sizes {
        frame.width = size.width;
        frame.height = size.height;
        for _ in 0..args.warmup {
            renderer.render(&frame)?;
        }
        let mut times = time_frames(&mut renderer, &frame, args.frames)?;
        print_timing(&format!("{}x{}", size.width, size.height), &mut times);
    }
    if args.compare_variants {
        compare_variants(&mut renderer, &mut frame, args)?;
    }
    drop(renderer);
    check_validation(&log)
}

fn new_renderer(gpu: &DeviceArgs) -> anyhow::Result<Renderer> {
    Ok(Renderer::new(&RendererDesc {
        device: gpu.device.clone().unwrap_or_default(),
        validation: gpu.validate,
    })?)
}

fn progress_bar(length: usize) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(length as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar
}

fn study(args: &StudyArgs) -> anyhow::Result<()> {
    use relief::study;
    let plan = study::Plan {
        map_bits: args.map_bits,
        ..if args.quick {
            study::Plan::quick()
        } else {
            study::Plan::full()
        }
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let mut renderer = new_renderer(&args.gpu)?;
    let log = renderer.validation_log();
    let total = plan.configs().len() + 2 * plan.scenes.len();
    let bar = progress_bar(total);
    let started = Instant::now();
    let (rows, convergences) = study::run(&mut renderer, &plan, |message| {
        bar.inc(1);
        bar.set_message(message.to_owned());
    })?;
    bar.finish_and_clear();
    drop(renderer);
    check_validation(&log)?;
    study::write_text(&args.out, "study.csv", &study::csv(&rows))?;
    let mut convergence_text = String::new();
    for c in &convergences {
        let line = format!(
            "{}: reference {}² cells vs {}² cells: FLIP mean {:.5} (bound {}), PSNR {:.2} dB, normal error of the coarser {:.4}°",
            c.scene.name(), c.cells_high, c.cells_low, c.flip_mean, study::CONVERGENCE_FLIP_BOUND, c.psnr_db, c.normal_err_mean_deg
        );
        out!("convergence: {line}");
        convergence_text.push_str(&line);
        convergence_text.push('\n');
    }
    study::write_text(&args.out, "convergence.txt", &convergence_text)?;
    for (i, &scene) in plan.scenes.iter().enumerate() {
        let scene_rows: Vec<_> = rows
            .iter()
            .copied()
            .filter(|r| r.config.scene == scene)
            .collect();
        let prefix = if i == 0 {
            String::new()
        } else {
            format!("{}-", scene.name())
        };
        relief::chart::write_charts(&args.out, &prefix, scene.name(), &scene_rows)?;
    }
    out!(
        "{} configurations in {:.1} s; wrote {}/study.csv, speed-accuracy.svg/.png, error-triangles.svg/.png",
        rows.len(),
        started.elapsed().as_secs_f64(),
        args.out.display()
    );
    Ok(())
}

fn render_least_model(args: &RenderArgs, max_error: f32) -> anyhow::Result<()> {
    use relief::{scene::analytic::Surface, study};
    if !(max_error.is_finite() && max_error > 0.0) {
        bail!("--max-error must be a positive number of degrees");
    }
    let format = png_output(&args.out)?;
    let scene = Surface::Bumps;
    let plan = study::Plan::least_model(scene);
    let mut renderer = new_renderer(&args.scene.gpu)?;
    let bar = progress_bar(plan.configs().len() + 2);
    let (rows, _) = study::run(&mut renderer, &plan, |message| {
        bar.inc(1);
        bar.set_message(message.to_owned());
    })?;
    bar.finish_and_clear();
    let (chosen, geometry) = study::least_model(&rows, scene, max_error);
    let describe = |r: &study::Row| {
        format!(
            "{} with {} triangles{}: mean normal error {:.3}°, {:.3} ms a frame, {} bytes",
            r.config.method,
            r.config.triangles(),
            if r.config.map_size > 0 {
                format!(" and a {}² map", r.config.map_size)
            } else {
                String::new()
            },
            r.normal_err_mean_deg,
            r.wall_ms,
            r.bytes
        )
    };
    let Some(chosen) = chosen else {
        let best = rows
            .iter()
            .map(|r| r.normal_err_mean_deg)
            .fold(f32::MAX, f32::min);
        bail!("no configuration reaches a mean normal error of {max_error}°; the best measured is {best:.3}°");
    };
    out!("chosen: {}", describe(chosen));
    match geometry {
        Some(g) => out!("geometry alone: {}", describe(g)),
        None => out!("geometry alone: no tessellation measured reaches {max_error}°"),
    }
    let (mesh, map) = study::build(&chosen.config, plan.map_bits);
    let mesh = renderer.upload_mesh(&mesh)?;
    let material = renderer.upload_material(&study::material(map))?;
    let frame = FrameDesc {
        method: chosen.config.method,
        draw: Some((mesh, material)),
        ..study::frame(args.size.width, args.size.height)
    };
    render_and_write(renderer, &frame, &args.out, format)
}

fn stability(args: &StabilityArgs) -> anyhow::Result<()> {
    use relief::stability;
    let names: Vec<String> = if args.case.is_empty() {
        stability::case_names()
            .into_iter()
            .map(String::from)
            .collect()
    } else {
        args.case.clone()
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let mut renderer = new_renderer(&args.gpu)?;
    let log = renderer.validation_log();
    let bar = progress_bar(names.len());
    let mut reports = Vec::new();
    for name in &names {
        bar.set_message(name.clone());
        let report = stability::run_case(&mut renderer, name)?;
        report.write_contact_sheet(&args.out.join(format!("{name}.png")))?;
        reports.push(report);
        bar.inc(1);
    }
    bar.finish_and_clear();
    drop(renderer);
    check_validation(&log)?;
    study_write(&args.out, "stability.csv", &stability::csv(&reports))?;
    for report in &reports {
        let mut failing: Vec<String> = report
            .rows
            .iter()
            .filter(|r| !r.pass())
            .map(|r| r.method.clone())
            .collect();
        failing.dedup();
        let default_ok = report
            .rows
            .iter()
            .filter(|r| r.method == stability::DEFAULT_METHOD.name())
            .all(|r| r.pass());
        out!(
            "{:<20} default {}; failing: {}",
            report.case,
            if default_ok { "passes" } else { "FAILS" },
            if failing.is_empty() {
                "none".to_owned()
            } else {
                failing.join(", ")
            }
        );
    }
    out!(
        "wrote {}/stability.csv and a contact sheet per case",
        args.out.display()
    );
    Ok(())
}

fn study_write(dir: &Path, name: &str, text: &str) -> anyhow::Result<()> {
    Ok(relief::study::write_text(dir, name, text)?)
}
