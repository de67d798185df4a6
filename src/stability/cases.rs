//! The failure cases, one function each (case 10, minification, has its own file).

use std::path::Path;

use glam::{Mat4, Vec3};
use image::{Rgba, RgbaImage};

use super::{metrics::*, scenes::*, Bound, CaseReport, DEFAULT_METHOD, SIZE};
use crate::{
    compare,
    error::Result,
    scene::{
        procedural, srgb_decode, Light, MaterialDesc, Mesh, NormalChannels, NormalY, Triangles,
    },
    FrameDesc, MeasuredFrame, Method, Renderer,
};

pub(super) fn mirrored_quad(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    let left = Triangles::quad(-1.0, 0.0, -0.5, 0.5, UNIT_UV);
    let mesh = Mesh::from_triangles(&join(&left, &mirror_x(&left)));
    let material = material(Some(bump(64, 0.3, 0.6, 0.1, 0.1)));
    let view = FrameDesc {
        height: SIZE / 2,
        ..front(Vec3::new(0.0, 0.8, 0.6))
    };
    each_method(
        renderer,
        report,
        (&mesh, &material, &view),
        "asymmetry_max",
        Bound::AtMost(2.0),
        |m| asymmetry(&m.color).0,
    )
}

pub(super) fn mirrored_sphere(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    let mesh = mirrored_uv_sphere();
    let material = material(Some(procedural::brick_normal_map(128)));
    let view = frame(Vec3::new(0.0, 0.6, 3.2), Vec3::new(0.0, 0.9, 0.5));
    each_method(
        renderer,
        report,
        (&mesh, &material, &view),
        "asymmetry_mean",
        Bound::AtMost(0.5),
        |m| asymmetry(&m.color).1,
    )
}

/// A strip of four quads: normal UVs, zero-area UVs (one point), collinear UVs, a sliver.
pub(crate) fn degenerate_uv_strip() -> Triangles {
    let mut strip = Triangles::quad(-1.0, -0.5, -0.5, 0.5, UNIT_UV);
    let uv_sets: [[[f32; 2]; 4]; 3] = [
        [[0.5, 0.5]; 4],
        [[0.0, 0.0], [0.5, 0.5], [1.0, 1.0], [0.25, 0.25]],
        [[0.0, 0.0], [1.0, 0.0], [1.0, 1e-7], [0.0, 1e-7]],
    ];
    for (k, uvs) in uv_sets.iter().enumerate() {
        let x0 = -0.5 + 0.5 * k as f32;
        strip = join(&strip, &Triangles::quad(x0, x0 + 0.5, -0.5, 0.5, *uvs));
    }
    strip
}

pub(super) fn degenerate_uv(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    let strip = degenerate_uv_strip();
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
    each_method(
        renderer,
        report,
        (&mesh, &material, &view),
        "non_finite_pixels",
        Bound::AtMost(0.0),
        non_finite,
    )
}

pub(super) fn obj_repair(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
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
    let view = front(Vec3::new(-0.3, 0.4, 0.9));
    each_method(
        renderer,
        report,
        (&repaired.mesh, &material, &view),
        "non_finite_pixels",
        Bound::AtMost(0.0),
        non_finite,
    )
}

/// The mesh transformed as an exporter would write it: positions by `m`, normals by its
/// inverse transpose, winding reversed when `m` mirrors, tangents regenerated.
pub(crate) fn pre_transformed(mesh: &Mesh, m: Mat4) -> Mesh {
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

pub(super) fn scaled_against_pre_scaled(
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
                ..placed(&view, model.as_dmat4())
            },
        )?;
        let reference = draw(renderer, &pre, &material, &with_method(&view, method))?;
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

pub(super) fn nonuniform_scale(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    // Bound: MikkTSpace orthogonalises against the normal, which does not commute with a
    // non-uniform scale, so even the right transform differs slightly from regenerating.
    scaled_against_pre_scaled(renderer, report, Vec3::new(1.0, 4.0, 1.0), 1.0)
}

pub(super) fn negative_scale(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    scaled_against_pre_scaled(renderer, report, Vec3::new(-1.0, 1.0, 1.0), 0.2)
}

pub(crate) fn moved(view: &FrameDesc, offset: Vec3) -> FrameDesc {
    let mut camera = view.camera;
    camera.eye += offset;
    camera.target += offset;
    FrameDesc {
        camera,
        ..placed(
            view,
            glam::DMat4::from_translation(offset.as_dvec3()) * model_of(view),
        )
    }
}

/// Draws a brick-mapped quad with each method at the origin and moved by `offset` with its
/// camera, and pushes how much the picture changed; with `against_default`, also how far the
/// moved picture is from the default method's.
pub(super) fn moved_with_camera(
    renderer: &mut Renderer,
    report: &mut CaseReport,
    view: &FrameDesc,
    offset: Vec3,
    against_default: bool,
) -> Result<()> {
    let mesh = Mesh::from_triangles(&Triangles::quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
    let material = material(Some(procedural::brick_normal_map(128)));
    let reference = draw(
        renderer,
        &mesh,
        &material,
        &FrameDesc {
            method: DEFAULT_METHOD,
            ..view.clone()
        },
    )?;
    for method in Method::ALL {
        let at_origin = draw(renderer, &mesh, &material, &with_method(view, method))?;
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

pub(super) fn translation(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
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
pub(super) fn f32_composition_shift(mesh: &Mesh, view: &FrameDesc, offset: Vec3) -> f64 {
    let far = moved(view, offset);
    let projection = far.camera.projection(1.0).as_dmat4();
    let model = model_of(&far);
    let exact = projection * far.camera.view_f64() * model;
    let single = (far.camera.projection(1.0) * (far.camera.view() * model.as_mat4())).as_dmat4();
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

pub(super) fn precision(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    // An oblique camera, so that the view rotation has no exact entries.
    let view = frame(Vec3::new(0.875, 0.625, 2.625), Vec3::new(-0.4, 0.5, 0.8));
    // The offset and the camera above are exactly representable in f32 at 10^5 (spacing
    // 1/128): the inputs are exact, and any difference comes from how matrices are composed.
    let offset = Vec3::new(100_000.5, 99_999.25, 100_000.75);
    let mesh = Mesh::from_triangles(&Triangles::quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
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
pub(super) fn srgb_decoded(image: &RgbaImage) -> RgbaImage {
    let mut decoded = image.clone();
    for p in decoded.pixels_mut() {
        for c in 0..3 {
            p[c] = (srgb_decode(f32::from(p[c]) / 255.0) * 255.0).round() as u8;
        }
    }
    decoded
}

pub(super) fn colour_space(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    let mesh = Mesh::from_triangles(&Triangles::quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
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
                ..view.clone()
            },
        )?;
        let measured = draw(
            renderer,
            &mesh,
            &material(Some(map)),
            &with_method(&view, method),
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

pub(super) fn green_channel(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    let mesh = Mesh::from_triangles(&Triangles::quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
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
        let measured = draw(renderer, &mesh, &material, &with_method(&view, method))?;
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

pub(super) fn leaning_normals(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    let mesh = leaning_quad();
    let angle = LEANING_LIGHT_DEGREES.to_radians();
    let light = Vec3::new(angle.sin(), 0.0, angle.cos());
    let view = front(light);
    let light_view = view.camera.view().transform_vector3(light).normalize();
    let bricks = material(Some(procedural::brick_normal_map(128)));
    for method in Method::ALL {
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

pub(super) fn below_horizon(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    let mesh = Mesh::from_triangles(&Triangles::quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
    // A steep map tilting every normal 53° towards +X, and a light from +X just below the
    // surface's plane: N·L > 0 for the mapped normal, N_geo·L < 0.
    let steep = RgbaImage::from_pixel(16, 16, procedural::encode_normal(Vec3::new(0.8, 0.0, 0.6)));
    let light = Vec3::new(1.0, 0.0, -0.15);
    let view = front(light);
    let steep = material(Some(steep));
    for method in Method::ALL {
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

pub(super) fn silhouette(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    let mesh = sphere();
    let bricks = material(Some(procedural::brick_normal_map(128)));
    let view = frame(Vec3::new(0.5, 0.4, 2.8), Vec3::new(-0.5, 0.6, 0.7));
    let plain = draw(
        renderer,
        &mesh,
        &material(None),
        &FrameDesc {
            method: Method::Fragment,
            ..view.clone()
        },
    )?;
    let covered = |m: &MeasuredFrame| m.positions.iter().map(|p| p[3] > 0.5).collect::<Vec<_>>();
    let reference = covered(&plain);
    for method in Method::ALL {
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

pub(super) fn back_faces(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    let mesh = Mesh::from_triangles(&Triangles::quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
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

/// A two-channel map whose left half holds x = y = 1 (x² + y² = 2), as filtering or bad data
/// can give.
pub(crate) fn two_channel_map() -> RgbaImage {
    RgbaImage::from_fn(16, 16, |x, _| {
        if x < 8 {
            Rgba([255, 255, 0, 255])
        } else {
            Rgba([128, 128, 0, 255])
        }
    })
}

pub(super) fn two_channel(renderer: &mut Renderer, report: &mut CaseReport) -> Result<()> {
    let mesh = Mesh::from_triangles(&Triangles::quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
    let map = two_channel_map();
    let material = MaterialDesc {
        normal_channels: NormalChannels::Rg,
        ..material(Some(map))
    };
    let view = front(Vec3::new(-0.3, 0.4, 0.9));
    each_method(
        renderer,
        report,
        (&mesh, &material, &view),
        "non_finite_pixels",
        Bound::AtMost(0.0),
        non_finite,
    )
}
