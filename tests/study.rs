//! Properties the speed/accuracy study must show (no timings are asserted).

use relief::Measure as _;
mod common;

use std::{path::Path, process::Command};

use relief::{
    scene::analytic::Surface,
    study::{self, Config, Plan, Row},
    Method, Renderer,
};

fn plan(width: u32) -> Plan {
    Plan {
        width,
        height: width,
        frames: 1,
        warmup: 0,
        reference_cells: 256,
        geometry_cells: vec![],
        base_cells: vec![],
        map_sizes: vec![],
        scenes: vec![Surface::Bumps],
        map_bits: 8,
        msaa_samples: vec![],
        brdfs: vec![study::Brdf::BlinnPhong],
    }
}

fn measure_all(renderer: &mut Renderer, plan: &Plan, configs: &[Config]) -> Vec<Row> {
    let (reference, _) =
        study::reference(renderer, plan, (configs[0].scene, configs[0].brdf)).expect("reference");
    configs
        .iter()
        .map(|c| study::measure(renderer, plan, c, &reference).expect("measure"))
        .collect()
}

fn config(scene: Surface, method: Method, cells: u32, map_size: u32) -> Config {
    Config {
        scene,
        method,
        cells,
        map_size,
        samples: 1,
        brdf: study::Brdf::BlinnPhong,
    }
}

fn errors(rows: &[Row]) -> Vec<f32> {
    rows.iter().map(|r| r.normal_err_mean_deg).collect()
}

#[test]
fn geometry_error_falls_as_tessellation_rises() {
    let mut renderer = common::renderer();
    let configs: Vec<_> = [4, 8, 16, 32, 64]
        .map(|cells| config(Surface::Bumps, Method::Geometry, cells, 0))
        .to_vec();
    let errors = errors(&measure_all(&mut renderer, &plan(128), &configs));
    for pair in errors.windows(2) {
        assert!(
            pair[1] < pair[0] * 0.8,
            "geometry error must fall with tessellation: {errors:?}"
        );
    }
    common::finish(renderer);
}

#[test]
fn mapped_error_falls_with_map_size_then_flattens() {
    let mut renderer = common::renderer();
    let sizes = [8, 16, 32, 64, 128, 256];
    let configs: Vec<_> = sizes
        .map(|size| config(Surface::Bumps, Method::Tangent, 8, size))
        .to_vec();
    let errors = errors(&measure_all(&mut renderer, &plan(128), &configs));
    // Falls while the map is coarser than the frame...
    for pair in errors[..3].windows(2) {
        assert!(
            pair[1] < pair[0] * 0.8,
            "error must fall with map size: {sizes:?} → {errors:?}"
        );
    }
    // ...then flattens: once a texel is smaller than a pixel, 8-bit quantisation (≈0.3°) and
    // mip filtering over the pixel footprint set the floor, so larger maps stay near the best.
    let best = errors.iter().copied().fold(f32::MAX, f32::min);
    for (size, error) in sizes.iter().zip(&errors).skip(3) {
        assert!(
            *error < best + 0.35,
            "map {size}: {error:.3}° is far above the floor {best:.3}° ({errors:?})"
        );
    }
    common::finish(renderer);
}

#[test]
fn tangent_beats_fragment_at_equal_triangles() {
    let mut renderer = common::renderer();
    for cells in [4, 16] {
        let configs = [
            config(Surface::Bumps, Method::Fragment, cells, 0),
            config(Surface::Bumps, Method::Tangent, cells, 128),
        ];
        let errors = errors(&measure_all(&mut renderer, &plan(128), &configs));
        assert!(
            errors[1] * 3.0 < errors[0],
            "{cells}² cells: tangent {:.3}° vs fragment {:.3}°",
            errors[1],
            errors[0]
        );
    }
    common::finish(renderer);
}

/// On the plane z = 0 with its uniform parametrisation both frames are the same frame, so the
/// two methods' shading normals agree pixel by pixel up to float rounding.
#[test]
fn tangent_and_derivative_agree_on_a_plane() {
    let mut renderer = common::renderer();
    let plan = Plan {
        scenes: vec![Surface::Plane],
        ..plan(128)
    };
    let frame = study::frame(plan.width, plan.height);
    let mut normals = Vec::new();
    for method in [Method::Tangent, Method::Derivative] {
        // A bumpy map on the flat plane, so that the frames' orientation matters.
        let (mesh, _) = study::build(&config(Surface::Plane, method, 4, 64), 8);
        let map = Surface::Bumps.bake_normal_map(&mesh, 4, 64);
        let material = relief::MaterialDesc {
            normal_map: Some(common::pixels("bumps on a plane", map)),
            ..relief::MaterialDesc::default()
        };
        let mesh = renderer.upload_mesh(&mesh).expect("mesh");
        let material = renderer.upload_material(&material).expect("material");
        let measured = renderer
            .render_measured(&relief::FrameDesc {
                method,
                draws: vec![relief::Draw::new(mesh, material)],
                ..frame.clone()
            })
            .expect("render");
        normals.push(measured.normals);
    }
    let mut angles = Vec::new();
    for (a, b) in normals[0].iter().zip(&normals[1]) {
        if a[3] > 0.5 && b[3] > 0.5 {
            let (a, b) = (
                glam::Vec3::new(a[0], a[1], a[2]),
                glam::Vec3::new(b[0], b[1], b[2]),
            );
            angles.push(relief::compare::angle_degrees(a, b));
        }
    }
    assert!(angles.len() > 5000, "the plane should cover the frame");
    let (mean, p95, max) = relief::compare::angle_statistics(angles);
    eprintln!("tangent vs derivative on the plane: mean {mean:.4}°, p95 {p95:.4}°, max {max:.4}°");
    // Bound: 0.05° mean, 0.5° max; measured 0.00x° (float rounding in the two constructions).
    assert!(
        mean < 0.05 && max < 0.5,
        "tangent vs derivative: mean {mean:.4}°, p95 {p95:.4}°, max {max:.4}°"
    );
    common::finish(renderer);
}

/// The bake inverts exactly what the shader does: the base mesh with its baked map, at a size
/// the frame resolves texel for pixel, reproduces the exact normal to within 8-bit rounding.
#[test]
fn baked_map_round_trips() {
    let mut renderer = common::renderer();
    let plan = plan(256);
    let (reference, _) = study::reference(
        &mut renderer,
        &plan,
        (Surface::Bumps, study::Brdf::BlinnPhong),
    )
    .expect("reference");
    let row = study::measure(
        &mut renderer,
        &plan,
        &config(Surface::Bumps, Method::Tangent, 16, 256),
        &reference,
    )
    .expect("measure");
    // 8-bit UNORM cannot hold 0 (128 decodes to +0.0039): each tangential component is off by
    // up to half a step, about 0.22°, so the floor of the mean is near 0.3°. Bound: 0.4°.
    assert!(
        row.normal_err_mean_deg < 0.4,
        "round trip: mean normal error {:.3}°",
        row.normal_err_mean_deg
    );
    eprintln!(
        "round trip: mean {:.3}°, p95 {:.3}°",
        row.normal_err_mean_deg, row.normal_err_p95_deg
    );
    common::finish(renderer);
}

#[test]
fn quick_study_writes_the_csv_and_charts() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("study-quick");
    let _ = std::fs::remove_dir_all(&dir);
    let output = Command::new(env!("CARGO_BIN_EXE_relief"))
        .args(["study", "--quick", "--validate", "--out"])
        .arg(&dir)
        .output()
        .expect("run relief study");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let csv = std::fs::read_to_string(dir.join("study.csv")).expect("study.csv");
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some(study::CSV_HEADER));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(
        rows.len(),
        Plan::quick().configs().len(),
        "one row per configuration"
    );
    for row in &rows {
        assert_eq!(row.len(), 16, "{row:?}");
        assert!(["blinn-phong", "ggx"].contains(&row[15]), "{row:?}");
        for value in &row[2..15] {
            assert!(
                value.parse::<f64>().is_ok_and(f64::is_finite),
                "not a finite number: {value} in {row:?}"
            );
        }
    }
    // The MSAA rows: the same geometry at 4 samples is nearer the reference's area coverage
    // at its silhouette than at 1 sample.
    let edge_error = |triangles: &str, samples: &str| -> f64 {
        let row = rows
            .iter()
            .find(|r| {
                r[0] == "bumps"
                    && r[1] == "geometry"
                    && r[2] == triangles
                    && r[13] == samples
                    && r[15] == "blinn-phong"
            })
            .unwrap_or_else(|| {
                panic!("no bumps geometry row, {triangles} triangles, {samples} samples")
            });
        row[14].parse().unwrap()
    };
    for cells in Plan::quick().geometry_cells {
        let triangles = (2 * cells * cells).to_string();
        let (one, four) = (edge_error(&triangles, "1"), edge_error(&triangles, "4"));
        assert!(
            four < 0.7 * one,
            "{triangles} triangles: edge coverage error {four} at 4 samples, {one} at 1"
        );
    }
    for chart in ["speed-accuracy", "error-triangles"] {
        for ext in ["svg", "png"] {
            let path = dir.join(format!("{chart}.{ext}"));
            let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
            assert!(size > 1000, "{} missing or empty", path.display());
        }
    }
    let convergence =
        std::fs::read_to_string(dir.join("convergence.txt")).expect("convergence.txt");
    // Two scenes, each under both BRDFs.
    assert_eq!(convergence.lines().count(), 4, "{convergence}");
    // Each single-sample Blinn-Phong row but the vertex method's has its GGX twin, with the
    // same shading normals (the BRDF changes the colour, not N) and another picture.
    let mut twins = 0;
    for phong in rows
        .iter()
        .filter(|r| r[15] == "blinn-phong" && r[13] == "1" && r[1] != "vertex")
    {
        let ggx = rows
            .iter()
            .find(|r| r[15] == "ggx" && r[..4] == phong[..4])
            .unwrap_or_else(|| panic!("no GGX row for {phong:?}"));
        assert_eq!(ggx[7], phong[7], "normal error differs: {phong:?} {ggx:?}");
        twins += usize::from(ggx[10] != phong[10]);
    }
    assert!(twins > 0, "every GGX row has its Blinn-Phong twin's PSNR");
    assert!(!rows.iter().any(|r| r[15] == "ggx" && r[1] == "vertex"));
}

#[test]
fn max_error_picks_a_model_that_meets_the_bound() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("least-model");
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("least.png");
    let output = Command::new(env!("CARGO_BIN_EXE_relief"))
        .args(["render", "--max-error", "1.0", "--size", "64x64", "--out"])
        .arg(&out)
        .output()
        .expect("run relief");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let chosen = stdout
        .lines()
        .find(|l| l.starts_with("chosen:"))
        .expect("a chosen line");
    let error: f32 = chosen
        .split("mean normal error ")
        .nth(1)
        .and_then(|rest| rest.split('°').next())
        .and_then(|e| e.parse().ok())
        .expect("the chosen error");
    assert!(error <= 1.0, "{chosen}");
    assert!(stdout.contains("geometry alone:"), "{stdout}");
    assert!(out.exists());
    let impossible = Command::new(env!("CARGO_BIN_EXE_relief"))
        .args(["render", "--max-error", "0.0001", "--out"])
        .arg(dir.join("never.png"))
        .output()
        .expect("run relief");
    assert!(!impossible.status.success());
    // Below what the densest configurations reach: refused before the sweep, naming the best.
    let stderr = String::from_utf8_lossy(&impossible.stderr);
    assert!(
        stderr.contains("cannot be reached") && stderr.contains("at best"),
        "{stderr}"
    );
    assert!(!dir.join("never.png").exists());
}
