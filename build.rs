//! Compiles every GLSL shader in `shaders/` to SPIR-V with naga, at build time.
//!
//! The stage comes from the extension (`.vert`, `.frag`). Each shader is built in every
//! variant of `VARIANTS` (`<name><suffix>.spv`). Each module is validated with every
//! validation flag, so a shader that naga would translate into invalid SPIR-V fails the build here,
//! with naga's message, file name, line and column, instead of failing in the driver at run time.
//! The words are written little-endian to `OUT_DIR/<name>.spv`; `src/gpu/shader.rs` embeds them.

use std::{fs, path::Path};

use naga::{
    back::spv,
    front::glsl,
    valid::{Capabilities, ValidationFlags, Validator},
    ShaderStage,
};

/// Each shader's variants: output suffix and preprocessor definitions.
const VARIANTS: [(&str, &[(&str, &str)]); 8] = [
    // One per shading method, the method a constant (src/gpu/shader.rs says why).
    (".vertex", &[("FIXED_METHOD", "0u")]),
    (".fragment", &[("FIXED_METHOD", "1u")]),
    (".tangent", &[("FIXED_METHOD", "2u")]),
    (".derivative", &[("FIXED_METHOD", "3u")]),
    (".lesson", &[("FIXED_METHOD", "4u")]),
    (".lesson-mv", &[("FIXED_METHOD", "5u")]),
    // The method from the uniform, kept to measure against (`relief bench --compare-variants`).
    (".uniform", &[]),
    // The same, also writing the float normal and position targets the study reads.
    (".aux", &[("AUX_TARGETS", "1")]),
];

fn main() {
    let out_dir = std::env::var("OUT_DIR").expect("cargo sets OUT_DIR for build scripts");
    println!("cargo:rerun-if-changed=shaders");
    let mut entries: Vec<_> = fs::read_dir("shaders")
        .expect("shaders/ directory is part of the crate")
        .map(|entry| entry.expect("readable shaders/ entry").path())
        .collect();
    entries.sort();
    let mut failures = Vec::new();
    for path in entries {
        let stage = match path.extension().and_then(|e| e.to_str()) {
            Some("vert") => ShaderStage::Vertex,
            Some("frag") => ShaderStage::Fragment,
            _ => continue,
        };
        println!("cargo:rerun-if-changed={}", path.display());
        for (suffix, defines) in VARIANTS {
            match compile(&path, stage, defines) {
                Ok(words) => {
                    let name = path.file_name().expect("a file name").to_string_lossy();
                    let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
                    let out = Path::new(&out_dir).join(format!("{name}{suffix}.spv"));
                    fs::write(&out, bytes)
                        .unwrap_or_else(|e| panic!("writing {}: {e}", out.display()));
                }
                Err(message) => {
                    // One report per file: the other variants would mostly repeat it.
                    failures.push(message);
                    break;
                }
            }
        }
    }
    if !failures.is_empty() {
        for message in &failures {
            eprintln!("{message}");
        }
        // A panic message is what cargo shows for a failed build script; keep it to the summary.
        panic!(
            "{} shader(s) failed to compile; see the errors above",
            failures.len()
        );
    }
}

/// Parses, validates and translates one shader; the error is naga's report with the file's path.
fn compile(path: &Path, stage: ShaderStage, defines: &[(&str, &str)]) -> Result<Vec<u32>, String> {
    let shown = if defines.is_empty() {
        path.display().to_string()
    } else {
        let names: Vec<_> = defines
            .iter()
            .map(|(name, value)| format!("{name}={value}"))
            .collect();
        format!("{} (with {})", path.display(), names.join(", "))
    };
    let source = fs::read_to_string(path).map_err(|e| format!("{shown}: {e}"))?;
    let mut options = glsl::Options::from(stage);
    for (name, value) in defines {
        options
            .defines
            .insert((*name).to_owned(), (*value).to_owned());
    }
    let module = glsl::Frontend::default()
        .parse(&options, &source)
        .map_err(|e| e.emit_to_string_with_path(&source, &shown))?;
    let info = Validator::new(ValidationFlags::all(), Capabilities::all())
        .validate(&module)
        .map_err(|e| e.emit_to_string_with_path(&source, &shown))?;
    // No ADJUST_COORDINATE_SPACE: the shaders are written for Vulkan's clip space already (y down,
    // z in [0, 1]); naga's default flag would flip y a second time.
    let options = spv::Options {
        flags: spv::WriterFlags::empty(),
        ..spv::Options::default()
    };
    spv::write_vec(&module, &info, &options, None)
        .map_err(|e| format!("{shown}: SPIR-V output: {e}"))
}
