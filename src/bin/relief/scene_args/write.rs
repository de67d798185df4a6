//! Writing outputs whole or not at all: the PNG a render writes, files written through a
//! temporary and a rename, and the progress bar and output directory of measuring commands.

use std::{
    io::Write as _,
    path::{Path, PathBuf},
};

use anyhow::Context as _;
use relief::{FrameDesc, Renderer};

use super::{check_validation, save_pipeline_cache};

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
    if let Some(path) = renderer.last_frame_path() {
        crate::timings::note(&format!("path: {path}"));
    }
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
