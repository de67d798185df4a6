//! Loading a scene onto a renderer: the model read and its textures decoded beside the
//! device's start, the scene uploaded, the frame that shows it placed; the renderer made,
//! its validation checked and its pipeline cache saved.

use anyhow::bail;
use glam::Vec3;
use relief::{FrameDesc, Light, NormalY, PreparedMaterial, Renderer, RendererDesc};

use super::{DeviceArgs, NormalChannelsArg, NormalMipsArg, NormalYArg, SceneArgs};

/// Saves the renderer's pipeline cache for the next run; a failure is only a warning.
pub(crate) fn save_pipeline_cache(renderer: &mut Renderer) {
    if let Err(e) = renderer.save_pipeline_cache() {
        eprintln!("relief: warning: pipeline cache not saved: {e}");
    }
}

/// A renderer with the scene loaded, and the frame that shows it.
pub(crate) struct Loaded {
    pub(crate) renderer: Renderer,
    pub(crate) frame: FrameDesc,
    /// The mesh's bounds (min, max), for cameras placed later.
    pub(crate) bounds: (Vec3, Vec3),
    /// Which draws' triangles were put in overdraw order, and their depth complexity.
    pub(crate) triangle_order: String,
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
    let (read, mut renderer) = read_beside_device(args, desc)?;
    let ReadScene {
        model,
        prepared,
        triangle_order,
        environment,
    } = read;
    let file_camera = file_camera(args, &model)?;
    let prepared: Vec<&PreparedMaterial> = prepared.iter().collect();
    let meshes: Vec<&relief::Mesh> = model.meshes.iter().collect();
    let (meshes, materials) = renderer.upload_scene(&meshes, &prepared)?;
    crate::timings::mark("scene uploaded");
    let (min, max) = model.bounds();
    let mut frame = FrameDesc::framing_bounds((min, max), width, height);
    frame.draws = relief::Draw::for_model(&model, &meshes, &materials);
    // The shading the model took (`--shading auto`: as its file asks).
    let pbr = model.materials.iter().any(|m| m.pbr.is_some());
    apply_shading_flags(args, &mut frame, &model.lights, pbr);
    // A PBR frame is lit by the built-in studio unless --environment names another (or none).
    let environment = match environment {
        None if pbr && args.environment.is_none() => Some(super::environment::studio(args)?),
        chosen => chosen,
    };
    let environment = environment
        .map(|read| super::environment::prefiltered(read, &mut renderer))
        .transpose()?;
    if args.background == super::Background::Environment && environment.is_none() {
        bail!(
            "--background environment shows the frame's environment: this frame has none \
             (it is shaded with Blinn-Phong, or --environment none)"
        );
    }
    if let Some(environment) = environment {
        if !pbr {
            bail!(
                "--environment lights PBR materials; this model is shaded with Blinn-Phong \
                 (--shading pbr shades it with PBR)"
            );
        }
        // As the Khronos sample viewer: image-based light and the file's own lights, no
        // default light.
        if !explicit_lights(args) && model.lights.is_empty() {
            frame.lights.clear();
        }
        let handle = renderer.upload_environment(&environment)?;
        frame.environment = Some(relief::EnvironmentLight {
            environment: handle,
            intensity: args.environment_intensity,
            rotation: args.environment_rotation.to_radians(),
            background: args.background == super::Background::Environment,
        });
        crate::timings::mark("environment uploaded");
    }
    place_camera(args, &mut frame.camera, (min, max), file_camera);
    Ok(Loaded {
        renderer,
        frame,
        bounds: (min, max),
        triangle_order,
    })
}

/// What ordering for overdraw did, for `relief bench`: e.g. "overdraw order for 1 of 1
/// draws (meshoptimizer's overdraw 3.01 → 1.00)".
fn triangle_order(
    order: relief::scene::TriangleOrder,
    done: &[relief::scene::Reordered],
) -> String {
    if order == relief::scene::TriangleOrder::File {
        return "the file's order (--triangle-order file)".into();
    }
    let kept = done.iter().filter(|r| r.kept).count();
    let mut figures: Vec<String> = done
        .iter()
        .map(|r| format!("{:.2} → {:.2}", r.overdraw_before, r.overdraw_after))
        .collect();
    // A file of many materials: the first few, and how many more, on one line.
    const SHOWN: usize = 8;
    if figures.len() > SHOWN {
        let more = figures.len() - SHOWN;
        figures.truncate(SHOWN);
        figures.push(format!("… and {more} more"));
    }
    let what = match kept {
        0 => "the file's order".to_owned(),
        n => format!("overdraw order for {n} of {} draws", done.len()),
    };
    format!(
        "{what} (meshoptimizer's overdraw, file → overdraw order: {}; kept at or below {}×)",
        figures.join(", "),
        relief::scene::OVERDRAW_KEPT_AT_MOST
    )
}

/// What is read from files while the device starts.
struct ReadScene {
    model: relief::scene::Model,
    prepared: Vec<PreparedMaterial>,
    /// `triangle_order`'s report.
    triangle_order: String,
    environment: Option<super::environment::ReadEnvironment>,
}

/// The model read and its materials prepared, and the environment read and prefiltered, on
/// threads while the renderer starts; the model's error first.
fn read_beside_device(
    args: &SceneArgs,
    desc: RendererDesc,
) -> anyhow::Result<(ReadScene, Renderer)> {
    let limits = relief::scene::InputLimits {
        obj_bytes: args.max_obj_mib.saturating_mul(1 << 20),
        mtl_bytes: args.max_mtl_mib.saturating_mul(1 << 20),
        texture_bytes: args.max_texture_mib.saturating_mul(1 << 20),
    };
    let options = relief::scene::ModelOptions {
        limits,
        scene: args.scene,
        allow_outside: args.allow_outside,
        // Ordered below, where what was measured can be reported.
        triangle_order: relief::scene::TriangleOrder::File,
        shading: shading(args),
    };
    // The model is read and its textures decoded (with their mip chains) while the device is
    // made: both take a while (the device most, in the driver), and neither needs the other.
    let (read, environment, renderer) = std::thread::scope(|scope| {
        let reader = scope.spawn(|| read_model(args, &options, &limits));
        let environment = scope.spawn(|| super::environment::read_environment(args, &limits));
        let renderer = new_renderer(&args.gpu, desc);
        let read = reader
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        let environment = environment
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        (read, environment, renderer)
    });
    crate::timings::mark(
        "loader, instance, device, pipeline layouts, frame slots (model and textures beside them)",
    );
    // The file's error first, as when the two ran one after the other.
    let (model, prepared, order) = read?;
    let environment = environment?;
    let renderer = renderer?;
    let read = ReadScene {
        model,
        prepared,
        triangle_order: order,
        environment,
    };
    Ok((read, renderer))
}

/// The file's camera `--camera` names, if any; an error if it names none usable.
fn file_camera(
    args: &SceneArgs,
    model: &relief::scene::Model,
) -> anyhow::Result<Option<relief::scene::ModelCamera>> {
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
    Ok(file_camera)
}

/// The flags' shading method, samples, background, lights and ambient. The lights are the
/// `--light` flags, else the file's own (glTF's KHR_lights_punctual, the first 8), else the
/// one `--light-dir` light.
fn apply_shading_flags(args: &SceneArgs, frame: &mut FrameDesc, file_lights: &[Light], pbr: bool) {
    frame.method = if args.no_normal_map {
        relief::Method::Fragment
    } else {
        args.method
    };
    frame.samples = args.samples;
    if let super::Background::Color(color) = args.background {
        frame.background = color;
    }
    frame.tone = args.tone(pbr);
    let explicit = explicit_lights(args);
    frame.lights = if !explicit && !file_lights.is_empty() {
        if file_lights.len() > relief::scene::MAX_LIGHTS {
            eprintln!(
                "relief: warning: the file has {} lights; relief draws the first {}",
                file_lights.len(),
                relief::scene::MAX_LIGHTS
            );
        }
        file_lights
            .iter()
            .take(relief::scene::MAX_LIGHTS)
            .copied()
            .collect()
    } else if args.light.is_empty() {
        let mut light = Light::directional(
            args.light_dir
                .unwrap_or(relief::scene::DEFAULT_LIGHT_DIRECTION),
            args.light_color.unwrap_or(Vec3::ONE),
        );
        if pbr {
            // glTF's units: a white Lambert surface facing a light of 1 lux shows 1/π.
            light.intensity = std::f32::consts::PI;
        }
        vec![light]
    } else {
        args.light.clone()
    };
    frame.ambient = Vec3::splat(args.ambient);
}

/// Whether the flags name lights (--light, --light-dir, --light-color).
fn explicit_lights(args: &SceneArgs) -> bool {
    args.light_dir.is_some() || args.light_color.is_some() || !args.light.is_empty()
}

/// The flags' field of view, eye, target and up over the framing camera, or the file's
/// camera in its place.
fn place_camera(
    args: &SceneArgs,
    camera: &mut relief::Camera,
    (min, max): (Vec3, Vec3),
    file_camera: Option<relief::scene::ModelCamera>,
) {
    camera.fov_y_degrees = args.fov;
    if let Some(target) = args.target {
        camera.target = target;
    }
    if let Some(eye) = args.eye {
        camera.eye = eye;
    }
    let forward = (camera.target - camera.eye).normalize_or_zero();
    camera.up = match args.up {
        Some(up) => up,
        // Looking straight down or up the default up vector: take +Z as up instead.
        None if forward.cross(Vec3::Y).length() < 1e-3 => Vec3::Z,
        None => Vec3::Y,
    };
    if args.eye.is_some() || args.target.is_some() {
        // Keep the whole mesh between the planes from wherever the camera now is.
        fit_depth_range(camera, (min, max));
    }
    if let Some(file_camera) = file_camera {
        *camera = file_view(&file_camera, (min, max));
    }
}

/// The shading the flags ask for: `auto` is Blinn-Phong for the vertex method, whose
/// Gouraud sums only Blinn-Phong has.
fn shading(args: &SceneArgs) -> relief::scene::Shading {
    match args.shading {
        super::ShadingArg::Auto if args.method == relief::Method::Vertex => {
            relief::scene::Shading::BlinnPhong
        }
        chosen => chosen.into(),
    }
}

/// The model the flags name (or the default scene), with the flags' texture and normal-map
/// choices applied and every material's textures decoded: its warnings go to stderr.
fn read_model(
    args: &SceneArgs,
    options: &relief::scene::ModelOptions,
    limits: &relief::scene::InputLimits,
) -> anyhow::Result<(relief::scene::Model, Vec<PreparedMaterial>, String)> {
    let mut model = match &args.model {
        Some(path) => relief::scene::load_model(path, options)?,
        None => relief::scene::Model::from(relief::default_scene()?),
    };
    // The built-in scene is not read through the loader: shade it as asked here.
    model.apply_shading(shading(args));
    let order = args.triangle_order.into();
    let order = triangle_order(order, &model.order_for_overdraw(order));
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
    Ok((model, prepared, order))
}

/// A renderer on the device the flags name, with validation if asked.
pub(crate) fn new_renderer(gpu: &DeviceArgs, desc: RendererDesc) -> anyhow::Result<Renderer> {
    let renderer = Renderer::new(&RendererDesc {
        device: gpu.device.clone().unwrap_or_default(),
        validation: gpu.validate,
        pipeline_cache: gpu.pipeline_cache_dir(),
        ..desc
    })?;
    super::cpu_caps::check_device(renderer.device_info())?;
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
