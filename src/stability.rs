//! Where normal mapping breaks: each known failure (shared/design/failure-modes.md) provoked by
//! the smallest scene that shows it, measured for every method, with a stated bound.
//!
//! Every case returns rows of (case, method, metric, value, verdict) and the images the
//! methods drew, for a contact sheet. Variants that are not methods (an sRGB-decoded map, a
//! DirectX map read as OpenGL, mip settings, f32 matrices) are rows of their own, named
//! `method+variant`, because they are how those failures happen in practice.

use std::path::Path;

use glam::{Mat4, Vec3};
use image::{Rgba, RgbaImage};

use crate::{
    compare,
    error::Result,
    scene::{
        procedural, Camera, Light, MaterialDesc, Mesh, NormalChannels, NormalMips, NormalY,
        TextureSource, Triangles,
    },
    FrameDesc, MeasuredFrame, Method, Renderer,
};

/// The method relief uses unless told otherwise; it must pass every case.
pub const DEFAULT_METHOD: Method = Method::Tangent;

/// The CSV header.
pub const CSV_HEADER: &str = "case,method,metric,value,verdict";

const SIZE: u32 = 128;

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
    pub rows: Vec<Row>,
    pub images: Vec<(String, RgbaImage)>,
}

struct Case {
    name: &'static str,
    title: &'static str,
    run: fn(&mut Renderer, &mut CaseReport) -> Result<()>,
}

const CASES: [Case; 14] = [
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

/// Runs one case by name for every method.
///
/// # Errors
/// An unknown name or a failed render.
pub fn run_case(renderer: &mut Renderer, name: &str) -> Result<CaseReport> {
    if name == "minification" {
        let mut report = CaseReport {
            case: "minification",
            title: "10. Minification and motion",
            rows: vec![],
            images: vec![],
        };
        minification(renderer, &mut report)?;
        return Ok(report);
    }
    let case = CASES
        .iter()
        .find(|c| c.name == name)
        .ok_or_else(|| crate::Error::InvalidInput(format!("no stability case {name:?}")))?;
    let mut report = CaseReport {
        case: case.name,
        title: case.title,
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
            method: method.into(),
            metric,
            value,
            bound,
        });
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
        sheet.save(path).map_err(|e| crate::Error::Texture {
            path: path.to_owned(),
            message: e.to_string(),
        })
    }
}

// ---- scenes -------------------------------------------------------------------------------

fn frame(camera_eye: Vec3, light: Vec3) -> FrameDesc {
    FrameDesc {
        width: SIZE,
        height: SIZE,
        background: [0, 0, 0, 255],
        camera: Camera {
            eye: camera_eye,
            target: Vec3::ZERO,
            up: Vec3::Y,
            fov_y_degrees: 40.0,
            near: 0.5,
            far: 20.0,
        },
        light: Light {
            direction: light,
            color: Vec3::ONE,
            ambient: Vec3::splat(0.05),
        },
        model: Mat4::IDENTITY,
        method: DEFAULT_METHOD,
        draw: None,
    }
}

fn front(light: Vec3) -> FrameDesc {
    frame(Vec3::new(0.0, 0.0, 3.0), light)
}

/// Two triangles over [x0,x1]×[y0,y1] facing +Z, UVs per corner (x0,y0), (x1,y0), (x1,y1), (x0,y1).
fn quad(x0: f32, x1: f32, y0: f32, y1: f32, uvs: [[f32; 2]; 4]) -> Triangles {
    let corners = [[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]];
    let order = [0, 1, 2, 0, 2, 3];
    Triangles {
        positions: order.iter().map(|&i| corners[i]).collect(),
        normals: Some(vec![[0.0, 0.0, 1.0]; 6]),
        uvs: order.iter().map(|&i| uvs[i]).collect(),
    }
}

const UNIT_UV: [[f32; 2]; 4] = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];

/// Mirrors triangles in x, reversing the winding so that they still face the same way.
fn mirror_x(triangles: &Triangles) -> Triangles {
    let mut mirrored = triangles.clone();
    for p in &mut mirrored.positions {
        p[0] = -p[0];
    }
    if let Some(normals) = &mut mirrored.normals {
        for n in normals.iter_mut() {
            n[0] = -n[0];
        }
    }
    for t in 0..mirrored.positions.len() / 3 {
        mirrored.positions.swap(3 * t + 1, 3 * t + 2);
        mirrored.uvs.swap(3 * t + 1, 3 * t + 2);
        if let Some(normals) = &mut mirrored.normals {
            normals.swap(3 * t + 1, 3 * t + 2);
        }
    }
    mirrored
}

fn join(a: &Triangles, b: &Triangles) -> Triangles {
    let mut joined = a.clone();
    joined.positions.extend(&b.positions);
    joined.uvs.extend(&b.uvs);
    if let (Some(n), Some(m)) = (&mut joined.normals, &b.normals) {
        n.extend(m);
    }
    joined
}

/// A low-poly UV sphere half (x ≥ 0) or whole; `segments` around, `rings` pole to pole, u from
/// 0 at -Z through 1 at the far side, v up.
fn sphere_half(segments: u32, rings: u32, radius: f32) -> Triangles {
    let point = |i: u32, j: u32| {
        let phi = std::f32::consts::PI * i as f32 / segments as f32; // 0..π over the +x half
        let theta = std::f32::consts::PI * j as f32 / rings as f32; // 0 at the south pole
        let (sin_t, cos_t) = theta.sin_cos();
        let n = Vec3::new(phi.sin() * sin_t, -cos_t, -phi.cos() * sin_t);
        (
            n * radius,
            n,
            [i as f32 / segments as f32, j as f32 / rings as f32],
        )
    };
    let mut t = Triangles {
        normals: Some(Vec::new()),
        ..Default::default()
    };
    for j in 0..rings {
        for i in 0..segments {
            let corners = [
                point(i, j),
                point(i, j + 1),
                point(i + 1, j + 1),
                point(i + 1, j),
            ];
            for k in [0, 1, 2, 0, 2, 3] {
                let (p, n, uv) = corners[k];
                t.positions.push(p.to_array());
                if let Some(normals) = &mut t.normals {
                    normals.push(n.to_array());
                }
                t.uvs.push(uv);
            }
        }
    }
    t
}

/// A sphere whose two halves are mirrored UV islands: the -x half mirrors the +x half's UVs.
fn mirrored_uv_sphere() -> Mesh {
    let half = sphere_half(8, 8, 1.0);
    Mesh::from_triangles(&join(&half, &mirror_x(&half)))
}

/// A sphere with one UV island wrapping around (u from 0 to 1 all the way round).
fn sphere() -> Mesh {
    let mut half = sphere_half(8, 8, 1.0);
    let mut other = sphere_half(8, 8, 1.0);
    // Rotate the second half by π about y so that it covers -x, continuing u from 1 to 2.
    for p in &mut other.positions {
        *p = [-p[0], p[1], -p[2]];
    }
    if let Some(normals) = &mut other.normals {
        for n in normals.iter_mut() {
            *n = [-n[0], n[1], -n[2]];
        }
    }
    for uv in &mut other.uvs {
        uv[0] += 1.0;
    }
    half = join(&half, &other);
    for uv in &mut half.uvs {
        uv[0] *= 0.5;
    }
    Mesh::from_triangles(&half)
}

fn bump(size: u32, cx: f32, cy: f32, sigma: f32, depth: f32) -> RgbaImage {
    procedural::normal_map_from_height(size, depth, |u, v| {
        let d2 = (u - cx).powi(2) + (v - cy).powi(2);
        (-d2 / (2.0 * sigma * sigma)).exp()
    })
}

fn pixels(name: &str, image: RgbaImage) -> TextureSource {
    TextureSource::Pixels {
        name: name.into(),
        image,
    }
}

fn material(normal_map: Option<RgbaImage>) -> MaterialDesc {
    MaterialDesc {
        albedo: None,
        normal_map: normal_map.map(|m| pixels("normal map", m)),
        base_color: [0.7, 0.7, 0.7],
        specular: [0.3, 0.3, 0.3],
        shininess: 32.0,
        ..MaterialDesc::default()
    }
}

fn draw(
    renderer: &mut Renderer,
    mesh: &Mesh,
    material: &MaterialDesc,
    frame: &FrameDesc,
) -> Result<MeasuredFrame> {
    let mesh_handle = renderer.upload_mesh(mesh)?;
    let material_handle = match renderer.upload_material(material) {
        Ok(handle) => handle,
        Err(e) => {
            renderer.destroy_mesh(mesh_handle)?;
            return Err(e);
        }
    };
    let measured = renderer.render_measured(&FrameDesc {
        draw: Some((mesh_handle, material_handle)),
        ..*frame
    });
    renderer.destroy_mesh(mesh_handle)?;
    renderer.destroy_material(material_handle)?;
    measured
}

// ---- metrics ------------------------------------------------------------------------------

/// Largest and mean channel difference between the image and its left-right mirror.
fn asymmetry(image: &RgbaImage) -> (f64, f64) {
    let (w, h) = image.dimensions();
    let (mut max, mut sum, mut count) = (0u8, 0.0, 0.0);
    for y in 0..h {
        for x in 0..w / 2 {
            let (a, b) = (image.get_pixel(x, y), image.get_pixel(w - 1 - x, y));
            for c in 0..3 {
                let d = a[c].abs_diff(b[c]);
                max = max.max(d);
                sum += f64::from(d);
                count += 1.0;
            }
        }
    }
    (f64::from(max), sum / count)
}

/// Covered pixels whose shading normal is not finite.
fn non_finite(measured: &MeasuredFrame) -> f64 {
    measured
        .normals
        .iter()
        .zip(&measured.positions)
        .filter(|(n, p)| p[3] > 0.5 && !(n[0].is_finite() && n[1].is_finite() && n[2].is_finite()))
        .count() as f64
}

/// Mean angle in degrees between two renders' shading normals where both cover the pixel.
fn mean_angle(a: &MeasuredFrame, b: &MeasuredFrame) -> f64 {
    let angles: Vec<f32> = a
        .normals
        .iter()
        .zip(&b.normals)
        .zip(a.positions.iter().zip(&b.positions))
        .filter(|(_, (p, q))| p[3] > 0.5 && q[3] > 0.5)
        .map(|((m, n), _)| {
            compare::angle_degrees(Vec3::new(m[0], m[1], m[2]), Vec3::new(n[0], n[1], n[2]))
        })
        .collect();
    let mean = compare::angle_statistics(angles).0;
    f64::from(mean)
}

fn mean_abs_difference(a: &RgbaImage, b: &RgbaImage) -> f64 {
    let total: f64 = a
        .as_raw()
        .iter()
        .zip(b.as_raw())
        .map(|(x, y)| f64::from(x.abs_diff(*y)))
        .sum();
    total / a.as_raw().len() as f64
}

fn max_difference(a: &RgbaImage, b: &RgbaImage) -> f64 {
    f64::from(compare::max_channel_difference(a, b).unwrap_or(u8::MAX))
}

// ---- cases --------------------------------------------------------------------------------

fn mirrored_quad(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    let left = quad(-1.0, 0.0, -0.5, 0.5, UNIT_UV);
    let mesh = Mesh::from_triangles(&join(&left, &mirror_x(&left)));
    let material = material(Some(bump(64, 0.3, 0.6, 0.1, 0.1)));
    let view = FrameDesc {
        height: SIZE / 2,
        ..front(Vec3::new(0.0, 0.8, 0.6))
    };
    for method in Method::ALL {
        let measured = draw(renderer, &mesh, &material, &FrameDesc { method, ..view })?;
        report.push(
            method.name(),
            "asymmetry_max",
            asymmetry(&measured.color).0,
            Bound::AtMost(2.0),
        );
        report.images.push((method.name().into(), measured.color));
    }
    Ok(())
}

fn mirrored_sphere(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    let mesh = mirrored_uv_sphere();
    let material = material(Some(procedural::brick_normal_map(128)));
    let view = frame(Vec3::new(0.0, 0.6, 3.2), Vec3::new(0.0, 0.9, 0.5));
    for method in Method::ALL {
        let measured = draw(renderer, &mesh, &material, &FrameDesc { method, ..view })?;
        report.push(
            method.name(),
            "asymmetry_mean",
            asymmetry(&measured.color).1,
            Bound::AtMost(0.5),
        );
        report.images.push((method.name().into(), measured.color));
    }
    Ok(())
}

fn degenerate_uv(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    // A strip of four quads: normal UVs, zero-area UVs (one point), collinear UVs, a sliver.
    let mut strip = quad(-1.0, -0.5, -0.5, 0.5, UNIT_UV);
    let uv_sets: [[[f32; 2]; 4]; 3] = [
        [[0.5, 0.5]; 4],
        [[0.0, 0.0], [0.5, 0.5], [1.0, 1.0], [0.25, 0.25]],
        [[0.0, 0.0], [1.0, 0.0], [1.0, 1e-7], [0.0, 1e-7]],
    ];
    for (k, uvs) in uv_sets.iter().enumerate() {
        let x0 = -0.5 + 0.5 * k as f32;
        strip = join(&strip, &quad(x0, x0 + 0.5, -0.5, 0.5, *uvs));
    }
    let mesh = Mesh::from_triangles(&strip);
    let bad_tangents = mesh
        .vertices
        .iter()
        .filter(|v| !v.tangent.iter().all(|c| c.is_finite()))
        .count();
    report.push(
        "mikktspace",
        "non_finite_tangents",
        bad_tangents as f64,
        Bound::AtMost(0.0),
    );
    let material = material(Some(bump(64, 0.5, 0.5, 0.2, 0.1)));
    let view = FrameDesc {
        height: SIZE / 2,
        ..front(Vec3::new(-0.3, 0.4, 0.9))
    };
    for method in Method::ALL {
        let measured = draw(renderer, &mesh, &material, &FrameDesc { method, ..view })?;
        report.push(
            method.name(),
            "non_finite_pixels",
            non_finite(&measured),
            Bound::AtMost(0.0),
        );
        report.images.push((method.name().into(), measured.color));
    }
    Ok(())
}

fn obj_repair(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    // Zero-length normals, a missing normal index, and a duplicated vertex.
    let obj = "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n\
               vn 0 0 0\nvn 0 0 1\nf 1/1/1 2/2/1 3/3/2\nf 1/1 5/3 4/4\n";
    let repaired = crate::scene::load_obj_bytes(Path::new("repair.obj"), obj.as_bytes())?;
    let bad = repaired
        .mesh
        .vertices
        .iter()
        .filter(|v| (Vec3::from(v.normal).length() - 1.0).abs() > 1e-4)
        .count();
    report.push(
        "loader",
        "non_unit_normals_after_repair",
        bad as f64,
        Bound::AtMost(0.0),
    );
    let nan = crate::scene::load_obj_bytes(
        Path::new("nan.obj"),
        b"v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    );
    report.push(
        "loader",
        "nan_obj_rejected",
        f64::from(u8::from(nan.is_err())),
        Bound::AtLeast(1.0),
    );
    let material = material(Some(bump(64, 0.5, 0.5, 0.2, 0.1)));
    for method in Method::ALL {
        let measured = draw(
            renderer,
            &repaired.mesh,
            &material,
            &FrameDesc {
                method,
                ..front(Vec3::new(-0.3, 0.4, 0.9))
            },
        )?;
        report.push(
            method.name(),
            "non_finite_pixels",
            non_finite(&measured),
            Bound::AtMost(0.0),
        );
        report.images.push((method.name().into(), measured.color));
    }
    Ok(())
}

/// The mesh transformed as an exporter would write it: positions by `m`, normals by its
/// inverse transpose, winding reversed when `m` mirrors, tangents regenerated.
fn pre_transformed(mesh: &Mesh, m: Mat4) -> Mesh {
    let normal_matrix = glam::Mat3::from_mat4(m.inverse().transpose());
    let mirrors = m.determinant() < 0.0;
    let mut t = Triangles {
        normals: Some(Vec::new()),
        ..Default::default()
    };
    for tri in mesh.indices.chunks_exact(3) {
        let order = if mirrors {
            [tri[0], tri[2], tri[1]]
        } else {
            [tri[0], tri[1], tri[2]]
        };
        for i in order {
            let v = &mesh.vertices[i as usize];
            t.positions
                .push(m.transform_point3(Vec3::from(v.position)).to_array());
            if let Some(normals) = &mut t.normals {
                normals.push(
                    (normal_matrix * Vec3::from(v.normal))
                        .normalize()
                        .to_array(),
                );
            }
            t.uvs.push(v.uv);
        }
    }
    Mesh::from_triangles(&t)
}

fn scaled_against_pre_scaled(
    renderer: &mut Renderer,
    report: &mut CaseReport,
    scale: Vec3,
    bound: f64,
) -> Result<()> {
    // Turned 45° about z first, so that tangents have a y part for the scale to act on.
    let mesh = pre_transformed(
        &sphere(),
        Mat4::from_rotation_z(std::f32::consts::FRAC_PI_4),
    );
    let model = Mat4::from_scale(scale);
    let pre = pre_transformed(&mesh, model);
    let material = material(Some(procedural::brick_normal_map(128)));
    let extent = scale.abs().max_element();
    let view = frame(
        Vec3::new(1.2, 0.8, 2.6) * extent.max(1.0) * 1.1,
        Vec3::new(-0.5, 0.6, 0.7),
    );
    for method in Method::ALL {
        let transformed = draw(
            renderer,
            &mesh,
            &material,
            &FrameDesc {
                method,
                model,
                ..view
            },
        )?;
        let reference = draw(renderer, &pre, &material, &FrameDesc { method, ..view })?;
        report.push(
            method.name(),
            "mean_normal_angle_deg",
            mean_angle(&transformed, &reference),
            Bound::AtMost(bound),
        );
        report
            .images
            .push((method.name().into(), transformed.color));
    }
    Ok(())
}

fn nonuniform_scale(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    // Bound: MikkTSpace orthogonalises against the normal, which does not commute with a
    // non-uniform scale, so even the right transform differs slightly from regenerating.
    scaled_against_pre_scaled(renderer, report, Vec3::new(1.0, 4.0, 1.0), 1.0)
}

fn negative_scale(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    scaled_against_pre_scaled(renderer, report, Vec3::new(-1.0, 1.0, 1.0), 0.2)
}

fn moved(view: &FrameDesc, offset: Vec3) -> FrameDesc {
    let mut camera = view.camera;
    camera.eye += offset;
    camera.target += offset;
    FrameDesc {
        camera,
        model: Mat4::from_translation(offset) * view.model,
        ..*view
    }
}

/// Draws a brick-mapped quad with each method at the origin and moved by `offset` with its
/// camera, and pushes how much the picture changed; with `against_default`, also how far the
/// moved picture is from the default method's.
fn moved_with_camera(
    renderer: &mut Renderer,
    report: &mut CaseReport,
    view: &FrameDesc,
    offset: Vec3,
    against_default: bool,
) -> Result<()> {
    let mesh = Mesh::from_triangles(&quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
    let material = material(Some(procedural::brick_normal_map(128)));
    let reference = draw(
        renderer,
        &mesh,
        &material,
        &FrameDesc {
            method: DEFAULT_METHOD,
            ..*view
        },
    )?;
    for method in Method::ALL {
        let at_origin = draw(renderer, &mesh, &material, &FrameDesc { method, ..*view })?;
        let far = draw(
            renderer,
            &mesh,
            &material,
            &FrameDesc {
                method,
                ..moved(view, offset)
            },
        )?;
        report.push(
            method.name(),
            "max_diff_vs_origin",
            max_difference(&far.color, &at_origin.color),
            Bound::AtMost(2.0),
        );
        if against_default && method.uses_normal_map() {
            report.push(
                method.name(),
                "mean_diff_vs_default",
                mean_abs_difference(&far.color, &reference.color),
                Bound::AtMost(0.5),
            );
        }
        report.images.push((method.name().into(), far.color));
    }
    Ok(())
}

fn translation(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    // A translation leaking into the tangent shows against a correct frame, not against
    // itself: the view-space offset it leaks is the same before and after the move.
    moved_with_camera(
        renderer,
        report,
        &front(Vec3::new(-0.4, 0.5, 0.8)),
        Vec3::splat(1000.0),
        true,
    )
}

/// Largest screen-space shift (pixels) of the mesh's vertices when the model-view is composed
/// in f32 rather than f64 at `offset`.
fn f32_composition_shift(mesh: &Mesh, view: &FrameDesc, offset: Vec3) -> f64 {
    let far = moved(view, offset);
    let projection = far.camera.projection(1.0).as_dmat4();
    let exact = projection * far.camera.view_f64() * far.model.as_dmat4();
    let single = (far.camera.projection(1.0) * (far.camera.view() * far.model)).as_dmat4();
    let to_pixels = |m: glam::DMat4, p: Vec3| {
        let clip = m * p.as_dvec3().extend(1.0);
        glam::DVec2::new(clip.x / clip.w, clip.y / clip.w) * f64::from(SIZE) * 0.5
    };
    mesh.vertices
        .iter()
        .map(|v| {
            (to_pixels(exact, Vec3::from(v.position)) - to_pixels(single, Vec3::from(v.position)))
                .length()
        })
        .fold(0.0, f64::max)
}

fn precision(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    // An oblique camera, so that the view rotation has no exact entries.
    let view = frame(Vec3::new(0.875, 0.625, 2.625), Vec3::new(-0.4, 0.5, 0.8));
    // The offset and the camera above are exactly representable in f32 at 10^5 (spacing
    // 1/128): the inputs are exact, and any difference comes from how matrices are composed.
    let offset = Vec3::new(100_000.5, 99_999.25, 100_000.75);
    let mesh = Mesh::from_triangles(&quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
    let shift = f32_composition_shift(&mesh, &view, offset);
    report.push(
        "f32-composition",
        "max_vertex_shift_px",
        shift,
        Bound::AtMost(0.05),
    );
    moved_with_camera(renderer, report, &view, offset, false)
}

/// What sampling an sRGB view of the texels does: decode each channel to linear.
fn srgb_decoded(image: &RgbaImage) -> RgbaImage {
    let mut decoded = image.clone();
    for p in decoded.pixels_mut() {
        for c in 0..3 {
            let v = f32::from(p[c]) / 255.0;
            let linear = if v <= 0.04045 {
                v / 12.92
            } else {
                ((v + 0.055) / 1.055).powf(2.4)
            };
            p[c] = (linear * 255.0).round() as u8;
        }
    }
    decoded
}

fn colour_space(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    let mesh = Mesh::from_triangles(&quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
    let flat = RgbaImage::from_pixel(16, 16, Rgba([128, 128, 255, 255]));
    let view = front(Vec3::new(-0.4, 0.5, 0.8));
    let mut variants: Vec<(String, Method, RgbaImage)> = Method::ALL
        .iter()
        .map(|&m| (m.name().to_owned(), m, flat.clone()))
        .collect();
    variants.push((
        format!("{DEFAULT_METHOD}+srgb-decode"),
        DEFAULT_METHOD,
        srgb_decoded(&flat),
    ));
    for (name, method, map) in variants {
        // Map off: the lesson's useNormalTexture = 0 for the mapped methods, no map otherwise.
        let off_method = if method.uses_normal_map() {
            Method::Fragment
        } else {
            method
        };
        let off = draw(
            renderer,
            &mesh,
            &material(None),
            &FrameDesc {
                method: off_method,
                ..view
            },
        )?;
        let measured = draw(
            renderer,
            &mesh,
            &material(Some(map)),
            &FrameDesc { method, ..view },
        )?;
        report.push(
            name.clone(),
            "flat_map_max_diff_vs_no_map",
            max_difference(&measured.color, &off.color),
            Bound::AtMost(2.0),
        );
        report.images.push((name, measured.color));
    }
    Ok(())
}

fn green_channel(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    let mesh = Mesh::from_triangles(&quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
    let gl_map = bump(128, 0.5, 0.5, 0.12, 0.12);
    let mut dx_map = gl_map.clone();
    for p in dx_map.pixels_mut() {
        p[1] = 255 - p[1];
    }
    let view = front(Vec3::new(0.0, 1.0, 0.35));
    let mut variants: Vec<(String, Method, RgbaImage, NormalY)> = Method::ALL
        .iter()
        .map(|&m| (m.name().to_owned(), m, gl_map.clone(), NormalY::Up))
        .collect();
    variants.push((
        format!("{DEFAULT_METHOD}+directx-map-read-as-opengl"),
        DEFAULT_METHOD,
        dx_map.clone(),
        NormalY::Up,
    ));
    variants.push((
        format!("{DEFAULT_METHOD}+directx-map-normal-y-down"),
        DEFAULT_METHOD,
        dx_map,
        NormalY::Down,
    ));
    for (name, method, map, normal_y) in variants {
        let material = MaterialDesc {
            normal_y,
            ..material(Some(map))
        };
        let measured = draw(renderer, &mesh, &material, &FrameDesc { method, ..view })?;
        // Lit from +V (up in the image): the -V side of the bump must not be the bright one.
        let upper = compare::mean_brightness(&measured.color, 44..84, 40..60);
        let lower = compare::mean_brightness(&measured.color, 44..84, 68..88);
        report.push(
            name.clone(),
            "minus_v_side_brighter_by",
            lower - upper,
            Bound::AtMost(2.0),
        );
        report.images.push((name, measured.color));
    }
    Ok(())
}

fn below_horizon(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    let mesh = Mesh::from_triangles(&quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
    // A steep map tilting every normal 53° towards +X, and a light from +X just below the
    // surface's plane: N·L > 0 for the mapped normal, N_geo·L < 0.
    let steep = RgbaImage::from_pixel(16, 16, procedural::encode_normal(Vec3::new(0.8, 0.0, 0.6)));
    let light = Vec3::new(1.0, 0.0, -0.15);
    let view = front(light);
    let dark = FrameDesc {
        light: Light {
            color: Vec3::ZERO,
            ..view.light
        },
        ..view
    };
    for method in Method::ALL {
        let lit = draw(
            renderer,
            &mesh,
            &material(Some(steep.clone())),
            &FrameDesc { method, ..view },
        )?;
        let ambient = draw(
            renderer,
            &mesh,
            &material(Some(steep.clone())),
            &FrameDesc { method, ..dark },
        )?;
        report.push(
            method.name(),
            "max_light_above_ambient",
            max_difference(&lit.color, &ambient.color),
            Bound::AtMost(1.0),
        );
        report.images.push((method.name().into(), lit.color));
    }
    Ok(())
}

fn silhouette(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    let mesh = sphere();
    let bricks = material(Some(procedural::brick_normal_map(128)));
    let view = frame(Vec3::new(0.5, 0.4, 2.8), Vec3::new(-0.5, 0.6, 0.7));
    let plain = draw(
        renderer,
        &mesh,
        &material(None),
        &FrameDesc {
            method: Method::Fragment,
            ..view
        },
    )?;
    let covered = |m: &MeasuredFrame| m.positions.iter().map(|p| p[3] > 0.5).collect::<Vec<_>>();
    let reference = covered(&plain);
    for method in Method::ALL {
        let measured = draw(renderer, &mesh, &bricks, &FrameDesc { method, ..view })?;
        let differing = covered(&measured)
            .iter()
            .zip(&reference)
            .filter(|(a, b)| a != b)
            .count();
        report.push(
            method.name(),
            "coverage_pixels_differing",
            differing as f64,
            Bound::AtMost(0.0),
        );
        report.images.push((method.name().into(), measured.color));
    }
    Ok(())
}

fn back_faces(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    let mesh = Mesh::from_triangles(&quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
    let material = material(Some(bump(64, 0.5, 0.5, 0.15, 0.1)));
    let light = Vec3::new(0.3, 0.4, 0.85);
    let front_view = front(light);
    // The mirror image of the front view: camera and light behind the quad.
    let back_view = frame(
        Vec3::new(0.0, 0.0, -3.0),
        Vec3::new(-light.x, light.y, -light.z),
    );
    for method in Method::ALL {
        let lit_front = draw(
            renderer,
            &mesh,
            &material,
            &FrameDesc {
                method,
                ..front_view
            },
        )?;
        let lit_back = draw(
            renderer,
            &mesh,
            &material,
            &FrameDesc {
                method,
                ..back_view
            },
        )?;
        let whole = 0..SIZE;
        let ratio = compare::mean_brightness(&lit_back.color, whole.clone(), whole.clone())
            / compare::mean_brightness(&lit_front.color, whole.clone(), whole);
        report.push(
            method.name(),
            "back_to_front_brightness_error",
            (1.0 - ratio).abs(),
            Bound::AtMost(0.05),
        );
        report.images.push((method.name().into(), lit_back.color));
    }
    Ok(())
}

fn two_channel(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    let mesh = Mesh::from_triangles(&quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
    // Half the texels hold x = y = 1 (x² + y² = 2), as filtering or bad data can give.
    let map = RgbaImage::from_fn(16, 16, |x, _| {
        if x < 8 {
            Rgba([255, 255, 0, 255])
        } else {
            Rgba([128, 128, 0, 255])
        }
    });
    let material = MaterialDesc {
        normal_channels: NormalChannels::Rg,
        ..material(Some(map))
    };
    for method in Method::ALL {
        let measured = draw(
            renderer,
            &mesh,
            &material,
            &FrameDesc {
                method,
                ..front(Vec3::new(-0.3, 0.4, 0.9))
            },
        )?;
        report.push(
            method.name(),
            "non_finite_pixels",
            non_finite(&measured),
            Bound::AtMost(0.0),
        );
        report.images.push((method.name().into(), measured.color));
    }
    Ok(())
}

// ---- case 10: minification under motion ------------------------------------------------------

const MOTION_FRAMES: usize = 60;
const SUPERSAMPLE: u32 = 4;

/// A plane receding to the horizon, tiled 24 times with fine bumps; the camera drifts slowly.
fn receding_frame(t: usize, size: u32) -> FrameDesc {
    let drift = t as f32 * 0.004;
    FrameDesc {
        width: size,
        height: size,
        background: [0, 0, 0, 255],
        camera: Camera {
            eye: Vec3::new(drift, 0.35, 2.0),
            target: Vec3::new(drift, 0.0, -6.0),
            up: Vec3::Y,
            fov_y_degrees: 50.0,
            near: 0.1,
            far: 40.0,
        },
        // Low light behind the plane, towards the camera: bright, sparkling specular.
        light: Light {
            direction: Vec3::new(0.0, 0.35, -1.0),
            color: Vec3::ONE,
            ambient: Vec3::splat(0.04),
        },
        model: Mat4::IDENTITY,
        method: DEFAULT_METHOD,
        draw: None,
    }
}

fn receding_plane() -> Mesh {
    let tiles = 24.0;
    let positions = [
        [-6.0, 0.0, 2.0],
        [6.0, 0.0, 2.0],
        [6.0, 0.0, -30.0],
        [-6.0, 0.0, -30.0],
    ];
    let uvs = [
        [0.0, 0.0],
        [tiles * 12.0 / 32.0, 0.0],
        [tiles * 12.0 / 32.0, tiles],
        [0.0, tiles],
    ];
    let order = [0, 1, 2, 0, 2, 3];
    Mesh::from_triangles(&Triangles {
        positions: order.iter().map(|&i| positions[i]).collect(),
        normals: Some(vec![[0.0, 1.0, 0.0]; 6]),
        uvs: order.iter().map(|&i| uvs[i]).collect(),
    })
}

fn fine_bumps() -> RgbaImage {
    procedural::normal_map_from_height(128, 0.02, |u, v| {
        let (su, sv) = (
            (u * 8.0 * std::f32::consts::TAU).sin(),
            (v * 8.0 * std::f32::consts::TAU).sin(),
        );
        (su * sv) * 0.5
    })
}

fn box_downsample(image: &RgbaImage, factor: u32) -> RgbaImage {
    RgbaImage::from_fn(image.width() / factor, image.height() / factor, |x, y| {
        let mut sum = [0u32; 4];
        for dy in 0..factor {
            for dx in 0..factor {
                let p = image.get_pixel(x * factor + dx, y * factor + dy);
                for c in 0..4 {
                    sum[c] += u32::from(p[c]);
                }
            }
        }
        let n = factor * factor;
        Rgba(sum.map(|s| ((s + n / 2) / n) as u8))
    })
}

/// Renders the 60-frame drift; returns the frames.
fn motion(
    renderer: &mut Renderer,
    material: &MaterialDesc,
    method: Method,
    size: u32,
) -> Result<Vec<RgbaImage>> {
    let mesh = renderer.upload_mesh(&receding_plane())?;
    let material = renderer.upload_material(material)?;
    let frames = (0..MOTION_FRAMES)
        .map(|t| {
            renderer.render(&FrameDesc {
                method,
                draw: Some((mesh, material)),
                ..receding_frame(t, size)
            })
        })
        .collect::<Result<Vec<_>>>();
    renderer.destroy_mesh(mesh)?;
    renderer.destroy_material(material)?;
    frames
}

/// Mean absolute change from one frame to the next, per channel value.
fn flicker(frames: &[RgbaImage]) -> f64 {
    let changes: Vec<f64> = frames
        .windows(2)
        .map(|w| mean_abs_difference(&w[0], &w[1]))
        .collect();
    changes.iter().sum::<f64>() / changes.len().max(1) as f64
}

fn minification(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    let map = fine_bumps();
    let with_mips = |normal_mips| MaterialDesc {
        normal_mips,
        specular: [0.6; 3],
        shininess: 64.0,
        ..material(Some(map.clone()))
    };
    // The reference: 4×4 supersampled, full-resolution texels, then box-filtered.
    let reference: Vec<RgbaImage> = motion(
        renderer,
        &with_mips(NormalMips::Off),
        DEFAULT_METHOD,
        SIZE * SUPERSAMPLE,
    )?
    .iter()
    .map(|f| box_downsample(f, SUPERSAMPLE))
    .collect();
    let reference_flicker = flicker(&reference);
    let mut variants: Vec<(String, Method, NormalMips)> = vec![
        (
            format!("{DEFAULT_METHOD}+mips-off"),
            DEFAULT_METHOD,
            NormalMips::Off,
        ),
        (
            format!("{DEFAULT_METHOD}+mips-renormalized"),
            DEFAULT_METHOD,
            NormalMips::Renormalized,
        ),
    ];
    variants.extend(
        Method::ALL
            .iter()
            .map(|&m| (m.name().to_owned(), m, NormalMips::default())),
    );
    for (name, method, mips) in variants {
        let frames = motion(renderer, &with_mips(mips), method, SIZE)?;
        let excess = flicker(&frames) - reference_flicker;
        let error = frames
            .iter()
            .zip(&reference)
            .map(|(f, r)| mean_abs_difference(f, r))
            .sum::<f64>()
            / frames.len() as f64;
        // Bounds, set from a full run (docs/stability.md): flicker at most 0.25 levels a channel
        // above the supersampled reference's (mips off: +0.67), and a mean error against it of
        // at most 6 levels (what the bumps' average shading is worth; no map at all: 12-15).
        report.push(name.clone(), "flicker_excess", excess, Bound::AtMost(0.25));
        report.push(
            name.clone(),
            "mean_error_vs_supersampled",
            error,
            Bound::AtMost(6.0),
        );
        report
            .images
            .push((name, frames[MOTION_FRAMES / 2].clone()));
    }
    report.images.insert(
        0,
        ("supersampled".into(), reference[MOTION_FRAMES / 2].clone()),
    );
    Ok(())
}
