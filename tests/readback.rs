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
    let base = common::default_frame(&mut renderer, 1, 1);
    for (width, height, samples) in [(301, 199, 1), (257, 131, 4), (64, 64, 1)] {
        let frame = FrameDesc {
            width,
            height,
            samples,
            ..base.clone()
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

/// `render_into` gives the frames `render` gives, one image shared by frames of changing
/// sizes, and a loop of equal frames fills the same memory again rather than allocating.
#[test]
fn frames_rendered_into_one_image_are_the_rendered_frames_in_reused_memory() {
    let mut renderer = common::renderer();
    let base = common::default_frame(&mut renderer, 1, 1);
    let frame = |width, height| FrameDesc {
        width,
        height,
        ..base.clone()
    };
    let mut image = image::RgbaImage::default();
    for (width, height) in [(96, 64), (257, 131), (8, 8), (96, 64)] {
        renderer
            .render_into(&frame(width, height), &mut image)
            .expect("render into");
        let rendered = renderer.render(&frame(width, height)).expect("render");
        assert!(image == rendered, "{width}x{height}: render_into differs");
    }
    // Counted on this thread only: the other tests of this binary run beside it.
    count_allocations_from(96 * 64 * 4);
    for _ in 0..3 {
        renderer
            .render_into(&frame(96, 64), &mut image)
            .expect("render into");
    }
    assert_eq!(
        count_allocations_from(0),
        0,
        "frames were read into new memory"
    );
    common::finish(renderer);
}

/// Counts, per thread, the allocations of at least a size, so that a test can tell whether
/// a frame was read into memory allocated for it.
struct Counting;

thread_local! {
    /// The size from which this thread's allocations are counted (0: not counting).
    static FROM: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
    static COUNT: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

// SAFETY: every call is passed to the system allocator unchanged; the bookkeeping is two
// const-initialised thread-local cells, which never allocate.
unsafe impl std::alloc::GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        let from = FROM.try_with(std::cell::Cell::get).unwrap_or(0);
        if from > 0 && layout.size() >= from {
            let _ = COUNT.try_with(|count| count.set(count.get() + 1));
        }
        // SAFETY: the caller's layout, as GlobalAlloc requires.
        unsafe { std::alloc::System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        // SAFETY: ptr came from System.alloc with this layout.
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Starts counting this thread's allocations of at least `bytes` (0 stops), and returns how
/// many there were since the last call.
fn count_allocations_from(bytes: usize) -> usize {
    FROM.with(|from| from.set(bytes));
    COUNT.with(|count| count.replace(0))
}
