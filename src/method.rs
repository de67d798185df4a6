//! Shading methods: where the shading normal comes from. One enum over the one table in
//! `method_table.rs`, which `build.rs` also reads to compile a shader variant per method.

use std::{fmt, str::FromStr};

use crate::method_table::{MethodRow, METHOD_TABLE};

/// How a frame is shaded.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Method {
    /// Lighting per vertex, interpolated (Gouraud); no normal map.
    Vertex,
    /// Per-fragment lighting with the interpolated vertex normal (useNormalTexture = 0).
    Fragment,
    /// Normal map with vertex tangents and the handedness sign: the lesson's mTbn. The default.
    #[default]
    Tangent,
    /// Normal map with a tangent frame from screen-space derivatives (no tangent attribute).
    Derivative,
    /// A dense mesh with per-fragment lighting and no normal map: detail as geometry. The
    /// renderer shades it as `Fragment`; the difference is the mesh the caller draws.
    Geometry,
    /// The lesson's listing, literally, kept for comparison: the tangent through `mNormal`
    /// with w = 1, bitangent = cross(N, T) without the handedness sign, no back-face flip,
    /// no horizon check, an unclamped two-channel decode. `mNormal` is the 4×4 inverse
    /// transpose of the model-view, which keeps translation out of xyz even with w = 1.
    Lesson,
    /// The lesson with `mNormal` = the model-view itself (what many programs pass for rigid
    /// motion): with w = 1 the translation leaks into the tangent.
    LessonModelView,
}

impl Method {
    pub const ALL: [Method; 7] = [
        Method::Vertex,
        Method::Fragment,
        Method::Tangent,
        Method::Derivative,
        Method::Geometry,
        Method::Lesson,
        Method::LessonModelView,
    ];

    fn row(self) -> &'static MethodRow {
        // `ALL` and `METHOD_TABLE` list the methods in the same order (checked below).
        &METHOD_TABLE[self as usize]
    }

    /// The method's name on the command line and in CSV files.
    pub fn name(self) -> &'static str {
        self.row().name
    }

    /// Whether the method samples the normal map (the lesson's `useNormalTexture`).
    pub fn uses_normal_map(self) -> bool {
        self.row().uses_normal_map
    }

    /// The shaders' method code (`FIXED_METHOD`, `shadingMethod`).
    pub(crate) fn shader_code(self) -> u32 {
        self.row().code
    }

    /// The method's colour in charts, sRGB.
    pub fn chart_color(self) -> [u8; 3] {
        self.row().color
    }
}

// The enum and the table must agree: each variant's discriminant is its row.
const _: () = {
    let mut i = 0;
    while i < Method::ALL.len() {
        assert!(Method::ALL[i] as usize == i);
        i += 1;
    }
    assert!(Method::ALL.len() == METHOD_TABLE.len());
};

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == text)
            .ok_or_else(|| {
                let names: Vec<_> = Method::ALL.iter().map(|m| m.name()).collect();
                format!("unknown method {text:?}; one of {}", names.join(", "))
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_follow_the_table() {
        for (method, row) in Method::ALL.iter().zip(&METHOD_TABLE) {
            assert_eq!(method.name(), row.name);
            assert_eq!(method.name().parse::<Method>(), Ok(*method));
        }
    }
}
