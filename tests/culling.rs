//! Culling the inward faces of closed pieces: a draw of a mesh's part (an OBJ material's
//! index range) made of whole closed pieces is culled as a closed mesh is, and a mesh whose
//! pieces are wound opposite ways (a part turned inside out) is not culled one way, with
//! the pixels of the frame drawn double-sided either way. Validation on, as everywhere.

mod common;

use relief::{scene::Vertex, Draw, Faces, FrameDesc, Measure, Mesh};

/// The default cube and a half-size copy beside it, wound the same way or turned inside out
/// (its triangles reversed, its normals kept: a mirrored part exported without flipping).
fn two_cubes(second_inside_out: bool) -> Mesh {
    let cube = relief::default_scene().expect("default scene").mesh;
    let mut two = cube.clone();
    let offset = two.vertices.len() as u32;
    two.vertices.extend(cube.vertices.iter().map(|v| Vertex {
        position: [
            v.position[0] * 0.5 + 1.6,
            v.position[1] * 0.5,
            v.position[2] * 0.5,
        ],
        ..*v
    }));
    for t in cube.indices.chunks_exact(3) {
        let t = match second_inside_out {
            false => [t[0], t[1], t[2]],
            true => [t[0], t[2], t[1]],
        };
        two.indices.extend(t.map(|i| i + offset));
    }
    two
}

#[test]
fn closed_parts_are_culled_and_pieces_wound_both_ways_are_not() {
    let mut renderer = common::renderer();
    let scene = relief::default_scene().expect("default scene");
    let material = renderer
        .upload_material(&scene.materials[0])
        .expect("material");
    for inside_out in [false, true] {
        let mesh = two_cubes(inside_out);
        let handle = renderer.upload_mesh(&mesh).expect("mesh");
        let half = mesh.indices.len() as u32 / 2;
        let whole = FrameDesc {
            draws: vec![Draw::new(handle, material)],
            ..FrameDesc::framing(&mesh, 128, 72)
        };
        let mut parts = whole.clone();
        parts.draws = [0..half, half..2 * half]
            .map(|range| Draw {
                indices: Some(range),
                ..Draw::new(handle, material)
            })
            .to_vec();
        for (frame, what) in [(&whole, "whole"), (&parts, "parts")] {
            renderer.use_closed_mesh_culling(true);
            let culled = renderer.render(frame).expect("culled");
            let path = renderer.last_frame_path().expect("a path").clone();
            renderer.use_closed_mesh_culling(false);
            let double_sided = renderer.render(frame).expect("double-sided");
            let expected = match (inside_out, what) {
                (true, "whole") => Faces::BothOpen,
                _ => Faces::InwardCulled,
            };
            assert!(
                path.draws.iter().all(|d| d.faces == expected),
                "inside out {inside_out}, {what}: {path}"
            );
            let background = image::Rgba(frame.background);
            let drawn = culled.pixels().filter(|p| **p != background).count();
            assert!(drawn > 128 * 72 / 10, "{what}: {drawn} pixels drawn");
            assert!(
                culled == double_sided,
                "inside out {inside_out}, {what}: culling changed the picture"
            );
        }
    }
    common::finish(renderer);
}

#[test]
fn materials_sharing_a_texture_outlive_each_other() {
    // Two materials with the same maps hold one image: destroying the first leaves the
    // second drawing what it drew, and destroying both frees it (validation reports any
    // image left at teardown, or one used after it was destroyed).
    let mut renderer = common::renderer();
    let scene = relief::default_scene().expect("default scene");
    let prepared = scene.materials[0].prepare().expect("prepare");
    let (meshes, materials) = renderer
        .upload_scene(&[&scene.mesh], &[&prepared, &prepared])
        .expect("upload");
    let frame = |material| FrameDesc {
        draws: vec![Draw::new(meshes[0], material)],
        ..FrameDesc::framing(&scene.mesh, 64, 48)
    };
    let before = renderer.render(&frame(materials[1])).expect("render");
    assert_eq!(
        before,
        renderer.render(&frame(materials[0])).expect("render")
    );
    renderer.destroy_material(materials[0]).expect("destroy");
    let after = renderer.render(&frame(materials[1])).expect("render");
    assert!(before == after, "the shared texture changed");
    renderer.destroy_material(materials[1]).expect("destroy");
    common::finish(renderer);
}
