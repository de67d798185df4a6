//! Shared test helpers: a renderer with validation on, and the check that it tore down clean.
#![allow(dead_code)] // each test binary uses a different subset

use std::sync::Arc;

use glam::Vec3;
use image::{Rgba, RgbaImage};
use relief::{
    scene::{Mesh, TextureSource},
    Camera, FrameDesc, Light, MaterialDesc, Renderer, RendererDesc, ValidationLog,
};

/// How many pixels of two frames of one size differ at all.
pub fn differing_pixels(a: &RgbaImage, b: &RgbaImage) -> usize {
    a.pixels().zip(b.pixels()).filter(|(p, q)| p != q).count()
}

/// An empty directory for one test: `target/tmp/GROUP/NAME`, emptied first.
pub fn scratch_dir(group: &str, name: &str) -> std::path::PathBuf {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(group)
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// The one `relief: error` line a failed run printed; fails on a panic or on any other
/// number of error lines.
pub fn the_error_line(output: &std::process::Output) -> String {
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    let errors: Vec<&str> = stderr
        .lines()
        .filter(|l| l.starts_with("relief: error"))
        .collect();
    assert_eq!(errors.len(), 1, "want one error line, got: {stderr}");
    errors[0].to_owned()
}

/// The device the tests run on: `RELIEF_DEVICE` (as `--device` takes it), else the default.
pub fn device() -> relief::DeviceSelector {
    relief::DeviceSelector::from_env().unwrap_or_else(|why| panic!("{why}"))
}

/// A renderer on the chosen device ([`device`]) with VK_LAYER_KHRONOS_validation and
/// synchronization validation; drop it with [`finish`] so the teardown is checked too.
pub fn renderer() -> Renderer {
    match Renderer::new(&RendererDesc {
        device: device(),
        validation: true,
        ..Default::default()
    }) {
        Ok(renderer) => renderer,
        Err(e) => panic!("creating a validated renderer: {e}"),
    }
}

/// The default scene uploaded, and a frame of it at this size (one draw; the camera framing
/// the cube, whatever the size).
pub fn default_frame(renderer: &mut Renderer, width: u32, height: u32) -> FrameDesc {
    let scene = relief::default_scene().expect("default scene");
    let mesh = renderer.upload_mesh(&scene.mesh).expect("mesh");
    let material = renderer
        .upload_material(&scene.materials[0])
        .expect("material");
    FrameDesc {
        draws: vec![relief::Draw::new(mesh, material)],
        ..FrameDesc::framing(&scene.mesh, width, height)
    }
}

/// Drops the renderer and fails if the validation layer (or the allocator check at teardown)
/// reported anything during its whole life, leaked objects included.
pub fn finish(renderer: Renderer) {
    let log: Arc<ValidationLog> = renderer.validation_log();
    drop(renderer);
    let messages = log.messages();
    assert!(
        messages.is_empty(),
        "validation messages:\n{}",
        messages.join("\n")
    );
}

/// A texture from pixels in memory.
pub fn pixels(name: &str, image: RgbaImage) -> TextureSource {
    TextureSource::Pixels {
        name: name.into(),
        image,
    }
}

/// A uniform grey albedo, so that only lighting shows.
pub fn grey_material(normal_map: Option<RgbaImage>) -> MaterialDesc {
    MaterialDesc {
        albedo: Some(pixels(
            "grey",
            RgbaImage::from_pixel(4, 4, Rgba([160, 160, 160, 255])),
        )),
        normal_map: normal_map.map(|m| pixels("normal map", m)),
        ..MaterialDesc::default()
    }
}

/// A frame looking straight at the XY plane from +Z, lit from `light`.
pub fn front_view(width: u32, height: u32, light: Vec3) -> FrameDesc {
    FrameDesc {
        tone: Default::default(),
        environment: None,
        width,
        height,
        background: [0, 0, 0, 255],
        camera: Camera {
            eye: Vec3::new(0.0, 0.0, 3.0),
            target: Vec3::ZERO,
            up: Vec3::Y,
            fov_y_degrees: 40.0,
            near: 0.5,
            far: 10.0,
        },
        lights: vec![Light::directional(light, Vec3::ONE)],
        ambient: Vec3::splat(0.05),
        method: relief::Method::Tangent,
        samples: 1,
        draws: Vec::new(),
    }
}

/// Uploads mesh and material and renders `frame` with them.
pub fn render(
    renderer: &mut Renderer,
    mesh: &Mesh,
    material: &MaterialDesc,
    frame: FrameDesc,
) -> RgbaImage {
    let mesh = renderer.upload_mesh(mesh).expect("mesh upload");
    let material = renderer.upload_material(material).expect("material upload");
    renderer
        .render(&FrameDesc {
            draws: vec![relief::Draw::new(mesh, material)],
            ..frame
        })
        .expect("render")
}

/// Mesa's manifest for lavapipe (`lvp_icd.<arch>.json`), if it is installed.
pub fn find_lavapipe_manifest() -> Option<String> {
    std::fs::read_dir("/usr/share/vulkan/icd.d")
        .ok()?
        .flatten()
        .map(|entry| entry.path())
        .find(|path| {
            path.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("lvp_icd.") && n.ends_with(".json"))
        })
        .map(|path| path.display().to_string())
}

/// lavapipe's manifest, for a test that must run on it whichever driver the suite runs on;
/// fails when lavapipe is not installed.
pub fn lavapipe_manifest() -> String {
    find_lavapipe_manifest()
        .unwrap_or_else(|| panic!("no lavapipe manifest (apt-get install mesa-vulkan-drivers)"))
}

/// SwiftShader's manifest as Debian's chromium package ships it.
pub const SWIFTSHADER_MANIFEST: &str = "/usr/lib/chromium/vk_swiftshader_icd.json";

/// A shell prefix that puts a command on lavapipe: for tests whose subject is not the driver
/// but which need what only lavapipe tolerates (`ulimit -f` also caps SwiftShader's
/// memfd-backed device memory, and it dies of SIGBUS).
pub fn on_lavapipe_prefix() -> String {
    format!(
        "export VK_ICD_FILENAMES='{}' RELIEF_DEVICE=lavapipe;",
        lavapipe_manifest()
    )
}
