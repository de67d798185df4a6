//! The default scene against a committed golden, one per driver (lavapipe and SwiftShader):
//! exact bytes when the driver and the processor (what a CPU driver compiles its shaders for:
//! `compare::cpu_fingerprint`) are the ones its golden was recorded on, FLIP mean within
//! tolerance otherwise (against lavapipe's golden on a driver with none). A missing golden
//! fails; this test never writes one (scripts/record-golden does, by hand).

mod common;

use std::{path::Path, process::Command};

use image::RgbaImage;
use relief::compare::{self, Verdict};

/// FLIP mean allowed on another driver. testing.md's calibration: benign changes (±1 LSB, a
/// 0.16-texel slide, a 0.5° light move) score ≤ 0.032; a flipped green channel or a flat map
/// ≥ 0.249. The tests below check that the broken maps of this scene land above it.
const FLIP_TOLERANCE: f32 = 0.05;

/// The goldens, one per driver, each with the driver string and the processor it was
/// recorded on (scripts/record-golden writes them): lavapipe's first, the one a driver
/// without its own golden is compared with.
const GOLDENS: [&str; 2] = [
    "tests/golden/default-512",
    "tests/golden/default-512-swiftshader",
];

fn read_recorded(path: &str) -> String {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{path}: {e}; record it with scripts/record-golden"))
        .trim()
        .to_owned()
}

/// A golden and what it was recorded on: the driver, and the processor where the driver
/// runs on the CPU.
struct Golden {
    path: String,
    image: RgbaImage,
    driver: String,
    cpu: String,
}

fn load(stem: &str) -> Golden {
    let path = format!("{stem}.png");
    let image = image::open(&path)
        .unwrap_or_else(|e| panic!("{path}: {e}; record it with scripts/record-golden"))
        .to_rgba8();
    Golden {
        image,
        driver: read_recorded(&format!("{stem}.driver")),
        cpu: read_recorded(&format!("{stem}.cpu")),
        path,
    }
}

impl Golden {
    fn recorded_on(&self) -> String {
        format!("{} || {}", self.driver, self.cpu)
    }
}

/// The golden recorded on this driver, else lavapipe's.
fn golden_for(driver: &str) -> Golden {
    let goldens: Vec<Golden> = GOLDENS.iter().map(|stem| load(stem)).collect();
    let mine = goldens.iter().position(|g| driver.starts_with(&g.driver));
    goldens
        .into_iter()
        .nth(mine.unwrap_or(0))
        .expect("lavapipe's golden")
}

/// lavapipe's golden.
fn golden() -> (RgbaImage, String) {
    let golden = load(GOLDENS[0]);
    let recorded_on = golden.recorded_on();
    (golden.image, recorded_on)
}

/// The driver and processor the test runs on, in the form of `golden`'s.
fn current_driver() -> String {
    let renderer = common::renderer();
    let info = renderer.device_info();
    let driver = format!("{} | {}", info.name, info.driver);
    common::finish(renderer);
    format!("{driver} || {}", compare::cpu_fingerprint())
}

/// Renders the default scene through the CLI, as a user would, with validation on.
fn render_cli(name: &str, extra: &[&str]) -> RgbaImage {
    render_cli_with(name, extra, &[])
}

/// As [`render_cli`], with environment variables set (`Some`) or removed (`None`) for the
/// process.
fn render_cli_with(name: &str, extra: &[&str], env: &[(&str, Option<&str>)]) -> RgbaImage {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("golden");
    std::fs::create_dir_all(&dir).expect("temp dir");
    let out = dir.join(format!("{name}.png"));
    let mut command = Command::new(env!("CARGO_BIN_EXE_relief"));
    command
        .args(["render", "--validate", "--out"])
        .arg(&out)
        .args(extra);
    for (key, value) in env {
        match value {
            Some(value) => command.env(key, value),
            None => command.env_remove(key),
        };
    }
    let output = command.output().expect("run relief");
    assert!(
        output.status.success(),
        "relief failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    image::open(&out).expect("relief wrote a PNG").to_rgba8()
}

#[test]
fn default_scene_matches_golden() {
    let actual = render_cli("default", &[]);
    let driver = current_driver();
    let golden = golden_for(&driver);
    let recorded_on = golden.recorded_on();
    let exact = driver == recorded_on;
    if !exact {
        // Not silent: where the exact check cannot apply, say so on stderr and in a notes
        // file `.ci/run` prints at the end, whether the test passes or not.
        let note = format!(
            "golden: {} was recorded on {recorded_on:?}; running on {driver:?}, so the exact check falls back to FLIP <= {FLIP_TOLERANCE} (relief conform judges such a driver pixel by pixel)\n",
            golden.path
        );
        eprint!("{note}");
        let notes = Path::new(env!("CARGO_TARGET_TMPDIR")).join("test-notes.txt");
        let _ = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(notes)
            .and_then(|mut file| std::io::Write::write_all(&mut file, note.as_bytes()));
    }
    let (verdict, difference) =
        compare::against_golden(&actual, &golden.image, exact, FLIP_TOLERANCE).expect("same size");
    if verdict != Verdict::Pass {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("golden-failures");
        compare::write_failure_images(&dir, "default-512", &actual, &golden.image)
            .expect("write failure images");
        eprintln!("{verdict:?}: {difference:?}; images in {}", dir.display());
    }
    assert_ne!(
        verdict,
        Verdict::Fail,
        "default scene differs from {} ({difference:?}); exact = {exact} (recorded on {recorded_on:?}, running on {driver:?})",
        golden.path
    );
}

/// The two drivers' goldens are both the default scene: within the tolerance of each other
/// (so neither was recorded from a broken frame), and not the same bits (so each driver's
/// exact check is its own).
#[test]
fn the_drivers_goldens_agree_within_the_tolerance() {
    let lavapipe = load(GOLDENS[0]);
    let swiftshader = load(GOLDENS[1]);
    assert!(
        lavapipe.driver.starts_with("llvmpipe"),
        "{}",
        lavapipe.driver
    );
    assert!(
        swiftshader.driver.starts_with("SwiftShader"),
        "{}",
        swiftshader.driver
    );
    let (verdict, difference) =
        compare::against_golden(&swiftshader.image, &lavapipe.image, false, FLIP_TOLERANCE)
            .expect("same size");
    assert_ne!(verdict, Verdict::Fail, "{difference:?}");
    assert!(swiftshader.image.as_raw() != lavapipe.image.as_raw());
    eprintln!("SwiftShader's golden against lavapipe's: {difference:?}");
}

#[test]
fn golden_tolerance_rejects_broken_normal_maps() {
    let golden = golden_for(&current_driver()).image;
    for (name, flags) in [
        ("no-normal-map", &["--no-normal-map"][..]),
        ("green-flipped", &["--normal-y", "down"][..]),
    ] {
        let broken = render_cli(name, flags);
        let (verdict, difference) =
            compare::against_golden(&broken, &golden, false, FLIP_TOLERANCE).expect("same size");
        eprintln!("{name} against the golden: {difference:?}");
        assert_eq!(
            verdict,
            Verdict::Fail,
            "{name} passed the tolerant comparison: {difference:?}"
        );
    }
}

#[test]
fn frames_are_deterministic_within_a_process() {
    let mut renderer = common::renderer();
    let frame = common::default_frame(&mut renderer, 200, 150);
    let first = renderer.render(&frame).expect("render");
    for _ in 0..3 {
        assert!(
            renderer.render(&frame).expect("render") == first,
            "a repeated frame differs"
        );
    }
    common::finish(renderer);
}

/// What decides the bits, measured: lavapipe compiles for the host's instruction set, so the
/// same driver narrowed to SSE4.1 (`GALLIUM_OVERRIDE_CPU_CAPS`, which Mesa reads) renders
/// other low bits. Its fingerprint differs from the golden's, so the exact check does not
/// apply there; the exact check would fail it, and the tolerance passes it.
#[test]
fn another_instruction_set_changes_the_bits_and_the_fingerprint() {
    let (golden, recorded_on) = golden();
    // On lavapipe whichever driver the suite runs on: this measures what Mesa reads.
    let manifest = common::lavapipe_manifest();
    let lavapipe = [
        ("VK_ICD_FILENAMES", Some(manifest.as_str())),
        ("RELIEF_DEVICE", Some("lavapipe")),
    ];
    let narrowed = render_cli_with(
        "sse4.1",
        &[],
        &[
            lavapipe[0],
            lavapipe[1],
            ("GALLIUM_OVERRIDE_CPU_CAPS", Some("sse4.1")),
        ],
    );
    // Native even when the tests themselves run under an override.
    let native = render_cli_with(
        "native",
        &[],
        &[
            lavapipe[0],
            lavapipe[1],
            ("GALLIUM_OVERRIDE_CPU_CAPS", None),
        ],
    );
    assert!(
        narrowed.as_raw() != native.as_raw(),
        "SSE4.1 rendered the same bits"
    );
    // The exact check is for the recording's processor only: the narrowed run is not it.
    assert!(
        !recorded_on.contains("GALLIUM_OVERRIDE_CPU_CAPS"),
        "the golden was recorded with an override: {recorded_on}"
    );
    let (exact, difference) =
        compare::against_golden(&narrowed, &golden, true, FLIP_TOLERANCE).expect("same size");
    assert_eq!(exact, Verdict::Fail, "{difference:?}");
    let (tolerant, difference) =
        compare::against_golden(&narrowed, &golden, false, FLIP_TOLERANCE).expect("same size");
    assert_ne!(tolerant, Verdict::Fail, "{difference:?}");
    eprintln!("SSE4.1 against the golden: {difference:?}");
}
