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

mod stability_suite;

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
            "pbr-spheres",
            "glTF's metallic-roughness BRDF: dielectric and metal spheres, three roughnesses",
            pbr_spheres
        ),
        case!(
            "pbr-maps",
            "glTF's metallic-roughness, occlusion (second UV set) and emissive maps on spheres",
            pbr_maps
        ),
        case!(
            "texture-transform",
            "KHR_texture_transform: albedo, normal map and PBR maps each scaled, turned and moved",
            texture_transform
        ),
        case!(
            "alpha-mask",
            "glTF's MASK: a quad of holes (sharp discs, a soft ramp) over a bump-mapped one",
            alpha_mask
        ),
        case!(
            "alpha-blend",
            "glTF's BLEND: two glass quads given nearest first, over a bump quad and the clear",
            alpha_blend
        ),
        case!(
            "unlit",
            "KHR_materials_unlit: the textured, normal-mapped quad under a light shows its albedo",
            unlit
        ),
        case!(
            "tone-neutral",
            "the PBR spheres brightened a stop and a half, through Khronos PBR Neutral",
            || toned_spheres(crate::ToneCurve::KhrPbrNeutral, 1.5)
        ),
        case!(
            "tone-aces",
            "the PBR spheres through ACES Hill with the sample viewer's boost, a stop darker",
            || toned_spheres(crate::ToneCurve::AcesHill, -1.0)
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

/// glTF's metallic-roughness BRDF: spheres, dielectric above and metal below, rough to the
/// right (perceptual roughness 0.15, 0.5, 1), the last also emissive, lit from the front and
/// from behind (rims at grazing angles, where Schlick's Fresnel rises), and ambient light.
fn pbr_spheres() -> Result<CaseScene> {
    let mut materials = Vec::new();
    let mut draws = Vec::new();
    for (row, metallic) in [0.0f32, 1.0].into_iter().enumerate() {
        for (col, roughness) in [0.15f32, 0.5, 1.0].into_iter().enumerate() {
            materials.push(MaterialDesc {
                base_color: [0.9, 0.55, 0.25],
                pbr: Some(crate::scene::PbrFactors {
                    metallic,
                    roughness,
                    emissive: if col == 2 && row == 0 {
                        [0.05, 0.1, 0.2]
                    } else {
                        [0.0; 3]
                    },
                }),
                ..MaterialDesc::default()
            });
            let at = glam::DVec3::new(-0.62 + 0.62 * col as f64, 0.32 - 0.64 * row as f64, 0.0);
            let model = DMat4::from_translation(at) * DMat4::from_scale(glam::DVec3::splat(0.28));
            draws.push((0, materials.len() - 1, model, None));
        }
    }
    let mut frame = front_frame(144, 96, Vec3::Z);
    let pi = std::f32::consts::PI;
    frame.lights = vec![
        Light {
            intensity: pi,
            ..Light::directional(Vec3::new(0.3, 0.4, 0.8), Vec3::ONE)
        },
        Light {
            intensity: 2.0,
            ..Light::directional(Vec3::new(-0.5, 0.3, -0.8), Vec3::new(1.0, 0.9, 0.8))
        },
    ];
    frame.ambient = Vec3::splat(0.1);
    Ok(CaseScene {
        meshes: vec![scenes::sphere()],
        materials,
        draws,
        frame,
    })
}

/// Spheres with glTF's three other maps: metallic-roughness (metal in the upper half of v,
/// roughness rising along u), an occlusion map of stripes read through the second UV set
/// (u and v swapped, so its stripes run the other way) at strength 0.8, and an emissive
/// band (sRGB), under a strong ambient light so that the occlusion shows.
fn pbr_maps() -> Result<CaseScene> {
    use crate::scene::{MapRef, PbrMaps, UvSet};
    let size = 64;
    let unit = |c: u32| c as f32 / (size - 1) as f32;
    let mr = RgbaImage::from_fn(size, size, |x, y| {
        let roughness = (40.0 + 200.0 * unit(x)) as u8;
        Rgba([0, roughness, if unit(y) < 0.5 { 255 } else { 0 }, 255])
    });
    let occlusion = RgbaImage::from_fn(size, size, |x, _| {
        let r = if (x / 8) % 2 == 0 { 255 } else { 60 };
        Rgba([r, r, r, 255])
    });
    let emissive = RgbaImage::from_fn(size, size, |x, _| {
        let band = (0.4..0.6).contains(&unit(x));
        Rgba(if band {
            [200, 80, 20, 255]
        } else {
            [0, 0, 0, 255]
        })
    });
    let map = |name: &str, image: RgbaImage, uv| MapRef {
        uv,
        ..MapRef::new(pixels(name, image))
    };
    let mut sphere = scenes::sphere();
    for v in &mut sphere.vertices {
        v.uv1 = [v.uv[1], v.uv[0]];
    }
    let material = MaterialDesc {
        base_color: [0.9, 0.6, 0.35],
        pbr: Some(crate::scene::PbrFactors {
            metallic: 1.0,
            roughness: 1.0,
            emissive: [0.6, 0.6, 0.6],
        }),
        pbr_maps: PbrMaps {
            metallic_roughness: Some(map("metallic-roughness", mr, UvSet::First)),
            occlusion: Some(map("occlusion", occlusion, UvSet::Second)),
            occlusion_strength: 0.8,
            emissive: Some(map("emissive", emissive, UvSet::First)),
            ..PbrMaps::default()
        },
        ..MaterialDesc::default()
    };
    let draws = (0..3)
        .map(|k| {
            let at = glam::DVec3::new(-1.0 + k as f64, 0.0, 0.0);
            let turn = DMat4::from_rotation_y(0.9 * k as f64);
            let model =
                DMat4::from_translation(at) * turn * DMat4::from_scale(glam::DVec3::splat(0.45));
            (0, 0, model, None)
        })
        .collect();
    let mut frame = front_frame(192, 96, Vec3::Z);
    frame.lights = vec![Light {
        intensity: std::f32::consts::PI,
        ..Light::directional(Vec3::new(0.4, 0.5, 0.8), Vec3::ONE)
    }];
    frame.ambient = Vec3::splat(0.6);
    Ok(CaseScene {
        meshes: vec![sphere],
        materials: vec![material],
        draws,
        frame,
    })
}

/// Every texture of a PBR quad through its own KHR_texture_transform: the albedo tiled
/// and turned, the bump map moved and stretched, the metallic-roughness, occlusion and
/// emissive stripes turned the other way.
fn texture_transform() -> Result<CaseScene> {
    use crate::scene::{MapRef, PbrMaps, UvTransform};
    let mut scene = quad_scene(Vec3::new(0.3, 0.4, 0.8), Some(bump(64)));
    let stripes = |a: [u8; 4], b: [u8; 4]| {
        RgbaImage::from_fn(32, 32, move |x, _| {
            Rgba(if (x / 4) % 2 == 0 { a } else { b })
        })
    };
    let turned = |rotation: f32, scale: [f32; 2], offset: [f32; 2]| UvTransform {
        offset,
        rotation,
        scale,
    };
    let map = |name: &str, image: RgbaImage, transform| MapRef {
        transform,
        ..MapRef::new(pixels(name, image))
    };
    for material in &mut scene.materials {
        material.albedo = Some(pixels(
            "albedo",
            stripes([230, 180, 90, 255], [90, 140, 220, 255]),
        ));
        material.albedo_transform = turned(0.5, [2.0, 1.5], [0.1, 0.25]);
        material.normal_transform = turned(-0.3, [1.5, 0.75], [0.3, -0.2]);
        material.pbr = Some(crate::scene::PbrFactors {
            metallic: 1.0,
            roughness: 1.0,
            emissive: [0.3, 0.3, 0.3],
        });
        material.pbr_maps = PbrMaps {
            metallic_roughness: Some(map(
                "metallic-roughness",
                stripes([0, 90, 255, 255], [0, 230, 0, 255]),
                turned(1.2, [1.0, 1.0], [0.0, 0.0]),
            )),
            occlusion: Some(map(
                "occlusion",
                stripes([255; 4], [70, 70, 70, 255]),
                turned(-0.8, [3.0, 3.0], [0.5, 0.0]),
            )),
            occlusion_strength: 1.0,
            emissive: Some(map(
                "emissive",
                stripes([0, 0, 0, 255], [160, 60, 30, 255]),
                turned(0.0, [0.5, 2.0], [0.0, 0.4]),
            )),
            ..PbrMaps::default()
        };
    }
    scene.frame.lights[0].intensity = std::f32::consts::PI;
    scene.frame.ambient = Vec3::splat(0.4);
    Ok(scene)
}

/// glTF's MASK: a quad whose albedo's alpha holds sharp discs in its upper half and a ramp
/// across its lower half, at an alpha factor of 0.8 and a cutoff of 0.4 (so texel alpha 0.5
/// is the edge), drawn first but in front of a bump-mapped quad that shows through its
/// holes. The masked draw is submitted after the other, as the renderer does.
fn alpha_mask() -> Result<CaseScene> {
    let size = 64;
    let albedo = RgbaImage::from_fn(size, size, |x, y| {
        let alpha = if y < size / 2 {
            let (cx, cy) = ((x % 16) as f32 - 7.5, (y % 16) as f32 - 7.5);
            if cx * cx + cy * cy < 36.0 {
                255
            } else {
                0
            }
        } else {
            (x * 4).min(255) as u8
        };
        Rgba([220, 150, 60, alpha])
    });
    let masked = MaterialDesc {
        albedo: Some(pixels("albedo with alpha", albedo)),
        base_alpha: 0.8,
        alpha: crate::scene::AlphaMode::Mask { cutoff: 0.4 },
        ..grey(None)
    };
    let quad = Mesh::from_triangles(&Triangles::quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
    let behind = DMat4::from_translation(glam::DVec3::new(0.0, 0.0, -0.4));
    Ok(CaseScene {
        meshes: vec![quad],
        materials: vec![masked, grey(Some(bump(64)))],
        draws: vec![(0, 0, DMat4::IDENTITY, None), (0, 1, behind, None)],
        frame: front_frame(96, 96, Vec3::new(0.3, 0.4, 0.8)),
    })
}

/// glTF's BLEND: two overlapping glass quads, the nearer given first (the renderer draws
/// blended draws farthest first), one with an alpha ramp in its texture, over a bump-mapped
/// opaque quad and, past its edge, over the clear colour.
fn alpha_blend() -> Result<CaseScene> {
    let ramp = RgbaImage::from_fn(32, 32, |x, _| Rgba([255, 255, 255, (40 + x * 6) as u8]));
    let glass = |color: [f32; 3], alpha: f32, ramp: Option<RgbaImage>| MaterialDesc {
        albedo: ramp.map(|r| pixels("alpha ramp", r)),
        base_color: color,
        base_alpha: alpha,
        alpha: crate::scene::AlphaMode::Blend,
        ..grey(None)
    };
    let quad = Mesh::from_triangles(&Triangles::quad(-0.6, 0.6, -0.6, 0.6, UNIT_UV));
    let at = |x: f64, y: f64, z: f64| DMat4::from_translation(glam::DVec3::new(x, y, z));
    Ok(CaseScene {
        meshes: vec![quad],
        materials: vec![
            glass([0.2, 0.4, 0.9], 0.6, None),
            glass([0.9, 0.3, 0.2], 0.7, Some(ramp)),
            grey(Some(bump(64))),
        ],
        draws: vec![
            (0, 0, at(0.25, 0.2, 0.3), None),
            (0, 1, at(-0.2, -0.15, 0.1), None),
            (0, 2, at(0.3, 0.0, -0.3), None),
        ],
        frame: front_frame(96, 96, Vec3::new(0.3, 0.4, 0.8)),
    })
}

/// An unlit material (KHR_materials_unlit) on the bump quad, under a light and an ambient
/// that would otherwise shade it: the albedo texture times the base colour, nothing else.
fn unlit() -> Result<CaseScene> {
    let mut scene = quad_scene(Vec3::new(0.5, 0.3, 0.8), Some(bump(64)));
    let albedo = RgbaImage::from_fn(32, 32, |x, y| {
        Rgba([(x * 8) as u8, (y * 8) as u8, 160, 255])
    });
    for material in &mut scene.materials {
        material.albedo = Some(pixels("albedo", albedo.clone()));
        material.base_color = [0.9, 0.8, 1.0];
        material.unlit = true;
    }
    Ok(scene)
}

/// The PBR spheres with an exposure and a tone curve: their highlights reach past 1, where
/// the curves roll off.
fn toned_spheres(curve: crate::ToneCurve, exposure: f32) -> Result<CaseScene> {
    let mut scene = pbr_spheres()?;
    scene.frame.tone = crate::Tone { curve, exposure };
    Ok(scene)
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
