//! Fuzzes the glTF loader: the input is `fuzz/model.gltf` (a `.gltf` name: read as glTF
//! whatever it holds, a glb when it starts with the magic), with caps small enough that an
//! accepted file cannot take the fuzzer's memory. Materials whose textures are all in memory
//! are also prepared. Errors are fine; a panic, abort, hang or OOM is a finding.
#![no_main]

use libfuzzer_sys::fuzz_target;
use relief::scene::{load_model_bytes, InputLimits, ModelOptions, TextureSource};

fuzz_target!(|data: &[u8]| {
    let options = ModelOptions {
        limits: InputLimits {
            obj_bytes: 16 << 20,
            mtl_bytes: 1 << 20,
            texture_bytes: 16 << 20,
        },
        ..ModelOptions::default()
    };
    let path = std::path::Path::new("fuzz/model.gltf");
    if let Ok(model) = load_model_bytes(path, data, &options) {
        let on_disk = |t: &Option<TextureSource>| matches!(t, Some(TextureSource::File(_)));
        for material in &model.materials {
            if !on_disk(&material.albedo) && !on_disk(&material.normal_map) {
                let _ = material.prepare_with(&options.limits);
            }
        }
    }
});
