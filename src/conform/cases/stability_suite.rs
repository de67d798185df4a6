//! Each stability case's scene (src/stability) as a conformance case, drawn with the
//! default method: the same meshes, maps, cameras and lights as the suite.

use glam::{DMat4, Mat4, Vec3};
use image::{Rgba, RgbaImage};

use super::{Case, CaseScene, UNIT_UV};
use crate::{
    error::Result,
    scene::{procedural, MaterialDesc, Mesh, NormalMips, NormalY, Triangles},
    stability::{
        self, cases as stability_cases, minification,
        scenes::{self, bump, frame, front, join, material, mirror_x},
    },
    FrameDesc,
};

/// One scene of the stability suite, drawn with the default method.
fn stability_scene(mesh: Mesh, material: MaterialDesc, view: FrameDesc) -> CaseScene {
    let model = scenes::model_of(&view);
    CaseScene {
        environment: None,
        meshes: vec![mesh],
        materials: vec![material],
        draws: vec![(0, 0, model, None)],
        frame: FrameDesc {
            method: stability::DEFAULT_METHOD,
            draws: Vec::new(),
            ..view
        },
    }
}

fn unit_quad() -> Mesh {
    Mesh::from_triangles(&Triangles::quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV))
}

/// Each case of `relief stability` (src/stability), its scene as the suite draws it with the
/// default method: the same meshes, maps, cameras and lights.
pub(super) fn stability_scenes() -> Vec<Case> {
    vec![
        case!(
            "stability-mirrored-uv-quad",
            "stability 1: a quad pair, the right half a mirrored UV island",
            mirrored_uv_quad
        ),
        case!(
            "stability-mirrored-uv-sphere",
            "stability 1: a sphere of two mirrored UV islands",
            mirrored_uv_sphere
        ),
        case!(
            "stability-degenerate-uv",
            "stability 5: zero-area, collinear and sliver UVs",
            degenerate_uv
        ),
        case!(
            "stability-obj-repair",
            "stability 5: an OBJ with zero-length and missing normals",
            obj_repair
        ),
        case!(
            "stability-nonuniform-scale",
            "stability 6: a sphere under scale (1, 4, 1)",
            || Ok(scaled(Vec3::new(1.0, 4.0, 1.0)))
        ),
        case!(
            "stability-negative-scale",
            "stability 6: a sphere under scale (-1, 1, 1)",
            || Ok(scaled(Vec3::new(-1.0, 1.0, 1.0)))
        ),
        case!(
            "stability-translation-1e3",
            "stability 7: object and camera moved by 10^3",
            translation_1e3
        ),
        case!(
            "stability-precision-1e5",
            "stability 7: an oblique camera 10^5 from the origin",
            precision_1e5
        ),
        case!(
            "stability-colour-space",
            "stability 3: a flat map must light as no map",
            colour_space
        ),
        case!(
            "stability-green-channel",
            "stability 2: a bump lit from +V",
            green_channel
        ),
        case!(
            "stability-green-channel-directx",
            "stability 2: a DirectX map read as one",
            green_channel_directx
        ),
        case!(
            "stability-below-horizon",
            "stability 9: a light below the face's horizon",
            below_horizon
        ),
        case!(
            "stability-leaning-normals",
            "stability 9: vertex normals leaning 45 degrees",
            leaning_normals
        ),
        case!(
            "stability-silhouette",
            "stability 12: a brick-mapped sphere's outline",
            silhouette
        ),
        case!(
            "stability-back-faces",
            "stability 13: a quad seen from behind",
            back_faces
        ),
        case!(
            "stability-two-channel",
            "stability 11: a two-channel map with x^2 + y^2 > 1",
            two_channel
        ),
        case!(
            "stability-minification",
            "stability 10: fine bumps on a plane receding to the horizon",
            minification_plane
        ),
    ]
}

/// Stability 1: a quad pair, the right half a mirrored UV island.
fn mirrored_uv_quad() -> Result<CaseScene> {
    let left = Triangles::quad(-1.0, 0.0, -0.5, 0.5, UNIT_UV);
    let view = FrameDesc {
        height: stability::SIZE / 2,
        ..front(Vec3::new(0.0, 0.8, 0.6))
    };
    Ok(stability_scene(
        Mesh::from_triangles(&join(&left, &mirror_x(&left))),
        material(Some(bump(64, 0.3, 0.6, 0.1, 0.1))),
        view,
    ))
}

/// Stability 1: a sphere of two mirrored UV islands.
fn mirrored_uv_sphere() -> Result<CaseScene> {
    Ok(stability_scene(
        scenes::mirrored_uv_sphere(),
        material(Some(procedural::brick_normal_map(128))),
        frame(Vec3::new(0.0, 0.6, 3.2), Vec3::new(0.0, 0.9, 0.5)),
    ))
}

/// Stability 5: zero-area, collinear and sliver UVs.
fn degenerate_uv() -> Result<CaseScene> {
    let strip = stability_cases::degenerate_uv_strip();
    let view = FrameDesc {
        height: stability::SIZE / 2,
        ..front(Vec3::new(-0.3, 0.4, 0.9))
    };
    Ok(stability_scene(
        Mesh::from_triangles(&strip),
        material(Some(bump(64, 0.5, 0.5, 0.2, 0.1))),
        view,
    ))
}

/// Stability 5: an OBJ with zero-length and missing normals.
fn obj_repair() -> Result<CaseScene> {
    let obj = "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n\
           vn 0 0 0\nvn 0 0 1\nf 1/1/1 2/2/1 3/3/2\nf 1/1 5/3 4/4\n";
    let repaired =
        crate::scene::load_obj_bytes(std::path::Path::new("repair.obj"), obj.as_bytes())?;
    Ok(stability_scene(
        repaired.mesh,
        material(Some(bump(64, 0.5, 0.5, 0.2, 0.1))),
        front(Vec3::new(-0.3, 0.4, 0.9)),
    ))
}

/// Stability 7: object and camera moved by 10^3.
fn translation_1e3() -> Result<CaseScene> {
    let view = front(Vec3::new(-0.4, 0.5, 0.8));
    Ok(stability_scene(
        unit_quad(),
        material(Some(procedural::brick_normal_map(128))),
        stability_cases::moved(&view, Vec3::splat(1000.0)),
    ))
}

/// Stability 7: an oblique camera 10^5 from the origin.
fn precision_1e5() -> Result<CaseScene> {
    let view = frame(Vec3::new(0.875, 0.625, 2.625), Vec3::new(-0.4, 0.5, 0.8));
    let offset = Vec3::new(100_000.5, 99_999.25, 100_000.75);
    Ok(stability_scene(
        unit_quad(),
        material(Some(procedural::brick_normal_map(128))),
        stability_cases::moved(&view, offset),
    ))
}

/// Stability 3: a flat map must light as no map.
fn colour_space() -> Result<CaseScene> {
    let flat = RgbaImage::from_pixel(16, 16, Rgba([128, 128, 255, 255]));
    Ok(stability_scene(
        unit_quad(),
        material(Some(flat)),
        front(Vec3::new(-0.4, 0.5, 0.8)),
    ))
}

/// Stability 2: a bump lit from +V.
fn green_channel() -> Result<CaseScene> {
    Ok(stability_scene(
        unit_quad(),
        material(Some(bump(128, 0.5, 0.5, 0.12, 0.12))),
        front(Vec3::new(0.0, 1.0, 0.35)),
    ))
}

/// Stability 2: a DirectX map read as one.
fn green_channel_directx() -> Result<CaseScene> {
    let mut dx = bump(128, 0.5, 0.5, 0.12, 0.12);
    for p in dx.pixels_mut() {
        p[1] = 255 - p[1];
    }
    let material = MaterialDesc {
        normal_y: NormalY::Down,
        ..material(Some(dx))
    };
    Ok(stability_scene(
        unit_quad(),
        material,
        front(Vec3::new(0.0, 1.0, 0.35)),
    ))
}

/// Stability 9: a light below the face's horizon.
fn below_horizon() -> Result<CaseScene> {
    let steep = RgbaImage::from_pixel(16, 16, procedural::encode_normal(Vec3::new(0.8, 0.0, 0.6)));
    Ok(stability_scene(
        unit_quad(),
        material(Some(steep)),
        front(Vec3::new(1.0, 0.0, -0.15)),
    ))
}

/// Stability 9: vertex normals leaning 45 degrees.
fn leaning_normals() -> Result<CaseScene> {
    let angle = stability_cases::LEANING_LIGHT_DEGREES.to_radians();
    let light = Vec3::new(angle.sin(), 0.0, angle.cos());
    Ok(stability_scene(
        stability_cases::leaning_quad(),
        material(Some(procedural::brick_normal_map(128))),
        front(light),
    ))
}

/// Stability 12: a brick-mapped sphere's outline.
fn silhouette() -> Result<CaseScene> {
    Ok(stability_scene(
        scenes::sphere(),
        material(Some(procedural::brick_normal_map(128))),
        frame(Vec3::new(0.5, 0.4, 2.8), Vec3::new(-0.5, 0.6, 0.7)),
    ))
}

/// Stability 13: a quad seen from behind.
fn back_faces() -> Result<CaseScene> {
    let light = Vec3::new(0.3, 0.4, 0.85);
    let back = frame(
        Vec3::new(0.0, 0.0, -3.0),
        Vec3::new(-light.x, light.y, -light.z),
    );
    Ok(stability_scene(
        unit_quad(),
        material(Some(bump(64, 0.5, 0.5, 0.15, 0.1))),
        back,
    ))
}

/// Stability 11: a two-channel map with x^2 + y^2 > 1.
fn two_channel() -> Result<CaseScene> {
    let map = stability_cases::two_channel_map();
    let material = MaterialDesc {
        normal_channels: crate::scene::NormalChannels::Rg,
        ..material(Some(map))
    };
    Ok(stability_scene(
        unit_quad(),
        material,
        front(Vec3::new(-0.3, 0.4, 0.9)),
    ))
}

/// Stability 10: fine bumps on a plane receding to the horizon.
fn minification_plane() -> Result<CaseScene> {
    let material = MaterialDesc {
        normal_mips: NormalMips::Toksvig,
        specular: [0.6; 3],
        shininess: 64.0,
        ..material(Some(minification::fine_bumps()))
    };
    Ok(stability_scene(
        minification::receding_plane(),
        material,
        minification::receding_frame(0, stability::SIZE),
    ))
}

/// Stability case 6: the sphere turned 45° about z, drawn under a scale.
fn scaled(scale: Vec3) -> CaseScene {
    let mesh = stability_cases::pre_transformed(
        &scenes::sphere(),
        Mat4::from_rotation_z(std::f32::consts::FRAC_PI_4),
    );
    let extent = scale.abs().max_element();
    let view = scenes::frame(
        Vec3::new(1.2, 0.8, 2.6) * extent.max(1.0) * 1.1,
        Vec3::new(-0.5, 0.6, 0.7),
    );
    let view = scenes::placed(&view, DMat4::from_scale(scale.as_dvec3()));
    stability_scene(
        mesh,
        scenes::material(Some(procedural::brick_normal_map(128))),
        view,
    )
}
