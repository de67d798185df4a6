//! What the commands share: the scene and device flags, their parsers, loading a scene onto
//! a renderer, checking validation, and writing outputs whole or not at all.

use std::{
    io::Write as _,
    path::{Path, PathBuf},
};

use anyhow::{bail, Context as _};
use clap::ValueEnum;
use glam::Vec3;
use relief::{DeviceSelector, FrameDesc, Light, NormalY, PreparedMaterial, Renderer, RendererDesc};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Size {
    pub(crate) width: u32,
    pub(crate) height: u32,
}

pub(crate) fn parse_size(text: &str) -> Result<Size, String> {
    let (w, h) = text
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("{text:?} is not WIDTHxHEIGHT, e.g. 512x512"))?;
    let side = |s: &str| match s.trim().parse::<i64>() {
        // Zero reaches the renderer's own size check, which names the device's limits.
        Ok(v) if v >= 0 => u32::try_from(v).map_err(|_| format!("{v} in {text:?} is too large")),
        Ok(v) => Err(format!("{v} in {text:?}: each side must be at least 1")),
        Err(e) => Err(format!("{s:?} in {text:?}: {e}")),
    };
    Ok(Size {
        width: side(w)?,
        height: side(h)?,
    })
}

pub(crate) fn parse_vec3(text: &str) -> Result<Vec3, String> {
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

pub(crate) fn parse_map_bits(text: &str) -> Result<u8, String> {
    match text {
        "8" => Ok(8),
        "16" => Ok(16),
        _ => Err(format!("{text:?}: maps are 8 or 16 bits a channel")),
    }
}

pub(crate) fn parse_rgb8(text: &str) -> Result<[u8; 4], String> {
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

pub(crate) fn parse_fraction(text: &str) -> Result<f32, String> {
    match text.trim().parse::<f32>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        Ok(v) => Err(format!("{v} must be a finite number, 0 or more")),
        Err(e) => Err(format!("{text:?}: {e}")),
    }
}

/// `dir:X,Y,Z:R,G,B[:INTENSITY]` or `point:X,Y,Z:R,G,B:RANGE[:INTENSITY]`.
pub(crate) fn parse_light(text: &str) -> Result<Light, String> {
    let parts: Vec<&str> = text.split(':').collect();
    let number = |s: &str, what: &str| -> Result<f32, String> {
        match s.trim().parse::<f32>() {
            Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
            _ => Err(format!(
                "{text:?}: {what} {s:?} is not a finite number, 0 or more"
            )),
        }
    };
    let usage = || {
        format!(
            "{text:?} is not dir:X,Y,Z:R,G,B[:INTENSITY] or point:X,Y,Z:R,G,B:RANGE[:INTENSITY]"
        )
    };
    let (light, intensity) = match parts[..] {
        ["dir", direction, color, ref rest @ ..] if rest.len() <= 1 => {
            let direction = parse_vec3(direction)?;
            if direction.length_squared() == 0.0 {
                return Err(format!("{text:?}: the direction must not be zero"));
            }
            (
                Light::directional(direction, parse_vec3(color)?),
                rest.first(),
            )
        }
        ["point", position, color, range, ref rest @ ..] if rest.len() <= 1 => (
            Light::point(
                parse_vec3(position)?,
                parse_vec3(color)?,
                number(range, "range")?,
            ),
            rest.first(),
        ),
        _ => return Err(usage()),
    };
    if light.color.min_element() < 0.0 {
        return Err(format!("{text:?}: a colour is not negative"));
    }
    Ok(Light {
        intensity: match intensity {
            Some(s) => number(s, "intensity")?,
            None => 1.0,
        },
        ..light
    })
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub(crate) enum NormalYArg {
    /// Green is +V (OpenGL, Blender, glTF): the default.
    Up,
    /// Green is −V (DirectX).
    Down,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub(crate) enum NormalChannelsArg {
    Rgb,
    Rg,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub(crate) enum NormalMipsArg {
    Off,
    Renormalized,
    Toksvig,
}

#[derive(clap::Args)]
pub(crate) struct DeviceArgs {
    /// Vulkan device: an index or part of a name from `relief devices`. Default: the first
    /// hardware GPU, else the first device (lavapipe on a machine without a GPU).
    #[arg(long, value_name = "NAME|INDEX")]
    pub(crate) device: Option<DeviceSelector>,
    /// Enable VK_LAYER_KHRONOS_validation with synchronization validation; any warning or
    /// error it reports is printed and makes the exit status non-zero.
    #[arg(long)]
    pub(crate) validate: bool,
    /// Directory of the Vulkan pipeline cache, one file per device and driver version.
    /// Default: $XDG_CACHE_HOME/relief, else ~/.cache/relief.
    #[arg(long, value_name = "DIR", conflicts_with = "no_pipeline_cache")]
    pub(crate) pipeline_cache: Option<PathBuf>,
    /// Compile every pipeline anew: neither read nor write the pipeline cache.
    #[arg(long)]
    pub(crate) no_pipeline_cache: bool,
}

impl DeviceArgs {
    /// The pipeline cache directory the flags and the environment give, if any.
    fn pipeline_cache_dir(&self) -> Option<PathBuf> {
        if self.no_pipeline_cache {
            return None;
        }
        if let Some(dir) = &self.pipeline_cache {
            return Some(dir.clone());
        }
        let from_env = |name: &str| std::env::var_os(name).filter(|v| !v.is_empty());
        from_env("XDG_CACHE_HOME")
            .map(PathBuf::from)
            .or_else(|| from_env("HOME").map(|home| PathBuf::from(home).join(".cache")))
            .map(|cache| cache.join("relief"))
    }
}

/// Saves the renderer's pipeline cache for the next run; a failure is only a warning.
pub(crate) fn save_pipeline_cache(renderer: &mut Renderer) {
    if let Err(e) = renderer.save_pipeline_cache() {
        eprintln!("relief: warning: pipeline cache not saved: {e}");
    }
}

#[derive(clap::Args)]
pub(crate) struct SceneArgs {
    /// Model to render: an OBJ (with its MTL), a glTF 2.0 `.gltf` or a `.glb`, told apart by
    /// the file's content. Without it, the built-in default scene (a brick cube).
    pub(crate) model: Option<PathBuf>,
    /// The glTF scene to draw, by index. Default: the file's default scene.
    #[arg(long, value_name = "N")]
    pub(crate) scene: Option<usize>,
    /// Look through the glTF file's camera N (perspective; the aspect ratio is the frame's, and
    /// its field of view replaces --fov). Default: frame the model's bounds, as for an OBJ.
    #[arg(long, value_name = "N", conflicts_with_all = ["eye", "target", "up"])]
    pub(crate) camera: Option<usize>,
    /// Let a glTF file read buffers and images outside its own folder (absolute paths, or
    /// `..` leading out), which is refused by default.
    #[arg(long)]
    pub(crate) allow_outside: bool,
    /// Normal map (tangent space, UNORM) to use instead of the MTL's map_Bump/bump/norm.
    #[arg(long, value_name = "PATH")]
    pub(crate) normal_map: Option<PathBuf>,
    /// Albedo texture (sRGB) to use instead of the MTL's map_Kd.
    #[arg(long, value_name = "PATH")]
    pub(crate) albedo: Option<PathBuf>,
    /// Shade with the interpolated vertex normal (useNormalTexture = 0); same as
    /// `--method fragment`.
    #[arg(long)]
    pub(crate) no_normal_map: bool,
    /// Shading method: vertex (Gouraud), fragment (vertex normal per pixel), tangent (normal
    /// map with vertex tangents, the default), derivative (normal map with a screen-space
    /// frame), geometry (per-pixel, no map: for dense meshes), lesson and lesson-mv (the
    /// lesson's literal listing, with mNormal the inverse transpose or the model-view; kept
    /// to show where it fails, see docs/stability.md).
    #[arg(long, default_value = "tangent", value_name = "METHOD")]
    pub(crate) method: relief::Method,
    /// What the normal map's channels hold: rgb (x, y, z), or rg (x, y; z rebuilt).
    #[arg(long, value_enum, default_value = "rgb")]
    pub(crate) normal_channels: NormalChannelsArg,
    /// Normal map filtering at a distance: off (no mips), renormalized (mips), toksvig (mips
    /// and a specular lobe widened by the averaged normal's length: the stablest, measured).
    #[arg(long, value_enum, default_value = "toksvig")]
    pub(crate) normal_mips: NormalMipsArg,
    /// Normal map green-channel convention.
    #[arg(long, value_enum, value_name = "up|down", default_value = "up")]
    pub(crate) normal_y: NormalYArg,
    /// Camera position, world space. Default: framing the mesh from above, right and front.
    #[arg(long, value_parser = parse_vec3, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub(crate) eye: Option<Vec3>,
    /// Point the camera looks at. Default: the centre of the mesh's bounds.
    #[arg(long, value_parser = parse_vec3, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub(crate) target: Option<Vec3>,
    /// Camera up direction. Default: +Y, or +Z when the camera looks straight along Y.
    #[arg(long, value_parser = parse_vec3, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub(crate) up: Option<Vec3>,
    /// Vertical field of view in degrees, in (0, 180).
    #[arg(
        long,
        value_name = "DEGREES",
        default_value_t = 35.0,
        allow_hyphen_values = true
    )]
    pub(crate) fov: f32,
    /// Largest model file (OBJ, glTF, glb) and glTF buffer read, in MiB.
    #[arg(long, value_name = "MIB", default_value_t = 1024)]
    pub(crate) max_obj_mib: u64,
    /// Largest MTL file read, in MiB.
    #[arg(long, value_name = "MIB", default_value_t = 16)]
    pub(crate) max_mtl_mib: u64,
    /// Largest texture, in MiB: the file, and its decoded texels with their mip chain
    /// (checked from the header, before decoding).
    #[arg(long, value_name = "MIB", default_value_t = 256)]
    pub(crate) max_texture_mib: u64,
    /// Direction towards the one directional light, world space (with --light-color; for
    /// several lights or point lights use --light instead).
    #[arg(long, value_parser = parse_vec3, value_name = "X,Y,Z", allow_hyphen_values = true, default_value = "-0.55,0.75,0.45")]
    pub(crate) light_dir: Vec3,
    /// Colour of the one directional light, linear.
    #[arg(long, value_parser = parse_vec3, value_name = "R,G,B", default_value = "1,1,1")]
    pub(crate) light_color: Vec3,
    /// A light, given once per light (up to 8), replacing the --light-dir one:
    /// `dir:X,Y,Z:R,G,B[:INTENSITY]` (directional, X,Y,Z towards the light) or
    /// `point:X,Y,Z:R,G,B:RANGE[:INTENSITY]` (a point light at X,Y,Z, inverse-square
    /// falloff windowed to zero at RANGE; 0 = no range). Colours linear, intensity default 1.
    #[arg(long, value_parser = parse_light, value_name = "dir:..|point:..", allow_hyphen_values = true, conflicts_with_all = ["light_dir", "light_color"])]
    pub(crate) light: Vec<Light>,
    /// Samples per pixel (1, 2, 4, 8: what the device supports), resolved before the PNG is
    /// written. 1 (the default) matches the goldens exactly; 4 smooths silhouettes.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub(crate) samples: u32,
    /// Ambient light, linear, as a fraction of the albedo.
    #[arg(long, value_name = "FRACTION", default_value_t = 0.08, value_parser = parse_fraction)]
    pub(crate) ambient: f32,
    /// Background colour as sRGB bytes.
    #[arg(long, value_parser = parse_rgb8, value_name = "R,G,B", default_value = "24,26,31")]
    pub(crate) background: [u8; 4],
    #[command(flatten)]
    pub(crate) gpu: DeviceArgs,
}

/// A renderer with the scene loaded, and the frame that shows it.
pub(crate) struct Loaded {
    pub(crate) renderer: Renderer,
    pub(crate) frame: FrameDesc,
    /// The mesh's bounds (min, max), for cameras placed later.
    pub(crate) bounds: (Vec3, Vec3),
}

/// Sets the camera's near and far planes so that the whole of `bounds` lies between them,
/// wherever the camera is.
pub(crate) fn fit_depth_range(camera: &mut relief::Camera, (min, max): (Vec3, Vec3)) {
    let center = (min + max) * 0.5;
    let radius = ((max - min).length() * 0.5).max(1e-3);
    let distance = (camera.eye - center).length();
    camera.far = distance + radius * 1.5;
    camera.near = (distance - radius * 1.5).max(camera.far * 1e-4);
}

/// The view through a glTF camera: its eye, direction and field of view, its near plane,
/// and its far plane (or, for an infinite projection, one behind the whole model).
fn file_view(camera: &relief::scene::ModelCamera, (min, max): (Vec3, Vec3)) -> relief::Camera {
    let eye = camera.eye.as_vec3();
    let forward = camera.forward.as_vec3();
    let center = (min + max) * 0.5;
    let radius = ((max - min).length() * 0.5).max(1e-3);
    let far = camera
        .far
        .unwrap_or((center - eye).length() + radius * 1.5)
        .max(camera.near * 2.0);
    relief::Camera {
        eye,
        target: eye + forward,
        up: camera.up.as_vec3(),
        fov_y_degrees: camera.fov_y_degrees,
        near: camera.near,
        far,
    }
}

/// Loads the model (or the default scene), decodes every texture and makes its mip chains,
/// and only then creates the renderer and uploads the scene in one submission: a bad file
/// fails before Vulkan starts.
pub(crate) fn load_scene(
    args: &SceneArgs,
    width: u32,
    height: u32,
    desc: RendererDesc,
) -> anyhow::Result<Loaded> {
    let limits = relief::scene::InputLimits {
        obj_bytes: args.max_obj_mib.saturating_mul(1 << 20),
        mtl_bytes: args.max_mtl_mib.saturating_mul(1 << 20),
        texture_bytes: args.max_texture_mib.saturating_mul(1 << 20),
    };
    let options = relief::scene::ModelOptions {
        limits,
        scene: args.scene,
        allow_outside: args.allow_outside,
    };
    // The model is read and its textures decoded (with their mip chains) while the device is
    // made: both take a while (the device most, in the driver), and neither needs the other.
    let (read, renderer) = std::thread::scope(|scope| {
        let reader = scope.spawn(|| read_model(args, &options, &limits));
        let renderer = new_renderer(&args.gpu, desc);
        let read = reader
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        (read, renderer)
    });
    crate::timings::mark(
        "loader, instance, device, pipeline layouts, frame slots (model and textures beside them)",
    );
    // The file's error first, as when the two ran one after the other.
    let (model, prepared) = read?;
    let mut renderer = renderer?;
    if args.model.is_none() && (args.scene.is_some() || args.camera.is_some()) {
        bail!("--scene and --camera choose from a glTF file; the default scene has none");
    }
    let file_camera = match args.camera {
        None => None,
        Some(n) => Some(match model.cameras.get(n) {
            Some(Some(camera)) => camera.clone(),
            Some(None) => bail!(
                "camera {n} of the file is orthographic, unusable or not placed in the scene; relief renders perspective cameras"
            ),
            None => bail!("the file has no camera {n} (it has {})", model.cameras.len()),
        }),
    };
    let prepared: Vec<&PreparedMaterial> = prepared.iter().collect();
    let meshes: Vec<&relief::Mesh> = model.meshes.iter().collect();
    let (meshes, materials) = renderer.upload_scene(&meshes, &prepared)?;
    crate::timings::mark("scene uploaded");
    let (min, max) = model.bounds();
    let mut frame = FrameDesc::framing_bounds((min, max), width, height);
    frame.draws = relief::Draw::for_model(&model, &meshes, &materials);
    frame.method = if args.no_normal_map {
        relief::Method::Fragment
    } else {
        args.method
    };
    frame.samples = args.samples;
    frame.background = args.background;
    frame.lights = if args.light.is_empty() {
        vec![Light::directional(args.light_dir, args.light_color)]
    } else {
        args.light.clone()
    };
    frame.ambient = Vec3::splat(args.ambient);
    frame.camera.fov_y_degrees = args.fov;
    if let Some(target) = args.target {
        frame.camera.target = target;
    }
    if let Some(eye) = args.eye {
        frame.camera.eye = eye;
    }
    let forward = (frame.camera.target - frame.camera.eye).normalize_or_zero();
    frame.camera.up = match args.up {
        Some(up) => up,
        // Looking straight down or up the default up vector: take +Z as up instead.
        None if forward.cross(Vec3::Y).length() < 1e-3 => Vec3::Z,
        None => Vec3::Y,
    };
    if args.eye.is_some() || args.target.is_some() {
        // Keep the whole mesh between the planes from wherever the camera now is.
        fit_depth_range(&mut frame.camera, (min, max));
    }
    if let Some(camera) = file_camera {
        frame.camera = file_view(&camera, (min, max));
    }
    Ok(Loaded {
        renderer,
        frame,
        bounds: (min, max),
    })
}

/// The model the flags name (or the default scene), with the flags' texture and normal-map
/// choices applied and every material's textures decoded: its warnings go to stderr.
fn read_model(
    args: &SceneArgs,
    options: &relief::scene::ModelOptions,
    limits: &relief::scene::InputLimits,
) -> anyhow::Result<(relief::scene::Model, Vec<PreparedMaterial>)> {
    let mut model = match &args.model {
        Some(path) => relief::scene::load_model(path, options)?,
        None => relief::scene::Model::from(relief::default_scene()?),
    };
    for warning in &model.warnings {
        eprintln!("relief: warning: {warning}");
    }
    for material in &mut model.materials {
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
    }
    let prepared = model
        .materials
        .iter()
        .map(|m| m.prepare_with(limits))
        .collect::<relief::Result<Vec<PreparedMaterial>>>()?;
    for note in prepared.iter().flat_map(|p| &p.notes) {
        eprintln!("relief: warning: {note}");
    }
    Ok((model, prepared))
}

/// A renderer on the device the flags name, with validation if asked.
pub(crate) fn new_renderer(gpu: &DeviceArgs, desc: RendererDesc) -> anyhow::Result<Renderer> {
    let renderer = Renderer::new(&RendererDesc {
        device: gpu.device.clone().unwrap_or_default(),
        validation: gpu.validate,
        pipeline_cache: gpu.pipeline_cache_dir(),
        ..desc
    })?;
    for note in renderer.notes() {
        eprintln!("relief: warning: {note}");
    }
    Ok(renderer)
}

/// Reports validation messages; an error if there were any.
pub(crate) fn check_validation(log: &relief::ValidationLog) -> anyhow::Result<()> {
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

/// The output must be a PNG; checked before any rendering.
pub(crate) fn png_output(path: &Path) -> anyhow::Result<image::ImageFormat> {
    image::ImageFormat::from_path(path)
        .ok()
        .filter(|f| *f == image::ImageFormat::Png)
        .with_context(|| format!("{}: the output must be a .png file", path.display()))
}

/// Renders the frame, tears the renderer down (so that validation hears about leaks) while
/// the PNG is encoded, and only then writes the PNG.
pub(crate) fn render_and_write(
    mut renderer: Renderer,
    frame: &FrameDesc,
    out: &Path,
    format: image::ImageFormat,
) -> anyhow::Result<()> {
    let log = renderer.validation_log();
    renderer.prepare(frame)?;
    crate::timings::mark("pipelines built");
    let image = renderer.render(frame)?;
    crate::timings::mark("frame rendered and read back");
    let encoded = std::thread::scope(|scope| {
        let encoder = scope.spawn(|| {
            let mut bytes = Vec::new();
            image
                .write_to(&mut std::io::Cursor::new(&mut bytes), format)
                .map(|()| bytes)
        });
        save_pipeline_cache(&mut renderer);
        drop(renderer);
        encoder
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
    });
    crate::timings::mark("pipeline cache saved, renderer torn down (PNG encoded beside them)");
    check_validation(&log)?;
    let encoded = encoded.with_context(|| format!("{}: encoding the PNG", out.display()))?;
    write_atomically(out, |mut file| {
        file.write_all(&encoded)?;
        Ok(())
    })?;
    crate::timings::mark("PNG written and synced");
    out!(
        "wrote {} ({}x{})",
        out.display(),
        image.width(),
        image.height()
    );
    Ok(())
}

/// A temporary file's path beside `name` in `dir`: `.NAME.PID-NANOS.N.tmp`, unique per
/// process, call and time (processes in different containers can share a PID and a
/// directory); `relief capture --resume` sweeps the ones a killed run left.
pub(crate) fn temporary_beside(dir: &Path, name: &std::ffi::OsStr) -> PathBuf {
    static SERIAL: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let serial = SERIAL.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    dir.join(format!(
        ".{}.{}-{nanos:09}.{serial}.tmp",
        name.to_string_lossy(),
        std::process::id()
    ))
}

/// Writes through a temporary file in the same directory, synced, and renames it into place
/// (then syncs the directory), so that a failure never leaves a partial file at `path`.
pub(crate) fn write_atomically(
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
    let temporary = temporary_beside(dir, name);
    let result = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&temporary)
        .map_err(anyhow::Error::from)
        .and_then(|file| {
            write(&file)?;
            file.sync_all()?;
            Ok(())
        })
        .and_then(|()| std::fs::rename(&temporary, path).map_err(anyhow::Error::from))
        .map(|()| {
            // The rename is durable once the directory is; some filesystems cannot sync one.
            if let Ok(dir) = std::fs::File::open(dir) {
                let _ = dir.sync_all();
            }
        });
    if result.is_err() {
        let _ = std::fs::remove_file(&temporary);
    }
    result.with_context(|| format!("writing {}", path.display()))
}

pub(crate) fn progress_bar(length: usize) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(length as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar
}

/// Creates the output directory of a measuring command.
pub(crate) fn create_dir(dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))
}
