// The shading methods, written once. `build.rs` includes this file (`include!`) to compile one
// shader variant per distinct `code` and to define the shaders' `METHOD_*` constants from
// `define`; `src/method.rs` reads it for names, codes and whether the normal map is sampled;
// the pipeline table, the CLI and the charts go through `Method`. A new method is a row here,
// a variant of the `Method` enum in the same position, and its branch in the shaders.
//
// Plain data only: build.rs compiles it without the crate around it.

/// One shading method.
pub struct MethodRow {
    /// The name on the command line, in CSV files and in chart legends.
    pub name: &'static str,
    /// The shaders' method code (`FIXED_METHOD`, `shadingMethod`).
    pub code: u32,
    /// The GLSL constant naming `code` (`const uint METHOD_X = code;`), or "" when the row
    /// shares another row's code.
    #[allow(dead_code)] // read by build.rs only
    pub define: &'static str,
    /// Whether the method samples the normal map (the lesson's `useNormalTexture`).
    pub uses_normal_map: bool,
    /// Chart colour, sRGB.
    pub color: [u8; 3],
}

#[rustfmt::skip]
pub const METHOD_TABLE: [MethodRow; 7] = [
    MethodRow { name: "vertex", code: 0, define: "METHOD_VERTEX", uses_normal_map: false, color: [148, 103, 189] },
    MethodRow { name: "fragment", code: 1, define: "METHOD_FRAGMENT", uses_normal_map: false, color: [255, 127, 14] },
    MethodRow { name: "tangent", code: 2, define: "METHOD_TANGENT", uses_normal_map: true, color: [31, 119, 180] },
    MethodRow { name: "derivative", code: 3, define: "METHOD_DERIVATIVE", uses_normal_map: true, color: [44, 160, 44] },
    // Shaded as `fragment`: the difference is the dense mesh the caller draws.
    MethodRow { name: "geometry", code: 1, define: "", uses_normal_map: false, color: [214, 39, 40] },
    MethodRow { name: "lesson", code: 4, define: "METHOD_LESSON", uses_normal_map: true, color: [140, 86, 75] },
    MethodRow { name: "lesson-mv", code: 5, define: "METHOD_LESSON_MODEL_VIEW", uses_normal_map: true, color: [127, 127, 127] },
];
