//! Reading input files safely: only regular files (a FIFO or a device would block or never
//! end), never more than a stated cap per kind, and a name in messages cut to a sane length.

use std::{
    io::Read,
    path::{Path, PathBuf},
};

use crate::error::{Error, Result};

/// How much relief reads or decodes of each kind of input, in bytes. Every cap is checked
/// before the bytes are read (file sizes) or decoded (texture sizes from their headers).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct InputLimits {
    /// A model file (OBJ, glTF, glb) and each glTF buffer. Default 1 GiB (about 20 M
    /// triangles of OBJ text).
    pub obj_bytes: u64,
    /// An MTL file. Default 16 MiB.
    pub mtl_bytes: u64,
    /// A texture: the encoded file, and the decoded texels with their mip chain. Default
    /// 256 MiB (an 8-bit 8192² texture with mips takes 341 MiB, a 4096² one 85 MiB).
    pub texture_bytes: u64,
}

impl Default for InputLimits {
    fn default() -> Self {
        InputLimits {
            obj_bytes: 1 << 30,
            mtl_bytes: 16 << 20,
            texture_bytes: 256 << 20,
        }
    }
}

/// What a kind of file is called in messages, and the flag that raises its cap.
#[derive(Clone, Copy, Debug)]
pub(crate) enum InputKind {
    Obj,
    Mtl,
    Texture,
    /// A glTF buffer file (the model file itself is read as `Obj`: its kind is not known yet).
    Gltf,
}

impl InputKind {
    fn cap(self, limits: &InputLimits) -> u64 {
        match self {
            InputKind::Obj | InputKind::Gltf => limits.obj_bytes,
            InputKind::Mtl => limits.mtl_bytes,
            InputKind::Texture => limits.texture_bytes,
        }
    }

    fn describe(self) -> (&'static str, &'static str) {
        match self {
            InputKind::Obj => ("model", "--max-obj-mib"),
            InputKind::Gltf => ("glTF buffer", "--max-obj-mib"),
            InputKind::Mtl => ("MTL", "--max-mtl-mib"),
            InputKind::Texture => ("texture", "--max-texture-mib"),
        }
    }
}

/// A path as messages show it: at most 200 characters, the middle elided.
pub(crate) fn shown(path: &Path) -> PathBuf {
    let text = path.to_string_lossy();
    let chars: Vec<char> = text.chars().collect();
    if chars.len() <= 200 {
        return path.to_owned();
    }
    let head: String = chars[..120].iter().collect();
    let tail: String = chars[chars.len() - 60..].iter().collect();
    PathBuf::from(format!("{head}…{tail}"))
}

/// Reads a whole regular file of at most the kind's cap.
///
/// # Errors
/// [`Error::Io`] when it cannot be opened or read, [`Error::InvalidInput`] naming the file
/// when it is not a regular file or is larger than the cap.
pub(crate) fn read_capped(path: &Path, kind: InputKind, limits: &InputLimits) -> Result<Vec<u8>> {
    let (what, flag) = kind.describe();
    let io_error = |cause: std::io::Error| Error::Io {
        path: shown(path),
        cause,
    };
    // Follows symlinks: a link to a regular file is fine.
    let metadata = std::fs::metadata(path).map_err(io_error)?;
    if !metadata.is_file() {
        let kind_of = if metadata.is_dir() {
            "a directory"
        } else {
            "not a regular file (a FIFO, socket or device)"
        };
        return Err(Error::InvalidInput(format!(
            "{}: the {what} is {kind_of}",
            shown(path).display()
        )));
    }
    let cap = kind.cap(limits);
    let too_large = |size: u64| {
        Error::InvalidInput(format!(
            "{}: the {what} is {size} bytes, over the limit of {} MiB ({flag} raises it)",
            shown(path).display(),
            cap >> 20
        ))
    };
    if metadata.len() > cap {
        return Err(too_large(metadata.len()));
    }
    let file = std::fs::File::open(path).map_err(io_error)?;
    // The file may grow after the check: read no more than the cap and one byte.
    let mut bytes = Vec::with_capacity(metadata.len() as usize);
    file.take(cap + 1)
        .read_to_end(&mut bytes)
        .map_err(io_error)?;
    if bytes.len() as u64 > cap {
        return Err(too_large(bytes.len() as u64));
    }
    Ok(bytes)
}

/// What a file that is not an OBJ looks like, from its first bytes.
pub(crate) fn looks_like(bytes: &[u8]) -> Option<&'static str> {
    let starts = |magic: &[u8]| bytes.starts_with(magic);
    if starts(b"glTF") {
        Some("a glTF binary (.glb)")
    } else if starts(b"\x89PNG\r\n\x1a\n") {
        Some("a PNG image")
    } else if starts(&[0xff, 0xd8, 0xff]) {
        Some("a JPEG image")
    } else if starts(b"GIF8") {
        Some("a GIF image")
    } else if starts(b"PK\x03\x04") {
        Some("a ZIP archive")
    } else if starts(&[0x1f, 0x8b]) {
        Some("a gzip file")
    } else if starts(b"solid ") && bytes.windows(5).take(4096).any(|w| w == b"facet") {
        Some("an STL file")
    } else if starts(b"ply\n") || starts(b"ply\r\n") {
        Some("a PLY file")
    } else {
        let text = String::from_utf8_lossy(&bytes[..bytes.len().min(4096)]);
        let trimmed = text.trim_start_matches('\u{feff}').trim_start();
        if trimmed.starts_with('{') && trimmed.contains("\"asset\"") {
            Some("a glTF JSON file (.gltf)")
        } else {
            None
        }
    }
}
