//! The library API, end to end: create a renderer, load a mesh and its material, render a
//! frame with and without the normal map, and save both.
//!
//! `cargo run --example render_cube [MODEL.obj]` writes `with-map.png` and `without-map.png`.

use relief::{FrameDesc, Renderer, RendererDesc};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // The default device (first GPU, else lavapipe); `validation: true` turns the Khronos
    // layer on and collects what it says in `renderer.validation_log()`.
    let mut renderer = Renderer::new(&RendererDesc::default())?;
    let scene = match std::env::args_os().nth(1) {
        Some(path) => relief::load_obj(path.as_ref())?,
        None => relief::default_scene()?,
    };
    for warning in &scene.warnings {
        eprintln!("warning: {warning}");
    }
    // Upload once; the handles stay valid until the renderer drops.
    let mesh = renderer.upload_mesh(&scene.mesh)?;
    let material = renderer.upload_material(&scene.materials[0])?;
    let frame = FrameDesc {
        draws: vec![relief::Draw::new(mesh, material)],
        ..FrameDesc::framing(&scene.mesh, 512, 512)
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
