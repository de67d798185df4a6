//! A material's textures as an upload makes them: checked, narrowed where the device needs
//! other texels, and one image for each distinct chain (an OBJ's materials often share
//! their maps: each copy would be read from memory of its own every frame).

use std::{borrow::Cow, collections::HashMap};

use ash::vk;

use crate::{
    error::{Error, Result},
    gpu::{pipeline::MATERIAL_TEXTURES, texture::TextureDesc},
    scene::{PreparedMaterial, Texels},
};

/// A material's textures in the set's order: albedo, normal map, then the PBR maps
/// (`PbrMaps::slots`).
pub(super) type MaterialChains<'a> = [Option<&'a Vec<Texels>>; MATERIAL_TEXTURES as usize];

/// Each texture slot's name and whether it is sampled through an sRGB view.
const TEXTURE_SLOTS: [(&str, bool); MATERIAL_TEXTURES as usize] = [
    ("albedo texture", true),
    ("normal map", false),
    ("metallic-roughness map", false),
    ("occlusion map", false),
    ("emissive map", true),
];

/// A material's textures as the upload takes them: which of the upload's textures fills
/// each slot (`TEXTURE_SLOTS`' order), if any.
pub(super) struct MaterialTextures {
    pub(super) slots: [Option<usize>; MATERIAL_TEXTURES as usize],
}

/// A mip chain as the upload reads it: at least one level, each half the one above (at least
/// 1), no more levels than the size has, all at one depth.
fn check_chain(chain: &[Texels]) -> std::result::Result<(), String> {
    let first = chain.first().ok_or("no levels")?;
    let (width, height) = first.dimensions();
    if width == 0 || height == 0 {
        return Err(format!("level 0 is {width}x{height}"));
    }
    let most = (32 - width.max(height).leading_zeros()) as usize;
    if chain.len() > most {
        return Err(format!(
            "{} levels; a {width}x{height} image has at most {most}",
            chain.len()
        ));
    }
    for (i, level) in chain.iter().enumerate() {
        let expected = ((width >> i).max(1), (height >> i).max(1));
        if level.dimensions() != expected {
            let (w, h) = level.dimensions();
            return Err(format!(
                "level {i} is {w}x{h}, not {}x{}",
                expected.0, expected.1
            ));
        }
        if std::mem::discriminant(level) != std::mem::discriminant(first) {
            return Err(format!("level {i} has another bit depth than level 0"));
        }
    }
    Ok(())
}

/// A PreparedMaterial's fields are public: its chains are checked, not trusted.
pub(super) fn check_material_chains(materials: &[&PreparedMaterial]) -> Result<()> {
    for (i, material) in materials.iter().enumerate() {
        for (chain, (what, _)) in material_chains(material).into_iter().zip(TEXTURE_SLOTS) {
            if let Some(chain) = chain {
                check_chain(chain).map_err(|e| {
                    Error::InvalidInput(format!("material {i}: {what} mip chain: {e}"))
                })?;
            }
        }
    }
    Ok(())
}

/// The chains to upload in place of a material's (`TEXTURE_SLOTS`' order), where the device
/// needs other texels: 16-bit sRGB textures (albedo, emissive: there is no sRGB format at 16
/// bits) and, where the device cannot filter them, 16-bit linear ones become 8-bit
/// (docs/command.md).
pub(super) fn narrowed_chains(
    materials: &[&PreparedMaterial],
    filter_16_bit: bool,
) -> Vec<[Option<Vec<Texels>>; MATERIAL_TEXTURES as usize]> {
    let narrow = |chain: Option<&Vec<Texels>>, srgb: bool| -> Option<Vec<Texels>> {
        let chain = chain?;
        let sixteen = matches!(chain.first(), Some(Texels::Rgba16(_)));
        (sixteen && (srgb || !filter_16_bit)).then(|| chain.iter().map(Texels::to_rgba8).collect())
    };
    materials
        .iter()
        .map(|m| {
            let chains = material_chains(m);
            std::array::from_fn(|k| narrow(chains[k], TEXTURE_SLOTS[k].1))
        })
        .collect()
}

/// A prepared material's chains in `TEXTURE_SLOTS`' order.
pub(super) fn material_chains(m: &PreparedMaterial) -> MaterialChains<'_> {
    let [mr, occlusion, emissive] = &m.pbr_maps;
    [
        m.albedo.as_ref(),
        m.normal_map.as_ref(),
        mr.as_ref(),
        occlusion.as_ref(),
        emissive.as_ref(),
    ]
}

/// Every chain's levels as the GPU reads them, in `texture_descs`' order: borrowed where the
/// texels are already those bytes (8 bits a channel).
pub(super) fn level_bytes<'a>(chains: &[MaterialChains<'a>]) -> Vec<Vec<Cow<'a, [u8]>>> {
    chains
        .iter()
        .flatten()
        .flatten()
        .map(|chain| chain.iter().map(Texels::bytes).collect())
        .collect()
}

/// One texture per distinct chain that the materials have, and where each material's
/// textures are: a chain with the same format and bytes as an earlier one is that texture.
pub(super) fn texture_descs<'a>(
    chains: &[MaterialChains<'_>],
    level_bytes: &'a [Vec<Cow<'_, [u8]>>],
) -> Result<(Vec<TextureDesc<'a>>, Vec<MaterialTextures>)> {
    let mut textures: Vec<TextureDesc<'a>> = Vec::new();
    // The textures so far by a sample of their bytes; equal bytes are compared in full.
    let mut seen: HashMap<(vk::Format, u32, u32, u64), Vec<usize>> = HashMap::new();
    let mut slots = Vec::with_capacity(chains.len());
    let mut next = level_bytes.iter();
    for material in chains {
        let mut slot = MaterialTextures {
            slots: [None; MATERIAL_TEXTURES as usize],
        };
        for (k, (chain, (name, srgb))) in material.iter().zip(TEXTURE_SLOTS).enumerate() {
            let Some(chain) = chain else { continue };
            let levels = next
                .next()
                .ok_or_else(|| Error::Internal("texture levels out of step".into()))?;
            let (width, height) = chain[0].dimensions();
            let format = match (&chain[0], srgb) {
                (Texels::Rgba8(_), true) => vk::Format::R8G8B8A8_SRGB,
                (Texels::Rgba8(_), false) => vk::Format::R8G8B8A8_UNORM,
                (Texels::Rgba16(_), _) => vk::Format::R16G16B16A16_UNORM,
            };
            let levels: Vec<&[u8]> = levels.iter().map(|l| l.as_ref()).collect();
            let same = seen
                .entry((format, width, height, sample_hash(&levels)))
                .or_default();
            if let Some(&earlier) = same.iter().find(|&&t| textures[t].levels == levels) {
                slot.slots[k] = Some(earlier);
                continue;
            }
            same.push(textures.len());
            slot.slots[k] = Some(textures.len());
            textures.push(TextureDesc {
                name,
                width,
                height,
                format,
                layers: 1,
                levels,
            });
        }
        slots.push(slot);
    }
    Ok((textures, slots))
}

/// A hash of a chain's level count and lengths and of every 4,096th byte of its levels: cheap
/// on a 4k texture, and chains that differ mostly differ there (equal hashes are compared in
/// full).
fn sample_hash(levels: &[&[u8]]) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut hasher = std::collections::hash_map::DefaultHasher::new();
    levels.len().hash(&mut hasher);
    for level in levels {
        level.len().hash(&mut hasher);
        for byte in level.iter().step_by(4096) {
            byte.hash(&mut hasher);
        }
    }
    hasher.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn materials_with_the_same_chain_share_one_texture() {
        let chain = |odd_texel: bool| {
            let mut image = image::RgbaImage::from_pixel(64, 32, image::Rgba([1, 9, 9, 255]));
            // A difference no byte the hash samples sees, in any level (it averages away in
            // the mips): only the full compare tells the chains apart.
            if odd_texel {
                image.put_pixel(1, 0, image::Rgba([2, 9, 9, 255]));
            }
            Texels::Rgba8(image).mip_chain(true)
        };
        let (a, b, c) = (chain(false), chain(false), chain(true));
        let hash = |chain: &[Texels]| {
            let bytes: Vec<Cow<'_, [u8]>> = chain.iter().map(Texels::bytes).collect();
            sample_hash(&bytes.iter().map(|l| l.as_ref()).collect::<Vec<_>>())
        };
        assert_eq!(hash(&a), hash(&c), "the hash does not see the odd texel");
        assert_ne!(a, c);
        let chains: Vec<MaterialChains<'_>> = vec![
            [Some(&a), Some(&c), None, None, None],
            [Some(&b), None, None, None, None],
            // The same bytes as the first albedo, but linear: another format, its own image.
            [None, Some(&b), None, None, None],
            [Some(&c), None, None, None, None],
        ];
        let level_bytes = level_bytes(&chains);
        let (textures, slots) = texture_descs(&chains, &level_bytes).expect("descs");
        let albedo = |m: usize| slots[m].slots[0];
        let normal = |m: usize| slots[m].slots[1];
        assert_eq!(albedo(0), albedo(1), "equal albedo chains share");
        assert_ne!(albedo(0), albedo(3), "one texel differs");
        assert_ne!(normal(0), albedo(3), "sRGB and linear views differ");
        assert_ne!(normal(2), albedo(0), "sRGB and linear views differ");
        assert_eq!(textures.len(), 4);
    }
}
