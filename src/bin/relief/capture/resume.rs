//! Sharding and resuming: `--shard I/N` (or from Slurm's or Kubernetes' variables), which frames a run plans, whether an earlier run's
//! file is complete, and the temporaries an interrupted run left.

use std::{
    collections::BTreeMap,
    path::{Path, PathBuf},
};

use anyhow::bail;

use super::{output::Output, path::PlannedFrame, CaptureArgs, Format};
use crate::{camera_path::Shot, scene_args::Size};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Shard {
    pub(crate) index: usize,
    pub(crate) count: usize,
}

/// What `--shard` says: `I/N`, or where a batch system's variables give them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum ShardArg {
    Fixed(Shard),
    /// A Slurm job array's task: SLURM_ARRAY_TASK_ID with SLURM_ARRAY_TASK_COUNT or the
    /// MIN/MAX variables.
    Slurm,
    /// A Kubernetes Indexed Job's pod: JOB_COMPLETION_INDEX, with `--shard-count N`.
    K8s,
}

pub(crate) fn parse_shard(text: &str) -> Result<ShardArg, String> {
    match text.trim() {
        "slurm" => return Ok(ShardArg::Slurm),
        "k8s" => return Ok(ShardArg::K8s),
        _ => {}
    }
    let (index, count) = text
        .split_once('/')
        .ok_or_else(|| format!("{text:?} is not I/N (e.g. 0/4), slurm or k8s"))?;
    let number = |s: &str| {
        s.trim()
            .parse::<usize>()
            .map_err(|e| format!("{s:?} in {text:?}: {e}"))
    };
    let (index, count) = (number(index)?, number(count)?);
    if count == 0 {
        return Err(format!("{text:?}: the shard count must be at least 1"));
    }
    if index >= count {
        return Err(format!(
            "{text:?}: the shard index counts from 0 and must be below the count {count}"
        ));
    }
    Ok(ShardArg::Fixed(Shard { index, count }))
}

/// The shard `--shard` and `--shard-count` give, reading the batch system's variables
/// through `var` (the environment in a run); an error names the variable or flag at fault.
pub(super) fn resolve_shard(
    shard: Option<ShardArg>,
    shard_count: Option<usize>,
    var: &dyn Fn(&str) -> Option<String>,
) -> anyhow::Result<Option<Shard>> {
    if shard_count.is_some() && shard != Some(ShardArg::K8s) {
        bail!("--shard-count is for --shard k8s (with --shard I/N give the count in N)");
    }
    // A variable as a number: None when unset, an error when set but not a number.
    let number = |name: &str, flag: &str| -> anyhow::Result<Option<usize>> {
        match var(name) {
            None => Ok(None),
            Some(text) => text.trim().parse::<usize>().map(Some).map_err(|_| {
                anyhow::anyhow!("--shard {flag}: {name} is {text:?}, not a whole number")
            }),
        }
    };
    match shard {
        None => Ok(None),
        Some(ShardArg::Fixed(shard)) => Ok(Some(shard)),
        Some(ShardArg::Slurm) => {
            let Some(id) = number("SLURM_ARRAY_TASK_ID", "slurm")? else {
                bail!("--shard slurm: SLURM_ARRAY_TASK_ID is not set (not a Slurm array task?)");
            };
            let count = number("SLURM_ARRAY_TASK_COUNT", "slurm")?;
            let min = number("SLURM_ARRAY_TASK_MIN", "slurm")?;
            let max = number("SLURM_ARRAY_TASK_MAX", "slurm")?;
            let (index, count) = match (count, min, max) {
                (_, Some(min), Some(max)) => {
                    if max < min {
                        bail!(
                            "--shard slurm: SLURM_ARRAY_TASK_MAX {max} is below \
                             SLURM_ARRAY_TASK_MIN {min}"
                        );
                    }
                    let span = max - min + 1;
                    if count.is_some_and(|count| count != span) {
                        bail!(
                            "--shard slurm: SLURM_ARRAY_TASK_COUNT {} is not the {span} tasks \
                             from SLURM_ARRAY_TASK_MIN {min} to SLURM_ARRAY_TASK_MAX {max} \
                             (an array with steps or gaps): give --shard I/N",
                            count.unwrap_or(0)
                        );
                    }
                    if !(min..=max).contains(&id) {
                        bail!(
                            "--shard slurm: SLURM_ARRAY_TASK_ID {id} is outside \
                             SLURM_ARRAY_TASK_MIN {min} to SLURM_ARRAY_TASK_MAX {max}"
                        );
                    }
                    (id - min, span)
                }
                (Some(count), _, _) => {
                    if count == 0 {
                        bail!("--shard slurm: SLURM_ARRAY_TASK_COUNT is 0");
                    }
                    if id >= count {
                        bail!(
                            "--shard slurm: SLURM_ARRAY_TASK_ID {id} is not below \
                             SLURM_ARRAY_TASK_COUNT {count}"
                        );
                    }
                    (id, count)
                }
                _ => bail!(
                    "--shard slurm: SLURM_ARRAY_TASK_COUNT is not set, nor both \
                     SLURM_ARRAY_TASK_MIN and SLURM_ARRAY_TASK_MAX"
                ),
            };
            Ok(Some(Shard { index, count }))
        }
        Some(ShardArg::K8s) => {
            let Some(count) = shard_count else {
                bail!("--shard k8s needs --shard-count N (the Indexed Job's completions)");
            };
            if count == 0 {
                bail!("--shard-count 0: at least 1 shard");
            }
            let Some(index) = number("JOB_COMPLETION_INDEX", "k8s")? else {
                bail!("--shard k8s: JOB_COMPLETION_INDEX is not set (not an Indexed Job's pod?)");
            };
            if index >= count {
                bail!(
                    "--shard k8s: JOB_COMPLETION_INDEX {index} is not below --shard-count {count}"
                );
            }
            Ok(Some(Shard { index, count }))
        }
    }
}

/// The frames this run renders: its shard's, less those `--resume` finds complete; and how
/// the frames it skipped so.
pub(super) fn plan_frames(
    args: &CaptureArgs,
    shard: Option<Shard>,
    shots: &[Shot],
    output: &Output,
    format: Format,
) -> (Vec<PlannedFrame>, Vec<usize>) {
    let shard = shard.unwrap_or(Shard { index: 0, count: 1 });
    let mut skipped = Vec::new();
    let planned: Vec<PlannedFrame> = shots
        .iter()
        .enumerate()
        .filter(|(index, _)| index % shard.count == shard.index)
        .map(|(index, shot)| PlannedFrame { index, shot: *shot })
        .filter(|frame| {
            let done = args.resume
                && output
                    .file(frame.index)
                    .is_some_and(|path| complete(&path, format, args.size));
            if done {
                skipped.push(frame.index);
            }
            !done
        })
        .collect();
    (planned, skipped)
}

/// Whether a file from an earlier run is whole and what this run would write: a PNG's
/// signature, its header's size, bit depth and RGBA colour type, and its IEND trailer; an
/// EXR of the size that decodes.
pub(super) fn complete(path: &Path, format: Format, size: Size) -> bool {
    const IEND: [u8; 12] = [0, 0, 0, 0, b'I', b'E', b'N', b'D', 0xAE, 0x42, 0x60, 0x82];
    const SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1A, b'\n'];
    match format {
        Format::Png | Format::Png16 => {
            use std::io::{Read as _, Seek as _, SeekFrom};
            let Ok(mut file) = std::fs::File::open(path) else {
                return false;
            };
            // Signature, IHDR length and type, width, height, bit depth, colour type.
            let (mut head, mut tail) = ([0u8; 26], [0u8; 12]);
            if file.read_exact(&mut head).is_err()
                || file.seek(SeekFrom::End(-12)).is_err()
                || file.read_exact(&mut tail).is_err()
            {
                return false;
            }
            let word = |at: usize| {
                u32::from_be_bytes([head[at], head[at + 1], head[at + 2], head[at + 3]])
            };
            let depth = if format == Format::Png16 { 16 } else { 8 };
            head[..8] == SIGNATURE
                && &head[12..16] == b"IHDR"
                && (word(16), word(20)) == (size.width, size.height)
                && head[24] == depth
                && head[25] == 6
                && tail == IEND
        }
        // EXR has no trailer: a file that decodes whole is complete.
        Format::Exr => image::open(path)
            .is_ok_and(|image| (image.width(), image.height()) == (size.width, size.height)),
        Format::Rgba | Format::Y4m => false,
    }
}

/// Removes the temporaries an interrupted run left beside the frames this run will write
/// (`.NAME.*.tmp`, see `write_frame`).
pub(super) fn sweep_temporaries(output: &Output, planned: &[PlannedFrame]) {
    let mut by_dir: BTreeMap<PathBuf, std::collections::HashSet<String>> = BTreeMap::new();
    for frame in planned {
        let Some(path) = output.file(frame.index) else {
            continue;
        };
        let dir = path
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .map_or_else(|| PathBuf::from("."), Path::to_owned);
        if let Some(name) = path.file_name() {
            by_dir
                .entry(dir)
                .or_default()
                .insert(name.to_string_lossy().into_owned());
        }
    }
    for (dir, names) in by_dir {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            let stale = name
                .strip_prefix('.')
                .and_then(|rest| rest.strip_suffix(".tmp"))
                .and_then(|rest| rest.rsplit_once('.').map(|(frame, _)| frame))
                .and_then(|rest| rest.rsplit_once('.').map(|(frame, _)| frame))
                .is_some_and(|frame| names.contains(frame));
            if stale {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
}
