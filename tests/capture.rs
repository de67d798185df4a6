//! `relief capture`, run as a user runs it: frames complete and in order, byte-identical
//! whichever sharding, job count or frames in flight made them, resumable, raw frames on
//! stdout, float outputs, the pipeline cache, and bad input refused before any frame with
//! no partial file ever.

mod common;

use std::{
    path::{Path, PathBuf},
    process::{Command, Output},
    time::{Duration, Instant},
};

fn temp_dir(name: &str) -> PathBuf {
    common::scratch_dir("capture", name)
}

/// Runs `relief ARGS` in `dir` under `sh -c PREFIX`, stdout into `dir/stdout`, killed after
/// 60 s: a hang fails the test instead of hanging it. The pipeline cache lives in `dir`.
fn relief_in(dir: &Path, prefix: &str, args: &[&str]) -> (Output, Vec<u8>) {
    relief_env(dir, prefix, &[], args)
}

/// The variables a batch system sets, which `--shard slurm` and `--shard k8s` read: removed
/// from every run (the tests may run inside a Slurm job), set where a test gives them.
const BATCH_VARIABLES: [&str; 5] = [
    "SLURM_ARRAY_TASK_ID",
    "SLURM_ARRAY_TASK_COUNT",
    "SLURM_ARRAY_TASK_MIN",
    "SLURM_ARRAY_TASK_MAX",
    "JOB_COMPLETION_INDEX",
];

/// `relief_in` with environment variables set on the command.
fn relief_env(dir: &Path, prefix: &str, env: &[(&str, &str)], args: &[&str]) -> (Output, Vec<u8>) {
    let mut script = format!("{prefix} exec \"$0\"");
    for i in 0..args.len() {
        script.push_str(&format!(" \"${{{}}}\"", i + 1));
    }
    // Both streams go to files: a pipe that nobody reads while the child runs could fill
    // and block it.
    let stdout_path = dir.join("stdout");
    let stderr_path = dir.join("stderr");
    let stdout = std::fs::File::create(&stdout_path).expect("stdout file");
    let stderr = std::fs::File::create(&stderr_path).expect("stderr file");
    let mut command = Command::new("sh");
    for name in BATCH_VARIABLES {
        command.env_remove(name);
    }
    let mut child = command
        .envs(env.iter().copied())
        .arg("-c")
        .arg(&script)
        .arg(env!("CARGO_BIN_EXE_relief"))
        .args(args)
        .current_dir(dir)
        .env("XDG_CACHE_HOME", dir.join("cache"))
        .stdout(stdout)
        .stderr(stderr)
        .spawn()
        .expect("run relief");
    let start = Instant::now();
    while child.try_wait().expect("wait").is_none() {
        if start.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            panic!("relief {args:?} hung for 60 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut output = child.wait_with_output().expect("output");
    output.stderr = std::fs::read(&stderr_path).expect("stderr");
    let bytes = std::fs::read(&stdout_path).expect("stdout");
    let _ = std::fs::remove_file(&stdout_path);
    let _ = std::fs::remove_file(&stderr_path);
    (output, bytes)
}

fn capture(dir: &Path, args: &[&str]) -> Output {
    let mut all = vec!["capture", "--size", "64x48", "--quiet"];
    all.extend_from_slice(args);
    let (output, _) = relief_in(dir, "", &all);
    assert!(
        output.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    output
}

/// The files of a directory but the manifests (`manifest*.tsv`, checked on their own),
/// sorted, with their bytes; fails on any temporary left.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .expect("read dir")
        .flatten()
        .filter(|e| e.path().is_file())
        .filter(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            !(name.starts_with("manifest") && name.ends_with(".tsv"))
        })
        .map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            assert!(!name.ends_with(".tmp"), "a temporary file was left: {name}");
            (name, std::fs::read(e.path()).expect("read"))
        })
        .collect();
    files.sort();
    files
}

fn pixels(png: &[u8]) -> image::RgbaImage {
    image::load_from_memory(png).expect("a PNG").to_rgba8()
}

#[test]
fn frames_are_the_same_bytes_whatever_the_sharding_jobs_or_frames_in_flight() {
    let dir = temp_dir("identity");
    let one = dir.join("one");
    let sharded = dir.join("sharded");
    std::fs::create_dir_all(&one).unwrap();
    std::fs::create_dir_all(&sharded).unwrap();
    capture(
        &one,
        &[
            "--orbit",
            "7",
            "--out",
            "f/%03d.png",
            "--jobs",
            "1",
            "--in-flight",
            "1",
        ],
    );
    for (shard, jobs, in_flight) in [("0/3", "2", "3"), ("1/3", "1", "2"), ("2/3", "3", "1")] {
        capture(
            &sharded,
            &[
                "--orbit",
                "7",
                "--out",
                "f/%03d.png",
                "--shard",
                shard,
                "--jobs",
                jobs,
                "--in-flight",
                in_flight,
            ],
        );
    }
    let (a, b) = (files(&one.join("f")), files(&sharded.join("f")));
    let names: Vec<&str> = a.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        ["000.png", "001.png", "002.png", "003.png", "004.png", "005.png", "006.png"]
    );
    assert!(a == b, "a sharded capture's frames differ from one run's");
    // Each frame is a different view, and frame 0 is the default render's view.
    for pair in a.windows(2) {
        assert_ne!(
            pixels(&pair[0].1),
            pixels(&pair[1].1),
            "{} repeats",
            pair[1].0
        );
    }
    let (render, _) = relief_in(
        &one,
        "",
        &["render", "--size", "64x48", "--out", "render.png"],
    );
    assert!(render.status.success());
    let rendered = std::fs::read(one.join("render.png")).unwrap();
    assert!(
        pixels(&rendered) == pixels(&a[0].1),
        "orbit frame 0 is not the default view"
    );
}

#[test]
fn resume_skips_complete_frames_and_redoes_cut_ones() {
    let dir = temp_dir("resume");
    capture(&dir, &["--orbit", "6", "--out", "f/%d.png"]);
    let whole = files(&dir.join("f"));
    // A half-done job: frame 2 cut short (as a power cut could leave it), frame 4 missing,
    // frame 5 a whole PNG of another size, a temporary left by a killed run; frame 1 whole
    // but not what this run would draw (frame 3's picture), which resume trusts and keeps.
    let cut = &whole[2].1;
    std::fs::write(dir.join("f/2.png"), &cut[..cut.len() - 5]).unwrap();
    std::fs::remove_file(dir.join("f/4.png")).unwrap();
    std::fs::write(dir.join("f/1.png"), &whole[3].1).unwrap();
    let other_size = dir.join("other");
    std::fs::create_dir_all(&other_size).unwrap();
    let (made, _) = relief_in(
        &other_size,
        "",
        &[
            "capture", "--orbit", "1", "--out", "x.png", "--size", "32x32",
        ],
    );
    assert!(made.status.success());
    std::fs::copy(other_size.join("x.png"), dir.join("f/5.png")).unwrap();
    std::fs::write(dir.join("f/.2.png.12345-000000001.0.tmp"), b"partial").unwrap();
    let (output, _) = relief_in(
        &dir,
        "",
        &[
            "capture", "--size", "64x48", "--orbit", "6", "--out", "f/%d.png", "--resume",
        ],
    );
    assert!(output.status.success());
    let summary = String::from_utf8_lossy(&output.stderr);
    assert!(
        summary.contains("captured 3 frames (3 complete already, skipped)"),
        "{summary}"
    );
    let resumed = files(&dir.join("f"));
    for (k, ((name, bytes), (_, expected))) in resumed.iter().zip(&whole).enumerate() {
        let expected = if k == 1 { &whole[3].1 } else { expected };
        assert!(bytes == expected, "{name} after resume");
    }
}

#[test]
fn raw_frames_on_stdout_come_in_order() {
    let dir = temp_dir("stdout");
    capture(&dir, &["--orbit", "4", "--out", "f/%d.png"]);
    let pngs = files(&dir.join("f"));
    let (output, raw) = relief_in(
        &dir,
        "",
        &[
            "capture", "--size", "64x48", "--quiet", "--orbit", "4", "--out", "-", "--jobs", "3",
        ],
    );
    assert!(output.status.success());
    let frame_bytes = 64 * 48 * 4;
    assert_eq!(raw.len(), 4 * frame_bytes);
    for (k, (name, png)) in pngs.iter().enumerate() {
        assert!(
            raw[k * frame_bytes..(k + 1) * frame_bytes] == pixels(png).into_raw()[..],
            "raw frame {k} is not {name}"
        );
    }
    let (output, y4m) = relief_in(
        &dir,
        "",
        &[
            "capture", "--size", "64x48", "--quiet", "--orbit", "4", "--out", "-", "--format",
            "y4m", "--fps", "24",
        ],
    );
    assert!(output.status.success());
    let header = b"YUV4MPEG2 W64 H48 F24:1 Ip A1:1 C444 XCOLORRANGE=LIMITED\n";
    assert!(y4m.starts_with(header));
    assert_eq!(y4m.len(), header.len() + 4 * (6 + 64 * 48 * 3));
}

#[test]
fn a_closed_stdout_stops_the_capture_with_an_error() {
    let dir = temp_dir("closed-stdout");
    let piped = Command::new("sh")
        .arg("-c")
        .arg("\"$0\" capture --size 64x48 --quiet --orbit 200 --out - | head -c 100 > /dev/null")
        .arg(env!("CARGO_BIN_EXE_relief"))
        .env("XDG_CACHE_HOME", dir.join("cache"))
        .output()
        .expect("sh");
    // The pipeline's status is head's: relief's failure shows in its one error line.
    let error = common::the_error_line(&piped);
    assert!(error.contains("writing to stdout"), "{error}");
}

#[test]
fn ffmpeg_reads_the_raw_frames() {
    if Command::new("ffmpeg").arg("-version").output().is_err() {
        eprintln!(
            "ffmpeg is not installed: skipping the ffmpeg pipe test (apt-get install ffmpeg)"
        );
        return;
    }
    let dir = temp_dir("ffmpeg");
    // The README's two commands (raw RGBA, and y4m that carries its own size and rate), to
    // lossless files whose frames can be counted.
    for (format, input) in [
        (
            "rgba",
            "-f rawvideo -pixel_format rgba -video_size 64x48 -framerate 30",
        ),
        ("y4m", "-f yuv4mpegpipe"),
    ] {
        let video = dir.join(format!("{format}.mkv"));
        let script = format!(
            "\"$0\" capture --size 64x48 --quiet --orbit 5 --out - --format {format} | ffmpeg \
             -v error -y {input} -i - -c:v ffv1 {}",
            video.display()
        );
        let piped = Command::new("sh")
            .arg("-c")
            .arg(&script)
            .arg(env!("CARGO_BIN_EXE_relief"))
            .env("XDG_CACHE_HOME", dir.join("cache"))
            .output()
            .expect("sh");
        assert!(
            piped.status.success(),
            "{format}: {}",
            String::from_utf8_lossy(&piped.stderr)
        );
        let probe = Command::new("ffprobe")
            .args([
                "-v",
                "error",
                "-count_frames",
                "-select_streams",
                "v:0",
                "-show_entries",
                "stream=nb_read_frames,width,height",
                "-of",
                "csv=p=0",
            ])
            .arg(&video)
            .output()
            .expect("ffprobe");
        assert_eq!(
            String::from_utf8_lossy(&probe.stdout).trim(),
            "64,48,5",
            "{format}"
        );
    }
}

#[test]
fn float_outputs_agree_with_the_8_bit_frame() {
    let dir = temp_dir("float");
    capture(&dir, &["--orbit", "2", "--out", "p8/%d.png"]);
    capture(
        &dir,
        &["--orbit", "2", "--out", "p16/%d.png", "--format", "png16"],
    );
    capture(&dir, &["--orbit", "2", "--out", "exr/%d.exr"]);
    for k in 0..2 {
        let eight = pixels(&std::fs::read(dir.join(format!("p8/{k}.png"))).unwrap());
        let sixteen = image::open(dir.join(format!("p16/{k}.png"))).unwrap();
        assert_eq!(sixteen.color(), image::ColorType::Rgba16, "a 16-bit PNG");
        let sixteen = sixteen.to_rgba16();
        let linear = image::open(dir.join(format!("exr/{k}.exr")))
            .unwrap()
            .to_rgba32f();
        let mut worst = 0i32;
        for ((p8, p16), lin) in eight.pixels().zip(sixteen.pixels()).zip(linear.pixels()) {
            for c in 0..3 {
                let from16 = (f32::from(p16[c]) / 257.0).round() as i32;
                let from_exr = (relief::scene::srgb_encode(lin[c]) * 255.0).round() as i32;
                worst = worst.max((from16 - i32::from(p8[c])).abs());
                worst = worst.max((from_exr - i32::from(p8[c])).abs());
            }
        }
        // The sRGB target rounds its own encode; one level apart at most.
        assert!(
            worst <= 1,
            "frame {k}: float outputs differ from the 8-bit frame by {worst}"
        );
    }
}

#[test]
fn a_path_file_is_sampled_at_the_frame_rate_and_bad_rows_name_their_line() {
    let dir = temp_dir("path");
    std::fs::write(
        dir.join("path.csv"),
        "time,eye_x,eye_y,eye_z,target_x,target_y,target_z,light_x,light_y,light_z\n\
         0,3,2,3,0,0,0,-0.5,0.8,0.4\n1,-3,2,3,0,0,0,0.5,0.8,0.4\n2,-3,2,-3,0,0,0,0.5,0.8,-0.4\n",
    )
    .unwrap();
    capture(
        &dir,
        &[
            "--path",
            "path.csv",
            "--fps",
            "4",
            "--out",
            "f/%02d.png",
            "--sidecar",
        ],
    );
    let frames = files(&dir.join("f"));
    let names: Vec<&str> = frames.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names.len(),
        10,
        "{names:?}: 0 to 2 s at 4 fps, and capture.json"
    );
    assert_eq!(names[9], "capture.json");
    let sidecar: serde_json::Value = serde_json::from_slice(&frames[9].1).unwrap();
    assert_eq!(sidecar[8]["time"], 2.0);
    assert_eq!(
        sidecar[4]["eye"][0], -3.0,
        "the keyframe at 1 s: {}",
        sidecar[4]
    );

    std::fs::write(
        dir.join("bad.csv"),
        "time,eye_x,eye_y,eye_z,target_x,target_y,target_z\n0,3,2,3,0,0,0\n1,3,2,oops,0,0,0\n",
    )
    .unwrap();
    fails_before_any_frame(&dir, &["--path", "bad.csv"], "bad.csv:3: eye_z is \"oops\"");
    std::fs::write(
        dir.join("bad.json"),
        "[{\"time\": 0, \"eye\": [3, 2], \"target\": [0, 0, 0]}]",
    )
    .unwrap();
    fails_before_any_frame(&dir, &["--path", "bad.json"], "bad.json: invalid length 2");
    fails_before_any_frame(
        &dir,
        &["--path", "path.csv", "--start", "1.5", "--end", "1"],
        "--end 1 is before --start 1.5",
    );
    fails_before_any_frame(
        &dir,
        &["--path", "path.csv", "--end", "3"],
        "leaves the path's keyframes",
    );
}

/// Runs a capture into `dir/bad/` that must fail with one error line containing `needle`
/// and leave no file.
fn fails_before_any_frame(dir: &Path, args: &[&str], needle: &str) {
    fails_before_any_frame_with(dir, &[], args, needle);
}

/// `fails_before_any_frame` with environment variables set.
fn fails_before_any_frame_with(dir: &Path, env: &[(&str, &str)], args: &[&str], needle: &str) {
    let _ = std::fs::remove_dir_all(dir.join("bad"));
    let mut all = vec!["capture", "--size", "64x48", "--out", "bad/%d.png"];
    all.extend_from_slice(args);
    let (output, _) = relief_env(dir, "", env, &all);
    assert!(!output.status.success(), "{args:?} succeeded");
    let error = common::the_error_line(&output);
    assert!(
        error.contains(needle),
        "{args:?}: {needle:?} not in {error}"
    );
    let left = std::fs::read_dir(dir.join("bad"))
        .map(|d| d.count())
        .unwrap_or(0);
    assert_eq!(left, 0, "{args:?} left files");
}

#[test]
fn pbr_pngs_are_tone_mapped_and_exrs_stay_linear() {
    let dir = temp_dir("tone");
    let pbr = ["--orbit", "1", "--shading", "pbr"];
    capture(&dir, &[&pbr[..], &["--out", "png/%d.png"]].concat());
    capture(&dir, &[&pbr[..], &["--out", "exr/%d.exr"]].concat());
    let png = pixels(&std::fs::read(dir.join("png/0.png")).unwrap());
    let linear = image::open(dir.join("exr/0.exr")).unwrap().to_rgba32f();
    // The EXR holds the colour as shaded; Khronos PBR Neutral (PBR's default curve) over it
    // gives the PNG's bytes. The curve takes at least 0.04 off every lit colour, so a PNG
    // encoded without it would differ by several levels wherever the model is.
    let tone = relief::Tone {
        curve: relief::ToneCurve::KhrPbrNeutral,
        exposure: 0.0,
    };
    let (mut worst, mut untoned_worst) = (0i32, 0i32);
    for (p8, lin) in png.pixels().zip(linear.pixels()) {
        if lin[3] == 0.0 || p8.0 == [24, 26, 31, 255] {
            continue; // the background is the flag's sRGB bytes, never toned
        }
        let c = relief::glam::Vec3::new(lin[0], lin[1], lin[2]);
        let toned = tone.apply(c);
        for k in 0..3 {
            let byte =
                |v: f32| (relief::scene::srgb_encode(v.clamp(0.0, 1.0)) * 255.0).round() as i32;
            worst = worst.max((byte(toned[k]) - i32::from(p8[k])).abs());
            untoned_worst = untoned_worst.max((byte(c[k]) - i32::from(p8[k])).abs());
        }
    }
    assert!(worst <= 1, "the PNG differs from the toned EXR by {worst}");
    assert!(untoned_worst > 5, "the PNG looks untoned ({untoned_worst})");
}

#[test]
fn bad_capture_flags_are_refused_before_any_frame() {
    let dir = temp_dir("flags");
    for (args, needle) in [
        (
            &["--orbit", "3", "--out", "one.png"][..],
            "has no %d for the frame number",
        ),
        (
            &["--orbit", "3", "--out", "bad/%d%d.png"],
            "more than one %d",
        ),
        (
            &["--orbit", "3", "--out", "bad/%d.jpg"],
            "end it in .png or .exr",
        ),
        (
            &["--orbit", "3", "--out", "-", "--format", "png"],
            "--format rgba or y4m",
        ),
        (
            &["--orbit", "3", "--out", "-", "--resume"],
            "stdout cannot be resumed",
        ),
        (&["--out", "bad/%d.png"], "give a camera path"),
        (
            &["--orbit", "3", "--out", "bad/%d.exr", "--tonemap", "aces"],
            "EXR frames are written linear",
        ),
        (
            &["--orbit", "3", "--out", "bad/%d.exr", "--exposure", "1"],
            "EXR frames are written linear",
        ),
        (&["--orbit", "0", "--out", "bad/%d.png"], "at least 1 frame"),
        (
            &["--orbit", "3", "--out", "bad/%d.png", "--jobs", "65"],
            "1 to 64 encoder threads",
        ),
        (
            &["--orbit", "3", "--out", "bad/%d.png", "--turns", "1e308"],
            "frame 0 (time 0 s)",
        ),
        (
            &["--orbit", "2000000", "--out", "bad/%d.png"],
            "at most 1000000 frames",
        ),
        (
            &[
                "--orbit",
                "3",
                "--out",
                "bad/%d.png",
                "--light",
                "point:0,1,0:1,1,1:0",
                "--path",
                "x",
            ],
            "cannot be used with",
        ),
    ] {
        let mut all = vec!["capture", "--size", "64x48"];
        all.extend_from_slice(args);
        let (output, _) = relief_in(&dir, "", &all);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(
            !output.status.success() && !stderr.contains("panicked"),
            "{args:?}: {stderr}"
        );
        assert!(
            stderr.contains(needle),
            "{args:?}: {needle:?} not in {stderr}"
        );
        // The directory may have been made (it is checked for writing), never a file in it.
        let left = std::fs::read_dir(dir.join("bad")).map_or(0, |d| d.count());
        assert!(
            !dir.join("one.png").exists() && left == 0,
            "{args:?} left files"
        );
    }
    // Shards: clap's own one-line error, exit status 2.
    for shard in ["3/2", "1/0", "x"] {
        let (output, _) = relief_in(
            &dir,
            "",
            &[
                "capture",
                "--orbit",
                "3",
                "--out",
                "bad/%d.png",
                "--shard",
                shard,
            ],
        );
        assert_eq!(output.status.code(), Some(2), "--shard {shard}");
        assert!(String::from_utf8_lossy(&output.stderr).contains("--shard"));
    }
    // An unwritable directory: a regular file where the directory should be.
    std::fs::write(dir.join("file"), b"").unwrap();
    let (output, _) = relief_in(
        &dir,
        "",
        &[
            "capture",
            "--size",
            "64x48",
            "--orbit",
            "2",
            "--out",
            "file/%d.png",
        ],
    );
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("creating file"), "{stderr}");
}

#[test]
fn a_full_disk_stops_the_capture_with_no_partial_frame() {
    // `ulimit -f` makes writes past a size fail (EFBIG, SIGXFSZ ignored) as a full disk
    // does. The camera flies in from far away, so the first frames (mostly background) are
    // small and fit, and a later, closer one does not: the capture stops there.
    let dir = temp_dir("full-disk");
    std::fs::write(
        dir.join("near.csv"),
        "time,eye_x,eye_y,eye_z,target_x,target_y,target_z\n0,20,14,30,0,0,0\n1,1.2,0.9,1.8,0,0,0\n",
    )
    .unwrap();
    let (output, _) = relief_in(
        &dir,
        &format!(
            "{} trap '' XFSZ; ulimit -f 64;",
            common::on_lavapipe_prefix()
        ),
        &[
            "capture",
            "--size",
            "256x256",
            "--path",
            "near.csv",
            "--fps",
            "9",
            "--interpolation",
            "linear",
            "--out",
            "f/%02d.png",
            "--quiet",
        ],
    );
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    let error = common::the_error_line(&output);
    assert!(error.contains("writing f/"), "{error}");
    // Some frames were written before the disk filled, each whole, in order from 0, and no
    // temporary is left (`files` checks).
    let written = files(&dir.join("f"));
    assert!(
        written.len() >= 2 && written.len() < 10,
        "{} frames written",
        written.len()
    );
    for (k, (name, bytes)) in written.iter().enumerate() {
        assert_eq!(name, &format!("{k:02}.png"));
        assert!(image::load_from_memory(bytes).is_ok(), "{name} is partial");
    }
    assert!(
        error.contains(&format!("f/{:02}.png", written.len())),
        "{error}"
    );
}

#[test]
fn the_pipeline_cache_is_written_and_a_damaged_one_is_ignored_with_a_warning() {
    let dir = temp_dir("cache");
    capture(&dir, &["--orbit", "1", "--out", "a.png"]);
    let cache_dir = dir.join("cache/relief");
    let cached: Vec<PathBuf> = std::fs::read_dir(&cache_dir)
        .expect("the cache directory")
        .flatten()
        .map(|e| e.path())
        .collect();
    assert_eq!(cached.len(), 1, "{cached:?}");
    assert!(cached[0]
        .file_name()
        .unwrap()
        .to_string_lossy()
        .starts_with("pipelines-"));
    // A cache cut short: a warning, and the same frame.
    let bytes = std::fs::read(&cached[0]).unwrap();
    std::fs::write(&cached[0], &bytes[..bytes.len() / 2]).unwrap();
    let (output, _) = relief_in(
        &dir,
        "",
        &[
            "capture", "--size", "64x48", "--orbit", "1", "--out", "b.png",
        ],
    );
    assert!(output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("warning: pipeline cache ignored") && stderr.contains("not a complete"),
        "{stderr}"
    );
    assert!(std::fs::read(dir.join("a.png")).unwrap() == std::fs::read(dir.join("b.png")).unwrap());
    // Rewritten whole by that run.
    assert!(std::fs::read(&cached[0]).unwrap().len() > bytes.len() / 2);
}

#[test]
fn shards_from_slurm_and_kubernetes_variables_are_the_same_frames_as_i_of_n() {
    let dir = temp_dir("batch-shards");
    let run = |name: &str, env: &[(&str, &str)], shard: &[&str]| {
        let sub = dir.join(name);
        std::fs::create_dir_all(&sub).unwrap();
        let mut args = vec![
            "capture", "--size", "64x48", "--quiet", "--orbit", "5", "--out", "f/%d.png",
        ];
        args.extend_from_slice(shard);
        let (output, _) = relief_env(&sub, "", env, &args);
        assert!(
            output.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&output.stderr)
        );
        files(&sub.join("f"))
    };
    let fixed = run("fixed", &[], &["--shard", "1/2"]);
    let pngs: Vec<&str> = fixed
        .iter()
        .map(|(n, _)| n.as_str())
        .filter(|n| n.ends_with(".png"))
        .collect();
    assert_eq!(pngs, ["1.png", "3.png"], "shard 1/2 of 5 frames");
    let slurm_count = run(
        "slurm-count",
        &[
            ("SLURM_ARRAY_TASK_ID", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "2"),
        ],
        &["--shard", "slurm"],
    );
    let slurm_min_max = run(
        "slurm-min-max",
        &[
            ("SLURM_ARRAY_TASK_ID", "8"),
            ("SLURM_ARRAY_TASK_MIN", "7"),
            ("SLURM_ARRAY_TASK_MAX", "8"),
        ],
        &["--shard", "slurm"],
    );
    let k8s = run(
        "k8s",
        &[("JOB_COMPLETION_INDEX", "1")],
        &["--shard", "k8s", "--shard-count", "2"],
    );
    assert!(
        slurm_count == fixed,
        "--shard slurm (COUNT) differs from 1/2"
    );
    assert!(
        slurm_min_max == fixed,
        "--shard slurm (MIN/MAX) differs from 1/2"
    );
    assert!(k8s == fixed, "--shard k8s differs from 1/2");
}

#[test]
fn missing_or_bad_batch_variables_are_refused_before_any_frame() {
    let dir = temp_dir("batch-errors");
    let slurm = &["--orbit", "3", "--shard", "slurm"][..];
    let k8s = &["--orbit", "3", "--shard", "k8s", "--shard-count", "2"][..];
    for (env, args, needle) in [
        (
            &[][..],
            slurm,
            "--shard slurm: SLURM_ARRAY_TASK_ID is not set",
        ),
        (
            &[
                ("SLURM_ARRAY_TASK_ID", "x"),
                ("SLURM_ARRAY_TASK_COUNT", "2"),
            ][..],
            slurm,
            "SLURM_ARRAY_TASK_ID is \"x\", not a whole number",
        ),
        (
            &[
                ("SLURM_ARRAY_TASK_ID", "0"),
                ("SLURM_ARRAY_TASK_COUNT", "two"),
            ][..],
            slurm,
            "SLURM_ARRAY_TASK_COUNT is \"two\", not a whole number",
        ),
        (
            &[
                ("SLURM_ARRAY_TASK_ID", "2"),
                ("SLURM_ARRAY_TASK_COUNT", "2"),
            ][..],
            slurm,
            "SLURM_ARRAY_TASK_ID 2 is not below SLURM_ARRAY_TASK_COUNT 2",
        ),
        (
            &[("SLURM_ARRAY_TASK_ID", "0")][..],
            slurm,
            "SLURM_ARRAY_TASK_COUNT is not set, nor both SLURM_ARRAY_TASK_MIN and",
        ),
        (
            &[
                ("SLURM_ARRAY_TASK_ID", "9"),
                ("SLURM_ARRAY_TASK_MIN", "7"),
                ("SLURM_ARRAY_TASK_MAX", "8"),
            ][..],
            slurm,
            "SLURM_ARRAY_TASK_ID 9 is outside SLURM_ARRAY_TASK_MIN 7 to SLURM_ARRAY_TASK_MAX 8",
        ),
        (
            &[("JOB_COMPLETION_INDEX", "0")][..],
            &["--orbit", "3", "--shard", "k8s"][..],
            "--shard k8s needs --shard-count N",
        ),
        (&[][..], k8s, "--shard k8s: JOB_COMPLETION_INDEX is not set"),
        (
            &[("JOB_COMPLETION_INDEX", "-1")][..],
            k8s,
            "JOB_COMPLETION_INDEX is \"-1\", not a whole number",
        ),
        (
            &[("JOB_COMPLETION_INDEX", "2")][..],
            k8s,
            "JOB_COMPLETION_INDEX 2 is not below --shard-count 2",
        ),
        (
            &[][..],
            &["--orbit", "3", "--shard", "0/2", "--shard-count", "2"][..],
            "--shard-count is for --shard k8s",
        ),
        (
            &[][..],
            &["--orbit", "3", "--shard-count", "2"][..],
            "--shard-count is for --shard k8s",
        ),
    ] {
        fails_before_any_frame_with(&dir, env, args, needle);
    }
}

/// Copies the files of `from` into a new directory `to`.
fn copy_dir(from: &Path, to: &Path) {
    let _ = std::fs::remove_dir_all(to);
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap().flatten() {
        std::fs::copy(entry.path(), to.join(entry.file_name())).unwrap();
    }
}

/// `relief capture --verify DIR`: its exit status and stdout lines.
fn verify(dir: &Path, frames: &str) -> (Option<i32>, Vec<String>) {
    let (output, stdout) = relief_in(dir, "", &["capture", "--verify", frames]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    let lines = String::from_utf8_lossy(&stdout)
        .lines()
        .map(str::to_owned)
        .collect();
    (output.status.code(), lines)
}

#[test]
fn each_shard_writes_a_manifest_and_verify_checks_the_job() {
    let dir = temp_dir("manifest");
    for shard in ["0/2", "1/2"] {
        capture(
            &dir,
            &["--orbit", "5", "--out", "f/%03d.png", "--shard", shard],
        );
    }
    let manifest = std::fs::read_to_string(dir.join("f/manifest-shard-0-of-2.tsv")).unwrap();
    let lines: Vec<&str> = manifest.lines().collect();
    assert_eq!(
        lines[..5],
        [
            "# relief capture manifest 1",
            "frames\t5",
            "shard\t0/2",
            "pattern\tf/%03d.png",
            "frame\tfile\tbytes\tsha256"
        ]
    );
    let frame_2 = std::fs::read(dir.join("f/002.png")).unwrap();
    let row: Vec<&str> = lines[6].split('\t').collect();
    assert_eq!(lines.len(), 8, "frames 0, 2 and 4: {manifest}");
    assert_eq!(row[..3], ["2", "002.png", &frame_2.len().to_string()]);
    assert_eq!(row[3].len(), 64, "a SHA-256 in hex");
    assert_eq!(
        verify(&dir, "f"),
        (Some(0), vec!["5 frames verified".to_owned()])
    );

    // Each damage is one problem, named.
    type Damage = fn(&Path);
    let cases: [(&str, Damage, &str); 4] = [
        (
            "deleted",
            |f| std::fs::remove_file(f.join("003.png")).unwrap(),
            "frame 3: 003.png is missing",
        ),
        (
            "truncated",
            |f| {
                let bytes = std::fs::read(f.join("002.png")).unwrap();
                std::fs::write(f.join("002.png"), &bytes[..bytes.len() - 12]).unwrap();
            },
            "frame 2: 002.png is ",
        ),
        (
            "changed",
            |f| {
                let mut bytes = std::fs::read(f.join("004.png")).unwrap();
                let middle = bytes.len() / 2;
                bytes[middle] ^= 1;
                std::fs::write(f.join("004.png"), &bytes).unwrap();
            },
            "frame 4: 004.png's SHA-256 is not the manifest's",
        ),
        (
            "no-shard",
            |f| std::fs::remove_file(f.join("manifest-shard-1-of-2.tsv")).unwrap(),
            "shard 1/2: no manifest (manifest-shard-1-of-2.tsv is missing)",
        ),
    ];
    for (name, damage, needle) in cases {
        copy_dir(&dir.join("f"), &dir.join(name));
        damage(&dir.join(name));
        let (code, lines) = verify(&dir, name);
        assert_eq!(code, Some(1), "{name}: {lines:?}");
        assert!(
            lines[0].starts_with(needle),
            "{name}: {needle:?} not in {lines:?}"
        );
        assert_eq!(lines[1..], ["1 problem"], "{name}: {lines:?}");
    }

    // A resumed run's manifest lists the frames it found complete too.
    std::fs::remove_file(dir.join("f/002.png")).unwrap();
    std::fs::remove_file(dir.join("f/manifest-shard-0-of-2.tsv")).unwrap();
    capture(
        &dir,
        &[
            "--orbit",
            "5",
            "--out",
            "f/%03d.png",
            "--shard",
            "0/2",
            "--resume",
        ],
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("f/manifest-shard-0-of-2.tsv")).unwrap(),
        manifest,
        "the resumed run's manifest"
    );
    assert_eq!(
        verify(&dir, "f"),
        (Some(0), vec!["5 frames verified".to_owned()])
    );
}

/// The frames of the long capture the signal tests interrupt (about 2.5 s here).
const LONG_FRAMES: usize = 1000;

/// The arguments of the long capture, of `LONG_FRAMES` frames.
const LONG_CAPTURE: [&str; 9] = [
    "capture",
    "--size",
    "64x64",
    "--orbit",
    "1000",
    "--out",
    "f/%03d.png",
    "--jobs",
    "1",
];

/// Starts the long capture in `dir` and waits until `frames` frame files exist there.
fn start_long_capture(dir: &Path, frames: usize) -> std::process::Child {
    std::fs::create_dir_all(dir).unwrap();
    let mut command = Command::new(env!("CARGO_BIN_EXE_relief"));
    for name in BATCH_VARIABLES {
        command.env_remove(name);
    }
    let mut child = command
        .args(LONG_CAPTURE)
        .current_dir(dir)
        .env("XDG_CACHE_HOME", dir.join("cache"))
        .stdout(std::fs::File::create(dir.join("stdout")).unwrap())
        .stderr(std::fs::File::create(dir.join("stderr")).unwrap())
        .spawn()
        .expect("run relief");
    let start = Instant::now();
    loop {
        let written = std::fs::read_dir(dir.join("f")).map_or(0, |d| {
            d.flatten()
                .filter(|e| e.file_name().to_string_lossy().ends_with(".png"))
                .filter(|e| !e.file_name().to_string_lossy().starts_with('.'))
                .count()
        });
        if written >= frames {
            return child;
        }
        assert!(
            child.try_wait().expect("wait").is_none(),
            "the capture ended before {frames} frames were written"
        );
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no frames in 60 s"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Sends `signal` (TERM, INT, KILL) to the child with kill(1) and waits for it (60 s).
fn signal_and_wait(child: &mut std::process::Child, signal: &str) -> std::process::ExitStatus {
    let sent = Command::new("kill")
        .arg(format!("-{signal}"))
        .arg(child.id().to_string())
        .status()
        .expect("kill");
    assert!(sent.success(), "kill -{signal}");
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("wait") {
            return status;
        }
        if start.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            panic!("relief did not stop within 60 s of SIG{signal}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The frame files under their final names in `dir`, each checked whole (it decodes), and
/// the temporaries left.
fn whole_frames(dir: &Path) -> (Vec<String>, Vec<String>) {
    let (mut frames, mut temporaries) = (Vec::new(), Vec::new());
    for entry in std::fs::read_dir(dir).unwrap().flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.ends_with(".tmp") {
            temporaries.push(name);
        } else if name.ends_with(".png") {
            let bytes = std::fs::read(entry.path()).unwrap();
            assert!(
                image::load_from_memory(&bytes).is_ok(),
                "{name} is a partial frame under its final name"
            );
            frames.push(name);
        }
    }
    frames.sort();
    (frames, temporaries)
}

#[cfg(unix)]
#[test]
fn a_signalled_capture_stops_cleanly_and_resume_completes_it_byte_for_byte() {
    use std::os::unix::process::ExitStatusExt as _;

    let dir = temp_dir("signals");
    // The same capture uninterrupted.
    let whole = dir.join("whole");
    std::fs::create_dir_all(&whole).unwrap();
    let (output, _) = relief_in(&whole, "", &LONG_CAPTURE);
    assert!(output.status.success());
    let expected = files(&whole.join("f"));
    assert_eq!(expected.len(), LONG_FRAMES);
    let resume = |sub: &Path| {
        let mut args = LONG_CAPTURE.to_vec();
        args.push("--resume");
        let (output, _) = relief_in(sub, "", &args);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(output.status.success(), "--resume: {stderr}");
        assert!(stderr.contains("complete already, skipped"), "{stderr}");
        assert!(files(&sub.join("f")) == expected, "resumed frames differ");
        assert_eq!(
            verify(sub, "f"),
            (Some(0), vec![format!("{LONG_FRAMES} frames verified")])
        );
    };

    // SIGTERM: exit status 143, the summary names the frame it stopped at, no temporary,
    // every frame written whole and in the manifest, the rest reported missing by --verify.
    let term = dir.join("term");
    let mut child = start_long_capture(&term, 3);
    let status = signal_and_wait(&mut child, "TERM");
    let stderr = std::fs::read_to_string(term.join("stderr")).unwrap();
    assert_eq!(status.code(), Some(143), "{stderr}");
    let (frames, temporaries) = whole_frames(&term.join("f"));
    assert!(temporaries.is_empty(), "temporaries left: {temporaries:?}");
    assert!(
        frames.len() >= 3 && frames.len() < LONG_FRAMES,
        "{} frames",
        frames.len()
    );
    for (k, name) in frames.iter().enumerate() {
        assert_eq!(name, &format!("{k:03}.png"), "frames in order from 0");
    }
    let stopped = format!(
        "relief: SIGTERM: stopped at frame {}; captured {} frames",
        frames.len(),
        frames.len()
    );
    assert!(stderr.contains(&stopped), "{stopped:?} not in {stderr}");
    let (code, lines) = verify(&term, "f");
    assert_eq!(code, Some(1));
    assert_eq!(
        lines[0],
        format!("frame {}: not in manifest.tsv", frames.len())
    );
    assert_eq!(lines.len(), LONG_FRAMES - frames.len() + 1, "{lines:?}");
    resume(&term);

    // SIGINT: the same stop, exit status 130.
    let int = dir.join("int");
    let mut child = start_long_capture(&int, 1);
    let status = signal_and_wait(&mut child, "INT");
    let stderr = std::fs::read_to_string(int.join("stderr")).unwrap();
    assert_eq!(status.code(), Some(130), "{stderr}");
    assert!(
        stderr.contains("relief: SIGINT: stopped at frame"),
        "{stderr}"
    );
    assert!(whole_frames(&int.join("f")).1.is_empty());

    // SIGKILL: no partial frame under a final name (a temporary may be left), and resume
    // sweeps the temporaries and completes the job.
    let kill = dir.join("kill");
    let mut child = start_long_capture(&kill, 3);
    let status = signal_and_wait(&mut child, "KILL");
    assert_eq!(status.signal(), Some(9));
    let (frames, _) = whole_frames(&kill.join("f"));
    assert!(
        frames.len() >= 3 && frames.len() < LONG_FRAMES,
        "{} frames",
        frames.len()
    );
    resume(&kill);
}

/// `--cpu-caps` pins lavapipe's instruction set: the pinned frames are what lavapipe gives on
/// a processor with only that set (here emulated by Mesa's own override, which is what a
/// narrower processor would detect), whatever wider set this machine has; without the pin
/// the bits follow the processor. On a driver that does not read the pin it is refused.
#[test]
fn pinned_frames_have_the_bits_of_the_pinned_instruction_set_whatever_the_processor() {
    let dir = temp_dir("cpu-caps");
    let lavapipe = common::on_lavapipe_prefix();
    let run = |name: &str, prefix: &str, pin: &[&str]| -> Vec<(String, Vec<u8>)> {
        let out = format!("{name}/%03d.png");
        let mut args = vec![
            "capture", "--size", "96x72", "--quiet", "--orbit", "3", "--out",
        ];
        args.push(&out);
        args.extend_from_slice(pin);
        let (output, _) = relief_in(&dir, &format!("{lavapipe} {prefix}"), &args);
        assert!(
            output.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&output.stderr)
        );
        files(&dir.join(name))
    };
    let native = run("native", "unset GALLIUM_OVERRIDE_CPU_CAPS;", &[]);
    let narrow_machine = run("narrow", "export GALLIUM_OVERRIDE_CPU_CAPS=sse4.1;", &[]);
    let pinned = run(
        "pinned",
        "unset GALLIUM_OVERRIDE_CPU_CAPS;",
        &["--cpu-caps", "sse4.1"],
    );
    // A machine narrowed to AVX, pinned to SSE4.1: the pin wins.
    let pinned_on_avx = run(
        "pinned-avx",
        "export GALLIUM_OVERRIDE_CPU_CAPS=avx;",
        &["--cpu-caps", "sse4.1"],
    );
    let avx = run(
        "avx",
        "unset GALLIUM_OVERRIDE_CPU_CAPS;",
        &["--cpu-caps", "avx"],
    );
    assert_eq!(pinned.len(), 3);
    assert!(pinned == narrow_machine, "the pin is not SSE4.1's bits");
    assert!(pinned == pinned_on_avx, "an outer override beat the pin");
    assert!(
        pinned != native,
        "pinning changed nothing on this processor"
    );
    assert!(avx != pinned, "AVX and SSE4.1 rendered the same bits");
    // SwiftShader does not read it: refused, naming the device, nothing written.
    if std::path::Path::new(common::SWIFTSHADER_MANIFEST).exists() {
        let (output, _) = relief_in(
            &dir,
            &format!(
                "export VK_ICD_FILENAMES={} RELIEF_DEVICE=swiftshader;",
                common::SWIFTSHADER_MANIFEST
            ),
            &[
                "capture",
                "--orbit",
                "2",
                "--out",
                "ss/%03d.png",
                "--cpu-caps",
                "sse4.1",
            ],
        );
        assert_eq!(output.status.code(), Some(1));
        let line = common::the_error_line(&output);
        assert!(
            line.contains("--cpu-caps") && line.contains("SwiftShader"),
            "{line}"
        );
        assert!(!dir.join("ss").join("000.png").exists());
    }
}
