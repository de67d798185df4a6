//! The small scenes the cases draw, and drawing them with every method.

use crate::Measure as _;
use glam::{DMat4, Vec3};
use image::RgbaImage;

use super::{Bound, CaseReport, DEFAULT_METHOD, SIZE};
use crate::{
    error::Result,
    scene::{procedural, Camera, Light, MaterialDesc, Mesh, TextureSource, Triangles},
    Draw, FrameDesc, MaterialHandle, MeasuredFrame, MeshHandle, Method, Renderer,
};

pub(crate) fn frame(camera_eye: Vec3, light: Vec3) -> FrameDesc {
    FrameDesc {
        tone: Default::default(),
        environment: None,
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
        lights: vec![Light::directional(light, Vec3::ONE)],
        ambient: Vec3::splat(0.05),
        method: DEFAULT_METHOD,
        samples: 1,
        draws: Vec::new(),
    }
}

/// `view` drawn with `method`.
pub(super) fn with_method(view: &FrameDesc, method: Method) -> FrameDesc {
    FrameDesc {
        method,
        ..view.clone()
    }
}

/// `view` with its scene placed by `model`. The frame's one draw carries only the model: the
/// mesh and material are filled in by [`draw`].
pub(crate) fn placed(view: &FrameDesc, model: DMat4) -> FrameDesc {
    FrameDesc {
        draws: vec![Draw {
            model,
            ..Draw::new(MeshHandle::PLACEHOLDER, MaterialHandle::PLACEHOLDER)
        }],
        ..view.clone()
    }
}

/// The model matrix a view places its scene with ([`placed`]); the identity by default.
pub(crate) fn model_of(view: &FrameDesc) -> DMat4 {
    view.draws.first().map_or(DMat4::IDENTITY, |d| d.model)
}

pub(crate) fn front(light: Vec3) -> FrameDesc {
    frame(Vec3::new(0.0, 0.0, 3.0), light)
}

pub(super) const UNIT_UV: [[f32; 2]; 4] = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];

/// Mirrors triangles in x, reversing the winding so that they still face the same way.
pub(crate) fn mirror_x(triangles: &Triangles) -> Triangles {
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

pub(crate) fn join(a: &Triangles, b: &Triangles) -> Triangles {
    let mut joined = a.clone();
    joined.positions.extend(&b.positions);
    joined.uvs.extend(&b.uvs);
    if let (Some(n), Some(m)) = (&mut joined.normals, &b.normals) {
        n.extend(m);
    }
    joined
}

/// A low-poly unit UV sphere half (x ≥ 0); `segments` around, `rings` pole to pole, u from
/// 0 at -Z through 1 at the far side, v up.
pub(super) fn sphere_half(segments: u32, rings: u32) -> Triangles {
    let point = |i: u32, j: u32| {
        let phi = std::f32::consts::PI * i as f32 / segments as f32; // 0..π over the +x half
        let theta = std::f32::consts::PI * j as f32 / rings as f32; // 0 at the south pole
        let (sin_t, cos_t) = theta.sin_cos();
        let n = Vec3::new(phi.sin() * sin_t, -cos_t, -phi.cos() * sin_t);
        (n, n, [i as f32 / segments as f32, j as f32 / rings as f32])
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
pub(crate) fn mirrored_uv_sphere() -> Mesh {
    let half = sphere_half(8, 8);
    Mesh::from_triangles(&join(&half, &mirror_x(&half)))
}

/// A sphere with one UV island wrapping around (u from 0 to 1 all the way round).
pub(crate) fn sphere() -> Mesh {
    let mut half = sphere_half(8, 8);
    let mut other = sphere_half(8, 8);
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

pub(crate) fn bump(size: u32, cx: f32, cy: f32, sigma: f32, depth: f32) -> RgbaImage {
    procedural::normal_map_from_height(size, depth, |u, v| {
        let d2 = (u - cx).powi(2) + (v - cy).powi(2);
        (-d2 / (2.0 * sigma * sigma)).exp()
    })
}

pub(super) fn pixels(name: &str, image: RgbaImage) -> TextureSource {
    TextureSource::Pixels {
        name: name.into(),
        image,
    }
}

pub(crate) fn material(normal_map: Option<RgbaImage>) -> MaterialDesc {
    MaterialDesc {
        albedo: None,
        normal_map: normal_map.map(|m| pixels("normal map", m)),
        base_color: [0.7, 0.7, 0.7],
        specular: [0.3, 0.3, 0.3],
        shininess: 32.0,
        ..MaterialDesc::default()
    }
}

/// `frame` as a frame of its material's BRDF is drawn ([`crate::brdf::Brdf::frame`]).
pub(crate) fn in_units_of(frame: &FrameDesc, pbr: bool) -> FrameDesc {
    let brdf = if pbr {
        super::Brdf::Ggx
    } else {
        super::Brdf::BlinnPhong
    };
    brdf.frame(frame)
}

pub(super) fn draw(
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
    let frame = FrameDesc {
        draws: vec![Draw {
            model: model_of(frame),
            ..Draw::new(mesh_handle, material_handle)
        }],
        ..frame.clone()
    };
    let measured = renderer.render_measured(&in_units_of(&frame, material.pbr.is_some()));
    renderer.destroy_mesh(mesh_handle)?;
    renderer.destroy_material(material_handle)?;
    measured
}

/// The common shape of a case: draw one scene with every method, measure each picture.
pub(super) fn each_method(
    renderer: &mut Renderer,
    report: &mut CaseReport,
    scene: (&Mesh, &MaterialDesc, &FrameDesc),
    metric: &'static str,
    bound: Bound,
    measure: impl Fn(&MeasuredFrame) -> f64,
) -> Result<()> {
    let (mesh, material, view) = scene;
    for method in report.methods() {
        let measured = draw(renderer, mesh, material, &with_method(view, method))?;
        report.push(method.name(), metric, measure(&measured), bound);
        report.images.push((method.name().into(), measured.color));
    }
    Ok(())
}
