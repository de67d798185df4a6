//! Fuzzes the OBJ and MTL loaders: the input up to its first 0x00 byte is `fuzz/model.obj`,
//! the rest is `fuzz/model.mtl` (no 0x00: all OBJ, empty MTL). Materials whose textures are
//! all in memory are also prepared. Errors are fine; a panic, abort, hang or OOM is a finding.
#![no_main]

use libfuzzer_sys::fuzz_target;
use relief::scene::{load_obj_in_memory, TextureSource};

fuzz_target!(|data: &[u8]| {
    let (obj, mtl) = match data.iter().position(|&b| b == 0) {
        Some(i) => (&data[..i], &data[i + 1..]),
        None => (data, &[][..]),
    };
    let path = std::path::Path::new("fuzz/model.obj");
    if let Ok(loaded) = load_obj_in_memory(path, obj, &[("model.mtl", mtl)]) {
        let on_disk = |t: &Option<TextureSource>| matches!(t, Some(TextureSource::File(_)));
        if !loaded.materials.iter().any(|m| on_disk(&m.albedo) || on_disk(&m.normal_map)) {
            for material in &loaded.materials {
                let _ = material.prepare();
            }
        }
    }
});
