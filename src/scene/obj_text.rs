//! The OBJ text made safe for tobj: one pass that checks every statement relief uses (with
//! its line number), and writes a normalised copy that tobj reads the way tinyobjloader reads
//! the original. What it fixes, each a wrong picture or a refused file with tobj alone:
//! - a byte-order mark, and non-UTF-8 bytes in comments and names (kept, lossily);
//! - `v x y z w`: the weight is for rational curves, ignored for polygons (tobj divides);
//! - faces that mix `f v` with `f v//vn` or `f v/vt`: tobj packs attributes only for the
//!   corners that have them, shifting them onto other vertices; here every corner gets one,
//!   a zero normal (repaired to the face normal later) or uv (0, 0) where it had none;
//! - normals or uvs defined after the faces that use them (all vertex data goes first);
//! - `mtllib a.mtl b.mtl` and tabs: the libraries are returned for the loader to read;
//! - `l` and `p` elements, which tobj can turn into filled faces, are dropped and counted.

use std::path::Path;

use super::{files::shown, mtl::split_keyword};
use crate::error::{Error, Result};

/// A face may have at most this many corners: a polygon is fan-triangulated, and a single
/// line of millions of corners would take gigabytes.
pub(crate) const MAX_FACE_CORNERS: usize = 1 << 16;

/// The checked, normalised OBJ.
pub(crate) struct NormalizedObj {
    /// What tobj parses: `mtllib relief` (the libraries, loaded by relief), the vertex data,
    /// then the faces and groups in their order.
    pub text: String,
    /// The material libraries named, in order, with their lines.
    pub mtllibs: Vec<(String, usize)>,
    /// Material names `usemtl` asks for, with the first line that asks.
    pub usemtl: Vec<(String, usize)>,
    pub warnings: Vec<String>,
}

/// The name of the one library line the normalised text has.
pub(crate) const MATERIALS_LIBRARY: &str = "relief";

struct Counts {
    v: usize,
    vt: usize,
    vn: usize,
}

fn line_text(raw: &[u8]) -> std::borrow::Cow<'_, str> {
    let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
    String::from_utf8_lossy(raw)
}

fn statement(text: &str) -> Option<(&str, &str)> {
    split_keyword(text.split('#').next().unwrap_or(""))
}

/// Checks and normalises OBJ text.
///
/// # Errors
/// [`Error::Mesh`] naming the file and line: a coordinate that is not a finite number, a
/// face index that is not a number or out of range, a face of too many corners, no faces.
pub(crate) fn normalize(path: &Path, bytes: &[u8]) -> Result<NormalizedObj> {
    let bytes = bytes.strip_prefix(b"\xef\xbb\xbf").unwrap_or(bytes);
    let mut normalizer = Normalizer::new(path, survey(bytes), bytes.len());
    for (index, raw) in bytes.split(|&b| b == b'\n').enumerate() {
        let number = index + 1;
        let text = line_text(raw);
        let Some((keyword, rest)) = statement(&text) else {
            continue;
        };
        normalizer.statement(number, keyword, rest)?;
    }
    normalizer.finish()
}

/// What the first pass finds: how many of each vertex kind the file defines, and whether any
/// face corner names a uv or a normal (then every corner gets one).
struct Survey {
    totals: Counts,
    any_vt: bool,
    any_vn: bool,
    /// Faces name uvs (normals) in a file that defines none.
    dangling_vt: bool,
    dangling_vn: bool,
}

/// The first pass.
fn survey(bytes: &[u8]) -> Survey {
    let mut totals = Counts { v: 0, vt: 0, vn: 0 };
    let (mut any_vt, mut any_vn) = (false, false);
    for raw in bytes.split(|&b| b == b'\n') {
        let text = line_text(raw);
        match statement(&text) {
            Some(("v", _)) => totals.v += 1,
            Some(("vt", _)) => totals.vt += 1,
            Some(("vn", _)) => totals.vn += 1,
            Some(("f", rest)) => {
                for corner in rest.split_whitespace() {
                    let mut parts = corner.split('/');
                    parts.next();
                    any_vt |= parts.next().is_some_and(|p| !p.is_empty());
                    any_vn |= parts.next().is_some_and(|p| !p.is_empty());
                }
            }
            _ => {}
        }
    }
    // Faces that name uvs or normals in a file that defines none (tinyobjloader's
    // smoothing-group-two-squares.obj, whose `vn` lines are commented out): tinyobjloader and
    // tobj load them without; so does relief, and says so.
    let dangling_vt = any_vt && totals.vt == 0;
    let dangling_vn = any_vn && totals.vn == 0;
    any_vt &= totals.vt > 0;
    any_vn &= totals.vn > 0;
    Survey {
        totals,
        any_vt,
        any_vn,
        dangling_vt,
        dangling_vn,
    }
}

/// The second pass: the normalised text written statement by statement, with what it
/// skipped or filled in counted for the warnings.
struct Normalizer<'a> {
    path: &'a Path,
    survey: Survey,
    /// The vertex data, written first.
    vertices: String,
    /// The faces, groups and materials, in their order.
    rest_text: String,
    /// The vertex data defined so far.
    seen: Counts,
    mtllibs: Vec<(String, usize)>,
    usemtl: Vec<(String, usize)>,
    warnings: Vec<String>,
    w_ignored: usize,
    lines_skipped: usize,
    small_faces: usize,
    faces: usize,
    missing_vn: usize,
    missing_vt: usize,
    unsupported: Vec<String>,
}

impl<'a> Normalizer<'a> {
    fn new(path: &'a Path, survey: Survey, len: usize) -> Self {
        Normalizer {
            path,
            survey,
            vertices: String::with_capacity(len / 2),
            rest_text: String::with_capacity(len / 2),
            seen: Counts { v: 0, vt: 0, vn: 0 },
            mtllibs: Vec::new(),
            usemtl: Vec::new(),
            warnings: Vec::new(),
            w_ignored: 0,
            lines_skipped: 0,
            small_faces: 0,
            faces: 0,
            missing_vn: 0,
            missing_vt: 0,
            unsupported: Vec::new(),
        }
    }

    fn fail(&self, line: usize, message: String) -> Error {
        Error::Mesh {
            path: shown(self.path),
            message: format!("line {line}: {message}"),
        }
    }

    /// One statement, `keyword` and `rest`, of line `number`.
    fn statement(&mut self, number: usize, keyword: &str, rest: &str) -> Result<()> {
        match keyword {
            "v" | "vt" | "vn" => self.vertex_data(number, keyword, rest)?,
            "f" => self.face(number, rest)?,
            "usemtl" => {
                if rest.is_empty() {
                    self.warnings.push(format!(
                        "{}: line {number}: usemtl names no material; ignored",
                        shown(self.path).display()
                    ));
                    return Ok(());
                }
                if !self.usemtl.iter().any(|(name, _)| name == rest) {
                    self.usemtl.push((rest.to_owned(), number));
                }
                self.rest_text.push_str("usemtl ");
                self.rest_text.push_str(rest);
                self.rest_text.push('\n');
            }
            "mtllib" => {
                if rest.is_empty() {
                    self.warnings.push(format!(
                        "{}: line {number}: mtllib names no file; ignored",
                        shown(self.path).display()
                    ));
                }
                for name in rest.split_whitespace() {
                    self.mtllibs.push((name.to_owned(), number));
                }
            }
            "o" | "g" => {
                self.rest_text.push_str(keyword);
                self.rest_text.push(' ');
                self.rest_text.push_str(rest);
                self.rest_text.push('\n');
            }
            "s" => {}
            "l" | "p" => self.lines_skipped += 1,
            other => {
                if self.unsupported.len() < 8 && !self.unsupported.iter().any(|u| u == other) {
                    self.unsupported.push(other.chars().take(32).collect());
                }
            }
        }
        Ok(())
    }

    /// A `v`, `vt` or `vn` line: its numbers checked, written to the vertex data.
    fn vertex_data(&mut self, number: usize, keyword: &str, rest: &str) -> Result<()> {
        let values = numbers(rest).map_err(|m| self.fail(number, format!("{keyword}: {m}")))?;
        let (least, most) = match keyword {
            "v" => (3, 7),
            "vt" => (1, 3),
            _ => (3, 3),
        };
        if values.len() < least || values.len() > most {
            return Err(self.fail(
                number,
                format!(
                    "{keyword} needs {least} to {most} numbers, has {}",
                    values.len()
                ),
            ));
        }
        match keyword {
            "v" => {
                // x y z, then w (4 numbers) or a colour (6 or 7): neither is drawn.
                self.w_ignored += usize::from(values.len() == 4);
                self.seen.v += 1;
                push_line(&mut self.vertices, "v", &values[..3]);
            }
            "vt" => {
                self.seen.vt += 1;
                let uv = [values[0], values.get(1).copied().unwrap_or(0.0)];
                push_line(&mut self.vertices, "vt", &uv);
            }
            _ => {
                self.seen.vn += 1;
                push_line(&mut self.vertices, "vn", &values);
            }
        }
        Ok(())
    }

    /// An `f` line: skipped with fewer than three corners, refused with too many.
    fn face(&mut self, number: usize, rest: &str) -> Result<()> {
        let corners: Vec<&str> = rest.split_whitespace().collect();
        if corners.len() > MAX_FACE_CORNERS {
            return Err(self.fail(
                number,
                format!(
                    "a face of {} corners; relief takes at most {MAX_FACE_CORNERS}",
                    corners.len()
                ),
            ));
        }
        if corners.len() < 3 {
            self.small_faces += 1;
            return Ok(());
        }
        self.faces += 1;
        self.rest_text.push('f');
        for corner in corners {
            self.face_corner(number, corner)?;
        }
        self.rest_text.push('\n');
        Ok(())
    }

    /// One face corner: its indices resolved to absolute ones, a uv or normal filled in
    /// where other corners have them.
    fn face_corner(&mut self, number: usize, corner: &str) -> Result<()> {
        if corner.starts_with('/') {
            return Err(self.fail(
                number,
                format!("face corner {corner:?} has no vertex index"),
            ));
        }
        let (seen, totals) = (&self.seen, &self.survey.totals);
        let mut parts = corner.split('/');
        let kinds = [
            ("vertex", seen.v, totals.v),
            ("texture coordinate", seen.vt, totals.vt),
            ("normal", seen.vn, totals.vn),
        ];
        let mut resolved = [None; 3];
        for (kind, (slot, (what, before, total))) in resolved.iter_mut().zip(kinds).enumerate() {
            let Some(p) = parts.next().filter(|p| !p.is_empty()) else {
                continue;
            };
            // A positive uv or normal index where the file defines none is
            // dropped (above); a relative one is malformed.
            let dangling = kind > 0 && total == 0 && !p.starts_with('-');
            if !dangling {
                *slot = Some(resolve(p, what, before, total).map_err(|m| self.fail(number, m))?);
            }
        }
        let Some(v) = resolved[0] else {
            return Err(self.fail(
                number,
                format!("face corner {corner:?} has no vertex index"),
            ));
        };
        // `v/vt/vn` at most: a fourth index is no OBJ a reader agrees on.
        if parts.next().is_some() {
            return Err(self.fail(
                number,
                format!("face corner {corner:?} has more than three indices (v/vt/vn)"),
            ));
        }
        // Corners without a uv or normal in a file whose other faces have them
        // take the extra (0, 0) uv and zero normal appended below.
        let vt = match resolved[1] {
            Some(vt) => Some(vt),
            None if self.survey.any_vt => {
                self.missing_vt += 1;
                Some(self.survey.totals.vt + 1)
            }
            None => None,
        };
        let vn = match resolved[2] {
            Some(vn) => Some(vn),
            None if self.survey.any_vn => {
                self.missing_vn += 1;
                Some(self.survey.totals.vn + 1)
            }
            None => None,
        };
        use std::fmt::Write as _;
        let _ = match (vt, vn) {
            (None, None) => write!(self.rest_text, " {v}"),
            (Some(vt), None) => write!(self.rest_text, " {v}/{vt}"),
            (None, Some(vn)) => write!(self.rest_text, " {v}//{vn}"),
            (Some(vt), Some(vn)) => write!(self.rest_text, " {v}/{vt}/{vn}"),
        };
        Ok(())
    }

    /// The normalised OBJ: an error if it has no faces; the warnings of what was skipped or
    /// filled in, and the extra uv and normal the filled-in corners name.
    fn finish(mut self) -> Result<NormalizedObj> {
        if self.faces == 0 {
            let lines_skipped = self.lines_skipped;
            let skipped = if lines_skipped > 0 {
                format!(" ({lines_skipped} line or point elements, which relief does not draw)")
            } else {
                String::new()
            };
            return Err(Error::Mesh {
                path: shown(self.path),
                message: format!("no triangles: the file has no faces{skipped}"),
            });
        }
        self.summarize();
        let mut text = format!("mtllib {MATERIALS_LIBRARY}\n");
        text.reserve(self.vertices.len() + self.rest_text.len());
        text.push_str(&self.vertices);
        text.push_str(&self.rest_text);
        Ok(NormalizedObj {
            text,
            mtllibs: self.mtllibs,
            usemtl: self.usemtl,
            warnings: self.warnings,
        })
    }

    /// One warning per kind of thing skipped or filled in; the extra zero normal and (0, 0)
    /// uv appended to the vertex data where corners take them.
    fn summarize(&mut self) {
        let name = shown(self.path);
        let name = name.display();
        let warnings = &mut self.warnings;
        let w_ignored = self.w_ignored;
        if w_ignored > 0 {
            warnings.push(format!(
                "{name}: {w_ignored} vertices have a w weight, which polygons ignore"
            ));
        }
        let lines_skipped = self.lines_skipped;
        if lines_skipped > 0 {
            warnings.push(format!(
                "{name}: {lines_skipped} line or point elements skipped; relief draws faces"
            ));
        }
        let small_faces = self.small_faces;
        if small_faces > 0 {
            warnings.push(format!(
                "{name}: {small_faces} faces with fewer than 3 corners skipped"
            ));
        }
        let missing_vn = self.missing_vn;
        if missing_vn > 0 {
            warnings.push(format!(
                "{name}: {missing_vn} face corners have no normal while others do; their faces are shaded flat"
            ));
            self.vertices.push_str("vn 0 0 0\n");
        }
        let missing_vt = self.missing_vt;
        if missing_vt > 0 {
            warnings.push(format!(
                "{name}: {missing_vt} face corners have no texture coordinate while others do; they take (0, 0)"
            ));
            self.vertices.push_str("vt 0 0\n");
        }
        for (dangling, what) in [
            (self.survey.dangling_vt, "texture coordinates"),
            (self.survey.dangling_vn, "normals"),
        ] {
            if dangling {
                warnings.push(format!(
                    "{name}: faces name {what} but the file defines none; drawn without them"
                ));
            }
        }
        if !self.unsupported.is_empty() {
            warnings.push(format!(
                "{name}: statements relief does not draw were skipped: {}",
                self.unsupported.join(", ")
            ));
        }
    }
}

fn numbers(rest: &str) -> std::result::Result<Vec<f32>, String> {
    rest.split_whitespace()
        .map(|word| match word.parse::<f32>() {
            Ok(value) if value.is_finite() => Ok(value),
            Ok(_) => Err(format!("{word:?} is not a finite number")),
            Err(_) => Err(format!(
                "{:?} is not a number",
                word.chars().take(40).collect::<String>()
            )),
        })
        .collect()
}

fn push_line(out: &mut String, keyword: &str, values: &[f32]) {
    use std::fmt::Write as _;
    out.push_str(keyword);
    for value in values {
        // `{:?}` of an f32 round-trips exactly.
        let _ = write!(out, " {value:?}");
    }
    out.push('\n');
}

/// A 1-based absolute index from an OBJ index: positive ones count from the first
/// definition in the file (forward references allowed, as tinyobjloader does), negative ones
/// back from the last definition before the face.
fn resolve(
    text: &str,
    what: &str,
    before: usize,
    total: usize,
) -> std::result::Result<usize, String> {
    let index: i64 = text.parse().map_err(|_| {
        format!(
            "{what} index {:?} is not a number",
            text.chars().take(40).collect::<String>()
        )
    })?;
    let resolved = if index < 0 {
        before as i64 + index + 1
    } else {
        index
    };
    if index == 0 || resolved < 1 || resolved > total as i64 {
        let defined = if index < 0 {
            format!("{before} defined before it")
        } else {
            format!("{total} defined")
        };
        return Err(format!("{what} index {index} is out of range ({defined})"));
    }
    Ok(resolved as usize)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn norm(text: &str) -> Result<NormalizedObj> {
        normalize(Path::new("t.obj"), text.as_bytes())
    }

    #[test]
    fn mixed_attributes_get_one_per_corner() {
        let n = norm("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1 2 3\nf 1//1 2//1 3//1\n").unwrap();
        assert!(n.text.contains("f 1//2 2//2 3//2\n"), "{}", n.text);
        assert!(n.text.contains("f 1//1 2//1 3//1\n"), "{}", n.text);
        assert!(n.text.contains("vn 0.0 0.0 0.0\n") || n.text.contains("vn 0 0 0\n"));
    }

    #[test]
    fn forward_references_bom_and_weights() {
        let n = norm("\u{feff}f 1//1 2//1 3//1\nv 0 0 0 2\nv 1 0 0\nv 0 1 0\nvn 0 0 1\n").unwrap();
        let f = n.text.find("f 1//1").unwrap();
        assert!(
            n.text.find("vn ").unwrap() < f,
            "vertex data first: {}",
            n.text
        );
        assert!(n.text.contains("v 0.0 0.0 0.0\n"), "w dropped: {}", n.text);
        assert_eq!(n.warnings.len(), 1, "{:?}", n.warnings);
    }

    #[test]
    fn errors_carry_the_line() {
        for (text, line) in [
            ("v 0 0 0\nv nan 0 0\n", 2),
            ("v 0 0\n", 1),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\n\nf 1 2 4\n", 5),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n", 4),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n", 4),
            ("v 0 0 0\n\u{e9}\nv 1 \u{e9} 0\n", 3),
        ] {
            let message = norm(text).err().map(|e| e.to_string()).unwrap_or_default();
            assert!(
                message.starts_with(&format!("t.obj: line {line}: ")),
                "{text:?}: {message}"
            );
        }
    }

    #[test]
    fn lines_only_is_no_triangles() {
        let message = norm("v 0 0 0\nv 1 0 0\nl 1 2\n").err().unwrap().to_string();
        assert!(
            message.contains("no triangles") && message.contains("line or point"),
            "{message}"
        );
    }

    #[test]
    fn libraries_split_and_latin1_comments_pass() {
        let n = norm("# caf\u{e9}\nmtllib\ta.mtl  b.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
            .unwrap();
        let names: Vec<&str> = n.mtllibs.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["a.mtl", "b.mtl"]);
        let latin1 = b"# caf\xe9\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
        assert!(normalize(Path::new("t.obj"), latin1).is_ok());
    }
}
