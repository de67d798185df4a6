//! MTL material libraries, parsed here rather than by tobj: the format is small, and tobj
//! panics on colour lines with too few numbers (`Kd 1 1`) and keeps no line numbers. Every
//! error names the MTL file and the line.

use std::path::Path;

use super::files::shown;
use crate::error::{Error, Result};

/// A texture statement: the file it names (options stripped) and where.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct TextureRef {
    pub file: String,
    pub line: usize,
    /// `-bm`: how strongly a height map's slopes bend the normal (1 when absent).
    pub bump_multiplier: f32,
}

/// One `newmtl` block, as far as relief shades it.
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct MtlMaterial {
    pub name: String,
    pub diffuse: Option<[f32; 3]>,
    pub specular: Option<[f32; 3]>,
    pub shininess: Option<f32>,
    pub diffuse_texture: Option<TextureRef>,
    /// `map_Bump` / `bump`: by the MTL format a height map, often a normal map in practice.
    pub bump_texture: Option<TextureRef>,
    /// `norm`: a tangent-space normal map.
    pub normal_texture: Option<TextureRef>,
    /// The PBR extension (Exocortex's, as Blender and tinyobjloader read it): `Pr`
    /// roughness, `Pm` metallic, `Ke` emission, and their maps.
    pub roughness: Option<f32>,
    pub metallic: Option<f32>,
    pub emissive: Option<[f32; 3]>,
    pub roughness_texture: Option<TextureRef>,
    pub metallic_texture: Option<TextureRef>,
    pub emissive_texture: Option<TextureRef>,
}

impl MtlMaterial {
    /// Whether the material uses the PBR extension (`Ke` alone does not count: exporters
    /// write `Ke 0 0 0` into every material).
    pub fn uses_pbr(&self) -> bool {
        self.roughness.is_some()
            || self.metallic.is_some()
            || self.roughness_texture.is_some()
            || self.metallic_texture.is_some()
    }
}

/// Parses an MTL file's bytes. A byte-order mark is skipped; bytes that are not UTF-8 are
/// kept (lossily) in names and comments and refused only where a number is expected.
///
/// # Errors
/// [`Error::Mesh`] naming the file and line: a colour without 1 or 3 numbers, a number that
/// is not one, a `newmtl` without a name.
pub(crate) fn parse_mtl(path: &Path, bytes: &[u8]) -> Result<(Vec<MtlMaterial>, Vec<String>)> {
    let bytes = bytes.strip_prefix(b"\xef\xbb\xbf").unwrap_or(bytes);
    let fail = |line: usize, message: String| Error::Mesh {
        path: shown(path),
        message: format!("line {line}: {message}"),
    };
    let mut materials: Vec<MtlMaterial> = Vec::new();
    let mut warnings = Vec::new();
    // The PBR extension's sheen, clearcoat and anisotropy, which relief does not shade.
    let mut unshaded: Vec<String> = Vec::new();
    for (index, raw) in bytes.split(|&b| b == b'\n').enumerate() {
        let number = index + 1;
        let text = String::from_utf8_lossy(raw);
        let text = text.split('#').next().unwrap_or("").trim();
        let Some((keyword, rest)) = split_keyword(text) else {
            continue;
        };
        if keyword == "newmtl" {
            if rest.is_empty() {
                return Err(fail(number, "newmtl without a material name".into()));
            }
            materials.push(MtlMaterial {
                name: rest.to_owned(),
                ..MtlMaterial::default()
            });
            continue;
        }
        let Some(material) = materials.last_mut() else {
            // Statements before the first newmtl describe no material.
            continue;
        };
        match keyword {
            "Kd" => material.diffuse = colour(rest).map_err(|m| fail(number, m))?,
            "Ks" => material.specular = colour(rest).map_err(|m| fail(number, m))?,
            "Ka" | "Tf" => {
                colour(rest).map_err(|m| fail(number, m))?;
            }
            "Ke" => material.emissive = colour(rest).map_err(|m| fail(number, m))?,
            "Ns" => material.shininess = Some(scalar("Ns", rest).map_err(|m| fail(number, m))?),
            "Pr" => material.roughness = Some(fraction("Pr", rest).map_err(|m| fail(number, m))?),
            "Pm" => material.metallic = Some(fraction("Pm", rest).map_err(|m| fail(number, m))?),
            "d" | "Tr" | "Ni" => {
                scalar(keyword, rest).map_err(|m| fail(number, m))?;
            }
            "map_Pr" => {
                material.roughness_texture =
                    Some(texture(rest, number).map_err(|m| fail(number, m))?)
            }
            "map_Pm" => {
                material.metallic_texture =
                    Some(texture(rest, number).map_err(|m| fail(number, m))?)
            }
            "map_Ke" => {
                material.emissive_texture =
                    Some(texture(rest, number).map_err(|m| fail(number, m))?)
            }
            "Ps" | "Pc" | "Pcr" | "aniso" | "anisor" | "map_Ps"
                if !unshaded.iter().any(|k| k == keyword) =>
            {
                unshaded.push(keyword.to_owned());
            }
            "map_Kd" => {
                material.diffuse_texture = Some(texture(rest, number).map_err(|m| fail(number, m))?)
            }
            "map_Bump" | "map_bump" | "bump" => {
                material.bump_texture = Some(texture(rest, number).map_err(|m| fail(number, m))?)
            }
            "norm" | "map_Norm" => {
                material.normal_texture = Some(texture(rest, number).map_err(|m| fail(number, m))?)
            }
            _ => {}
        }
    }
    if !unshaded.is_empty() {
        warnings.push(format!(
            "{}: {} (the PBR extension's sheen, clearcoat and anisotropy) are not shaded; ignored",
            shown(path).display(),
            unshaded.join(", ")
        ));
    }
    let mut seen = std::collections::HashSet::new();
    for material in &materials {
        if !seen.insert(material.name.as_str()) {
            warnings.push(format!(
                "{}: material {:?} is defined twice; the first definition is used",
                shown(path).display(),
                material.name
            ));
        }
    }
    Ok((materials, warnings))
}

/// The statement's keyword and the rest of the line (any whitespace between).
pub(crate) fn split_keyword(text: &str) -> Option<(&str, &str)> {
    let text = text.trim();
    if text.is_empty() {
        return None;
    }
    match text.find(char::is_whitespace) {
        Some(end) => Some((&text[..end], text[end..].trim())),
        None => Some((text, "")),
    }
}

fn parse_number(keyword: &str, word: &str) -> std::result::Result<f32, String> {
    match word.parse::<f32>() {
        Ok(value) if value.is_finite() => Ok(value),
        Ok(value) => Err(format!("{keyword}: {value} is not a finite number")),
        Err(_) => Err(format!("{keyword}: {word:?} is not a number")),
    }
}

fn scalar(keyword: &str, rest: &str) -> std::result::Result<f32, String> {
    let words: Vec<&str> = rest.split_whitespace().collect();
    match words[..] {
        [word] => parse_number(keyword, word),
        _ => Err(format!("{keyword} needs one number, has {}", words.len())),
    }
}

/// One number from 0 to 1.
fn fraction(keyword: &str, rest: &str) -> std::result::Result<f32, String> {
    let value = scalar(keyword, rest)?;
    if (0.0..=1.0).contains(&value) {
        Ok(value)
    } else {
        Err(format!("{keyword} {value} is outside 0 to 1"))
    }
}

/// `r [g b]` (one number means grey, as the MTL format says); `spectral` and `xyz` forms
/// are not shaded and read as absent.
fn colour(rest: &str) -> std::result::Result<Option<[f32; 3]>, String> {
    let words: Vec<&str> = rest.split_whitespace().collect();
    if matches!(words.first(), Some(&"spectral") | Some(&"xyz")) {
        return Ok(None);
    }
    let values = words
        .iter()
        .map(|w| parse_number("colour", w))
        .collect::<std::result::Result<Vec<f32>, String>>()?;
    match values[..] {
        [v] => Ok(Some([v; 3])),
        [r, g, b] => Ok(Some([r, g, b])),
        _ => Err(format!(
            "a colour needs 1 or 3 numbers (r or r g b), has {}",
            values.len()
        )),
    }
}

fn texture(rest: &str, line: usize) -> std::result::Result<TextureRef, String> {
    let file = texture_file_name(rest)
        .ok_or_else(|| format!("texture statement {rest:?} names no file"))?;
    let words: Vec<&str> = rest.split_whitespace().collect();
    let bump_multiplier = match words.iter().position(|w| *w == "-bm") {
        Some(i) => match words.get(i + 1) {
            Some(value) => parse_number("-bm", value)?,
            None => return Err("-bm needs a number".into()),
        },
        None => 1.0,
    };
    Ok(TextureRef {
        file,
        line,
        bump_multiplier,
    })
}

/// The file name in an MTL texture statement, without its options (`-bm 1.5 a b.png` gives
/// `a b.png`; options may also follow the name).
pub fn texture_file_name(spec: &str) -> Option<String> {
    // Options and how many values each takes (MTL spec; -o, -s and -t take one to three).
    fn arity(option: &str) -> Option<(usize, usize)> {
        Some(match option {
            "-blendu" | "-blendv" | "-cc" | "-clamp" | "-bm" | "-boost" | "-texres"
            | "-imfchan" | "-type" | "-colorspace" => (1, 1),
            "-mm" => (2, 2),
            "-o" | "-s" | "-t" => (1, 3),
            _ => return None,
        })
    }
    let words: Vec<&str> = spec.split_whitespace().collect();
    let mut name = Vec::new();
    let mut i = 0;
    while i < words.len() {
        if let Some((required, most)) = arity(words[i]) {
            i += 1 + required;
            let mut extra = required;
            while extra < most && words.get(i).is_some_and(|w| w.parse::<f32>().is_ok()) {
                i += 1;
                extra += 1;
            }
        } else {
            name.push(words[i]);
            i += 1;
        }
    }
    (!name.is_empty()).then(|| name.join(" "))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Vec<MtlMaterial>> {
        parse_mtl(Path::new("t.mtl"), text.as_bytes()).map(|(m, _)| m)
    }

    #[test]
    fn colours_textures_and_options() {
        let materials = parse(
            "\u{feff}# c\nnewmtl a\nKd 0.5\nKs 1 0.5 0\nNs 20\nmap_Kd -o 1 2 tex.png\n\
             bump -bm 2.5 h.png\nnewmtl\tb c\nnorm n.png\n",
        )
        .unwrap();
        assert_eq!(materials.len(), 2);
        assert_eq!(materials[0].diffuse, Some([0.5; 3]));
        assert_eq!(materials[0].specular, Some([1.0, 0.5, 0.0]));
        assert_eq!(materials[0].shininess, Some(20.0));
        assert_eq!(
            materials[0].diffuse_texture.as_ref().unwrap().file,
            "tex.png"
        );
        let bump = materials[0].bump_texture.as_ref().unwrap();
        assert_eq!(
            (bump.file.as_str(), bump.bump_multiplier, bump.line),
            ("h.png", 2.5, 7)
        );
        assert_eq!(materials[1].name, "b c");
        assert_eq!(materials[1].normal_texture.as_ref().unwrap().file, "n.png");
    }

    #[test]
    fn the_pbr_extension_is_read_and_checked() {
        let m = &parse(
            "newmtl a\nPr 0.25\nPm 1\nKe 0.5 0.25 0\nmap_Pr r.png\nmap_Pm -bm 1 m.png\nmap_Ke e.png\n",
        )
        .expect("parses")[0];
        assert_eq!((m.roughness, m.metallic), (Some(0.25), Some(1.0)));
        assert_eq!(m.emissive, Some([0.5, 0.25, 0.0]));
        let file = |t: &Option<TextureRef>| t.as_ref().map(|t| t.file.clone());
        assert_eq!(file(&m.roughness_texture).as_deref(), Some("r.png"));
        assert_eq!(file(&m.metallic_texture).as_deref(), Some("m.png"));
        assert_eq!(file(&m.emissive_texture).as_deref(), Some("e.png"));
        assert!(m.uses_pbr());
        let (_, warnings) =
            parse_mtl(Path::new("s.mtl"), b"newmtl s\nPs 0.4\nPc 1\nPs 2\n").expect("parses");
        assert_eq!(
            warnings,
            ["s.mtl: Ps, Pc (the PBR extension's sheen, clearcoat and anisotropy) are not shaded; ignored"]
        );
        // Ke alone (every Blender export has it) does not make a material PBR.
        assert!(!parse("newmtl b\nKe 0 0 0\n").expect("parses")[0].uses_pbr());
        let error = parse("newmtl c\nKd 1 1 1\nPr 1.5\n").expect_err("out of range");
        assert!(
            error
                .to_string()
                .contains("line 3: Pr 1.5 is outside 0 to 1"),
            "{error}"
        );
    }

    #[test]
    fn short_colour_lines_name_the_line() {
        for (text, line) in [
            ("newmtl a\nKd 1 1\n", 2),
            ("newmtl a\n\nKd\n", 3),
            ("newmtl a\nKs 1\nKa 0 0\n", 3),
            ("newmtl a\nNs x\n", 2),
            ("newmtl a\nKd nan 1 1\n", 2),
            ("newmtl\n", 1),
        ] {
            let message = parse(text).unwrap_err().to_string();
            assert!(
                message.starts_with(&format!("t.mtl: line {line}: ")),
                "{text:?}: {message}"
            );
        }
    }

    #[test]
    fn texture_options_are_stripped() {
        let cases = [
            ("bump.png", "bump.png"),
            ("-bm 1.0 bump.png", "bump.png"),
            ("-imfchan r bumpmap2.jpg -bm 1.5", "bumpmap2.jpg"),
            ("-o 0.1 0.2 -s 2 tex.png", "tex.png"),
            ("-o 1 tex.png", "tex.png"),
            ("-mm 0 1 my texture.png", "my texture.png"),
        ];
        for (spec, name) in cases {
            assert_eq!(texture_file_name(spec).as_deref(), Some(name), "{spec}");
        }
        assert_eq!(texture_file_name("-bm 2"), None);
    }
}
