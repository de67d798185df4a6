//! The file's container and document, checked before the `gltf` crate reads them: the GLB
//! header and chunks, every attribute's accessor index, and the crate's own validation.

use ::gltf::json;

pub(super) const GLB_JSON: u32 = 0x4E4F_534A;
pub(super) const GLB_BIN: u32 = 0x004E_4942;

/// The GLB container (glTF 2.0, "Binary glTF Layout"): header, a JSON chunk, and an optional
/// BIN chunk; unknown chunks are skipped.
pub(super) fn split_glb(bytes: &[u8]) -> std::result::Result<(&[u8], Option<&[u8]>), String> {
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
pub(super) fn check_attribute_indices(root: &json::Root) -> std::result::Result<(), String> {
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
pub(super) fn validate(root: &json::Root) -> std::result::Result<(), String> {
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
