//! The environment prefiltered on the GPU (`Renderer::prefilter_environment`) against the
//! CPU's prefilter (`Environment::prefilter`): the same sums, so the same cube and
//! irradiance to float rounding, on panoramas that stress it (a sun a thousand times its sky, a stripe one texel
//! wide, the built-in studio, a panorama narrower than the cube).

mod common;

use relief::{glam::Vec3, Environment, PrefilteredEnvironment};

/// A dim sky, a ground, a sun of 2000 at 30° elevation and a one-texel red stripe.
fn sun_panorama(width: u32, height: u32) -> Environment {
    let sun = Vec3::new(0.6, 0.5, 0.62).normalize();
    let mut texels = Vec::with_capacity((width * height) as usize);
    for row in 0..height {
        for column in 0..width {
            let u = (column as f32 + 0.5) / width as f32;
            let v = (row as f32 + 0.5) / height as f32;
            let (phi, theta) = ((u - 0.5) * std::f32::consts::TAU, v * std::f32::consts::PI);
            let d = Vec3::new(
                theta.sin() * phi.cos(),
                theta.cos(),
                theta.sin() * phi.sin(),
            );
            let mut c = if d.y > 0.0 {
                [0.3, 0.5, 0.9]
            } else {
                [0.2, 0.15, 0.1]
            };
            if d.dot(sun) > 0.9995 {
                c = [2000.0, 1900.0, 1700.0];
            }
            if column == width / 3 {
                c[0] += 8.0;
            }
            texels.push(c);
        }
    }
    Environment::from_texels(width, height, texels).expect("panorama")
}

/// How far a GPU texel channel lies outside the range the CPU's cube spans over the texel's
/// 3×3 neighbourhood on its face, relative to that range's top (at least 1e-3 of radiance),
/// at worst; with where. Next to a sun two thousand times its sky a direction off by the
/// last bits of atan2 and acos (which Vulkan lets be approximate) moves a texel by a share
/// of the sun, not of itself: the neighbourhood is the CTS's allowance for such a shift,
/// and a texel of the wrong roughness or direction still lies outside it.
fn largest_difference(gpu: &PrefilteredEnvironment, cpu: &PrefilteredEnvironment) -> (f32, String) {
    let mut worst = (0.0f32, String::new());
    for (level, (g, c)) in gpu.specular.iter().zip(&cpu.specular).enumerate() {
        assert_eq!(g.len(), c.len(), "level {level}'s size");
        let size = (relief::scene::SPECULAR_FACE_SIZE >> level) as i64;
        let at =
            |face: i64, row: i64, column: i64| (face * size * size + row * size + column) as usize;
        for face in 0..6 {
            for row in 0..size {
                for column in 0..size {
                    let i = at(face, row, column);
                    for channel in 0..3 {
                        let (mut low, mut high) = (f32::INFINITY, 1e-3f32);
                        for r in (row - 1).max(0)..=(row + 1).min(size - 1) {
                            for k in (column - 1).max(0)..=(column + 1).min(size - 1) {
                                let v = c[at(face, r, k)][channel];
                                low = low.min(v);
                                high = high.max(v);
                            }
                        }
                        let v = g[i][channel];
                        let d = (v - high).max(low - v).max(0.0) / high;
                        if d > worst.0 || !v.is_finite() {
                            worst = (d, format!("level {level} face {face} row {row} column {column}: gpu {:?}, cpu {:?}", g[i], c[i]));
                        }
                    }
                }
            }
        }
    }
    worst
}

/// The mean of |gpu − cpu| / max(cpu, 1e-3) over every texel channel.
fn mean_difference(gpu: &PrefilteredEnvironment, cpu: &PrefilteredEnvironment) -> f64 {
    let (mut sum, mut count) = (0.0f64, 0usize);
    for (g, c) in gpu.specular.iter().zip(&cpu.specular) {
        for (a, b) in g.iter().zip(c) {
            for channel in 0..3 {
                sum += f64::from((a[channel] - b[channel]).abs() / b[channel].abs().max(1e-3));
                count += 1;
            }
        }
    }
    sum / count as f64
}

/// The largest difference of the irradiance at 26 normals (the cube's faces, edges and
/// corners), relative to the CPU's there.
fn irradiance_difference(gpu: &PrefilteredEnvironment, cpu: &PrefilteredEnvironment) -> f32 {
    let mut worst = 0.0f32;
    for x in -1..=1 {
        for y in -1..=1 {
            for z in -1..=1 {
                if (x, y, z) == (0, 0, 0) {
                    continue;
                }
                let n = Vec3::new(x as f32, y as f32, z as f32).normalize();
                let (g, c) = (gpu.irradiance_at(n), cpu.irradiance_at(n));
                let d = (g - c).abs().max_element() / c.abs().max_element().max(1e-3);
                worst = worst.max(if d.is_nan() { f32::INFINITY } else { d });
            }
        }
    }
    worst
}

#[test]
fn the_gpu_prefilter_makes_the_cpus_cube() {
    let mut renderer = common::renderer();
    for (name, panorama) in [
        ("sun 512x256", sun_panorama(512, 256)),
        ("sun 64x32", sun_panorama(64, 32)),
        ("studio", Environment::studio()),
    ] {
        let gpu = renderer
            .prefilter_environment(&panorama)
            .expect("gpu prefilter");
        let cpu = panorama.prefilter();
        let irradiance = irradiance_difference(&gpu, &cpu);
        println!("{name}: irradiance differs by {irradiance:e} at most");
        // Measured 1e-6 to 2.3e-5 on lavapipe, 3.6e-4 on SwiftShader (its sin and cos,
        // weighted by the sun): f32 sums along a row, where the CPU's are f64 throughout.
        assert!(
            irradiance < 1e-3,
            "{name}: irradiance differs by {irradiance}"
        );
        let (difference, at) = largest_difference(&gpu, &cpu);
        let mean = mean_difference(&gpu, &cpu);
        println!("{name}: mean relative difference {mean:e}; outside the CPU's neighbourhood by {difference:e} at worst ({at})");
        // Measured (lavapipe, SwiftShader): outside by 1.9e-3 at worst, a mean of 4e-6 to
        // 7e-5. The four mutants tried fail (docs/testing.md).
        assert!(difference < 5e-3, "{name}: {difference} at {at}");
        assert!(mean < 2e-4, "{name}: mean relative difference {mean}");
        // The GPU's cube draws as the CPU's does.
        renderer
            .upload_environment(&gpu)
            .expect("the GPU's cube uploads");
    }
    common::finish(renderer);
}

/// A UV sphere of a metal of roughness 0.35 (the MTL's PBR extension): it mirrors the
/// environment through levels 1 and 2 of the cube.
fn metal_sphere_obj(dir: &std::path::Path) -> std::path::PathBuf {
    let (rings, segments) = (24, 48);
    let mut obj = String::from("mtllib metal.mtl\nusemtl metal\n");
    for r in 0..=rings {
        let theta = std::f32::consts::PI * r as f32 / rings as f32;
        for s in 0..=segments {
            let phi = std::f32::consts::TAU * s as f32 / segments as f32;
            let (x, y, z) = (
                theta.sin() * phi.cos(),
                theta.cos(),
                theta.sin() * phi.sin(),
            );
            obj += &format!("v {x} {y} {z}\nvn {x} {y} {z}\n");
        }
    }
    let row = segments + 1;
    for r in 0..rings {
        for s in 0..segments {
            let (a, b) = (r * row + s + 1, (r + 1) * row + s + 1);
            obj += &format!("f {a}//{a} {b}//{b} {c}//{c}\n", c = b + 1);
            obj += &format!("f {a}//{a} {c}//{c} {d}//{d}\n", c = b + 1, d = a + 1);
        }
    }
    std::fs::write(
        dir.join("metal.mtl"),
        "newmtl metal\nKd 0.9 0.8 0.6\nPr 0.35\nPm 1\n",
    )
    .expect("mtl");
    let path = dir.join("sphere.obj");
    std::fs::write(&path, obj).expect("obj");
    path
}

#[test]
fn the_cli_draws_the_same_frame_from_either_prefilter() {
    let dir = common::scratch_dir("prefilter", "cli");
    let sphere = metal_sphere_obj(&dir);
    let render = |on: &str| {
        let out = dir.join(format!("{on}.png"));
        let output = std::process::Command::new(env!("CARGO_BIN_EXE_relief"))
            .arg("render")
            .arg(&sphere)
            .args(["--size", "96x96", "--no-pipeline-cache"])
            .args(["--environment", "studio", "--prefilter", on, "--out"])
            .arg(&out)
            .output()
            .expect("run relief");
        assert!(
            output.status.success(),
            "{}",
            String::from_utf8_lossy(&output.stderr)
        );
        relief::image::open(&out).expect("frame").to_rgba8()
    };
    let (gpu, cpu) = (render("gpu"), render("cpu"));
    let mut differing = 0;
    for (a, b) in gpu.pixels().zip(cpu.pixels()) {
        let step =
            a.0.iter()
                .zip(b.0)
                .map(|(x, y)| x.abs_diff(y))
                .max()
                .unwrap_or(0);
        assert!(step <= 1, "a pixel differs by {step} steps: {a:?} {b:?}");
        differing += usize::from(step > 0);
    }
    // Measured: 31 of 262144 pixels at 512², by one step.
    assert!(
        differing * 100 <= gpu.pixels().len(),
        "{differing} pixels differ"
    );
}
