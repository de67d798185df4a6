//! glTF 2.0 loading (`.gltf` with external or data-URI buffers and images, and `.glb`) into a
//! [`Model`]: the chosen scene's node tree flattened into draws with f64 world matrices, one
//! mesh per primitive, materials with their samplers and UV sets, and the file's cameras.
//!
//! The `gltf` crate parses and validates the JSON and reads accessors; everything it would
//! trust blindly is checked here first, so that a hostile file gets an error naming the part
//! at fault and never a panic or an unbounded allocation: the GLB container, every buffer
//! view and accessor against the bytes behind it, sparse indices, index values, image types,
//! paths leaving the model's folder, and cycles in the node graph.

use std::{
    collections::HashMap,
    path::{Component, Path, PathBuf},
};

use ::gltf::{
    accessor::{DataType, Dimensions},
    json,
    mesh::Mode,
    texture::{MagFilter, MinFilter, WrappingMode},
    Document,
};
use base64::Engine as _;
use glam::{DMat4, DQuat, DVec3, Vec3};

use super::{
    files::{read_capped, shown, InputKind},
    material::{Filter, MaterialDesc, SamplerDesc, TextureSource, UvSet, Wrap},
    mesh::{Mesh, Vertex},
    model::{Model, ModelCamera, ModelDraw, ModelOptions},
};
use crate::error::{Error, Result};

/// Extensions relief can be required to understand: it shades no emissive light at all, so
/// a strength for it changes nothing.
const REQUIRED_OK: [&str; 1] = ["KHR_materials_emissive_strength"];

const GLB_JSON: u32 = 0x4E4F_534A;
const GLB_BIN: u32 = 0x004E_4942;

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
        model: Model::default(),
        default_material: None,
        corners: std::cell::Cell::new(0),
    }
    .load()
    .map_err(fail)
}

/// The GLB container (glTF 2.0, "Binary glTF Layout"): header, a JSON chunk, and an optional
/// BIN chunk; unknown chunks are skipped.
fn split_glb(bytes: &[u8]) -> std::result::Result<(&[u8], Option<&[u8]>), String> {
    let word = |at: usize| -> Option<u32> {
        let slice = bytes.get(at..at.checked_add(4)?)?;
        Some(u32::from_le_bytes(slice.try_into().ok()?))
    };
    let (Some(version), Some(length)) = (word(4), word(8)) else {
        return Err(format!(
            "truncated .glb: {} bytes, shorter than its 12-byte header",
            bytes.len()
        ));
    };
    if version != 2 {
        return Err(format!("glb version {version}; relief reads version 2"));
    }
    let length = length as usize;
    if length > bytes.len() {
        return Err(format!(
            "truncated .glb: its header says {length} bytes, the file has {}",
            bytes.len()
        ));
    }
    if length < 12 {
        return Err(format!("glb length {length} is shorter than its header"));
    }
    let (mut json, mut bin) = (None, None);
    let mut at = 12usize;
    let mut index = 0;
    while at < length {
        let (Some(chunk_length), Some(kind)) = (word(at), word(at + 4)) else {
            return Err(format!("glb chunk {index}: its header runs past the end"));
        };
        let start = at + 8;
        let end = start as u64 + u64::from(chunk_length);
        if end > length as u64 {
            return Err(format!(
                "glb chunk {index} of {chunk_length} bytes runs past the end of the file ({} bytes left)",
                length.saturating_sub(start)
            ));
        }
        let data = &bytes[start..end as usize];
        match (index, kind) {
            (0, GLB_JSON) => json = Some(data),
            (0, _) => return Err("glb chunk 0 is not the JSON chunk".into()),
            (1, GLB_BIN) => bin = Some(data),
            _ => {}
        }
        at = end as usize;
        index += 1;
    }
    let json = json.ok_or("glb has no JSON chunk")?;
    Ok((json, bin))
}

/// Every attribute's accessor index is in range: the crate's validation indexes the
/// POSITION accessor before it checks the index (a panic, found by fuzzing).
fn check_attribute_indices(root: &json::Root) -> std::result::Result<(), String> {
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            for index in primitive.attributes.values() {
                if index.value() >= root.accessors.len() {
                    return Err(format!(
                        "invalid glTF: meshes[{m}].primitives[{p}].attributes: accessors[{}] does not exist (there are {})",
                        index.value(),
                        root.accessors.len()
                    ));
                }
            }
        }
    }
    Ok(())
}

/// The crate's own validation (indices in range, required fields, enum values), reported
/// with the JSON path of the first few problems.
fn validate(root: &json::Root) -> std::result::Result<(), String> {
    use json::validation::Validate as _;
    let mut errors = Vec::new();
    root.validate(root, json::Path::new, &mut |path, error| {
        errors.push(format!("{}: {error}", path()))
    });
    if errors.is_empty() {
        return Ok(());
    }
    let more = match errors.len() {
        1 => String::new(),
        n => format!(" (and {} more)", n - 1),
    };
    Err(format!("invalid glTF: {}{more}", errors[0]))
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

    fn warn_extensions(&mut self) {
        let used: Vec<String> = self.document.extensions_used().map(str::to_owned).collect();
        for name in used {
            self.warn(format!("uses {name}, which relief ignores"));
        }
    }

    /// Reads a URI (a data URI, or a path relative to the model's folder) within the caps.
    fn read_uri(
        &self,
        uri: &str,
        what: &str,
        declared: Option<usize>,
    ) -> std::result::Result<Vec<u8>, Failure> {
        let cap = self.options.limits.obj_bytes;
        if let Some(rest) = uri.strip_prefix("data:") {
            let (header, payload) = rest
                .split_once(',')
                .ok_or_else(|| format!("{what}: a data URI without a comma"))?;
            if !header.ends_with(";base64") {
                return Err(format!("{what}: a data URI that is not base64 ({header})"));
            }
            if (payload.len() as u64 / 4) * 3 > cap {
                return Err(format!(
                    "{what}: a data URI of {} bytes, over the limit of {} MiB (--max-obj-mib raises it)",
                    payload.len(),
                    cap >> 20
                ));
            }
            return base64::engine::general_purpose::STANDARD
                .decode(payload.trim_end())
                .map_err(|e| format!("{what}: the data URI is not valid base64 ({e})"));
        }
        let path = self.resolve(uri, what)?;
        if let Some(declared) = declared {
            if declared as u64 > cap {
                return Err(format!(
                    "{what}: byteLength {declared} is over the limit of {} MiB (--max-obj-mib raises it)",
                    cap >> 20
                ));
            }
        }
        read_capped(&path, InputKind::Gltf, &self.options.limits)
            .map_err(|e| format!("{what}: {e}"))
    }

    /// A URI that names a file, as a path: percent-decoded, relative to the model's folder,
    /// and inside it unless the options allow otherwise.
    fn resolve(&self, uri: &str, what: &str) -> std::result::Result<PathBuf, Failure> {
        if uri.contains("://") {
            return Err(format!(
                "{what}: the URI {uri:?} is not a file or a data URI"
            ));
        }
        let decoded = percent_encoding::percent_decode_str(uri)
            .decode_utf8()
            .map_err(|_| format!("{what}: the URI {uri:?} is not UTF-8 once decoded"))?;
        let relative = Path::new(decoded.as_ref());
        if !self.options.allow_outside {
            let mut depth = 0i32;
            let mut escapes = relative.is_absolute();
            for component in relative.components() {
                match component {
                    Component::ParentDir => depth -= 1,
                    Component::Normal(_) => depth += 1,
                    Component::CurDir => {}
                    Component::RootDir | Component::Prefix(_) => escapes = true,
                }
                escapes |= depth < 0;
            }
            // A symbolic link inside the folder can lead out of it too.
            let joined = self.base.join(relative);
            let folder = if self.base.as_os_str().is_empty() {
                Path::new(".")
            } else {
                &self.base
            };
            if let (Ok(target), Ok(folder)) = (joined.canonicalize(), folder.canonicalize()) {
                escapes |= !target.starts_with(folder);
            }
            if escapes {
                return Err(format!(
                    "{what}: {uri:?} is outside the model's folder (--allow-outside permits it)"
                ));
            }
        }
        Ok(self.base.join(relative))
    }

    fn load_buffers(&mut self) -> std::result::Result<(), Failure> {
        let json = self.document.as_json();
        for (i, buffer) in json.buffers.iter().enumerate() {
            let declared = buffer.byte_length.0 as usize;
            let what = format!("buffers[{i}]");
            let data = match &buffer.uri {
                Some(uri) => self.read_uri(uri, &what, Some(declared))?,
                // Only the first buffer may be the BIN chunk (glTF 2.0, "GLB-stored Buffer").
                None if i > 0 => {
                    return Err(format!(
                        "{what} has no uri; only buffers[0] may be the glb's BIN chunk"
                    ))
                }
                None => self
                    .bin
                    .ok_or_else(|| format!("{what} is the glb's BIN chunk, and the file has none"))?
                    .to_vec(),
            };
            if data.len() < declared {
                return Err(format!(
                    "{what} has {} bytes, fewer than its byteLength {declared}",
                    data.len()
                ));
            }
            self.buffers.push(data);
        }
        Ok(())
    }

    fn check_views(&self) -> std::result::Result<(), Failure> {
        for view in self.document.views() {
            let buffer = &self.buffers[view.buffer().index()];
            // In u128: offsets are up to 2^64 in a hostile file, and must not wrap.
            let end = view.offset() as u128 + view.length() as u128;
            if end > buffer.len() as u128 {
                return Err(format!(
                    "bufferViews[{}] ends at byte {end}, past the end of buffers[{}] ({} bytes)",
                    view.index(),
                    view.buffer().index(),
                    buffer.len()
                ));
            }
        }
        Ok(())
    }

    /// Every accessor reads inside its buffer view, holds no more elements than the caps
    /// allow (checked before anything is allocated), and its sparse indices are increasing
    /// and in range: what the crate's reader assumes.
    fn check_accessor(&self, accessor: &::gltf::Accessor<'_>) -> std::result::Result<(), Failure> {
        let what = format!("accessors[{}]", accessor.index());
        let count = accessor.count() as u64;
        let element = accessor.size() as u64;
        // A vertex takes 56 bytes once built; bound the elements by the file cap.
        let most = (self.options.limits.obj_bytes / 16).max(1);
        if count == 0 {
            return Err(format!("{what} has count 0"));
        }
        if count > most {
            return Err(format!(
                "{what} has {count} elements, over the limit of {most} (--max-obj-mib raises it)"
            ));
        }
        if let Some(view) = accessor.view() {
            let stride = view.stride().map_or(element, |s| s as u64);
            if stride < element {
                return Err(format!(
                    "{what}: bufferViews[{}] has byteStride {stride}, less than the element's {element} bytes",
                    view.index()
                ));
            }
            let end = accessor.offset() as u128
                + u128::from(stride) * u128::from(count - 1)
                + u128::from(element);
            if end > view.length() as u128 {
                return Err(format!(
                    "{what} reads {end} bytes of bufferViews[{}], which has {}",
                    view.index(),
                    view.length()
                ));
            }
        }
        if let Some(sparse) = accessor.sparse() {
            let sparse_count = sparse.count() as u64;
            if sparse_count == 0 || sparse_count > count {
                return Err(format!(
                    "{what}: sparse count {sparse_count} is not in 1..={count}"
                ));
            }
            let indices = sparse.indices();
            let index_size = match indices.index_type() {
                ::gltf::accessor::sparse::IndexType::U8 => 1u64,
                ::gltf::accessor::sparse::IndexType::U16 => 2,
                ::gltf::accessor::sparse::IndexType::U32 => 4,
            };
            let in_view = |view: ::gltf::buffer::View<'_>,
                           offset: usize,
                           bytes: u64,
                           part: &str| {
                if view.stride().is_some() {
                    return Err(format!(
                        "{what}: the sparse {part}' bufferViews[{}] has a byteStride, which glTF forbids there",
                        view.index()
                    ));
                }
                let end = offset as u128 + u128::from(bytes);
                if end > view.length() as u128 {
                    return Err(format!(
                        "{what}: the sparse {part} read {end} bytes of bufferViews[{}], which has {}",
                        view.index(),
                        view.length()
                    ));
                }
                let start = view.offset() + offset;
                Ok(&self.buffers[view.buffer().index()][start..start + bytes as usize])
            };
            let index_bytes = in_view(
                indices.view(),
                indices.offset(),
                sparse_count * index_size,
                "indices",
            )?;
            let values = sparse.values();
            in_view(
                values.view(),
                values.offset(),
                sparse_count * element,
                "values",
            )?;
            let mut last: Option<u64> = None;
            for chunk in index_bytes.chunks_exact(index_size as usize) {
                let index = chunk
                    .iter()
                    .rev()
                    .fold(0u64, |value, byte| value << 8 | u64::from(*byte));
                if index >= count || last.is_some_and(|last| index <= last) {
                    return Err(format!(
                        "{what}: sparse index {index} is out of order or not below the count {count}"
                    ));
                }
                last = Some(index);
            }
        }
        Ok(())
    }

    fn texture(
        &mut self,
        texture: &::gltf::Texture<'_>,
    ) -> std::result::Result<TextureSource, Failure> {
        let index = texture.source().index();
        if let Some(source) = self.textures.get(&index) {
            return Ok(source.clone());
        }
        let json = &self.document.as_json().images[index];
        let what = format!("images[{index}]");
        let check_type = |mime: &str| match mime {
            "image/png" | "image/jpeg" => Ok(()),
            other => Err(format!(
                "{what} is {other}; relief decodes PNG and JPEG images"
            )),
        };
        let name = format!("{} {what}", shown(self.path).display());
        let source = match (&json.buffer_view, &json.uri) {
            (Some(view), _) => {
                let mime = json.mime_type.as_ref().map(|m| m.0.as_str());
                check_type(
                    mime.ok_or_else(|| format!("{what} has a bufferView and no mimeType"))?,
                )?;
                let view = self
                    .document
                    .views()
                    .nth(view.value())
                    .ok_or_else(|| format!("{what}: no bufferViews[{}]", view.value()))?;
                let start = view.offset();
                let bytes =
                    self.buffers[view.buffer().index()][start..start + view.length()].to_vec();
                TextureSource::Memory {
                    name,
                    bytes: bytes.into(),
                }
            }
            (None, Some(uri)) if uri.starts_with("data:") => {
                let mime = uri[5..].split([';', ',']).next().unwrap_or("");
                check_type(mime)?;
                TextureSource::Memory {
                    name,
                    bytes: self.read_uri(uri, &what, None)?.into(),
                }
            }
            (None, Some(uri)) => {
                if let Some(mime) = json.mime_type.as_ref() {
                    check_type(&mime.0)?;
                }
                let path = self.resolve(uri, &what)?;
                if !path.is_file() {
                    return Err(format!("{what}: {} is not there", shown(&path).display()));
                }
                TextureSource::File(path)
            }
            (None, None) => return Err(format!("{what} has neither a uri nor a bufferView")),
        };
        self.textures.insert(index, source.clone());
        Ok(source)
    }

    fn load_materials(&mut self) -> std::result::Result<(), Failure> {
        let document = self.document;
        let mut unshaded = false;
        for material in document.materials() {
            let what = format!(
                "materials[{}]{}",
                material.index().unwrap_or(0),
                material
                    .name()
                    .map(|n| format!(" ({n})"))
                    .unwrap_or_default()
            );
            let pbr = material.pbr_metallic_roughness();
            let mut desc = MaterialDesc {
                base_color: {
                    let [r, g, b, _] = pbr.base_color_factor();
                    [r, g, b]
                },
                double_sided: material.double_sided(),
                ..MaterialDesc::default()
            };
            if let Some(info) = pbr.base_color_texture() {
                desc.albedo = Some(self.texture(&info.texture())?);
                desc.albedo_uv = uv_set(info.tex_coord(), &what)?;
                desc.albedo_sampler = sampler(&info.texture().sampler());
            }
            if let Some(normal) = material.normal_texture() {
                desc.normal_map = Some(self.texture(&normal.texture())?);
                desc.normal_uv = uv_set(normal.tex_coord(), &what)?;
                desc.normal_sampler = sampler(&normal.texture().sampler());
                desc.normal_scale = normal.scale();
            }
            match material.alpha_mode() {
                ::gltf::material::AlphaMode::Opaque => {}
                mode => self.warn(format!("{what}: alphaMode {mode:?} is drawn opaque")),
            }
            unshaded |= pbr.metallic_roughness_texture().is_some()
                || pbr.metallic_factor() != 1.0
                || pbr.roughness_factor() != 1.0
                || material.occlusion_texture().is_some()
                || material.emissive_texture().is_some()
                || material.emissive_factor() != [0.0; 3];
            self.model.materials.push(desc);
        }
        if unshaded {
            self.warn(
                "metallic-roughness, occlusion and emissive are not shaded by relief's Blinn-Phong; they are ignored".into(),
            );
        }
        Ok(())
    }

    fn place_scene(&mut self) -> std::result::Result<(), Failure> {
        let document = self.document;
        let count = document.scenes().len();
        let scene = match self.options.scene {
            Some(n) => document
                .scenes()
                .nth(n)
                .ok_or_else(|| format!("has no scene {n} (it has {count})"))?,
            None => document
                .default_scene()
                .or_else(|| document.scenes().next())
                .ok_or("has no scene to draw")?,
        };
        self.model.cameras = vec![None; document.cameras().len()];
        let mut visited = vec![false; document.nodes().len()];
        let mut stack: Vec<(::gltf::Node<'_>, DMat4)> =
            scene.nodes().map(|node| (node, DMat4::IDENTITY)).collect();
        stack.reverse();
        while let Some((node, parent)) = stack.pop() {
            let what = format!("nodes[{}]", node.index());
            if std::mem::replace(&mut visited[node.index()], true) {
                return Err(format!(
                    "{what} is reached twice: the node graph has a cycle or a node with two parents"
                ));
            }
            let world = parent * local_matrix(&node.transform(), &what)?;
            let singular = world.determinant() == 0.0;
            if singular && node.mesh().is_some() {
                // glTF allows scale 0 (it hides a node, in animation): nothing to draw.
                self.warn(format!("{what} has a zero scale: its mesh is not drawn"));
            }
            if let Some(mesh) = node.mesh().filter(|_| !singular) {
                for primitive in mesh.primitives() {
                    if let Some(index) = self.primitive_mesh(&mesh, &primitive)? {
                        let material = match primitive.material().index() {
                            Some(m) => m,
                            None => self.default_material(),
                        };
                        self.model.draws.push(ModelDraw {
                            mesh: index,
                            material,
                            indices: None,
                            model: world,
                        });
                    }
                }
            }
            if let Some(camera) = node.camera() {
                self.place_camera(&camera, world);
            }
            let children: Vec<_> = node.children().collect();
            stack.extend(children.into_iter().rev().map(|child| (child, world)));
        }
        Ok(())
    }

    /// glTF's default material: white, no textures, single-sided.
    fn default_material(&mut self) -> usize {
        *self.default_material.get_or_insert_with(|| {
            self.model.materials.push(MaterialDesc {
                double_sided: false,
                ..MaterialDesc::default()
            });
            self.model.materials.len() - 1
        })
    }

    fn place_camera(&mut self, camera: &::gltf::Camera<'_>, world: DMat4) {
        if self.model.cameras[camera.index()].is_some() {
            return;
        }
        if let ::gltf::camera::Projection::Perspective(perspective) = camera.projection() {
            let (yfov, near) = (perspective.yfov(), perspective.znear());
            let usable = yfov > 0.0
                && yfov < std::f32::consts::PI
                && near > 0.0
                && near.is_finite()
                && perspective
                    .zfar()
                    .is_none_or(|far| far > near && far.is_finite());
            if !usable {
                let line = format!(
                    "cameras[{}]: yfov {yfov}, znear {near}, zfar {:?} make no perspective; it is left out",
                    camera.index(),
                    perspective.zfar()
                );
                self.warn(line);
                return;
            }
            let slot = &mut self.model.cameras[camera.index()];
            *slot = Some(ModelCamera {
                name: camera.name().map(str::to_owned),
                eye: world.transform_point3(DVec3::ZERO),
                forward: world
                    .transform_vector3(DVec3::NEG_Z)
                    .normalize_or(DVec3::NEG_Z),
                up: world.transform_vector3(DVec3::Y).normalize_or(DVec3::Y),
                fov_y_degrees: perspective.yfov().to_degrees(),
                near: perspective.znear(),
                far: perspective.zfar(),
            });
        }
    }

    /// The model's mesh for a primitive, built the first time a node draws it; `None` for a
    /// primitive that draws no triangles (points, lines).
    fn primitive_mesh(
        &mut self,
        mesh: &::gltf::Mesh<'_>,
        primitive: &::gltf::Primitive<'_>,
    ) -> std::result::Result<Option<usize>, Failure> {
        let key = (mesh.index(), primitive.index());
        if let Some(index) = self.meshes.get(&key) {
            return Ok(*index);
        }
        let what = format!("meshes[{}].primitives[{}]", key.0, key.1);
        let built = match primitive.mode() {
            Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan => {
                let material = primitive
                    .material()
                    .index()
                    .and_then(|m| self.model.materials.get(m));
                let tangent_set = material.map_or(UvSet::First, |m| m.normal_uv);
                let mesh = self.build_mesh(primitive, tangent_set, &what)?;
                self.model.meshes.push(mesh);
                Some(self.model.meshes.len() - 1)
            }
            mode => {
                self.warn(format!("{what}: mode {mode:?} draws no triangles; skipped"));
                None
            }
        };
        self.meshes.insert(key, built);
        Ok(built)
    }

    fn build_mesh(
        &self,
        primitive: &::gltf::Primitive<'_>,
        tangent_set: UvSet,
        what: &str,
    ) -> std::result::Result<Mesh, Failure> {
        for (semantic, accessor) in primitive.attributes() {
            check_attribute(&semantic, &accessor, what)?;
        }
        if let Some(indices) = primitive.indices() {
            if indices.view().is_none() && indices.sparse().is_none() {
                return Err(format!(
                    "{what}: indices accessors[{}] has no bufferView (all zeros)",
                    indices.index()
                ));
            }
            if indices.view().is_some_and(|v| v.stride().is_some()) {
                return Err(format!(
                    "{what}: indices accessors[{}] is in a bufferView with a byteStride, which glTF forbids",
                    indices.index()
                ));
            }
            let ok = indices.dimensions() == Dimensions::Scalar
                && matches!(
                    indices.data_type(),
                    DataType::U8 | DataType::U16 | DataType::U32
                )
                && !indices.normalized();
            if !ok {
                return Err(format!(
                    "{what}: indices accessors[{}] are not unsigned integer scalars",
                    indices.index()
                ));
            }
        }
        let reader = primitive.reader(|buffer| self.buffers.get(buffer.index()).map(Vec::as_slice));
        let missing = |part: &str| format!("{what}: cannot read {part}");
        let positions: Vec<[f32; 3]> = match reader.read_positions() {
            Some(positions) => positions.collect(),
            None if primitive.get(&::gltf::Semantic::Positions).is_some() => {
                return Err(format!("{what}: POSITION has no bufferView (all zeros)"))
            }
            None => return Err(format!("{what} has no POSITION")),
        };
        if positions.iter().flatten().any(|c| !c.is_finite()) {
            return Err(format!("{what}: POSITION holds a value that is not finite"));
        }
        let vertex_count = positions.len();
        let same_count = |name: &str, len: usize| {
            if len == vertex_count {
                Ok(())
            } else {
                Err(format!(
                    "{what}: {name} has {len} elements, POSITION {vertex_count}"
                ))
            }
        };
        let normals: Option<Vec<[f32; 3]>> = reader.read_normals().map(Iterator::collect);
        let tangents: Option<Vec<[f32; 4]>> = reader.read_tangents().map(Iterator::collect);
        if let Some(normals) = &normals {
            if !normals.iter().flatten().all(|c| c.is_finite())
                || normals
                    .iter()
                    .any(|n| Vec3::from(*n).length_squared() < 1e-12)
            {
                return Err(format!(
                    "{what}: NORMAL holds a value that is not finite or has no length"
                ));
            }
        }
        if tangents
            .as_ref()
            .is_some_and(|t| !t.iter().flatten().all(|c| c.is_finite()))
        {
            return Err(format!("{what}: TANGENT holds a value that is not finite"));
        }
        // glTF's v runs down the image; relief's (OBJ's) up.
        let read_uvs = |set: u32| -> Option<Vec<[f32; 2]>> {
            reader
                .read_tex_coords(set)
                .map(|uvs| uvs.into_f32().map(|[u, v]| [u, 1.0 - v]).collect())
        };
        let uvs0 = read_uvs(0);
        let uvs1 = read_uvs(1);
        for (set, uvs) in [(0, &uvs0), (1, &uvs1)] {
            if uvs
                .as_ref()
                .is_some_and(|uvs| !uvs.iter().flatten().all(|c| c.is_finite()))
            {
                return Err(format!(
                    "{what}: TEXCOORD_{set} holds a value that is not finite"
                ));
            }
        }
        for (name, len) in [
            ("NORMAL", normals.as_ref().map(Vec::len)),
            ("TANGENT", tangents.as_ref().map(Vec::len)),
            ("TEXCOORD_0", uvs0.as_ref().map(Vec::len)),
            ("TEXCOORD_1", uvs1.as_ref().map(Vec::len)),
        ] {
            if let Some(len) = len {
                same_count(name, len)?;
            }
        }
        let list: Vec<u32> = match reader.read_indices() {
            Some(indices) => indices.into_u32().collect(),
            None => (0..vertex_count as u32).collect(),
        };
        if primitive.indices().is_some() && list.is_empty() {
            return Err(missing("its indices"));
        }
        if let Some(bad) = list.iter().find(|&&i| i as usize >= vertex_count) {
            return Err(format!(
                "{what}: index {bad} is past the {vertex_count} vertices"
            ));
        }
        let triangles = triangle_list(&list, primitive.mode());
        let most = (self.options.limits.obj_bytes / 16).max(1);
        let corners = self.corners.get() + triangles.len() as u64;
        if corners > most {
            return Err(format!(
                "{what}: the meshes reach {corners} triangle corners in all, over the limit of {most} (--max-obj-mib raises it)"
            ));
        }
        self.corners.set(corners);
        let zeros = vec![[0.0f32; 2]; vertex_count];
        let uvs0 = uvs0.unwrap_or_else(|| zeros.clone());
        let uvs1 = uvs1.unwrap_or(zeros);
        if let (Some(normals), Some(tangents)) = (&normals, &tangents) {
            // Supplied tangents are used as given: the map was baked against them.
            let vertices = (0..vertex_count)
                .map(|i| {
                    let [x, y, z, w] = tangents[i];
                    Vertex {
                        position: positions[i],
                        normal: normals[i],
                        uv: uvs0[i],
                        tangent: [x, y, z, if w < 0.0 { -1.0 } else { 1.0 }],
                        uv1: uvs1[i],
                    }
                })
                .collect();
            return Ok(Mesh {
                vertices,
                indices: triangles,
            });
        }
        let corner = |values: &Vec<[f32; 2]>| -> Vec<[f32; 2]> {
            triangles.iter().map(|&i| values[i as usize]).collect()
        };
        let corner_positions: Vec<[f32; 3]> =
            triangles.iter().map(|&i| positions[i as usize]).collect();
        let corner_normals = match &normals {
            Some(normals) => triangles.iter().map(|&i| normals[i as usize]).collect(),
            // No normals: flat ones, and any tangents ignored (glTF 2.0, "Meshes").
            None => corner_positions
                .chunks_exact(3)
                .flat_map(|t| {
                    let [a, b, c] = [t[0], t[1], t[2]].map(Vec3::from);
                    [(b - a).cross(c - a).normalize_or_zero().to_array(); 3]
                })
                .collect(),
        };
        Ok(Mesh::from_corners(
            &corner_positions,
            corner_normals,
            (&corner(&uvs0), &corner(&uvs1)),
            tangent_set,
        ))
    }
}

/// An attribute's accessor type must be one the spec allows for it (the reader would
/// otherwise reinterpret the bytes).
fn check_attribute(
    semantic: &::gltf::Semantic,
    accessor: &::gltf::Accessor<'_>,
    what: &str,
) -> std::result::Result<(), Failure> {
    use ::gltf::Semantic;
    let (dimensions, data_type, normalized) = (
        accessor.dimensions(),
        accessor.data_type(),
        accessor.normalized(),
    );
    let ok = match semantic {
        Semantic::Positions | Semantic::Normals => {
            dimensions == Dimensions::Vec3 && data_type == DataType::F32
        }
        Semantic::Tangents => dimensions == Dimensions::Vec4 && data_type == DataType::F32,
        Semantic::TexCoords(_) => {
            dimensions == Dimensions::Vec2
                && (data_type == DataType::F32
                    || (normalized && matches!(data_type, DataType::U8 | DataType::U16)))
        }
        _ => true,
    };
    if ok {
        Ok(())
    } else {
        Err(format!(
            "{what}: {semantic:?} is accessors[{}] of {dimensions:?} {data_type:?}{}, which glTF does not allow for it",
            accessor.index(),
            if normalized { " normalized" } else { "" }
        ))
    }
}

/// Triangles as a list, from a list, a strip or a fan (glTF 2.0, "Topology Types").
fn triangle_list(indices: &[u32], mode: Mode) -> Vec<u32> {
    let n = indices.len();
    match mode {
        Mode::TriangleStrip => (0..n.saturating_sub(2))
            .flat_map(|i| {
                let odd = i % 2;
                [indices[i], indices[i + 1 + odd], indices[i + 2 - odd]]
            })
            .collect(),
        Mode::TriangleFan => (0..n.saturating_sub(2))
            .flat_map(|i| [indices[i + 1], indices[i + 2], indices[0]])
            .collect(),
        _ => indices[..n / 3 * 3].to_vec(),
    }
}

fn uv_set(tex_coord: u32, what: &str) -> std::result::Result<UvSet, Failure> {
    match tex_coord {
        0 => Ok(UvSet::First),
        1 => Ok(UvSet::Second),
        n => Err(format!(
            "{what}: a texture reads TEXCOORD_{n}; relief reads TEXCOORD_0 and TEXCOORD_1"
        )),
    }
}

fn sampler(sampler: &::gltf::texture::Sampler<'_>) -> SamplerDesc {
    let wrap = |mode| match mode {
        WrappingMode::Repeat => Wrap::Repeat,
        WrappingMode::MirroredRepeat => Wrap::MirroredRepeat,
        WrappingMode::ClampToEdge => Wrap::ClampToEdge,
    };
    let default = SamplerDesc::default();
    let (min, mipmap) = match sampler.min_filter() {
        None => (default.min, default.mipmap),
        Some(MinFilter::Nearest) => (Filter::Nearest, None),
        Some(MinFilter::Linear) => (Filter::Linear, None),
        Some(MinFilter::NearestMipmapNearest) => (Filter::Nearest, Some(Filter::Nearest)),
        Some(MinFilter::LinearMipmapNearest) => (Filter::Linear, Some(Filter::Nearest)),
        Some(MinFilter::NearestMipmapLinear) => (Filter::Nearest, Some(Filter::Linear)),
        Some(MinFilter::LinearMipmapLinear) => (Filter::Linear, Some(Filter::Linear)),
    };
    SamplerDesc {
        wrap_u: wrap(sampler.wrap_s()),
        wrap_v: wrap(sampler.wrap_t()),
        mag: match sampler.mag_filter() {
            Some(MagFilter::Nearest) => Filter::Nearest,
            Some(MagFilter::Linear) | None => Filter::Linear,
        },
        min,
        mipmap,
    }
}

/// A node's local matrix in f64, from its matrix or its translation, rotation and scale.
fn local_matrix(
    transform: &::gltf::scene::Transform,
    what: &str,
) -> std::result::Result<DMat4, Failure> {
    let matrix = match transform {
        ::gltf::scene::Transform::Matrix { matrix } => {
            DMat4::from_cols_array_2d(&matrix.map(|column| column.map(f64::from)))
        }
        ::gltf::scene::Transform::Decomposed {
            translation,
            rotation,
            scale,
        } => {
            let rotation = DQuat::from_array(rotation.map(f64::from));
            DMat4::from_scale_rotation_translation(
                DVec3::from(scale.map(f64::from)),
                if rotation.length() > 0.0 {
                    rotation.normalize()
                } else {
                    DQuat::IDENTITY
                },
                DVec3::from(translation.map(f64::from)),
            )
        }
    };
    if !matrix.is_finite() {
        return Err(format!("{what}: its transform is not finite"));
    }
    Ok(matrix)
}

#[cfg(test)]
mod tests {
    use super::*;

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
