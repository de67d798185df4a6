//! The study's charts, drawn with plotters as SVG and rasterised to PNG with resvg (with the
//! DejaVu Sans font embedded, so no system fonts are needed).

use std::{collections::BTreeMap, path::Path};

use plotters::prelude::*;

use crate::{
    error::{Error, Result},
    study::{Brdf, Row},
    Method,
};

const SIZE: (u32, u32) = (960, 640);

fn color(method: Method) -> RGBColor {
    let [r, g, b] = method.chart_color();
    RGBColor(r, g, b)
}

/// Points on the lower-left envelope: each is better in y than every point cheaper in x.
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut sorted = points.to_vec();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut front: Vec<(f64, f64)> = Vec::new();
    for p in sorted {
        if front.last().is_none_or(|last| p.1 < last.1) {
            front.push(p);
        }
    }
    front
}

fn chart_error(e: impl std::fmt::Display) -> Error {
    Error::Internal(format!("drawing a chart: {e}"))
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::MAX, f64::MIN), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if lo > hi {
        (0.1, 1.0)
    } else {
        (lo / 1.5, hi * 1.5)
    }
}

/// A chart with both axes logarithmic over `points`, mean normal error up the side: `series`
/// draws into it, then the legend goes top right. `whole_x` labels the x axis without decimals
/// (counts and bytes). Returns the SVG text.
fn log_log_svg(
    title: &str,
    x_label: &str,
    whole_x: bool,
    points: impl Iterator<Item = (f64, f64)> + Clone,
    series: impl FnOnce(&mut LogLogChart<'_, '_>) -> Result<()>,
) -> Result<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(chart_error)?;
        let (x0, x1) = range(points.clone().map(|p| p.0));
        let (y0, y1) = range(points.map(|p| p.1));
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(64)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
            .map_err(chart_error)?;
        let whole = |v: &f64| format!("{v:.0}");
        let mut mesh = chart.configure_mesh();
        mesh.x_desc(x_label)
            .y_desc("mean normal error (degrees)")
            .label_style(("sans-serif", 14));
        if whole_x {
            mesh.x_label_formatter(&whole);
        }
        mesh.draw().map_err(chart_error)?;
        series(&mut chart)?;
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(chart_error)?;
        root.present().map_err(chart_error)?;
    }
    Ok(svg)
}

type LogLogChart<'a, 'b> =
    ChartContext<'a, SVGBackend<'b>, Cartesian2d<LogCoord<f64>, LogCoord<f64>>>;

/// A series' points that a log-log chart can place.
fn positive(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    points
        .iter()
        .copied()
        .filter(|p| p.0 > 0.0 && p.1 > 0.0)
        .collect()
}

/// One chart: for each method and BRDF, its points and the line through its own Pareto
/// front (Blinn-Phong: filled points, a thick line; GGX: hollow points, a thin line); each
/// BRDF's front over all methods drawn over them in black.
fn draw(
    title: &str,
    x_label: &str,
    series: &BTreeMap<(Method, Brdf), Vec<(f64, f64)>>,
    mark_front: bool,
) -> Result<String> {
    let all = series.values().flatten().copied();
    let several = series.keys().any(|&(_, b)| b == Brdf::Ggx);
    log_log_svg(title, x_label, false, all, |chart| {
        for (&(method, brdf), points) in series {
            let style = color(method);
            let points = positive(points);
            let (width, label) = match (brdf, several) {
                (Brdf::BlinnPhong, false) => (2, method.name().to_owned()),
                (Brdf::BlinnPhong, true) => (2, format!("{} (Blinn-Phong)", method.name())),
                (Brdf::Ggx, _) => (1, format!("{} (GGX)", method.name())),
            };
            chart
                .draw_series(LineSeries::new(
                    pareto_front(&points),
                    style.stroke_width(width),
                ))
                .map_err(chart_error)?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], style.stroke_width(width))
                });
            let filled = brdf == Brdf::BlinnPhong;
            chart
                .draw_series(points.iter().map(|&p| {
                    Circle::new(
                        p,
                        3,
                        if filled {
                            style.filled()
                        } else {
                            style.stroke_width(1)
                        },
                    )
                }))
                .map_err(chart_error)?;
        }
        if mark_front {
            draw_fronts(chart, series, several)?;
        }
        Ok(())
    })
}

/// Each BRDF's Pareto front over all its methods, in black.
fn draw_fronts(
    chart: &mut LogLogChart<'_, '_>,
    series: &BTreeMap<(Method, Brdf), Vec<(f64, f64)>>,
    several: bool,
) -> Result<()> {
    for brdf in Brdf::ALL {
        let all: Vec<_> = series
            .iter()
            .filter(|((_, b), _)| *b == brdf)
            .flat_map(|(_, points)| positive(points))
            .collect();
        if all.is_empty() {
            continue;
        }
        let front = pareto_front(&all);
        let label = if several {
            let name = match brdf {
                Brdf::BlinnPhong => "Blinn-Phong",
                Brdf::Ggx => "GGX",
            };
            format!("Pareto front ({name})")
        } else {
            "Pareto front (all methods)".to_owned()
        };
        chart
            .draw_series(LineSeries::new(front.clone(), BLACK.stroke_width(1)))
            .map_err(chart_error)?
            .label(label)
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(1)));
        chart
            .draw_series(
                front
                    .iter()
                    .map(|&p| Circle::new(p, 6, BLACK.stroke_width(1))),
            )
            .map_err(chart_error)?;
    }
    Ok(())
}

/// SVG options with the embedded DejaVu Sans as every family: no system fonts needed.
fn svg_options() -> resvg::usvg::Options<'static> {
    let mut options = resvg::usvg::Options::default();
    options
        .fontdb_mut()
        .load_font_data(dejavu::sans::regular().to_vec());
    options.fontdb_mut().set_sans_serif_family("DejaVu Sans");
    options.font_family = "DejaVu Sans".into();
    options
}

fn rasterise(svg: &str, path: &Path) -> Result<()> {
    let tree = resvg::usvg::Tree::from_str(svg, &svg_options()).map_err(chart_error)?;
    let size = tree.size().to_int_size();
    let mut pixmap = resvg::tiny_skia::Pixmap::new(size.width(), size.height())
        .ok_or_else(|| chart_error("empty chart"))?;
    resvg::render(
        &tree,
        resvg::tiny_skia::Transform::default(),
        &mut pixmap.as_mut(),
    );
    pixmap.save_png(path).map_err(|e| Error::Output {
        path: path.to_owned(),
        message: e.to_string(),
    })
}

fn write_both(dir: &Path, stem: &str, svg: &str) -> Result<()> {
    let svg_path = dir.join(format!("{stem}.svg"));
    std::fs::write(&svg_path, svg).map_err(|cause| Error::Output {
        path: svg_path,
        message: cause.to_string(),
    })?;
    rasterise(svg, &dir.join(format!("{stem}.png")))
}

/// Writes `<prefix>speed-accuracy.svg/.png` (error against frame time, per method, Pareto front marked)
/// and `<prefix>error-triangles.svg/.png` (error against triangle count; for the mapped methods, the
/// best map size at each count) for one scene's rows.
///
/// # Errors
/// A chart that cannot be drawn or written.
pub fn write_charts(dir: &Path, prefix: &str, scene: &str, rows: &[Row]) -> Result<()> {
    let mut by_time: BTreeMap<(Method, Brdf), Vec<(f64, f64)>> = BTreeMap::new();
    let mut by_triangles: BTreeMap<(Method, Brdf), BTreeMap<u64, f64>> = BTreeMap::new();
    // The MSAA rows measure silhouettes, not shading: the charts compare methods at 1 sample.
    for row in rows.iter().filter(|r| r.config.samples == 1) {
        let error = f64::from(row.normal_err_mean_deg);
        let key = (row.config.method, row.config.brdf);
        by_time.entry(key).or_default().push((row.wall_ms, error));
        // The normal error is the BRDF's to neither: triangles are charted under Blinn-Phong.
        if row.config.brdf != Brdf::BlinnPhong {
            continue;
        }
        let best = by_triangles
            .entry(key)
            .or_default()
            .entry(row.config.triangles())
            .or_insert(f64::MAX);
        *best = best.min(error);
    }
    let speed = draw(
        &format!("{scene}: normal error against frame time"),
        "wall time per frame (ms, render + readback)",
        &by_time,
        true,
    )?;
    write_both(dir, &format!("{prefix}speed-accuracy"), &speed)?;
    let by_triangles: BTreeMap<(Method, Brdf), Vec<(f64, f64)>> = by_triangles
        .into_iter()
        .map(|(m, points)| (m, points.into_iter().map(|(t, e)| (t as f64, e)).collect()))
        .collect();
    let triangles = draw(
        &format!("{scene}: normal error against triangles"),
        "triangles",
        &by_triangles,
        false,
    )?;
    write_both(dir, &format!("{prefix}error-triangles"), &triangles)
}

/// One series of a [`write_scatter`] chart: a name, an RGB colour and its points.
pub type Series = (String, [u8; 3], Vec<(f64, f64)>);

/// Writes `<stem>.svg/.png`: mean normal error against `x_label` (both axes logarithmic), a
/// line and points per series, and `marked` (the chosen point) ringed in black.
///
/// # Errors
/// A chart that cannot be drawn or written.
pub fn write_scatter(
    dir: &Path,
    stem: &str,
    title: &str,
    x_label: &str,
    series: &[Series],
    marked: Option<(f64, f64)>,
) -> Result<()> {
    let all = series.iter().flat_map(|s| s.2.iter().copied());
    let svg = log_log_svg(title, x_label, true, all, |chart| {
        for (name, [r, g, b], points) in series {
            let style = RGBColor(*r, *g, *b);
            let mut points: Vec<_> = points
                .iter()
                .copied()
                .filter(|p| p.0 > 0.0 && p.1 > 0.0)
                .collect();
            points.sort_by(|a, b| a.0.total_cmp(&b.0));
            chart
                .draw_series(LineSeries::new(points.clone(), style.stroke_width(2)))
                .map_err(chart_error)?
                .label(name.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], style.stroke_width(2))
                });
            chart
                .draw_series(points.iter().map(|&p| Circle::new(p, 3, style.filled())))
                .map_err(chart_error)?;
        }
        if let Some(point) = marked.filter(|p| p.0 > 0.0 && p.1 > 0.0) {
            chart
                .draw_series(std::iter::once(Circle::new(
                    point,
                    8,
                    BLACK.stroke_width(2),
                )))
                .map_err(chart_error)?
                .label("chosen")
                .legend(|(x, y)| Circle::new((x + 10, y), 6, BLACK.stroke_width(2)));
        }
        Ok(())
    })?;
    write_both(dir, stem, &svg)
}

/// `text` as XML character data or an attribute value: the five special characters escaped,
/// and the control characters XML 1.0 forbids (all below U+0020 but tab, LF and CR) dropped.
pub fn xml_escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\t' | '\n' | '\r' => out.push(c),
            c if u32::from(c) < 0x20 => {}
            c => out.push(c),
        }
    }
    out
}

/// A white strip of `width`×`height` pixels with `text` on it in black, for contact sheets.
///
/// # Errors
/// The text cannot be laid out.
pub fn label(text: &str, width: u32, height: u32) -> Result<image::RgbaImage> {
    let escaped = xml_escape(text);
    let svg = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}"><rect width="100%" height="100%" fill="white"/><text x="3" y="{}" font-family="DejaVu Sans" font-size="11" fill="black">{escaped}</text></svg>"#,
        height - 5
    );
    let tree = resvg::usvg::Tree::from_str(&svg, &svg_options()).map_err(chart_error)?;
    let mut pixmap =
        resvg::tiny_skia::Pixmap::new(width, height).ok_or_else(|| chart_error("empty label"))?;
    resvg::render(
        &tree,
        resvg::tiny_skia::Transform::default(),
        &mut pixmap.as_mut(),
    );
    image::RgbaImage::from_raw(width, height, pixmap.take())
        .ok_or_else(|| chart_error("label size"))
}
