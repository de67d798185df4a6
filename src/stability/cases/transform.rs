//! Non-uniform and negative scales against pre-transformed meshes, and the object and camera
//! moved far from the origin.

use glam::{Mat4, Vec3};

use crate::{
    error::Result,
    scene::{procedural, Mesh, Triangles},
    stability::{metrics::*, scenes::*, Bound, CaseReport, DEFAULT_METHOD, SIZE},
    FrameDesc, Renderer,
};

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

pub(in crate::stability) fn scaled_against_pre_scaled(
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
    let material = report.material(Some(procedural::brick_normal_map(128)));
    let extent = scale.abs().max_element();
    let view = frame(
        Vec3::new(1.2, 0.8, 2.6) * extent.max(1.0) * 1.1,
        Vec3::new(-0.5, 0.6, 0.7),
    );
    for method in report.methods() {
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

pub(in crate::stability) fn nonuniform_scale(
    renderer: &mut Renderer,
    report: &mut CaseReport,
) -> Result<()> {
    // Bound: MikkTSpace orthogonalises against the normal, which does not commute with a
    // non-uniform scale, so even the right transform differs slightly from regenerating.
    scaled_against_pre_scaled(renderer, report, Vec3::new(1.0, 4.0, 1.0), 1.0)
}

pub(in crate::stability) fn negative_scale(
    renderer: &mut Renderer,
    report: &mut CaseReport,
) -> Result<()> {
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
pub(in crate::stability) fn moved_with_camera(
    renderer: &mut Renderer,
    report: &mut CaseReport,
    view: &FrameDesc,
    offset: Vec3,
    against_default: bool,
) -> Result<()> {
    let mesh = Mesh::from_triangles(&Triangles::quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
    let material = report.material(Some(procedural::brick_normal_map(128)));
    let reference = draw(
        renderer,
        &mesh,
        &material,
        &FrameDesc {
            method: DEFAULT_METHOD,
            ..view.clone()
        },
    )?;
    for method in report.methods() {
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

pub(in crate::stability) fn translation(
    renderer: &mut Renderer,
    report: &mut CaseReport,
) -> Result<()> {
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
pub(in crate::stability) fn f32_composition_shift(
    mesh: &Mesh,
    view: &FrameDesc,
    offset: Vec3,
) -> f64 {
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

pub(in crate::stability) fn precision(
    renderer: &mut Renderer,
    report: &mut CaseReport,
) -> Result<()> {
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
