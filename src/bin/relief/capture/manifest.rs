//! The manifest each run writes beside its frames (`manifest.tsv`, or
//! `manifest-shard-I-of-N.tsv`): the job (frame count, shard, pattern) and, per frame of the
//! shard on disk, its number, file, size and SHA-256; and `relief capture --verify DIR`,
//! which checks a finished job against its manifests.

use std::{
    collections::BTreeMap,
    path::{Path, PathBuf},
};

use anyhow::Context as _;
use sha2::{Digest as _, Sha256};

use super::{
    output::{write_frame, Output},
    Exit, Shard,
};

/// The first line of every manifest.
const MAGIC: &str = "# relief capture manifest 1";
/// The line naming the columns of the frame rows.
const COLUMNS: &str = "frame\tfile\tbytes\tsha256";

/// One frame on disk, as the manifest lists it.
#[derive(Debug)]
pub(super) struct ManifestEntry {
    pub(super) frame: usize,
    pub(super) path: PathBuf,
    pub(super) bytes: u64,
    pub(super) sha256: [u8; 32],
}

pub(super) fn sha256(bytes: &[u8]) -> [u8; 32] {
    Sha256::digest(bytes).into()
}

fn hex(hash: &[u8; 32]) -> String {
    hash.iter().map(|b| format!("{b:02x}")).collect()
}

/// A name or pattern in a TSV field: backslash, tab, newline and carriage return escaped.
fn escape(text: &str) -> String {
    text.replace('\\', "\\\\")
        .replace('\t', "\\t")
        .replace('\n', "\\n")
        .replace('\r', "\\r")
}

fn unescape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut chars = text.chars();
    while let Some(c) = chars.next() {
        if c != '\\' {
            out.push(c);
            continue;
        }
        match chars.next() {
            Some('t') => out.push('\t'),
            Some('n') => out.push('\n'),
            Some('r') => out.push('\r'),
            Some(other) => out.push(other),
            None => out.push('\\'),
        }
    }
    out
}

/// The directory the manifest goes in: the pattern's part before the frame number, up to its
/// last `/`, so that every frame's file lies under it.
pub(super) fn manifest_dir(output: &Output) -> Option<PathBuf> {
    let Output::Files { prefix, .. } = output else {
        return None;
    };
    if prefix.ends_with('/') {
        return Some(PathBuf::from(prefix));
    }
    Some(
        Path::new(prefix)
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .map_or_else(|| PathBuf::from("."), Path::to_owned),
    )
}

pub(super) fn manifest_name(shard: Option<Shard>) -> String {
    match shard {
        Some(Shard { index, count }) if count > 1 => {
            format!("manifest-shard-{index}-of-{count}.tsv")
        }
        _ => "manifest.tsv".to_owned(),
    }
}

/// Writes the manifest of this run's shard: the frames it wrote (`entries`) and those an
/// earlier run left complete (`skipped`, hashed here from their files), through a temporary
/// and a rename.
pub(super) fn write_manifest(
    output: &Output,
    pattern: &str,
    frames: usize,
    shard: Option<Shard>,
    entries: Vec<ManifestEntry>,
    skipped: &[usize],
    sync: bool,
) -> anyhow::Result<()> {
    let Some(dir) = manifest_dir(output) else {
        return Ok(());
    };
    let mut rows: BTreeMap<usize, ManifestEntry> = BTreeMap::new();
    for &frame in skipped {
        let path = output
            .file(frame)
            .context("internal: a skipped frame has no file")?;
        let bytes = std::fs::read(&path)
            .with_context(|| format!("reading {} for the manifest", path.display()))?;
        rows.insert(
            frame,
            ManifestEntry {
                frame,
                path,
                bytes: bytes.len() as u64,
                sha256: sha256(&bytes),
            },
        );
    }
    for entry in entries {
        rows.insert(entry.frame, entry);
    }
    let Shard { index, count } = shard.unwrap_or(Shard { index: 0, count: 1 });
    let mut text = format!(
        "{MAGIC}\nframes\t{frames}\nshard\t{index}/{count}\npattern\t{}\n{COLUMNS}\n",
        escape(pattern)
    );
    for entry in rows.values() {
        // Every frame's path starts with the manifest's directory (see `manifest_dir`).
        let name = if dir == Path::new(".") {
            entry.path.as_path()
        } else {
            entry.path.strip_prefix(&dir).unwrap_or(&entry.path)
        };
        text.push_str(&format!(
            "{}\t{}\t{}\t{}\n",
            entry.frame,
            escape(&name.to_string_lossy()),
            entry.bytes,
            hex(&entry.sha256)
        ));
    }
    write_frame(&dir.join(manifest_name(shard)), text.as_bytes(), sync)
}

/// A manifest as read back.
struct Manifest {
    name: String,
    frames: usize,
    shard: Shard,
    pattern: String,
    rows: Vec<(usize, String, u64, String)>,
}

/// Reads one manifest; problems with its lines go to `problems`, and a header that does not
/// parse makes it None.
fn read_manifest(path: &Path, name: &str, problems: &mut Vec<String>) -> Option<Manifest> {
    let text = match std::fs::read_to_string(path) {
        Ok(text) => text,
        Err(e) => {
            problems.push(format!("{name}: cannot be read: {e}"));
            return None;
        }
    };
    let lines: Vec<&str> = text.lines().collect();
    let field = |n: usize, key: &str| -> Result<&str, String> {
        match lines.get(n).and_then(|line| line.split_once('\t')) {
            Some((k, value)) if k == key => Ok(value),
            _ => Err(format!("{name}: line {}: not the {key:?} line", n + 1)),
        }
    };
    let header = || -> Result<(usize, Shard, String), String> {
        if lines.first() != Some(&MAGIC) {
            return Err(format!("{name}: line 1 is not {MAGIC:?}"));
        }
        let frames = field(1, "frames")?
            .parse::<usize>()
            .map_err(|e| format!("{name}: line 2: the frame count: {e}"))?;
        let shard = match super::parse_shard(field(2, "shard")?) {
            Ok(super::ShardArg::Fixed(shard)) => shard,
            _ => return Err(format!("{name}: line 3: the shard is not I/N")),
        };
        let pattern = unescape(field(3, "pattern")?);
        if lines.get(4) != Some(&COLUMNS) {
            return Err(format!("{name}: line 5 is not {COLUMNS:?}"));
        }
        Ok((frames, shard, pattern))
    };
    let (frames, shard, pattern) = match header() {
        Ok(header) => header,
        Err(problem) => {
            problems.push(problem);
            return None;
        }
    };
    let mut rows = Vec::new();
    for (n, line) in lines.iter().enumerate().skip(5) {
        let fields: Vec<&str> = line.split('\t').collect();
        let row = match fields[..] {
            [frame, file, bytes, hash] => frame
                .parse::<usize>()
                .ok()
                .zip(bytes.parse::<u64>().ok())
                .filter(|_| hash.len() == 64)
                .map(|(frame, bytes)| (frame, unescape(file), bytes, hash.to_owned())),
            _ => None,
        };
        match row {
            Some(row) => rows.push(row),
            None => problems.push(format!(
                "{name}: line {}: not frame, file, bytes and SHA-256",
                n + 1
            )),
        }
    }
    Some(Manifest {
        name: name.to_owned(),
        frames,
        shard,
        pattern,
        rows,
    })
}

/// `relief capture --verify DIR`: every shard's manifest there, every frame of the job listed
/// once, each file present with its size and hash. Prints a line per problem and a last line;
/// exit status 1 when there are problems.
pub(super) fn verify(dir: &Path) -> anyhow::Result<()> {
    let entries = std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))?;
    let mut names: Vec<String> = entries
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|name| {
            name == "manifest.tsv"
                || (name.starts_with("manifest-shard-") && name.ends_with(".tsv"))
        })
        .collect();
    names.sort();
    let mut problems = Vec::new();
    let manifests: Vec<Manifest> = names
        .iter()
        .filter_map(|name| read_manifest(&dir.join(name), name, &mut problems))
        .collect();
    let frames = check_manifests(dir, &manifests, &mut problems);
    if names.is_empty() {
        problems.push(format!(
            "{}: no manifest (manifest.tsv or manifest-shard-I-of-N.tsv)",
            dir.display()
        ));
    }
    for problem in &problems {
        out!("{problem}");
    }
    match problems.len() {
        0 => {
            out!("{frames} frames verified");
            Ok(())
        }
        1 => {
            out!("1 problem");
            Err(Exit(1).into())
        }
        n => {
            out!("{n} problems");
            Err(Exit(1).into())
        }
    }
}

/// The checks across the manifests and against the files; returns the job's frame count.
fn check_manifests(dir: &Path, manifests: &[Manifest], problems: &mut Vec<String>) -> usize {
    let Some(first) = manifests.first() else {
        return 0;
    };
    let (frames, count, pattern) = (first.frames, first.shard.count, &first.pattern);
    let mut by_shard: BTreeMap<usize, &Manifest> = BTreeMap::new();
    for manifest in manifests {
        let name = &manifest.name;
        if (manifest.frames, manifest.shard.count, &manifest.pattern) != (frames, count, pattern) {
            problems.push(format!(
                "{name}: a different job ({} frames in {} shard(s) of {:?}) from {}'s ({frames} \
                 frames in {count} shard(s) of {pattern:?})",
                manifest.frames, manifest.shard.count, manifest.pattern, first.name
            ));
            continue;
        }
        if *name != manifest_name(Some(manifest.shard)) {
            problems.push(format!(
                "{name}: its header says shard {}/{count}",
                manifest.shard.index
            ));
            continue;
        }
        by_shard.insert(manifest.shard.index, manifest);
    }
    for index in 0..count {
        if !by_shard.contains_key(&index) {
            problems.push(format!(
                "shard {index}/{count}: no manifest ({} is missing)",
                manifest_name(Some(Shard { index, count }))
            ));
        }
    }
    let mut listed: BTreeMap<usize, usize> = BTreeMap::new();
    for (&index, manifest) in &by_shard {
        for (frame, file, bytes, hash) in &manifest.rows {
            let name = &manifest.name;
            if *frame >= frames || frame % count != index {
                problems.push(format!(
                    "{name}: frame {frame} is not one of shard {index}/{count}'s frames"
                ));
                continue;
            }
            *listed.entry(*frame).or_default() += 1;
            check_file(dir, *frame, file, *bytes, hash, problems);
        }
    }
    for frame in 0..frames {
        let shard = frame % count;
        match listed.get(&frame) {
            // A missing shard is one problem, not one per frame.
            None if by_shard.contains_key(&shard) => problems.push(format!(
                "frame {frame}: not in {}",
                manifest_name(Some(Shard {
                    index: shard,
                    count
                }))
            )),
            Some(&n) if n > 1 => problems.push(format!("frame {frame}: listed {n} times")),
            _ => {}
        }
    }
    frames
}

/// One frame's file against its manifest row.
fn check_file(
    dir: &Path,
    frame: usize,
    file: &str,
    bytes: u64,
    hash: &str,
    problems: &mut Vec<String>,
) {
    let path = dir.join(file);
    match std::fs::read(&path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            problems.push(format!("frame {frame}: {file} is missing"));
        }
        Err(e) => problems.push(format!("frame {frame}: {file}: {e}")),
        Ok(data) if data.len() as u64 != bytes => problems.push(format!(
            "frame {frame}: {file} is {} bytes, the manifest says {bytes}",
            data.len()
        )),
        Ok(data) if hex(&sha256(&data)) != hash.to_ascii_lowercase() => problems.push(format!(
            "frame {frame}: {file}'s SHA-256 is not the manifest's"
        )),
        Ok(_) => {}
    }
}
