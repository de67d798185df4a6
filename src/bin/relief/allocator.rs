//! glibc's allocator, tuned for lavapipe. lavapipe shades vertices into buffers it allocates
//! and frees on every draw: for relief's 14 outputs a vertex, megabytes a frame. glibc by
//! default hands such memory back to the system (trims the heap, or unmaps the chunk) on
//! every free and faults it in, zeroed, on the next frame. Measured on a 4,912-triangle mesh
//! at 512² (`relief bench`, 3 rounds): 5.5-6.7 ms a frame by default, 3.9-4.2 ms with
//! these thresholds (the wgpu peer, with its 5 outputs, is not affected). Freed memory stays
//! in the process up to the peak it reached, as a frame loop wants.

/// Heap top the allocator keeps rather than trims.
const TRIM_THRESHOLD: i32 = 256 << 20;
/// Allocations from this size up get their own mapping; glibc's most (32 MiB on 64-bit).
const MMAP_THRESHOLD: i32 = 32 << 20;

/// Sets the thresholds; call first thing in `main`, before any thread starts.
pub(crate) fn tune_for_frame_loops() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes parameters of glibc's allocator; it is called before any
    // other thread exists, and both values are within the ranges glibc accepts (a refused
    // value leaves the default, which is harmless).
    unsafe {
        libc::mallopt(libc::M_TRIM_THRESHOLD, TRIM_THRESHOLD);
        libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD);
    }
}
