//! Conformance against the CPU reference: every case passes on this device (lavapipe in CI),
//! and every mistake a driver could make, injected into the reference side, fails a case,
//! caught by a named comparison. Validation on.

mod common;

use relief::{
    conform::{self, Verdict},
    reference::{Faults, FillRule},
};

fn case(name: &str) -> conform::Case {
    conform::cases()
        .into_iter()
        .find(|c| c.name == name)
        .unwrap_or_else(|| panic!("no case {name}"))
}

#[test]
fn every_case_passes_on_this_device() {
    let cases = conform::cases();
    assert!(cases.len() >= 30, "{} cases", cases.len());
    let mut renderer = common::renderer();
    let mut failed = Vec::new();
    for case in &cases {
        let result = conform::run_case(&mut renderer, case, Faults::default()).expect("case runs");
        let c = &result.comparison;
        println!(
            "{:28} {:14} interior {:6}/{:6} ({:5.1}%) max {:2}  edge {:5} by deviation {:3}",
            case.name,
            result.verdict.name(),
            c.interior,
            c.covered,
            100.0 * c.interior as f64 / c.covered.max(1) as f64,
            c.interior_max_difference,
            c.edge,
            c.edge_by_deviation
        );
        if result.verdict != Verdict::Pass {
            failed.push(format!(
                "{}: {:?} ({})",
                case.name,
                result.verdict,
                c.caught_by()
            ));
        }
    }
    common::finish(renderer);
    assert!(failed.is_empty(), "cases not passing: {failed:#?}");
}

/// glTF's MASK and BLEND with the depth pre-pass: their draws stay out of the pre-pass
/// (holes and glass would write depth there) and are drawn after it with depth LESS.
#[test]
fn the_alpha_cases_pass_with_the_depth_prepass() {
    use relief::Measure;
    let mut renderer = common::renderer();
    renderer.use_depth_prepass(true);
    let mut failed = Vec::new();
    for name in ["alpha-mask", "alpha-blend"] {
        let result =
            conform::run_case(&mut renderer, &case(name), Faults::default()).expect("runs");
        let c = &result.comparison;
        if result.verdict != Verdict::Pass {
            failed.push(format!(
                "{name}: {} ({} interior, {} edge pixels failed)",
                c.caught_by(),
                c.interior_failed,
                c.edge_failed
            ));
        }
    }
    common::finish(renderer);
    assert!(failed.is_empty(), "{failed:#?}");
}

/// Runs `name` with `faults` on the reference side; it must fail, and says what caught it.
fn fails(name: &str, faults: Faults) -> &'static str {
    fails_case(&case(name), faults)
}

fn fails_case(case: &conform::Case, faults: Faults) -> &'static str {
    let name = case.name;
    let mut renderer = common::renderer();
    let result = conform::run_case(&mut renderer, case, faults).expect("case runs");
    common::finish(renderer);
    let c = &result.comparison;
    println!(
        "{name} with {faults:?}: {:?}, caught by {} ({} interior, {} edge, {} background pixels failed; fuzzy {:.4}, FLIP {:.4})",
        result.verdict,
        c.caught_by(),
        c.interior_failed,
        c.edge_failed,
        c.background_failed,
        c.fuzzy,
        c.flip_mean
    );
    assert_eq!(
        result.verdict,
        Verdict::Fail,
        "{name} passed with {faults:?}"
    );
    c.caught_by()
}

#[test]
fn a_normal_map_decoded_as_srgb_fails() {
    let faults = Faults {
        srgb_normal_map: true,
        ..Faults::default()
    };
    assert_eq!(fails("flat-map", faults), "interior threshold");
}

#[test]
fn fresnel_without_schlicks_term_fails() {
    let faults = Faults {
        fresnel_without_schlick: true,
        ..Faults::default()
    };
    fails("pbr-spheres", faults);
}

#[test]
fn a_roughness_not_squared_fails() {
    let faults = Faults {
        roughness_not_squared: true,
        ..Faults::default()
    };
    fails("pbr-spheres", faults);
}

#[test]
fn occlusion_on_the_lights_fails() {
    let faults = Faults {
        occlusion_on_direct_light: true,
        ..Faults::default()
    };
    fails("pbr-maps", faults);
}

#[test]
fn an_emissive_map_read_as_linear_fails() {
    let faults = Faults {
        emissive_as_linear: true,
        ..Faults::default()
    };
    fails("pbr-maps", faults);
}

#[test]
fn an_environment_sampled_without_lod_fails() {
    let faults = Faults {
        environment_without_lod: true,
        ..Faults::default()
    };
    fails("environment-spheres", faults);
}

#[test]
fn a_flipped_green_channel_fails() {
    let faults = Faults {
        flip_green: true,
        ..Faults::default()
    };
    assert_eq!(fails("mirrored-uv", faults), "interior threshold");
}

#[test]
fn a_dropped_tangent_handedness_fails() {
    let faults = Faults {
        drop_handedness: true,
        ..Faults::default()
    };
    assert_eq!(fails("mirrored-uv", faults), "interior threshold");
}

#[test]
fn a_half_pixel_viewport_offset_fails() {
    let faults = Faults {
        half_pixel_offset: true,
        ..Faults::default()
    };
    fails("default", faults);
}

#[test]
fn a_crack_along_shared_edges_fails() {
    // The reference leaves the diagonal's pixels to neither triangle: nothing may cover them.
    let faults = Faults {
        fill_rule: FillRule::Gap,
        ..Faults::default()
    };
    assert_eq!(fails("shared-diagonal", faults), "background");
}

#[test]
fn a_double_hit_along_shared_edges_fails() {
    // Covered by both, the first drawn wins the depth test: the diagonal takes the first
    // triangle's colour. The device gives each tie to exactly one of the two, so in one of
    // the two draw orders that is the second drawn, and the case must fail there.
    let faults = Faults {
        fill_rule: FillRule::DoubleHit,
        ..Faults::default()
    };
    let reversed = conform::Case {
        name: "shared-diagonal-reversed",
        what: "the shared diagonal, the upper triangle drawn first",
        build: || conform::shared_diagonal(true),
    };
    let mut renderer = common::renderer();
    let verdicts: Vec<Verdict> = [case("shared-diagonal"), reversed]
        .iter()
        .map(|c| conform::run_case(&mut renderer, c, faults).expect("case runs"))
        .map(|r| {
            println!(
                "{}: {:?} caught by {}",
                r.name,
                r.verdict,
                r.comparison.caught_by()
            );
            r.verdict
        })
        .collect();
    common::finish(renderer);
    assert!(verdicts.contains(&Verdict::Fail), "{verdicts:?}");
}

#[test]
fn a_level_of_detail_off_by_one_fails() {
    let faults = Faults {
        lod_bias: 1.0,
        ..Faults::default()
    };
    fails("size-257x131", faults);
}

#[test]
fn missing_perspective_correction_fails() {
    let faults = Faults {
        affine_interpolation: true,
        ..Faults::default()
    };
    fails("default", faults);
}

fn relief(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_relief"))
        .args(args)
        .output()
        .expect("run relief")
}

/// Checks that `html` nests its elements properly (void elements aside) and returns the
/// `src` of every image.
fn html_images(html: &str) -> Vec<String> {
    const VOID: [&str; 4] = ["meta", "img", "br", "link"];
    let mut open: Vec<String> = Vec::new();
    let mut images = Vec::new();
    let mut rest = html;
    while let Some(start) = rest.find('<') {
        let end = rest[start..].find('>').expect("an unclosed tag") + start;
        let tag = &rest[start + 1..end];
        rest = &rest[end + 1..];
        if tag.starts_with('!') {
            continue;
        }
        let name: String = tag
            .trim_start_matches('/')
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric())
            .collect();
        if let Some(closing) = tag.strip_prefix('/') {
            let closing: String = closing
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric())
                .collect();
            assert_eq!(
                open.pop().as_deref(),
                Some(closing.as_str()),
                "misnested </{closing}>"
            );
        } else if VOID.contains(&name.as_str()) {
            if name == "img" {
                let src = tag.split("src=\"").nth(1).and_then(|s| s.split('"').next());
                images.push(src.expect("an img with a src").to_owned());
            }
        } else {
            open.push(name);
        }
    }
    assert!(open.is_empty(), "unclosed elements: {open:?}");
    images
}

#[test]
fn relief_conform_writes_reports_a_ci_and_a_browser_read() {
    let dir = common::scratch_dir("conform", "reports");
    let out = dir.join("report");
    let output = relief(&[
        "conform",
        "--validate",
        "--case",
        "flat-map,shared-diagonal,sliver",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let summary = String::from_utf8_lossy(&output.stdout);
    assert!(
        summary.contains("3 cases") && summary.contains("3 Pass"),
        "{summary}"
    );
    // JUnit XML: well-formed, one testcase per case, no failures.
    let xml = std::fs::read_to_string(out.join("results.xml")).expect("results.xml");
    let mut reader = quick_xml::Reader::from_str(&xml);
    let mut testcases = 0;
    loop {
        match reader.read_event().expect("well-formed XML") {
            quick_xml::events::Event::Start(e) | quick_xml::events::Event::Empty(e)
                if e.name().as_ref() == b"testcase" =>
            {
                testcases += 1
            }
            quick_xml::events::Event::Eof => break,
            _ => {}
        }
    }
    assert_eq!(testcases, 3);
    assert!(xml.contains("failures=\"0\""), "{xml}");
    // JSON: the numbers behind each verdict.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).expect("json"))
            .expect("JSON");
    let cases = json["cases"].as_array().expect("cases");
    assert_eq!(cases.len(), 3);
    assert!(cases.iter().all(|c| c["verdict"] == "Pass"), "{json}");
    // The sliver may have no interior pixel where the device snaps to 4 sub-pixel bits
    // (SwiftShader): two steps of margin are then an eighth of a pixel.
    assert!(cases
        .iter()
        .filter(|c| c["name"] != "sliver")
        .all(|c| c["interior_pixels"].as_u64() > Some(0)));
    // HTML: properly nested, and every image it shows is there and decodes.
    let html = std::fs::read_to_string(out.join("index.html")).expect("index.html");
    let images = html_images(&html);
    assert_eq!(images.len(), 9, "{images:?}");
    for src in images {
        image::open(out.join(&src)).unwrap_or_else(|e| panic!("{src}: {e}"));
    }
    in_a_browser(&out.join("index.html"), 9);
}

/// Loads the report in headless Chromium and checks that every image it shows loaded (the
/// page marks the count on its body once loaded). Without Chromium the test says so and
/// skips this check, unless RELIEF_REQUIRE_TEST_DATA is set (CI installs it: `.ci/run`).
fn in_a_browser(page: &std::path::Path, images: usize) {
    let Some(browser) = ["chromium", "chromium-browser", "google-chrome"]
        .into_iter()
        .find(|b| {
            std::process::Command::new(b)
                .arg("--version")
                .output()
                .is_ok_and(|o| o.status.success())
        })
    else {
        assert!(
            std::env::var_os("RELIEF_REQUIRE_TEST_DATA").is_none(),
            "no headless browser (apt-get install chromium) and RELIEF_REQUIRE_TEST_DATA is set"
        );
        eprintln!("skipping the browser check: no chromium installed");
        return;
    };
    let page = page.canonicalize().expect("report path");
    let output = std::process::Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--virtual-time-budget=10000",
            "--dump-dom",
        ])
        .arg(format!("file://{}", page.display()))
        .output()
        .expect("run the browser");
    let dom = String::from_utf8_lossy(&output.stdout);
    assert!(
        dom.contains(&format!("data-images=\"{images}\"")),
        "the page did not load its images: {dom}"
    );
    assert!(
        dom.contains("data-broken-images=\"0\""),
        "broken images in the report: {dom}"
    );
}

#[test]
fn a_failing_case_gives_exit_status_1_and_a_junit_failure() {
    let dir = common::scratch_dir("conform", "failing");
    let out = dir.join("report");
    let output = relief(&[
        "conform",
        "--case",
        "method-fragment,flat-map",
        "--inject-fault",
        "srgb-normal-map",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(1));
    let line = common::the_error_line(&output);
    assert!(line.contains("1 case(s) failed: flat-map"), "{line}");
    let xml = std::fs::read_to_string(out.join("results.xml")).expect("results.xml");
    assert!(
        xml.contains("failures=\"1\"")
            && xml.contains("<failure message=\"Fail (interior threshold)\""),
        "{xml}"
    );
    let html = std::fs::read_to_string(out.join("index.html")).expect("index.html");
    assert!(
        html.contains("class=\"Fail\">Fail<"),
        "the report shows no Fail"
    );
    // The failing pixels are red in the mask.
    let mask = image::open(out.join("flat-map/mask.png"))
        .expect("mask")
        .to_rgba8();
    assert!(mask.pixels().any(|p| p.0 == [255, 0, 0, 255]));
    // Failures come first: flat-map fails and ran second, method-fragment passes.
    let row = |name: &str| html.find(&format!("<tr id=\"{name}\">")).expect("a row");
    assert!(row("flat-map") < row("method-fragment"));
    // Each listed failed pixel has its zoomed crop, the pixel outlined in magenta at the
    // middle of the result panel, and JSON and JUnit name the pixel.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).expect("json"))
            .expect("JSON");
    let flat_map = json["cases"]
        .as_array()
        .expect("cases")
        .iter()
        .find(|c| c["name"] == "flat-map")
        .expect("flat-map in the JSON");
    let failures = flat_map["failures"].as_array().expect("failures");
    assert!(!failures.is_empty());
    let (x, y) = (
        failures[0]["x"].as_u64().unwrap(),
        failures[0]["y"].as_u64().unwrap(),
    );
    let crop_name = format!("flat-map/failure-{x}-{y}.png");
    assert!(html.contains(&crop_name), "no crop in the report");
    let crop = image::open(out.join(&crop_name)).expect("crop").to_rgba8();
    assert_eq!((crop.width(), crop.height()), (3 * 108 + 12, 108));
    assert_eq!(crop.get_pixel(48, 54).0, [255, 0, 255, 255]);
    assert!(
        xml.contains(&format!("({x}, {y}) Interior: device")),
        "{xml}"
    );
    let images = html_images(&html);
    in_a_browser(&out.join("index.html"), images.len());
}

#[test]
fn conform_on_every_device_writes_a_matrix_and_a_junit_suite_per_device() {
    // Both CPU drivers where both are installed (CI installs both: .ci/run); else what the
    // loader has.
    let lavapipe = common::find_lavapipe_manifest();
    let both = lavapipe.is_some() && std::path::Path::new(common::SWIFTSHADER_MANIFEST).exists();
    assert!(
        both || std::env::var_os("RELIEF_REQUIRE_TEST_DATA").is_none(),
        "RELIEF_REQUIRE_TEST_DATA is set and a CPU driver is missing"
    );
    let dir = common::scratch_dir("conform", "every-device");
    let out = dir.join("report");
    let mut command = std::process::Command::new(env!("CARGO_BIN_EXE_relief"));
    command.args([
        "conform",
        "--validate",
        "--device",
        "all",
        "--case",
        "flat-map,sliver",
        "--out",
    ]);
    command.arg(&out);
    if both {
        command.env(
            "VK_ICD_FILENAMES",
            format!(
                "{}:{}",
                lavapipe.unwrap_or_default(),
                common::SWIFTSHADER_MANIFEST
            ),
        );
        command.env("RELIEF_DEVICE", "lavapipe");
    }
    let output = command.output().expect("run relief");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).expect("json"))
            .expect("JSON");
    let devices = json["devices"].as_array().expect("devices");
    if both {
        assert_eq!(devices.len(), 2, "{json}");
        // RELIEF_DEVICE's device first: the one the others are compared with.
        assert!(devices[0]["device"]
            .as_str()
            .unwrap()
            .starts_with("llvmpipe"));
        assert!(devices[1]["device"]
            .as_str()
            .unwrap()
            .starts_with("SwiftShader"));
    }
    let cases = json["cases"].as_array().expect("cases");
    assert_eq!(cases.len(), 2);
    for case in cases {
        let verdicts = case["verdicts"].as_array().expect("verdicts");
        assert_eq!(verdicts.len(), devices.len());
        assert!(verdicts.iter().all(|v| v == "Pass"), "{case}");
        assert_eq!(
            case["differences_from_first_device"]
                .as_array()
                .unwrap()
                .len(),
            devices.len() - 1
        );
    }
    // JUnit: one testsuite per device, each with both cases.
    let xml = std::fs::read_to_string(out.join("results.xml")).expect("results.xml");
    let mut reader = quick_xml::Reader::from_str(&xml);
    let (mut suites, mut testcases) = (0, 0);
    loop {
        match reader.read_event().expect("well-formed XML") {
            quick_xml::events::Event::Start(e) if e.name().as_ref() == b"testsuite" => suites += 1,
            quick_xml::events::Event::Start(e) if e.name().as_ref() == b"testcase" => {
                testcases += 1
            }
            quick_xml::events::Event::Eof => break,
            _ => {}
        }
    }
    assert_eq!((suites, testcases), (devices.len(), 2 * devices.len()));
    // Each device's own report, linked from the matrix.
    let html = std::fs::read_to_string(out.join("index.html")).expect("index.html");
    html_images(&html);
    for device in devices {
        let sub = device["directory"].as_str().expect("directory");
        assert!(
            html.contains(&format!("{sub}/index.html#flat-map")),
            "{html}"
        );
        assert!(out.join(sub).join("flat-map/result.png").exists());
    }
}

#[test]
fn bad_conform_arguments_fail_before_anything_renders() {
    let dir = common::scratch_dir("conform", "bad");
    let out = dir.join("out");
    let out_arg = out.to_str().unwrap();
    let line = common::the_error_line(&relief(&[
        "conform", "--case", "nonsense", "--out", out_arg,
    ]));
    assert!(
        line.contains("unknown case \"nonsense\"") && line.contains("default"),
        "{line}"
    );
    assert!(
        !out.exists(),
        "an unknown case created the output directory"
    );
    let line = common::the_error_line(&relief(&["conform", "--device", "9", "--out", out_arg]));
    assert!(line.contains("9"), "{line}");
    assert!(!out.join("index.html").exists());
    std::fs::write(dir.join("file"), b"").unwrap();
    let blocked = dir.join("file").join("report");
    let line = common::the_error_line(&relief(&["conform", "--out", blocked.to_str().unwrap()]));
    assert!(line.contains("report"), "{line}");
}
