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
        "flat-map,method-fragment",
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
