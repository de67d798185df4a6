//! Buffers: URIs read (data URIs decoded, paths resolved inside the model's folder) within
//! the caps, and each buffer checked against its declared length.

use std::path::{Component, Path, PathBuf};

use base64::Engine as _;

use super::{Failure, Loader};
use crate::scene::files::{read_capped, InputKind};

impl Loader<'_> {
    /// Reads a URI (a data URI, or a path relative to the model's folder) within the caps.
    pub(super) fn read_uri(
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
    pub(super) fn resolve(&self, uri: &str, what: &str) -> std::result::Result<PathBuf, Failure> {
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

    pub(super) fn load_buffers(&mut self) -> std::result::Result<(), Failure> {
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
}
