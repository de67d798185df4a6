//! Readback: a clear colour comes back as exact bytes at any size, odd widths included
//! (row pitch, alignment, swizzle and sRGB mistakes all show here), and frames read in place
//! are the frames copied out.

use relief::Measure as _;
mod common;

use relief::FrameDesc;

#[test]
fn clear_colour_reads_back_exactly_at_odd_sizes() {
    let mut renderer = common::renderer();
    let scene = relief::default_scene().expect("default scene");
    let base = FrameDesc::framing(&scene.mesh, 1, 1);
    let colours = [
        [12, 200, 77, 255],
        [255, 0, 128, 255],
        [1, 2, 3, 255],
        [250, 251, 252, 255],
    ];
    let sizes = [(257, 131), (1, 1), (3, 7), (511, 1), (1, 509), (64, 64)];
    // Read in place (the default, on a CPU device) and copied into a readback buffer.
    for (i, &(width, height)) in sizes.iter().chain(&sizes).enumerate() {
        renderer.read_targets_in_place(i < sizes.len());
        let background = colours[i % colours.len()];
        let frame = FrameDesc {
            width,
            height,
            background,
            ..base.clone()
        };
        let image = renderer.render(&frame).expect("render a clear frame");
        assert_eq!(image.dimensions(), (width, height));
        let wrong = image.pixels().position(|p| p.0 != background);
        assert_eq!(
            wrong, None,
            "{width}x{height}: pixel {wrong:?} is not {background:?}"
        );
    }
    common::finish(renderer);
}

/// Frames read straight from their colour targets (linear images in host memory, on a CPU
/// device) are the frames copied into readback buffers, byte for byte and float for float:
/// sRGB colour with and without multisampling, linear float colour, and the measured
/// normal and position targets, at sizes whose rows a driver may pad.
#[test]
fn frames_read_in_place_are_the_frames_copied_out() {
    let mut renderer = common::renderer();
    let scene = relief::default_scene().expect("default scene");
    let mesh = renderer.upload_mesh(&scene.mesh).expect("mesh upload");
    let material = renderer
        .upload_material(&scene.materials[0])
        .expect("material upload");
    for (width, height, samples) in [(301, 199, 1), (257, 131, 4), (64, 64, 1)] {
        let frame = FrameDesc {
            samples,
            draws: vec![relief::Draw::new(mesh, material)],
            ..FrameDesc::framing(&scene.mesh, width, height)
        };
        let mut read = |in_place: bool| {
            renderer.read_targets_in_place(in_place);
            let color = renderer.render(&frame).expect("render");
            let pending = renderer
                .submit_linear(&frame)
                .expect("submit a linear frame");
            let linear = renderer.wait_linear(pending).expect("read a linear frame");
            let measured = renderer
                .render_measured(&frame)
                .expect("render a measured frame");
            (
                color,
                linear,
                measured.color,
                measured.normals,
                measured.positions,
            )
        };
        let copied = read(false);
        let in_place = read(true);
        let covered = copied.3.iter().filter(|n| n[3] == 1.0).count();
        assert!(
            covered > (width * height / 10) as usize,
            "{width}x{height}: the cube covers {covered} pixels"
        );
        assert!(
            copied.0 == in_place.0,
            "{width}x{height}x{samples}: sRGB colour differs"
        );
        assert!(
            copied.1 == in_place.1,
            "{width}x{height}x{samples}: linear colour differs"
        );
        assert!(
            copied.2 == in_place.2,
            "{width}x{height}x{samples}: measured colour differs"
        );
        assert!(
            copied.3 == in_place.3,
            "{width}x{height}x{samples}: normals differ"
        );
        assert!(
            copied.4 == in_place.4,
            "{width}x{height}x{samples}: positions differ"
        );
    }
    // lavapipe renders to linear images the host maps, so it reads in place; SwiftShader
    // cannot render to linear sRGB images and copies.
    if renderer.device_info().name.starts_with("llvmpipe") {
        assert!(
            renderer.reads_in_place(301, 199),
            "lavapipe reads its frames in place"
        );
    }
    common::finish(renderer);
}
