//! Compiles every GLSL shader in `shaders/` to SPIR-V with naga, at build time.
//!
//! The stage comes from the extension (`.vert`, `.frag`, `.comp`). The variants come from the method
//! table (`src/method_table.rs`, included below): one per distinct method code with
//! `FIXED_METHOD` set, plus one reading the method from a uniform and one with `AUX_TARGETS`.
//! Every variant gets the table's `METHOD_*` constants as definitions. Each module is validated
//! with every validation flag, so a shader that naga would translate into invalid SPIR-V fails
//! the build here, with naga's message, file name, line and column, instead of failing in the
//! driver at run time. Outputs in `OUT_DIR`:
//! - `module<N>.spv`: each distinct module's words, little-endian (variants whose defines
//!   the stage does not read share one);
//! - `modules.rs`: a constant per module, and `variants.rs`: the table of variants naming
//!   them, which `src/gpu/shader.rs` embeds;
//! - `compute_<stem>.spv` and `compute.rs`: each compute shader (no variants) and a
//!   constant naming it (`PREFILTER` for prefilter.comp);
//! - `layout.rs`: the sizes naga gives the shaders' blocks and vertex inputs, which the Rust
//!   structs that fill them assert at compile time.

use std::{
    collections::{BTreeSet, HashMap},
    fmt::Write as _,
    fs,
    path::Path,
};

use naga::{
    back::spv,
    front::glsl,
    proc::Layouter,
    valid::{Capabilities, ValidationFlags, Validator},
    ShaderStage,
};

#[allow(dead_code)] // build.rs reads only some of the table's columns
mod method_table {
    include!("src/method_table.rs");
}
use method_table::METHOD_TABLE;

/// One compiled variant: file suffix, its key (a `VariantKey` expression for
/// `src/gpu/shader.rs`), name for debug labels, extra definitions.
struct Variant {
    /// The shader pair's file stem: `mesh` (mesh.vert, mesh.frag) or `sky`.
    shader: &'static str,
    suffix: String,
    /// The suffix of the vertex shader it uses: its own, or that of the variant it differs
    /// from only in the fragment stage (a tone curve), whose module it shares.
    vertex_suffix: String,
    key: String,
    label: String,
    defines: Vec<(String, String)>,
}

/// The tone curves (`ToneCurve::shader_code`, the `TONE_CURVE` definition) and their names.
const TONE_CURVES: [(u32, &str); 3] = [(0, ""), (1, "Khronos PBR Neutral"), (2, "ACES Hill")];

/// The (one light, directional lights, PBR) combinations compiled for a method code: all,
/// except PBR for the vertex method (code 0), whose Gouraud sums are Blinn-Phong's.
fn variant_flags(code: u32) -> Vec<(bool, bool, bool)> {
    let mut flags = Vec::new();
    for pbr in [false, true] {
        for one_light in [false, true] {
            for directional in [false, true] {
                if !(pbr && code == 0) {
                    flags.push((one_light, directional, pbr));
                }
            }
        }
    }
    flags
}

/// The environment behind the model (sky.vert, sky.frag), with each tone curve; one vertex
/// module.
fn sky_variants() -> Vec<Variant> {
    TONE_CURVES
        .iter()
        .map(|&(tone, tone_name)| Variant {
            shader: "sky",
            suffix: format!("tone{tone}"),
            vertex_suffix: "tone0".into(),
            key: format!("VariantKey::Sky {{ tone: {tone} }}"),
            label: match tone {
                0 => "environment background".into(),
                _ => format!("environment background, {tone_name}"),
            },
            defines: vec![("TONE_CURVE".into(), tone.to_string())],
        })
        .collect()
}

fn variants() -> Vec<Variant> {
    let mut variants = Vec::new();
    let mut codes = BTreeSet::new();
    for row in &METHOD_TABLE {
        if codes.insert(row.code) {
            // Also for a frame of exactly one light: a loop of constant length one, which the
            // driver unrolls (lavapipe ran a loop of unknown length, even of one pass, at about
            // 1.25x the frame time; README, Speed). And for frames whose lights are all
            // directional: no point-light branch, which lavapipe would run masked.
            // And with glTF's metallic-roughness BRDF (PBR) in place of Blinn-Phong, for every
            // method that lights per fragment (the vertex method's Gouraud sums are Blinn-Phong).
            for (one_light, directional, pbr) in variant_flags(row.code) {
                let mut defines = vec![("FIXED_METHOD".into(), format!("{}u", row.code))];
                // Only the vertex method's stages pass the Gouraud sums on: the others' vertices
                // carry two outputs fewer through lavapipe's serial vertex stage and setup.
                if row.define == "METHOD_VERTEX" {
                    defines.push(("GOURAUD".into(), "1".into()));
                }
                let mut suffix = format!("method{}", row.code);
                let mut label = format!("mesh, {} method", row.name);
                if pbr {
                    defines.push(("PBR".into(), "1".into()));
                    suffix.push_str(".pbr");
                    label.push_str(", PBR");
                }
                if one_light {
                    defines.push(("ONE_LIGHT".into(), "1".into()));
                    suffix.push_str(".light1");
                    label.push_str(", one light");
                }
                if directional {
                    defines.push(("DIRECTIONAL_LIGHTS".into(), "1".into()));
                    suffix.push_str(".directional");
                    label.push_str(", directional lights");
                }
                // And for PBR with the metallic-roughness, occlusion and emissive maps or
                // without, and with each tone curve (only in the fragment stage: variants
                // that differ only in it share one vertex module).
                // And for PBR lit by an environment or by the ambient colour (fragment stage
                // only too).
                let pbr_choices: &[bool] = if pbr { &[false, true] } else { &[false] };
                let mut choices = Vec::new();
                for &maps in pbr_choices {
                    for alpha in [false, true] {
                        for &environment in pbr_choices {
                            for &tone in &TONE_CURVES {
                                choices.push((maps, alpha, environment, tone));
                            }
                        }
                    }
                }
                for (maps, alpha, environment, (tone, tone_name)) in choices {
                    let mut defines = defines.clone();
                    defines.push(("TONE_CURVE".into(), tone.to_string()));
                    let (mut suffix, mut label) = (suffix.clone(), label.clone());
                    if alpha {
                        defines.push(("ALPHA_MODES".into(), "1".into()));
                        suffix.push_str(".alpha");
                        label.push_str(", alpha mask and blend");
                    }
                    if maps {
                        defines.push(("PBR_TEXTURES".into(), "1".into()));
                        suffix.push_str(".maps");
                        label.push_str(", PBR maps");
                    }
                    // The vertex stage passes the maps' coordinates only to a fragment stage
                    // that reads them (the validation layer warns of an unread output).
                    let vertex_suffix = suffix.clone();
                    if environment {
                        defines.push(("ENVIRONMENT".into(), "1".into()));
                        suffix.push_str(".environment");
                        label.push_str(", environment");
                    }
                    if tone != 0 {
                        suffix.push_str(&format!(".tone{tone}"));
                        label.push_str(&format!(", {tone_name}"));
                    }
                    let key = format!(
                        "VariantKey::Method {{ code: {}, one_light: {one_light}, directional: {directional}, pbr: {pbr}, pbr_maps: {maps}, alpha_modes: {alpha}, environment: {environment}, tone: {tone} }}",
                        row.code
                    );
                    variants.push(Variant {
                        shader: "mesh",
                        vertex_suffix,
                        suffix,
                        key,
                        label,
                        defines,
                    });
                }
            }
        }
    }
    // The method from the uniform, kept to measure against (`relief bench --compare-variants`).
    variants.push(Variant {
        shader: "mesh",
        suffix: "uniform".into(),
        vertex_suffix: "uniform".into(),
        key: "VariantKey::UniformMethod".into(),
        label: "mesh, method from a uniform".into(),
        defines: vec![("GOURAUD".into(), "1".into())],
    });
    // The same, also writing the float normal and position targets the study reads.
    variants.push(Variant {
        shader: "mesh",
        suffix: "aux".into(),
        vertex_suffix: "aux".into(),
        key: "VariantKey::Aux".into(),
        label: "mesh with normal targets".into(),
        defines: vec![
            ("AUX_TARGETS".into(), "1".into()),
            ("GOURAUD".into(), "1".into()),
        ],
    });
    variants.extend(sky_variants());
    let constants: Vec<(String, String)> = METHOD_TABLE
        .iter()
        .filter(|row| !row.define.is_empty())
        .map(|row| (row.define.to_owned(), format!("{}u", row.code)))
        .collect();
    for variant in &mut variants {
        variant.defines.extend(constants.iter().cloned());
    }
    // The variants without TONE_CURVE see it as 0 (no curve).
    for variant in &mut variants {
        if !variant.defines.iter().any(|(name, _)| name == "TONE_CURVE") {
            variant.defines.push(("TONE_CURVE".into(), "0".into()));
        }
    }
    variants
}

fn main() {
    let out_dir = std::env::var("OUT_DIR").expect("cargo sets OUT_DIR for build scripts");
    println!("cargo:rerun-if-changed=shaders");
    println!("cargo:rerun-if-changed=src/method_table.rs");
    let mut entries: Vec<_> = fs::read_dir("shaders")
        .expect("shaders/ directory is part of the crate")
        .map(|entry| entry.expect("readable shaders/ entry").path())
        .collect();
    entries.sort();
    let variants = variants();
    let mut failures = Vec::new();
    let mut layout = String::new();
    // Many variants compile to the same words (a define the stage does not read): each
    // distinct module is written and embedded once, and every variant names its module.
    let mut modules: HashMap<Vec<u8>, usize> = HashMap::new();
    let mut module_of: HashMap<String, usize> = HashMap::new();
    let mut compute = String::new();
    for path in entries {
        let stage = match path.extension().and_then(|e| e.to_str()) {
            Some("vert") => ShaderStage::Vertex,
            Some("frag") => ShaderStage::Fragment,
            Some("comp") => ShaderStage::Compute,
            _ => continue,
        };
        println!("cargo:rerun-if-changed={}", path.display());
        let stem = path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or_default();
        // A compute shader has no variants: one module, named after its file.
        if stage == ShaderStage::Compute {
            match compile(&path, stage, &[]) {
                Ok((_, words)) => {
                    let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
                    let name = format!("compute_{stem}.spv");
                    let out = Path::new(&out_dir).join(&name);
                    fs::write(&out, bytes)
                        .unwrap_or_else(|e| panic!("writing {}: {e}", out.display()));
                    writeln!(
                        compute,
                        "/// shaders/{stem}.comp, compiled.\npub const {}: &[u8] = include_bytes!(concat!(env!(\"OUT_DIR\"), \"/{name}\"));",
                        stem.to_uppercase()
                    )
                    .expect("writing to a String");
                }
                Err(message) => failures.push(message),
            }
            continue;
        }
        for variant in variants.iter().filter(|v| v.shader == stem) {
            if stage == ShaderStage::Vertex && variant.vertex_suffix != variant.suffix {
                continue;
            }
            match compile(&path, stage, &variant.defines) {
                Ok((module, words)) => {
                    let name = path.file_name().expect("a file name").to_string_lossy();
                    let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
                    let count = modules.len();
                    let index = *modules.entry(bytes).or_insert_with_key(|bytes| {
                        let out = Path::new(&out_dir).join(format!("module{count}.spv"));
                        fs::write(&out, bytes)
                            .unwrap_or_else(|e| panic!("writing {}: {e}", out.display()));
                        count
                    });
                    module_of.insert(format!("{name}.{}", variant.suffix), index);
                    if stage == ShaderStage::Vertex && variant.suffix == "uniform" {
                        layout = layout_constants(&module);
                    }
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
    let mut embedded = String::new();
    for index in 0..modules.len() {
        writeln!(
            embedded,
            "const MODULE{index}: &[u8] = include_bytes!(concat!(env!(\"OUT_DIR\"), \"/module{index}.spv\"));"
        )
        .expect("writing to a String");
    }
    write_out(&out_dir, "modules.rs", &embedded);
    write_out(&out_dir, "compute.rs", &compute);
    let module = |name: &str| module_of[name];
    let mut table = String::from("&[\n");
    for variant in &variants {
        writeln!(
            table,
            "    Variant {{ key: {}, name: {:?}, vertex: MODULE{}, fragment: MODULE{} }},",
            variant.key,
            variant.label,
            module(&format!(
                "{}.vert.{}",
                variant.shader, variant.vertex_suffix
            )),
            module(&format!("{}.frag.{}", variant.shader, variant.suffix)),
        )
        .expect("writing to a String");
    }
    table.push(']');
    write_out(&out_dir, "variants.rs", &table);
    // The shaders' METHOD_* constants, for Rust code that branches on a method code as the
    // shaders do (the CPU reference): the same names and values as the GLSL defines.
    let mut codes = String::new();
    for row in METHOD_TABLE.iter().filter(|row| !row.define.is_empty()) {
        writeln!(codes, "pub const {}: u32 = {};", row.define, row.code)
            .expect("writing to a String");
    }
    write_out(&out_dir, "method_codes.rs", &codes);
    write_out(&out_dir, "layout.rs", &layout);
}

fn write_out(out_dir: &str, name: &str, text: &str) {
    let out = Path::new(out_dir).join(name);
    fs::write(&out, text).unwrap_or_else(|e| panic!("writing {}: {e}", out.display()));
}

/// The byte sizes naga lays the shaders' blocks and vertex inputs out with, as Rust constants.
fn layout_constants(module: &naga::Module) -> String {
    let mut layouter = Layouter::default();
    layouter
        .update(module.to_ctx())
        .expect("naga lays out the types it validated");
    let type_size = |name: &str| {
        module
            .types
            .iter()
            .find(|(_, ty)| ty.name.as_deref() == Some(name))
            .map(|(handle, _)| layouter[handle].size)
            .unwrap_or_else(|| panic!("shaders/mesh.vert declares no struct {name}"))
    };
    let global_size = |name: &str| {
        module
            .global_variables
            .iter()
            .find(|(_, var)| var.name.as_deref() == Some(name))
            .map(|(_, var)| layouter[var.ty].size)
            .unwrap_or_else(|| panic!("shaders/mesh.vert declares no variable {name}"))
    };
    let inputs = [
        "vposition",
        "vnormal",
        "vtexcoord",
        "vtangent",
        "vtexcoord1",
    ]
    .map(|name| format!("({name:?}, {})", global_size(name)))
    .join(", ");
    format!(
        "/// Size of the `FrameUniforms` block in the shaders, as naga lays it out.\n\
         pub const FRAME_UNIFORMS_SIZE: u32 = {};\n\
         /// Size of one `DrawUniforms` element of the shaders' draw buffer.\n\
         pub const DRAW_UNIFORMS_SIZE: u32 = {};\n\
         /// The vertex shader's inputs, by location, with their byte sizes.\n\
         pub const VERTEX_INPUTS: [(&str, u32); 5] = [{inputs}];\n",
        type_size("FrameUniforms"),
        type_size("DrawUniforms"),
    )
}

/// The source with each `#include "NAME"` line replaced by shaders/NAME (one level: naga's
/// preprocessor has no #include). Messages' line numbers are the expanded source's.
fn expand_includes(path: &Path, source: &str) -> Result<String, String> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut out = String::with_capacity(source.len());
    for line in source.lines() {
        let included = line
            .trim()
            .strip_prefix("#include \"")
            .and_then(|rest| rest.strip_suffix('"'));
        match included {
            Some(name) => {
                let text = fs::read_to_string(dir.join(name))
                    .map_err(|e| format!("#include \"{name}\": {e}"))?;
                out.push_str(&text);
            }
            None => out.push_str(line),
        }
        out.push('\n');
    }
    Ok(out)
}

/// Parses, validates and translates one shader; the error is naga's report with the file's path.
fn compile(
    path: &Path,
    stage: ShaderStage,
    defines: &[(String, String)],
) -> Result<(naga::Module, Vec<u32>), String> {
    let fixed: Vec<_> = defines
        .iter()
        .filter(|(name, _)| !name.starts_with("METHOD_"))
        .map(|(name, value)| format!("{name}={value}"))
        .collect();
    let shown = if fixed.is_empty() {
        path.display().to_string()
    } else {
        format!("{} (with {})", path.display(), fixed.join(", "))
    };
    let source = fs::read_to_string(path).map_err(|e| format!("{shown}: {e}"))?;
    let source = expand_includes(path, &source).map_err(|e| format!("{shown}: {e}"))?;
    let mut options = glsl::Options::from(stage);
    for (name, value) in defines {
        options.defines.insert(name.clone(), value.clone());
    }
    let module = glsl::Frontend::default()
        .parse(&options, &source)
        .map_err(|e| e.emit_to_string_with_path(&source, &shown))?;
    let info = Validator::new(ValidationFlags::all(), Capabilities::all())
        .validate(&module)
        .map_err(|e| e.emit_to_string_with_path(&source, &shown))?;
    // lavapipe (Mesa 22.3) compiles a shader again every time a uniform block it branches on is
    // bound, which was one compile a frame (mesh.vert, the frame block): blocks are storage
    // buffers here, and a uniform block fails the build rather than the frame rate.
    if let Some(name) = module
        .global_variables
        .iter()
        .find(|(_, var)| var.space == naga::AddressSpace::Uniform)
        .map(|(_, var)| var.name.clone().unwrap_or_default())
    {
        return Err(format!(
            "{shown}: `{name}` is a uniform block; declare it `readonly buffer` (std430), see mesh.vert"
        ));
    }
    // No ADJUST_COORDINATE_SPACE: the shaders are written for Vulkan's clip space already (y down,
    // z in [0, 1]); naga's default flag would flip y a second time.
    let options = spv::Options {
        flags: spv::WriterFlags::empty(),
        ..spv::Options::default()
    };
    let words = spv::write_vec(&module, &info, &options, None)
        .map_err(|e| format!("{shown}: SPIR-V output: {e}"))?;
    Ok((module, words))
}
