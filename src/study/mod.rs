//! The speed/accuracy study: every shading method on analytic surfaces, at rising geometry
//! and normal-map resolution, measured against the exact normal and a converged reference.
//!
//! Ground truth, stated: a pixel's exact normal is the closed-form normal at the surface
//! parameter (x, y) of the fragment drawn there (read from the float position target), taken
//! to view space; the shading normal is read from the float normal target. So the normal error
//! measures shading alone, for every method, whatever its geometry; shape differences are
//! counted apart, as silhouette pixels whose coverage differs from the reference's. The
//! reference image is the geometry method at the densest tessellation, and its convergence is
//! checked by comparing it with half that tessellation.

use crate::Measure as _;
use std::{fmt::Write as _, path::Path, time::Instant};

use glam::Vec3;
use image::RgbaImage;

mod plan;

pub use crate::brdf::Brdf;
use crate::{
    compare,
    error::{Error, Result},
    scene::{analytic::Surface, Camera, Light, MaterialDesc, Mesh, TextureSource},
    Draw, FrameDesc, MeasuredFrame, Method, Renderer,
};
pub use plan::Plan;

/// The CSV header, exactly.
pub const CSV_HEADER: &str = "scene,method,triangles,map_size,gpu_ms,wall_ms,bytes,normal_err_mean_deg,normal_err_p95_deg,normal_err_max_deg,psnr_db,flip_mean,silhouette_px,samples,edge_coverage_err_px,brdf";

/// One configuration: a method on a surface at a tessellation (cells per side; 2·cells²
/// triangles) and, for the normal-mapped methods, a map size.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Config {
    pub scene: Surface,
    pub method: Method,
    pub cells: u32,
    /// Normal map side in texels; 0 for the methods without a map.
    pub map_size: u32,
    /// Samples per pixel (multisampling); 1 everywhere but the study's MSAA rows.
    pub samples: u32,
    /// The BRDF it shades with (the material and lights as [`Brdf::shade`] and
    /// [`Brdf::frame`] make them); the normal error does not depend on it, the time and
    /// the image comparisons do.
    pub brdf: Brdf,
}

impl Config {
    pub fn triangles(&self) -> u64 {
        2 * u64::from(self.cells) * u64::from(self.cells)
    }
}

/// What one configuration measured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row {
    pub config: Config,
    pub gpu_ms: f64,
    pub wall_ms: f64,
    /// Vertex, index and normal-map bytes (with mips) on the GPU.
    pub bytes: u64,
    pub normal_err_mean_deg: f32,
    pub normal_err_p95_deg: f32,
    pub normal_err_max_deg: f32,
    pub psnr_db: f64,
    pub flip_mean: f32,
    /// Pixels whose coverage (majority of the pixel, from the position target) differs from
    /// the reference's.
    pub silhouette_px: usize,
    /// Σ |pixel coverage − the reference's area coverage| over the frame, in pixels: the
    /// reference is the dense geometry at the most samples the device has (the best estimate
    /// of each pixel's true covered fraction), so that what multisampling buys shows.
    pub edge_coverage_err_px: f64,
}

/// The reference's convergence: how much doubling its tessellation changed it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Convergence {
    pub scene: Surface,
    pub brdf: Brdf,
    pub cells_low: u32,
    pub cells_high: u32,
    pub flip_mean: f32,
    pub psnr_db: f64,
    pub normal_err_mean_deg: f32,
}

/// The bound the reference must meet: doubling its tessellation changes it by at most this
/// FLIP mean (a fifth of what the golden test treats as a visible change).
pub const CONVERGENCE_FLIP_BOUND: f32 = 0.01;

/// The study's fixed view: the square seen from the front and above, lit from the upper left.
pub fn frame(width: u32, height: u32) -> FrameDesc {
    FrameDesc {
        tone: Default::default(),
        environment: None,
        width,
        height,
        background: [0, 0, 0, 255],
        camera: Camera {
            eye: Vec3::new(0.0, -2.1, 1.9),
            target: Vec3::new(0.0, 0.05, 0.0),
            up: Vec3::Z,
            fov_y_degrees: 42.0,
            near: 0.5,
            far: 8.0,
        },
        lights: vec![Light::directional(Vec3::new(-0.6, -0.2, 0.75), Vec3::ONE)],
        ambient: Vec3::splat(0.06),
        method: Method::Tangent,
        samples: 1,
        draws: Vec::new(),
    }
}

/// The study's material: a grey, slightly glossy surface with the baked map, if any.
pub fn material(normal_map: Option<TextureSource>) -> MaterialDesc {
    MaterialDesc {
        albedo: None,
        normal_map,
        base_color: [0.7, 0.7, 0.7],
        specular: [0.35, 0.35, 0.35],
        shininess: 40.0,
        ..MaterialDesc::default()
    }
}

/// The mesh and baked map (of `map_bits` bits a channel) a configuration draws.
pub fn build(config: &Config, map_bits: u8) -> (Mesh, Option<TextureSource>) {
    let uses_map = config.method.uses_normal_map();
    let mesh = config.scene.grid(config.cells, uses_map);
    let name = format!("{} normal map {}²", config.scene.name(), config.map_size);
    let map = uses_map.then(|| match map_bits {
        16 => TextureSource::Pixels16 {
            name,
            image: config
                .scene
                .bake_normal_map_16(&mesh, config.cells, config.map_size),
        },
        _ => TextureSource::Pixels {
            name,
            image: config
                .scene
                .bake_normal_map(&mesh, config.cells, config.map_size),
        },
    });
    (mesh, map)
}

fn gpu_bytes(mesh: &Mesh, config: &Config, map_bits: u8) -> u64 {
    let geometry =
        (mesh.vertices.len() * size_of::<crate::scene::Vertex>() + mesh.indices.len() * 4) as u64;
    // Four channels; a full mip chain adds a third.
    let texels = u64::from(config.map_size) * u64::from(config.map_size);
    let texture = if config.method.uses_normal_map() {
        texels * 4 * u64::from(map_bits / 8) * 4 / 3
    } else {
        0
    };
    geometry + texture
}

fn coverage(measured: &MeasuredFrame) -> Vec<bool> {
    measured.positions.iter().map(|p| p[3] > 0.5).collect()
}

/// Angular errors (degrees) of the shading normal against the exact one, per covered pixel.
pub fn normal_errors(scene: Surface, frame: &FrameDesc, measured: &MeasuredFrame) -> Vec<f32> {
    // The study draws every surface where it was modelled (identity model matrix).
    let view = frame.camera.view();
    let normal_matrix = glam::Mat3::from_mat4(view.inverse().transpose());
    measured
        .positions
        .iter()
        .zip(&measured.normals)
        .filter(|(p, _)| p[3] > 0.5)
        .map(|(p, n)| {
            let exact = normal_matrix * scene.normal(p[0], p[1]);
            compare::angle_degrees(Vec3::new(n[0], n[1], n[2]), exact)
        })
        .collect()
}

/// What a configuration is measured against.
pub struct Reference {
    pub color: RgbaImage,
    pub coverage: Vec<bool>,
    /// Covered fraction of each pixel, from the reference drawn with the most samples.
    pub area_coverage: Vec<f32>,
}

/// Draws a configuration once with the float targets, then times `frames` plain frames.
fn draw_and_time(
    renderer: &mut Renderer,
    plan: &Plan,
    config: &Config,
) -> Result<(MeasuredFrame, f64, f64, u64)> {
    let (mesh, map) = build(config, plan.map_bits);
    let bytes = gpu_bytes(&mesh, config, plan.map_bits);
    let mesh_handle = renderer.upload_mesh(&mesh)?;
    let material_handle = match renderer.upload_material(&config.brdf.shade(material(map))) {
        Ok(handle) => handle,
        Err(e) => {
            renderer.destroy_mesh(mesh_handle)?;
            return Err(e);
        }
    };
    let frame = config.brdf.frame(&FrameDesc {
        method: config.method,
        samples: config.samples,
        draws: vec![Draw::new(mesh_handle, material_handle)],
        ..frame(plan.width, plan.height)
    });
    let result = (|| {
        let measured = renderer.render_measured(&frame)?;
        for _ in 0..plan.warmup {
            renderer.render(&frame)?;
        }
        let mut wall = Vec::with_capacity(plan.frames);
        let mut gpu = Vec::with_capacity(plan.frames);
        for _ in 0..plan.frames.max(1) {
            let start = Instant::now();
            renderer.render(&frame)?;
            wall.push(start.elapsed().as_secs_f64() * 1e3);
            gpu.push(renderer.last_gpu_ms().unwrap_or(f64::NAN));
        }
        Ok((measured, median(&mut wall), median(&mut gpu)))
    })();
    renderer.destroy_mesh(mesh_handle)?;
    renderer.destroy_material(material_handle)?;
    let (measured, wall_ms, gpu_ms) = result?;
    Ok((measured, wall_ms, gpu_ms, bytes))
}

/// The median of a set of timings (sorts them).
pub fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    values.get(values.len() / 2).copied().unwrap_or(f64::NAN)
}

/// Renders the reference for a scene under a BRDF and checks its convergence.
///
/// # Errors
/// A failed render.
pub fn reference(
    renderer: &mut Renderer,
    plan: &Plan,
    (scene, brdf): (Surface, Brdf),
) -> Result<(Reference, Convergence)> {
    let config = |cells| Config {
        scene,
        method: Method::Geometry,
        cells,
        map_size: 0,
        samples: 1,
        brdf,
    };
    let high = config(plan.reference_cells);
    let low = config(plan.reference_cells / 2);
    let study_frame = frame(plan.width, plan.height);
    let single = Plan {
        frames: 1,
        warmup: 0,
        ..plan.clone()
    };
    let (high_frame, ..) = draw_and_time(renderer, &single, &high)?;
    let most_samples = renderer
        .supported_sample_counts()
        .into_iter()
        .filter(|&n| n <= 16)
        .max()
        .unwrap_or(1);
    let area = Config {
        samples: most_samples,
        ..high
    };
    let (area_frame, ..) = draw_and_time(renderer, &single, &area)?;
    let (low_frame, ..) = draw_and_time(renderer, &single, &low)?;
    let (mean, ..) = compare::angle_statistics(normal_errors(scene, &study_frame, &low_frame));
    let convergence = Convergence {
        scene,
        brdf,
        cells_low: low.cells,
        cells_high: high.cells,
        flip_mean: compare::flip_mean(&high_frame.color, &low_frame.color)?,
        psnr_db: compare::psnr(&high_frame.color, &low_frame.color)?,
        normal_err_mean_deg: mean,
    };
    Ok((
        Reference {
            coverage: coverage(&high_frame),
            area_coverage: area_frame.positions.iter().map(|p| p[3]).collect(),
            color: high_frame.color,
        },
        convergence,
    ))
}

/// Measures one configuration against a reference.
///
/// # Errors
/// A failed upload or render.
pub fn measure(
    renderer: &mut Renderer,
    plan: &Plan,
    config: &Config,
    reference: &Reference,
) -> Result<Row> {
    let (measured, wall_ms, gpu_ms, bytes) = draw_and_time(renderer, plan, config)?;
    let study_frame = frame(plan.width, plan.height);
    let (mean, p95, max) =
        compare::angle_statistics(normal_errors(config.scene, &study_frame, &measured));
    let silhouette_px = coverage(&measured)
        .iter()
        .zip(&reference.coverage)
        .filter(|(a, b)| a != b)
        .count();
    let edge_coverage_err_px = measured
        .positions
        .iter()
        .zip(&reference.area_coverage)
        .map(|(p, area)| f64::from((p[3] - area).abs()))
        .sum();
    Ok(Row {
        config: *config,
        gpu_ms,
        wall_ms,
        bytes,
        normal_err_mean_deg: mean,
        normal_err_p95_deg: p95,
        normal_err_max_deg: max,
        psnr_db: compare::psnr(&reference.color, &measured.color)?,
        flip_mean: compare::flip_mean(&reference.color, &measured.color)?,
        silhouette_px,
        edge_coverage_err_px,
    })
}

/// The mean normal error of one configuration against the analytic surface, from one
/// frame: what [`measure`] reports as `normal_err_mean_deg`, without the reference the image
/// comparisons need.
///
/// # Errors
/// A failed render.
pub fn mean_normal_error(renderer: &mut Renderer, plan: &Plan, config: &Config) -> Result<f32> {
    let single = Plan {
        frames: 1,
        warmup: 0,
        ..plan.clone()
    };
    let (measured, ..) = draw_and_time(renderer, &single, config)?;
    let study_frame = frame(plan.width, plan.height);
    let (mean, ..) =
        compare::angle_statistics(normal_errors(config.scene, &study_frame, &measured));
    Ok(mean)
}

/// Runs every configuration of the plan; `progress` hears each one as it finishes.
///
/// # Errors
/// A failed render, or a reference that has not converged.
pub fn run(
    renderer: &mut Renderer,
    plan: &Plan,
    mut progress: impl FnMut(&str),
) -> Result<(Vec<Row>, Vec<Convergence>)> {
    let mut rows = Vec::new();
    let mut convergences = Vec::new();
    let configs = plan.configs();
    for (scene, brdf) in plan
        .scenes
        .iter()
        .flat_map(|&scene| plan.brdfs.iter().map(move |&brdf| (scene, brdf)))
    {
        progress(&format!(
            "{} ({}): reference at {}² cells",
            scene.name(),
            brdf.name(),
            plan.reference_cells
        ));
        let (reference, convergence) = reference(renderer, plan, (scene, brdf))?;
        if convergence.flip_mean > CONVERGENCE_FLIP_BOUND {
            return Err(Error::InvalidInput(format!(
                "{} reference ({}) has not converged: {}→{} cells changes FLIP by {:.4} (bound {CONVERGENCE_FLIP_BOUND})",
                scene.name(),
                brdf.name(),
                convergence.cells_low,
                convergence.cells_high,
                convergence.flip_mean
            )));
        }
        convergences.push(convergence);
        for config in configs
            .iter()
            .filter(|c| c.scene == scene && c.brdf == brdf)
        {
            rows.push(measure(renderer, plan, config, &reference)?);
            progress(&format!(
                "{} {} {} tris map {}",
                scene.name(),
                config.method,
                config.triangles(),
                config.map_size
            ));
        }
    }
    Ok((rows, convergences))
}

/// The CSV text: the header, then one line per row.
pub fn csv(rows: &[Row]) -> String {
    let mut text = String::from(CSV_HEADER);
    text.push('\n');
    for r in rows {
        let _ = writeln!(
            text,
            "{},{},{},{},{:.4},{:.4},{},{:.4},{:.4},{:.4},{:.3},{:.5},{},{},{:.2},{}",
            r.config.scene.name(),
            r.config.method,
            r.config.triangles(),
            r.config.map_size,
            r.gpu_ms,
            r.wall_ms,
            r.bytes,
            r.normal_err_mean_deg,
            r.normal_err_p95_deg,
            r.normal_err_max_deg,
            r.psnr_db,
            r.flip_mean,
            r.silhouette_px,
            r.config.samples,
            r.edge_coverage_err_px,
            r.config.brdf.name()
        );
    }
    text
}

/// The cheapest configuration (by wall time per frame) whose mean normal error is at most
/// `max_error_deg`, and the cheapest geometry-only one.
pub fn least_model(
    rows: &[Row],
    scene: Surface,
    max_error_deg: f32,
) -> (Option<&Row>, Option<&Row>) {
    let meeting = || {
        rows.iter().filter(move |r| {
            r.config.scene == scene
                && r.config.brdf == Brdf::BlinnPhong
                && r.config.samples == 1
                && r.normal_err_mean_deg <= max_error_deg
        })
    };
    let cheapest = |a: &&Row, b: &&Row| a.wall_ms.total_cmp(&b.wall_ms).then(a.bytes.cmp(&b.bytes));
    let any = meeting().min_by(cheapest);
    let geometry = meeting()
        .filter(|r| r.config.method == Method::Geometry)
        .min_by(cheapest);
    (any, geometry)
}

/// Writes `text` to `dir/name`.
///
/// # Errors
/// The file cannot be written.
pub fn write_text(dir: &Path, name: &str, text: &str) -> Result<()> {
    let path = dir.join(name);
    std::fs::write(&path, text).map_err(|cause| Error::Output {
        path,
        message: cause.to_string(),
    })
}
