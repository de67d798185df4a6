//! Where normal mapping breaks: each known failure (shared/design/failure-modes.md) provoked by
//! the smallest scene that shows it, measured for every method, with a stated bound.
//!
//! Every case returns rows of (case, method, metric, value, verdict) and the images the
//! methods drew, for a contact sheet. Variants that are not methods (an sRGB-decoded map, a
//! DirectX map read as OpenGL, mip settings, f32 matrices) are rows of their own, named
//! `method+variant`, because they are how those failures happen in practice.

pub(crate) mod cases;
mod metrics;
pub(crate) mod minification;
pub(crate) mod scenes;

use std::path::Path;

use image::{Rgba, RgbaImage};

pub use crate::brdf::Brdf;
use crate::{error::Result, Method, Renderer};
use cases::*;

/// The method relief uses unless told otherwise; it must pass every case.
pub const DEFAULT_METHOD: Method = Method::Tangent;

/// The CSV header.
pub const CSV_HEADER: &str = "case,method,metric,value,verdict";

/// Side of every case's frames, in pixels.
pub(crate) const SIZE: u32 = 128;

/// How a metric is judged.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Bound {
    AtMost(f64),
    AtLeast(f64),
}

impl Bound {
    fn holds(self, value: f64) -> bool {
        match self {
            Bound::AtMost(limit) => value <= limit,
            Bound::AtLeast(limit) => value >= limit,
        }
    }
}

/// One measured row.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub case: &'static str,
    pub method: String,
    pub metric: &'static str,
    pub value: f64,
    pub bound: Bound,
}

impl Row {
    pub fn pass(&self) -> bool {
        self.value.is_finite() && self.bound.holds(self.value)
    }
}

/// A case's rows and the images for its contact sheet.
pub struct CaseReport {
    pub case: &'static str,
    pub title: &'static str,
    /// The BRDF the case was shaded with.
    pub brdf: Brdf,
    pub rows: Vec<Row>,
    pub images: Vec<(String, RgbaImage)>,
}

struct Case {
    name: &'static str,
    title: &'static str,
    run: fn(&mut Renderer, &mut CaseReport) -> Result<()>,
}

const CASES: [Case; 15] = [
    Case {
        name: "mirrored-uv-quad",
        title: "1. Mirrored UV islands: quad pair",
        run: mirrored_quad,
    },
    Case {
        name: "mirrored-uv-sphere",
        title: "1. Mirrored UV islands: sphere",
        run: mirrored_sphere,
    },
    Case {
        name: "degenerate-uv",
        title: "2. Degenerate UV triangles",
        run: degenerate_uv,
    },
    Case {
        name: "obj-repair",
        title: "3. Zero, missing and NaN normals in an OBJ",
        run: obj_repair,
    },
    Case {
        name: "nonuniform-scale",
        title: "4. Non-uniform scale (1,4,1)",
        run: nonuniform_scale,
    },
    Case {
        name: "negative-scale",
        title: "4. Negative scale (-1,1,1)",
        run: negative_scale,
    },
    Case {
        name: "translation-1e3",
        title: "5. Object and camera moved by 10^3",
        run: translation,
    },
    Case {
        name: "precision-1e5",
        title: "6. Object and camera at 10^5",
        run: precision,
    },
    Case {
        name: "colour-space",
        title: "7. Normal map decoded as sRGB",
        run: colour_space,
    },
    Case {
        name: "green-channel",
        title: "7. OpenGL vs DirectX green channel",
        run: green_channel,
    },
    Case {
        name: "below-horizon",
        title: "8. Light below the geometric horizon",
        run: below_horizon,
    },
    Case {
        name: "leaning-normals",
        title: "8. Vertex normals leaning 45° on a flat face (the Chest)",
        run: leaning_normals,
    },
    Case {
        name: "silhouette",
        title: "9. Silhouettes",
        run: silhouette,
    },
    Case {
        name: "back-faces",
        title: "11. Back faces of a double-sided quad",
        run: back_faces,
    },
    Case {
        name: "two-channel",
        title: "12. Two-channel maps with x²+y² > 1",
        run: two_channel,
    },
];

/// The names of every case, in order (minification is listed last: it is the slow one).
pub fn case_names() -> Vec<&'static str> {
    CASES
        .iter()
        .map(|c| c.name)
        .chain(["minification"])
        .collect()
}

/// Runs one case by name for every method, shaded with `brdf`.
///
/// # Errors
/// An unknown name or a failed render.
pub fn run_case(renderer: &mut Renderer, name: &str, brdf: Brdf) -> Result<CaseReport> {
    if name == "minification" {
        let mut report = CaseReport {
            case: "minification",
            title: "10. Minification and motion",
            brdf,
            rows: vec![],
            images: vec![],
        };
        minification::minification(renderer, &mut report)?;
        return Ok(report);
    }
    let case = CASES
        .iter()
        .find(|c| c.name == name)
        .ok_or_else(|| crate::Error::InvalidInput(format!("no stability case {name:?}")))?;
    let mut report = CaseReport {
        case: case.name,
        title: case.title,
        brdf,
        rows: vec![],
        images: vec![],
    };
    (case.run)(renderer, &mut report)?;
    Ok(report)
}

/// The CSV text of every row.
pub fn csv(reports: &[CaseReport]) -> String {
    let mut text = format!("{CSV_HEADER}\n");
    for row in reports.iter().flat_map(|r| &r.rows) {
        let verdict = if row.pass() { "pass" } else { "fail" };
        text.push_str(&format!(
            "{},{},{},{:.6},{verdict}\n",
            row.case, row.method, row.metric, row.value
        ));
    }
    text
}

impl CaseReport {
    fn push(&mut self, method: impl Into<String>, metric: &'static str, value: f64, bound: Bound) {
        self.rows.push(Row {
            case: self.case,
            method: method.into() + self.brdf.suffix(),
            metric,
            value,
            bound,
        });
    }

    /// The methods this BRDF runs: all, but the vertex method under GGX.
    fn methods(&self) -> Vec<Method> {
        Method::ALL
            .into_iter()
            .filter(|&m| self.brdf == Brdf::BlinnPhong || m != Method::Vertex)
            .collect()
    }

    /// The case's grey material ([`scenes::material`]) with `normal_map`, as this run shades.
    fn material(&self, normal_map: Option<RgbaImage>) -> crate::scene::MaterialDesc {
        self.brdf.shade(scenes::material(normal_map))
    }

    /// The images side by side with their names above them, as one PNG.
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn write_contact_sheet(&self, path: &Path) -> Result<()> {
        let label_height = 18;
        let width: u32 = self
            .images
            .iter()
            .map(|(_, i)| i.width() + 4)
            .sum::<u32>()
            .max(1);
        let height = self
            .images
            .iter()
            .map(|(_, i)| i.height())
            .max()
            .unwrap_or(1)
            + label_height;
        let mut sheet = RgbaImage::from_pixel(width, height, Rgba([255, 255, 255, 255]));
        let mut x = 0;
        for (name, image) in &self.images {
            let label = crate::chart::label(name, image.width(), label_height)?;
            image::imageops::overlay(&mut sheet, &label, i64::from(x), 0);
            image::imageops::overlay(&mut sheet, image, i64::from(x), i64::from(label_height));
            x += image.width() + 4;
        }
        sheet.save(path).map_err(|e| crate::Error::Output {
            path: path.to_owned(),
            message: e.to_string(),
        })
    }
}
