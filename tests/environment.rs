//! Image-based light (`FrameDesc::environment`): the furnace (white spheres vanish into a
//! uniform white environment at every roughness, metal and dielectric), the environment's
//! axes and rotation, and the environments and frames that are refused.

mod common;

use relief::{
    glam::Vec3,
    scene::{InputLimits, PbrFactors, Vertex},
    Draw, Environment, EnvironmentLight, FrameDesc, MaterialDesc, Mesh,
};

/// A unit sphere at the origin, smooth normals, no tangents (no normal map reads them).
fn sphere() -> Mesh {
    let (rings, segments) = (48u32, 96u32);
    let mut vertices = Vec::new();
    for r in 0..=rings {
        let theta = std::f32::consts::PI * r as f32 / rings as f32;
        for s in 0..=segments {
            let phi = std::f32::consts::TAU * s as f32 / segments as f32;
            let n = Vec3::new(
                theta.sin() * phi.cos(),
                theta.cos(),
                theta.sin() * phi.sin(),
            );
            vertices.push(Vertex {
                position: n.to_array(),
                normal: n.to_array(),
                uv: [s as f32 / segments as f32, r as f32 / rings as f32],
                tangent: [1.0, 0.0, 0.0, 1.0],
                ..Vertex::default()
            });
        }
    }
    let mut indices = Vec::new();
    let row = segments + 1;
    for r in 0..rings {
        for s in 0..segments {
            let (a, b) = (r * row + s, (r + 1) * row + s);
            // Counter-clockwise seen from outside.
            indices.extend_from_slice(&[a, a + 1, b + 1, a, b + 1, b]);
        }
    }
    Mesh { vertices, indices }
}

fn white(metallic: f32, roughness: f32) -> MaterialDesc {
    MaterialDesc {
        base_color: [1.0; 3],
        pbr: Some(PbrFactors {
            metallic,
            roughness,
            emissive: [0.0; 3],
        }),
        ..MaterialDesc::default()
    }
}

/// A 48² frame of the sphere seen from +Z, filling most of it: no lights, no ambient, no
/// tone curve, a white background.
fn sphere_frame() -> FrameDesc {
    let mut frame = common::front_view(48, 48, Vec3::Z);
    frame.lights.clear();
    frame.ambient = Vec3::ZERO;
    frame.background = [255; 4];
    frame
}

/// The largest deviation from 1 of any channel over the pixels well inside the sphere's
/// outline (its silhouette pixels mix with the background).
fn furnace_deviation(image: &relief::image::Rgba32FImage) -> f32 {
    // The sphere (radius 1, eye at 3, 40° field of view) spans 0.97 of the half frame.
    let (w, h) = image.dimensions();
    let radius = 0.97 * w as f32 / 2.0;
    let mut worst = 0.0f32;
    for (x, y, pixel) in image.enumerate_pixels() {
        let dx = x as f32 + 0.5 - w as f32 / 2.0;
        let dy = y as f32 + 0.5 - h as f32 / 2.0;
        if (dx * dx + dy * dy).sqrt() > 0.85 * radius {
            continue;
        }
        for c in &pixel.0[..3] {
            worst = worst.max((c - 1.0).abs());
        }
    }
    worst
}

#[test]
fn the_furnace_white_spheres_vanish_into_a_white_environment() {
    let mut renderer = common::renderer();
    let environment = renderer
        .upload_environment(&Environment::uniform(Vec3::ONE).prefilter())
        .expect("environment");
    let mesh = renderer.upload_mesh(&sphere()).expect("mesh");
    let mut worst = Vec::new();
    for metallic in [0.0, 1.0] {
        for roughness in [0.0, 0.25, 0.5, 0.75, 1.0] {
            let material = renderer
                .upload_material(&white(metallic, roughness))
                .expect("material");
            let frame = FrameDesc {
                draws: vec![Draw::new(mesh, material)],
                environment: Some(EnvironmentLight::new(environment)),
                ..sphere_frame()
            };
            let pending = renderer.submit_linear(&frame).expect("submit");
            let image = renderer.wait_linear(pending).expect("frame");
            let deviation = furnace_deviation(&image);
            eprintln!("metallic {metallic}, roughness {roughness}: off by {deviation:.4}");
            worst.push((metallic, roughness, deviation));
        }
    }
    common::finish(renderer);
    // Single scattering alone loses 0.31 of a fully rough metal's light (docs/pbr.md): the
    // energy compensation must bring every sphere within 3 % of the background.
    for (metallic, roughness, deviation) in worst {
        assert!(
            deviation <= 0.03,
            "metallic {metallic}, roughness {roughness}: {deviation}"
        );
    }
}

#[test]
fn the_environment_turns_with_its_rotation() {
    // A panorama bright only in the quarter around its centre column (+X), seen in a mirror
    // sphere from +Z: unrotated, the right half of the sphere shows it; turned by 180°,
    // the left half.
    let (width, height) = (64u32, 32u32);
    let mut texels = Vec::with_capacity((width * height) as usize);
    for _row in 0..height {
        for column in 0..width {
            let u = (column as f32 + 0.5) / width as f32;
            let lit = (u - 0.5).abs() < 0.125;
            texels.push(if lit { [4.0; 3] } else { [0.05; 3] });
        }
    }
    let panorama = Environment::from_texels(width, height, texels).expect("panorama");
    let mut renderer = common::renderer();
    let environment = renderer
        .upload_environment(&panorama.prefilter())
        .expect("environment");
    let mesh = renderer.upload_mesh(&sphere()).expect("mesh");
    let mirror = renderer
        .upload_material(&white(1.0, 0.0))
        .expect("material");
    let rough = renderer
        .upload_material(&white(1.0, 1.0))
        .expect("material");
    let halves = |renderer: &mut relief::Renderer, material, rotation: f32| {
        let frame = FrameDesc {
            draws: vec![Draw::new(mesh, material)],
            environment: Some(EnvironmentLight {
                rotation,
                ..EnvironmentLight::new(environment)
            }),
            ..sphere_frame()
        };
        let pending = renderer.submit_linear(&frame).expect("submit");
        let image = renderer.wait_linear(pending).expect("frame");
        // The mean red of the sphere's left and right thirds along the middle row.
        let mean = |xs: std::ops::Range<u32>| {
            let n = xs.len() as f32;
            xs.map(|x| image.get_pixel(x, 24).0[0]).sum::<f32>() / n
        };
        (mean(4..16), mean(23..25), mean(32..44))
    };
    let (left, centre, right) = halves(&mut renderer, mirror, 0.0);
    let (turned_left, _, turned_right) = halves(&mut renderer, mirror, std::f32::consts::PI);
    // The sphere's centre faces the camera and mirrors +Z, dark in the panorama. A fully
    // rough metal there reads the cube's blurriest level, which the bright quarter reaches.
    let (_, rough_centre, _) = halves(&mut renderer, rough, 0.0);
    // Turned +90°, the panorama's centre column (+X) is seen looking along +Z, which the
    // mirror's centre reflects; turned -90°, along -Z.
    let quarter = std::f32::consts::FRAC_PI_2;
    let (_, plus_quarter, _) = halves(&mut renderer, mirror, quarter);
    let (_, minus_quarter, _) = halves(&mut renderer, mirror, -quarter);
    common::finish(renderer);
    eprintln!(
        "mirror: unrotated {left} | {right}, turned {turned_left} | {turned_right}; \
         centre: mirror {centre}, rough {rough_centre}"
    );
    assert!(right > 4.0 * left, "{left} {right}");
    assert!(
        turned_left > 4.0 * turned_right,
        "{turned_left} {turned_right}"
    );
    assert!(rough_centre > 5.0 * centre, "{centre} {rough_centre}");
    eprintln!("centre turned +90°: {plus_quarter}, -90°: {minus_quarter}");
    assert!(
        plus_quarter > 2.0 && minus_quarter < 0.2,
        "{plus_quarter} {minus_quarter}"
    );
}

#[test]
fn an_environment_lights_pbr_materials_only() {
    let mut renderer = common::renderer();
    let environment = renderer
        .upload_environment(&Environment::uniform(Vec3::ONE).prefilter())
        .expect("environment");
    let mesh = renderer.upload_mesh(&sphere()).expect("mesh");
    let blinn_phong = renderer
        .upload_material(&MaterialDesc::default())
        .expect("material");
    let frame = FrameDesc {
        draws: vec![Draw::new(mesh, blinn_phong)],
        environment: Some(EnvironmentLight::new(environment)),
        ..sphere_frame()
    };
    let error = renderer.render(&frame).expect_err("a Blinn-Phong frame");
    assert!(error.to_string().contains("PBR materials only"), "{error}");
    // A negative intensity, and a destroyed environment, are refused too.
    let pbr = renderer
        .upload_material(&white(0.0, 0.5))
        .expect("material");
    let mut frame = FrameDesc {
        draws: vec![Draw::new(mesh, pbr)],
        environment: Some(EnvironmentLight {
            intensity: -1.0,
            ..EnvironmentLight::new(environment)
        }),
        ..sphere_frame()
    };
    let error = renderer.render(&frame).expect_err("a negative intensity");
    assert!(error.to_string().contains("intensity"), "{error}");
    frame.environment = Some(EnvironmentLight::new(environment));
    renderer.render(&frame).expect("a PBR frame");
    renderer.destroy_environment(environment).expect("destroy");
    let error = renderer
        .render(&frame)
        .expect_err("a destroyed environment");
    assert!(error.to_string().contains("destroyed"), "{error}");
    common::finish(renderer);
}

/// Writes a Radiance file of `width`×`height` texels of `value`.
fn hdr_file(name: &str, width: u32, height: u32, value: f32) -> std::path::PathBuf {
    let dir = common::scratch_dir("environment", name);
    let path = dir.join(format!("{name}.hdr"));
    let texels = vec![relief::image::Rgb([value; 3]); (width * height) as usize];
    let file = std::fs::File::create(&path).expect("create");
    relief::image::codecs::hdr::HdrEncoder::new(file)
        .encode(&texels, width as usize, height as usize)
        .expect("encode");
    path
}

#[test]
fn bad_environments_are_refused_by_name() {
    let limits = InputLimits::default();
    let good = hdr_file("good", 64, 32, 0.5);
    let loaded = Environment::load(&good, &limits).expect("a good panorama");
    assert_eq!((loaded.width(), loaded.height()), (64, 32));
    assert!((loaded.texels()[0][0] - 0.5).abs() < 0.01);
    let refused = |path: &std::path::Path, limits: &InputLimits, needle: &str| {
        let error = Environment::load(path, limits).expect_err("refused");
        let message = error.to_string();
        assert!(message.contains(&*path.to_string_lossy()), "{message}");
        assert!(message.contains(needle), "{message}");
    };
    // Not 2:1.
    refused(&hdr_file("square", 32, 32, 0.5), &limits, "twice as wide");
    // Truncated: the header and half the texels.
    let bytes = std::fs::read(&good).expect("read");
    let truncated = good.with_file_name("truncated.hdr");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).expect("write");
    let error = Environment::load(&truncated, &limits).expect_err("truncated");
    assert!(error.to_string().contains("truncated.hdr"), "{error}");
    // Larger than the texture limit allows, refused by its header.
    let small = InputLimits {
        texture_bytes: 16 << 10,
        ..InputLimits::default()
    };
    refused(&good, &small, "over the limit");
    // Not a panorama format by name.
    let png = good.with_file_name("panorama.png");
    std::fs::write(&png, &bytes).expect("write");
    refused(&png, &limits, "not a .hdr");
    // An OpenEXR file holding a NaN. The library reads EXR with the `cli` feature (image's
    // exr); built without it, an .exr is refused by name as a format it lacks.
    let exr_path = good.with_file_name("nan.exr");
    #[cfg(feature = "cli")]
    {
        let white = relief::image::Rgb([1.0; 3]);
        let mut exr = relief::image::Rgb32FImage::from_pixel(64, 32, white);
        exr.put_pixel(7, 2, relief::image::Rgb([1.0, f32::NAN, 1.0]));
        exr.save_with_format(&exr_path, relief::image::ImageFormat::OpenExr)
            .expect("write exr");
        refused(&exr_path, &limits, "row 2, column 7");
    }
    #[cfg(not(feature = "cli"))]
    {
        std::fs::write(&exr_path, &bytes).expect("write");
        refused(&exr_path, &limits, "nan.exr");
    }
    // NaN, infinite and negative radiance, from memory.
    for bad in [f32::NAN, f32::INFINITY, -1.0] {
        let mut texels = vec![[1.0f32; 3]; 64 * 32];
        texels[3 * 64 + 5] = [1.0, bad, 1.0];
        let error = Environment::from_texels(64, 32, texels).expect_err("bad texel");
        assert!(error.to_string().contains("row 3, column 5"), "{error}");
    }
}

/// `relief render ARGS --out DIR/out.png`: it must fail with one error line holding every
/// needle, exit non-zero without a panic, and leave no output behind.
fn render_fails(dir: &std::path::Path, args: &[&str], needles: &[&str]) {
    let out = dir.join("out.png");
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_relief"))
        .arg("render")
        .args(args)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("run relief");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success(), "{args:?} succeeded: {stderr}");
    assert_ne!(
        output.status.code(),
        Some(101),
        "{args:?} panicked: {stderr}"
    );
    let errors: Vec<&str> = stderr
        .lines()
        .filter(|l| l.starts_with("relief: error"))
        .collect();
    assert_eq!(errors.len(), 1, "{args:?}: {stderr}");
    for needle in needles {
        assert!(
            errors[0].contains(needle),
            "{needle:?} not in {:?}",
            errors[0]
        );
    }
    assert!(!out.exists(), "{args:?} wrote {}", out.display());
}

#[test]
fn the_cli_refuses_bad_environments_before_any_frame() {
    let dir = common::scratch_dir("environment", "cli");
    let square = hdr_file("cli-square", 32, 32, 0.5);
    let square = square.to_str().expect("utf-8");
    render_fails(
        &dir,
        &["--shading", "pbr", "--environment", square],
        &["cli-square.hdr", "twice as wide"],
    );
    let missing = dir.join("none.hdr");
    let missing = missing.to_str().expect("utf-8");
    render_fails(
        &dir,
        &["--shading", "pbr", "--environment", missing],
        &["none.hdr"],
    );
    // The default scene shaded with Blinn-Phong has nothing for an environment to light.
    render_fails(
        &dir,
        &["--shading", "blinn-phong", "--environment", "studio"],
        &["--environment lights PBR materials"],
    );
    // A flag of the environment without one.
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_relief"))
        .args(["render", "--environment-intensity", "2", "--out"])
        .arg(dir.join("out.png"))
        .output()
        .expect("run relief");
    assert_eq!(output.status.code(), Some(2), "{output:?}");
}

#[test]
fn the_cli_caches_a_prefiltered_environment_by_content() {
    let dir = common::scratch_dir("environment", "cache");
    let cache = dir.join("cache");
    let panorama = hdr_file("cached", 64, 32, 0.7);
    let render = |name: &str, extra: &[&str]| {
        let out = dir.join(name);
        let output = std::process::Command::new(env!("CARGO_BIN_EXE_relief"))
            .args([
                "render",
                "--shading",
                "pbr",
                "--size",
                "64x64",
                "--environment",
            ])
            .arg(&panorama)
            .args(extra)
            .arg("--out")
            .arg(&out)
            .output()
            .expect("run relief");
        assert!(
            output.status.success(),
            "{}",
            String::from_utf8_lossy(&output.stderr)
        );
        std::fs::read(out).expect("frame")
    };
    let cache_arg = cache.to_str().expect("utf-8");
    let fresh = render("fresh.png", &["--pipeline-cache", cache_arg]);
    let files: Vec<_> = std::fs::read_dir(cache.join("environments"))
        .expect("the cache's environments")
        .filter_map(Result::ok)
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");
    let cached = render("cached.png", &["--pipeline-cache", cache_arg]);
    let uncached = render("uncached.png", &["--no-pipeline-cache"]);
    assert_eq!(fresh, cached, "the cached environment draws another frame");
    assert_eq!(
        fresh, uncached,
        "the uncached environment draws another frame"
    );
    // A damaged cache file is made anew.
    std::fs::write(files[0].path(), b"relief-env1\nshort").expect("damage");
    assert_eq!(
        fresh,
        render("remade.png", &["--pipeline-cache", cache_arg])
    );
    assert!(std::fs::metadata(files[0].path()).expect("remade").len() > 1 << 20);
}

#[test]
fn the_environment_behind_the_model_looks_the_right_way() {
    // Bright above the horizon, dark below, and a bright stripe down the column that looks
    // along -Z (u = 1/4), where the front view looks: the frame's top half is bright, its
    // bottom dark, its centre column brighter than its sides.
    let (width, height) = (64u32, 32u32);
    let mut texels = Vec::with_capacity((width * height) as usize);
    for row in 0..height {
        for column in 0..width {
            let sky = if row < height / 2 { 1.0 } else { 0.1 };
            let stripe = if column == width / 4 || column + 1 == width / 4 {
                2.0
            } else {
                0.0
            };
            texels.push([sky + stripe, sky, sky]);
        }
    }
    let panorama = Environment::from_texels(width, height, texels).expect("panorama");
    let mut renderer = common::renderer();
    let environment = renderer
        .upload_environment(&panorama.prefilter())
        .expect("environment");
    let frame = FrameDesc {
        environment: Some(EnvironmentLight {
            background: true,
            ..EnvironmentLight::new(environment)
        }),
        ..sphere_frame()
    };
    let pending = renderer.submit_linear(&frame).expect("submit");
    let image = renderer.wait_linear(pending).expect("frame");
    common::finish(renderer);
    let at = |x: u32, y: u32| image.get_pixel(x, y).0;
    eprintln!(
        "top {:?}, bottom {:?}, centre {:?}",
        at(5, 5),
        at(5, 42),
        at(24, 8)
    );
    assert!((at(5, 5)[1] - 1.0).abs() < 0.05, "{:?}", at(5, 5));
    assert!((at(5, 42)[1] - 0.1).abs() < 0.05, "{:?}", at(5, 42));
    assert!(
        at(24, 8)[0] > at(5, 8)[0] + 0.5,
        "{:?} {:?}",
        at(24, 8),
        at(5, 8)
    );
}

#[test]
fn a_renderer_holds_at_most_sixteen_environments() {
    let mut renderer = common::renderer();
    let prefiltered = Environment::uniform(Vec3::ONE).prefilter();
    let handles: Vec<_> = (0..16)
        .map(|_| {
            renderer
                .upload_environment(&prefiltered)
                .expect("environment")
        })
        .collect();
    let error = renderer
        .upload_environment(&prefiltered)
        .expect_err("a seventeenth");
    assert!(
        error.to_string().contains("at most 16 environments"),
        "{error}"
    );
    // Freeing one makes room again.
    renderer.destroy_environment(handles[3]).expect("destroy");
    renderer
        .upload_environment(&prefiltered)
        .expect("room again");
    common::finish(renderer);
}

#[test]
fn lights_shade_the_same_in_a_frame_turned_into_the_environments_axes() {
    // A frame lit by an environment is shaded in the environment's axes: with the
    // environment at intensity 0 and turned, a spot and a directional light must light the
    // spheres as they do in a frame with no environment and no ambient light.
    let mut renderer = common::renderer();
    let environment = renderer
        .upload_environment(&Environment::studio().prefilter())
        .expect("environment");
    let mesh = renderer.upload_mesh(&sphere()).expect("mesh");
    let material = renderer
        .upload_material(&white(0.3, 0.4))
        .expect("material");
    let mut frame = FrameDesc {
        draws: vec![Draw::new(mesh, material)],
        ..sphere_frame()
    };
    frame.lights = vec![
        relief::Light::directional(Vec3::new(0.4, 0.5, 0.8), Vec3::new(1.0, 0.9, 0.8)),
        relief::Light {
            kind: relief::LightKind::Spot {
                position: Vec3::new(-1.5, 1.0, 2.0),
                direction: Vec3::new(0.6, -0.4, -0.8),
                range: f32::INFINITY,
                inner_cone: 0.2,
                outer_cone: 0.5,
            },
            intensity: 8.0,
            ..relief::Light::directional(Vec3::Z, Vec3::ONE)
        },
    ];
    let plain = renderer.render(&frame).expect("no environment");
    frame.environment = Some(EnvironmentLight {
        intensity: 0.0,
        rotation: 0.65,
        ..EnvironmentLight::new(environment)
    });
    let turned = renderer.render(&frame).expect("turned");
    common::finish(renderer);
    let worst = plain
        .pixels()
        .zip(turned.pixels())
        .flat_map(|(a, b)| (0..3).map(move |c| a[c].abs_diff(b[c])))
        .max()
        .unwrap_or(0);
    assert!(worst <= 1, "the turned frame differs by {worst}");
    assert!(
        plain.pixels().any(|p| p[0] > 100),
        "the lights light the sphere"
    );
}
