//! `relief conform`: every conformance case on the chosen device and on the CPU reference,
//! compared as the CTS compares; a JUnit XML, a JSON and an HTML report with the result,
//! the reference and the error mask of each case. Exit status 1 on any Fail.

use std::{fmt::Write as _, path::PathBuf};

use anyhow::{bail, Context as _};
use relief::{
    chart::xml_escape as escape,
    conform::{self, CaseResult, Verdict},
    reference::{Faults, FillRule},
    RendererDesc,
};

use crate::scene_args::{
    check_validation, create_dir, new_renderer, progress_bar, write_atomically, DeviceArgs,
};

#[derive(clap::Args)]
pub(crate) struct ConformArgs {
    /// Directory for results.xml (JUnit), results.json, index.html and each case's images
    /// (created if missing).
    #[arg(long, value_name = "DIR")]
    pub(crate) out: PathBuf,
    /// Run only these cases (comma-separated); default: all. An unknown name is an error listing them.
    #[arg(long, value_delimiter = ',', value_name = "CASE,...")]
    pub(crate) case: Vec<String>,
    /// Inject a mistake a driver could make into the reference side, to see how the
    /// comparisons catch and report it (a self-test of the harness; every case that the
    /// mistake affects should then Fail).
    #[arg(long, value_enum, value_name = "FAULT")]
    pub(crate) inject_fault: Option<FaultArg>,
    #[command(flatten)]
    pub(crate) gpu: DeviceArgs,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub(crate) enum FaultArg {
    /// The normal map decoded as sRGB.
    SrgbNormalMap,
    /// The normal map's green channel flipped.
    FlipGreen,
    /// The tangent's handedness sign dropped.
    DropHandedness,
    /// The viewport shifted by half a pixel.
    HalfPixelOffset,
    /// Samples on a shared edge covered by neither triangle.
    Gap,
    /// Samples on a shared edge covered by both.
    DoubleHit,
    /// The level of detail one too high.
    LodPlusOne,
    /// No perspective correction.
    Affine,
}

impl FaultArg {
    fn faults(self) -> Faults {
        let none = Faults::default();
        match self {
            FaultArg::SrgbNormalMap => Faults {
                srgb_normal_map: true,
                ..none
            },
            FaultArg::FlipGreen => Faults {
                flip_green: true,
                ..none
            },
            FaultArg::DropHandedness => Faults {
                drop_handedness: true,
                ..none
            },
            FaultArg::HalfPixelOffset => Faults {
                half_pixel_offset: true,
                ..none
            },
            FaultArg::Gap => Faults {
                fill_rule: FillRule::Gap,
                ..none
            },
            FaultArg::DoubleHit => Faults {
                fill_rule: FillRule::DoubleHit,
                ..none
            },
            FaultArg::LodPlusOne => Faults {
                lod_bias: 1.0,
                ..none
            },
            FaultArg::Affine => Faults {
                affine_interpolation: true,
                ..none
            },
        }
    }
}

pub(crate) fn run(args: &ConformArgs) -> anyhow::Result<()> {
    let all = conform::cases();
    let chosen = choose_cases(&all, &args.case)?;
    // Everything that can be known before rendering is checked first.
    check_writable(&args.out)?;
    let mut renderer = new_renderer(&args.gpu, RendererDesc::default())?;
    let log = renderer.validation_log();
    let device = renderer.device_info().clone();
    let (results, seconds) = run_cases(&mut renderer, chosen, args)?;
    drop(renderer);
    let device_line = format!("{} ({})", device.name, device.driver);
    write_reports(&args.out, &results, &device_line, seconds)?;
    let count = |v: Verdict| results.iter().filter(|r| r.verdict == v).count();
    out!(
        "{} cases on {device_line} in {seconds:.1} s: {} Pass, {} QualityWarning, {} NotSupported, {} Fail; report in {}",
        results.len(),
        count(Verdict::Pass),
        count(Verdict::QualityWarning),
        count(Verdict::NotSupported),
        count(Verdict::Fail),
        args.out.join("index.html").display()
    );
    // After the reports: they show what ran even when the validation layer objected.
    check_validation(&log)?;
    let failed: Vec<&str> = results
        .iter()
        .filter(|r| r.verdict == Verdict::Fail)
        .map(|r| r.name)
        .collect();
    if !failed.is_empty() {
        bail!("{} case(s) failed: {}", failed.len(), failed.join(", "));
    }
    Ok(())
}

/// The cases `--case` names, in its order (all of them when it names none); an unknown name
/// fails, listing the cases.
fn choose_cases<'a>(
    all: &'a [conform::Case],
    names: &[String],
) -> anyhow::Result<Vec<&'a conform::Case>> {
    let chosen: Vec<&conform::Case> = if names.is_empty() {
        all.iter().collect()
    } else {
        let mut chosen = Vec::new();
        for name in names {
            match all.iter().find(|c| c.name == name) {
                Some(case) => chosen.push(case),
                None => {
                    let names: Vec<&str> = all.iter().map(|c| c.name).collect();
                    bail!("unknown case {name:?}; the cases are: {}", names.join(", "));
                }
            }
        }
        chosen
    };
    Ok(chosen)
}

/// Creates the output directory and proves a file can be written into it.
fn check_writable(out: &std::path::Path) -> anyhow::Result<()> {
    create_dir(out)?;
    let probe = out.join(".relief-write-test");
    std::fs::write(&probe, b"")
        .with_context(|| format!("{}: the output directory cannot be written", out.display()))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Runs every chosen case with a progress bar, writing each case's images as it goes: the
/// results and the seconds they took.
fn run_cases(
    renderer: &mut relief::Renderer,
    chosen: Vec<&conform::Case>,
    args: &ConformArgs,
) -> anyhow::Result<(Vec<CaseResult>, f64)> {
    let bar = progress_bar(chosen.len());
    let started = std::time::Instant::now();
    let mut results = Vec::new();
    for case in chosen {
        bar.set_message(case.name);
        let faults = args.inject_fault.map(FaultArg::faults).unwrap_or_default();
        // A case that cannot run (an upload or a render failing) fails, and the others go on.
        let result = conform::run_case(renderer, case, faults).unwrap_or_else(|e| {
            conform::CaseResult::failed_to_run(case, format!("the case did not run: {e}"))
        });
        write_images(&args.out, &result)?;
        results.push(result);
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok((results, started.elapsed().as_secs_f64()))
}

/// results.json, results.xml (JUnit) and index.html.
fn write_reports(
    out: &std::path::Path,
    results: &[CaseResult],
    device_line: &str,
    seconds: f64,
) -> anyhow::Result<()> {
    write_bytes(
        &out.join("results.json"),
        json(results, device_line, seconds).as_bytes(),
    )?;
    write_bytes(
        &out.join("results.xml"),
        junit(results, device_line, seconds).as_bytes(),
    )?;
    write_bytes(
        &out.join("index.html"),
        html(results, device_line, seconds).as_bytes(),
    )?;
    Ok(())
}

fn write_bytes(path: &std::path::Path, bytes: &[u8]) -> anyhow::Result<()> {
    use std::io::Write as _;
    write_atomically(path, |mut file| Ok(file.write_all(bytes)?))
}

fn write_images(dir: &std::path::Path, result: &CaseResult) -> anyhow::Result<()> {
    let (Some(image), Some(reference), Some(mask)) =
        (&result.result, &result.reference, &result.mask)
    else {
        return Ok(());
    };
    let case_dir = dir.join(result.name);
    create_dir(&case_dir)?;
    for (name, picture) in [
        ("result.png", image),
        ("reference.png", &reference.color),
        ("mask.png", mask),
    ] {
        let mut bytes = Vec::new();
        picture
            .write_to(
                &mut std::io::Cursor::new(&mut bytes),
                image::ImageFormat::Png,
            )
            .context("encoding a PNG")?;
        write_bytes(&case_dir.join(name), &bytes)?;
    }
    Ok(())
}

fn interior_share(result: &CaseResult) -> f64 {
    let c = &result.comparison;
    if c.covered == 0 {
        0.0
    } else {
        c.interior as f64 / c.covered as f64
    }
}

fn json(results: &[CaseResult], device: &str, seconds: f64) -> String {
    let cases: Vec<serde_json::Value> = results
        .iter()
        .map(|r| {
            let c = &r.comparison;
            serde_json::json!({
                "name": r.name,
                "what": r.what,
                "verdict": r.verdict.name(),
                "note": r.note,
                "seconds": r.seconds,
                "covered_pixels": c.covered,
                "interior_pixels": c.interior,
                "interior_share": interior_share(r),
                "interior_max_difference": c.interior_max_difference,
                "interior_failed": c.interior_failed,
                "edge_pixels": c.edge,
                "edge_by_position_deviation": c.edge_by_deviation,
                "edge_failed": c.edge_failed,
                "background_pixels": c.background,
                "background_failed": c.background_failed,
                "fuzzy": c.fuzzy,
                "flip_mean": c.flip_mean,
                "caught_by": c.caught_by(),
                "failures": c.failures.iter().map(|f| serde_json::json!({
                    "x": f.x, "y": f.y, "class": format!("{:?}", f.class),
                    "got": f.got, "reference": f.want, "low": f.low, "high": f.high,
                })).collect::<Vec<_>>(),
            })
        })
        .collect();
    let report = serde_json::json!({
        "device": device,
        "seconds": seconds,
        "interior_threshold": conform::INTERIOR_THRESHOLD,
        "fuzzy_limit": conform::FUZZY_LIMIT,
        "flip_limit": conform::FLIP_LIMIT,
        "cases": cases,
    });
    serde_json::to_string_pretty(&report).unwrap_or_default() + "\n"
}

fn numbers(r: &CaseResult) -> String {
    let c = &r.comparison;
    format!(
        "interior {}/{} covered pixels ({:.1}%), largest interior difference from the reference colour {} (allowed: the texture precision's range ± {}), {} interior failed; {} edge pixels, {} by position deviation, {} failed; {} background failed; fuzzy {:.4}, FLIP {:.4}",
        c.interior,
        c.covered,
        100.0 * interior_share(r),
        c.interior_max_difference,
        conform::INTERIOR_THRESHOLD,
        c.interior_failed,
        c.edge,
        c.edge_by_deviation,
        c.edge_failed,
        c.background_failed,
        c.fuzzy,
        c.flip_mean
    )
}

/// JUnit XML as CI systems read it: one testcase per case; Fail is a failure, NotSupported
/// is skipped, QualityWarning passes with its numbers in system-out.
fn junit(results: &[CaseResult], device: &str, seconds: f64) -> String {
    let failures = results
        .iter()
        .filter(|r| r.verdict == Verdict::Fail)
        .count();
    let skipped = results
        .iter()
        .filter(|r| r.verdict == Verdict::NotSupported)
        .count();
    let mut xml = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        xml,
        "<testsuites name=\"relief conform\" tests=\"{}\" failures=\"{failures}\" time=\"{seconds:.3}\">",
        results.len()
    );
    let _ = writeln!(
        xml,
        "  <testsuite name=\"relief conform on {}\" tests=\"{}\" failures=\"{failures}\" skipped=\"{skipped}\" time=\"{seconds:.3}\">",
        escape(device),
        results.len()
    );
    for r in results {
        let _ = write!(
            xml,
            "    <testcase classname=\"relief.conform\" name=\"{}\" time=\"{:.3}\">",
            escape(r.name),
            r.seconds
        );
        match r.verdict {
            Verdict::Fail => {
                let _ = write!(
                    xml,
                    "<failure message=\"{}\">{}</failure>",
                    escape(&if r.note.is_empty() {
                        format!("Fail ({})", r.comparison.caught_by())
                    } else {
                        r.note.clone()
                    }),
                    escape(&numbers(r))
                );
            }
            Verdict::NotSupported => {
                let _ = write!(
                    xml,
                    "<skipped message=\"{}\"/>",
                    escape(&format!("NotSupported: {}", r.note))
                );
            }
            Verdict::Pass | Verdict::QualityWarning => {}
        }
        let _ = writeln!(
            xml,
            "<system-out>{}: {}</system-out></testcase>",
            r.verdict.name(),
            escape(&numbers(r))
        );
    }
    xml.push_str("  </testsuite>\n</testsuites>\n");
    xml
}

fn html(results: &[CaseResult], device: &str, seconds: f64) -> String {
    let mut page = String::from(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>relief conform</title>\n<style>\nbody { font-family: sans-serif; margin: 2em; }\ntable { border-collapse: collapse; }\ntd, th { border: 1px solid #ccc; padding: 4px 8px; vertical-align: top; }\nimg { image-rendering: pixelated; width: 192px; }\n.Pass { color: #060; } .Fail { color: #b00; } .QualityWarning { color: #a60; } .NotSupported { color: #666; }\n</style>\n</head>\n<body>\n",
    );
    let _ = writeln!(page, "<h1>relief conform</h1>\n<p>{} cases on {} in {seconds:.1} s. Interior threshold {} steps; mask: green passed, yellow passed by the one-pixel position deviation, red failed.</p>", results.len(), escape(device), conform::INTERIOR_THRESHOLD);
    page.push_str("<table>\n<tr><th>case</th><th>verdict</th><th>result</th><th>reference</th><th>error mask</th><th>numbers</th></tr>\n");
    for r in results {
        let image = |name: &str| {
            if r.result.is_some() {
                format!(
                    "<img src=\"{}/{name}\" alt=\"{} {name}\">",
                    escape(r.name),
                    escape(r.name)
                )
            } else {
                String::from("&mdash;")
            }
        };
        let _ = writeln!(
            page,
            "<tr><td><b>{}</b><br>{}</td><td class=\"{}\">{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}{}</td></tr>",
            escape(r.name),
            escape(r.what),
            r.verdict.name(),
            r.verdict.name(),
            image("result.png"),
            image("reference.png"),
            image("mask.png"),
            escape(&numbers(r)),
            if r.note.is_empty() { String::new() } else { format!("<br>{}", escape(&r.note)) }
        );
    }
    // Marks, once the page has loaded, how many images it has and how many failed to load:
    // what a headless browser in the tests reads back.
    page.push_str("</table>\n<script>\nwindow.addEventListener('load', () => {\n  const broken = [...document.images].filter(i => !i.complete || i.naturalWidth === 0);\n  document.body.dataset.images = document.images.length;\n  document.body.dataset.brokenImages = broken.length;\n});\n</script>\n</body>\n</html>\n");
    page
}
