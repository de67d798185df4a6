//! `--environment`: the panorama read and prefiltered, or its prefiltered levels read back
//! from the cache beside the pipeline cache, keyed by the file's content (SHA-256) and the
//! prefilter's revision. The cache holds what the renderer uploads (RGBA16F), so a cached
//! environment draws the same frames as a fresh one.

use std::path::{Path, PathBuf};

use relief::{
    scene::{InputLimits, PREFILTER_REVISION, SPECULAR_FACE_SIZE, SPECULAR_LEVELS},
    Environment, PrefilteredEnvironment,
};

use super::SceneArgs;

/// The first bytes of a cache file, with the layout's version.
const MAGIC: &[u8; 12] = b"relief-env1\n";

/// An environment read: prefiltered already (from the cache, or on the CPU), or to be
/// prefiltered on the device once there is one.
pub(super) enum ReadEnvironment {
    Ready(PrefilteredEnvironment),
    ToPrefilter {
        environment: Environment,
        cache: Option<PathBuf>,
    },
}

/// The environment `--environment` names (a file, or `studio`), read (on a loader thread,
/// while the device starts).
pub(super) fn read_environment(
    args: &SceneArgs,
    limits: &InputLimits,
) -> anyhow::Result<Option<ReadEnvironment>> {
    let Some(path) = &args.environment else {
        return Ok(None);
    };
    if path.as_os_str() == "none" {
        return Ok(None);
    }
    if path.as_os_str() == "studio" {
        return studio(args).map(Some);
    }
    let cache_dir = args.gpu.pipeline_cache_dir();
    // Bounded as the library bounds it (a regular file, the texture limit).
    let bytes = Environment::read_file(path, limits)?;
    let cached = cache_dir.map(|dir| cache_file(&dir, Source::File(&bytes)));
    let made = || Ok(Environment::load_bytes(&bytes, path, limits)?);
    cached_or_read(args, cached, made).map(Some)
}

/// The built-in studio, from the cache or made.
pub(super) fn studio(args: &SceneArgs) -> anyhow::Result<ReadEnvironment> {
    let cached = args
        .gpu
        .pipeline_cache_dir()
        .map(|dir| cache_file(&dir, Source::Studio));
    cached_or_read(args, cached, || Ok(Environment::studio()))
}

/// What a cached environment was made from.
enum Source<'a> {
    /// A file's bytes.
    File(&'a [u8]),
    /// `Environment::studio`.
    Studio,
}

/// The cache file's environment, else the one `make` makes: prefiltered here and cached
/// with `--prefilter cpu`, else left for the device.
fn cached_or_read(
    args: &SceneArgs,
    cache: Option<PathBuf>,
    make: impl FnOnce() -> anyhow::Result<Environment>,
) -> anyhow::Result<ReadEnvironment> {
    if let Some(prefiltered) = cache.as_deref().and_then(read_cache) {
        return Ok(ReadEnvironment::Ready(prefiltered));
    }
    let environment = make()?;
    if args.prefilter == super::PrefilterOn::Gpu {
        return Ok(ReadEnvironment::ToPrefilter { environment, cache });
    }
    let prefiltered = environment.prefilter();
    store(cache.as_deref(), &prefiltered);
    Ok(ReadEnvironment::Ready(prefiltered))
}

/// The environment prefiltered: on the device when it was left for it (on the CPU, with a
/// note, when the device's storage buffers cannot hold the panorama), then cached.
pub(super) fn prefiltered(
    read: ReadEnvironment,
    renderer: &mut relief::Renderer,
) -> anyhow::Result<PrefilteredEnvironment> {
    let (environment, cache) = match read {
        ReadEnvironment::Ready(prefiltered) => return Ok(prefiltered),
        ReadEnvironment::ToPrefilter { environment, cache } => (environment, cache),
    };
    let prefiltered = match renderer.prefilter_environment(&environment) {
        Ok(prefiltered) => prefiltered,
        Err(relief::Error::Unsupported(why)) => {
            eprintln!("relief: note: the environment is prefiltered on the CPU: {why}");
            environment.prefilter()
        }
        Err(e) => return Err(e.into()),
    };
    crate::timings::mark("environment prefiltered on the device");
    store(cache.as_deref(), &prefiltered);
    Ok(prefiltered)
}

/// Writes the cache file, if there is one; a failure is a warning (the frame goes on).
fn store(cache: Option<&Path>, prefiltered: &PrefilteredEnvironment) {
    if let Some(file) = cache {
        if let Err(e) = write_cache(file, prefiltered) {
            eprintln!(
                "relief: warning: prefiltered environment not cached in {}: {e}",
                file.display()
            );
        }
    }
}

/// `DIR/environments/<SHA-256 of the revision and the source>.bin`.
fn cache_file(dir: &Path, source: Source<'_>) -> PathBuf {
    use sha2::{Digest, Sha256};
    let mut hasher = Sha256::new();
    hasher.update(PREFILTER_REVISION.to_le_bytes());
    match source {
        Source::File(bytes) => {
            hasher.update(b"file");
            hasher.update(bytes);
        }
        Source::Studio => hasher.update(b"studio"),
    }
    let name: String = hasher
        .finalize()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    dir.join("environments").join(format!("{name}.bin"))
}

/// The bytes a cache file holds: the magic, the nine coefficients (f32), then every level's
/// texels as RGBA16F, level 0 first.
fn cache_bytes(prefiltered: &PrefilteredEnvironment) -> Vec<u8> {
    let mut bytes = MAGIC.to_vec();
    for c in prefiltered.irradiance.iter().flatten() {
        bytes.extend_from_slice(&c.to_le_bytes());
    }
    for texel in prefiltered.specular.iter().flatten() {
        for c in texel {
            let half = half::f16::from_f32(c.min(65504.0));
            bytes.extend_from_slice(&half.to_le_bytes());
        }
    }
    bytes
}

/// A cache file's environment, or `None` when it is missing, short or of another layout
/// (then it is made anew and written over).
fn read_cache(file: &Path) -> Option<PrefilteredEnvironment> {
    let bytes = std::fs::read(file).ok()?;
    let rest = bytes.strip_prefix(MAGIC)?;
    let texels: usize = (0..SPECULAR_LEVELS)
        .map(|k| 6 * ((SPECULAR_FACE_SIZE >> k) as usize).pow(2))
        .sum();
    if rest.len() != 27 * 4 + texels * 8 {
        return None;
    }
    let (coefficients, levels) = rest.split_at(27 * 4);
    let floats: Vec<f32> = coefficients
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    let irradiance = std::array::from_fn(|i| [floats[3 * i], floats[3 * i + 1], floats[3 * i + 2]]);
    let mut halves = levels
        .chunks_exact(2)
        .map(|h| half::f16::from_le_bytes([h[0], h[1]]).to_f32());
    let specular = (0..SPECULAR_LEVELS)
        .map(|k| {
            let count = 6 * ((SPECULAR_FACE_SIZE >> k) as usize).pow(2);
            (0..count)
                .map(|_| std::array::from_fn(|_| halves.next().unwrap_or(0.0)))
                .collect()
        })
        .collect();
    let prefiltered = PrefilteredEnvironment {
        specular,
        irradiance,
    };
    // A damaged file is a miss, made anew, never an upload the renderer refuses.
    let finite = |c: &f32| c.is_finite() && *c >= 0.0;
    let sound = prefiltered.specular.iter().flatten().flatten().all(finite)
        && prefiltered
            .irradiance
            .iter()
            .flatten()
            .all(|c| c.is_finite());
    sound.then_some(prefiltered)
}

fn write_cache(file: &Path, prefiltered: &PrefilteredEnvironment) -> anyhow::Result<()> {
    use std::io::Write as _;
    if let Some(dir) = file.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let bytes = cache_bytes(prefiltered);
    super::write_atomically(file, |mut out| Ok(out.write_all(&bytes)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cached_environment_reads_back_as_uploaded() {
        let prefiltered = Environment::studio().prefilter();
        let dir = std::env::temp_dir().join(format!("relief-env-cache-{}", std::process::id()));
        let file = cache_file(&dir, Source::File(b"some panorama"));
        write_cache(&file, &prefiltered).expect("write");
        let read = read_cache(&file).expect("read back");
        assert_eq!(read.irradiance, prefiltered.irradiance);
        // Each texel as the upload rounds it to half precision.
        for (a, b) in read
            .specular
            .iter()
            .flatten()
            .zip(prefiltered.specular.iter().flatten())
        {
            for (x, y) in a.iter().zip(b) {
                assert_eq!(*x, half::f16::from_f32(*y).to_f32());
            }
        }
        // A short file is not an environment.
        let bytes = std::fs::read(&file).expect("read");
        std::fs::write(&file, &bytes[..bytes.len() - 2]).expect("truncate");
        assert!(read_cache(&file).is_none());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
