//! `relief render`: one frame of a model (or the default scene) to a PNG, or with
//! `--max-error` the least model of the study's surface that meets an accuracy.

use std::path::PathBuf;

use anyhow::bail;
use relief::{Draw, FrameDesc, RendererDesc};

use crate::scene_args::{
    load_scene, new_renderer, parse_size, png_output, progress_bar, render_and_write, Loaded,
    SceneArgs, Size,
};

#[derive(clap::Args)]
pub(crate) struct RenderArgs {
    #[command(flatten)]
    pub(crate) scene: SceneArgs,
    /// Frame size.
    #[arg(long, value_parser = parse_size, value_name = "WxH", default_value = "512x512", allow_hyphen_values = true)]
    pub(crate) size: Size,
    /// Output PNG. Written whole or not at all.
    #[arg(long, short, value_name = "PATH", default_value = "frame.png")]
    pub(crate) out: PathBuf,
    /// Instead of MODEL: on the analytic "bumps" surface, measure the study's configurations,
    /// pick the cheapest (frame time) whose mean normal error is at most DEG, render it, and
    /// say what it chose and what geometry alone would cost.
    #[arg(
        long,
        value_name = "DEG",
        conflicts_with = "model",
        allow_hyphen_values = true
    )]
    pub(crate) max_error: Option<f32>,
}

pub(crate) fn run(args: &RenderArgs) -> anyhow::Result<()> {
    if let Some(max_error) = args.max_error {
        return render_least_model(args, max_error);
    }
    let format = png_output(&args.out)?;
    let Loaded {
        renderer, frame, ..
    } = load_scene(
        &args.scene,
        args.size.width,
        args.size.height,
        RendererDesc::default(),
    )?;
    render_and_write(renderer, &frame, &args.out, format)
}

/// Measures the plan's densest configuration of each method first (the most accurate it
/// can draw: errors fall with triangles and map size) and refuses a target below all of
/// them, naming the best, before the whole sweep runs.
fn refuse_unreachable(
    renderer: &mut relief::Renderer,
    plan: &relief::study::Plan,
    max_error: f32,
) -> anyhow::Result<()> {
    use relief::study;
    let densest = |sizes: &[u32]| sizes.iter().copied().max().into_iter().collect::<Vec<_>>();
    let ceiling = study::Plan {
        geometry_cells: densest(&plan.geometry_cells),
        base_cells: densest(&plan.base_cells),
        map_sizes: densest(&plan.map_sizes),
        msaa_samples: Vec::new(),
        ..plan.clone()
    };
    let mut best = f32::MAX;
    for config in ceiling.configs() {
        best = best.min(study::mean_normal_error(renderer, &ceiling, &config)?);
    }
    if max_error < best {
        bail!(
            "--max-error {max_error}° cannot be reached: the most accurate configurations \
             relief draws (the densest mesh and the largest map of each method) reach {best:.4}° \
             at best"
        );
    }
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
    let mut renderer = new_renderer(&args.scene.gpu, RendererDesc::default())?;
    refuse_unreachable(&mut renderer, &plan, max_error)?;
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
        draws: vec![Draw::new(mesh, material)],
        samples: args.scene.samples,
        ..study::frame(args.size.width, args.size.height)
    };
    render_and_write(renderer, &frame, &args.out, format)
}
