//! Writes two glTF scenes into DIR (default `target/gltf-scenes`):
//!
//! - `scene.glb`: the brick cube placed by a node tree (a turntable parent turned 45°, a
//!   mirrored child with scale (−1, 1, 1), a small cube stacked on another through two levels), on a floor
//!   of the study's `bumps` surface with its baked normal map, seen by a camera node. The
//!   README's glTF picture: `relief render DIR/scene.glb --camera 0`.
//! - `surface.glb`: the study's `bumps` surface at 224² cells (100,352 triangles) with its
//!   MikkTSpace tangents and a 1024² baked normal map: the load-time figure's scene.
//!
//! `cargo run --release --example make_gltf_scenes [DIR]`

use relief::scene::analytic::Surface;
use serde_json::{json, Value};

#[path = "../tests/common/gltf_writer.rs"]
mod gltf_writer;

/// The surface grid as a primitive, with its baked map as image `image`.
fn surface(
    writer: &mut gltf_writer::Writer,
    cells: u32,
    map_size: u32,
    material: usize,
) -> anyhow::Result<(Value, usize)> {
    let mesh = Surface::Bumps.grid(cells, true);
    let map = Surface::Bumps.bake_normal_map(&mesh, cells, map_size);
    let primitive = gltf_writer::mesh_primitive(writer, &mesh, Some(material));
    let view = writer.view(&gltf_writer::png(&map));
    Ok((primitive, view))
}

fn main() -> anyhow::Result<()> {
    let dir = std::path::PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "target/gltf-scenes".into()),
    );
    std::fs::create_dir_all(&dir)?;

    let mut writer = gltf_writer::Writer::default();
    let (primitive, map) = surface(&mut writer, 224, 1024, 0)?;
    let root = json!({
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0, "name": "bumps" }],
        "meshes": [{ "primitives": [primitive] }],
        "materials": [{ "normalTexture": { "index": 0 }, "doubleSided": true }],
        "textures": [{ "source": 0 }],
        "images": [{ "bufferView": map, "mimeType": "image/png" }],
    });
    std::fs::write(dir.join("surface.glb"), writer.glb(root))?;

    let cube = relief::default_scene()?;
    let mut writer = gltf_writer::Writer::default();
    let cube_primitive = gltf_writer::mesh_primitive(&mut writer, &cube.mesh, Some(0));
    let (floor_primitive, floor_map) = surface(&mut writer, 48, 512, 1)?;
    let albedo = writer.view(relief::scene::DEFAULT_SCENE_FILES[2].1);
    let normal = writer.view(relief::scene::DEFAULT_SCENE_FILES[3].1);
    let quarter = std::f32::consts::FRAC_PI_8;
    let (s, c) = (quarter.sin(), quarter.cos());
    // The floor surface is modelled in the XY plane facing +Z: turned to face +Y.
    let (fs, fc) = (
        std::f32::consts::FRAC_PI_4.sin(),
        std::f32::consts::FRAC_PI_4.cos(),
    );
    // The camera looks from above and to the right at the middle of the cubes: its node's
    // rotation turns −Z towards the target.
    let eye = glam::Vec3::new(1.5, 1.6, 3.6);
    let back = (eye - glam::Vec3::new(0.0, -0.1, -0.45)).normalize();
    let right = glam::Vec3::Y.cross(back).normalize();
    let look = glam::Quat::from_mat3(&glam::Mat3::from_cols(right, back.cross(right), back));
    let root = json!({
        "scene": 0,
        "scenes": [{ "nodes": [0, 5, 6] }],
        "nodes": [
            { "name": "turntable", "rotation": [0.0, s, 0.0, c], "children": [1, 2, 3] },
            { "name": "cube", "mesh": 0, "translation": [-1.4, 0.0, 0.0] },
            { "name": "mirrored cube", "mesh": 0, "translation": [1.4, 0.0, 0.3], "scale": [-1.0, 1.0, 1.0] },
            { "name": "base", "mesh": 0, "translation": [0.0, -0.1, -1.4], "scale": [0.8, 0.8, 0.8], "children": [4] },
            { "name": "stacked", "mesh": 0, "translation": [0.0, 0.8, 0.0], "rotation": [0.0, s, 0.0, c], "scale": [0.6, 0.6, 0.6] },
            { "name": "floor", "mesh": 1, "translation": [0.0, -0.62, -0.5], "rotation": [-fs, 0.0, 0.0, fc], "scale": [3.5, 3.5, 1.0] },
            { "name": "camera", "camera": 0, "translation": eye.to_array(), "rotation": look.to_array() },
        ],
        "meshes": [{ "primitives": [cube_primitive] }, { "primitives": [floor_primitive] }],
        "materials": [
            {
                "name": "bricks",
                "pbrMetallicRoughness": { "baseColorTexture": { "index": 0 } },
                "normalTexture": { "index": 1 },
                "doubleSided": true,
            },
            {
                "name": "floor",
                "pbrMetallicRoughness": { "baseColorFactor": [0.35, 0.42, 0.5, 1.0] },
                "normalTexture": { "index": 2 },
            },
        ],
        "textures": [{ "source": 0 }, { "source": 1 }, { "source": 2 }],
        "images": [
            { "bufferView": albedo, "mimeType": "image/png" },
            { "bufferView": normal, "mimeType": "image/png" },
            { "bufferView": floor_map, "mimeType": "image/png" },
        ],
        "cameras": [{ "type": "perspective", "perspective": { "yfov": 0.7, "znear": 0.1, "zfar": 50.0 } }],
    });
    std::fs::write(dir.join("scene.glb"), writer.glb(root))?;
    println!("wrote {}: surface.glb, scene.glb", dir.display());
    Ok(())
}
