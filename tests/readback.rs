//! Readback: a clear colour comes back as exact bytes at any size, odd widths included
//! (row pitch, alignment, swizzle and sRGB mistakes all show here).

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
    for (i, &(width, height)) in sizes.iter().enumerate() {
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
