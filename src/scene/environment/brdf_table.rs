//! The split-sum BRDF table (Karis 2013), as the Khronos sample viewer makes its LUT: for
//! n·v and perceptual roughness, the scale A and bias B of f0 that integrate glTF's
//! specular BRDF (GGX, height-correlated Smith) over a uniform environment. A + B is the
//! lobe's directional albedo at f0 = 1, which the shader's energy compensation divides by.

use glam::Vec3;

use super::prefilter::{ggx_half_vector, hammersley};

/// Texels on a side: x is n·v, y the perceptual roughness, both at texel centres.
pub const BRDF_TABLE_SIZE: u32 = 64;
/// Importance samples per texel.
const SAMPLES: u32 = 512;

/// glTF Appendix B's height-correlated Smith visibility, G / (4 |n·l| |n·v|).
pub(crate) fn visibility_smith(n_dot_l: f32, n_dot_v: f32, alpha2: f32) -> f32 {
    let v = n_dot_l * (n_dot_v * n_dot_v * (1.0 - alpha2) + alpha2).sqrt();
    let l = n_dot_v * (n_dot_l * n_dot_l * (1.0 - alpha2) + alpha2).sqrt();
    let sum = v + l;
    if sum > 0.0 {
        0.5 / sum
    } else {
        0.0
    }
}

/// (A, B) for every texel, rows by roughness (row 0 the smoothest), each row by n·v. Made
/// once per process (it depends on nothing): the renderer uploads it, the reference reads it.
pub fn brdf_table() -> &'static [[f32; 2]] {
    static TABLE: std::sync::OnceLock<Vec<[f32; 2]>> = std::sync::OnceLock::new();
    TABLE.get_or_init(integrate_table)
}

fn integrate_table() -> Vec<[f32; 2]> {
    let size = BRDF_TABLE_SIZE;
    let mut table = Vec::with_capacity((size * size) as usize);
    for row in 0..size {
        let roughness = (row as f32 + 0.5) / size as f32;
        let alpha = roughness * roughness;
        for column in 0..size {
            let n_dot_v = (column as f32 + 0.5) / size as f32;
            table.push(integrate(n_dot_v, alpha));
        }
    }
    table
}

fn integrate(n_dot_v: f32, alpha: f32) -> [f32; 2] {
    let v = Vec3::new((1.0 - n_dot_v * n_dot_v).sqrt(), 0.0, n_dot_v);
    let alpha2 = alpha * alpha;
    let (mut a, mut b) = (0.0f64, 0.0f64);
    for i in 0..SAMPLES {
        let h = ggx_half_vector(hammersley(i, SAMPLES), alpha);
        let l = 2.0 * v.dot(h) * h - v;
        let (n_dot_l, n_dot_h, v_dot_h) = (l.z, h.z, v.dot(h));
        if n_dot_l <= 0.0 || n_dot_h <= 0.0 || v_dot_h <= 0.0 {
            continue;
        }
        // f·(n·l)/pdf with pdf = D (n·h) / (4 v·h): D cancels.
        let weight = 4.0 * visibility_smith(n_dot_l, n_dot_v, alpha2) * n_dot_l * v_dot_h / n_dot_h;
        let fresnel = (1.0 - v_dot_h).powi(5);
        a += f64::from((1.0 - fresnel) * weight);
        b += f64::from(fresnel * weight);
    }
    let n = f64::from(SAMPLES);
    [(a / n) as f32, (b / n) as f32]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_holds_the_lobes_known_albedo() {
        let table = brdf_table();
        let at = |n_dot_v: f32, roughness: f32| {
            let size = BRDF_TABLE_SIZE as f32;
            let column = ((n_dot_v * size - 0.5).round() as usize).min(63);
            let row = ((roughness * size - 0.5).round() as usize).min(63);
            table[row * BRDF_TABLE_SIZE as usize + column]
        };
        // A smooth lobe head on keeps all of f0 = 1: A + B = 1.
        let [a, b] = at(1.0, 0.0);
        assert!((a + b - 1.0).abs() < 0.02, "{a} {b}");
        // docs/pbr.md's quadrature: E(μ = 1, r = 1) = 1 − ln 2 = 0.307; E(0.5, 1) = 0.451.
        let [a, b] = at(1.0, 1.0);
        assert!((a + b - 0.307).abs() < 0.02, "{}", a + b);
        let [a, b] = at(0.5, 1.0);
        assert!((a + b - 0.451).abs() < 0.02, "{}", a + b);
    }
}
