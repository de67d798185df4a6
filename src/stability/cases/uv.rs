//! Mirrored UV islands, degenerate UV triangles, and the zero, missing and NaN normals an OBJ
//! has repaired.

use std::path::Path;

use glam::Vec3;

use crate::{
    error::Result,
    scene::{procedural, Mesh, Triangles},
    stability::{metrics::*, scenes::*, Bound, CaseReport, SIZE},
    FrameDesc, Renderer,
};

pub(in crate::stability) fn mirrored_quad(
    renderer: &mut Renderer,
    report: &mut CaseReport,
) -> Result<()> {
    let left = Triangles::quad(-1.0, 0.0, -0.5, 0.5, UNIT_UV);
    let mesh = Mesh::from_triangles(&join(&left, &mirror_x(&left)));
    let material = report.material(Some(bump(64, 0.3, 0.6, 0.1, 0.1)));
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

pub(in crate::stability) fn mirrored_sphere(
    renderer: &mut Renderer,
    report: &mut CaseReport,
) -> Result<()> {
    let mesh = mirrored_uv_sphere();
    let material = report.material(Some(procedural::brick_normal_map(128)));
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

pub(in crate::stability) fn degenerate_uv(
    renderer: &mut Renderer,
    report: &mut CaseReport,
) -> Result<()> {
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
    let material = report.material(Some(bump(64, 0.5, 0.5, 0.2, 0.1)));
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

pub(in crate::stability) fn obj_repair(
    renderer: &mut Renderer,
    report: &mut CaseReport,
) -> Result<()> {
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
    let material = report.material(Some(bump(64, 0.5, 0.5, 0.2, 0.1)));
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
