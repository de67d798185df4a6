//! How a candidate is judged: the high mesh (geometry method) and the low mesh with its map
//! (tangent method) rendered from the same views into the float normal target; the angle
//! between their shading normals where both cover a pixel, and the pixels only one covers.

use crate::Measure as _;
use std::time::Instant;

use glam::Vec3;

use crate::{
    compare,
    error::Result,
    scene::{Camera, Light, MaterialDesc, Mesh, TextureSource},
    study, Draw, FrameDesc, MeasuredFrame, Method, Renderer,
};

/// The views around a mesh's bounds: `count − 1` around its up axis, 35° above the horizon,
/// and one from straight above. The up axis is the bounds' thinnest axis where it is less
/// than half the others (a height field, a relief), else +Y (OBJ's and glTF's up).
pub fn views(bounds: (Vec3, Vec3), count: usize, size: u32) -> Vec<FrameDesc> {
    let (min, max) = bounds;
    let centre = (min + max) * 0.5;
    let extent = max - min;
    let radius = (extent.length() * 0.5).max(1e-6);
    let thinnest = extent.min_position();
    let others: Vec<f32> = (0..3)
        .filter(|&axis| axis != thinnest)
        .map(|axis| extent[axis])
        .collect();
    let up_axis = if extent[thinnest] < 0.5 * others[0].min(others[1]) {
        thinnest
    } else {
        1
    };
    let up = Vec3::AXES[up_axis];
    // Two directions across the up axis.
    let across = Vec3::AXES[(up_axis + 1) % 3];
    let side = up.cross(across);
    let fov_y_degrees: f32 = 40.0;
    let distance = radius / (fov_y_degrees.to_radians() * 0.5).sin() * 1.05;
    let around = count.saturating_sub(1);
    let elevation = 35f32.to_radians();
    let mut directions: Vec<Vec3> = (0..around)
        .map(|k| {
            let azimuth = std::f32::consts::TAU * k as f32 / around as f32;
            (across * azimuth.cos() + side * azimuth.sin()) * elevation.cos() + up * elevation.sin()
        })
        .collect();
    if count > 0 {
        directions.push(up);
    }
    directions
        .into_iter()
        .map(|direction| {
            // From straight above, "up" on screen is one of the across directions.
            let screen_up = if direction == up { across } else { up };
            FrameDesc {
                tone: Default::default(),
                environment: None,
                width: size,
                height: size,
                background: [0, 0, 0, 255],
                camera: Camera {
                    eye: centre + direction * distance,
                    target: centre,
                    up: screen_up,
                    fov_y_degrees,
                    near: (distance - radius * 1.2).max(distance * 0.01),
                    far: distance + radius * 1.2,
                },
                lights: vec![Light::directional(direction + up * 0.5, Vec3::ONE)],
                ambient: Vec3::splat(0.06),
                method: Method::Geometry,
                samples: 1,
                draws: Vec::new(),
            }
        })
        .collect()
}

/// Uploads `mesh` with the study's grey material and `normal_map`, runs `draw` with their
/// handles, and destroys both whatever `draw` returned.
fn with_uploaded<T>(
    renderer: &mut Renderer,
    mesh: &Mesh,
    normal_map: Option<TextureSource>,
    draw: impl FnOnce(&mut Renderer, Draw) -> Result<T>,
) -> Result<T> {
    let mesh_handle = renderer.upload_mesh(mesh)?;
    let material: MaterialDesc = study::material(normal_map);
    let material_handle = match renderer.upload_material(&material) {
        Ok(handle) => handle,
        Err(e) => {
            renderer.destroy_mesh(mesh_handle)?;
            return Err(e);
        }
    };
    let result = draw(renderer, Draw::new(mesh_handle, material_handle));
    renderer.destroy_mesh(mesh_handle)?;
    renderer.destroy_material(material_handle)?;
    result
}

/// Renders `mesh` (placed where it was modelled) with `normal_map` by `method` from every view,
/// with the float targets.
///
/// # Errors
/// A failed upload or render.
pub fn render_views(
    renderer: &mut Renderer,
    mesh: &Mesh,
    normal_map: Option<TextureSource>,
    method: Method,
    views: &[FrameDesc],
) -> Result<Vec<MeasuredFrame>> {
    with_uploaded(renderer, mesh, normal_map, |renderer, draw| {
        views
            .iter()
            .map(|view| {
                renderer.render_measured(&FrameDesc {
                    method,
                    draws: vec![draw.clone()],
                    ..view.clone()
                })
            })
            .collect()
    })
}

/// The median wall time of `frames` frames of `mesh` (render and readback) from `view`, ms:
/// `tangent` with a normal map, `geometry` without.
///
/// # Errors
/// A failed render or upload.
pub fn time_frames(
    renderer: &mut Renderer,
    mesh: &Mesh,
    normal_map: Option<TextureSource>,
    view: &FrameDesc,
    frames: usize,
) -> Result<f64> {
    let method = if normal_map.is_some() {
        Method::Tangent
    } else {
        Method::Geometry
    };
    with_uploaded(renderer, mesh, normal_map, |renderer, draw| {
        let frame = FrameDesc {
            method,
            draws: vec![draw],
            ..view.clone()
        };
        renderer.render(&frame)?;
        let mut times = Vec::with_capacity(frames);
        for _ in 0..frames.max(1) {
            let start = Instant::now();
            renderer.render(&frame)?;
            times.push(start.elapsed().as_secs_f64() * 1e3);
        }
        Ok(study::median(&mut times))
    })
}

/// What a candidate's views measured against the high mesh's.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ViewErrors {
    /// Angle between the shading normals, degrees, per pixel both cover.
    pub angles: Vec<f32>,
    /// Pixels one of the two covers and the other does not.
    pub silhouette_px: usize,
    /// Pixels the high mesh covers.
    pub high_px: usize,
}

/// Compares the low mesh's frames with the high mesh's, view by view.
pub fn compare_views(high: &[MeasuredFrame], low: &[MeasuredFrame]) -> ViewErrors {
    let mut errors = ViewErrors::default();
    for (h, l) in high.iter().zip(low) {
        for (hn, ln) in h.normals.iter().zip(&l.normals) {
            let (h_covered, l_covered) = (hn[3] > 0.5, ln[3] > 0.5);
            errors.high_px += usize::from(h_covered);
            if h_covered != l_covered {
                errors.silhouette_px += 1;
            } else if h_covered {
                errors.angles.push(compare::angle_degrees(
                    Vec3::new(ln[0], ln[1], ln[2]),
                    Vec3::new(hn[0], hn[1], hn[2]),
                ));
            }
        }
    }
    errors
}
