//! The normal map is decoded, oriented and signed as the baker meant (failure-modes.md rows
//! 1-3): a flat map changes nothing, a mirrored UV island shades as a mirror image, and a
//! bump lit from +V is bright on its +V side.

mod common;

use glam::Vec3;
use image::{Rgba, RgbaImage};
use relief::scene::{procedural, Mesh, Triangles};

const FLAT: Rgba<u8> = Rgba([128, 128, 255, 255]);

/// A normal map of one round bump in the middle, from a smooth height field.
fn bump_map(size: u32) -> RgbaImage {
    procedural::normal_map_from_height(size, 0.12, |u, v| {
        let d2 = (u - 0.5).powi(2) + (v - 0.5).powi(2);
        (-d2 / (2.0 * 0.12f32.powi(2))).exp()
    })
}

#[test]
fn flat_normal_map_matches_no_normal_map() {
    let mut renderer = common::renderer();
    let scene = relief::default_scene().expect("default scene");
    let mut material = scene.materials[0].clone();
    material.normal_map = Some(common::pixels("flat", RgbaImage::from_pixel(16, 16, FLAT)));
    let frame = relief::FrameDesc::framing(&scene.mesh, 256, 256);
    let on = common::render(&mut renderer, &scene.mesh, &material, frame.clone());
    let off = common::render(
        &mut renderer,
        &scene.mesh,
        &material,
        relief::FrameDesc {
            method: relief::Method::Fragment,
            ..frame.clone()
        },
    );
    // 128 decodes to +0.0039, a 0.3° tilt: at most 2/255 anywhere. An sRGB-decoded map tilts
    // 39° and a wrong decode more; both move many pixels by tens of levels.
    let max = relief::compare::max_channel_difference(&on, &off).expect("same size");
    assert!(max <= 2, "flat map changed a channel by {max}/255");
    let lit = on.pixels().filter(|p| p[0] > 40).count();
    assert!(
        lit > 20_000,
        "the cube should cover the frame ({lit} lit pixels)"
    );
    common::finish(renderer);
}

#[test]
fn mirrored_uv_halves_render_mirror_symmetric() {
    let mut renderer = common::renderer();
    // Left half: u runs 0→1 from x = -1 to 0. Right half mirrors it: u runs 1→0 from x = 0
    // to 1. Geometry is mirrored too, corner for corner, so rasterisation is symmetric.
    let left = Triangles::quad(
        -1.0,
        0.0,
        -0.5,
        0.5,
        [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
    );
    let mut right = left.clone();
    for p in &mut right.positions {
        p[0] = -p[0];
    }
    for t in right.positions.chunks_exact_mut(3) {
        t.swap(1, 2); // keep the winding after mirroring
    }
    let mut right_uvs = left.uvs.clone();
    for t in right_uvs.chunks_exact_mut(3) {
        t.swap(1, 2);
    }
    right.uvs = right_uvs;
    let mut both = Triangles::default();
    for half in [&left, &right] {
        both.positions.extend(&half.positions);
        both.uvs.extend(&half.uvs);
    }
    both.normals = Some(vec![[0.0, 0.0, 1.0]; both.positions.len()]);
    let mesh = Mesh::from_triangles(&both);
    // An off-centre bump, so the map itself is not symmetric in u.
    let map = procedural::normal_map_from_height(64, 0.1, |u, v| {
        let d2 = (u - 0.3).powi(2) + (v - 0.6).powi(2);
        (-d2 / (2.0 * 0.1f32.powi(2))).exp()
    });
    let material = common::grey_material(Some(map));
    // Light in the symmetry plane x = 0, tilted towards +V so that a lost sign shows.
    let frame = common::front_view(256, 128, Vec3::new(0.0, 0.8, 0.6));
    let image = common::render(&mut renderer, &mesh, &material, frame.clone());
    // The map must show: an ignored map would be symmetric too.
    let flat = common::render(
        &mut renderer,
        &mesh,
        &material,
        relief::FrameDesc {
            method: relief::Method::Fragment,
            ..frame
        },
    );
    let (width, height) = image.dimensions();
    for (half, xs) in [("left", 0..width / 2), ("right", width / 2..width)] {
        let changed = (0..height)
            .flat_map(|y| xs.clone().map(move |x| (x, y)))
            .filter(|&(x, y)| {
                let (a, b) = (image.get_pixel(x, y), flat.get_pixel(x, y));
                (0..3).any(|c| a[c].abs_diff(b[c]) > 20)
            })
            .count();
        assert!(
            changed > 200,
            "the {half} half shows no bump: {changed} pixels changed"
        );
    }
    let mut worst = 0;
    for y in 0..height {
        for x in 0..width / 2 {
            let (a, b) = (image.get_pixel(x, y), image.get_pixel(width - 1 - x, y));
            worst = worst.max((0..3).map(|c| a[c].abs_diff(b[c])).max().unwrap_or(0));
        }
    }
    assert!(
        worst <= 2,
        "left and right halves differ by up to {worst}/255"
    );
    common::finish(renderer);
}

#[test]
fn bump_lit_from_plus_v_is_bright_on_its_plus_v_side() {
    for method in [relief::Method::Tangent, relief::Method::Derivative] {
        bump_lit_from_plus_v(method);
    }
}

fn bump_lit_from_plus_v(method: relief::Method) {
    let mut renderer = common::renderer();
    // One quad facing the camera; +V is world +Y, which is up in the image.
    let quad = Triangles::quad(
        -1.0,
        1.0,
        -1.0,
        1.0,
        [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
    );
    let mesh = Mesh::from_triangles(&quad);
    let material = common::grey_material(Some(bump_map(128)));
    let frame = relief::FrameDesc {
        method,
        ..common::front_view(128, 128, Vec3::new(0.0, 1.0, 0.35))
    };
    let image = common::render(&mut renderer, &mesh, &material, frame);
    // The bump spans the middle of the frame; compare the band above its centre with the
    // band below it (rows grow downwards).
    let upper = relief::compare::mean_brightness(&image, 44..84, 40..60);
    let lower = relief::compare::mean_brightness(&image, 44..84, 68..88);
    assert!(
        upper > lower + 20.0,
        "{method}: the +V side should be brighter: upper {upper:.1}, lower {lower:.1}"
    );
    common::finish(renderer);
}

/// `f v//vn` and `f v` in one file: each triangle is lit as its own normals say. (tobj packs
/// normals only for the corners that have them, which gave the second triangle the first's.)
#[test]
fn mixed_face_attributes_keep_each_triangles_normals() {
    let obj = "v -1 -0.5 0\nv -0.1 -0.5 0\nv -0.55 0.5 0\n\
               v 0.1 -0.5 0\nv 1 -0.5 0\nv 0.55 0.5 0\n\
               vn -0.7071 0 0.7071\n\
               f 4 5 6\n\
               f 1//1 2//1 3//1\n";
    let loaded = relief::scene::load_obj_bytes(std::path::Path::new("mixed.obj"), obj.as_bytes())
        .expect("load");
    assert!(
        loaded.warnings.iter().any(|w| w.contains("no normal")),
        "{:?}",
        loaded.warnings
    );
    let mut renderer = common::renderer();
    // Light from +X (and in front): the left triangle's normal leans 45° away from it
    // (N·L = 0), the right one's face normal +Z meets it at 45° (N·L = 0.71).
    let frame = common::front_view(128, 64, Vec3::new(1.0, 0.0, 1.0));
    let image = common::render(
        &mut renderer,
        &loaded.mesh,
        &common::grey_material(None),
        frame.clone(),
    );
    let dark = common::render(
        &mut renderer,
        &loaded.mesh,
        &common::grey_material(None),
        relief::FrameDesc {
            lights: Vec::new(),
            ..frame
        },
    );
    let (left, right) = (image.get_pixel(40, 36).0, image.get_pixel(88, 36).0);
    let (left_dark, right_dark) = (dark.get_pixel(40, 36).0, dark.get_pixel(88, 36).0);
    assert_ne!(left_dark[0], 0, "the left triangle is not at (40, 36)");
    assert_ne!(right_dark[0], 0, "the right triangle is not at (88, 36)");
    assert!(
        left[0] <= left_dark[0] + 3,
        "left triangle lit ({left:?} vs ambient {left_dark:?}): it took another normal"
    );
    assert!(
        right[0] > right_dark[0] + 60,
        "right triangle unlit ({right:?} vs ambient {right_dark:?})"
    );
    common::finish(renderer);
}

/// Messy files give vertex normals that lie in the face's own plane. The face's plane is then
/// the horizon a light must be above, oriented towards the eye, whatever the vertex normal
/// says: the quad is lit evenly, not in stripes where rounding tips the plane's sign (rows
/// of a big quad came out black, lit from the front, before the horizon was turned towards
/// the eye).
#[test]
fn normals_in_the_face_plane_light_evenly() {
    let mut quad = Triangles::quad(
        -2.0,
        2.0,
        -2.0,
        2.0,
        [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
    );
    quad.normals = Some(vec![[1.0, 0.0, 0.0]; 6]);
    let mesh = Mesh::from_triangles(&quad);
    for method in [relief::Method::Fragment, relief::Method::Tangent] {
        let mut renderer = common::renderer();
        let mut frame = common::front_view(128, 128, Vec3::new(0.6, 0.0, 0.8));
        frame.method = method;
        frame.ambient = Vec3::ZERO;
        let image = common::render(&mut renderer, &mesh, &common::grey_material(None), frame);
        common::finish(renderer);
        let values: Vec<u8> = image.pixels().map(|p| p[0]).collect();
        let (low, high) = (values.iter().min().copied(), values.iter().max().copied());
        let (low, high) = (low.unwrap_or(0), high.unwrap_or(0));
        assert!(
            low > 30,
            "{method:?}: a pixel is dark ({low}): the light fell below a flipped horizon"
        );
        assert!(
            high - low <= 2,
            "{method:?}: the quad is uneven, {low} to {high}"
        );
    }
}
