//! The measuring subcommands: `bench`, `study`, `stability`, and `render --max-error`.

use std::{path::Path, time::Instant};

use anyhow::{bail, Context as _};
use relief::{FrameDesc, Renderer};

use crate::{
    check_validation, load_scene, new_renderer, png_output, render_and_write, BenchArgs, Loaded,
    RenderArgs, StabilityArgs, StudyArgs,
};

pub(crate) fn time_frames(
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

pub(crate) fn print_timing(label: &str, times: &mut [f64]) -> f64 {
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
pub(crate) fn compare_variants(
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

pub(crate) fn bench(args: &BenchArgs) -> anyhow::Result<()> {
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

pub(crate) fn progress_bar(length: usize) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(length as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar
}

pub(crate) fn study(args: &StudyArgs) -> anyhow::Result<()> {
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

pub(crate) fn render_least_model(args: &RenderArgs, max_error: f32) -> anyhow::Result<()> {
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

pub(crate) fn stability(args: &StabilityArgs) -> anyhow::Result<()> {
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

pub(crate) fn study_write(dir: &Path, name: &str, text: &str) -> anyhow::Result<()> {
    Ok(relief::study::write_text(dir, name, text)?)
}
