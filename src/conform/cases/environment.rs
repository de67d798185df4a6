//! The cases of image-based light: the PBR spheres in the studio, turned, and the furnace.

use glam::{DMat4, Vec3};

use super::{front_frame, materials::pbr_spheres, Case, CaseScene};
use crate::{
    error::Result,
    scene::{MaterialDesc, PbrFactors},
    stability::scenes,
    Environment, EnvironmentHandle, EnvironmentLight,
};

/// The environment cases, in report order.
pub(super) fn environment_cases() -> Vec<Case> {
    vec![
        case!(
            "environment-spheres",
            "the PBR spheres lit only by the studio environment, turned 90° and at half intensity",
            environment_spheres
        ),
        case!(
            "environment-sky",
            "the PBR spheres in the studio turned 30°, the studio drawn behind them",
            environment_sky
        ),
        case!(
            "environment-furnace",
            "white spheres, metal and dielectric, rough to smooth, in a uniform white environment",
            furnace
        ),
    ]
}

/// The environment light of a case: the placeholder handle, replaced by the uploaded one.
fn light(intensity: f32, rotation_degrees: f32) -> Option<EnvironmentLight> {
    Some(EnvironmentLight {
        environment: EnvironmentHandle::PLACEHOLDER,
        intensity,
        rotation: rotation_degrees.to_radians(),
        background: false,
    })
}

/// The PBR spheres (three roughnesses, dielectric and metal) with no lights, lit by the
/// studio: its softboxes mirrored in the smooth ones, the cube's blurred levels in the rough.
fn environment_spheres() -> Result<CaseScene> {
    let mut scene = pbr_spheres()?;
    scene.frame.lights.clear();
    scene.frame.environment = light(0.5, 90.0);
    scene.environment = Some(Environment::studio());
    Ok(scene)
}

/// The spheres before the environment itself (sky.frag): the reference's view ray per
/// pixel, the turn into the panorama's axes and the cube's sharpest level.
fn environment_sky() -> Result<CaseScene> {
    let mut scene = pbr_spheres()?;
    scene.frame.lights.clear();
    scene.frame.environment = light(0.8, 30.0).map(|light| EnvironmentLight {
        background: true,
        ..light
    });
    scene.environment = Some(Environment::studio());
    Ok(scene)
}

/// White spheres in a uniform white environment: every one shows the background's white
/// (no tone curve), whatever its roughness (Fdez-Agüera's multiple scattering).
fn furnace() -> Result<CaseScene> {
    let mut materials = Vec::new();
    let mut draws = Vec::new();
    for (row, metallic) in [0.0f32, 1.0].into_iter().enumerate() {
        for (col, roughness) in [0.0f32, 0.5, 1.0].into_iter().enumerate() {
            materials.push(MaterialDesc {
                base_color: [1.0; 3],
                pbr: Some(PbrFactors {
                    metallic,
                    roughness,
                    emissive: [0.0; 3],
                }),
                ..MaterialDesc::default()
            });
            let at = glam::DVec3::new(-0.62 + 0.62 * col as f64, 0.32 - 0.64 * row as f64, 0.0);
            let model = DMat4::from_translation(at) * DMat4::from_scale(glam::DVec3::splat(0.28));
            draws.push((0, materials.len() - 1, model, None));
        }
    }
    let mut frame = front_frame(144, 96, Vec3::Z);
    frame.lights.clear();
    frame.background = [255; 4];
    frame.environment = light(1.0, 0.0);
    Ok(CaseScene {
        environment: Some(Environment::uniform(Vec3::ONE)),
        meshes: vec![scenes::sphere()],
        materials,
        draws,
        frame,
    })
}
