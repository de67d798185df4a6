//! Engine interop: relief on a borrowed device, recording into the engine's command buffers.
//! The engine is `examples/engine_interop/`, compiled in here: its instance runs the
//! validation layer with synchronisation validation, and its messages (objects left alive
//! when it destroys its device included) fail the tests.

#[cfg(feature = "measure")]
use relief::Measure as _;
mod common;

#[path = "../examples/engine_interop/main.rs"]
#[allow(dead_code)] // the example's `main` and benchmark
mod engine_interop;

use engine_interop::{
    orbit_frames, render_frames, render_frames_read, DrawnBefore, Engine, EngineReadback,
    TargetOptions,
};
use relief::{
    ash::vk::{self, Handle as _},
    EnabledFeatures, Error, ExternalTarget, FrameDesc, TargetLoad,
};

const ALL_FEATURES: EnabledFeatures = EnabledFeatures {
    dynamic_rendering: true,
    synchronization2: true,
    separate_depth_stencil_layouts: true,
};

fn engine(features: EnabledFeatures) -> Engine {
    Engine::new(true, features).unwrap_or_else(|e| panic!("the engine's device: {e}"))
}

fn assert_clean(what: &str, messages: Vec<String>) {
    assert!(
        messages.is_empty(),
        "{what}: validation messages:\n{}",
        messages.join("\n")
    );
}

#[test]
fn recorded_frames_equal_owned_renders_and_leave_the_device_clean() {
    let engine = engine(ALL_FEATURES);
    let mut borrowed = engine
        .renderer()
        .expect("a renderer on the engine's device");
    let descs = orbit_frames(&mut borrowed, 5, 3).expect("scene");
    assert_eq!(descs[0].draws.len(), 3, "a frame of several draws");
    let recorded = render_frames(&engine, &mut borrowed, &descs, TargetOptions::default())
        .expect("recorded frames");
    // The owned path still works on a borrowed device (relief's own slots, the engine's queue).
    let rendered_on_borrowed = borrowed
        .render(&descs[1])
        .expect("owned path, borrowed device");
    let log = borrowed.validation_log();
    drop(borrowed);
    assert_clean(
        "relief's log (allocations alive at teardown)",
        log.messages(),
    );

    let mut owned = common::renderer();
    let owned_descs = orbit_frames(&mut owned, 5, 3).expect("scene");
    for (i, (image, desc)) in recorded.iter().zip(&owned_descs).enumerate() {
        let expected = owned.render(desc).expect("owned render");
        assert!(
            image.as_raw() == expected.as_raw(),
            "frame {i}: the engine's image differs from Renderer::render"
        );
    }
    assert!(rendered_on_borrowed.as_raw() == recorded[1].as_raw());
    common::finish(owned);
    // The frames are not all one picture (the camera turns) nor background only.
    assert_ne!(recorded[0].as_raw(), recorded[1].as_raw());
    let background = recorded[0].get_pixel(0, 0);
    assert!(recorded[0].pixels().filter(|p| *p != background).count() > 1000);

    // After relief dropped, the device is the engine's again: a second renderer on it draws
    // the same, and destroying the device finds no object relief left behind.
    let mut again = engine.renderer().expect("a second renderer");
    let descs = orbit_frames(&mut again, 1, 3).expect("scene");
    let image =
        render_frames(&engine, &mut again, &descs, TargetOptions::default()).expect("frame");
    assert!(image[0].as_raw() == recorded[0].as_raw());
    drop(again);
    assert_clean("the engine", engine.destroy());
}

#[test]
fn multisampled_frames_with_the_engines_depth_equal_owned_renders() {
    let options = TargetOptions {
        samples: 4,
        engine_depth: true,
        ..TargetOptions::default()
    };
    let engine = engine(ALL_FEATURES);
    let mut borrowed = engine.renderer().expect("renderer");
    let mut descs = orbit_frames(&mut borrowed, 3, 3).expect("scene");
    descs.iter_mut().for_each(|d| d.samples = options.samples);
    let recorded = render_frames(&engine, &mut borrowed, &descs, options).expect("frames");
    drop(borrowed);
    let mut owned = common::renderer();
    let mut owned_descs = orbit_frames(&mut owned, 3, 3).expect("scene");
    owned_descs
        .iter_mut()
        .for_each(|d| d.samples = options.samples);
    for (i, (image, desc)) in recorded.iter().zip(&owned_descs).enumerate() {
        let expected = owned.render(desc).expect("owned render");
        assert!(
            image.as_raw() == expected.as_raw(),
            "frame {i}: the engine's resolved image differs from Renderer::render"
        );
    }
    // Multisampling did something: the edges differ from a single-sample frame.
    let single = FrameDesc {
        samples: 1,
        ..owned_descs[0].clone()
    };
    assert_ne!(
        owned.render(&single).expect("render").as_raw(),
        recorded[0].as_raw()
    );
    common::finish(owned);
    assert_clean("the engine", engine.destroy());
}

#[test]
fn a_borrowed_device_without_a_feature_is_refused_clearly() {
    for (features, missing) in [
        (
            EnabledFeatures {
                synchronization2: false,
                ..ALL_FEATURES
            },
            "synchronization2",
        ),
        (
            EnabledFeatures {
                dynamic_rendering: false,
                ..ALL_FEATURES
            },
            "dynamicRendering",
        ),
        (
            EnabledFeatures {
                separate_depth_stencil_layouts: false,
                ..ALL_FEATURES
            },
            "separateDepthStencilLayouts",
        ),
    ] {
        let engine = engine(features);
        match engine.renderer() {
            Err(Error::Unsupported(message)) => {
                assert!(message.contains(&format!("without {missing}")), "{message}")
            }
            Err(e) => panic!("the wrong error: {e}"),
            Ok(_) => panic!("a device without {missing} was accepted"),
        }
        assert_clean("the engine", engine.destroy());
    }
}

#[test]
fn a_borrowed_instance_or_queue_family_relief_cannot_use_is_refused() {
    let engine = engine(ALL_FEATURES);
    let old_instance = relief::RawVulkan {
        instance_api_version: vk::API_VERSION_1_2,
        ..engine.raw()
    };
    let no_family = relief::RawVulkan {
        queue_family: 99,
        ..engine.raw()
    };
    for (raw, expected) in [
        (old_instance, "the instance was created for Vulkan 1.2.0"),
        (no_family, "queue family 99 does not exist"),
    ] {
        // SAFETY: the handles are the engine's, live, and outlive the call; nothing is made
        // (the checks fail first).
        match unsafe { relief::Renderer::from_raw(raw, 2) } {
            Err(Error::Unsupported(message)) => {
                assert!(message.contains(expected), "{message}")
            }
            Err(e) => panic!("the wrong error: {e}"),
            Ok(_) => panic!("accepted: {expected}"),
        }
    }
    assert_clean("the engine", engine.destroy());
}

#[test]
fn record_needs_a_begun_ring_slot_for_each_frame() {
    let engine = engine(ALL_FEATURES);
    let mut renderer = engine.renderer().expect("renderer");
    let descs = orbit_frames(&mut renderer, 1, 1).expect("scene");
    let target = ExternalTarget {
        color: vk::ImageView::null(),
        color_format: vk::Format::R8G8B8A8_SRGB,
        samples: 1,
        resolve: None,
        depth: None,
        load: TargetLoad::Clear,
    };
    // SAFETY: every call below fails its checks before anything is recorded into the
    // (null) command buffer; no command buffer is ever submitted.
    unsafe {
        let refused = renderer.record(&descs[0], vk::CommandBuffer::null(), &target);
        assert!(
            matches!(&refused, Err(Error::InvalidInput(m)) if m.contains("begin_frame")),
            "{refused:?}"
        );
        let outside = renderer.begin_frame(engine_interop::FRAMES_IN_FLIGHT);
        assert!(
            matches!(&outside, Err(Error::InvalidInput(m)) if m.contains("ring has 2 slots")),
            "{outside:?}"
        );
        renderer.begin_frame(0).expect("slot 0");
        let null_view = renderer.record(&descs[0], vk::CommandBuffer::null(), &target);
        assert!(
            matches!(&null_view, Err(Error::InvalidInput(m)) if m.contains("null image view")),
            "{null_view:?}"
        );
        // A failed begin_frame leaves no slot chosen.
        assert!(renderer.begin_frame(7).is_err());
        let after_failed_begin = renderer.record(&descs[0], vk::CommandBuffer::null(), &target);
        assert!(
            matches!(&after_failed_begin, Err(Error::InvalidInput(m)) if m.contains("begin_frame")),
            "{after_failed_begin:?}"
        );
        renderer.begin_frame(1).expect("slot 1");
        let integer = ExternalTarget {
            color: vk::ImageView::from_raw(1),
            color_format: vk::Format::R8G8B8A8_UINT,
            ..target
        };
        let refused = renderer.record(&descs[0], vk::CommandBuffer::null(), &integer);
        assert!(
            matches!(&refused, Err(Error::Unsupported(m)) if m.contains("float colour")),
            "{refused:?}"
        );
        // A packed integer format, whose name does not end in UINT.
        let packed = ExternalTarget {
            color_format: vk::Format::A2B10G10R10_UINT_PACK32,
            ..integer
        };
        let refused = renderer.record(&descs[0], vk::CommandBuffer::null(), &packed);
        assert!(
            matches!(&refused, Err(Error::Unsupported(m)) if m.contains("float colour")),
            "{refused:?}"
        );
        let mismatched = ExternalTarget {
            color: vk::ImageView::from_raw(1),
            samples: 4,
            ..target
        };
        let refused = renderer.record(&descs[0], vk::CommandBuffer::null(), &mismatched);
        assert!(
            matches!(&refused, Err(Error::InvalidInput(m)) if m.contains("must be equal")),
            "{refused:?}"
        );
    }
    drop(renderer);
    assert_clean("the engine", engine.destroy());
}

/// One frame of the default cube alone (one draw of one convex, closed mesh: the frame relief
/// draws without the depth test on its own depth) into the engine's depth of `format`.
fn convex_cube_into_engine_depth(
    engine: &Engine,
    format: vk::Format,
    drawn_before: Option<DrawnBefore>,
) -> Option<EngineReadback> {
    let mut renderer = engine.renderer().expect("renderer");
    let descs = orbit_frames(&mut renderer, 1, 1).expect("scene");
    assert_eq!(descs[0].draws.len(), 1, "one draw of the cube");
    let options = TargetOptions {
        engine_depth: true,
        depth_format: format,
        drawn_before,
        ..TargetOptions::default()
    };
    if !engine.supports_depth(format) {
        // A format the device cannot attach is refused, naming it and why, before anything
        // is recorded (the views are never looked at: any non-null handle does).
        let target = ExternalTarget {
            color: vk::ImageView::from_raw(1),
            color_format: vk::Format::R8G8B8A8_SRGB,
            samples: 1,
            resolve: None,
            depth: Some(relief::ExternalDepth {
                view: vk::ImageView::from_raw(2),
                format,
            }),
            load: TargetLoad::Clear,
        };
        // SAFETY: record fails its checks before recording into the (null) command buffer.
        let refused = unsafe {
            renderer.begin_frame(0).expect("slot 0");
            renderer.record(&descs[0], vk::CommandBuffer::null(), &target)
        };
        match refused {
            Err(Error::Unsupported(m)) if m.contains("cannot use it as a depth attachment") => {
                eprintln!("{format:?}: refused as relief should: {m}")
            }
            other => panic!("{format:?} on a device without it: {other:?}"),
        }
        return None;
    }
    let mut frames = render_frames_read(engine, &mut renderer, &descs, options)
        .unwrap_or_else(|e| panic!("{format:?}: {e}"));
    drop(renderer);
    Some(frames.remove(0))
}

/// relief's draws are tested against, and write, the engine's depth, whatever relief would
/// do on its own depth; a depth-stencil image keeps the engine's stencil.
#[test]
fn a_convex_mesh_is_depth_tested_against_and_writes_the_engines_depth() {
    let engine = engine(ALL_FEATURES);
    // The formats the device can attach (Vulkan requires D32_SFLOAT or X8_D24, and one of
    // the two depth-stencil formats; SwiftShader has no D24_UNORM_S8_UINT).
    let mut tested = Vec::new();
    for format in [
        vk::Format::D32_SFLOAT,
        vk::Format::D24_UNORM_S8_UINT,
        vk::Format::D32_SFLOAT_S8_UINT,
    ] {
        // Cleared by relief: the depth afterwards is the mesh's wherever it is drawn.
        let Some(alone) = convex_cube_into_engine_depth(&engine, format, None) else {
            continue;
        };
        tested.push(format);
        let depth = alone.depth.as_ref().expect("depth read back");
        let background = alone.color.get_pixel(0, 0);
        let covered: Vec<usize> = (0..depth.len())
            .filter(|&i| alone.color.as_raw()[i * 4..i * 4 + 4] != background.0)
            .collect();
        assert!(
            covered.len() > 1000,
            "{format:?}: the cube covers {}",
            covered.len()
        );
        let unwritten = covered.iter().filter(|&&i| depth[i] >= 1.0).count();
        assert_eq!(
            unwritten, 0,
            "{format:?}: covered pixels whose depth stayed 1.0"
        );
        // The engine drew nearer geometry at the median depth of the cube: relief must hide
        // the cube behind it and keep the engine's depth there.
        let mut depths: Vec<f32> = covered.iter().map(|&i| depth[i]).collect();
        depths.sort_by(f32::total_cmp);
        let engine_depth = depths[depths.len() / 2];
        let before = DrawnBefore {
            color: [0.0, 1.0, 0.0, 1.0],
            depth: engine_depth,
            stencil: 0x5a,
        };
        let loaded = convex_cube_into_engine_depth(&engine, format, Some(before))
            .unwrap_or_else(|| panic!("{format:?} attached once and then refused"));
        let after = loaded.depth.as_ref().expect("depth read back");
        let engine_color = [0u8, 255, 0, 255];
        let (mut hidden, mut drawn) = (0, 0);
        for i in 0..after.len() {
            let mesh = covered.binary_search(&i).is_ok().then_some(depth[i]);
            let pixel = &loaded.color.as_raw()[i * 4..i * 4 + 4];
            match mesh {
                // Too close to tell which the test keeps (and D24 rounds the engine's value).
                Some(d) if (d - engine_depth).abs() < 1e-5 => {}
                Some(d) if d < engine_depth => {
                    drawn += 1;
                    assert_eq!(
                        pixel,
                        &alone.color.as_raw()[i * 4..i * 4 + 4],
                        "{format:?}: pixel {i}"
                    );
                    assert!(
                        (after[i] - d).abs() < 1e-6,
                        "{format:?}: depth {} not the mesh's {d}",
                        after[i]
                    );
                }
                _ => {
                    hidden += usize::from(mesh.is_some());
                    assert_eq!(
                        pixel, engine_color,
                        "{format:?}: pixel {i} not the engine's"
                    );
                    assert!(
                        (after[i] - engine_depth).abs() < 1e-6,
                        "{format:?}: depth {} not the engine's {engine_depth}",
                        after[i]
                    );
                }
            }
        }
        assert!(
            hidden > 300 && drawn > 300,
            "{format:?}: hidden {hidden}, drawn {drawn}"
        );
        if let Some(stencil) = &loaded.stencil {
            assert!(
                stencil.iter().all(|&s| s == 0x5a),
                "{format:?}: the stencil changed"
            );
        } else {
            assert_eq!(
                format,
                vk::Format::D32_SFLOAT,
                "{format:?}: no stencil read back"
            );
        }
    }
    assert!(
        tested.contains(&vk::Format::D32_SFLOAT) && tested.len() >= 2,
        "tested only {tested:?}"
    );
    assert_clean("the engine", engine.destroy());
}

/// A borrowed device that relief saw lost: relief still destroys every object it made, so
/// the engine can destroy its device with none left (VUID-vkDestroyDevice-device-00378).
#[cfg(feature = "measure")]
#[test]
fn a_lost_borrowed_device_gets_back_every_object_relief_made() {
    let engine = engine(ALL_FEATURES);
    let mut renderer = engine.renderer().expect("renderer");
    let descs = orbit_frames(&mut renderer, 1, 3).expect("scene");
    renderer.render(&descs[0]).expect("a first frame");
    // The next frame's wait reports a lost device (the frame itself still runs).
    renderer.inject_wait_failure(vk::Result::ERROR_DEVICE_LOST);
    match renderer.render(&descs[0]) {
        Err(Error::DeviceLost(_)) => {}
        other => panic!("not a lost device: {other:?}"),
    }
    assert!(renderer.is_lost());
    let log = renderer.validation_log();
    drop(renderer);
    assert_clean(
        "relief's log (allocations alive at teardown)",
        log.messages(),
    );
    assert_clean("the engine", engine.destroy());
}
