//! The corpus of real-world quirks and hostile inputs (`tests/corpus/`, written by
//! `scripts/make-corpus`; fuzz findings in `tests/corpus/fuzz/`): each entry of
//! `tests/corpus/expected.txt` is run as a user runs it, `relief render ARGS`, and must give
//! its expected outcome: a picture (with the warnings named), or one error line naming the
//! file and the cause, exit status 1, no panic, no output file.

use std::{path::Path, process::Command};

struct Case {
    args: Vec<String>,
    renders: bool,
    needles: Vec<String>,
}

fn cases() -> Vec<Case> {
    let text = std::fs::read_to_string(corpus().join("expected.txt")).expect("expected.txt");
    text.lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
        .map(|line| {
            let (args, outcome) = line.split_once(" => ").expect("ARGS => OUTCOME");
            let (kind, needles) = outcome.split_once(": ").unwrap_or((outcome, ""));
            Case {
                args: args.split_whitespace().map(String::from).collect(),
                renders: match kind {
                    "renders" => true,
                    "fails" => false,
                    other => panic!("{line}: unknown outcome {other:?}"),
                },
                needles: needles
                    .split("; ")
                    .filter(|n| !n.is_empty())
                    .map(String::from)
                    .collect(),
            }
        })
        .collect()
}

fn corpus() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/corpus"))
}

/// Runs one case; returns what went wrong, if anything.
fn check(case: &Case, out_dir: &Path) -> Option<String> {
    let out = out_dir.join("out.png");
    let _ = std::fs::remove_file(&out);
    let mut command = Command::new(env!("CARGO_BIN_EXE_relief"));
    command.current_dir(corpus()).arg("render").args(&case.args);
    command.args(["--size", "32x32", "--out"]).arg(&out);
    if case.renders {
        command.arg("--validate");
    }
    let output = command.output().expect("run relief");
    let stderr = String::from_utf8_lossy(&output.stderr);
    let name = case.args.join(" ");
    if stderr.contains("panicked") || output.status.code() == Some(101) {
        return Some(format!("{name}: panicked: {stderr}"));
    }
    if case.renders {
        if !output.status.success() {
            return Some(format!("{name}: should render, failed: {stderr}"));
        }
        match image::open(&out) {
            Ok(image) if image.width() == 32 && image.height() == 32 => {}
            other => return Some(format!("{name}: output unreadable: {:?}", other.err())),
        }
        for needle in &case.needles {
            if !stderr.contains(needle.as_str()) {
                return Some(format!("{name}: no warning with {needle:?}: {stderr}"));
            }
        }
    } else {
        if output.status.code() != Some(1) {
            return Some(format!(
                "{name}: should fail with exit 1, got {:?}: {stderr}",
                output.status.code()
            ));
        }
        let errors: Vec<&str> = stderr
            .lines()
            .filter(|l| l.starts_with("relief: error"))
            .collect();
        if errors.len() != 1 {
            return Some(format!("{name}: want one error line: {stderr}"));
        }
        for needle in &case.needles {
            if !errors[0].contains(needle.as_str()) {
                return Some(format!("{name}: error lacks {needle:?}: {}", errors[0]));
            }
        }
        if out.exists() {
            return Some(format!("{name}: failed but left {}", out.display()));
        }
    }
    None
}

#[test]
fn every_corpus_file_renders_or_fails_as_expected() {
    let cases = cases();
    assert!(cases.len() >= 60, "the corpus has {} cases", cases.len());
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("corpus");
    // Two workers: the machine has two cores, each case is a process of its own.
    let failures: Vec<String> = std::thread::scope(|scope| {
        let halves: Vec<_> = (0..2)
            .map(|worker| {
                let dir = dir.join(worker.to_string());
                let cases = &cases;
                scope.spawn(move || {
                    std::fs::create_dir_all(&dir).expect("temp dir");
                    cases
                        .iter()
                        .skip(worker)
                        .step_by(2)
                        .filter_map(|case| check(case, &dir))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        halves
            .into_iter()
            .flat_map(|h| h.join().expect("worker"))
            .collect()
    });
    assert!(
        failures.is_empty(),
        "{} of {} cases:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}

#[test]
fn fuzz_findings_fail_cleanly_or_load() {
    let dir = corpus().join("fuzz");
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return; // no findings yet
    };
    for entry in entries.flatten() {
        let bytes = std::fs::read(entry.path()).expect("read finding");
        let (obj, mtl) = match bytes.iter().position(|&b| b == 0) {
            Some(at) => (&bytes[..at], &bytes[at + 1..]),
            None => (&bytes[..], &[][..]),
        };
        // Must return (Ok or Err), not panic or hang.
        let result = relief::scene::load_obj_in_memory(
            Path::new("fuzz/model.obj"),
            obj,
            &[("model.mtl", mtl)],
        );
        if let Err(e) = result {
            assert!(
                !e.to_string().contains('\n'),
                "{}: {e}",
                entry.path().display()
            );
        }
    }
}
