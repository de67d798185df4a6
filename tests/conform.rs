//! Conformance against the CPU reference: every case passes on this device (lavapipe in CI),
//! and every mistake a driver could make, injected into the reference side, fails a case,
//! caught by a named comparison. Validation on.

mod common;

use relief::{
    conform::{self, Verdict},
    reference::{Faults, FillRule},
};

fn case(name: &str) -> conform::Case {
    conform::cases()
        .into_iter()
        .find(|c| c.name == name)
        .unwrap_or_else(|| panic!("no case {name}"))
}

#[test]
fn every_case_passes_on_this_device() {
    let cases = conform::cases();
    assert!(cases.len() >= 30, "{} cases", cases.len());
    let mut renderer = common::renderer();
    let mut failed = Vec::new();
    for case in &cases {
        let result = conform::run_case(&mut renderer, case, Faults::default()).expect("case runs");
        let c = &result.comparison;
        println!(
            "{:28} {:14} interior {:6}/{:6} ({:5.1}%) max {:2}  edge {:5} by deviation {:3}",
            case.name,
            result.verdict.name(),
            c.interior,
            c.covered,
            100.0 * c.interior as f64 / c.covered.max(1) as f64,
            c.interior_max_difference,
            c.edge,
            c.edge_by_deviation
        );
        if result.verdict != Verdict::Pass {
            failed.push(format!(
                "{}: {:?} ({})",
                case.name,
                result.verdict,
                c.caught_by()
            ));
        }
    }
    common::finish(renderer);
    assert!(failed.is_empty(), "cases not passing: {failed:#?}");
}

/// Runs `name` with `faults` on the reference side; it must fail, and says what caught it.
fn fails(name: &str, faults: Faults) -> &'static str {
    fails_case(&case(name), faults)
}

fn fails_case(case: &conform::Case, faults: Faults) -> &'static str {
    let name = case.name;
    let mut renderer = common::renderer();
    let result = conform::run_case(&mut renderer, case, faults).expect("case runs");
    common::finish(renderer);
    let c = &result.comparison;
    println!(
        "{name} with {faults:?}: {:?}, caught by {} ({} interior, {} edge, {} background pixels failed; fuzzy {:.4}, FLIP {:.4})",
        result.verdict,
        c.caught_by(),
        c.interior_failed,
        c.edge_failed,
        c.background_failed,
        c.fuzzy,
        c.flip_mean
    );
    assert_eq!(
        result.verdict,
        Verdict::Fail,
        "{name} passed with {faults:?}"
    );
    c.caught_by()
}

#[test]
fn a_normal_map_decoded_as_srgb_fails() {
    let faults = Faults {
        srgb_normal_map: true,
        ..Faults::default()
    };
    assert_eq!(fails("flat-map", faults), "interior threshold");
}

#[test]
fn a_flipped_green_channel_fails() {
    let faults = Faults {
        flip_green: true,
        ..Faults::default()
    };
    assert_eq!(fails("mirrored-uv", faults), "interior threshold");
}

#[test]
fn a_dropped_tangent_handedness_fails() {
    let faults = Faults {
        drop_handedness: true,
        ..Faults::default()
    };
    assert_eq!(fails("mirrored-uv", faults), "interior threshold");
}

#[test]
fn a_half_pixel_viewport_offset_fails() {
    let faults = Faults {
        half_pixel_offset: true,
        ..Faults::default()
    };
    fails("default", faults);
}

#[test]
fn a_crack_along_shared_edges_fails() {
    // The reference leaves the diagonal's pixels to neither triangle: nothing may cover them.
    let faults = Faults {
        fill_rule: FillRule::Gap,
        ..Faults::default()
    };
    assert_eq!(fails("shared-diagonal", faults), "background");
}

#[test]
fn a_double_hit_along_shared_edges_fails() {
    // Covered by both, the first drawn wins the depth test: the diagonal takes the first
    // triangle's colour. The device gives each tie to exactly one of the two, so in one of
    // the two draw orders that is the second drawn, and the case must fail there.
    let faults = Faults {
        fill_rule: FillRule::DoubleHit,
        ..Faults::default()
    };
    let reversed = conform::Case {
        name: "shared-diagonal-reversed",
        what: "the shared diagonal, the upper triangle drawn first",
        build: || conform::shared_diagonal(true),
    };
    let mut renderer = common::renderer();
    let verdicts: Vec<Verdict> = [case("shared-diagonal"), reversed]
        .iter()
        .map(|c| conform::run_case(&mut renderer, c, faults).expect("case runs"))
        .map(|r| {
            println!(
                "{}: {:?} caught by {}",
                r.name,
                r.verdict,
                r.comparison.caught_by()
            );
            r.verdict
        })
        .collect();
    common::finish(renderer);
    assert!(verdicts.contains(&Verdict::Fail), "{verdicts:?}");
}

#[test]
fn a_level_of_detail_off_by_one_fails() {
    let faults = Faults {
        lod_bias: 1.0,
        ..Faults::default()
    };
    fails("size-257x131", faults);
}

#[test]
fn missing_perspective_correction_fails() {
    let faults = Faults {
        affine_interpolation: true,
        ..Faults::default()
    };
    fails("default", faults);
}
