//! relief against the Khronos glTF Sample Renderer, scene by scene (`scripts/compare-khronos`).
//!
//! - `compare_khronos prepare DIR [SIZE]` writes the scenes' `.glb` files, the studio and a
//!   grey panorama as Radiance files, and `viewer-job.json`, what `scripts/khronos-viewer/
//!   render.mjs` renders into `DIR/<scene>-khronos.png`.
//! - `compare_khronos compare DIR RELIEF [SIZE]` renders each scene with the relief binary
//!   RELIEF into `DIR/<scene>-relief.png` with the same environment, camera, tone curve and
//!   size, and prints the RMS difference and the FLIP mean over the model's pixels.
//!
//! `RELIEF_ARGS` adds flags to every relief render (to see what a flag moves, or to check
//! that the table moves: `RELIEF_ARGS="--environment-rotation 90"`).
//!
//! The viewer ends with a plain 1/2.2 power where relief encodes with the sRGB curve: its
//! bytes are decoded with the power and both are compared in the sRGB encoding, [0, 1].

mod scenes;

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{bail, Context};
use serde_json::json;

const FOV_DEGREES: f32 = 45.0;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let size = |i: usize| -> anyhow::Result<u32> {
        args.get(i).map_or(Ok(512), |s| {
            s.parse().context("SIZE: a whole number of pixels")
        })
    };
    match args.first().map(String::as_str) {
        Some("prepare") if args.len() >= 2 => prepare(Path::new(&args[1]), size(2)?),
        Some("compare") if args.len() >= 3 => {
            compare(Path::new(&args[1]), Path::new(&args[2]), size(3)?)
        }
        _ => bail!("usage: compare_khronos prepare DIR [SIZE] | compare DIR RELIEF [SIZE]"),
    }
}

/// `SAMPLES`: 1 (the default: neither side antialiases, so shading is compared, not edge
/// filters) or 4 (the viewer's WebGL context antialiased, as glTF's Render Fidelity runs it,
/// and relief's `--samples 4`).
fn samples() -> anyhow::Result<u32> {
    match std::env::var("SAMPLES").as_deref() {
        Err(_) | Ok("1") => Ok(1),
        Ok("4") => Ok(4),
        Ok(other) => bail!("SAMPLES={other}: 1 or 4"),
    }
}

fn prepare(dir: &Path, size: u32) -> anyhow::Result<()> {
    let antialias = samples()? > 1;
    scenes::write_all(dir)?;
    let jobs: Vec<_> = scenes::scenes()
        .iter()
        .map(|scene| {
            json!({
                "model": scene.model(),
                "environment": scene.environment,
                "out": format!("{}-khronos.png", scene.name),
                "width": size, "height": size,
                "yfov": FOV_DEGREES.to_radians(),
                "yaw": scene.yaw_degrees.to_radians(),
                "pitch": scene.pitch_degrees.to_radians(),
                "radius": scene.radius,
                "target": scene.target,
                "tonemap": scene.tonemap,
                "exposure": 1.0,
                "environmentRotation": 0.0,
                "environmentIntensity": scene.environment_intensity,
                "background": if scene.background == "environment" { "environment" } else { "none" },
                "antialias": antialias,
            })
        })
        .collect();
    let job = json!({ "root": dir.canonicalize()?, "scenes": jobs });
    std::fs::write(
        dir.join("viewer-job.json"),
        serde_json::to_string_pretty(&job)?,
    )?;
    println!(
        "wrote {} scenes and viewer-job.json into {}",
        jobs.len(),
        dir.display()
    );
    Ok(())
}

fn vector(v: impl Into<[f32; 3]>) -> String {
    let [x, y, z] = v.into();
    format!("{x},{y},{z}")
}

/// Renders one scene with relief as the viewer was asked to: the same camera (relief's
/// vertical field of view, +Y up), environment, tone curve, background and size.
fn render(relief: &Path, dir: &Path, scene: &scenes::Scene, size: u32) -> anyhow::Result<PathBuf> {
    let out = dir.join(format!("{}-relief.png", scene.name));
    let output = Command::new(relief)
        .arg("render")
        .arg(dir.join(scene.model()))
        .args(["--size", &format!("{size}x{size}")])
        .args([
            "--eye",
            &vector(scene.eye()),
            "--target",
            &vector(scene.target),
            "--up",
            "0,1,0",
        ])
        .args(["--fov", &FOV_DEGREES.to_string()])
        .arg("--environment")
        .arg(dir.join(scene.environment))
        .args([
            "--environment-intensity",
            &scene.environment_intensity.to_string(),
        ])
        .args(["--tonemap", scene.tonemap, "--background", scene.background])
        .args(["--samples", &samples()?.to_string()])
        .arg("--out")
        .arg(&out)
        .args(
            std::env::var("RELIEF_ARGS")
                .unwrap_or_default()
                .split_whitespace(),
        )
        .output()
        .with_context(|| format!("running {}", relief.display()))?;
    if !output.status.success() {
        bail!(
            "relief failed on {}: {}",
            scene.name,
            String::from_utf8_lossy(&output.stderr).trim()
        );
    }
    Ok(out)
}

/// The sRGB encoding of the viewer's byte, which encodes linear x as x^(1/2.2).
fn viewer_to_srgb(byte: u8) -> f32 {
    let linear = (f32::from(byte) / 255.0).powf(2.2);
    if linear <= 0.003_130_8 {
        linear * 12.92
    } else {
        1.055 * linear.powf(1.0 / 2.4) - 0.055
    }
}

struct Row {
    rms: f64,
    flip: f64,
    pixels: usize,
}

/// RMS over the model's pixels (the viewer's alpha above 0, or relief's colour off the black
/// background) and three channels, and the FLIP mean over the same pixels.
fn measure(relief_png: &Path, khronos_png: &Path) -> anyhow::Result<Row> {
    let open = |p: &Path| -> anyhow::Result<image::RgbaImage> {
        Ok(image::open(p)
            .with_context(|| format!("reading {}", p.display()))?
            .to_rgba8())
    };
    let (ours, theirs) = (open(relief_png)?, open(khronos_png)?);
    if ours.dimensions() != theirs.dimensions() {
        bail!(
            "{} and {} differ in size",
            relief_png.display(),
            khronos_png.display()
        );
    }
    let to_f32 = |image: &image::RgbaImage, f: &dyn Fn(u8) -> f32| -> Vec<f32> {
        image
            .pixels()
            .flat_map(|p| [f(p[0]), f(p[1]), f(p[2])])
            .collect()
    };
    let ours_f = to_f32(&ours, &|b| f32::from(b) / 255.0);
    let theirs_f = to_f32(&theirs, &viewer_to_srgb);
    let mask: Vec<bool> = ours
        .pixels()
        .zip(theirs.pixels())
        .map(|(a, b)| b[3] > 0 || a[0] > 0 || a[1] > 0 || a[2] > 0)
        .collect();
    let (w, h) = (ours.width() as usize, ours.height() as usize);
    let flip_image =
        |v: Vec<f32>| flip_rs::RgbImage::new(w, h, v).map_err(|e| anyhow::anyhow!("FLIP: {e}"));
    let map = flip_rs::ldr_flip(
        &flip_image(theirs_f.clone())?,
        &flip_image(ours_f.clone())?,
        flip_rs::DEFAULT_PPD,
    )
    .map_err(|e| anyhow::anyhow!("FLIP: {e}"))?;
    let (mut squares, mut flip, mut pixels) = (0.0f64, 0.0f64, 0usize);
    for (i, &inside) in mask.iter().enumerate() {
        if !inside {
            continue;
        }
        pixels += 1;
        flip += f64::from(map.pixels()[i]);
        for c in 0..3 {
            let d = f64::from(ours_f[3 * i + c] - theirs_f[3 * i + c]);
            squares += d * d;
        }
    }
    if pixels == 0 {
        bail!("{}: no model pixels in either image", relief_png.display());
    }
    side_by_side(&ours_f, &theirs_f, w, h).save(relief_png.with_extension("pair.png"))?;
    Ok(Row {
        rms: (squares / (3 * pixels) as f64).sqrt(),
        flip: flip / pixels as f64,
        pixels,
    })
}

/// relief, the viewer (in the sRGB encoding), and their difference four times over, side by
/// side: what a reader looks at when a row is off.
fn side_by_side(ours: &[f32], theirs: &[f32], w: usize, h: usize) -> image::RgbImage {
    image::RgbImage::from_fn(3 * w as u32, h as u32, |x, y| {
        let (panel, x) = (x as usize / w, x as usize % w);
        let i = 3 * (y as usize * w + x);
        let value = |c: usize| match panel {
            0 => ours[i + c],
            1 => theirs[i + c],
            _ => (4.0 * (ours[i + c] - theirs[i + c]).abs()).min(1.0),
        };
        image::Rgb([0, 1, 2].map(|c| (value(c) * 255.0).round() as u8))
    })
}

fn compare(dir: &Path, relief: &Path, size: u32) -> anyhow::Result<()> {
    println!("| scene | what it shows | model pixels | RMS | FLIP mean |");
    println!("| --- | --- | --- | --- | --- |");
    let mut worst = 0.0f64;
    for scene in scenes::scenes() {
        let khronos = dir.join(format!("{}-khronos.png", scene.name));
        let ours = render(relief, dir, &scene, size)?;
        let row = measure(&ours, &khronos)?;
        worst = worst.max(row.rms);
        println!(
            "| {} | {} | {} | {:.4} | {:.4} |",
            scene.name, scene.about, row.pixels, row.rms, row.flip
        );
    }
    println!(
        "\nRMS and FLIP over the model's pixels at {size}², {} sample(s), in the sRGB encoding; worst RMS {worst:.4}.",
        samples()?
    );
    Ok(())
}
