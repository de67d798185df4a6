//! glTF 2.0 scenes: each file is written by the test (hand-built JSON, buffers as data URIs
//! or a `.glb`), loaded as a user's file is, and rendered with validation on where the point
//! is what reaches the screen.

mod common;
#[path = "common/gltf_writer.rs"]
mod gltf_writer;

use std::path::{Path, PathBuf};

use glam::{DMat4, DVec3, Vec3};
use gltf_writer::{Writer, FLOAT, UNSIGNED_BYTE, UNSIGNED_INT, UNSIGNED_SHORT};
use image::{Rgba, RgbaImage};
use relief::scene::{load_model, Model, ModelOptions};
use serde_json::{json, Value};

fn scratch(name: &str) -> PathBuf {
    common::scratch_dir("gltf", name)
}

fn save(dir: &Path, name: &str, contents: impl AsRef<[u8]>) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, contents).expect("write fixture");
    path
}

/// The file read for Blinn-Phong, as the lesson shades: most tests here are of what the
/// loader reads, seen under the lesson's model (`Shading::Auto`, the default, is PBR for glTF).
fn load(path: &Path) -> Model {
    let options = ModelOptions {
        shading: relief::scene::Shading::BlinnPhong,
        ..ModelOptions::default()
    };
    match load_model(path, &options) {
        Ok(model) => model,
        Err(e) => panic!("loading {}: {e}", path.display()),
    }
}

/// Renders every draw of the model with validation on.
fn render(model: &Model, frame: relief::FrameDesc) -> RgbaImage {
    let mut renderer = common::renderer();
    let prepared: Vec<_> = model
        .materials
        .iter()
        .map(|m| m.prepare().expect("textures"))
        .collect();
    let meshes: Vec<&relief::Mesh> = model.meshes.iter().collect();
    let (meshes, materials) = renderer
        .upload_scene(&meshes, &prepared.iter().collect::<Vec<_>>())
        .expect("upload");
    let image = renderer
        .render(&relief::FrameDesc {
            draws: relief::Draw::for_model(model, &meshes, &materials),
            ..frame
        })
        .expect("render");
    common::finish(renderer);
    image
}

fn data_uri_png(image: &RgbaImage) -> String {
    use base64::Engine as _;
    format!(
        "data:image/png;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(gltf_writer::png(image))
    )
}

/// A constant tangent-space normal map.
fn flat_map(n: Vec3) -> RgbaImage {
    let n = n.normalize();
    let c = |v: f32| ((v * 0.5 + 0.5) * 255.0).round() as u8;
    RgbaImage::from_pixel(8, 8, Rgba([c(n.x), c(n.y), c(n.z), 255]))
}

/// A hemispherical bump filling the map: lit from one side, that side is brighter.
fn bump_map(size: u32) -> RgbaImage {
    RgbaImage::from_fn(size, size, |x, y| {
        let u = (x as f32 + 0.5) / size as f32 * 2.0 - 1.0;
        // Rows run down the image; +V (green) is up.
        let v = 1.0 - (y as f32 + 0.5) / size as f32 * 2.0;
        let n = Vec3::new(u * 0.6, v * 0.6, 1.0).normalize();
        let c = |v: f32| ((v * 0.5 + 0.5) * 255.0).round() as u8;
        Rgba([c(n.x), c(n.y), c(n.z), 255])
    })
}

/// The quad [-1,1]² at z = 0 facing +Z as four vertices, UVs in glTF's convention (v down).
const QUAD_POSITIONS: [[f32; 3]; 4] = [
    [-1.0, -1.0, 0.0],
    [1.0, -1.0, 0.0],
    [1.0, 1.0, 0.0],
    [-1.0, 1.0, 0.0],
];
const QUAD_UVS: [[f32; 2]; 4] = [[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]];
const QUAD_NORMALS: [[f32; 3]; 4] = [[0.0, 0.0, 1.0]; 4];

/// A file with one node drawing one primitive, and the given materials, textures, images.
fn one_primitive(primitive: Value, materials: Value, textures: Value, images: Value) -> Value {
    json!({
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0 }],
        "meshes": [{ "primitives": [primitive] }],
        "materials": materials,
        "textures": textures,
        "images": images,
    })
}

/// A material with a normal map (image 0) read from `tex_coord`, white albedo, single-sided.
fn normal_mapped(tex_coord: u32) -> (Value, Value) {
    (
        json!([{ "normalTexture": { "index": 0, "texCoord": tex_coord } }]),
        json!([{ "source": 0 }]),
    )
}

fn front(light: Vec3) -> relief::FrameDesc {
    common::front_view(64, 64, light)
}

fn mean_brightness(image: &RgbaImage, xs: std::ops::Range<u32>) -> f64 {
    mean_in(image, xs, 8..56)
}

fn mean_in(image: &RgbaImage, xs: std::ops::Range<u32>, ys: std::ops::Range<u32>) -> f64 {
    let mut sum = 0.0;
    let mut count = 0.0;
    for y in ys {
        for x in xs.clone() {
            sum += f64::from(image.get_pixel(x, y)[1]);
            count += 1.0;
        }
    }
    sum / count
}

#[test]
fn the_default_cube_as_obj_and_as_glb_renders_the_same_image() {
    let glb = load(Path::new("assets/cube.glb"));
    let mut obj = Model::from(relief::default_scene().expect("default scene"));
    assert_eq!(glb.meshes[0].vertices.len(), obj.meshes[0].vertices.len());
    // glTF has no Blinn-Phong specular: relief shades its materials with the defaults, so
    // the OBJ's Ks and Ns are set to those for the comparison.
    for material in &mut obj.materials {
        material.specular = relief::MaterialDesc::default().specular;
        material.shininess = relief::MaterialDesc::default().shininess;
    }
    let (min, max) = obj.bounds();
    assert_eq!((min, max), glb.bounds());
    let frame = relief::FrameDesc::framing_bounds((min, max), 128, 128);
    let from_obj = render(&obj, frame.clone());
    let from_glb = render(&glb, frame);
    let differing = common::differing_pixels(&from_obj, &from_glb);
    assert_eq!(
        differing, 0,
        "{differing} pixels differ between the OBJ and the glb"
    );
}

#[test]
fn the_committed_cube_glb_is_what_the_generator_writes() {
    // The generator writes the glb from the OBJ beside it: regenerate into a scratch
    // folder and compare bytes, so that the two cannot drift apart.
    let dir = scratch("generator");
    for name in [
        "cube.obj",
        "cube.mtl",
        "bricks-albedo.png",
        "bricks-normal.png",
    ] {
        std::fs::copy(Path::new("assets").join(name), dir.join(name)).expect("copy asset");
    }
    let written = std::process::Command::new(env!("CARGO"))
        .args(["run", "-q", "--example", "make_default_scene", "--"])
        .arg(&dir)
        .status()
        .expect("run the generator");
    assert!(written.success());
    assert_eq!(
        std::fs::read(dir.join("cube.glb")).expect("generated"),
        std::fs::read("assets/cube.glb").expect("committed"),
        "assets/cube.glb is stale: run cargo run --example make_default_scene"
    );
}

/// The mirrored-UV island of failure-modes.md row 1, with supplied tangents: the right half
/// mirrors U, so its tangent points along −X with w = −1. A bump lit from +Y must look the
/// same on both halves.
fn mirrored_quads(tangent_w_right: f32, with_tangents: bool) -> Value {
    let mut w = Writer::default();
    // Left half x ∈ [-1, 0] with u = x + 1; right half x ∈ [0, 1] with u = 1 − x.
    let positions = [
        [-1.0, -1.0, 0.0],
        [0.0, -1.0, 0.0],
        [0.0, 1.0, 0.0],
        [-1.0, 1.0, 0.0],
        [0.0, -1.0, 0.0],
        [1.0, -1.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ];
    let uvs = [
        [0.0, 1.0],
        [1.0, 1.0],
        [1.0, 0.0],
        [0.0, 0.0],
        [1.0, 1.0],
        [0.0, 1.0],
        [0.0, 0.0],
        [1.0, 0.0],
    ];
    let tangents: Vec<[f32; 4]> = (0..8)
        .map(|i| {
            if i < 4 {
                [1.0, 0.0, 0.0, 1.0]
            } else {
                [-1.0, 0.0, 0.0, tangent_w_right]
            }
        })
        .collect();
    let mut attributes = json!({
        "POSITION": w.floats(&positions),
        "NORMAL": w.floats(&[[0.0f32, 0.0, 1.0]; 8]),
        "TEXCOORD_0": w.floats(&uvs),
    });
    if with_tangents {
        attributes["TANGENT"] = json!(w.floats(&tangents));
    }
    let primitive = json!({
        "attributes": attributes,
        "indices": w.indices(&[0, 1, 2, 0, 2, 3, 4, 5, 6, 4, 6, 7], UNSIGNED_SHORT),
        "material": 0,
    });
    let (materials, textures) = normal_mapped(0);
    let images = json!([{ "uri": data_uri_png(&bump_map(32)) }]);
    json!({"gltf": w.gltf(one_primitive(primitive, materials, textures, images))})
}

#[test]
fn supplied_tangents_are_used_as_given_on_a_mirrored_island() {
    let dir = scratch("mirrored");
    let write = |name: &str, root: Value| save(&dir, name, root["gltf"].as_str().expect("text"));
    let supplied = load(&write("supplied.gltf", mirrored_quads(-1.0, true)));
    // Used as given: the loaded vertices carry exactly the file's tangents.
    let right: Vec<[f32; 4]> = supplied.meshes[0].vertices[4..]
        .iter()
        .map(|v| v.tangent)
        .collect();
    assert!(
        right.iter().all(|t| *t == [-1.0, 0.0, 0.0, -1.0]),
        "{right:?}"
    );
    let light = Vec3::new(0.0, 0.7, 0.7);
    // The upper half of each bump, which faces the light.
    let upper = |image: &RgbaImage| (mean_in(image, 8..30, 8..30), mean_in(image, 34..56, 8..30));
    let (left, right) = upper(&render(&supplied, front(light)));
    assert!(
        (left - right).abs() < 1.0,
        "halves differ: {left:.1} against {right:.1}"
    );
    // The handedness dropped (w = +1 on the mirrored half) turns its bump upside down.
    let dropped = render(
        &load(&write("dropped.gltf", mirrored_quads(1.0, true))),
        front(light),
    );
    let (left, right) = upper(&dropped);
    assert!(
        (left - right).abs() > 5.0,
        "w = +1 should differ: {left:.1} against {right:.1}"
    );
}

/// A quad whose supplied tangent points along +Y (MikkTSpace's would be +X), with a map that
/// tilts every normal towards the tangent: lit from +Y, the supplied frame is brighter.
#[test]
fn supplied_tangents_that_differ_from_mikktspace_win_over_regenerated_ones() {
    let dir = scratch("tangents");
    let file = |with_tangents: bool| {
        let mut w = Writer::default();
        let mut attributes = json!({
            "POSITION": w.floats(&QUAD_POSITIONS),
            "NORMAL": w.floats(&QUAD_NORMALS),
            "TEXCOORD_0": w.floats(&QUAD_UVS),
        });
        if with_tangents {
            attributes["TANGENT"] = json!(w.floats(&[[0.0f32, 1.0, 0.0, 1.0]; 4]));
        }
        let primitive = json!({
            "attributes": attributes,
            "indices": w.indices(&[0, 1, 2, 0, 2, 3], UNSIGNED_INT),
            "material": 0,
        });
        let (materials, textures) = normal_mapped(0);
        let images = json!([{ "uri": data_uri_png(&flat_map(Vec3::new(0.6, 0.0, 0.8))) }]);
        w.gltf(one_primitive(primitive, materials, textures, images))
    };
    let supplied = load(&save(&dir, "supplied.gltf", file(true)));
    let generated = load(&save(&dir, "generated.gltf", file(false)));
    assert!(supplied.meshes[0]
        .vertices
        .iter()
        .all(|v| v.tangent == [0.0, 1.0, 0.0, 1.0]));
    assert!(generated.meshes[0]
        .vertices
        .iter()
        .all(|v| (v.tangent[0] - 1.0).abs() < 1e-6));
    let light = Vec3::new(0.0, 0.6, 0.8);
    let with_supplied = mean_brightness(&render(&supplied, front(light)), 8..56);
    let regenerated = mean_brightness(&render(&generated, front(light)), 8..56);
    // N·L: 0.6·0.6 + 0.8·0.8 = 1.0 with the supplied frame, 0.8·0.8 = 0.64 with MikkTSpace's.
    assert!(
        with_supplied > regenerated + 30.0,
        "supplied {with_supplied:.1}, regenerated {regenerated:.1}"
    );
}

/// A normal map on TEXCOORD_1 (TEXCOORD_0 all zero) renders as the same map on TEXCOORD_0.
#[test]
fn a_normal_map_on_the_second_uv_set_reaches_the_shader() {
    let dir = scratch("texcoord1");
    let file = |set: u32| {
        let mut w = Writer::default();
        let zeros = [[0.0f32, 0.0]; 4];
        let (first, second) = if set == 1 {
            (zeros, QUAD_UVS)
        } else {
            (QUAD_UVS, zeros)
        };
        let primitive = json!({
            "attributes": {
                "POSITION": w.floats(&QUAD_POSITIONS),
                "NORMAL": w.floats(&QUAD_NORMALS),
                "TEXCOORD_0": w.floats(&first),
                "TEXCOORD_1": w.floats(&second),
            },
            "indices": w.indices(&[0, 1, 2, 0, 2, 3], UNSIGNED_INT),
            "material": 0,
        });
        let (materials, textures) = normal_mapped(set);
        let images = json!([{ "uri": data_uri_png(&bump_map(32)) }]);
        w.gltf(one_primitive(primitive, materials, textures, images))
    };
    let light = Vec3::new(0.5, 0.5, 0.7);
    let second = render(&load(&save(&dir, "second.gltf", file(1))), front(light));
    let first = render(&load(&save(&dir, "first.gltf", file(0))), front(light));
    assert!(
        first == second,
        "TEXCOORD_1 renders differently from TEXCOORD_0"
    );
    // And the map shows: the bump's lit side is brighter than its far side.
    assert!(mean_brightness(&second, 36..56) > mean_brightness(&second, 8..28) + 10.0);
}

/// Strips, fans, and u8, u16 or no indices give the same single-sided quad as a list.
#[test]
fn strips_fans_and_every_index_type_draw_the_same_quad() {
    let dir = scratch("topology");
    let file = |mode: u32, order: &[u32], component: Option<u32>| {
        let mut w = Writer::default();
        let (positions, indices): (Vec<[f32; 3]>, Option<usize>) = match component {
            Some(component) => (QUAD_POSITIONS.to_vec(), Some(w.indices(order, component))),
            // No indices: the vertices in drawing order.
            None => (
                order.iter().map(|&i| QUAD_POSITIONS[i as usize]).collect(),
                None,
            ),
        };
        let mut primitive = json!({
            "attributes": { "POSITION": w.floats(&positions) },
            "mode": mode,
        });
        if let Some(indices) = indices {
            primitive["indices"] = json!(indices);
        }
        w.gltf(one_primitive(
            primitive,
            json!([{ "doubleSided": false }]),
            json!([]),
            json!([]),
        ))
    };
    let light = Vec3::new(0.0, 0.0, 1.0);
    let list = render(
        &load(&save(
            &dir,
            "list.gltf",
            file(4, &[0, 1, 2, 0, 2, 3], Some(UNSIGNED_INT)),
        )),
        front(light),
    );
    // The quad covers the middle of the frame and nothing else.
    assert!(list.get_pixel(32, 32)[1] > 100);
    assert_eq!(list.get_pixel(1, 1)[1], 0);
    let variants = [
        ("strip.gltf", 5, vec![0, 1, 3, 2], Some(UNSIGNED_SHORT)),
        ("fan.gltf", 6, vec![0, 1, 2, 3], Some(UNSIGNED_BYTE)),
        ("u8.gltf", 4, vec![0, 1, 2, 0, 2, 3], Some(UNSIGNED_BYTE)),
        ("unindexed.gltf", 4, vec![0, 1, 2, 0, 2, 3], None),
    ];
    for (name, mode, order, component) in variants {
        let image = render(
            &load(&save(&dir, name, file(mode, &order, component))),
            front(light),
        );
        assert!(
            image == list,
            "{name} draws a different picture from the list"
        );
    }
}

#[test]
fn sparse_accessors_override_their_base_values() {
    let dir = scratch("sparse");
    let mut w = Writer::default();
    // Base positions with vertex 2 wrong; the sparse part puts it back at (1, 1, 0).
    let mut base = QUAD_POSITIONS;
    base[2] = [5.0, 5.0, 5.0];
    let position = w.floats(&base);
    let indices_view = w.view(&[2u8]);
    let values_view = w.view(&[1.0f32, 1.0, 0.0].map(f32::to_le_bytes).concat());
    w.accessors[position]["sparse"] = json!({
        "count": 1,
        "indices": { "bufferView": indices_view, "componentType": UNSIGNED_BYTE },
        "values": { "bufferView": values_view },
    });
    // A sparse-only accessor (no bufferView: zeros) for TEXCOORD_0, with vertex 1 set.
    let uv_indices = w.view(&1u16.to_le_bytes());
    let uv_values = w.view(&[0.5f32, 0.25].map(f32::to_le_bytes).concat());
    w.accessors.push(json!({
        "componentType": FLOAT, "type": "VEC2", "count": 4,
        "sparse": {
            "count": 1,
            "indices": { "bufferView": uv_indices, "componentType": UNSIGNED_SHORT },
            "values": { "bufferView": uv_values },
        },
    }));
    let uv = w.accessors.len() - 1;
    let primitive = json!({
        "attributes": { "POSITION": position, "NORMAL": w.floats(&QUAD_NORMALS), "TEXCOORD_0": uv },
        "indices": w.indices(&[0, 1, 2, 0, 2, 3], UNSIGNED_INT),
    });
    let model = load(&save(
        &dir,
        "sparse.gltf",
        w.gltf(one_primitive(primitive, json!([]), json!([]), json!([]))),
    ));
    let mesh = &model.meshes[0];
    let positions: Vec<[f32; 3]> = mesh.vertices.iter().map(|v| v.position).collect();
    assert_eq!(positions, QUAD_POSITIONS);
    let uvs: Vec<[f32; 2]> = mesh.vertices.iter().map(|v| v.uv).collect();
    // glTF's v down becomes relief's v up.
    assert_eq!(uvs, [[0.0, 1.0], [0.5, 0.75], [0.0, 1.0], [0.0, 1.0]]);
}

#[test]
fn without_normals_faces_are_flat_and_supplied_tangents_are_ignored() {
    let dir = scratch("no-normals");
    let mut w = Writer::default();
    // A tent: two triangles meeting at a ridge along y, each facing its own way.
    let positions = [
        [-1.0, -1.0, 0.0],
        [0.0, -1.0, 1.0],
        [0.0, 1.0, 1.0],
        [-1.0, 1.0, 0.0],
        [1.0, -1.0, 0.0],
        [1.0, 1.0, 0.0],
    ];
    let primitive = json!({
        "attributes": {
            "POSITION": w.floats(&positions),
            "TEXCOORD_0": w.floats(&[[0.0f32, 1.0], [0.5, 1.0], [0.5, 0.0], [0.0, 0.0], [1.0, 1.0], [1.0, 0.0]]),
            // Nonsense tangents: must be ignored when NORMAL is absent.
            "TANGENT": w.floats(&[[0.0f32, 0.0, 1.0, 1.0]; 6]),
        },
        "indices": w.indices(&[0, 1, 2, 0, 2, 3, 1, 4, 5, 1, 5, 2], UNSIGNED_BYTE),
    });
    let model = load(&save(
        &dir,
        "tent.gltf",
        w.gltf(one_primitive(primitive, json!([]), json!([]), json!([]))),
    ));
    let mesh = &model.meshes[0];
    let s = std::f32::consts::FRAC_1_SQRT_2;
    for triangle in mesh.indices.chunks_exact(3) {
        let normals: Vec<Vec3> = triangle
            .iter()
            .map(|&i| Vec3::from(mesh.vertices[i as usize].normal))
            .collect();
        let left = mesh.vertices[triangle[0] as usize].position[0]
            + mesh.vertices[triangle[1] as usize].position[0]
            + mesh.vertices[triangle[2] as usize].position[0]
            < 0.0;
        let want = if left {
            Vec3::new(-s, 0.0, s)
        } else {
            Vec3::new(s, 0.0, s)
        };
        for n in normals {
            assert!(
                (n - want).length() < 1e-5,
                "normal {n} where the face's is {want}"
            );
        }
    }
    for vertex in &mesh.vertices {
        let t = Vec3::from_slice(&vertex.tangent[..3]);
        assert!(
            t.dot(Vec3::from(vertex.normal)).abs() < 1e-5,
            "tangent {t} not in the face"
        );
    }
}

#[test]
fn node_trees_compose_matrices_and_negative_scale_mirrors_cleanly() {
    let dir = scratch("nodes");
    // A quad lit from the right with a map that tilts towards +U: drawn through a node with
    // scale (−1, 1, 1) it must look exactly like the mirrored quad modelled directly.
    let file = |mirror_node: bool| {
        let mut w = Writer::default();
        let (positions, indices): ([[f32; 3]; 4], [u32; 6]) = if mirror_node {
            (QUAD_POSITIONS, [0, 1, 2, 0, 2, 3])
        } else {
            // Mirrored by hand: x negated, winding reversed to keep facing +Z.
            (
                QUAD_POSITIONS.map(|[x, y, z]| [-x, y, z]),
                [0, 2, 1, 0, 3, 2],
            )
        };
        let primitive = json!({
            "attributes": {
                "POSITION": w.floats(&positions),
                "NORMAL": w.floats(&QUAD_NORMALS),
                "TEXCOORD_0": w.floats(&QUAD_UVS),
            },
            "indices": w.indices(&indices, UNSIGNED_INT),
            "material": 0,
        });
        let (materials, textures) = normal_mapped(0);
        let images = json!([{ "uri": data_uri_png(&bump_map(32)) }]);
        let mut root = one_primitive(primitive, materials, textures, images);
        // A parent moving the child back where it started, around a mirror or not.
        root["nodes"] = json!([
            { "children": [1], "translation": [0.0, 0.0, -2.0] },
            if mirror_node {
                json!({ "mesh": 0, "translation": [0.0, 0.0, 2.0], "scale": [-1.0, 1.0, 1.0] })
            } else {
                json!({ "mesh": 0, "translation": [0.0, 0.0, 2.0] })
            },
        ]);
        w.gltf(root)
    };
    let mirrored = load(&save(&dir, "node.gltf", file(true)));
    assert_eq!(mirrored.draws.len(), 1);
    let want = DMat4::from_scale(DVec3::new(-1.0, 1.0, 1.0));
    assert!(
        mirrored.draws[0].model.abs_diff_eq(want, 1e-12),
        "{:?}",
        mirrored.draws[0].model
    );
    let light = Vec3::new(0.6, 0.3, 0.7);
    let by_node = render(&mirrored, front(light));
    let by_hand = render(&load(&save(&dir, "hand.gltf", file(false))), front(light));
    // Single-sided: a wrong winding under the mirror would cull the quad away entirely.
    assert!(by_node.get_pixel(32, 32)[1] > 40);
    let worst = by_node
        .pixels()
        .zip(by_hand.pixels())
        .map(|(a, b)| (0..3).map(|c| a[c].abs_diff(b[c])).max().unwrap_or(0))
        .max()
        .unwrap_or(0);
    assert!(
        worst <= 1,
        "mirrored by the node and by hand differ by up to {worst}"
    );
}

#[test]
fn materials_bring_their_factor_scale_samplers_and_sides() {
    let dir = scratch("materials");
    let mut w = Writer::default();
    let primitive = json!({
        "attributes": {
            "POSITION": w.floats(&QUAD_POSITIONS),
            "NORMAL": w.floats(&QUAD_NORMALS),
            "TEXCOORD_0": w.floats(&QUAD_UVS),
        },
        "indices": w.indices(&[0, 1, 2, 0, 2, 3], UNSIGNED_INT),
        "material": 0,
    });
    let materials = json!([{
        "pbrMetallicRoughness": { "baseColorFactor": [0.2, 0.8, 0.1, 1.0] },
        "normalTexture": { "index": 0, "scale": 0.25 },
        "alphaMode": "MASK",
        "doubleSided": true,
    }]);
    let textures = json!([{ "source": 0, "sampler": 0 }]);
    let mut root = one_primitive(
        primitive,
        materials,
        textures,
        json!([{ "uri": data_uri_png(&bump_map(8)) }]),
    );
    root["samplers"] =
        json!([{ "magFilter": 9728, "minFilter": 9729, "wrapS": 33071, "wrapT": 33648 }]);
    root["extensionsUsed"] = json!(["KHR_materials_clearcoat"]);
    let model = load(&save(&dir, "material.gltf", w.gltf(root)));
    let material = &model.materials[0];
    assert_eq!(material.base_color, [0.2, 0.8, 0.1]);
    assert_eq!(material.normal_scale, 0.25);
    assert!(material.double_sided);
    let sampler = material.normal_sampler;
    use relief::scene::{Filter, Wrap};
    assert_eq!(
        (sampler.wrap_u, sampler.wrap_v),
        (Wrap::ClampToEdge, Wrap::MirroredRepeat)
    );
    assert_eq!(
        (sampler.mag, sampler.min, sampler.mipmap),
        (Filter::Nearest, Filter::Linear, None)
    );
    // MASK is read, with glTF's default cutoff and the factor's alpha.
    assert_eq!(
        material.alpha,
        relief::scene::AlphaMode::Mask { cutoff: 0.5 }
    );
    assert_eq!(material.base_alpha, 1.0);
    assert!(
        !model.warnings.iter().any(|w| w.contains("alphaMode")),
        "{:?}",
        model.warnings
    );
    assert!(
        model
            .warnings
            .iter()
            .any(|w| w.contains("KHR_materials_clearcoat") && w.contains("ignores")),
        "{:?}",
        model.warnings
    );
    // The factor colours a texture-less albedo, linear: green over red over blue.
    let image = render(&model, front(Vec3::Z));
    let centre = image.get_pixel(32, 32);
    assert!(centre[1] > centre[0] && centre[0] > centre[2], "{centre:?}");
    // The scale flattens the bump: less contrast across it than at scale 1 (not a quarter:
    // the tilt is sin(atan(0.25·t)), and the frame is sRGB-encoded).
    let contrast =
        |image: &RgbaImage| mean_brightness(image, 36..56) - mean_brightness(image, 8..28);
    let side_light = front(Vec3::new(0.6, 0.0, 0.8));
    let scaled = contrast(&render(&model, side_light.clone()));
    let mut unscaled = model;
    unscaled.materials[0].normal_scale = 1.0;
    let full = contrast(&render(&unscaled, side_light));
    assert!(
        full > scaled * 1.6 && scaled > 5.0,
        "contrast {scaled:.1} at scale 0.25, {full:.1} at 1"
    );
}

#[test]
fn a_camera_of_the_file_frames_what_it_looks_at() {
    let dir = scratch("camera");
    let mut w = Writer::default();
    let primitive = json!({
        "attributes": { "POSITION": w.floats(&QUAD_POSITIONS), "NORMAL": w.floats(&QUAD_NORMALS) },
        "indices": w.indices(&[0, 1, 2, 0, 2, 3], UNSIGNED_INT),
    });
    let mut root = one_primitive(primitive, json!([]), json!([]), json!([]));
    // Camera 0 at (0, 0, 3) looking down −Z with a 40° field of view (front_view's), and an
    // orthographic camera 1.
    root["nodes"] =
        json!([{ "mesh": 0 }, { "camera": 0, "translation": [0.0, 0.0, 3.0] }, { "camera": 1 }]);
    root["scenes"] = json!([{ "nodes": [0, 1, 2] }]);
    root["cameras"] = json!([
        { "type": "perspective", "perspective": { "yfov": 40f32.to_radians(), "znear": 0.5, "zfar": 10.0, "aspectRatio": 3.0 } },
        { "type": "orthographic", "orthographic": { "xmag": 1.0, "ymag": 1.0, "znear": 0.1, "zfar": 10.0 } },
    ]);
    let path = save(&dir, "camera.gltf", w.gltf(root));
    let model = load(&path);
    let camera = model.cameras[0].clone().expect("perspective camera placed");
    assert_eq!(camera.eye, DVec3::new(0.0, 0.0, 3.0));
    assert!(camera.forward.abs_diff_eq(DVec3::NEG_Z, 1e-12));
    assert!((camera.fov_y_degrees - 40.0).abs() < 1e-4);
    assert!(
        model.cameras[1].is_none(),
        "orthographic cameras are not placed"
    );
    // Through the CLI: --camera 0 gives front_view's picture, whatever the file's aspect.
    let out = |name: &str, extra: &[&str]| {
        let out = dir.join(name);
        let status = std::process::Command::new(env!("CARGO_BIN_EXE_relief"))
            .args(["render", "--validate", "--size", "64x48", "--out"])
            .arg(&out)
            .arg(&path)
            .args(extra)
            .output()
            .expect("run relief");
        (status, out)
    };
    let (run, file_camera) = out("camera.png", &["--camera", "0"]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let (run, by_flags) = out(
        "flags.png",
        &["--eye", "0,0,3", "--target", "0,0,0", "--fov", "40"],
    );
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let a = image::open(file_camera).expect("png").to_rgba8();
    let b = image::open(by_flags).expect("png").to_rgba8();
    assert!(a == b, "--camera 0 and the same view by flags differ");
    for (args, needle) in [
        (&["--camera", "1"][..], "orthographic"),
        (&["--camera", "7"][..], "no camera 7"),
    ] {
        let (run, _) = out("bad.png", args);
        assert!(!run.status.success());
        let line = common::the_error_line(&run);
        assert!(line.contains(needle), "{line}");
    }
}

/// `relief capture` and `relief bench` take a glTF file where they take an OBJ.
#[test]
fn capture_and_bench_take_gltf_files() {
    let dir = scratch("commands");
    let run = |args: &[&str]| {
        let output = std::process::Command::new(env!("CARGO_BIN_EXE_relief"))
            .args(args)
            .output()
            .expect("run relief");
        assert!(
            output.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&output.stderr)
        );
        output
    };
    let pattern = dir.join("%02d.png");
    run(&[
        "capture",
        "assets/cube.glb",
        "--orbit",
        "2",
        "--size",
        "48x48",
        "--quiet",
        "--out",
        pattern.to_str().unwrap(),
    ]);
    let frames: Vec<RgbaImage> = (0..2)
        .map(|i| {
            image::open(dir.join(format!("{i:02}.png")))
                .expect("frame")
                .to_rgba8()
        })
        .collect();
    assert!(frames[0] != frames[1], "an orbit's frames should differ");
    // Bricks in the middle of the frame, not the background.
    assert_ne!(frames[0].get_pixel(24, 24), frames[0].get_pixel(0, 0));
    let bench = run(&[
        "bench",
        "assets/cube.glb",
        "--sizes",
        "32x32",
        "--frames",
        "3",
        "--warmup",
        "1",
    ]);
    let table = String::from_utf8_lossy(&bench.stdout);
    assert!(table.contains("32x32"), "{table}");
}

/// Buffers and images in files beside the model (a percent-encoded name in a subfolder),
/// texture coordinates as normalized u16: the same picture as everything in data URIs.
/// `--scene` picks among the file's scenes.
#[test]
fn external_files_normalized_coordinates_and_scenes() {
    let dir = scratch("external");
    let map = bump_map(16);
    let file = |external: bool| {
        let mut w = Writer::default();
        let uvs: Vec<u8> = QUAD_UVS
            .iter()
            .flatten()
            .flat_map(|&c| ((c * 65535.0).round() as u16).to_le_bytes())
            .collect();
        let texcoords = w.accessor(
            &uvs,
            UNSIGNED_SHORT,
            "VEC2",
            4,
            json!({ "normalized": true }),
        );
        let primitive = json!({
            "attributes": {
                "POSITION": w.floats(&QUAD_POSITIONS),
                "NORMAL": w.floats(&QUAD_NORMALS),
                "TEXCOORD_0": texcoords,
            },
            "indices": w.indices(&[0, 1, 2, 0, 2, 3], UNSIGNED_INT),
            "material": 0,
        });
        let (materials, textures) = normal_mapped(0);
        let image = if external {
            std::fs::create_dir_all(dir.join("maps")).unwrap();
            map.save(dir.join("maps/bump map.png")).unwrap();
            json!({ "uri": "maps/bump%20map.png" })
        } else {
            json!({ "uri": data_uri_png(&map) })
        };
        let mut root = one_primitive(primitive, materials, textures, json!([image]));
        // Scene 1 draws nothing but an empty node; scene 0 is the default.
        root["nodes"] = json!([{ "mesh": 0 }, { "name": "empty" }]);
        root["scenes"] = json!([{ "nodes": [0] }, { "nodes": [1] }]);
        let mut text: Value = serde_json::from_str(&w.gltf(root)).unwrap();
        if external {
            std::fs::write(dir.join("quad.bin"), &w.bin).unwrap();
            text["buffers"][0]["uri"] = json!("quad.bin");
        }
        text.to_string()
    };
    let external = load(&save(&dir, "external.gltf", file(true)));
    let inline = load(&save(&dir, "inline.gltf", file(false)));
    let uv: Vec<[f32; 2]> = external.meshes[0].vertices.iter().map(|v| v.uv).collect();
    assert_eq!(uv, [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]);
    let light = Vec3::new(0.5, 0.5, 0.7);
    assert!(render(&external, front(light)) == render(&inline, front(light)));
    let options = ModelOptions {
        scene: Some(1),
        ..ModelOptions::default()
    };
    let error =
        load_model(&dir.join("external.gltf"), &options).expect_err("scene 1 draws nothing");
    assert!(error.to_string().contains("draws no triangles"), "{error}");
    let options = ModelOptions {
        scene: Some(5),
        ..ModelOptions::default()
    };
    let error = load_model(&dir.join("external.gltf"), &options).expect_err("no scene 5");
    assert!(
        error.to_string().contains("no scene 5 (it has 2)"),
        "{error}"
    );
}

/// A node scaled to zero (glTF's way to hide one) is not drawn, with a warning naming it.
#[test]
fn a_zero_scale_node_is_skipped_with_a_warning() {
    let dir = scratch("zero-scale");
    let mut w = Writer::default();
    let primitive = json!({
        "attributes": { "POSITION": w.floats(&QUAD_POSITIONS) },
        "indices": w.indices(&[0, 1, 2, 0, 2, 3], UNSIGNED_INT),
    });
    let mut root = one_primitive(primitive, json!([]), json!([]), json!([]));
    root["nodes"] = json!([{ "mesh": 0 }, { "mesh": 0, "scale": [0.0, 0.0, 0.0] }]);
    root["scenes"] = json!([{ "nodes": [0, 1] }]);
    let model = load(&save(&dir, "hidden.gltf", w.gltf(root)));
    assert_eq!(model.draws.len(), 1);
    assert!(
        model
            .warnings
            .iter()
            .any(|w| w.contains("nodes[1]") && w.contains("zero scale")),
        "{:?}",
        model.warnings
    );
}

/// `Shading::Pbr` keeps a material's metallic, roughness and emissive factors (the emissive
/// times KHR_materials_emissive_strength); Blinn-Phong drops them and says what it ignores.
#[test]
fn pbr_shading_keeps_the_factors_and_blinn_phong_drops_them() {
    let dir = scratch("pbr-factors");
    let mut w = Writer::default();
    let primitive = json!({
        "attributes": { "POSITION": w.floats(&QUAD_POSITIONS) },
        "material": 0,
    });
    let root = json!({
        "asset": { "version": "2.0" },
        "extensionsUsed": ["KHR_materials_emissive_strength"],
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0 }],
        "meshes": [{ "primitives": [primitive] }],
        "materials": [{
            "pbrMetallicRoughness": { "metallicFactor": 0.25, "roughnessFactor": 0.5 },
            "emissiveFactor": [0.5, 0.25, 0.0],
            "extensions": { "KHR_materials_emissive_strength": { "emissiveStrength": 4.0 } },
        }],
    });
    let path = save(&dir, "factors.gltf", w.gltf(root));
    let pbr = load_model(
        &path,
        &ModelOptions {
            shading: relief::scene::Shading::Pbr,
            ..ModelOptions::default()
        },
    )
    .expect("loads");
    let factors = pbr.materials[0].pbr.expect("PBR factors");
    assert_eq!((factors.metallic, factors.roughness), (0.25, 0.5));
    assert_eq!(factors.emissive, [2.0, 1.0, 0.0]);
    assert!(pbr.warnings.is_empty(), "{:?}", pbr.warnings);
    // glTF is authored for PBR: the default (auto) shades it so.
    let auto = load_model(&path, &ModelOptions::default()).expect("loads");
    assert_eq!(auto.materials[0].pbr, pbr.materials[0].pbr);
    let phong = load(&path);
    assert_eq!(phong.materials[0].pbr, None);
    assert!(
        phong.warnings.iter().any(|w| w.contains("--shading pbr")),
        "{:?}",
        phong.warnings
    );
    // An OBJ read for PBR: the dielectric of its exponent.
    let obj = save(&dir, "quad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    let model = load_model(
        &obj,
        &ModelOptions {
            shading: relief::scene::Shading::Pbr,
            ..ModelOptions::default()
        },
    )
    .expect("loads");
    let factors = model.materials[0].pbr.expect("PBR factors");
    assert_eq!(factors.metallic, 0.0);
    let shininess = model.materials[0].shininess;
    let expected = (2.0 / (shininess + 2.0)).sqrt().sqrt();
    assert!((factors.roughness - expected).abs() < 1e-6, "{factors:?}");
}

/// The quad with normals and both UV sets (the same coordinates), drawn with material 0.
fn quad_with_two_uv_sets(w: &mut Writer) -> Value {
    json!({
        "attributes": {
            "POSITION": w.floats(&QUAD_POSITIONS),
            "NORMAL": w.floats(&QUAD_NORMALS),
            "TEXCOORD_0": w.floats(&QUAD_UVS),
            "TEXCOORD_1": w.floats(&QUAD_UVS),
        },
        "material": 0,
    })
}

/// The metallic-roughness, occlusion and emissive textures arrive with their UV sets,
/// samplers and strength, and shade: the occlusion darkens the ambient light, the emissive
/// map (sRGB) adds its colour. A strength outside [0, 1] is refused.
#[test]
fn pbr_maps_are_read_with_their_uv_sets_samplers_and_strength() {
    let dir = scratch("pbr-maps");
    let mut w = Writer::default();
    let primitive = quad_with_two_uv_sets(&mut w);
    let solid = |rgb: [u8; 3]| {
        data_uri_png(&RgbaImage::from_pixel(
            4,
            4,
            image::Rgba([rgb[0], rgb[1], rgb[2], 255]),
        ))
    };
    let material = |strength: f32| {
        json!([{
            "pbrMetallicRoughness": {
                "metallicFactor": 1.0,
                "metallicRoughnessTexture": { "index": 0, "texCoord": 1 },
            },
            "occlusionTexture": { "index": 1, "strength": strength },
            "emissiveTexture": { "index": 2 },
            "emissiveFactor": [1.0, 1.0, 1.0],
        }])
    };
    let textures = json!([{ "source": 0, "sampler": 0 }, { "source": 1 }, { "source": 2 }]);
    let images = json!([
        { "uri": solid([0, 255, 0]) },
        { "uri": solid([0, 0, 0]) },
        { "uri": solid([64, 0, 0]) },
    ]);
    let mut root = one_primitive(primitive, material(0.5), textures.clone(), images.clone());
    root["asset"] = json!({ "version": "2.0" });
    root["samplers"] = json!([{ "magFilter": 9728, "minFilter": 9728 }]);
    let path = save(&dir, "maps.gltf", w.gltf(root.clone()));
    let pbr = ModelOptions {
        shading: relief::scene::Shading::Pbr,
        ..ModelOptions::default()
    };
    let model = load_model(&path, &pbr).expect("loads");
    let maps = &model.materials[0].pbr_maps;
    let mr = maps
        .metallic_roughness
        .as_ref()
        .expect("metallic-roughness");
    assert_eq!(mr.uv, relief::scene::UvSet::Second);
    assert_eq!(mr.sampler.mag, relief::scene::Filter::Nearest);
    assert_eq!(maps.occlusion_strength, 0.5);
    assert!(maps.occlusion.is_some() && maps.emissive.is_some());
    assert!(model.warnings.is_empty(), "{:?}", model.warnings);
    // No light, an ambient of 1: a white rough dielectric (blue 0: not metal, green 255:
    // roughness 1) reflects all of it, halved by occlusion 1 + 0.5 (0 - 1); the emissive
    // map adds sRGB 64 (linear 0.051) to red. 0.5 is byte 188, 0.551 byte 196.
    let mut frame = front(Vec3::Z);
    frame.lights.clear();
    frame.ambient = Vec3::ONE;
    let image = render(&model, frame);
    let [r, g, b, _] = image.get_pixel(32, 32).0;
    eprintln!("centre {r} {g} {b}");
    assert!(
        (186..=190).contains(&g) && (186..=190).contains(&b),
        "{r} {g} {b}"
    );
    assert!((194..=198).contains(&r), "{r} {g} {b}");
    // Blinn-Phong ignores the maps, and says so; it does not even look for their files.
    let phong = load(&path);
    assert!(phong.warnings.iter().any(|w| w.contains("--shading pbr")));
    let mut missing = root.clone();
    missing["images"][0] = json!({ "uri": "missing.png" });
    let missing = save(&dir, "missing.gltf", w.gltf(missing));
    assert!(load(&missing).materials[0]
        .pbr_maps
        .metallic_roughness
        .is_none());
    let error = load_model(&missing, &pbr)
        .expect_err("a missing map")
        .to_string();
    assert!(error.contains("missing.png is not there"), "{error}");
    root["materials"] = material(1.5);
    let bad = save(&dir, "strength.gltf", w.gltf(root));
    let error = load_model(&bad, &pbr)
        .expect_err("a strength of 1.5")
        .to_string();
    assert!(error.contains("strength 1.5 is outside 0 to 1"), "{error}");
    assert!(error.contains("strength.gltf"), "{error}");
}

/// KHR_texture_transform on every kind of textureInfo: offset, rotation, scale and its
/// texCoord (which overrides the textureInfo's) read; a malformed one refused naming the
/// material, the texture and the field.
#[test]
fn texture_transforms_are_read_and_bad_ones_refused() {
    let dir = scratch("texture-transform");
    let mut w = Writer::default();
    let primitive = quad_with_two_uv_sets(&mut w);
    let transform = json!({ "KHR_texture_transform": {
        "offset": [0.5, 0.25], "rotation": 0.3, "scale": [2.0, 4.0], "texCoord": 1
    } });
    let material = |transform: &Value| {
        json!([{
            "pbrMetallicRoughness": {
                "baseColorTexture": { "index": 0, "extensions": transform },
                "metallicRoughnessTexture": { "index": 0, "extensions": transform },
            },
            "normalTexture": { "index": 0, "extensions": transform },
            "occlusionTexture": { "index": 0, "extensions": transform },
            "emissiveTexture": { "index": 0, "extensions": transform },
        }])
    };
    let image = json!([{ "uri": data_uri_png(&flat_map(Vec3::Z)) }]);
    let mut root = one_primitive(
        primitive,
        material(&transform),
        json!([{ "source": 0 }]),
        image,
    );
    root["asset"] = json!({ "version": "2.0" });
    root["extensionsUsed"] = json!(["KHR_texture_transform"]);
    root["extensionsRequired"] = json!(["KHR_texture_transform"]);
    let path = save(&dir, "transform.gltf", w.gltf(root.clone()));
    let pbr = ModelOptions {
        shading: relief::scene::Shading::Pbr,
        ..ModelOptions::default()
    };
    let model = load_model(&path, &pbr).expect("loads");
    assert!(model.warnings.is_empty(), "{:?}", model.warnings);
    let m = &model.materials[0];
    let want = relief::scene::UvTransform {
        offset: [0.5, 0.25],
        rotation: 0.3,
        scale: [2.0, 4.0],
    };
    let second = relief::scene::UvSet::Second;
    assert_eq!((m.albedo_uv, m.albedo_transform), (second, want));
    assert_eq!((m.normal_uv, m.normal_transform), (second, want));
    for map in [
        &m.pbr_maps.metallic_roughness,
        &m.pbr_maps.occlusion,
        &m.pbr_maps.emissive,
    ] {
        let map = map.as_ref().expect("a map");
        assert_eq!((map.uv, map.transform), (second, want));
    }
    for (bad, needle) in [
        (
            json!({ "KHR_texture_transform": { "scale": [1.0] } }),
            "KHR_texture_transform.scale must be an array of two numbers",
        ),
        (
            json!({ "KHR_texture_transform": { "rotation": "a lot" } }),
            "KHR_texture_transform.rotation must be a finite number",
        ),
        (
            json!({ "KHR_texture_transform": { "texCoord": 2 } }),
            "TEXCOORD_2",
        ),
    ] {
        let mut root = root.clone();
        root["materials"] = material(&bad);
        let path = save(&dir, "bad.gltf", w.gltf(root));
        let error = load_model(&path, &pbr).expect_err("refused").to_string();
        assert!(
            error.contains(needle) && error.contains("bad.gltf") && error.contains("materials[0]"),
            "{error}"
        );
    }
}

/// An alphaCutoff below 0 is refused naming the material (glTF: it must be at least 0).
#[test]
fn an_alpha_cutoff_below_zero_is_refused() {
    let dir = scratch("alpha-cutoff");
    let mut w = Writer::default();
    let primitive = json!({
        "attributes": { "POSITION": w.floats(&QUAD_POSITIONS) },
        "material": 0,
    });
    let material = |cutoff: f32| json!([{ "alphaMode": "MASK", "alphaCutoff": cutoff }]);
    let mut root = one_primitive(primitive, material(-0.25), json!([]), json!([]));
    root["asset"] = json!({ "version": "2.0" });
    let path = save(&dir, "cutoff.gltf", w.gltf(root.clone()));
    let error = load_model(&path, &ModelOptions::default())
        .expect_err("a negative cutoff")
        .to_string();
    assert!(
        error.contains("cutoff.gltf")
            && error.contains("materials[0]: alphaCutoff -0.25 is below 0"),
        "{error}"
    );
    root["materials"] = material(0.0);
    load(&save(&dir, "zero.gltf", w.gltf(root.clone())));
    // BLEND is read, with the factor's alpha, and nothing said.
    root["materials"] = json!([{
        "alphaMode": "BLEND",
        "pbrMetallicRoughness": { "baseColorFactor": [1.0, 1.0, 1.0, 0.25] },
    }]);
    let blend = load(&save(&dir, "blend.gltf", w.gltf(root)));
    assert_eq!(blend.materials[0].alpha, relief::scene::AlphaMode::Blend);
    assert_eq!(blend.materials[0].base_alpha, 0.25);
    assert!(blend.warnings.is_empty(), "{:?}", blend.warnings);
}

/// KHR_materials_unlit: the base colour is what shows, under a light that would shade it,
/// in either shading; the extension may be required.
#[test]
fn unlit_materials_show_their_base_colour() {
    let dir = scratch("unlit");
    let mut w = Writer::default();
    let primitive = json!({
        "attributes": {
            "POSITION": w.floats(&QUAD_POSITIONS),
            "NORMAL": w.floats(&QUAD_NORMALS),
        },
        "material": 0,
    });
    let mut root = one_primitive(
        primitive,
        json!([{
            "pbrMetallicRoughness": { "baseColorFactor": [0.5, 0.2, 0.05, 1.0] },
            "extensions": { "KHR_materials_unlit": {} },
        }]),
        json!([]),
        json!([]),
    );
    root["asset"] = json!({ "version": "2.0" });
    root["extensionsUsed"] = json!(["KHR_materials_unlit"]);
    root["extensionsRequired"] = json!(["KHR_materials_unlit"]);
    let path = save(&dir, "unlit.gltf", w.gltf(root));
    for shading in [
        relief::scene::Shading::BlinnPhong,
        relief::scene::Shading::Pbr,
    ] {
        let options = ModelOptions {
            shading,
            ..ModelOptions::default()
        };
        let model = load_model(&path, &options).expect("loads");
        assert!(model.materials[0].unlit);
        assert!(model.warnings.is_empty(), "{:?}", model.warnings);
        let image = render(&model, front(Vec3::new(0.3, 0.4, 0.8)));
        // sRGB of 0.5, 0.2, 0.05: 187.5, 124.0, 63.3 (the target rounds within one).
        let [r, g, b, _] = image.get_pixel(32, 32).0;
        let near = |got: u8, want: i32| (i32::from(got) - want).abs() <= 1;
        assert!(
            near(r, 188) && near(g, 124) && near(b, 63),
            "{shading:?}: {r} {g} {b}"
        );
    }
}

/// KHR_lights_punctual: each light placed by its node (a position at the node's origin, a
/// direction along its -Z), with glTF's defaults, and its bad values refused naming the light.
#[test]
fn punctual_lights_are_placed_by_their_nodes_and_bad_ones_refused() {
    let dir = scratch("lights");
    let file = |lights: Value| {
        let mut w = Writer::default();
        let primitive = json!({ "attributes": { "POSITION": w.floats(&QUAD_POSITIONS[..3]) } });
        // A quarter turn about +X takes the node's -Z to -Y: the light shines down.
        let down = [-(0.5f32.sqrt()), 0.0, 0.0, 0.5f32.sqrt()];
        let root = json!({
            "asset": { "version": "2.0" },
            "extensionsUsed": ["KHR_lights_punctual"],
            "extensions": { "KHR_lights_punctual": { "lights": lights } },
            "scenes": [{ "nodes": [0, 1, 2, 3] }],
            "nodes": [
                { "mesh": 0 },
                { "rotation": down, "extensions": { "KHR_lights_punctual": { "light": 0 } } },
                { "translation": [1.0, 2.0, 3.0], "extensions": { "KHR_lights_punctual": { "light": 1 } } },
                { "translation": [0.0, 4.0, 0.0], "rotation": down,
                  "extensions": { "KHR_lights_punctual": { "light": 2 } } },
            ],
            "meshes": [{ "primitives": [primitive] }],
        });
        w.gltf(root)
    };
    let good = json!([
        { "type": "directional", "color": [1.0, 0.5, 0.25], "intensity": 3.0 },
        { "type": "point", "range": 10.0 },
        { "type": "spot", "spot": { "innerConeAngle": 0.2, "outerConeAngle": 0.6 } },
    ]);
    let model = load(&save(&dir, "good.gltf", file(good)));
    assert!(model.warnings.is_empty(), "{:?}", model.warnings);
    assert_eq!(model.lights.len(), 3);
    let close = |a: Vec3, b: Vec3| (a - b).length() < 1e-6;
    match model.lights[0].kind {
        relief::LightKind::Directional { direction } => {
            // Towards the light: up.
            assert!(close(direction, Vec3::Y), "{direction}");
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(model.lights[0].color, Vec3::new(1.0, 0.5, 0.25));
    assert_eq!(model.lights[0].intensity, 3.0);
    assert_eq!(
        model.lights[1].kind,
        relief::LightKind::Point {
            position: Vec3::new(1.0, 2.0, 3.0),
            range: 10.0
        }
    );
    // glTF's defaults: white, intensity 1.
    assert_eq!(
        (model.lights[1].color, model.lights[1].intensity),
        (Vec3::ONE, 1.0)
    );
    match model.lights[2].kind {
        relief::LightKind::Spot {
            position,
            direction,
            range,
            inner_cone,
            outer_cone,
        } => {
            assert!(close(position, Vec3::new(0.0, 4.0, 0.0)) && close(direction, -Vec3::Y));
            assert_eq!((range, inner_cone, outer_cone), (0.0, 0.2, 0.6));
        }
        other => panic!("{other:?}"),
    }
    for (name, lights, needle) in [
        (
            "negative-range.gltf",
            json!([{ "type": "directional" }, { "type": "point", "range": -1.0 },
                   { "type": "spot", "spot": {} }]),
            "lights[1]: range -1 must be positive",
        ),
        (
            "cones.gltf",
            json!([{ "type": "directional" }, { "type": "point" },
                   { "type": "spot", "spot": { "innerConeAngle": 0.7, "outerConeAngle": 0.6 } }]),
            "lights[2]: spot innerConeAngle 0.7 and outerConeAngle 0.6",
        ),
        (
            "wide.gltf",
            json!([{ "type": "directional" }, { "type": "point" },
                   { "type": "spot", "spot": { "outerConeAngle": 2.0 } }]),
            "outerConeAngle 2 must",
        ),
    ] {
        let error = load_model(&save(&dir, name, file(lights)), &ModelOptions::default())
            .expect_err("refused");
        let message = error.to_string();
        assert!(
            message.contains(needle) && message.contains(name),
            "{message}"
        );
    }
}
