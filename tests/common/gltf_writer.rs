//! Writes small glTF 2.0 files for tests and the default scene's `.glb`: accessors packed
//! into one buffer, the JSON around them given by the caller as `serde_json` values.

#![allow(dead_code)]

use base64::Engine as _;
use serde_json::{json, Value};

pub const FLOAT: u32 = 5126;
pub const UNSIGNED_BYTE: u32 = 5121;
pub const UNSIGNED_SHORT: u32 = 5123;
pub const UNSIGNED_INT: u32 = 5125;

/// One buffer of accessors being built.
#[derive(Default)]
pub struct Writer {
    pub bin: Vec<u8>,
    pub views: Vec<Value>,
    pub accessors: Vec<Value>,
}

impl Writer {
    /// Appends bytes as a buffer view (4-byte aligned); returns its index.
    pub fn view(&mut self, bytes: &[u8]) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        self.views.push(json!({
            "buffer": 0,
            "byteOffset": self.bin.len(),
            "byteLength": bytes.len(),
        }));
        self.bin.extend_from_slice(bytes);
        self.views.len() - 1
    }

    /// An accessor of any type over a new view of `bytes`; returns its index.
    pub fn accessor(
        &mut self,
        bytes: &[u8],
        component: u32,
        kind: &str,
        count: usize,
        extra: Value,
    ) -> usize {
        let view = self.view(bytes);
        let mut accessor = json!({
            "bufferView": view,
            "componentType": component,
            "type": kind,
            "count": count,
        });
        if let (Value::Object(fields), Value::Object(more)) = (&mut accessor, extra) {
            fields.extend(more);
        }
        self.accessors.push(accessor);
        self.accessors.len() - 1
    }

    /// Float vectors (VEC2, VEC3 or VEC4 by N), with min and max (which POSITION needs).
    pub fn floats<const N: usize>(&mut self, values: &[[f32; N]]) -> usize {
        let kind = match N {
            2 => "VEC2",
            3 => "VEC3",
            4 => "VEC4",
            _ => "SCALAR",
        };
        let bytes: Vec<u8> = values
            .iter()
            .flatten()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let min: Vec<f32> = (0..N)
            .map(|c| values.iter().map(|v| v[c]).fold(f32::INFINITY, f32::min))
            .collect();
        let max: Vec<f32> = (0..N)
            .map(|c| {
                values
                    .iter()
                    .map(|v| v[c])
                    .fold(f32::NEG_INFINITY, f32::max)
            })
            .collect();
        self.accessor(
            &bytes,
            FLOAT,
            kind,
            values.len(),
            json!({"min": min, "max": max}),
        )
    }

    /// Indices as u8, u16 or u32.
    pub fn indices(&mut self, indices: &[u32], component: u32) -> usize {
        let bytes: Vec<u8> = match component {
            UNSIGNED_BYTE => indices.iter().map(|&i| i as u8).collect(),
            UNSIGNED_SHORT => indices
                .iter()
                .flat_map(|&i| (i as u16).to_le_bytes())
                .collect(),
            _ => indices.iter().flat_map(|&i| i.to_le_bytes()).collect(),
        };
        self.accessor(&bytes, component, "SCALAR", indices.len(), json!({}))
    }

    fn complete(&self, mut root: Value, uri: Option<String>) -> Value {
        let mut buffer = json!({ "byteLength": self.bin.len() });
        if let Some(uri) = uri {
            buffer["uri"] = json!(uri);
        }
        root["asset"] = json!({ "version": "2.0", "generator": "relief tests" });
        root["buffers"] = json!([buffer]);
        root["bufferViews"] = json!(self.views);
        root["accessors"] = json!(self.accessors);
        root
    }

    /// A `.gltf` whose buffer is a data URI.
    pub fn gltf(&self, root: Value) -> String {
        let uri = format!(
            "data:application/octet-stream;base64,{}",
            base64::engine::general_purpose::STANDARD.encode(&self.bin)
        );
        serde_json::to_string_pretty(&self.complete(root, Some(uri))).expect("JSON")
    }

    /// A `.glb`: the JSON chunk (space-padded) and the BIN chunk (zero-padded).
    pub fn glb(&self, root: Value) -> Vec<u8> {
        let mut json = serde_json::to_vec(&self.complete(root, None)).expect("JSON");
        while !json.len().is_multiple_of(4) {
            json.push(b' ');
        }
        let mut bin = self.bin.clone();
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let length = 12 + 8 + json.len() + 8 + bin.len();
        let mut out = b"glTF".to_vec();
        out.extend(2u32.to_le_bytes());
        out.extend((length as u32).to_le_bytes());
        out.extend((json.len() as u32).to_le_bytes());
        out.extend(b"JSON");
        out.extend(json);
        out.extend((bin.len() as u32).to_le_bytes());
        out.extend(b"BIN\0");
        out.extend(bin);
        out
    }
}

/// An image as the PNG bytes a glTF image's buffer view holds.
pub fn png(image: &image::RgbaImage) -> Vec<u8> {
    let mut bytes = Vec::new();
    image
        .write_to(
            &mut std::io::Cursor::new(&mut bytes),
            image::ImageFormat::Png,
        )
        .expect("encode PNG");
    bytes
}

/// A whole relief mesh as a glTF primitive's attributes (positions, normals, TEXCOORD_0 with
/// glTF's v-down convention, and the tangents) and u32 indices.
pub fn mesh_primitive(writer: &mut Writer, mesh: &relief::Mesh, material: Option<usize>) -> Value {
    let vertices = &mesh.vertices;
    let positions: Vec<[f32; 3]> = vertices.iter().map(|v| v.position).collect();
    let normals: Vec<[f32; 3]> = vertices.iter().map(|v| v.normal).collect();
    let uvs: Vec<[f32; 2]> = vertices.iter().map(|v| [v.uv[0], 1.0 - v.uv[1]]).collect();
    let tangents: Vec<[f32; 4]> = vertices.iter().map(|v| v.tangent).collect();
    let mut primitive = json!({
        "attributes": {
            "POSITION": writer.floats(&positions),
            "NORMAL": writer.floats(&normals),
            "TEXCOORD_0": writer.floats(&uvs),
            "TANGENT": writer.floats(&tangents),
        },
        "indices": writer.indices(&mesh.indices, UNSIGNED_INT),
    });
    if let Some(material) = material {
        primitive["material"] = json!(material);
    }
    primitive
}
