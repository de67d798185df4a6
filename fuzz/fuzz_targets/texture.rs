//! Fuzzes texture decoding (PNG, JPEG, whatever `image` guesses) from bytes in memory, at
//! most 4096² and 64 MiB. Errors are fine; a panic, abort, hang or OOM is a finding.
#![no_main]

use libfuzzer_sys::fuzz_target;
use relief::scene::{InputLimits, TextureSource};

fuzz_target!(|data: &[u8]| {
    let source = TextureSource::Memory {
        name: "fuzz.png".into(),
        bytes: data.to_vec().into(),
    };
    let limits = InputLimits {
        obj_bytes: 1 << 20,
        mtl_bytes: 1 << 20,
        texture_bytes: 64 << 20,
    };
    let _ = source.decode_texels(4096, &limits);
});
