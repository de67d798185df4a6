//! Writes the default scene into `assets/`: a brick cube OBJ + MTL, its albedo and normal map,
//! and the same cube as a binary glTF (`cube.glb`: the OBJ's welded mesh with its MikkTSpace
//! tangents, and both textures inside).
//!
//! Run from the crate root: `cargo run --example make_default_scene [DIR]` (default
//! `assets`). The output is deterministic; rerunning it rewrites identical files.

use relief::scene::procedural::{self, DEFAULT_TEXTURE_SIZE};
use serde_json::json;

#[path = "../tests/common/gltf_writer.rs"]
mod gltf_writer;

fn main() -> anyhow::Result<()> {
    let dir = std::path::PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "assets".into()));
    let dir = dir.as_path();
    std::fs::create_dir_all(dir)?;
    std::fs::write(
        dir.join("cube.obj"),
        procedural::cube_obj("cube.mtl", "bricks"),
    )?;
    std::fs::write(
        dir.join("cube.mtl"),
        procedural::cube_mtl("bricks", "bricks-albedo.png", "bricks-normal.png"),
    )?;
    procedural::brick_albedo(DEFAULT_TEXTURE_SIZE).save(dir.join("bricks-albedo.png"))?;
    procedural::brick_normal_map(DEFAULT_TEXTURE_SIZE).save(dir.join("bricks-normal.png"))?;
    std::fs::write(dir.join("cube.glb"), cube_glb(dir)?)?;
    println!(
        "wrote {}: cube.obj, cube.mtl, bricks-albedo.png, bricks-normal.png, cube.glb",
        dir.display()
    );
    Ok(())
}

/// The cube just written, as a `.glb`.
fn cube_glb(dir: &std::path::Path) -> anyhow::Result<Vec<u8>> {
    let cube = relief::load_obj(&dir.join("cube.obj"))?;
    let material = &cube.materials[0];
    let mut writer = gltf_writer::Writer::default();
    let primitive = gltf_writer::mesh_primitive(&mut writer, &cube.mesh, Some(0));
    let albedo = writer.view(&std::fs::read(dir.join("bricks-albedo.png"))?);
    let normal = writer.view(&std::fs::read(dir.join("bricks-normal.png"))?);
    let [r, g, b] = material.base_color;
    let root = json!({
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0, "name": "cube" }],
        "meshes": [{ "primitives": [primitive] }],
        "materials": [{
            "name": "bricks",
            "pbrMetallicRoughness": {
                "baseColorFactor": [r, g, b, 1.0],
                "baseColorTexture": { "index": 0 },
                "metallicFactor": 0.0,
            },
            "normalTexture": { "index": 1 },
            // The OBJ is drawn double-sided; so is this.
            "doubleSided": true,
        }],
        "textures": [{ "source": 0 }, { "source": 1 }],
        "images": [
            { "bufferView": albedo, "mimeType": "image/png" },
            { "bufferView": normal, "mimeType": "image/png" },
        ],
    });
    Ok(writer.glb(root))
}
