//! `relief conform --device all`: one report over every device, a matrix of cases by devices
//! (failures first), JUnit with one testsuite per device, and for each case where the
//! devices' frames differ, how many pixels differ and which freedom of the spec allows it.

use std::{fmt::Write as _, path::Path};

use relief::{
    chart::xml_escape as escape,
    conform::{CaseResult, Verdict},
    reference::PixelClass,
};

use super::report::{self, DeviceRun};

/// Where two devices' frames of a case differ, by the class the references give the pixel.
#[derive(Clone, Copy, Default)]
struct Differences {
    /// Pixels interior on both devices' references: the colour is determined up to texture
    /// filtering and arithmetic precision.
    interior: usize,
    /// Pixels an edge (coverage or depth order undetermined) on either.
    edge: usize,
}

/// The freedoms of the Vulkan spec that let two conformant devices give different pixels,
/// by where they differ; the spec's section titles (Vulkan 1.3).
const EDGE_FREEDOM: &str = "coverage and depth order near edges: vertex positions are snapped to subPixelPrecisionBits (Rasterization › Polygons › Basic Polygon Rasterization) and depth is interpolated to the implementation's precision (Depth Test)";
const INTERIOR_FREEDOM: &str = "texel filtering and arithmetic precision: the level of detail, filter weights to subTexelPrecisionBits, the mip blend to mipmapPrecisionBits (Textures › Texel Filtering, Level-of-Detail Operation) and the shader's float operations (Appendix: Precision and Operation of SPIR-V Instructions)";

/// The pixels where `b`'s frame differs from `a`'s, classified.
fn differences(a: &CaseResult, b: &CaseResult) -> Option<Differences> {
    let (Some(fa), Some(fb), Some(ra), Some(rb)) =
        (&a.result, &b.result, &a.reference, &b.reference)
    else {
        return None;
    };
    if fa.dimensions() != fb.dimensions() {
        return None;
    }
    let mut d = Differences::default();
    for (i, (pa, pb)) in fa.pixels().zip(fb.pixels()).enumerate() {
        if pa == pb {
            continue;
        }
        if ra.class[i] == PixelClass::Interior && rb.class[i] == PixelClass::Interior {
            d.interior += 1;
        } else {
            d.edge += 1;
        }
    }
    Some(d)
}

/// The freedoms a case's differences exercise: (a) and (b) are [`EDGE_FREEDOM`] and
/// [`INTERIOR_FREEDOM`], which the report states once.
fn freedoms(d: Differences) -> String {
    let mut parts = Vec::new();
    if d.edge > 0 {
        parts.push(format!("{} edge pixels (a)", d.edge));
    }
    if d.interior > 0 {
        parts.push(format!("{} interior pixels (b)", d.interior));
    }
    if parts.is_empty() {
        "identical frames".to_owned()
    } else {
        parts.join("; ")
    }
}

/// One row of the matrix: a case's result on each device, and each later device's
/// differences from the first (compared once, for both the page and the JSON).
struct Row<'a> {
    name: &'static str,
    what: &'static str,
    results: Vec<Option<&'a CaseResult>>,
    differences: Vec<Option<Differences>>,
}

impl Row<'_> {
    fn worst(&self) -> u8 {
        self.results
            .iter()
            .flatten()
            .map(|r| report::rank(r.verdict))
            .min()
            .unwrap_or(u8::MAX)
    }
}

fn rows(runs: &[DeviceRun]) -> Vec<Row<'_>> {
    let Some(first) = runs.first() else {
        return Vec::new();
    };
    let mut rows: Vec<Row<'_>> = first
        .results
        .iter()
        .map(|case| {
            let results: Vec<Option<&CaseResult>> = runs
                .iter()
                .map(|run| run.results.iter().find(|r| r.name == case.name))
                .collect();
            let first = results.first().copied().flatten();
            let differences = results
                .iter()
                .skip(1)
                .map(|r| first.zip(*r).and_then(|(a, b)| differences(a, b)))
                .collect();
            Row {
                name: case.name,
                what: case.what,
                results,
                differences,
            }
        })
        .collect();
    rows.sort_by_key(Row::worst);
    rows
}

/// index.html, results.json and results.xml over every device, in `out`.
pub(super) fn write(out: &Path, runs: &[DeviceRun]) -> anyhow::Result<()> {
    let rows = rows(runs);
    report::write_bytes(&out.join("index.html"), html(runs, &rows).as_bytes())?;
    report::write_bytes(&out.join("results.json"), json(runs, &rows).as_bytes())?;
    let all: Vec<&DeviceRun> = runs.iter().collect();
    report::write_bytes(&out.join("results.xml"), report::junit(&all).as_bytes())?;
    Ok(())
}

fn json(runs: &[DeviceRun], rows: &[Row<'_>]) -> String {
    let devices: Vec<serde_json::Value> = runs
        .iter()
        .map(|run| {
            serde_json::json!({
                "device": run.line(),
                "directory": super::slug(&run.info),
                "limits": report::limits_json(run.limits),
                "seconds": run.seconds,
                "pass": run.count(Verdict::Pass),
                "fail": run.count(Verdict::Fail),
                "quality_warning": run.count(Verdict::QualityWarning),
                "not_supported": run.count(Verdict::NotSupported),
            })
        })
        .collect();
    let cases: Vec<serde_json::Value> = rows
        .iter()
        .map(|row| {
            let differing: Vec<serde_json::Value> = row
                .differences
                .iter()
                .map(|d| match d {
                    Some(d) => serde_json::json!({
                        "edge_pixels": d.edge,
                        "interior_pixels": d.interior,
                        "freedoms": {
                            "edge": (d.edge > 0).then_some(EDGE_FREEDOM),
                            "interior": (d.interior > 0).then_some(INTERIOR_FREEDOM),
                        },
                    }),
                    None => serde_json::Value::Null,
                })
                .collect();
            serde_json::json!({
                "name": row.name,
                "verdicts": row.results.iter().map(|r| r.map(|r| r.verdict.name())).collect::<Vec<_>>(),
                "cases": row.results.iter().map(|r| r.map(report::case_json)).collect::<Vec<_>>(),
                "differences_from_first_device": differing,
            })
        })
        .collect();
    let report = serde_json::json!({ "devices": devices, "cases": cases });
    serde_json::to_string_pretty(&report).unwrap_or_default() + "\n"
}

fn html(runs: &[DeviceRun], rows: &[Row<'_>]) -> String {
    let mut page = format!("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>relief conform: every device</title>\n<style>\n{}</style>\n</head>\n<body>\n<h1>relief conform on {} devices</h1>\n", report::STYLE, runs.len());
    page.push_str("<table>\n<tr><th>device</th><th>verdicts</th><th>subPixel / subTexel / mipmap precision bits</th><th>seconds</th></tr>\n");
    for run in runs {
        let l = run.limits;
        let _ = writeln!(
            page,
            "<tr><td><a href=\"{dir}/index.html\">{}</a></td><td>{} Fail, {} QualityWarning, {} NotSupported, {} Pass</td><td>{} / {} / {}</td><td>{:.1}</td></tr>",
            escape(&run.line()),
            run.count(Verdict::Fail),
            run.count(Verdict::QualityWarning),
            run.count(Verdict::NotSupported),
            run.count(Verdict::Pass),
            l.sub_pixel_bits,
            l.sub_texel_bits,
            l.mipmap_bits,
            run.seconds,
            dir = escape(&super::slug(&run.info)),
        );
    }
    let _ = write!(page, "</table>\n<h2>Cases by devices</h2>\n<p>Failures first. The last column: where each device's frame differs from the first device's, and the freedom of the spec that allows it (both passed where the verdicts say Pass):</p>\n<ul><li>(a) {}</li><li>(b) {}</li></ul>\n<table>\n<tr><th>case</th>", escape(EDGE_FREEDOM), escape(INTERIOR_FREEDOM));
    for run in runs {
        let _ = write!(page, "<th>{}</th>", escape(&run.info.name));
    }
    page.push_str("<th>where the devices differ</th></tr>\n");
    for row in rows {
        let _ = write!(
            page,
            "<tr><td><b>{}</b><br>{}</td>",
            escape(row.name),
            escape(row.what)
        );
        for (run, result) in runs.iter().zip(&row.results) {
            match result {
                Some(r) => {
                    let _ = write!(
                        page,
                        "<td class=\"{v}\"><a href=\"{dir}/index.html#{name}\">{v}</a></td>",
                        v = r.verdict.name(),
                        dir = escape(&super::slug(&run.info)),
                        name = escape(r.name)
                    );
                }
                None => page.push_str("<td>&mdash;</td>"),
            }
        }
        let notes: Vec<String> = row
            .differences
            .iter()
            .zip(runs.iter().skip(1))
            .map(|(d, run)| match d {
                Some(d) => format!("{}: {}", run.info.name, freedoms(*d)),
                None => format!("{}: not compared", run.info.name),
            })
            .collect();
        let _ = writeln!(page, "<td>{}</td></tr>", escape(&notes.join("; ")));
    }
    page.push_str("</table>\n");
    page.push_str(report::IMAGE_CHECK);
    page.push_str("</body>\n</html>\n");
    page
}
