//! The conformance cases: small scenes, each a point where a driver (or a renderer) can go
//! wrong, and each stability case's scene with the default method.

use glam::{DMat4, Vec3};
use image::{Rgba, RgbaImage};

use super::{Case, CaseScene};
use crate::{
    error::Result,
    scene::{analytic::Surface, procedural, Light, MaterialDesc, Mesh, TextureSource, Triangles},
    stability::scenes,
    FrameDesc, Method,
};

macro_rules! case {
    ($name:expr, $what:expr, $build:expr) => {
        Case {
            name: $name,
            what: $what,
            build: $build,
        }
    };
}

mod environment;
mod materials;
mod stability_suite;

use environment::environment_cases;
use materials::material_cases;
use stability_suite::stability_scenes;

/// The stability suite's front view (a camera at (0, 0, 3) looking at the XY plane) at
/// another size.
fn front_frame(width: u32, height: u32, light: Vec3) -> FrameDesc {
    FrameDesc {
        width,
        height,
        ..scenes::front(light)
    }
}

fn default_cube(width: u32, height: u32, method: Method, samples: u32) -> Result<CaseScene> {
    let scene = crate::default_scene()?;
    let mut frame = FrameDesc::framing(&scene.mesh, width, height);
    frame.method = method;
    frame.samples = samples;
    let draws = scene
        .parts
        .iter()
        .map(|part| {
            (
                0,
                part.material,
                DMat4::IDENTITY,
                Some(part.indices.clone()),
            )
        })
        .collect();
    Ok(CaseScene {
        environment: None,
        meshes: vec![scene.mesh],
        materials: scene.materials,
        draws,
        frame,
    })
}

fn pixels(name: &str, image: RgbaImage) -> TextureSource {
    TextureSource::Pixels {
        name: name.into(),
        image,
    }
}

fn grey(normal_map: Option<RgbaImage>) -> MaterialDesc {
    MaterialDesc {
        normal_map: normal_map.map(|m| pixels("normal map", m)),
        base_color: [0.7, 0.7, 0.7],
        specular: [0.3, 0.3, 0.3],
        shininess: 32.0,
        ..MaterialDesc::default()
    }
}

/// A Gaussian bump's normal map.
fn bump(size: u32) -> RgbaImage {
    procedural::normal_map_from_height(size, 6.0, |u, v| {
        let d2 = (u - 0.5).powi(2) + (v - 0.5).powi(2);
        (-d2 / (2.0 * 0.18f32 * 0.18)).exp()
    })
}

const UNIT_UV: [[f32; 2]; 4] = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];

fn one(mesh: Mesh, material: MaterialDesc, frame: FrameDesc) -> CaseScene {
    CaseScene {
        environment: None,
        meshes: vec![mesh],
        materials: vec![material],
        draws: vec![(0, 0, DMat4::IDENTITY, None)],
        frame,
    }
}

fn quad_scene(light: Vec3, map: Option<RgbaImage>) -> CaseScene {
    let mesh = Mesh::from_triangles(&Triangles::quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
    one(mesh, grey(map), front_frame(96, 96, light))
}

/// A quad pair whose right half mirrors U (failure-modes.md row 1).
fn mirrored_quads() -> Result<CaseScene> {
    let left = Triangles::quad(-1.0, 0.0, -0.5, 0.5, UNIT_UV);
    let right = Triangles::quad(
        0.0,
        1.0,
        -0.5,
        0.5,
        [[1.0, 0.0], [0.0, 0.0], [0.0, 1.0], [1.0, 1.0]],
    );
    let mut both = left;
    both.positions.extend(right.positions);
    if let (Some(a), Some(b)) = (&mut both.normals, right.normals) {
        a.extend(b);
    }
    both.uvs.extend(right.uvs);
    Ok(one(
        Mesh::from_triangles(&both),
        grey(Some(bump(64))),
        front_frame(96, 64, Vec3::new(0.0, 0.7, 0.7)),
    ))
}

/// A grid of quads whose UVs are rotated 0/90/180/270° and mirrored, with a map whose bump
/// sits off-centre: each quad must show it where its UVs put it.
fn orientation_card(samples: u32) -> Result<CaseScene> {
    let map = procedural::normal_map_from_height(64, 5.0, |u, v| {
        let d2 = (u - 0.7).powi(2) + (v - 0.3).powi(2);
        (-d2 / (2.0 * 0.12f32 * 0.12)).exp()
    });
    let rotations: [[[f32; 2]; 4]; 8] = [
        UNIT_UV,
        [[1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.0, 0.0]],
        [[1.0, 1.0], [0.0, 1.0], [0.0, 0.0], [1.0, 0.0]],
        [[0.0, 1.0], [0.0, 0.0], [1.0, 0.0], [1.0, 1.0]],
        [[1.0, 0.0], [0.0, 0.0], [0.0, 1.0], [1.0, 1.0]],
        [[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0]],
        [[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]],
        [[1.0, 1.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]],
    ];
    let mut meshes = Vec::new();
    let mut draws = Vec::new();
    for (k, uvs) in rotations.iter().enumerate() {
        let (col, row) = ((k % 4) as f32, (k / 4) as f32);
        let x0 = -1.0 + col * 0.5;
        let y0 = 0.02 - row * 0.52;
        meshes.push(Mesh::from_triangles(&Triangles::quad(
            x0 + 0.02,
            x0 + 0.48,
            y0,
            y0 + 0.46,
            *uvs,
        )));
        draws.push((k, 0, DMat4::IDENTITY, None));
    }
    let mut frame = front_frame(128, 72, Vec3::new(0.4, 0.5, 0.75));
    frame.samples = samples;
    Ok(CaseScene {
        environment: None,
        meshes,
        materials: vec![grey(Some(map))],
        draws,
        frame,
    })
}

fn sliver() -> Result<CaseScene> {
    let positions = vec![[-1.0, -0.02, 0.0], [1.0, 0.0, 0.0], [-1.0, 0.005, 0.0]];
    let t = Triangles {
        positions,
        normals: Some(vec![[0.0, 0.0, 1.0]; 3]),
        uvs: vec![[0.0, 0.0], [1.0, 0.5], [0.0, 1.0]],
    };
    Ok(one(
        Mesh::from_triangles(&t),
        grey(None),
        front_frame(97, 61, Vec3::Z),
    ))
}

/// Two planes 10⁻⁵ apart, red behind green drawn second: about 6·10⁻⁷ apart in depth, under
/// the depth precision the reference grants (2·10⁻⁶), so which wins is the device's call, and
/// only the winner's colour may differ (it must be one of the two).
fn depth_fight() -> Result<CaseScene> {
    let plane = |z: f32| {
        let mut t = Triangles::quad(-0.8, 0.8, -0.8, 0.8, UNIT_UV);
        for p in &mut t.positions {
            p[2] = z;
        }
        Mesh::from_triangles(&t)
    };
    let coloured = |rgb: [f32; 3]| MaterialDesc {
        base_color: rgb,
        ..grey(None)
    };
    Ok(CaseScene {
        environment: None,
        meshes: vec![plane(0.0), plane(1e-5)],
        materials: vec![coloured([0.8, 0.1, 0.1]), coloured([0.1, 0.8, 0.1])],
        draws: vec![(0, 0, DMat4::IDENTITY, None), (1, 1, DMat4::IDENTITY, None)],
        frame: front_frame(64, 64, Vec3::Z),
    })
}

/// A quad whose diagonal runs exactly through pixel centres: every sample on it is a tie the
/// fill rule must give to exactly one of the two triangles (two draws, two colours).
pub fn shared_diagonal(second_first: bool) -> Result<CaseScene> {
    // The camera sees exactly [-1, 1]² on a 64×64 frame: the quad's corners are pixel corners.
    let half_fov = (1.0f32 / 3.0).atan();
    let mut frame = front_frame(64, 64, Vec3::Z);
    frame.camera.fov_y_degrees = 2.0 * half_fov.to_degrees();
    let lower = Triangles {
        positions: vec![[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0]],
        normals: Some(vec![[0.0, 0.0, 1.0]; 3]),
        uvs: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]],
    };
    let upper = Triangles {
        positions: vec![[-1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]],
        normals: Some(vec![[0.0, 0.0, 1.0]; 3]),
        uvs: vec![[0.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
    };
    let coloured = |rgb: [f32; 3]| MaterialDesc {
        base_color: rgb,
        ..grey(None)
    };
    let mut draws = vec![(0, 0, DMat4::IDENTITY, None), (1, 1, DMat4::IDENTITY, None)];
    if second_first {
        draws.reverse();
    }
    Ok(CaseScene {
        environment: None,
        meshes: vec![Mesh::from_triangles(&lower), Mesh::from_triangles(&upper)],
        materials: vec![coloured([0.8, 0.2, 0.1]), coloured([0.1, 0.3, 0.8])],
        draws,
        frame,
    })
}

fn surface_scene(method: Method, cells: u32) -> Result<CaseScene> {
    let mesh = Surface::Bumps.grid(cells, true);
    let map = Surface::Bumps.bake_normal_map(&mesh, cells, 128);
    let mut frame = front_frame(96, 96, Vec3::new(-0.4, 0.5, 0.75));
    frame.camera.eye = Vec3::new(0.0, -2.2, 2.2);
    frame.camera.up = Vec3::Z;
    frame.method = method;
    Ok(one(mesh, grey(Some(map)), frame))
}

/// Every case, in report order.
pub fn cases() -> Vec<Case> {
    default_scene_cases()
        .into_iter()
        .chain(synthetic_cases())
        .chain(material_cases())
        .chain(environment_cases())
        .chain(stability_scenes())
        .collect()
}

/// The default scene: each method, multisampling and odd frame sizes.
fn default_scene_cases() -> Vec<Case> {
    vec![
        case!("default", "the default scene, 512x512", || default_cube(
            512,
            512,
            Method::Tangent,
            1
        )),
        case!("default-4x", "the default scene, 4 samples", || {
            default_cube(256, 256, Method::Tangent, 4)
        }),
        case!("method-vertex", "default scene, Gouraud", || default_cube(
            192,
            192,
            Method::Vertex,
            1
        )),
        case!(
            "method-fragment",
            "default scene, vertex normal per pixel",
            || default_cube(192, 192, Method::Fragment, 1)
        ),
        case!("method-tangent", "default scene, vertex tangents", || {
            default_cube(192, 192, Method::Tangent, 1)
        }),
        case!(
            "method-derivative",
            "default scene, screen-space frame",
            || default_cube(192, 192, Method::Derivative, 1)
        ),
        case!("method-geometry", "default scene, geometry normals", || {
            default_cube(192, 192, Method::Geometry, 1)
        }),
        case!(
            "method-lesson",
            "default scene, the lesson's listing",
            || default_cube(192, 192, Method::Lesson, 1)
        ),
        case!(
            "method-lesson-mv",
            "default scene, the lesson with the model-view",
            || default_cube(192, 192, Method::LessonModelView, 1)
        ),
        case!("size-1x1", "a 1x1 frame", || default_cube(
            1,
            1,
            Method::Tangent,
            1
        )),
        case!("size-257x131", "an odd frame size", || default_cube(
            257,
            131,
            Method::Tangent,
            1
        )),
        case!("size-1x509", "a one-pixel-wide frame", || default_cube(
            1,
            509,
            Method::Tangent,
            1
        )),
    ]
}

/// Small scenes, each a point where a driver can go wrong: mirrored and rotated UVs, slivers,
/// depth fights, ties, point lights and a dense surface.
fn synthetic_cases() -> Vec<Case> {
    vec![
        case!(
            "mirrored-uv",
            "a quad pair with a mirrored UV island",
            mirrored_quads
        ),
        case!(
            "flat-map",
            "a flat (128,128,255) map: the map-off picture",
            || Ok(quad_scene(
                Vec3::new(0.3, 0.4, 0.8),
                Some(RgbaImage::from_pixel(8, 8, Rgba([128, 128, 255, 255])))
            ))
        ),
        case!(
            "orientation-card",
            "UVs rotated 0/90/180/270 and mirrored",
            || orientation_card(1)
        ),
        case!(
            "orientation-card-4x",
            "the orientation card, 4 samples",
            || orientation_card(4)
        ),
        case!("sliver", "a near-degenerate sliver triangle", sliver),
        case!(
            "depth-fight",
            "two planes 1e-7 apart: either colour",
            depth_fight
        ),
        case!("shared-diagonal", "ties along a shared diagonal", || {
            shared_diagonal(false)
        }),
        case!(
            "point-lights",
            "two point lights, one with a range",
            point_lights
        ),
        case!(
            "spot-light",
            "a spot light's cone across the bump quad",
            spot_light
        ),
        case!(
            "surface-tangent",
            "the study's bumps surface, 24x24 cells with its baked map",
            || surface_scene(Method::Tangent, 24)
        ),
        case!(
            "surface-geometry",
            "the bumps surface, 96x96 cells, geometry normals",
            || surface_scene(Method::Geometry, 96)
        ),
    ]
}

/// A spot light (KHR_lights_punctual's cone) on the bump quad, its cone's edge across it.
fn spot_light() -> Result<CaseScene> {
    let mut scene = quad_scene(Vec3::Z, Some(bump(64)));
    let position = Vec3::new(0.4, 0.3, 1.2);
    scene.frame.lights = vec![Light {
        kind: crate::scene::LightKind::Spot {
            position,
            direction: Vec3::new(-0.1, -0.05, 0.0) - position,
            range: 5.0,
            inner_cone: 0.25,
            outer_cone: 0.5,
        },
        color: Vec3::new(1.0, 0.9, 0.7),
        intensity: 2.0,
    }];
    Ok(scene)
}

fn point_lights() -> Result<CaseScene> {
    let mut scene = quad_scene(Vec3::Z, Some(bump(64)));
    scene.frame.lights = vec![
        Light::point(Vec3::new(-0.8, 0.6, 0.7), Vec3::new(1.0, 0.8, 0.6), 4.0),
        Light::point(Vec3::new(0.9, -0.5, 0.5), Vec3::new(0.5, 0.6, 1.0), 0.0),
    ];
    Ok(scene)
}
