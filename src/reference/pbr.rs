//! mesh.frag with PBR defined, line for line: glTF's metallic-roughness BRDF (Appendix B)
//! over the lights, the ambient light through Karis' split-sum fit, occlusion and emission.

use glam::{Vec3, Vec4};

use super::{
    environment::ReferenceEnvironment,
    shade::{light_term, smoothstep, FrameConstants, MapTexels, HORIZON_BAND},
    Faults,
};
use crate::scene::{visibility_smith, PbrFactors};

/// What the PBR path reads of a fragment, in view space.
pub(super) struct Shading {
    /// The shading normal (the map's, where it is sampled).
    pub n: Vec3,
    pub face_normal: Vec3,
    pub view_position: Vec3,
    /// The mip-averaged normal's length (1 without Toksvig).
    pub map_length: f32,
    pub lesson: bool,
}

/// mesh.frag's least perceptual roughness.
const MIN_ROUGHNESS: f32 = 0.045;

/// mesh.frag with PBR defined: glTF's metallic-roughness BRDF (Appendix B) over the lights,
/// the ambient light through Karis' analytic split-sum fit, and the emissive colour.
pub(super) fn pbr_color(
    frame: &FrameConstants,
    (pbr, occlusion_strength, maps): (PbrFactors, f32, MapTexels),
    albedo: Vec3,
    s: &Shading,
    faults: &Faults,
) -> Vec3 {
    use std::f32::consts::PI;
    // glTF: blue scales metallic, green roughness; occlusion = 1 + strength (red - 1).
    let metallic = (pbr.metallic * maps.metallic_roughness.z).clamp(0.0, 1.0);
    let roughness = (pbr.roughness * maps.metallic_roughness.y).clamp(MIN_ROUGHNESS, 1.0);
    let occlusion = 1.0 + occlusion_strength * (maps.occlusion - 1.0);
    // A mutant darkens the lights by the occlusion too (glTF: indirect light only).
    let direct = if faults.occlusion_on_direct_light {
        occlusion
    } else {
        1.0
    };
    // alpha = roughness² (a mutant leaves it unsquared), widened by the map's spread.
    let alpha_squared = if faults.roughness_not_squared {
        roughness * roughness
    } else {
        roughness * roughness * roughness * roughness
    };
    let alpha2 = (alpha_squared + 2.0 * (1.0 - s.map_length) / s.map_length).min(1.0);
    let f0 = Vec3::splat(0.04).lerp(albedo, metallic);
    let v = (-s.view_position).normalize();
    let n_dot_v = s.n.dot(v).abs().max(1e-4);
    let emissive = Vec3::from(pbr.emissive) * maps.emissive;
    let mut color = match &frame.environment {
        Some(environment) => {
            let lit = (metallic, alpha2, n_dot_v);
            occlusion * image_based_light(environment, lit, albedo, s, faults) + emissive
        }
        None => {
            let (a, b) = environment_brdf(roughness, n_dot_v);
            occlusion
                * frame.ambient
                * (albedo * (1.0 - metallic) * (1.0 - (0.04 * a + b)) + f0 * a + Vec3::splat(b))
                + emissive
        }
    };
    for light in &frame.lights {
        let (l, attenuation) = light_term(light, s.view_position, true);
        let radiance = light.radiance;
        let h = (l + v).normalize();
        let above = if s.lesson {
            1.0
        } else {
            smoothstep(0.0, HORIZON_BAND, s.face_normal.dot(l))
        };
        let n_dot_l = s.n.dot(l).max(0.0);
        let schlick = if faults.fresnel_without_schlick {
            0.0
        } else {
            (1.0 - v.dot(h).abs()).powf(5.0)
        };
        let fresnel = f0 + (Vec3::ONE - f0) * schlick;
        let dielectric_fresnel = 0.04 + 0.96 * schlick;
        let specular =
            visibility_smith(n_dot_l, n_dot_v, alpha2) * distribution_ggx(s.n.dot(h), alpha2);
        let brdf = (1.0 - metallic) * (1.0 - dielectric_fresnel) * albedo / PI + fresnel * specular;
        color += direct * above * (radiance.truncate() * attenuation) * n_dot_l * brdf;
    }
    color
}

/// mesh.frag's ENVIRONMENT term: the metal's F(baseColor) reflection and the dielectric's
/// mix of Lambert and reflection by F(0.04), at the roughness Toksvig left the lobe.
fn image_based_light(
    environment: &ReferenceEnvironment,
    (metallic, alpha2, n_dot_v): (f32, f32, f32),
    albedo: Vec3,
    s: &Shading,
    faults: &Faults,
) -> Vec3 {
    let lobe_roughness = alpha2.sqrt().sqrt();
    let v = (-s.view_position).normalize();
    let r = 2.0 * s.n.dot(v) * s.n - v;
    let lod = if faults.environment_without_lod {
        0.0
    } else {
        lobe_roughness * 4.0
    };
    let horizon = (1.0 + r.dot(s.face_normal)).min(1.0);
    let reflected = environment.reflected(r, lod) * (horizon * horizon);
    let lambert = environment.irradiance(s.n) * albedo;
    let ab = environment.brdf(n_dot_v, lobe_roughness);
    let metal = environment_fresnel(albedo, ab, lobe_roughness, n_dot_v) * reflected;
    let dielectric_f = environment_fresnel(Vec3::splat(0.04), ab, lobe_roughness, n_dot_v);
    let dielectric = lambert + (reflected - lambert) * dielectric_f;
    environment.intensity * dielectric.lerp(metal, metallic)
}

/// mesh.frag's environmentFresnel: the split sum with Fdez-Agüera's multiple scattering.
fn environment_fresnel(f0: Vec3, ab: glam::Vec2, roughness: f32, n_dot_v: f32) -> Vec3 {
    let fr = Vec3::splat(1.0 - roughness).max(f0) - f0;
    let k_s = f0 + fr * (1.0 - n_dot_v).powf(5.0);
    let fss_ess = k_s * ab.x + Vec3::splat(ab.y);
    let ems = 1.0 - (ab.x + ab.y);
    let f_avg = f0 + (Vec3::ONE - f0) / 21.0;
    let fms_ems = ems * fss_ess * f_avg / (Vec3::ONE - f_avg * ems);
    fss_ess + fms_ems
}

fn distribution_ggx(n_dot_h: f32, alpha2: f32) -> f32 {
    let d = n_dot_h * n_dot_h * (alpha2 - 1.0) + 1.0;
    if n_dot_h > 0.0 {
        alpha2 / (std::f32::consts::PI * d * d)
    } else {
        0.0
    }
}

/// mesh.frag's environmentBrdf: Karis' fit of the split-sum table, (scale, bias) of f0.
fn environment_brdf(roughness: f32, n_dot_v: f32) -> (f32, f32) {
    let c0 = Vec4::new(-1.0, -0.0275, -0.572, 0.022);
    let c1 = Vec4::new(1.0, 0.0425, 1.04, -0.04);
    let r = roughness * c0 + c1;
    let a004 = (r.x * r.x).min((-9.28 * n_dot_v).exp2()) * r.x + r.y;
    (-1.04 * a004 + r.z, 1.04 * a004 + r.w)
}
