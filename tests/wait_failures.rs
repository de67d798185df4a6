//! A fence wait that fails while the work may still be pending (out of host or device
//! memory, as `vkWaitForFences` may return): nothing the work uses is freed, and the
//! renderer stops. The failure is injected ([`relief::Renderer::inject_wait_failure`]): the
//! wait returns at once, with the copies or the frame still running.

use relief::Measure as _;
mod common;

use relief::{ash::vk, Error};

fn cube_materials() -> (relief::LoadedObj, Vec<relief::PreparedMaterial>) {
    let scene = relief::default_scene().expect("the default scene");
    let materials = scene
        .materials
        .iter()
        .map(|m| m.prepare())
        .collect::<relief::Result<Vec<_>>>()
        .expect("materials");
    (scene, materials)
}

#[test]
fn an_upload_whose_wait_fails_keeps_its_resources_and_stops_the_renderer() {
    let mut renderer = common::renderer();
    let (scene, materials) = cube_materials();
    let prepared: Vec<_> = materials.iter().collect();
    renderer.inject_wait_failure(vk::Result::ERROR_OUT_OF_HOST_MEMORY);
    match renderer.upload_scene(&[&scene.mesh], &prepared) {
        Err(e @ Error::WaitFailed { .. }) => {
            assert!(e.is_fatal());
            assert!(e.to_string().contains("may still be running"), "{e}");
        }
        other => panic!("not a failed wait: {other:?}"),
    }
    assert!(
        renderer.is_lost(),
        "a failed wait leaves the upload pending"
    );
    // The upload's command buffer may still be pending: no second upload begins it.
    match renderer.upload_scene(&[&scene.mesh], &prepared) {
        Err(Error::Lost(_)) => {}
        other => panic!("an upload after a failed wait: {other:?}"),
    }
    // The staging buffer and the new resources outlived the copies: destroying one while
    // in use would be a validation error (VUID-vkDestroyBuffer-buffer-00922).
    common::finish(renderer);
}

#[test]
fn a_frame_whose_wait_fails_stops_the_renderer() {
    let mut renderer = common::renderer();
    let (scene, materials) = cube_materials();
    let prepared: Vec<_> = materials.iter().collect();
    let (meshes, materials) = renderer
        .upload_scene(&[&scene.mesh], &prepared)
        .expect("upload");
    let frame = relief::FrameDesc {
        draws: relief::Draw::for_obj(&scene, meshes[0], &materials),
        ..relief::FrameDesc::framing(&scene.mesh, 64, 64)
    };
    renderer.render(&frame).expect("a first frame");
    renderer.inject_wait_failure(vk::Result::ERROR_OUT_OF_DEVICE_MEMORY);
    match renderer.render(&frame) {
        Err(e @ Error::WaitFailed { .. }) => assert!(e.is_fatal()),
        other => panic!("not a failed wait: {other:?}"),
    }
    assert!(renderer.is_lost());
    assert!(matches!(renderer.render(&frame), Err(Error::Lost(_))));
    common::finish(renderer);
}
