//! One device's conformance report: results.json, results.xml (JUnit) and index.html, each
//! case's result, reference and error mask, and a zoomed crop around each failed pixel.
//! Failures come first everywhere a person reads.

use std::{fmt::Write as _, path::Path};

use anyhow::Context as _;
use image::{Rgba, RgbaImage};
use relief::{
    chart::xml_escape as escape,
    conform::{self, CaseResult, Verdict},
    DeviceInfo,
};

use crate::scene_args::{create_dir, write_atomically};

/// How many failed pixels of a case get a zoomed crop.
const CROPS_PER_CASE: usize = 8;
/// A crop's window (pixels each side of the failed one) and how much each pixel is enlarged.
const CROP_RADIUS: i64 = 4;
const CROP_SCALE: u32 = 12;

/// The precision a device reports, which decides the reference's allowances.
#[derive(Clone, Copy, Debug)]
pub(super) struct Limits {
    pub(super) sub_pixel_bits: u32,
    pub(super) sub_texel_bits: u32,
    pub(super) mipmap_bits: u32,
}

/// Every chosen case on one device.
pub(super) struct DeviceRun {
    pub(super) info: DeviceInfo,
    pub(super) limits: Limits,
    pub(super) results: Vec<CaseResult>,
    pub(super) seconds: f64,
}

impl DeviceRun {
    pub(super) fn line(&self) -> String {
        format!("{} ({})", self.info.name, self.info.driver)
    }

    pub(super) fn count(&self, verdict: Verdict) -> usize {
        self.results.iter().filter(|r| r.verdict == verdict).count()
    }

    pub(super) fn failed(&self) -> Vec<&'static str> {
        self.results
            .iter()
            .filter(|r| r.verdict == Verdict::Fail)
            .map(|r| r.name)
            .collect()
    }
}

/// The order a reader wants: failures, then warnings, then the rest as they ran.
pub(super) fn rank(verdict: Verdict) -> u8 {
    match verdict {
        Verdict::Fail => 0,
        Verdict::QualityWarning => 1,
        Verdict::NotSupported => 2,
        Verdict::Pass => 3,
    }
}

/// results.json, results.xml (JUnit) and index.html of one device, in `dir`.
pub(super) fn write_reports(dir: &Path, run: &DeviceRun) -> anyhow::Result<()> {
    write_bytes(&dir.join("results.json"), json(run).as_bytes())?;
    write_bytes(&dir.join("results.xml"), junit(&[run]).as_bytes())?;
    write_bytes(&dir.join("index.html"), html(run).as_bytes())?;
    Ok(())
}

pub(super) fn write_bytes(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    use std::io::Write as _;
    write_atomically(path, |mut file| Ok(file.write_all(bytes)?))
}

fn write_png(path: &Path, picture: &RgbaImage) -> anyhow::Result<()> {
    let mut bytes = Vec::new();
    picture
        .write_to(
            &mut std::io::Cursor::new(&mut bytes),
            image::ImageFormat::Png,
        )
        .context("encoding a PNG")?;
    write_bytes(path, &bytes)
}

/// A case's result, reference and mask, and a crop around each of its first failed pixels.
pub(super) fn write_images(dir: &Path, result: &CaseResult) -> anyhow::Result<()> {
    let (Some(image), Some(reference), Some(mask)) =
        (&result.result, &result.reference, &result.mask)
    else {
        return Ok(());
    };
    let case_dir = dir.join(result.name);
    create_dir(&case_dir)?;
    write_png(&case_dir.join("result.png"), image)?;
    write_png(&case_dir.join("reference.png"), &reference.color)?;
    write_png(&case_dir.join("mask.png"), mask)?;
    for failure in result.comparison.failures.iter().take(CROPS_PER_CASE) {
        let crop = failure_crop([image, &reference.color, mask], (failure.x, failure.y));
        write_png(&case_dir.join(crop_name(failure)), &crop)?;
    }
    Ok(())
}

fn crop_name(failure: &conform::PixelFailure) -> String {
    format!("failure-{}-{}.png", failure.x, failure.y)
}

/// Result, reference and mask side by side, each a window of (2·CROP_RADIUS + 1)² pixels
/// around (x, y) enlarged CROP_SCALE times, the failed pixel outlined in magenta and pixels
/// outside the frame mid-grey.
fn failure_crop(panels: [&RgbaImage; 3], (x, y): (u32, u32)) -> RgbaImage {
    let side = (2 * CROP_RADIUS + 1) as u32 * CROP_SCALE;
    let gap = 6;
    let mut crop = RgbaImage::from_pixel(3 * side + 2 * gap, side, Rgba([255, 255, 255, 255]));
    for (k, panel) in (0u32..).zip(panels) {
        let left = k * (side + gap);
        for py in 0..side {
            for px in 0..side {
                let sx = i64::from(x) + i64::from(px / CROP_SCALE) - CROP_RADIUS;
                let sy = i64::from(y) + i64::from(py / CROP_SCALE) - CROP_RADIUS;
                let inside = sx >= 0
                    && sy >= 0
                    && sx < i64::from(panel.width())
                    && sy < i64::from(panel.height());
                let centre = sx == i64::from(x) && sy == i64::from(y);
                let (cx, cy) = (px % CROP_SCALE, py % CROP_SCALE);
                let border = cx < 2 || cy < 2 || cx >= CROP_SCALE - 2 || cy >= CROP_SCALE - 2;
                let colour = if centre && border {
                    Rgba([255, 0, 255, 255])
                } else if inside {
                    *panel.get_pixel(sx as u32, sy as u32)
                } else {
                    Rgba([128, 128, 128, 255])
                };
                crop.put_pixel(left + px, py, colour);
            }
        }
    }
    crop
}

fn interior_share(result: &CaseResult) -> f64 {
    let c = &result.comparison;
    if c.covered == 0 {
        0.0
    } else {
        c.interior as f64 / c.covered as f64
    }
}

pub(super) fn limits_json(limits: Limits) -> serde_json::Value {
    serde_json::json!({
        "sub_pixel_precision_bits": limits.sub_pixel_bits,
        "sub_texel_precision_bits": limits.sub_texel_bits,
        "mipmap_precision_bits": limits.mipmap_bits,
    })
}

pub(super) fn case_json(r: &CaseResult) -> serde_json::Value {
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
}

fn json(run: &DeviceRun) -> String {
    let report = serde_json::json!({
        "device": run.line(),
        "limits": limits_json(run.limits),
        "seconds": run.seconds,
        "interior_threshold": conform::INTERIOR_THRESHOLD,
        "fuzzy_limit": conform::FUZZY_LIMIT,
        "flip_limit": conform::FLIP_LIMIT,
        "cases": run.results.iter().map(case_json).collect::<Vec<_>>(),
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

/// The failed pixels as a line each: where, the class, what the device gave, the
/// reference's colour and its allowed range.
fn failure_lines(r: &CaseResult) -> Vec<String> {
    let c = &r.comparison;
    let mut lines: Vec<String> = c
        .failures
        .iter()
        .map(|f| {
            format!(
                "({}, {}) {:?}: device {:?}, reference {:?}, allowed {:?}..{:?} ± {}",
                f.x,
                f.y,
                f.class,
                f.got,
                f.want,
                f.low,
                f.high,
                conform::INTERIOR_THRESHOLD
            )
        })
        .collect();
    let listed = c.failures.len();
    if c.failed_pixels() > listed {
        lines.push(format!("… and {} more", c.failed_pixels() - listed));
    }
    lines
}

/// JUnit XML as CI systems read it: one testsuite per device, one testcase per case; Fail
/// is a failure (with its failed pixels), NotSupported skipped, QualityWarning passes with
/// its numbers in system-out.
pub(super) fn junit(runs: &[&DeviceRun]) -> String {
    let total = |f: &dyn Fn(&DeviceRun) -> usize| runs.iter().map(|r| f(r)).sum::<usize>();
    let mut xml = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        xml,
        "<testsuites name=\"relief conform\" tests=\"{}\" failures=\"{}\" time=\"{:.3}\">",
        total(&|r| r.results.len()),
        total(&|r| r.count(Verdict::Fail)),
        runs.iter().map(|r| r.seconds).sum::<f64>()
    );
    for run in runs {
        junit_suite(&mut xml, run);
    }
    xml.push_str("</testsuites>\n");
    xml
}

fn junit_suite(xml: &mut String, run: &DeviceRun) {
    let _ = writeln!(
        xml,
        "  <testsuite name=\"relief conform on {}\" tests=\"{}\" failures=\"{}\" skipped=\"{}\" time=\"{:.3}\">",
        escape(&run.line()),
        run.results.len(),
        run.count(Verdict::Fail),
        run.count(Verdict::NotSupported),
        run.seconds
    );
    for r in &run.results {
        let _ = write!(
            xml,
            "    <testcase classname=\"relief.conform.{}\" name=\"{}\" time=\"{:.3}\">",
            escape(&super::slug(&run.info)),
            escape(r.name),
            r.seconds
        );
        match r.verdict {
            Verdict::Fail => {
                let message = if r.note.is_empty() {
                    format!("Fail ({})", r.comparison.caught_by())
                } else {
                    r.note.clone()
                };
                let body = std::iter::once(numbers(r))
                    .chain(failure_lines(r))
                    .collect::<Vec<_>>()
                    .join("\n");
                let _ = write!(
                    xml,
                    "<failure message=\"{}\">{}</failure>",
                    escape(&message),
                    escape(&body)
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
    xml.push_str("  </testsuite>\n");
}

pub(super) const STYLE: &str = "body { font-family: sans-serif; margin: 2em; }\ntable { border-collapse: collapse; }\ntd, th { border: 1px solid #ccc; padding: 4px 8px; vertical-align: top; }\nimg { image-rendering: pixelated; }\nimg.frame { width: 192px; }\n.Pass { color: #060; } .Fail { color: #b00; } .QualityWarning { color: #a60; } .NotSupported { color: #666; }\n";

/// Marks, once the page has loaded, how many images it has and how many failed to load:
/// what a headless browser in the tests reads back.
pub(super) const IMAGE_CHECK: &str = "<script>\nwindow.addEventListener('load', () => {\n  const broken = [...document.images].filter(i => !i.complete || i.naturalWidth === 0);\n  document.body.dataset.images = document.images.length;\n  document.body.dataset.brokenImages = broken.length;\n});\n</script>\n";

fn html(run: &DeviceRun) -> String {
    let mut page = format!("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>relief conform</title>\n<style>\n{STYLE}</style>\n</head>\n<body>\n");
    let l = run.limits;
    let _ = writeln!(page, "<h1>relief conform</h1>\n<p>{} cases on {} in {:.1} s: {} Fail, {} QualityWarning, {} NotSupported, {} Pass. The device's precision: subPixelPrecisionBits {}, subTexelPrecisionBits {}, mipmapPrecisionBits {}. Interior threshold {} steps; mask: green passed, yellow passed by the one-pixel position deviation, red failed. Failures first; each failed pixel's crop shows result, reference and mask, the pixel outlined.</p>",
        run.results.len(), escape(&run.line()), run.seconds,
        run.count(Verdict::Fail), run.count(Verdict::QualityWarning), run.count(Verdict::NotSupported), run.count(Verdict::Pass),
        l.sub_pixel_bits, l.sub_texel_bits, l.mipmap_bits, conform::INTERIOR_THRESHOLD);
    page.push_str("<table>\n<tr><th>case</th><th>verdict</th><th>result</th><th>reference</th><th>error mask</th><th>numbers</th></tr>\n");
    let mut ordered: Vec<&CaseResult> = run.results.iter().collect();
    ordered.sort_by_key(|r| rank(r.verdict));
    for r in ordered {
        case_row(&mut page, r);
    }
    page.push_str("</table>\n");
    page.push_str(IMAGE_CHECK);
    page.push_str("</body>\n</html>\n");
    page
}

fn case_row(page: &mut String, r: &CaseResult) {
    let image = |name: &str| {
        if r.result.is_some() {
            format!(
                "<img class=\"frame\" src=\"{}/{name}\" alt=\"{} {name}\">",
                escape(r.name),
                escape(r.name)
            )
        } else {
            String::from("&mdash;")
        }
    };
    let mut details = escape(&numbers(r));
    if !r.note.is_empty() {
        let _ = write!(details, "<br>{}", escape(&r.note));
    }
    if r.result.is_some() && !r.comparison.failures.is_empty() {
        details.push_str("<br><b>failed pixels</b> (result, reference, mask):");
        let lines = failure_lines(r);
        for (failure, line) in r
            .comparison
            .failures
            .iter()
            .zip(&lines)
            .take(CROPS_PER_CASE)
        {
            let _ = write!(
                details,
                "<br>{}<br><img src=\"{}/{}\" alt=\"{} around ({}, {})\">",
                escape(line),
                escape(r.name),
                crop_name(failure),
                escape(r.name),
                failure.x,
                failure.y
            );
        }
        if lines.len() > CROPS_PER_CASE {
            let _ = write!(
                details,
                "<details><summary>more failed pixels</summary>{}</details>",
                lines[CROPS_PER_CASE..]
                    .iter()
                    .map(|l| escape(l))
                    .collect::<Vec<_>>()
                    .join("<br>")
            );
        }
    }
    let _ = writeln!(
        page,
        "<tr id=\"{}\"><td><b>{}</b><br>{}</td><td class=\"{}\">{}</td><td>{}</td><td>{}</td><td>{}</td><td>{details}</td></tr>",
        escape(r.name),
        escape(r.name),
        escape(r.what),
        r.verdict.name(),
        r.verdict.name(),
        image("result.png"),
        image("reference.png"),
        image("mask.png"),
    );
}
