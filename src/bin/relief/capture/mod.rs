//! `relief capture`: image sequences along a camera path, pipelined. The main thread keeps
//! `--in-flight` frames on the GPU; `--jobs` threads encode; one writer thread puts the frames
//! out in order, each file through a temporary and a rename. Credits bound the frames between
//! rendering and writing, so memory stays a few frames whatever the disk does.

use std::{path::PathBuf, time::Instant};

use anyhow::bail;
use relief::RendererDesc;

use crate::{
    camera_path::Interpolation,
    scene_args::{load_scene, parse_size, save_pipeline_cache, Loaded, SceneArgs, Size},
};

mod encode;
mod manifest;
mod output;
mod path;
mod pipeline;
mod resume;
mod signals;
mod summary;

pub(crate) use encode::{Format, PngCompression};
pub(crate) use resume::{parse_shard, Shard, ShardArg};

use manifest::write_manifest;
use output::{check_writable, choose_format, Output};
use path::{frame_for, CameraPath, PlannedFrame};
use pipeline::{pipeline, Pipeline, Written};
use resume::{plan_frames, resolve_shard, sweep_temporaries};
use summary::{print_summary, write_sidecar};

#[derive(clap::Args)]
pub(crate) struct CaptureArgs {
    #[command(flatten)]
    pub(crate) scene: SceneArgs,
    /// Frame size.
    #[arg(long, value_parser = parse_size, value_name = "WxH", default_value = "512x512", allow_hyphen_values = true)]
    pub(crate) size: Size,
    /// Where frames go: a pattern with one %d or %0Nd for the frame number (frames/%04d.png),
    /// or - for raw frames on stdout (--format rgba or y4m). Missing directories are made.
    #[arg(
        long,
        short,
        value_name = "PATTERN",
        required_unless_present = "verify"
    )]
    pub(crate) out: Option<String>,
    /// Check a finished job instead of capturing: every shard's manifest in DIR, every frame
    /// of the sequence listed once, each file there with its size and SHA-256. Prints a line
    /// per problem, then "N frames verified" (exit status 0) or "M problems" (1).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["out", "orbit", "path", "shard", "shard_count", "resume", "sidecar"])]
    pub(crate) verify: Option<PathBuf>,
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
    /// Render frames I, I+N, I+2N, ... of the sequence (I from 0), e.g. --shard $INDEX/$COUNT;
    /// or `slurm`: I and N from a Slurm job array (SLURM_ARRAY_TASK_ID, with
    /// SLURM_ARRAY_TASK_COUNT or SLURM_ARRAY_TASK_MIN/MAX); or `k8s`: I from a Kubernetes
    /// Indexed Job (JOB_COMPLETION_INDEX), N from --shard-count.
    #[arg(long, value_name = "I/N|slurm|k8s", value_parser = parse_shard)]
    pub(crate) shard: Option<ShardArg>,
    /// With --shard k8s: the number of shards (the Indexed Job's completions).
    #[arg(long, value_name = "N")]
    pub(crate) shard_count: Option<usize>,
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

/// A run that ends with this exit status, having said why already (`--verify`'s problems,
/// a capture stopped by a signal).
#[derive(Debug)]
pub(crate) struct Exit(pub(crate) u8);

impl std::fmt::Display for Exit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "exit status {}", self.0)
    }
}

impl std::error::Error for Exit {}

/// What the flags give, checked before the device starts.
struct Checked {
    output: Output,
    format: Format,
    jobs: usize,
    camera_path: CameraPath,
    shard: Option<Shard>,
}

pub(crate) fn run(args: &CaptureArgs) -> anyhow::Result<()> {
    if let Some(dir) = &args.verify {
        return manifest::verify(dir);
    }
    // Everything that can be known before the device starts is checked first.
    let Checked {
        output,
        format,
        jobs,
        camera_path,
        shard,
    } = check_args(args)?;
    check_writable(&output)?;
    // From here a SIGTERM or SIGINT stops the capture between frames, not the process.
    let stop = signals::Stop::catch()?;
    let Loaded {
        mut renderer,
        frame: mut base,
        bounds,
        ..
    } = load_scene(
        &args.scene,
        args.size.width,
        args.size.height,
        RendererDesc {
            frames_in_flight: args.in_flight,
            ..RendererDesc::default()
        },
    )?;
    if format == Format::Exr {
        // EXR frames hold the linear colour as shaded (check_args refused a flag asking
        // otherwise).
        base.tone = relief::Tone::default();
    }
    let shots = camera_path.shots(args, &base);
    let (planned, skipped) = plan_frames(args, shard, &shots, &output, format);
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
    let written = pipeline(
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
        &|| stop.caught().is_some(),
    )?;
    let seconds = started.elapsed().as_secs_f64();
    save_pipeline_cache(&mut renderer);
    drop(renderer);
    crate::scene_args::check_validation(&log)?;
    let job = Job {
        output: &output,
        shard,
        frames: shots.len(),
        planned: &planned,
        skipped: &skipped,
        jobs,
    };
    finish(args, &job, written, seconds, &stop)
}

/// What a run was asked to capture, for what it writes at the end.
struct Job<'a> {
    output: &'a Output,
    shard: Option<Shard>,
    /// Frames of the whole sequence (every shard's).
    frames: usize,
    planned: &'a [PlannedFrame],
    skipped: &'a [usize],
    jobs: usize,
}

/// After the frames: the manifest and sidecar for what was written, the summary line (even
/// with --quiet when a signal stopped the run, to say where), and the signal's exit status.
fn finish(
    args: &CaptureArgs,
    job: &Job<'_>,
    written: Written,
    seconds: f64,
    stop: &signals::Stop,
) -> anyhow::Result<()> {
    let Written {
        timers,
        count: written,
        sidecar,
        manifest,
    } = written;
    if let Some(pattern) = &args.out {
        write_manifest(
            job.output,
            pattern,
            job.frames,
            job.shard,
            manifest,
            job.skipped,
            !args.no_sync,
        )?;
    }
    if args.sidecar {
        write_sidecar(job.output, job.shard, sidecar, !args.no_sync)?;
    }
    let caught = stop.caught();
    let stopped = caught.map(|signal| {
        let at = job.planned.get(written).map_or_else(
            || "after the last frame".to_owned(),
            |frame| format!("at frame {}", frame.index),
        );
        format!("{}: stopped {at}; ", signals::name(signal))
    });
    if !args.quiet || stopped.is_some() {
        print_summary(
            &timers,
            written,
            job.skipped.len(),
            seconds,
            job.jobs,
            stopped.as_deref(),
        );
    }
    if let Some(signal) = caught {
        return Err(Exit(u8::try_from(128 + signal).unwrap_or(1)).into());
    }
    Ok(())
}

/// The output, format, encoder threads and camera path the flags give, each checked.
fn check_args(args: &CaptureArgs) -> anyhow::Result<Checked> {
    let Some(out) = args.out.as_deref() else {
        bail!("give --out PATTERN (or --verify DIR)");
    };
    let output = Output::parse(out)?;
    let format = choose_format(args.format, &output, out)?;
    let asked_tone = args.scene.exposure != 0.0
        || args
            .scene
            .tonemap
            .is_some_and(|curve| curve != crate::scene_args::ToneArg::None);
    if format == Format::Exr && asked_tone {
        bail!(
            "--tonemap and --exposure shape 8- and 16-bit PNG frames; EXR frames are written \
             linear, as shaded: drop them, or write PNG"
        );
    }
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
    let shard = resolve_shard(args.shard, args.shard_count, &|name| {
        std::env::var(name).ok()
    })?;
    let camera_path = CameraPath::from_args(args)?;
    if matches!(output, Output::Files { width: None, .. }) && camera_path.frame_count() > 1 {
        bail!(
            "--out {:?} has no %d for the frame number, and the capture has {} frames",
            out,
            camera_path.frame_count()
        );
    }
    Ok(Checked {
        output,
        format,
        jobs,
        camera_path,
        shard,
    })
}

#[cfg(test)]
mod tests {
    use std::{sync::mpsc, time::Duration};

    use glam::Vec3;
    use image::RgbaImage;

    use super::*;
    use crate::camera_path::Shot;
    use encode::{y4m_frame, y4m_rate};
    use pipeline::{write_in_order, Encoded};
    use summary::Progress;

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
            sha256: None,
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
        let written = write_in_order(rx, credit_tx, &config, &mut progress, &mut stream)
            .expect("written")
            .count;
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
        let error = write_in_order(rx, credit_tx, &config, &mut progress, &mut Vec::new())
            .expect_err("a failed frame");
        assert!(
            error.to_string().contains("encoding frame 1 failed"),
            "{error}"
        );
    }

    #[test]
    fn fewer_frames_written_than_handed_on_is_an_error() {
        let written = || {
            Ok(Written {
                count: 2,
                ..Written::default()
            })
        };
        let error = pipeline::combine(Ok((Duration::ZERO, Duration::ZERO, 3)), written())
            .expect_err("a short sequence");
        assert!(
            error.to_string().contains("2 of 3 frames written"),
            "{error}"
        );
        // A stop after two frames: both written is the whole of it.
        let stopped = pipeline::combine(Ok((Duration::ZERO, Duration::ZERO, 2)), written());
        assert_eq!(stopped.expect("two of two").count, 2);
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
        assert_eq!(
            parse_shard("2/3"),
            Ok(ShardArg::Fixed(Shard { index: 2, count: 3 }))
        );
        assert!(parse_shard("3/3").is_err() && parse_shard("0/0").is_err());
        assert_eq!(parse_shard("slurm"), Ok(ShardArg::Slurm));
        assert_eq!(parse_shard("k8s"), Ok(ShardArg::K8s));
    }

    #[test]
    fn shards_from_slurm_and_kubernetes_variables() {
        let resolve = |shard: ShardArg, count: Option<usize>, vars: &[(&str, &str)]| {
            let vars: Vec<(String, String)> = vars
                .iter()
                .map(|(k, v)| ((*k).to_owned(), (*v).to_owned()))
                .collect();
            resolve_shard(Some(shard), count, &|name| {
                vars.iter().find(|(k, _)| k == name).map(|(_, v)| v.clone())
            })
            .map_err(|e| e.to_string())
        };
        let shard = |index, count| Ok(Some(Shard { index, count }));
        let slurm = ShardArg::Slurm;
        let (id, n, min, max) = (
            "SLURM_ARRAY_TASK_ID",
            "SLURM_ARRAY_TASK_COUNT",
            "SLURM_ARRAY_TASK_MIN",
            "SLURM_ARRAY_TASK_MAX",
        );
        assert_eq!(resolve(slurm, None, &[(id, "2"), (n, "4")]), shard(2, 4));
        assert_eq!(
            resolve(slurm, None, &[(id, "5"), (min, "3"), (max, "6")]),
            shard(2, 4)
        );
        assert_eq!(
            resolve(slurm, None, &[(id, "5"), (n, "4"), (min, "3"), (max, "6")]),
            shard(2, 4)
        );
        let fails = |result: Result<Option<Shard>, String>, needle: &str| {
            let error = result.expect_err(needle);
            assert!(error.contains(needle), "{needle:?} not in {error}");
        };
        fails(
            resolve(slurm, None, &[(n, "4")]),
            "SLURM_ARRAY_TASK_ID is not set",
        );
        fails(
            resolve(slurm, None, &[(id, "x"), (n, "4")]),
            "SLURM_ARRAY_TASK_ID is \"x\"",
        );
        fails(
            resolve(slurm, None, &[(id, "1"), (n, "-4")]),
            "SLURM_ARRAY_TASK_COUNT is \"-4\"",
        );
        fails(
            resolve(slurm, None, &[(id, "4"), (n, "4")]),
            "SLURM_ARRAY_TASK_ID 4 is not below SLURM_ARRAY_TASK_COUNT 4",
        );
        fails(
            resolve(slurm, None, &[(id, "2"), (min, "3"), (max, "6")]),
            "SLURM_ARRAY_TASK_ID 2 is outside",
        );
        fails(
            resolve(slurm, None, &[(id, "4"), (n, "2"), (min, "0"), (max, "4")]),
            "steps or gaps",
        );
        fails(
            resolve(slurm, None, &[(id, "0"), (min, "0")]),
            "SLURM_ARRAY_TASK_COUNT is not set",
        );
        fails(resolve(slurm, None, &[(id, "0"), (n, "0")]), "COUNT is 0");
        let k8s = ShardArg::K8s;
        let index = "JOB_COMPLETION_INDEX";
        assert_eq!(resolve(k8s, Some(3), &[(index, "1")]), shard(1, 3));
        fails(resolve(k8s, None, &[(index, "1")]), "needs --shard-count");
        fails(
            resolve(k8s, Some(3), &[]),
            "JOB_COMPLETION_INDEX is not set",
        );
        fails(
            resolve(k8s, Some(3), &[(index, "3")]),
            "JOB_COMPLETION_INDEX 3 is not below --shard-count 3",
        );
        fails(
            resolve(k8s, Some(3), &[(index, "one")]),
            "JOB_COMPLETION_INDEX is \"one\"",
        );
        fails(resolve(k8s, Some(0), &[(index, "0")]), "--shard-count 0");
        fails(
            resolve(slurm, Some(2), &[(id, "0"), (n, "2")]),
            "--shard-count is for --shard k8s",
        );
        fails(
            resolve_shard(None, Some(2), &|_| None).map_err(|e| e.to_string()),
            "--shard-count is for --shard k8s",
        );
    }
}
