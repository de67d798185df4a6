//! The pipeline: the main thread keeps frames in flight, encoder threads encode, and one
//! writer thread puts the frames out in order, with credits bounding the frames between.

use std::{
    collections::BTreeMap,
    sync::{mpsc, Arc, Mutex},
    time::{Duration, Instant},
};

use anyhow::{bail, Context as _};
use relief::{FrameDesc, Pending, Renderer};

use super::{
    encode::{encode, y4m_rate, Pixels},
    manifest::{sha256, ManifestEntry},
    output::{write_frame, Output},
    path::PlannedFrame,
    summary::{Progress, SidecarFrame},
    Format, PngCompression,
};
use crate::scene_args::Size;

pub(super) struct Rendered {
    /// Position in this run's order (frames are written in it).
    order: usize,
    frame: PlannedFrame,
    pixels: Pixels,
    render: Duration,
    readback: Duration,
}

pub(super) struct Encoded {
    pub(super) order: usize,
    pub(super) frame: PlannedFrame,
    pub(super) bytes: Vec<u8>,
    /// The bytes' SHA-256, for the manifest (frames to files only).
    pub(super) sha256: Option<[u8; 32]>,
    pub(super) render: Duration,
    pub(super) readback: Duration,
    pub(super) encode: Duration,
}

/// Per-stage time, summed over frames (encode and write over their threads).
#[derive(Debug, Default)]
pub(super) struct Timers {
    pub(super) render: Duration,
    pub(super) readback: Duration,
    pub(super) encode: Duration,
    pub(super) write: Duration,
}

/// What the writer wrote: the stage timers, the frames written, and their sidecar and
/// manifest entries.
#[derive(Debug, Default)]
pub(super) struct Written {
    pub(super) timers: Timers,
    pub(super) count: usize,
    pub(super) sidecar: Vec<SidecarFrame>,
    pub(super) manifest: Vec<ManifestEntry>,
}

/// What the stages share.
pub(super) struct Pipeline<'a> {
    pub(super) output: &'a Output,
    pub(super) format: Format,
    pub(super) compression: PngCompression,
    pub(super) jobs: usize,
    pub(super) size: Size,
    pub(super) fps: f64,
    pub(super) quiet: bool,
    pub(super) sidecar: bool,
    /// Sync each frame's data before its rename (`--no-sync` turns it off).
    pub(super) sync: bool,
}

/// Renders, encodes and writes the frames; returns what was written.
pub(super) fn pipeline(
    renderer: &mut Renderer,
    planned: &[PlannedFrame],
    describe: &dyn Fn(&PlannedFrame) -> anyhow::Result<FrameDesc>,
    config: &Pipeline<'_>,
    stop: &dyn Fn() -> bool,
) -> anyhow::Result<Written> {
    let (format, compression) = (config.format, config.compression);
    let hash = *config.output != Output::Stdout;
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
        if let Err(e) = spawn_encoders(
            scope,
            config.jobs,
            &job_rx,
            &encoded_tx,
            format,
            compression,
            hash,
        ) {
            // The encoders already started stop when the job sender goes.
            drop(job_tx);
            return Err(e);
        }
        // Only the encoders hold the job receiver: when they all stop, the renderer's next
        // send fails instead of blocking for ever.
        drop(job_rx);
        drop(encoded_tx);
        let writer = std::thread::Builder::new()
            .name("relief writer".into())
            .spawn_scoped(scope, move || {
                let mut stdout = std::io::stdout().lock();
                write_in_order(encoded_rx, credit_tx, config, &mut progress, &mut stdout)
            });

        let writer = match writer {
            Ok(writer) => writer,
            Err(e) => {
                drop(job_tx);
                return Err(anyhow::Error::from(e).context("starting the writer thread"));
            }
        };
        let rendered = render_all(
            renderer, planned, describe, format, &job_tx, &credit_rx, stop,
        );
        drop(job_tx);
        let written = writer
            .join()
            .map_err(|_| anyhow::anyhow!("internal: the writer thread panicked"))?;
        combine(rendered, written)
    })
}

/// Starts the `jobs` encoder threads; an error if one does not start.
pub(super) fn spawn_encoders<'scope>(
    scope: &'scope std::thread::Scope<'scope, '_>,
    jobs: usize,
    job_rx: &Arc<Mutex<mpsc::Receiver<Rendered>>>,
    encoded_tx: &mpsc::Sender<anyhow::Result<Encoded>>,
    format: Format,
    compression: PngCompression,
    hash: bool,
) -> anyhow::Result<()> {
    for _ in 0..jobs {
        let job_rx = Arc::clone(job_rx);
        let encoded_tx = encoded_tx.clone();
        std::thread::Builder::new()
            .name("relief encoder".into())
            .spawn_scoped(scope, move || {
                encode_jobs(&job_rx, &encoded_tx, format, compression, hash)
            })
            .map_err(|e| anyhow::Error::from(e).context("starting an encoder thread"))?;
    }
    Ok(())
}

/// An encoder thread: encodes (and with `hash`, hashes) frames until the jobs end, the
/// writer goes or one fails.
pub(super) fn encode_jobs(
    job_rx: &Mutex<mpsc::Receiver<Rendered>>,
    encoded_tx: &mpsc::Sender<anyhow::Result<Encoded>>,
    format: Format,
    compression: PngCompression,
    hash: bool,
) {
    loop {
        let job = match job_rx.lock() {
            Ok(receiver) => receiver.recv(),
            Err(_) => return,
        };
        let Ok(job) = job else { return };
        let start = Instant::now();
        let result = encode(&job.pixels, format, compression).map(|bytes| Encoded {
            order: job.order,
            frame: job.frame,
            sha256: hash.then(|| sha256(&bytes)),
            bytes,
            render: job.render,
            readback: job.readback,
            encode: start.elapsed(),
        });
        let failed = result.is_err();
        if encoded_tx.send(result).is_err() || failed {
            return;
        }
    }
}

/// The pipeline's result from the renderer's and the writer's. When the renderer stopped
/// because the encoders or the writer did, their error is the cause; otherwise the
/// renderer's is (the writer then only sees frames missing). Every frame the renderer
/// handed on must have been written.
pub(super) fn combine(
    rendered: anyhow::Result<(Duration, Duration, usize)>,
    written: anyhow::Result<Written>,
) -> anyhow::Result<Written> {
    let (render, readback, handed_on) = match rendered {
        Err(e) if e.downcast_ref::<Downstream>().is_some() => {
            written?;
            return Err(e);
        }
        rendered => rendered?,
    };
    let written = written?;
    if written.count != handed_on {
        bail!("internal: {} of {handed_on} frames written", written.count);
    }
    Ok(Written {
        timers: Timers {
            render,
            readback,
            ..written.timers
        },
        ..written
    })
}

/// The renderer stopped because a later stage did: that stage's error says why.
#[derive(Debug)]
pub(super) struct Downstream(&'static str);

impl std::fmt::Display for Downstream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "internal: {}", self.0)
    }
}

impl std::error::Error for Downstream {}

/// The main thread's part: keeps frames in flight and hands each finished one on; once
/// `stop` says so (a signal), takes no new frame and hands on those in flight. Returns the
/// render and readback times and the frames handed on.
pub(super) fn render_all(
    renderer: &mut Renderer,
    planned: &[PlannedFrame],
    describe: &dyn Fn(&PlannedFrame) -> anyhow::Result<FrameDesc>,
    format: Format,
    jobs: &mpsc::SyncSender<Rendered>,
    credits: &mpsc::Receiver<()>,
    stop: &dyn Fn() -> bool,
) -> anyhow::Result<(Duration, Duration, usize)> {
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
    let mut submitted = 0;
    for (order, frame) in planned.iter().enumerate() {
        if stop() {
            break;
        }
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
        submitted += 1;
    }
    while let Some((order, pending, took)) = in_flight.pop_front() {
        hand_on(renderer, order, pending, took)?;
    }
    Ok((render, readback, submitted))
}

/// The writer thread: puts encoded frames out in order, returning a credit for each.
/// `stream` takes the frames of `--out -` (stdout; a buffer in the tests).
pub(super) fn write_in_order(
    encoded: mpsc::Receiver<anyhow::Result<Encoded>>,
    credits: mpsc::SyncSender<()>,
    config: &Pipeline<'_>,
    progress: &mut Progress,
    stream: &mut dyn std::io::Write,
) -> anyhow::Result<Written> {
    let mut timers = Timers::default();
    let mut manifest = Vec::new();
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
                    Some(path) => {
                        write_frame(path, &frame.bytes, config.sync)?;
                        manifest.push(ManifestEntry {
                            frame: frame.frame.index,
                            path: path.clone(),
                            bytes: frame.bytes.len() as u64,
                            sha256: frame
                                .sha256
                                .context("internal: a frame to a file was not hashed")?,
                        });
                    }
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
        anyhow::Ok(())
    })();
    progress.finish();
    result.map(|()| Written {
        timers,
        count: next,
        sidecar,
        manifest,
    })
}
