//! Bad input gives a one-line error naming the file or the cause and a non-zero exit, never
//! a panic, a hang or a partial output file. One test per case; the CLI is run as a user runs it.

mod common;
#[path = "common/gltf_writer.rs"]
mod gltf_writer;

use std::{
    path::{Path, PathBuf},
    process::{Command, Output},
};

fn temp_dir(name: &str) -> PathBuf {
    common::scratch_dir("bad-input", name)
}

fn relief(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut command = Command::new(env!("CARGO_BIN_EXE_relief"));
    command.args(args);
    for (key, value) in env {
        command.env(key, value);
    }
    command.output().expect("run relief")
}

/// Runs `relief render ARGS --out DIR/out.png` and checks it failed cleanly with a message
/// containing every one of `needles`; returns the message.
fn fails_cleanly(dir: &Path, args: &[&str], env: &[(&str, &str)], needles: &[&str]) -> String {
    let out = dir.join("out.png");
    let out_arg = out.to_str().expect("utf-8 path");
    let mut all = vec!["render"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--out", out_arg]);
    let output = relief(&all, env);
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert!(
        !output.status.success(),
        "{args:?} succeeded; stderr: {stderr}"
    );
    assert_ne!(
        output.status.code(),
        Some(101),
        "{args:?} panicked: {stderr}"
    );
    assert!(!stderr.contains("panicked"), "{args:?} panicked: {stderr}");
    let error_lines: Vec<&str> = stderr
        .lines()
        .filter(|l| l.starts_with("relief: error"))
        .collect();
    assert_eq!(
        error_lines.len(),
        1,
        "{args:?}: want one error line, got: {stderr}"
    );
    for needle in needles {
        assert!(
            error_lines[0].contains(needle),
            "{args:?}: {needle:?} not in {:?}",
            error_lines[0]
        );
    }
    let leftovers: Vec<_> = std::fs::read_dir(dir)
        .expect("read temp dir")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|name| name.contains("out.png"))
        .collect();
    assert!(leftovers.is_empty(), "{args:?} left {leftovers:?} behind");
    error_lines[0].to_owned()
}

fn write(dir: &Path, name: &str, contents: &[u8]) -> String {
    let path = dir.join(name);
    std::fs::write(&path, contents).expect("write fixture");
    path.to_str().expect("utf-8 path").to_owned()
}

const TRIANGLE: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n";

fn png(width: u32, height: u32) -> Vec<u8> {
    let mut bytes = Vec::new();
    image::RgbaImage::from_pixel(width, height, image::Rgba([128, 128, 255, 255]))
        .write_to(
            &mut std::io::Cursor::new(&mut bytes),
            image::ImageFormat::Png,
        )
        .expect("encode png");
    bytes
}

#[test]
fn missing_obj() {
    let dir = temp_dir("missing-obj");
    let path = dir.join("nothing.obj");
    fails_cleanly(
        &dir,
        &[path.to_str().unwrap()],
        &[],
        &["nothing.obj", "No such file"],
    );
}

#[test]
fn unreadable_obj() {
    let dir = temp_dir("unreadable-obj");
    let path = dir.join("a-directory.obj");
    std::fs::create_dir_all(&path).unwrap();
    fails_cleanly(&dir, &[path.to_str().unwrap()], &[], &["a-directory.obj"]);
}

#[test]
fn malformed_obj() {
    let dir = temp_dir("malformed-obj");
    let cases = [
        ("zero-index.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"),
        ("out-of-range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n"),
        ("garbage.obj", "v zero one two\nf 1 2 3\n"),
        ("not-finite.obj", "v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
        ("huge.obj", "v 0 0 1e39\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
        ("no-faces.obj", "v 0 0 0\nv 1 0 0\nl 1 2\n"),
        (
            "overflowing-index.obj",
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 3/-13/1 1/1/1 2/1/1\n",
        ),
    ];
    for (name, text) in cases {
        let path = write(&dir, name, text.as_bytes());
        fails_cleanly(&dir, &[&path], &[], &[name]);
    }
}

#[test]
fn missing_mtl_is_a_warning() {
    let dir = temp_dir("missing-mtl");
    let obj = write(
        &dir,
        "model.obj",
        format!("mtllib absent.mtl\n{TRIANGLE}").as_bytes(),
    );
    let out = dir.join("out.png");
    let output = relief(
        &[
            "render",
            &obj,
            "--size",
            "32x32",
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    );
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    assert!(
        stderr.contains("warning") && stderr.contains("absent.mtl"),
        "{stderr}"
    );
    assert!(out.exists());
}

#[test]
fn malformed_mtl() {
    let dir = temp_dir("malformed-mtl");
    write(&dir, "broken.mtl", b"newmtl a\nKd 1 zero\n");
    let obj = write(
        &dir,
        "model.obj",
        format!("mtllib broken.mtl\nusemtl a\n{TRIANGLE}").as_bytes(),
    );
    fails_cleanly(&dir, &[&obj], &[], &["broken.mtl"]);
}

#[test]
fn unreadable_mtl() {
    let dir = temp_dir("unreadable-mtl");
    std::fs::create_dir_all(dir.join("folder.mtl")).unwrap();
    let obj = write(
        &dir,
        "model.obj",
        format!("mtllib folder.mtl\n{TRIANGLE}").as_bytes(),
    );
    fails_cleanly(&dir, &[&obj], &[], &["folder.mtl"]);
}

#[test]
fn missing_texture() {
    let dir = temp_dir("missing-texture");
    write(&dir, "m.mtl", b"newmtl a\nmap_Bump -bm 1.0 not-there.png\n");
    let obj = write(
        &dir,
        "model.obj",
        format!("mtllib m.mtl\nusemtl a\n{TRIANGLE}").as_bytes(),
    );
    fails_cleanly(&dir, &[&obj], &[], &["not-there.png"]);
    let missing = dir.join("also-missing.png");
    fails_cleanly(
        &dir,
        &["--albedo", missing.to_str().unwrap()],
        &[],
        &["also-missing.png"],
    );
}

#[test]
fn malformed_texture() {
    let dir = temp_dir("malformed-texture");
    let garbage = write(&dir, "garbage.png", b"this is not a png");
    fails_cleanly(&dir, &["--normal-map", &garbage], &[], &["garbage.png"]);
    let mut truncated = png(64, 64);
    truncated.truncate(truncated.len() / 2);
    let truncated = write(&dir, "truncated.png", &truncated);
    fails_cleanly(&dir, &["--albedo", &truncated], &[], &["truncated.png"]);
}

#[test]
fn texture_larger_than_the_device_allows() {
    let dir = temp_dir("large-texture");
    let renderer = common::renderer();
    let max = renderer.max_texture_side();
    common::finish(renderer);
    let wide = write(&dir, "wide.png", &png(max + 1, 1));
    fails_cleanly(
        &dir,
        &["--normal-map", &wide],
        &[],
        &["wide.png", "at most"],
    );
}

#[test]
fn frame_size_zero_or_over_the_limit() {
    let dir = temp_dir("size");
    fails_cleanly(&dir, &["--size", "0x64"], &[], &["0x64"]);
    fails_cleanly(&dir, &["--size", "20000x16"], &[], &["20000x16"]);
    let output = relief(&["render", "--size", "big"], &[]);
    assert_eq!(
        output.status.code(),
        Some(2),
        "a malformed --size is a usage error"
    );
}

#[test]
fn no_vulkan_loader() {
    let dir = temp_dir("no-loader");
    fails_cleanly(
        &dir,
        &[],
        &[(relief::LOADER_ENV, "/nonexistent/libvulkan.so.1")],
        &["Vulkan loader", "libvulkan1"],
    );
}

#[test]
fn no_vulkan_device() {
    let dir = temp_dir("no-device");
    let env = [
        ("VK_DRIVER_FILES", "/nonexistent/icd.json"),
        ("VK_ICD_FILENAMES", "/nonexistent/icd.json"),
    ];
    fails_cleanly(&dir, &[], &env, &["no Vulkan device"]);
    fails_cleanly(&dir, &["--device", "99"], &[], &["99"]);
    fails_cleanly(&dir, &["--device", "no such gpu"], &[], &["no such gpu"]);
}

#[test]
fn unwritable_output_leaves_nothing() {
    let dir = temp_dir("output");
    let out = dir.join("missing-dir").join("out.png");
    let output = relief(
        &["render", "--size", "16x16", "--out", out.to_str().unwrap()],
        &[],
    );
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("missing-dir"));
    let jpg = dir.join("out.jpg");
    let output = relief(&["render", "--out", jpg.to_str().unwrap()], &[]);
    assert!(!output.status.success());
    assert!(!jpg.exists());
}

/// Every file of tinyobjloader's edge-case suite loads and renders, or fails with a one-line
/// error naming it; none may panic. Run in-process so a panic would fail the test here.
#[test]
fn tinyobjloader_models_render_or_fail_cleanly() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/tinyobjloader-models");
    if !root.is_dir() {
        // CI sets RELIEF_REQUIRE_TEST_DATA (.ci/run): there, absent data is a failure, not a
        // silent pass.
        assert!(
            std::env::var_os("RELIEF_REQUIRE_TEST_DATA").is_none(),
            "{} is absent and RELIEF_REQUIRE_TEST_DATA is set",
            root.display()
        );
        eprintln!("skipped: {} is absent", root.display());
        return;
    }
    let mut files = Vec::new();
    for sub in ["models", "models-newer", "tests"] {
        if let Ok(entries) = std::fs::read_dir(root.join(sub)) {
            files.extend(
                entries
                    .filter_map(|e| e.ok())
                    .map(|e| e.path())
                    .filter(|p| p.extension().is_some_and(|x| x == "obj")),
            );
        }
    }
    files.sort();
    assert!(
        files.len() > 30,
        "expected the whole suite, found {} files",
        files.len()
    );
    let mut renderer = common::renderer();
    let (mut rendered, mut refused) = (0, 0);
    for path in &files {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let outcome =
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| -> relief::Result<()> {
                let obj = relief::load_obj(path)?;
                let prepared = obj
                    .materials
                    .iter()
                    .map(|m| m.prepare())
                    .collect::<relief::Result<Vec<_>>>()?;
                let prepared: Vec<_> = prepared.iter().collect();
                let (meshes, materials) = renderer.upload_scene(&[&obj.mesh], &prepared)?;
                let frame = relief::FrameDesc {
                    draws: relief::Draw::for_obj(&obj, meshes[0], &materials),
                    ..relief::FrameDesc::framing(&obj.mesh, 48, 48)
                };
                renderer.render(&frame)?;
                renderer.destroy_mesh(meshes[0])?;
                for material in materials {
                    renderer.destroy_material(material)?;
                }
                Ok(())
            }));
        // What tinyobjloader and tobj load, relief must load too.
        let must_render = [
            "catmark_torus_creases0.obj",
            "smoothing-group-two-squares.obj",
            "cube-vertex-w-component.obj",
        ];
        if must_render.contains(&name.as_str()) {
            assert!(
                matches!(outcome, Ok(Ok(()))),
                "{name} should render: {:?}",
                outcome
                    .as_ref()
                    .map(|r| r.as_ref().map_err(ToString::to_string))
            );
        }
        match outcome {
            Ok(Ok(())) => rendered += 1,
            Ok(Err(e)) => {
                let message = e.to_string();
                assert!(
                    !message.contains('\n'),
                    "{name}: multi-line error {message:?}"
                );
                assert!(
                    message.contains("tinyobjloader-models/"),
                    "{name}: error names no file: {message}"
                );
                eprintln!("refused {name}: {message}");
                refused += 1;
            }
            Err(_) => panic!("{name}: panicked"),
        }
    }
    eprintln!("{rendered} rendered, {refused} refused");
    assert!(
        rendered > 20,
        "most of the suite is valid OBJ; only {rendered} rendered"
    );
    common::finish(renderer);
}

#[test]
fn closed_stdout_is_not_a_panic() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_relief"))
        .arg("devices")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run relief");
    drop(child.stdout.take()); // like `relief devices | head -0`
    let output = child.wait_with_output().expect("wait");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    // A closed stdout ends quietly with success, as `relief devices` does when it can write.
    assert!(
        output.status.success(),
        "exit {:?}: {stderr}",
        output.status.code()
    );
    let open = relief(&["devices"], &[]);
    assert!(
        open.status.success(),
        "{}",
        String::from_utf8_lossy(&open.stderr)
    );
    assert!(!open.stdout.is_empty(), "relief devices printed no device");
}

/// Runs `relief ARGS` under `sh -c PREFIX`, killing it after 30 s (a hang fails the test
/// instead of hanging it).
fn relief_with_deadline(prefix: &str, args: &[&str]) -> Output {
    let mut script = format!("{prefix} exec \"$0\"");
    for i in 0..args.len() {
        script.push_str(&format!(" \"${}\"", i + 1));
    }
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(&script)
        .arg(env!("CARGO_BIN_EXE_relief"))
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run relief");
    let start = std::time::Instant::now();
    while child.try_wait().expect("wait").is_none() {
        if start.elapsed() > std::time::Duration::from_secs(30) {
            let _ = child.kill();
            panic!("relief {args:?} hung for 30 s");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}

fn one_error_line(output: &Output, needles: &[&str]) {
    assert_eq!(
        output.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let error = common::the_error_line(output);
    for needle in needles {
        assert!(error.contains(needle), "{needle:?} not in {error}");
    }
}

#[test]
fn a_full_disk_leaves_the_old_file_and_no_temporary() {
    // `ulimit -f` makes writes past 64 KiB fail (EFBIG, with SIGXFSZ ignored) as a full disk
    // does: the 512² PNG is far larger.
    let dir = temp_dir("full-disk");
    let out = dir.join("frame.png");
    std::fs::write(&out, b"the previous frame").unwrap();
    let output = relief_with_deadline(
        &format!(
            "{} trap '' XFSZ; ulimit -f 64;",
            common::on_lavapipe_prefix()
        ),
        &["render", "--out", out.to_str().unwrap()],
    );
    one_error_line(&output, &["frame.png"]);
    assert_eq!(std::fs::read(&out).unwrap(), b"the previous frame");
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name())
        .collect();
    assert_eq!(left.len(), 1, "temporary files left: {left:?}");
}

#[test]
fn fifos_and_devices_are_refused_without_reading() {
    let dir = temp_dir("fifo");
    let fifo = dir.join("model.obj");
    let made = Command::new("mkfifo").arg(&fifo).status().expect("mkfifo");
    assert!(made.success());
    let out = dir.join("out.png");
    let out = out.to_str().unwrap();
    let fifo_arg = fifo.to_str().unwrap();
    // As the OBJ, as a texture, as an MTL library.
    one_error_line(
        &relief_with_deadline("", &["render", fifo_arg, "--out", out]),
        &["model.obj", "not a regular file"],
    );
    one_error_line(
        &relief_with_deadline("", &["render", "--albedo", fifo_arg, "--out", out]),
        &["model.obj", "not a regular file"],
    );
    let obj = write(
        &dir,
        "uses-fifo.obj",
        format!("mtllib {fifo_arg}\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").as_bytes(),
    );
    one_error_line(
        &relief_with_deadline("", &["render", &obj, "--out", out]),
        &["model.obj", "not a regular file"],
    );
    for device in ["/dev/zero", "/dev/urandom"] {
        one_error_line(
            &relief_with_deadline("", &["render", device, "--out", out]),
            &[device, "not a regular file"],
        );
        one_error_line(
            &relief_with_deadline("", &["render", "--normal-map", device, "--out", out]),
            &[device, "not a regular file"],
        );
    }
    assert!(!Path::new(out).exists());
}

#[test]
fn files_over_their_cap_are_refused_before_reading() {
    let dir = temp_dir("caps");
    // A sparse 3 GiB file: refused from its size, never read.
    let big = dir.join("big.obj");
    let file = std::fs::File::create(&big).unwrap();
    file.set_len(3 << 30).unwrap();
    let out = dir.join("out.png");
    one_error_line(
        &relief_with_deadline(
            "",
            &[
                "render",
                big.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ],
        ),
        &["big.obj", "over the limit of 1024 MiB", "--max-obj-mib"],
    );
    // A texture within the default cap but over a lowered one.
    let png_path = write(&dir, "tex.png", &png(512, 512));
    one_error_line(
        &relief_with_deadline(
            "",
            &[
                "render",
                "--albedo",
                &png_path,
                "--max-texture-mib",
                "1",
                "--out",
                out.to_str().unwrap(),
            ],
        ),
        &["tex.png", "512x512", "over the limit of 1 MiB"],
    );
}

#[test]
fn flag_values_reach_relief_checks() {
    let dir = temp_dir("flags");
    let out = dir.join("out.png");
    let out = out.to_str().unwrap();
    let usage = |args: &[&str], needle: &str| {
        let output = relief(args, &[]);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains(needle),
            "{args:?}: {needle:?} not in {stderr}"
        );
    };
    usage(&["render", "--ambient", "NaN", "--out", out], "finite");
    usage(&["render", "--ambient", "inf", "--out", out], "finite");
    usage(
        &["render", "--device", "", "--out", out],
        "empty device name",
    );
    usage(&["render", "--size", "-5x10", "--out", out], "at least 1");
    one_error_line(
        &relief(&["render", "--fov", "-1", "--out", out], &[]),
        &["field of view"],
    );
    one_error_line(
        &relief(&["render", "--max-error", "-1", "--out", out], &[]),
        &["--max-error"],
    );
    one_error_line(
        &relief(&["render", "--light-dir", "0,0,0", "--out", out], &[]),
        &["light: direction", "not zero"],
    );
    assert!(!Path::new(out).exists());
    // A camera straight above its target still has an up vector.
    let output = relief(
        &[
            "render", "--eye", "0,5,0", "--target", "0,0,0", "--size", "32x32", "--out", out,
        ],
        &[],
    );
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
}

#[test]
fn file_names_in_messages_are_cut_to_a_sane_length() {
    let dir = temp_dir("long-name");
    let long = dir.join(format!("{}.obj", "n".repeat(250)));
    let output = relief(
        &[
            "render",
            long.to_str().unwrap(),
            "--out",
            dir.join("o.png").to_str().unwrap(),
        ],
        &[],
    );
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(stderr.len() < 600, "{} bytes of error", stderr.len());
}

/// A valid one-triangle glTF: the writer (its buffer) and the JSON around it, to be broken.
fn triangle_gltf() -> (gltf_writer::Writer, serde_json::Value) {
    let mut w = gltf_writer::Writer::default();
    let primitive = serde_json::json!({
        "attributes": {
            "POSITION": w.floats(&[[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
        },
        "indices": w.indices(&[0, 1, 2], gltf_writer::UNSIGNED_SHORT),
    });
    let root = serde_json::json!({
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0 }],
        "meshes": [{ "primitives": [primitive] }],
    });
    (w, root)
}

/// The triangle's `.gltf` with `change` made to its JSON, written as `name`.
fn broken_gltf(
    dir: &Path,
    name: &str,
    w: &gltf_writer::Writer,
    root: &serde_json::Value,
    change: &dyn Fn(&mut serde_json::Value),
) -> String {
    let mut value: serde_json::Value = serde_json::from_str(&w.gltf(root.clone())).expect("JSON");
    change(&mut value);
    write(dir, name, value.to_string().as_bytes())
}

#[test]
fn a_valid_gltf_and_glb_render_and_outside_paths_need_allow_outside() {
    let dir = temp_dir("gltf-valid");
    let (w, root) = triangle_gltf();
    for path in [
        write(&dir, "ok.gltf", w.gltf(root.clone()).as_bytes()),
        write(&dir, "ok.glb", &w.glb(root.clone())),
        // Told apart by content: a glb named .obj is still a glb.
        write(&dir, "glb-named.obj", &w.glb(root.clone())),
    ] {
        let out = dir.join("ok.png");
        let output = relief(
            &[
                "render",
                &path,
                "--validate",
                "--size",
                "16x16",
                "--out",
                out.to_str().unwrap(),
            ],
            &[],
        );
        assert!(
            output.status.success(),
            "{path}: {}",
            String::from_utf8_lossy(&output.stderr)
        );
    }
    // The buffer in the folder above, reached with `..`: refused, then allowed.
    let inner = dir.join("inner");
    std::fs::create_dir_all(&inner).unwrap();
    std::fs::write(dir.join("outside.bin"), &w.bin).unwrap();
    let mut outside = root;
    outside["asset"] = serde_json::json!({ "version": "2.0" });
    outside["buffers"] =
        serde_json::json!([{ "uri": "../outside.bin", "byteLength": w.bin.len() }]);
    outside["bufferViews"] = serde_json::json!(w.views);
    outside["accessors"] = serde_json::json!(w.accessors);
    let path = write(&inner, "escape.gltf", outside.to_string().as_bytes());
    fails_cleanly(
        &dir,
        &[&path],
        &[],
        &[
            "escape.gltf",
            "buffers[0]",
            "outside the model's folder",
            "--allow-outside",
        ],
    );
    // A symbolic link inside the folder that leads out of it is refused as well.
    std::os::unix::fs::symlink(dir.join("outside.bin"), inner.join("link.bin")).unwrap();
    let mut linked = outside.clone();
    linked["buffers"][0]["uri"] = "link.bin".into();
    let path_linked = write(&inner, "linked.gltf", linked.to_string().as_bytes());
    fails_cleanly(
        &dir,
        &[&path_linked],
        &[],
        &["linked.gltf", "buffers[0]", "outside the model's folder"],
    );
    let out = dir.join("allowed.png");
    let output = relief(
        &[
            "render",
            &path,
            "--allow-outside",
            "--size",
            "16x16",
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    );
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
}

#[test]
fn broken_glb_containers() {
    let dir = temp_dir("glb-container");
    let (w, root) = triangle_gltf();
    let glb = w.glb(root);
    let truncated = write(&dir, "truncated.glb", &glb[..glb.len() / 2]);
    fails_cleanly(
        &dir,
        &[&truncated],
        &[],
        &["truncated.glb", "truncated .glb", "header says"],
    );
    let mut magic = glb.clone();
    magic[..4].copy_from_slice(b"gLTF");
    let magic = write(&dir, "magic.glb", &magic);
    let line = fails_cleanly(&dir, &[&magic], &[], &["magic.glb", "not a binary glTF"]);
    assert!(!line.contains("OBJ"), "{line}");
    let mut version = glb.clone();
    version[4] = 1;
    let version = write(&dir, "version.glb", &version);
    fails_cleanly(&dir, &[&version], &[], &["version.glb", "glb version 1"]);
    let mut chunk = glb.clone();
    chunk[12..16].copy_from_slice(&0x00ff_ffffu32.to_le_bytes());
    let chunk = write(&dir, "chunk.glb", &chunk);
    fails_cleanly(
        &dir,
        &[&chunk],
        &[],
        &["chunk.glb", "chunk 0", "runs past the end"],
    );
}

#[test]
fn broken_gltf_json_and_accessors() {
    let dir = temp_dir("gltf-json");
    let (w, root) = triangle_gltf();
    let text = w.gltf(root.clone());
    let syntax = write(&dir, "syntax.gltf", text.replacen('}', "},", 1).as_bytes());
    fails_cleanly(&dir, &[&syntax], &[], &["syntax.gltf", "JSON", "line"]);
    let broken = |name: &str, change: &dyn Fn(&mut serde_json::Value)| {
        broken_gltf(&dir, name, &w, &root, change)
    };
    let past = broken("past.gltf", &|v| v["accessors"][0]["count"] = 4.into());
    fails_cleanly(
        &dir,
        &[&past],
        &[],
        &["past.gltf", "accessors[0]", "bufferViews[0]"],
    );
    let huge = broken("huge.gltf", &|v| {
        v["accessors"][0]["count"] = (1u64 << 31).into()
    });
    fails_cleanly(
        &dir,
        &[&huge],
        &[],
        &[
            "huge.gltf",
            "accessors[0]",
            "2147483648 elements",
            "over the limit",
        ],
    );
    let index = {
        let (mut w, mut root) = triangle_gltf();
        root["meshes"][0]["primitives"][0]["indices"] =
            w.indices(&[0, 1, 7], gltf_writer::UNSIGNED_INT).into();
        write(&dir, "index.gltf", w.gltf(root).as_bytes())
    };
    fails_cleanly(
        &dir,
        &[&index],
        &[],
        &[
            "index.gltf",
            "meshes[0].primitives[0]",
            "index 7",
            "3 vertices",
        ],
    );
    let cycle =
        broken(
            "cycle.gltf",
            &|v| {
                v["nodes"] =
                    serde_json::json!([{ "mesh": 0, "children": [1] }, { "children": [0] }])
            },
        );
    fails_cleanly(&dir, &[&cycle], &[], &["cycle.gltf", "nodes[0]", "cycle"]);
    let required = broken("required.gltf", &|v| {
        v["extensionsUsed"] = serde_json::json!(["KHR_draco_mesh_compression"]);
        v["extensionsRequired"] = serde_json::json!(["KHR_draco_mesh_compression"]);
    });
    fails_cleanly(
        &dir,
        &[&required],
        &[],
        &["required.gltf", "KHR_draco_mesh_compression"],
    );
    // Offsets near 2^64 must not wrap into a passing bounds check (found in review).
    let offset = broken("offset.gltf", &|v| {
        v["bufferViews"][0]["byteOffset"] = serde_json::json!(u64::MAX - 8)
    });
    fails_cleanly(
        &dir,
        &[&offset],
        &[],
        &["offset.gltf", "bufferViews[0]", "past the end"],
    );
    let no_data = broken("no-data.gltf", &|v| {
        v["accessors"][1]
            .as_object_mut()
            .unwrap()
            .remove("bufferView");
    });
    fails_cleanly(
        &dir,
        &[&no_data],
        &[],
        &["no-data.gltf", "accessors[1]", "bufferView"],
    );
    let second_bin = broken("second-bin.gltf", &|v| {
        v["buffers"] = serde_json::json!([v["buffers"][0].clone(), { "byteLength": 4 }]);
    });
    fails_cleanly(
        &dir,
        &[&second_bin],
        &[],
        &["second-bin.gltf", "buffers[1]", "only buffers[0]"],
    );
    let invalid = broken("invalid.gltf", &|v| v["nodes"][0]["mesh"] = 9.into());
    fails_cleanly(&dir, &[&invalid], &[], &["invalid.gltf", "nodes[0].mesh"]);
}

#[test]
fn broken_gltf_buffers_and_images() {
    let dir = temp_dir("gltf-data");
    let (w, root) = triangle_gltf();
    let broken = |name: &str, change: &dyn Fn(&mut serde_json::Value)| {
        broken_gltf(&dir, name, &w, &root, change)
    };
    let missing = broken("missing.gltf", &|v| {
        v["buffers"][0]["uri"] = "nowhere.bin".into()
    });
    fails_cleanly(
        &dir,
        &[&missing],
        &[],
        &["missing.gltf", "buffers[0]", "nowhere.bin"],
    );
    let not_base64 = broken("not-base64.gltf", &|v| {
        v["buffers"][0]["uri"] = "data:application/octet-stream,AAAA".into()
    });
    fails_cleanly(
        &dir,
        &[&not_base64],
        &[],
        &["not-base64.gltf", "buffers[0]", "not base64"],
    );
    let bad_base64 = broken("bad-base64.gltf", &|v| {
        v["buffers"][0]["uri"] = "data:application/octet-stream;base64,@@@@".into()
    });
    fails_cleanly(
        &dir,
        &[&bad_base64],
        &[],
        &["bad-base64.gltf", "buffers[0]", "not valid base64"],
    );
    let short = broken("short.gltf", &|v| {
        v["buffers"][0]["byteLength"] = 4096.into()
    });
    fails_cleanly(
        &dir,
        &[&short],
        &[],
        &["short.gltf", "buffers[0]", "byteLength 4096"],
    );
    // An image of a type relief does not decode (a GIF in a data URI, and one by mimeType).
    let with_image = |name: &str, image: serde_json::Value| {
        broken(name, &|v| {
            v["materials"] = serde_json::json!([{ "normalTexture": { "index": 0 } }]);
            v["textures"] = serde_json::json!([{ "source": 0 }]);
            v["images"] = serde_json::json!([image.clone()]);
            v["meshes"][0]["primitives"][0]["material"] = 0.into();
        })
    };
    let gif = with_image(
        "gif.gltf",
        serde_json::json!({ "uri": "data:image/gif;base64,R0lGODlhAQABAAAAACw=" }),
    );
    fails_cleanly(&dir, &[&gif], &[], &["gif.gltf", "images[0]", "image/gif"]);
    std::fs::write(dir.join("picture.webp"), b"RIFF....WEBP").unwrap();
    let webp = with_image(
        "webp.gltf",
        serde_json::json!({ "uri": "picture.webp", "mimeType": "image/webp" }),
    );
    fails_cleanly(
        &dir,
        &[&webp],
        &[],
        &["webp.gltf", "images[0]", "image/webp"],
    );
    // A file image that is not a PNG or JPEG whatever its name: refused when decoded.
    std::fs::write(dir.join("fake.png"), b"not an image at all").unwrap();
    let fake = with_image("fake.gltf", serde_json::json!({ "uri": "fake.png" }));
    fails_cleanly(&dir, &[&fake], &[], &["fake.png"]);
}

/// A `--max-error` no configuration can reach is refused after the densest configuration of
/// each method is measured, naming the best error they reach, not after the whole sweep.
#[test]
fn an_unreachable_max_error_is_refused_naming_the_best_reachable() {
    let dir = temp_dir("unreachable-max-error");
    let out = dir.join("frame.png");
    let out = out.to_str().expect("a UTF-8 path");
    let output = relief(&["render", "--max-error", "1e-9", "--out", out], &[]);
    assert_eq!(output.status.code(), Some(1));
    one_error_line(&output, &["cannot be reached", "at best"]);
    let line = common::the_error_line(&output);
    // The best it names is a real, positive error in degrees.
    let best: f32 = line
        .split("reach ")
        .nth(1)
        .and_then(|rest| rest.split('°').next())
        .and_then(|number| number.parse().ok())
        .unwrap_or_else(|| panic!("no best error in {line:?}"));
    assert!(best > 0.0 && best < 1.0, "{line}");
    // Refused before the sweep: it never got to choosing a configuration.
    assert!(!String::from_utf8_lossy(&output.stdout).contains("chosen"));
    assert!(!Path::new(out).exists());
}
