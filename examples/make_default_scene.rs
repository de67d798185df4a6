//! Writes the default scene into `assets/`: a brick cube OBJ + MTL, its albedo and normal map.
//!
//! Run from the crate root: `cargo run --example make_default_scene`. The output is
//! deterministic; rerunning it rewrites identical files.

use relief::scene::procedural::{self, DEFAULT_TEXTURE_SIZE};

fn main() -> anyhow::Result<()> {
    let dir = std::path::Path::new("assets");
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
    println!("wrote assets/cube.obj, cube.mtl, bricks-albedo.png, bricks-normal.png");
    Ok(())
}
