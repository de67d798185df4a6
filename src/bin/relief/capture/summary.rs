//! What a capture reports: progress while it runs, the JSON sidecar, and the closing summary.

use std::{
    collections::BTreeMap,
    io::IsTerminal as _,
    path::Path,
    time::{Duration, Instant},
};

use anyhow::Context as _;

use super::{
    output::{write_frame, Output},
    pipeline::Timers,
    Shard,
};

/// What the writer reports per frame, for the sidecar.
#[derive(Debug, serde::Serialize)]
pub(super) struct SidecarFrame {
    pub(super) frame: usize,
    pub(super) time: f64,
    pub(super) eye: [f32; 3],
    pub(super) target: [f32; 3],
    pub(super) light: Option<[f32; 3]>,
    pub(super) file: Option<String>,
    pub(super) render_ms: f64,
    pub(super) readback_ms: f64,
    pub(super) encode_ms: f64,
}

/// Shows progress: a bar on a terminal, a line every second otherwise, nothing when quiet.
pub(super) struct Progress {
    bar: Option<indicatif::ProgressBar>,
    quiet: bool,
    total: usize,
    started: Instant,
    last_line: Instant,
}

impl Progress {
    pub(super) fn new(total: usize, quiet: bool) -> Self {
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let bar = indicatif::ProgressBar::new(total as u64);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:30}] {pos}/{len} frames, {per_sec}, ETA {eta}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            bar
        });
        Progress {
            bar,
            quiet,
            total,
            started: Instant::now(),
            last_line: Instant::now(),
        }
    }

    pub(super) fn written(&mut self, done: usize) {
        if let Some(bar) = &self.bar {
            bar.set_position(done as u64);
        } else if !self.quiet
            && (self.last_line.elapsed() >= Duration::from_secs(1) || done == self.total)
        {
            let seconds = self.started.elapsed().as_secs_f64();
            eprintln!(
                "relief: {done}/{} frames, {:.1} fps",
                self.total,
                done as f64 / seconds.max(1e-9)
            );
            self.last_line = Instant::now();
        }
    }

    pub(super) fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

/// Writes the sidecar; a resumed run keeps the entries of the frames it skipped.
pub(super) fn write_sidecar(
    output: &Output,
    shard: Option<Shard>,
    frames: Vec<SidecarFrame>,
    sync: bool,
) -> anyhow::Result<()> {
    let first = output.file(0).context("a sidecar needs frames in files")?;
    let dir = first
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = match shard {
        Some(Shard { index, count }) if count > 1 => {
            format!("capture-shard-{index}-of-{count}.json")
        }
        _ => "capture.json".to_owned(),
    };
    let path = dir.join(name);
    let mut entries: BTreeMap<usize, serde_json::Value> = BTreeMap::new();
    // An earlier run's entries (a file that does not parse is replaced).
    if let Ok(text) = std::fs::read(&path) {
        if let Ok(serde_json::Value::Array(old)) = serde_json::from_slice(&text) {
            for entry in old {
                if let Some(frame) = entry.get("frame").and_then(serde_json::Value::as_u64) {
                    entries.insert(frame as usize, entry);
                }
            }
        }
    }
    for frame in frames {
        entries.insert(frame.frame, serde_json::to_value(&frame)?);
    }
    let all: Vec<serde_json::Value> = entries.into_values().collect();
    let json = serde_json::to_vec_pretty(&all)?;
    write_frame(&path, &json, sync)
}

/// The closing line on stderr: frames, rate and each stage's time.
pub(super) fn print_summary(
    timers: &Timers,
    written: usize,
    skipped: usize,
    seconds: f64,
    jobs: usize,
    stopped: Option<&str>,
) {
    let s = |d: Duration| d.as_secs_f64();
    eprintln!(
        "relief: {}captured {written} frames{} in {seconds:.2} s ({:.1} fps); render {:.2} s, \
         readback {:.2} s, encode {:.2} s on {jobs} thread(s), write {:.2} s",
        stopped.unwrap_or(""),
        if skipped > 0 {
            format!(" ({skipped} complete already, skipped)")
        } else {
            String::new()
        },
        written as f64 / seconds.max(1e-9),
        s(timers.render),
        s(timers.readback),
        s(timers.encode),
        s(timers.write),
    );
}
