//! Lights below the geometric horizon, vertex normals leaning on a flat face, silhouettes and
//! back faces.

use glam::Vec3;
use image::RgbaImage;

use crate::{
    compare,
    error::Result,
    scene::{procedural, Light, MaterialDesc, Mesh, Triangles},
    stability::{metrics::*, scenes::*, Bound, CaseReport, SIZE},
    FrameDesc, MeasuredFrame, Method, Renderer,
};

/// The scene drawn lit by `view`'s lights and by the same lights turned off (ambient only).
fn lit_and_ambient(
    renderer: &mut Renderer,
    mesh: &Mesh,
    material: &MaterialDesc,
    view: &FrameDesc,
    method: Method,
) -> Result<(MeasuredFrame, MeasuredFrame)> {
    let lit = draw(renderer, mesh, material, &with_method(view, method))?;
    let off = view
        .lights
        .iter()
        .map(|l| Light {
            intensity: 0.0,
            ..*l
        })
        .collect();
    let dark = FrameDesc {
        method,
        lights: off,
        ..view.clone()
    };
    let ambient = draw(renderer, mesh, material, &dark)?;
    Ok((lit, ambient))
}

/// Built like emackey's Chest: a flat face whose vertex normals lean 45° outward (a bevelled
/// panel's averaged normals), a brick normal map, and a light 60° off the face normal. Wherever
/// the shading normal faces the light, the pixel must be lit: gating the light by the
/// interpolated vertex normal's N·L (the old horizon) cut the face's far side black, in the
/// hard shape of the line where that normal turns away, though the face itself faces the light.
/// (With the 30° of the issue that reported it, a 45° lean never turns away: 75° < 90°.)
/// The leaning-normals quad: vertex normals leaning 45° outwards at x = ±1.
pub(crate) fn leaning_quad() -> Mesh {
    let mut quad = Triangles::quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV);
    let lean = |x: f32| Vec3::new(x, 0.0, 1.0).normalize().to_array();
    // Corners 0 and 3 of the quad are at x = -1, 1 and 2 at x = +1 (`Triangles::quad`).
    quad.normals = Some(
        [0, 1, 2, 0, 2, 3]
            .iter()
            .map(|&c| lean(if c == 0 || c == 3 { -1.0 } else { 1.0 }))
            .collect(),
    );
    Mesh::from_triangles(&quad)
}

/// The leaning-normals case's light: 60° off the face normal, towards +X.
pub(crate) const LEANING_LIGHT_DEGREES: f32 = 60.0;

pub(in crate::stability) fn leaning_normals(
    renderer: &mut Renderer,
    report: &mut CaseReport,
) -> Result<()> {
    let mesh = leaning_quad();
    let angle = LEANING_LIGHT_DEGREES.to_radians();
    let light = Vec3::new(angle.sin(), 0.0, angle.cos());
    let view = front(light);
    let light_view = view.camera.view().transform_vector3(light).normalize();
    let bricks = report.material(Some(procedural::brick_normal_map(128)));
    for method in report.methods() {
        let (lit, ambient) = lit_and_ambient(renderer, &mesh, &bricks, &view, method)?;
        let (mut facing, mut unlit) = (0usize, 0usize);
        for (i, (n, p)) in lit.normals.iter().zip(&lit.positions).enumerate() {
            let shading = Vec3::new(n[0], n[1], n[2]);
            if p[3] < 0.5 || shading.dot(light_view) < 0.1 {
                continue;
            }
            facing += 1;
            let (x, y) = ((i as u32) % SIZE, (i as u32) / SIZE);
            let (a, b) = (lit.color.get_pixel(x, y), ambient.color.get_pixel(x, y));
            if (0..3).all(|c| a[c].abs_diff(b[c]) <= 1) {
                unlit += 1;
            }
        }
        report.push(
            method.name(),
            "unlit_fraction_facing_light",
            unlit as f64 / facing.max(1) as f64,
            Bound::AtMost(0.002),
        );
        report.images.push((method.name().into(), lit.color));
    }
    Ok(())
}

pub(in crate::stability) fn below_horizon(
    renderer: &mut Renderer,
    report: &mut CaseReport,
) -> Result<()> {
    let mesh = Mesh::from_triangles(&Triangles::quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
    // A steep map tilting every normal 53° towards +X, and a light from +X just below the
    // surface's plane: N·L > 0 for the mapped normal, N_geo·L < 0.
    let steep = RgbaImage::from_pixel(16, 16, procedural::encode_normal(Vec3::new(0.8, 0.0, 0.6)));
    let light = Vec3::new(1.0, 0.0, -0.15);
    let view = front(light);
    let steep = report.material(Some(steep));
    for method in report.methods() {
        let (lit, ambient) = lit_and_ambient(renderer, &mesh, &steep, &view, method)?;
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

pub(in crate::stability) fn silhouette(
    renderer: &mut Renderer,
    report: &mut CaseReport,
) -> Result<()> {
    let mesh = sphere();
    let bricks = report.material(Some(procedural::brick_normal_map(128)));
    let view = frame(Vec3::new(0.5, 0.4, 2.8), Vec3::new(-0.5, 0.6, 0.7));
    let plain = draw(
        renderer,
        &mesh,
        &report.material(None),
        &FrameDesc {
            method: Method::Fragment,
            ..view.clone()
        },
    )?;
    let covered = |m: &MeasuredFrame| m.positions.iter().map(|p| p[3] > 0.5).collect::<Vec<_>>();
    let reference = covered(&plain);
    for method in report.methods() {
        let measured = draw(renderer, &mesh, &bricks, &with_method(&view, method))?;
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

pub(in crate::stability) fn back_faces(
    renderer: &mut Renderer,
    report: &mut CaseReport,
) -> Result<()> {
    let mesh = Mesh::from_triangles(&Triangles::quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
    let material = report.material(Some(bump(64, 0.5, 0.5, 0.15, 0.1)));
    let light = Vec3::new(0.3, 0.4, 0.85);
    let front_view = front(light);
    // The mirror image of the front view: camera and light behind the quad.
    let back_view = frame(
        Vec3::new(0.0, 0.0, -3.0),
        Vec3::new(-light.x, light.y, -light.z),
    );
    for method in report.methods() {
        let lit_front = draw(
            renderer,
            &mesh,
            &material,
            &with_method(&front_view, method),
        )?;
        let lit_back = draw(renderer, &mesh, &material, &with_method(&back_view, method))?;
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
