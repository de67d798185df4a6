//! Shading methods: where the shading normal comes from. One enum; each maps to a value of the
//! shaders' `shadingMethod` uniform (and `useNormalTexture`), so adding one touches the shader,
//! this file and nothing else.

use std::{fmt, str::FromStr};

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

    /// The method's name on the command line and in CSV files.
    pub fn name(self) -> &'static str {
        match self {
            Method::Vertex => "vertex",
            Method::Fragment => "fragment",
            Method::Tangent => "tangent",
            Method::Derivative => "derivative",
            Method::Geometry => "geometry",
            Method::Lesson => "lesson",
            Method::LessonModelView => "lesson-mv",
        }
    }

    /// Whether the method samples the normal map (the lesson's `useNormalTexture`).
    pub fn uses_normal_map(self) -> bool {
        matches!(
            self,
            Method::Tangent | Method::Derivative | Method::Lesson | Method::LessonModelView
        )
    }

    /// The value of the shaders' `shadingMethod` uniform.
    pub(crate) fn shader_code(self) -> u32 {
        match self {
            Method::Vertex => 0,
            Method::Fragment | Method::Geometry => 1,
            Method::Tangent => 2,
            Method::Derivative => 3,
            Method::Lesson => 4,
            Method::LessonModelView => 5,
        }
    }
}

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
