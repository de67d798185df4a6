//! The normal map decoded as sRGB, the OpenGL and DirectX green channels, and two-channel
//! maps whose x² + y² exceeds 1.

use glam::Vec3;
use image::{Rgba, RgbaImage};

use crate::{
    compare,
    error::Result,
    scene::{srgb_decode, MaterialDesc, Mesh, NormalChannels, NormalY, Triangles},
    stability::{metrics::*, scenes::*, Bound, CaseReport, DEFAULT_METHOD},
    FrameDesc, Method, Renderer,
};

/// What sampling an sRGB view of the texels does: decode each channel to linear.
pub(in crate::stability) fn srgb_decoded(image: &RgbaImage) -> RgbaImage {
    let mut decoded = image.clone();
    for p in decoded.pixels_mut() {
        for c in 0..3 {
            p[c] = (srgb_decode(f32::from(p[c]) / 255.0) * 255.0).round() as u8;
        }
    }
    decoded
}

pub(in crate::stability) fn colour_space(
    renderer: &mut Renderer,
    report: &mut CaseReport,
) -> Result<()> {
    let mesh = Mesh::from_triangles(&Triangles::quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
    let flat = RgbaImage::from_pixel(16, 16, Rgba([128, 128, 255, 255]));
    let view = front(Vec3::new(-0.4, 0.5, 0.8));
    let mut variants: Vec<(String, Method, RgbaImage)> = report
        .methods()
        .into_iter()
        .map(|m| (m.name().to_owned(), m, flat.clone()))
        .collect();
    variants.push((
        format!("{DEFAULT_METHOD}+srgb-decode"),
        DEFAULT_METHOD,
        srgb_decoded(&flat),
    ));
    for (name, method, map) in variants {
        // Map off: the lesson's useNormalTexture = 0 for the mapped methods, no map otherwise.
        let off_method = if method.uses_normal_map() {
            Method::Fragment
        } else {
            method
        };
        let off = draw(
            renderer,
            &mesh,
            &report.material(None),
            &FrameDesc {
                method: off_method,
                ..view.clone()
            },
        )?;
        let measured = draw(
            renderer,
            &mesh,
            &report.material(Some(map)),
            &with_method(&view, method),
        )?;
        report.push(
            name.clone(),
            "flat_map_max_diff_vs_no_map",
            max_difference(&measured.color, &off.color),
            Bound::AtMost(2.0),
        );
        report.images.push((name, measured.color));
    }
    Ok(())
}

pub(in crate::stability) fn green_channel(
    renderer: &mut Renderer,
    report: &mut CaseReport,
) -> Result<()> {
    let mesh = Mesh::from_triangles(&Triangles::quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
    let gl_map = bump(128, 0.5, 0.5, 0.12, 0.12);
    let mut dx_map = gl_map.clone();
    for p in dx_map.pixels_mut() {
        p[1] = 255 - p[1];
    }
    let view = front(Vec3::new(0.0, 1.0, 0.35));
    let mut variants: Vec<(String, Method, RgbaImage, NormalY)> = report
        .methods()
        .into_iter()
        .map(|m| (m.name().to_owned(), m, gl_map.clone(), NormalY::Up))
        .collect();
    variants.push((
        format!("{DEFAULT_METHOD}+directx-map-read-as-opengl"),
        DEFAULT_METHOD,
        dx_map.clone(),
        NormalY::Up,
    ));
    variants.push((
        format!("{DEFAULT_METHOD}+directx-map-normal-y-down"),
        DEFAULT_METHOD,
        dx_map,
        NormalY::Down,
    ));
    for (name, method, map, normal_y) in variants {
        let material = MaterialDesc {
            normal_y,
            ..report.material(Some(map))
        };
        let measured = draw(renderer, &mesh, &material, &with_method(&view, method))?;
        // Lit from +V (up in the image): the -V side of the bump must not be the bright one.
        let upper = compare::mean_brightness(&measured.color, 44..84, 40..60);
        let lower = compare::mean_brightness(&measured.color, 44..84, 68..88);
        report.push(
            name.clone(),
            "minus_v_side_brighter_by",
            lower - upper,
            Bound::AtMost(2.0),
        );
        report.images.push((name, measured.color));
    }
    Ok(())
}

/// A two-channel map whose left half holds x = y = 1 (x² + y² = 2), as filtering or bad data
/// can give.
pub(crate) fn two_channel_map() -> RgbaImage {
    RgbaImage::from_fn(16, 16, |x, _| {
        if x < 8 {
            Rgba([255, 255, 0, 255])
        } else {
            Rgba([128, 128, 0, 255])
        }
    })
}

pub(in crate::stability) fn two_channel(
    renderer: &mut Renderer,
    report: &mut CaseReport,
) -> Result<()> {
    let mesh = Mesh::from_triangles(&Triangles::quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
    let map = two_channel_map();
    let material = MaterialDesc {
        normal_channels: NormalChannels::Rg,
        ..report.material(Some(map))
    };
    let view = front(Vec3::new(-0.3, 0.4, 0.9));
    each_method(
        renderer,
        report,
        (&mesh, &material, &view),
        "non_finite_pixels",
        Bound::AtMost(0.0),
        non_finite,
    )
}
