//! Where normal mapping breaks (docs/stability.md): for each case, the default method passes
//! its bound, and the method (or variant) known to break there fails it, under Blinn-Phong
//! and under GGX (glTF's BRDF; rows `METHOD+ggx`, no vertex method). NaN and Inf checks read
//! the float normal target, not 8-bit output.

mod common;

use relief::stability::{self, Brdf, CaseReport};

fn run(case: &str, shading: Brdf) -> CaseReport {
    let mut renderer = common::renderer();
    let report = stability::run_case(&mut renderer, case, shading).expect("run the case");
    common::finish(renderer);
    report
}

fn passes(report: &CaseReport, method: &str) -> bool {
    let rows: Vec<_> = report.rows.iter().filter(|r| r.method == method).collect();
    assert!(!rows.is_empty(), "{}: no rows for {method}", report.case);
    rows.iter().all(|r| r.pass())
}

/// Under each shading: the default passes; each of `breaking` fails; every other method
/// listed in `passing` passes (under GGX with `+ggx` after each name, the vertex method,
/// which PBR refuses, left out).
fn check(case: &str, breaking: &[&str], passing: &[&str]) {
    for shading in Brdf::ALL {
        let named = |names: &[&str]| -> Vec<String> {
            names
                .iter()
                .filter(|&&name| shading == Brdf::BlinnPhong || name != "vertex")
                .map(|name| format!("{name}{}", shading.suffix()))
                .collect()
        };
        check_shaded(case, shading, &named(breaking), &named(passing));
    }
}

fn check_shaded(case: &str, shading: Brdf, breaking: &[String], passing: &[String]) {
    let report = run(case, shading);
    let table: Vec<String> = report
        .rows
        .iter()
        .map(|r| {
            format!(
                "{} {} = {:.4} ({})",
                r.method,
                r.metric,
                r.value,
                if r.pass() { "pass" } else { "fail" }
            )
        })
        .collect();
    let table = table.join("\n");
    let default = format!("{}{}", stability::DEFAULT_METHOD.name(), shading.suffix());
    assert!(
        passes(&report, &default),
        "{case}: the default fails\n{table}"
    );
    for method in breaking {
        assert!(
            !passes(&report, method),
            "{case}: {method} should fail\n{table}"
        );
    }
    for method in passing {
        assert!(
            passes(&report, method),
            "{case}: {method} should pass\n{table}"
        );
    }
}

#[test]
fn mirrored_uv_quad_pair() {
    check("mirrored-uv-quad", &["lesson"], &["derivative"]);
}

#[test]
fn mirrored_uv_islands_on_a_sphere() {
    check("mirrored-uv-sphere", &["lesson"], &["derivative"]);
}

#[test]
fn degenerate_uv_triangles_stay_finite() {
    check(
        "degenerate-uv",
        &[],
        &["mikktspace", "vertex", "fragment", "derivative", "lesson"],
    );
}

#[test]
fn obj_normals_are_repaired_and_nan_rejected() {
    check("obj-repair", &[], &["loader"]);
}

#[test]
fn non_uniform_scale_matches_the_pre_scaled_mesh() {
    check(
        "nonuniform-scale",
        &["lesson", "lesson-mv"],
        &["fragment", "derivative"],
    );
}

#[test]
fn negative_scale_matches_the_pre_mirrored_mesh() {
    check("negative-scale", &[], &["fragment", "derivative"]);
}

#[test]
fn translation_leaks_only_through_the_model_view_as_m_normal() {
    // mNormal = inverse transpose keeps translation out of xyz even with w = 1; mNormal =
    // model-view does not.
    check("translation-1e3", &["lesson-mv"], &["lesson"]);
}

#[test]
fn precision_far_from_the_origin() {
    check(
        "precision-1e5",
        &["f32-composition"],
        &["fragment", "derivative"],
    );
}

#[test]
fn normal_map_decoded_as_srgb_tilts_a_flat_map() {
    check(
        "colour-space",
        &["tangent+srgb-decode"],
        &["derivative", "lesson"],
    );
}

#[test]
fn green_channel_convention() {
    check(
        "green-channel",
        &["tangent+directx-map-read-as-opengl"],
        &["tangent+directx-map-normal-y-down", "derivative"],
    );
}

#[test]
fn no_light_below_the_geometric_horizon() {
    check("below-horizon", &["lesson"], &["derivative", "fragment"]);
}

#[test]
fn leaning_vertex_normals_do_not_cut_lit_faces() {
    check(
        "leaning-normals",
        &[],
        &["derivative", "fragment", "lesson"],
    );
}

#[test]
fn silhouettes_do_not_change() {
    check("silhouette", &[], &["derivative", "lesson", "vertex"]);
}

#[test]
fn back_faces_flip_normal_and_frame() {
    check("back-faces", &["lesson"], &["derivative", "fragment"]);
}

#[test]
fn two_channel_maps_never_give_nan() {
    check("two-channel", &["lesson"], &["derivative"]);
}

#[test]
fn minification_default_is_the_stablest() {
    let report = run("minification", Brdf::BlinnPhong);
    let value = |method: &str, metric: &str| {
        report
            .rows
            .iter()
            .find(|r| r.method == method && r.metric == metric)
            .map(|r| r.value)
            .unwrap_or_else(|| panic!("no {metric} for {method}"))
    };
    let default = stability::DEFAULT_METHOD.name();
    for metric in ["flicker_excess", "mean_error_vs_supersampled"] {
        let best = value(default, metric);
        for variant in ["tangent+mips-off", "tangent+mips-renormalized"] {
            assert!(
                best < value(variant, metric),
                "{metric}: default {best:.4} is not below {variant} {:.4}",
                value(variant, metric)
            );
        }
    }
    assert!(passes(&report, default));
    assert!(!passes(&report, "tangent+mips-off"));
}

/// Under GGX the default (Toksvig's mips) stays the stablest in motion: it flickers less than
/// the supersampled reference, and no mips flickers more than the bound. (Its mean error
/// against the reference fails the bound under GGX: docs/stability.md, "Under GGX".)
#[test]
fn minification_under_ggx_the_default_does_not_flicker() {
    let report = run("minification", Brdf::Ggx);
    let row = |method: &str| {
        report
            .rows
            .iter()
            .find(|r| r.method == method && r.metric == "flicker_excess")
            .unwrap_or_else(|| panic!("no flicker_excess for {method}"))
    };
    let (default, no_mips) = (row("tangent+ggx"), row("tangent+mips-off+ggx"));
    assert!(default.pass(), "tangent+ggx flickers: {}", default.value);
    assert!(!no_mips.pass(), "mips off passes: {}", no_mips.value);
    assert!(default.value < no_mips.value);
}

/// The GGX rows are shaded with GGX: the same case draws another picture than under
/// Blinn-Phong (GGX's normalised highlight, its Lambert over π with the light × π), every
/// row carries `+ggx`, and the vertex method, which PBR refuses, has none.
#[test]
fn the_ggx_rows_are_shaded_with_ggx() {
    let (phong, ggx) = (
        run("leaning-normals", Brdf::BlinnPhong),
        run("leaning-normals", Brdf::Ggx),
    );
    assert!(ggx.rows.iter().all(|r| r.method.ends_with("+ggx")));
    assert!(!ggx.rows.iter().any(|r| r.method.starts_with("vertex")));
    let image = |report: &CaseReport| {
        let (_, image) = report
            .images
            .iter()
            .find(|(name, _)| name == "tangent")
            .expect("tangent's image");
        image.clone()
    };
    let (a, b) = (image(&phong), image(&ggx));
    let differing = a
        .pixels()
        .zip(b.pixels())
        .filter(|(p, q)| (0..3).any(|c| p[c].abs_diff(q[c]) > 8))
        .count();
    assert!(
        differing > 1000,
        "only {differing} pixels differ by more than 8 levels"
    );
}
