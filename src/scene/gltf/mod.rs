//! glTF 2.0 loading (`.gltf` with external or data-URI buffers and images, and `.glb`) into a
//! [`Model`]: the chosen scene's node tree flattened into draws with f64 world matrices, one
//! mesh per primitive, materials with their samplers and UV sets, and the file's cameras.
//!
//! The `gltf` crate parses and validates the JSON and reads accessors; everything it would
//! trust blindly is checked here first, so that a hostile file gets an error naming the part
//! at fault and never a panic or an unbounded allocation: the GLB container, every buffer
//! view and accessor against the bytes behind it, sparse indices, index values, image types,
//! paths leaving the model's folder, and cycles in the node graph.

use std::{collections::HashMap, path::Path, path::PathBuf};

use ::gltf::{json, Document};

use super::{
    files::shown,
    material::TextureSource,
    model::{Model, ModelOptions},
};
use crate::error::{Error, Result};

mod accessors;
mod buffers;
mod container;
mod materials;
mod nodes;
mod primitives;

use container::{check_attribute_indices, split_glb, validate};

/// Extensions relief can be required to understand: it reads them all (the emissive strength
/// only for PBR frames; Blinn-Phong shades no emission, so a strength changes nothing).
const REQUIRED_OK: [&str; 4] = [
    "KHR_materials_emissive_strength",
    "KHR_lights_punctual",
    "KHR_materials_unlit",
    "KHR_texture_transform",
];

/// Loads a glTF file already read into `bytes`; `path` names it in messages and anchors its
/// relative URIs.
pub(crate) fn load_gltf_bytes(path: &Path, bytes: &[u8], options: &ModelOptions) -> Result<Model> {
    let fail = |message: String| Error::Mesh {
        path: shown(path),
        message,
    };
    let (json_bytes, bin) = if bytes.starts_with(b"glTF") {
        split_glb(bytes).map_err(fail)?
    } else if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("glb"))
    {
        let head: Vec<String> = bytes.iter().take(4).map(|b| format!("{b:02x}")).collect();
        return Err(fail(format!(
            "not a binary glTF: it starts with {} where a .glb has the magic \"glTF\"",
            head.join(" ")
        )));
    } else {
        (bytes, None)
    };
    let mut root: json::Root =
        json::deserialize::from_slice(json_bytes).map_err(|e| fail(format!("JSON: {e}")))?;
    if let Some(missing) = root
        .extensions_required
        .iter()
        .find(|name| !REQUIRED_OK.contains(&name.as_str()))
    {
        return Err(fail(format!(
            "requires the extension {missing}, which relief does not support"
        )));
    }
    // Checked above: the crate would refuse the ones it was not built with.
    root.extensions_required.clear();
    check_attribute_indices(&root).map_err(fail)?;
    validate(&root).map_err(fail)?;
    let document = Document::from_json_without_validation(root);
    Loader {
        path,
        base: path.parent().unwrap_or(Path::new("")).to_owned(),
        options,
        document: &document,
        bin,
        buffers: Vec::new(),
        textures: HashMap::new(),
        meshes: HashMap::new(),
        // glTF's materials are metallic-roughness: `Shading::Auto` shades them with PBR.
        model: Model {
            pbr_authored: true,
            ..Model::default()
        },
        default_material: None,
        corners: std::cell::Cell::new(0),
    }
    .load()
    .map_err(fail)
}

type Failure = String;

struct Loader<'a> {
    path: &'a Path,
    base: PathBuf,
    options: &'a ModelOptions,
    document: &'a Document,
    bin: Option<&'a [u8]>,
    buffers: Vec<Vec<u8>>,
    /// Decoded image sources by image index.
    textures: HashMap<usize, TextureSource>,
    /// Mesh index in the model by (glTF mesh, primitive).
    meshes: HashMap<(usize, usize), Option<usize>>,
    model: Model,
    default_material: Option<usize>,
    /// Triangle corners built so far, over every mesh: bounded like one accessor, so that
    /// many primitives sharing large accessors cannot add up without limit.
    corners: std::cell::Cell<u64>,
}

impl Loader<'_> {
    fn load(mut self) -> std::result::Result<Model, Failure> {
        self.warn_extensions();
        self.load_buffers()?;
        self.check_views()?;
        for accessor in self.document.accessors() {
            self.check_accessor(&accessor)?;
        }
        self.load_materials()?;
        self.place_scene()?;
        if self.model.draws.is_empty() {
            return Err(format!(
                "the scene draws no triangles ({} mesh(es) in the file)",
                self.document.meshes().len()
            ));
        }
        Ok(self.model)
    }

    fn warn(&mut self, message: String) {
        let line = format!("{}: {message}", shown(self.path).display());
        if !self.model.warnings.contains(&line) {
            self.model.warnings.push(line);
        }
    }

    /// Whether the materials are shaded with PBR: asked for, or `Auto` (a glTF file's
    /// materials are authored for it).
    fn pbr(&self) -> bool {
        self.options.shading != crate::scene::Shading::BlinnPhong
    }

    fn warn_extensions(&mut self) {
        let used: Vec<String> = self.document.extensions_used().map(str::to_owned).collect();
        for name in used {
            // Read for PBR frames (its strength multiplies the emissive factor).
            let read = name == "KHR_lights_punctual"
                || name == "KHR_materials_unlit"
                || name == "KHR_texture_transform"
                || (name == "KHR_materials_emissive_strength" && self.pbr());
            if !read {
                self.warn(format!("uses {name}, which relief ignores"));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use ::gltf::mesh::Mode;

    use super::{
        container::{GLB_BIN, GLB_JSON},
        primitives::triangle_list,
        *,
    };

    #[test]
    fn strips_and_fans_become_lists_with_the_specs_winding() {
        let strip = triangle_list(&[0, 1, 2, 3, 4], Mode::TriangleStrip);
        assert_eq!(strip, [0, 1, 2, 1, 3, 2, 2, 3, 4]);
        let fan = triangle_list(&[0, 1, 2, 3], Mode::TriangleFan);
        assert_eq!(fan, [1, 2, 0, 2, 3, 0]);
        assert_eq!(triangle_list(&[0, 1, 2, 3], Mode::Triangles), [0, 1, 2]);
    }

    #[test]
    fn an_attribute_naming_a_missing_accessor_is_an_error_not_a_panic() {
        // Found by fuzzing: the crate's validation indexed the POSITION accessor unchecked.
        let json = br#"{"asset":{"version":"2.0"},"meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}]}"#;
        let error = load_gltf_bytes(Path::new("f.gltf"), json, &ModelOptions::default())
            .expect_err("refused");
        assert!(
            error.to_string().contains("accessors[0] does not exist"),
            "{error}"
        );
    }

    #[test]
    fn glb_containers_are_checked_before_they_are_read() {
        let glb = |version: u32, length: u32, chunks: &[(u32, u32, &[u8])]| {
            let mut bytes = b"glTF".to_vec();
            bytes.extend(version.to_le_bytes());
            bytes.extend(length.to_le_bytes());
            for (len, kind, data) in chunks {
                bytes.extend(len.to_le_bytes());
                bytes.extend(kind.to_le_bytes());
                bytes.extend(*data);
            }
            bytes
        };
        let good = glb(2, 22, &[(2, GLB_JSON, b"{}")]);
        assert_eq!(split_glb(&good).expect("valid").0, b"{}");
        let error = |bytes: &[u8]| split_glb(bytes).expect_err("refused");
        assert!(error(&good[..10]).contains("shorter than its 12-byte header"));
        assert!(error(&glb(1, 22, &[(2, GLB_JSON, b"{}")])).contains("version 1"));
        assert!(error(&glb(2, 900, &[(2, GLB_JSON, b"{}")])).contains("truncated"));
        assert!(error(&glb(2, 22, &[(200, GLB_JSON, b"{}")])).contains("runs past the end"));
        assert!(error(&glb(2, 4, &[])).contains("shorter than its header"));
        assert!(error(&glb(2, 22, &[(2, GLB_BIN, b"{}")])).contains("not the JSON chunk"));
    }
}
