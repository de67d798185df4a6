//! The environment prefiltered on the GPU (`Renderer::prefilter_environment`) against the
//! CPU's prefilter (`Environment::prefilter`): the same sums, so the same cube to float
//! rounding, on panoramas that stress it (a sun a thousand times its sky, a stripe one texel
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
        assert_eq!(
            gpu.irradiance, cpu.irradiance,
            "{name}: the irradiance is the CPU's"
        );
        let (difference, at) = largest_difference(&gpu, &cpu);
        let mean = mean_difference(&gpu, &cpu);
        println!("{name}: mean relative difference {mean:e}; outside the CPU's neighbourhood by {difference:e} at worst ({at})");
        // Measured (lavapipe, SwiftShader): outside by 1.9e-3 at worst, a mean of 4e-6 to
        // 7e-5. The mutants that were tried fail (docs/khronos.md, "GPU prefilter").
        assert!(difference < 5e-3, "{name}: {difference} at {at}");
        assert!(mean < 2e-4, "{name}: mean relative difference {mean}");
        // The GPU's cube draws as the CPU's does.
        renderer
            .upload_environment(&gpu)
            .expect("the GPU's cube uploads");
    }
    common::finish(renderer);
}
