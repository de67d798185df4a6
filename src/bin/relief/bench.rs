//! `relief bench`: frame times (median over repeated frames, interleaved where two setups
//! are compared, so that machine noise falls on both alike).

use relief::Measure as _;
use std::{collections::VecDeque, time::Instant};

use anyhow::{bail, Context as _};
use glam::{DMat4, DVec3};
use relief::{study::median, Draw, FrameDesc, Pending, Renderer, RendererDesc};

use crate::scene_args::{check_validation, load_scene, parse_size, Loaded, SceneArgs, Size};

#[derive(clap::Args)]
pub(crate) struct BenchArgs {
    #[command(flatten)]
    pub(crate) scene: SceneArgs,
    /// Frame sizes to time, comma-separated.
    #[arg(long, value_parser = parse_size, value_delimiter = ',', value_name = "WxH,...", default_value = "512x512,1024x1024")]
    pub(crate) sizes: Vec<Size>,
    /// Timed frames per size.
    #[arg(long, default_value_t = 200)]
    pub(crate) frames: usize,
    /// Untimed frames first, per size.
    #[arg(long, default_value_t = 20)]
    pub(crate) warmup: usize,
    /// Also time the tangent method's own pipeline (method compiled in as a constant, what
    /// relief uses) against the one pipeline that reads the method from a uniform, interleaved
    /// in blocks of 10 frames, and print both medians and their ratio.
    #[arg(long)]
    pub(crate) compare_variants: bool,
    /// Also time frames with a depth pre-pass against frames without it (the default),
    /// interleaved in blocks of 10 frames, and print both medians and their ratio.
    #[arg(long)]
    pub(crate) compare_prepass: bool,
    /// Also time frames with closed meshes' inward faces culled (the default) against
    /// every mesh double-sided, interleaved in blocks of 10 frames.
    #[arg(long)]
    pub(crate) compare_cull: bool,
    /// Also time frames whose draws go nearest first where that cannot change the picture
    /// (the default) against the frame's order, interleaved in blocks of 10 frames.
    #[arg(long)]
    pub(crate) compare_draw_order: bool,
    /// Also time frames whose open meshes draw their faces towards the camera first against
    /// one draw culling nothing (the default), interleaved in blocks of 10 frames.
    #[arg(long)]
    pub(crate) compare_fronts_first: bool,
    /// Also time frames of one convex mesh without the depth test (the default) against
    /// with it, interleaved in blocks of 10 frames.
    #[arg(long)]
    pub(crate) compare_depth: bool,
    /// Also time frames read by the host straight from their colour targets (the default,
    /// on a CPU device) against frames copied into a readback buffer first, interleaved in
    /// blocks of 10 frames.
    #[arg(long)]
    pub(crate) compare_readback: bool,
    /// Instead: frames of N copies of the scene on a grid (one draw each, own model matrix),
    /// for each N given, at the first size; prints ms per frame and ms per 1,000 draws
    /// above the 1-draw frame. Interleaved in blocks of 10 frames.
    #[arg(long, value_delimiter = ',', value_name = "N,...")]
    pub(crate) draws: Vec<usize>,
    /// Instead: throughput with N frames in flight (submit without waiting, wait for the
    /// oldest when N are pending), for each N given and each size; prints frames per second
    /// beside the GPU time of a frame from timestamp queries. Interleaved in blocks.
    #[arg(long, value_delimiter = ',', value_name = "N,...")]
    pub(crate) in_flight: Vec<usize>,
    /// Instead: frame time with each sample count given (e.g. 1,4), interleaved in blocks of
    /// 10 frames, at every size.
    #[arg(long, value_delimiter = ',', value_name = "N,...")]
    pub(crate) compare_samples: Vec<u32>,
    /// Instead: OBJ load time (parse, normals, tangents, welding; no device) against size for
    /// shapes that once made loading quadratic (identical triangles, triangles sharing one
    /// edge, one polygon of many corners) and a plain grid, at each triangle count given.
    #[arg(long, value_delimiter = ',', value_name = "TRIANGLES,...")]
    pub(crate) load: Vec<usize>,
}

fn time_frames(
    renderer: &mut Renderer,
    frame: &FrameDesc,
    count: usize,
) -> relief::Result<Vec<f64>> {
    // One image for every frame, as an engine or a capture loop keeps one (and as the wgpu
    // peer reuses its Vec): the readback fills it instead of faulting in fresh pages.
    let mut image = image::RgbaImage::default();
    (0..count)
        .map(|_| {
            let start = Instant::now();
            renderer
                .render_into(frame, &mut image)
                .map(|()| start.elapsed().as_secs_f64() * 1e3)
        })
        .collect()
}

fn print_header() {
    out!(
        "{:>22} {:>7} {:>10} {:>10} {:>10} {:>10}",
        "setup",
        "frames",
        "median ms",
        "p10 ms",
        "p90 ms",
        "fps"
    );
}

fn print_timing(label: &str, times: &mut [f64]) -> f64 {
    times.sort_by(f64::total_cmp);
    let at = |q: f64| times[((times.len() - 1) as f64 * q).round() as usize];
    out!(
        "{:>22} {:>7} {:>10.3} {:>10.3} {:>10.3} {:>10.1}",
        label,
        times.len(),
        at(0.5),
        at(0.1),
        at(0.9),
        1e3 / at(0.5)
    );
    at(0.5)
}

/// Times several setups of one renderer side by side: `warmup` frames of each, then blocks of
/// 10 frames of each in turn. `setup(i)` prepares the renderer and returns setup i's frame.
fn interleaved(
    renderer: &mut Renderer,
    setups: usize,
    args: &BenchArgs,
    mut setup: impl FnMut(&mut Renderer, usize) -> FrameDesc,
) -> relief::Result<Vec<Vec<f64>>> {
    let mut times = vec![Vec::new(); setups];
    for i in 0..setups {
        let frame = setup(renderer, i);
        time_frames(renderer, &frame, args.warmup)?;
    }
    for _ in 0..args.frames.div_ceil(10) {
        for (i, t) in times.iter_mut().enumerate() {
            let frame = setup(renderer, i);
            t.extend(time_frames(renderer, &frame, 10)?);
        }
    }
    Ok(times)
}

pub(crate) fn run(args: &BenchArgs) -> anyhow::Result<()> {
    if args.frames == 0 {
        bail!("--frames must be at least 1");
    }
    let first = *args.sizes.first().context("--sizes is empty")?;
    if !args.load.is_empty() {
        return bench_load(&args.load);
    }
    if !args.in_flight.is_empty() {
        return bench_in_flight(args);
    }
    let Loaded {
        mut renderer,
        mut frame,
        triangle_order,
        ..
    } = load_scene(
        &args.scene,
        first.width,
        first.height,
        RendererDesc::default(),
    )?;
    let log = renderer.validation_log();
    out!(
        "device: {} ({})",
        renderer.device_info().name,
        renderer.device_info().driver
    );
    out!("frame = record + submit + fence wait + copy of the readback into host memory");
    print_header();
    if !args.draws.is_empty() {
        bench_draws(&mut renderer, &frame, args)?;
    } else if !args.compare_samples.is_empty() {
        bench_samples(&mut renderer, &mut frame, args)?;
    } else {
        bench_sizes(&mut renderer, &mut frame, args)?;
        if let Some(path) = renderer.last_frame_path() {
            out!("path: {path}");
        }
        out!("triangle order: {triangle_order}");
        if args.compare_variants {
            compare_variants(&mut renderer, &mut frame, args)?;
        }
        compare_toggles(&mut renderer, &mut frame, args)?;
    }
    drop(renderer);
    check_validation(&log)
}

/// `--compare-samples`: each sample count against the first, interleaved, at every size.
fn bench_samples(
    renderer: &mut Renderer,
    frame: &mut FrameDesc,
    args: &BenchArgs,
) -> anyhow::Result<()> {
    for size in &args.sizes {
        frame.width = size.width;
        frame.height = size.height;
        let counts = &args.compare_samples;
        let mut times = interleaved(renderer, counts.len(), args, |_, i| FrameDesc {
            samples: counts[i],
            ..frame.clone()
        })?;
        let label = format!("{}x{}", size.width, size.height);
        let medians: Vec<f64> = times
            .iter_mut()
            .zip(counts)
            .map(|(t, n)| print_timing(&format!("{label} {n} samples"), t))
            .collect();
        for (n, m) in counts.iter().zip(&medians).skip(1) {
            out!(
                "{label}: {n} samples / {} = {:.3}",
                counts[0],
                m / medians[0]
            );
        }
    }
    Ok(())
}

/// The plain bench: the frame time at every size, beside the GPU time where the device has
/// timestamps.
fn bench_sizes(
    renderer: &mut Renderer,
    frame: &mut FrameDesc,
    args: &BenchArgs,
) -> anyhow::Result<()> {
    for size in &args.sizes {
        frame.width = size.width;
        frame.height = size.height;
        time_frames(renderer, frame, args.warmup)?;
        let mut times = Vec::with_capacity(args.frames);
        let mut gpu = Vec::with_capacity(args.frames);
        for _ in 0..args.frames {
            let start = Instant::now();
            renderer.render(frame)?;
            times.push(start.elapsed().as_secs_f64() * 1e3);
            gpu.extend(renderer.last_gpu_ms());
        }
        let label = format!("{}x{}", size.width, size.height);
        let wall = print_timing(&label, &mut times);
        // How close each frame is to the driver's floor: the GPU time of its clear and
        // draws (timestamp queries) against the whole frame as the caller sees it.
        if !gpu.is_empty() {
            let gpu_median = median(&mut gpu);
            out!(
                "{label:>22}: GPU {gpu_median:.3} ms (timestamps, median), frame / GPU = {:.2}",
                wall / gpu_median
            );
        }
    }
    Ok(())
}

/// Each renderer toggle asked for (`--compare-prepass`, `--compare-depth`,
/// `--compare-readback`, `--compare-cull`, `--compare-draw-order`,
/// `--compare-fronts-first`), on against off.
fn compare_toggles(
    renderer: &mut Renderer,
    frame: &mut FrameDesc,
    args: &BenchArgs,
) -> anyhow::Result<()> {
    // Each renderer toggle asked for, with what it is called and its default.
    let toggles: [(bool, &str, Toggle); 6] = [
        (
            args.compare_prepass,
            "depth pre-pass",
            (Renderer::use_depth_prepass, false),
        ),
        (
            args.compare_depth,
            "convex mesh without the depth test",
            (Renderer::use_convex_without_depth, true),
        ),
        (
            args.compare_readback,
            "targets read in place",
            (Renderer::read_targets_in_place, true),
        ),
        (
            args.compare_cull,
            "closed-mesh culling",
            (Renderer::use_closed_mesh_culling, true),
        ),
        (
            args.compare_draw_order,
            "draws nearest first",
            (Renderer::use_front_to_back_draws, true),
        ),
        (
            args.compare_fronts_first,
            "open meshes' front faces first",
            (Renderer::use_fronts_first, false),
        ),
    ];
    for (asked, what, toggle) in toggles {
        if asked {
            compare_toggle(renderer, frame, args, what, toggle)?;
        }
    }
    Ok(())
}

/// Uniform against compiled-in method, side by side in one run.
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
        let mut times = interleaved(renderer, 2, args, |renderer, i| {
            renderer.use_uniform_method_pipeline(i == 0);
            frame.clone()
        })?;
        renderer.use_uniform_method_pipeline(false);
        let label = format!("{}x{}", size.width, size.height);
        let u = print_timing(&format!("{label} uniform"), &mut times[0]);
        let f = print_timing(&format!("{label} constant"), &mut times[1]);
        out!("{label}: constant / uniform = {:.3}", f / u);
    }
    Ok(())
}

/// A renderer setting's setter and its default.
type Toggle = (fn(&mut Renderer, bool), bool);

/// A renderer toggle on against off, side by side in one run; the toggle is set back to its
/// default afterwards.
fn compare_toggle(
    renderer: &mut Renderer,
    frame: &mut FrameDesc,
    args: &BenchArgs,
    what: &str,
    (toggle, default_on): Toggle,
) -> anyhow::Result<()> {
    out!("{what} on against off (blocks of 10, interleaved)");
    for size in &args.sizes {
        frame.width = size.width;
        frame.height = size.height;
        let mut times = interleaved(renderer, 2, args, |renderer, i| {
            toggle(renderer, i == 0);
            frame.clone()
        })?;
        toggle(renderer, default_on);
        let label = format!("{}x{}", size.width, size.height);
        let on = print_timing(&format!("{label} {what} on"), &mut times[0]);
        let off = print_timing(&format!("{label} {what} off"), &mut times[1]);
        out!("{label}: on / off = {:.3}", on / off);
    }
    Ok(())
}

/// `count` copies of the frame's draws on a square grid in the frame's view, each scaled to
/// its cell: one draw each, with its own model matrix.
fn grid_of_draws(frame: &FrameDesc, count: usize) -> Vec<Draw> {
    let side = (count as f64).sqrt().ceil().max(1.0);
    let camera = &frame.camera;
    let center = camera.target.as_dvec3();
    let forward = (center - camera.eye.as_dvec3()).normalize();
    let right = forward.cross(camera.up.as_dvec3()).normalize();
    let up = right.cross(forward);
    let scale = 1.0 / side;
    (0..count)
        .flat_map(|i| {
            let (x, y) = ((i as f64 % side), (i as f64 / side).floor());
            let offset = (x + 0.5 - side * 0.5) * scale * 2.0 * right
                + (y + 0.5 - side * 0.5) * scale * 2.0 * up;
            let model = DMat4::from_translation(center + offset)
                * DMat4::from_scale(DVec3::splat(scale))
                * DMat4::from_translation(-center);
            frame.draws.iter().map(move |d| Draw {
                model: model * d.model,
                ..d.clone()
            })
        })
        .collect()
}

fn bench_draws(renderer: &mut Renderer, frame: &FrameDesc, args: &BenchArgs) -> anyhow::Result<()> {
    let frames: Vec<FrameDesc> = args
        .draws
        .iter()
        .map(|&n| FrameDesc {
            draws: grid_of_draws(frame, n),
            ..frame.clone()
        })
        .collect();
    let mut times = interleaved(renderer, frames.len(), args, |_, i| frames[i].clone())?;
    let size = format!("{}x{}", frame.width, frame.height);
    let medians: Vec<f64> = times
        .iter_mut()
        .zip(&frames)
        .map(|(t, f)| print_timing(&format!("{size} {} draws", f.draws.len()), t))
        .collect();
    let (base_draws, base_ms) = (frames[0].draws.len(), medians[0]);
    for (f, m) in frames.iter().zip(&medians).skip(1) {
        let extra = f.draws.len().saturating_sub(base_draws);
        if extra > 0 {
            out!(
                "{} draws: {:.3} ms per 1,000 draws above the {base_draws}-draw frame",
                f.draws.len(),
                (m - base_ms) / extra as f64 * 1000.0
            );
        }
    }
    Ok(())
}

/// Frames through `submit`, keeping `slots` in flight; returns (frame wall times as the
/// interval between completed frames, GPU times).
fn pipelined(
    renderer: &mut Renderer,
    frame: &FrameDesc,
    frames: usize,
) -> relief::Result<(f64, Vec<f64>)> {
    let slots = renderer.frames_in_flight();
    let mut pending: VecDeque<Pending> = VecDeque::with_capacity(slots);
    let mut gpu = Vec::with_capacity(frames);
    let start = Instant::now();
    for _ in 0..frames {
        if pending.len() == slots {
            let oldest = pending.pop_front().expect("slots > 0");
            renderer.wait(oldest)?;
            gpu.extend(renderer.last_gpu_ms());
        }
        pending.push_back(renderer.submit(frame)?);
    }
    while let Some(oldest) = pending.pop_front() {
        renderer.wait(oldest)?;
        gpu.extend(renderer.last_gpu_ms());
    }
    Ok((start.elapsed().as_secs_f64() * 1e3, gpu))
}

fn bench_in_flight(args: &BenchArgs) -> anyhow::Result<()> {
    let first = args.sizes[0];
    let mut loaded = Vec::new();
    for &slots in &args.in_flight {
        let desc = RendererDesc {
            frames_in_flight: slots,
            ..RendererDesc::default()
        };
        loaded.push(load_scene(&args.scene, first.width, first.height, desc)?);
    }
    let logs: Vec<_> = loaded.iter().map(|l| l.renderer.validation_log()).collect();
    out!(
        "device: {} ({})",
        loaded[0].renderer.device_info().name,
        loaded[0].renderer.device_info().driver
    );
    out!("frames through submit/wait, N in flight; blocks of 20 frames, interleaved between N");
    out!(
        "{:>11} {:>4} {:>8} {:>14} {:>13} {:>15}",
        "size",
        "N",
        "fps",
        "ms per frame",
        "GPU ms (p50)",
        "frame / GPU"
    );
    for size in &args.sizes {
        let block = 20;
        let blocks = args.frames.div_ceil(block).max(1);
        let mut wall = vec![0.0; loaded.len()];
        let mut gpu: Vec<Vec<f64>> = vec![Vec::new(); loaded.len()];
        for l in &mut loaded {
            l.frame.width = size.width;
            l.frame.height = size.height;
            pipelined(&mut l.renderer, &l.frame, args.warmup.max(1))?;
        }
        for _ in 0..blocks {
            for (i, l) in loaded.iter_mut().enumerate() {
                let (ms, g) = pipelined(&mut l.renderer, &l.frame, block)?;
                wall[i] += ms;
                gpu[i].extend(g);
            }
        }
        for (i, l) in loaded.iter().enumerate() {
            let per_frame = wall[i] / (blocks * block) as f64;
            let gpu_ms = median(&mut gpu[i]);
            out!(
                "{:>11} {:>4} {:>8.1} {:>14.3} {:>13.3} {:>15.2}",
                format!("{}x{}", size.width, size.height),
                l.renderer.frames_in_flight(),
                1e3 / per_frame,
                per_frame,
                gpu_ms,
                per_frame / gpu_ms
            );
        }
    }
    drop(loaded);
    for log in &logs {
        check_validation(log)?;
    }
    Ok(())
}

/// OBJ text of `triangles` triangles of one shape.
fn load_shape(shape: &str, triangles: usize) -> String {
    use std::fmt::Write as _;
    let mut text = String::new();
    match shape {
        "identical" => {
            text.push_str("v 0 0 0\nv 1 0 0\nv 0 1 0\n");
            for _ in 0..triangles {
                text.push_str("f 1 2 3\n");
            }
        }
        "one-edge" => {
            text.push_str("v 0 0 0\nv 0 0 1\n");
            for i in 0..triangles {
                let a = i as f64 / triangles as f64 * std::f64::consts::TAU;
                let _ = writeln!(text, "v {} {} 0.5", a.cos(), a.sin());
            }
            for i in 0..triangles {
                let _ = writeln!(text, "f 1 2 {}", i + 3);
            }
        }
        "one-polygon" => {
            let corners = triangles + 2;
            for i in 0..corners {
                let a = i as f64 / corners as f64 * std::f64::consts::TAU;
                let _ = writeln!(text, "v {} {} 0", a.cos(), a.sin());
            }
            text.push('f');
            for i in 0..corners {
                let _ = write!(text, " {}", i + 1);
            }
            text.push('\n');
        }
        _ => {
            let n = ((triangles / 2) as f64).sqrt().ceil().max(1.0) as usize;
            for y in 0..=n {
                for x in 0..=n {
                    let _ = writeln!(
                        text,
                        "v {} {} 0\nvt {} {}",
                        x as f64 / n as f64,
                        y as f64 / n as f64,
                        x as f64 / n as f64,
                        y as f64 / n as f64
                    );
                }
            }
            for y in 0..n {
                for x in 0..n {
                    let a = y * (n + 1) + x + 1;
                    let (b, c, d) = (a + 1, a + n + 2, a + n + 1);
                    let _ = writeln!(text, "f {a}/{a} {b}/{b} {c}/{c}\nf {a}/{a} {c}/{c} {d}/{d}");
                }
            }
        }
    }
    text
}

fn bench_load(sizes: &[usize]) -> anyhow::Result<()> {
    out!("OBJ load from memory: parse, normals, MikkTSpace tangents, welding (median of 3)");
    out!(
        "{:>12} {:>11} {:>10} {:>10} {:>14}",
        "shape",
        "triangles",
        "bytes",
        "load ms",
        "µs / triangle"
    );
    for shape in ["identical", "one-edge", "one-polygon", "grid"] {
        for &triangles in sizes {
            if shape == "one-polygon" && triangles + 2 > 65536 {
                out!(
                    "{shape:>12} {triangles:>11} {:>10} {:>10} {:>14}",
                    "-",
                    "refused",
                    "(over 65,536 corners)"
                );
                continue;
            }
            let text = load_shape(shape, triangles);
            let mut times = Vec::new();
            for _ in 0..3 {
                let start = Instant::now();
                relief::scene::load_obj_in_memory(
                    std::path::Path::new("bench.obj"),
                    text.as_bytes(),
                    &[],
                )?;
                times.push(start.elapsed().as_secs_f64() * 1e3);
            }
            let ms = median(&mut times);
            out!(
                "{shape:>12} {triangles:>11} {:>10} {ms:>10.1} {:>14.3}",
                text.len(),
                ms * 1e3 / triangles as f64
            );
        }
    }
    Ok(())
}
