//! The library API, end to end: load a model and decode its textures, create a renderer,
//! upload the scene in one submission, render a frame with and without the normal map (one
//! draw per material), and save both.
//!
//! `cargo run --example render_cube [MODEL.obj|.gltf|.glb]` writes `with-map.png` and
//! `without-map.png`.

use relief::{FrameDesc, Model, ModelOptions, Renderer, RendererDesc};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let scene = match std::env::args_os().nth(1) {
        // OBJ or glTF, told apart by the file's content.
        Some(path) => relief::load_model(path.as_ref(), &ModelOptions::default())?,
        None => Model::from(relief::default_scene()?),
    };
    for warning in &scene.warnings {
        eprintln!("warning: {warning}");
    }
    // Textures are decoded and their mip chains made before the device exists: a bad file
    // fails before Vulkan starts.
    let materials = scene
        .materials
        .iter()
        .map(|m| m.prepare())
        .collect::<relief::Result<Vec<_>>>()?;
    for note in materials.iter().flat_map(|m| &m.notes) {
        eprintln!("warning: {note}");
    }
    // The default device (first GPU, else lavapipe); `validation: true` turns the Khronos
    // layer on and collects what it says in `renderer.validation_log()`.
    let mut renderer = Renderer::new(&RendererDesc::default())?;
    // Upload once; the handles stay valid until the renderer drops.
    let prepared: Vec<_> = materials.iter().collect();
    let meshes: Vec<_> = scene.meshes.iter().collect();
    let (meshes, materials) = renderer.upload_scene(&meshes, &prepared)?;
    let frame = FrameDesc {
        // One draw per OBJ material, or per glTF primitive and node.
        draws: relief::Draw::for_model(&scene, &meshes, &materials),
        ..FrameDesc::framing_bounds(scene.bounds(), 512, 512)
    };
    renderer.render(&frame)?.save("with-map.png")?;
    let flat = FrameDesc {
        method: relief::Method::Fragment,
        ..frame.clone()
    };
    renderer.render(&flat)?.save("without-map.png")?;
    println!(
        "rendered on {}: with-map.png, without-map.png",
        renderer.device_info().name
    );
    Ok(())
}
