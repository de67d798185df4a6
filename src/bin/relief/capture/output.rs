//! Where frames go: the `--out` pattern, the format it implies, and each frame's file
//! written through a temporary and a rename.

use std::{
    io::Write as _,
    path::{Path, PathBuf},
};

use anyhow::{bail, Context as _};

use super::Format;

/// Where frame k goes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(super) enum Output {
    Stdout,
    /// `prefix`, the number padded to `width` digits, `suffix`; a pattern with no `%d` is a
    /// single file (`width` None).
    Files {
        prefix: String,
        width: Option<usize>,
        suffix: String,
    },
}

impl Output {
    pub(super) fn parse(pattern: &str) -> anyhow::Result<Output> {
        if pattern == "-" {
            return Ok(Output::Stdout);
        }
        if pattern.is_empty() {
            bail!("--out is empty: give a pattern such as frames/%04d.png, or -");
        }
        let mut found = None;
        let bytes = pattern.as_bytes();
        let mut i = 0;
        while i < bytes.len() {
            if bytes[i] == b'%' {
                let digits = bytes[i + 1..]
                    .iter()
                    .take_while(|b| b.is_ascii_digit())
                    .count();
                let end = i + 1 + digits;
                if bytes.get(end) != Some(&b'd') {
                    bail!("--out {pattern:?}: only %d or %0Nd may follow a %");
                }
                if found.is_some() {
                    bail!("--out {pattern:?}: more than one %d; give the frame number once");
                }
                let digits = &pattern[i + 1..end];
                let width = match digits {
                    "" => 0,
                    _ => digits.parse::<usize>().unwrap_or(usize::MAX),
                };
                if width > 20 {
                    bail!("--out {pattern:?}: %0{width}d pads to more digits than a number has");
                }
                found = Some((i, end + 1, width));
                i = end + 1;
            } else {
                i += 1;
            }
        }
        Ok(match found {
            Some((start, end, width)) => Output::Files {
                prefix: pattern[..start].to_owned(),
                width: Some(width),
                suffix: pattern[end..].to_owned(),
            },
            None => Output::Files {
                prefix: pattern.to_owned(),
                width: None,
                suffix: String::new(),
            },
        })
    }

    pub(super) fn file(&self, index: usize) -> Option<PathBuf> {
        match self {
            Output::Stdout => None,
            Output::Files {
                prefix,
                width: Some(width),
                suffix,
            } => Some(PathBuf::from(format!("{prefix}{index:0width$}{suffix}"))),
            Output::Files { prefix, .. } => Some(PathBuf::from(prefix)),
        }
    }
}

/// The format: the flag, else the pattern's extension, else rgba on stdout; checked against
/// the output.
pub(super) fn choose_format(
    flag: Option<Format>,
    output: &Output,
    pattern: &str,
) -> anyhow::Result<Format> {
    if *output == Output::Stdout {
        return match flag.unwrap_or(Format::Rgba) {
            format @ (Format::Rgba | Format::Y4m) => Ok(format),
            other => bail!("--out - writes raw frames: --format rgba or y4m, not {other:?}"),
        };
    }
    let extension = Path::new(pattern)
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase());
    let from_name = match extension.as_deref() {
        Some("png") => Some(Format::Png),
        Some("exr") => Some(Format::Exr),
        _ => None,
    };
    match (flag, from_name) {
        (Some(Format::Rgba | Format::Y4m), _) => {
            bail!("--format rgba and y4m go to stdout: give --out -")
        }
        (Some(format @ (Format::Png | Format::Png16)), Some(Format::Png))
        | (Some(format @ Format::Exr), Some(Format::Exr))
        | (None, Some(format)) => Ok(format),
        (Some(format), _) => bail!(
            "--out {pattern:?}: the name must end in .{} for --format {format:?}",
            if format == Format::Exr { "exr" } else { "png" }
        ),
        (None, None) => bail!("--out {pattern:?}: end it in .png or .exr, or give --format"),
    }
}
/// Makes the directories of the output and checks they take a file, before any frame.
pub(super) fn check_writable(output: &Output) -> anyhow::Result<()> {
    let Some(first) = output.file(0) else {
        return Ok(());
    };
    let dir = match first.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir.to_owned(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let probe = dir.join(format!(".relief-capture-probe.{}", std::process::id()));
    std::fs::write(&probe, b"").with_context(|| format!("{}: cannot write here", dir.display()))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Writes `bytes` to `path` through a temporary file in the same directory (made if
/// missing), synced, and a rename: an interrupted or failed run never leaves a partial
/// frame, and an error that a file system reports only when the data reaches it (a full
/// NFS share, a quota) fails the run instead of leaving a short file renamed into place.
/// `sync: false` skips the sync, for speed on local disks.
pub(super) fn write_frame(path: &Path, bytes: &[u8], sync: bool) -> anyhow::Result<()> {
    let dir = match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .with_context(|| format!("{}: not a file name", path.display()))?;
    let temporary = crate::scene_args::temporary_beside(dir, name);
    let written = std::fs::create_dir_all(dir)
        .and_then(|()| {
            std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&temporary)
        })
        .and_then(|mut file| {
            file.write_all(bytes)?;
            if sync {
                file.sync_data()?;
            }
            Ok(())
        })
        .and_then(|()| std::fs::rename(&temporary, path));
    if let Err(e) = written {
        let _ = std::fs::remove_file(&temporary);
        return Err(anyhow::Error::from(e).context(format!("writing {}", path.display())));
    }
    Ok(())
}
