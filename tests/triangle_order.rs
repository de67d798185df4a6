//! The loader's triangle order: a mesh whose overdraw meshoptimizer's order cuts (many small
//! boxes) is put in that order, and renders the same pixels as in the file's order (its
//! boxes never meet at one depth, so no fragment wins by order alone); a mesh whose overdraw
//! it does not cut (one box) keeps the file's order. Validation on, as everywhere.

mod common;

use std::{fmt::Write as _, path::Path};

use image::RgbaImage;
use relief::{
    scene::{load_model, Model, ModelOptions, TriangleOrder, OVERDRAW_KEPT_AT_MOST},
    Draw, FrameDesc,
};

/// `count` small boxes, open at the top, scattered through a cube of side 2 (a fixed
/// pseudo-random sequence), as one OBJ mesh with normals and UVs.
fn boxes_obj(count: usize) -> String {
    let mut seed = 0x2545_f491_u64;
    let mut next = move || {
        seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
        ((seed >> 33) as f64 / (1u64 << 31) as f64) as f32
    };
    let mut text = String::new();
    let mut corners = 0;
    for _ in 0..count {
        let centre = [next() * 2.0 - 1.0, next() * 2.0 - 1.0, next() * 2.0 - 1.0];
        let half = 0.05 + 0.1 * next();
        for axis in 0..3 {
            for sign in [-1.0f32, 1.0] {
                if axis == 1 && sign > 0.0 {
                    continue; // open at the top
                }
                let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
                for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                    let mut p = centre;
                    p[axis] += sign * half;
                    p[u] += a * half;
                    p[v] += b * half;
                    let mut n = [0.0; 3];
                    n[axis] = sign;
                    let _ = writeln!(text, "v {} {} {}", p[0], p[1], p[2]);
                    let _ = writeln!(text, "vn {} {} {}", n[0], n[1], n[2]);
                    let _ = writeln!(text, "vt {} {}", (a + 1.0) / 2.0, (b + 1.0) / 2.0);
                }
                let k = corners + 1;
                // Outward: counter-clockwise seen from the side the normal points to.
                let quad = if sign > 0.0 {
                    [k, k + 1, k + 2, k + 3]
                } else {
                    [k, k + 3, k + 2, k + 1]
                };
                let _ = writeln!(
                    text,
                    "f {0}/{0}/{0} {1}/{1}/{1} {2}/{2}/{2} {3}/{3}/{3}",
                    quad[0], quad[1], quad[2], quad[3]
                );
                corners += 4;
            }
        }
    }
    text
}

fn load(path: &Path, triangle_order: TriangleOrder) -> Model {
    let options = ModelOptions {
        triangle_order,
        ..ModelOptions::default()
    };
    load_model(path, &options).expect("the boxes load")
}

fn render(model: &Model) -> RgbaImage {
    render_with(model, |_| {})
}

/// As [`render`] (which draws as the renderer does by default), with the renderer set up
/// by `configure` first.
fn render_with(model: &Model, configure: impl FnOnce(&mut relief::Renderer)) -> RgbaImage {
    let mut renderer = common::renderer();
    configure(&mut renderer);
    let meshes: Vec<&relief::Mesh> = model.meshes.iter().collect();
    let materials: Vec<relief::PreparedMaterial> = model
        .materials
        .iter()
        .map(|m| m.prepare().expect("material"))
        .collect();
    let materials: Vec<&relief::PreparedMaterial> = materials.iter().collect();
    let (meshes, materials) = renderer.upload_scene(&meshes, &materials).expect("upload");
    let frame = FrameDesc {
        draws: Draw::for_model(model, &meshes, &materials),
        ..FrameDesc::framing_bounds(model.bounds(), 192, 192)
    };
    let image = renderer.render(&frame).expect("render");
    common::finish(renderer);
    image
}

#[test]
fn many_layers_are_put_in_overdraw_order_and_render_the_same_pixels() {
    let dir = common::scratch_dir("triangle_order", "boxes");
    let path = dir.join("boxes.obj");
    std::fs::write(&path, boxes_obj(300)).expect("writing the OBJ");
    let file = load(&path, TriangleOrder::File);
    let auto = load(&path, TriangleOrder::Auto);
    let done = load(&path, TriangleOrder::File).order_for_overdraw(TriangleOrder::Auto);
    assert!(
        done.len() == 1 && done[0].kept,
        "{done:?}: the boxes' overdraw must be cut"
    );
    assert!(done[0].overdraw_after <= OVERDRAW_KEPT_AT_MOST * done[0].overdraw_before);
    assert!(load(&path, TriangleOrder::File)
        .order_for_overdraw(TriangleOrder::File)
        .is_empty());
    // The order changed, and it is the forced overdraw order.
    assert_ne!(file.meshes[0].indices, auto.meshes[0].indices);
    assert_eq!(
        auto.meshes[0].indices,
        load(&path, TriangleOrder::Overdraw).meshes[0].indices
    );
    let (before, after) = (render(&file), render(&auto));
    let background = before.get_pixel(0, 0);
    let covered = before.pixels().filter(|&p| p != background).count();
    let pixels = (before.width() * before.height()) as usize;
    assert!(covered > pixels / 4, "{covered} of {pixels} px covered");
    let differing = common::differing_pixels(&before, &after);
    assert_eq!(differing, 0, "{differing} px differ between the two orders");
}

#[test]
fn few_layers_keep_the_files_order() {
    let dir = common::scratch_dir("triangle_order", "one-box");
    let path = dir.join("one-box.obj");
    std::fs::write(&path, boxes_obj(1)).expect("writing the OBJ");
    let file = load(&path, TriangleOrder::File);
    let auto = load(&path, TriangleOrder::Auto);
    let done = load(&path, TriangleOrder::File).order_for_overdraw(TriangleOrder::Auto);
    assert!(done.len() == 1 && !done[0].kept, "{done:?}");
    assert_eq!(file.meshes[0].indices, auto.meshes[0].indices);
    assert_ne!(
        file.meshes[0].indices,
        load(&path, TriangleOrder::Overdraw).meshes[0].indices,
        "the forced order must differ, or this test shows nothing"
    );
}

/// With `use_fronts_first`, an open mesh's opaque draw goes as two, the faces towards the
/// camera first: the open boxes (whose insides show through their open tops) render the
/// same pixels as in one draw culling nothing.
#[cfg(feature = "measure")]
#[test]
fn an_open_mesh_drawn_front_faces_first_renders_the_same_pixels() {
    use relief::Measure as _;
    let dir = common::scratch_dir("triangle_order", "fronts-first");
    let path = dir.join("boxes.obj");
    std::fs::write(&path, boxes_obj(60)).expect("writing the OBJ");
    let model = load(&path, TriangleOrder::File);
    assert!(
        model.meshes[0].closed_winding().is_none(),
        "the boxes must be open"
    );
    let split = render_with(&model, |renderer| renderer.use_fronts_first(true));
    let one = render(&model);
    let background = one.get_pixel(0, 0);
    let covered = one.pixels().filter(|&p| p != background).count();
    assert!(covered > 2000, "{covered} px covered");
    let differing = common::differing_pixels(&split, &one);
    assert_eq!(differing, 0, "{differing} px differ");
}
