//! The cases of glTF's materials: the metallic-roughness BRDF and its maps, texture
//! transforms, alpha modes, unlit, and the tone curves.

use glam::{DMat4, Vec3};
use image::{Rgba, RgbaImage};

use super::{bump, front_frame, grey, pixels, quad_scene, Case, CaseScene, UNIT_UV};
use crate::{
    error::Result,
    scene::{Light, MaterialDesc, Mesh, Triangles},
    stability::scenes,
};

/// The material cases, in report order.
pub(super) fn material_cases() -> Vec<Case> {
    vec![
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
    ]
}

/// glTF's metallic-roughness BRDF: spheres, dielectric above and metal below, rough to the
/// right (perceptual roughness 0.15, 0.5, 1), the last also emissive, lit from the front and
/// from behind (rims at grazing angles, where Schlick's Fresnel rises), and ambient light.
pub(super) fn pbr_spheres() -> Result<CaseScene> {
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
        environment: None,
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
        environment: None,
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
        environment: None,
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
        environment: None,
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
