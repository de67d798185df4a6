//! The draws' submission order: nearest first where no two draws it swaps can meet at one
//! depth, so hidden fragments fail the depth test before they are shaded, with the same
//! pixels as the frame's order; the frame's order kept whole where two draws it would swap
//! overlap in depth (a tie there goes to the first drawn); each draw reads its own record.
//! Validation on, as everywhere.

mod common;

use std::{fmt::Write as _, path::Path};

use image::RgbaImage;
use relief::{glam::Vec3, DrawOrder, MaterialDesc, Measure, Mesh};

/// A quad's extent: x0, x1, y0, y1.
type Extent = (f32, f32, f32, f32);

/// An OBJ quad facing +Z at depth `z`, over [x0, x1] × [y0, y1].
fn quad(text: &mut String, first: &mut u32, (x0, x1, y0, y1): Extent, z: f32) {
    for (x, y) in [(x0, y0), (x1, y0), (x1, y1), (x0, y1)] {
        let _ = writeln!(text, "v {x} {y} {z}\nvt 0 0\nvn 0 0 1");
    }
    let k = *first;
    let _ = writeln!(
        text,
        "f {0}/{0}/{0} {1}/{1}/{1} {2}/{2}/{2}\nf {0}/{0}/{0} {2}/{2}/{2} {3}/{3}/{3}",
        k,
        k + 1,
        k + 2,
        k + 3
    );
    *first += 4;
}

fn mesh(quads: &[(Extent, f32)]) -> Mesh {
    let (mut text, mut first) = (String::new(), 1);
    for &(extent, z) in quads {
        quad(&mut text, &mut first, extent, z);
    }
    relief::scene::load_obj_bytes(Path::new("quads.obj"), text.as_bytes())
        .expect("quads load")
        .mesh
}

/// Renders the meshes as one draw each, in this order, coloured apart, with the draws sorted
/// or not; returns the picture and the order the path reports.
fn render(meshes: &[Mesh], sorted: bool) -> (RgbaImage, DrawOrder) {
    let mut renderer = common::renderer();
    renderer.use_front_to_back_draws(sorted);
    let mut frame = common::front_view(128, 128, Vec3::new(0.3, 0.4, 1.0));
    for (i, mesh) in meshes.iter().enumerate() {
        let colour = [
            0.2 + 0.6 * (i % 2) as f32,
            0.3 + 0.1 * i as f32,
            0.8 - 0.5 * (i % 2) as f32,
        ];
        let material = MaterialDesc {
            base_color: colour,
            ..MaterialDesc::default()
        };
        let mesh = renderer.upload_mesh(mesh).expect("mesh");
        let material = renderer.upload_material(&material).expect("material");
        frame.draws.push(relief::Draw::new(mesh, material));
    }
    let image = renderer.render(&frame).expect("render");
    let order = renderer.last_frame_path().expect("a path").draw_order;
    common::finish(renderer);
    (image, order)
}

#[test]
fn panels_given_far_to_near_are_drawn_nearest_first_with_the_same_pixels() {
    // Eight panels, each its own draw, the farthest first, each overlapping the last.
    let meshes: Vec<Mesh> = (0..8)
        .map(|i| {
            let shift = 0.1 * i as f32;
            mesh(&[(
                (-0.9 + shift, 0.3 + shift, -0.7, 0.7),
                -1.0 + 0.25 * i as f32,
            )])
        })
        .collect();
    let (sorted, order) = render(&meshes, true);
    let (given, off) = render(&meshes, false);
    assert_eq!(order, DrawOrder::FrontToBack);
    assert_eq!(off, DrawOrder::AsGivenSortingOff);
    let background = given.get_pixel(0, 0);
    let covered = given.pixels().filter(|&p| p != background).count();
    assert!(covered > 128 * 128 / 4, "{covered} px covered");
    assert_eq!(
        common::differing_pixels(&sorted, &given),
        0,
        "the order changed the picture"
    );
}

#[test]
fn draws_that_may_tie_keep_the_frames_order() {
    // The first draw is a panel at z = 0; the second lays another panel over it at the same
    // depth and has a part nearer the eye beside it, so it starts nearer. Nearest first would
    // put it first and let it win the tie where the panels overlap.
    let meshes = [
        mesh(&[((-0.8, 0.4, -0.6, 0.6), 0.0)]),
        mesh(&[((-0.4, 0.8, -0.4, 0.4), 0.0), ((0.85, 0.95, 0.7, 0.8), 0.5)]),
    ];
    let (kept, order) = render(&meshes, true);
    let (given, _) = render(&meshes, false);
    assert_eq!(order, DrawOrder::AsGivenOverlapping);
    assert_eq!(common::differing_pixels(&kept, &given), 0);
    // The tie is real: the panels in the other order give another picture.
    let (swapped, _) = render(&[meshes[1].clone(), meshes[0].clone()], false);
    assert!(
        common::differing_pixels(&swapped, &given) > 500,
        "the panels never tie"
    );
}

#[test]
fn each_draw_reads_its_own_record() {
    // Each draw binds the draw buffer at its own record's offset: two cubes placed apart and
    // tinted apart must each be drawn where and as its record says (read at one record,
    // both would be the first, in its place and colour).
    let mut renderer = common::renderer();
    let scene = relief::default_scene().expect("default scene");
    let mesh = renderer.upload_mesh(&scene.mesh).expect("mesh");
    let tinted = |rgb| relief::MaterialDesc {
        base_color: rgb,
        ..scene.materials[0].clone()
    };
    let red = renderer
        .upload_material(&tinted([1.0, 0.1, 0.1]))
        .expect("red");
    let green = renderer
        .upload_material(&tinted([0.1, 1.0, 0.1]))
        .expect("green");
    let (min, max) = scene.mesh.bounds();
    let shift = Vec3::new(1.5, 0.0, 0.0);
    let mut frame = relief::FrameDesc::framing_bounds((min - shift, max + shift), 128, 64);
    frame.camera.eye = frame.camera.target + Vec3::new(0.0, 0.5, 6.0);
    let placed = |material, x: f64| relief::Draw {
        model: relief::glam::DMat4::from_translation(relief::glam::DVec3::new(x, 0.0, 0.0)),
        ..relief::Draw::new(mesh, material)
    };
    frame.draws = vec![placed(red, -1.5), placed(green, 1.5)];
    let image = renderer.render(&frame).expect("render");
    let count = |left: bool, hue: fn(&image::Rgba<u8>) -> bool| {
        image
            .enumerate_pixels()
            .filter(|(x, _, p)| (*x < 64) == left && hue(p))
            .count()
    };
    let reddish = |p: &image::Rgba<u8>| i32::from(p[0]) > i32::from(p[1]) + 30;
    let greenish = |p: &image::Rgba<u8>| i32::from(p[1]) > i32::from(p[0]) + 30;
    let (red_left, green_right) = (count(true, reddish), count(false, greenish));
    assert!(
        red_left > 200 && green_right > 200,
        "red on the left: {red_left} pixels, green on the right: {green_right}"
    );
    assert_eq!((count(true, greenish), count(false, reddish)), (0, 0));
    common::finish(renderer);
}
