//! Running a case: its scene rendered on the device and on the reference with the device's
//! precision, and the two compared.

use image::RgbaImage;

use super::{compare, Case, CaseResult, CaseScene, Comparison, Verdict};
use crate::{
    error::Result,
    reference::{self, Reference, ReferenceDraw, Settings},
    scene::{MaterialDesc, Mesh, PreparedMaterial},
    Draw, FrameDesc, Measure as _, Renderer,
};

/// Renders a case on the device and on the reference (with `settings`' faults, if any) and
/// compares them.
///
/// # Errors
/// A failed render, upload or texture decode.
pub fn run_case(
    renderer: &mut Renderer,
    case: &Case,
    faults: reference::Faults,
) -> Result<CaseResult> {
    let start = std::time::Instant::now();
    let scene = (case.build)()?;
    let prepared = scene
        .materials
        .iter()
        .map(MaterialDesc::prepare)
        .collect::<Result<Vec<_>>>()?;
    let not_supported = |note: String| CaseResult {
        name: case.name,
        what: case.what,
        verdict: Verdict::NotSupported,
        comparison: Comparison::default(),
        note,
        result: None,
        reference: None,
        mask: None,
        seconds: start.elapsed().as_secs_f64(),
    };
    if let Some(why) = unsupported_samples(renderer, &scene.frame) {
        return Ok(not_supported(why));
    }
    let settings = device_settings(renderer, faults);
    let environment = scene
        .environment
        .as_ref()
        .map(crate::Environment::prefilter);
    let reference = match render_reference(&scene, &prepared, environment.as_ref(), &settings) {
        Ok(reference) => reference,
        Err(crate::Error::Unsupported(why)) => return Ok(not_supported(why)),
        Err(e) => return Err(e),
    };
    let result = render_on_device(renderer, &scene, &prepared, environment.as_ref())?;
    let (comparison, mask) = compare(&reference, &result)?;
    Ok(CaseResult {
        name: case.name,
        what: case.what,
        verdict: comparison.verdict(),
        comparison,
        note: String::new(),
        result: Some(result),
        reference: Some(reference),
        mask: Some(mask),
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Why the device cannot draw the frame's samples as the reference does, if it cannot.
fn unsupported_samples(renderer: &Renderer, frame: &FrameDesc) -> Option<String> {
    if !renderer.supported_sample_counts().contains(&frame.samples) {
        return Some(format!(
            "{} samples are not supported by {}",
            frame.samples,
            renderer.device_info().name
        ));
    }
    if frame.samples > 1 && !renderer.standard_sample_locations() {
        return Some(format!(
            "{} does not use the standard sample locations the reference samples at",
            renderer.device_info().name
        ));
    }
    None
}

/// The reference's settings: the device's precision, and the faults to inject.
fn device_settings(renderer: &Renderer, faults: reference::Faults) -> Settings {
    let (sub_texel_bits, mipmap_bits) = renderer.texel_precision_bits();
    Settings {
        sub_pixel_bits: renderer.sub_pixel_precision_bits(),
        // As the device reports them (the spec's minimum is 4 for both).
        precision: reference::Precision {
            sub_texel_bits,
            mipmap_bits,
        },
        faults,
    }
}

/// The scene drawn by the reference.
fn render_reference(
    scene: &CaseScene,
    prepared: &[PreparedMaterial],
    environment: Option<&crate::PrefilteredEnvironment>,
    settings: &Settings,
) -> Result<Reference> {
    let draws: Vec<ReferenceDraw<'_>> = scene
        .draws
        .iter()
        .map(|(mesh, material, model, indices)| ReferenceDraw {
            mesh: &scene.meshes[*mesh],
            material: &prepared[*material],
            model: *model,
            indices: indices.clone(),
        })
        .collect();
    reference::render(&scene.frame, &draws, environment, settings)
}

/// The scene uploaded, drawn on the device and destroyed again.
fn render_on_device(
    renderer: &mut Renderer,
    scene: &CaseScene,
    prepared: &[PreparedMaterial],
    environment: Option<&crate::PrefilteredEnvironment>,
) -> Result<RgbaImage> {
    let meshes: Vec<&Mesh> = scene.meshes.iter().collect();
    let (mesh_handles, material_handles) =
        renderer.upload_scene(&meshes, &prepared.iter().collect::<Vec<_>>())?;
    let environment_handle = match environment.map(|e| renderer.upload_environment(e)) {
        Some(Ok(handle)) => Some(handle),
        Some(Err(e)) => {
            for handle in mesh_handles {
                renderer.destroy_mesh(handle)?;
            }
            for handle in material_handles {
                renderer.destroy_material(handle)?;
            }
            return Err(e);
        }
        None => None,
    };
    let frame =
        FrameDesc {
            environment: scene.frame.environment.zip(environment_handle).map(
                |(light, environment)| crate::EnvironmentLight {
                    environment,
                    ..light
                },
            ),
            draws: scene
                .draws
                .iter()
                .map(|(mesh, material, model, indices)| Draw {
                    model: *model,
                    indices: indices.clone(),
                    ..Draw::new(mesh_handles[*mesh], material_handles[*material])
                })
                .collect(),
            ..scene.frame.clone()
        };
    let rendered = renderer.render(&frame);
    for handle in mesh_handles {
        renderer.destroy_mesh(handle)?;
    }
    for handle in material_handles {
        renderer.destroy_material(handle)?;
    }
    if let Some(handle) = environment_handle {
        renderer.destroy_environment(handle)?;
    }
    rendered
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reference::{PixelClass, Precision};

    /// The reference of a case as a device with these precisions would be judged.
    fn reference_of(name: &str, sub_pixel_bits: u32) -> Reference {
        let case = super::super::cases()
            .into_iter()
            .find(|c| c.name == name)
            .expect("the case exists");
        let scene = (case.build)().expect("the case builds");
        let prepared: Vec<PreparedMaterial> = scene
            .materials
            .iter()
            .map(|m| m.prepare().expect("material"))
            .collect();
        let settings = Settings {
            sub_pixel_bits,
            precision: Precision {
                sub_texel_bits: 8,
                mipmap_bits: 6,
            },
            ..Settings::default()
        };
        let environment = scene
            .environment
            .as_ref()
            .map(crate::Environment::prefilter);
        render_reference(&scene, &prepared, environment.as_ref(), &settings).expect("reference")
    }

    /// Measured on SwiftShader (4 sub-pixel bits): at (4, 50) of surface-tangent the sample is
    /// just outside a silhouette triangle, near an edge another triangle continues across, but
    /// outside that triangle by more than the snapping margin. Neither covers it, on the
    /// device or by the reference's own rule; the background must be allowed there.
    #[test]
    fn near_a_continued_edge_the_background_shows_where_the_triangle_across_misses() {
        let reference = reference_of("surface-tangent", 4);
        let index = (50 * reference.color.width() + 4) as usize;
        assert_eq!(reference.class[index], PixelClass::Edge);
        assert_eq!(reference.low.get_pixel(4, 50).0, [0, 0, 0, 255]);
        // Inside the surface the continued edges still keep the background out.
        let middle = (48 * reference.color.width() + 48) as usize;
        assert_ne!(reference.class[middle], PixelClass::Background);
        assert!(reference.low.get_pixel(48, 48)[0] > 50);
    }
}
