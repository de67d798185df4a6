//! Writes an outdoor panorama as a Radiance `.hdr`: a sky brighter towards the zenith, a
//! darker ground, and a sun 0.53° across at 30° elevation of radiance 20,000 (about
//! 100,000 lux on the ground, as a clear noon), which is what makes a prefilter's fireflies.
//! The environment figures of docs/speed.md are measured on it at 1k and 4k.
//!
//! `cargo run --release --example make_environment WIDTH OUT.hdr`

use relief::glam::Vec3;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let (Some(width), Some(out)) = (args.get(1), args.get(2)) else {
        anyhow::bail!("usage: make_environment WIDTH OUT.hdr");
    };
    let width: u32 = width.parse()?;
    anyhow::ensure!(
        width >= 8 && width.is_multiple_of(2),
        "WIDTH must be even and at least 8"
    );
    let height = width / 2;
    let sun = Vec3::new(0.6, 0.5, 0.62).normalize();
    let sun_radius = (0.53f32 / 2.0).to_radians();
    let mut texels = Vec::with_capacity((width * height) as usize);
    for row in 0..height {
        for column in 0..width {
            let phi = ((column as f32 + 0.5) / width as f32 - 0.5) * std::f32::consts::TAU;
            let theta = (row as f32 + 0.5) / height as f32 * std::f32::consts::PI;
            let d = Vec3::new(
                theta.sin() * phi.cos(),
                theta.cos(),
                theta.sin() * phi.sin(),
            );
            let mut c = if d.y >= 0.0 {
                Vec3::new(0.35, 0.55, 1.0).lerp(Vec3::new(0.9, 0.95, 1.0), 1.0 - d.y) * 1.5
            } else {
                Vec3::new(0.25, 0.22, 0.18)
            };
            if d.dot(sun).clamp(-1.0, 1.0).acos() < sun_radius {
                c = Vec3::splat(20_000.0);
            }
            texels.push(image::Rgb(c.to_array()));
        }
    }
    let file = std::io::BufWriter::new(std::fs::File::create(out)?);
    image::codecs::hdr::HdrEncoder::new(file).encode(&texels, width as usize, height as usize)?;
    println!("wrote {out} ({width}x{height})");
    Ok(())
}
