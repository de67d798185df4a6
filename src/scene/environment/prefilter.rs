//! The environment as the shader samples it, made once on the CPU as textures' mip chains
//! are (the same bytes on every driver, and the same data the CPU reference reads):
//! - a specular cube of `SPECULAR_LEVELS` mips, level k GGX-prefiltered at perceptual
//!   roughness k / (levels − 1) with n = v = r (the split sum), by importance sampling with
//!   filtered importance sampling (each sample reads the panorama's mip whose texels cover
//!   the sample's solid angle), so a bright sun gives no fireflies;
//! - the diffuse irradiance as nine spherical-harmonic coefficients (Ramamoorthi and
//!   Hanrahan 2001), scaled so that their sum at n is the Lambertian radiance of a white
//!   surface (E / π).

use glam::{Vec2, Vec3};

use super::{panorama_direction, Environment};

/// The specular cube's level 0 side (the sample viewer's 256).
pub const SPECULAR_FACE_SIZE: u32 = 256;
/// Mip levels filtered, 256² to 16² (the sample viewer's five): roughness 0, ¼, ½, ¾, 1.
pub const SPECULAR_LEVELS: u32 = 5;
/// Bumped whenever the prefilter's output changes, so that caches of it (the CLI's, keyed by
/// the panorama's content) are made anew.
pub const PREFILTER_REVISION: u32 = 1;
/// GGX samples per texel of levels 1 and up (level 0 is a mirror: one filtered read).
pub(crate) const SAMPLES: u32 = 128;

/// What the renderer uploads for an environment.
#[derive(Clone, Debug)]
pub struct PrefilteredEnvironment {
    /// Level k's faces are `SPECULAR_FACE_SIZE >> k` square; each level holds the six
    /// faces in Vulkan's layer order (+X, −X, +Y, −Y, +Z, −Z), rows top to bottom, as RGBA
    /// (A = 1).
    pub specular: Vec<Vec<[f32; 4]>>,
    /// c0 + c1·y + c2·z + c3·x + c4·xy + c5·yz + c6·(3z² − 1) + c7·xz + c8·(x² − y²) at
    /// the unit normal (x, y, z), in the panorama's axes: the Lambertian radiance of a white
    /// surface.
    pub irradiance: [[f32; 3]; 9],
}

impl Environment {
    /// Prefilters the panorama for the shader (about 17 M samples).
    pub fn prefilter(&self) -> PrefilteredEnvironment {
        let chain = Panorama::chain(self);
        let specular = (0..SPECULAR_LEVELS)
            .map(|level| specular_level(&chain, level))
            .collect();
        PrefilteredEnvironment {
            specular,
            irradiance: irradiance_sh(self),
        }
    }
}

/// One level of the panorama's mip chain.
struct Panorama {
    width: u32,
    height: u32,
    texels: Vec<Vec3>,
}

impl Panorama {
    /// The panorama and its box-filtered halves down to 8×4.
    fn chain(environment: &Environment) -> Vec<Panorama> {
        let mut chain = vec![Panorama {
            width: environment.width,
            height: environment.height,
            texels: environment.texels.iter().map(|&t| Vec3::from(t)).collect(),
        }];
        while let Some(last) = chain.last().filter(|p| p.width >= 16) {
            chain.push(last.half());
        }
        chain
    }

    fn half(&self) -> Panorama {
        let (width, height) = (self.width / 2, self.height / 2);
        let mut texels = Vec::with_capacity((width * height) as usize);
        for row in 0..height {
            for column in 0..width {
                let at = |c: u32, r: u32| self.texels[(r * self.width + c) as usize];
                let (c, r) = (2 * column, 2 * row);
                texels.push(0.25 * (at(c, r) + at(c + 1, r) + at(c, r + 1) + at(c + 1, r + 1)));
            }
        }
        Panorama {
            width,
            height,
            texels,
        }
    }

    /// Bilinear, wrapping around in longitude and clamped at the poles.
    fn bilinear(&self, d: Vec3) -> Vec3 {
        let u = 0.5 + d.z.atan2(d.x) / std::f32::consts::TAU;
        let v = d.y.clamp(-1.0, 1.0).acos() / std::f32::consts::PI;
        let x = u * self.width as f32 - 0.5;
        let y = (v * self.height as f32 - 0.5).clamp(0.0, self.height as f32 - 1.0);
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let w = self.width as i64;
        let column = |c: f32| (c as i64).rem_euclid(w) as u32;
        let row = |r: f32| (r as u32).min(self.height - 1);
        let at = |c: f32, r: f32| self.texels[(row(r) * self.width + column(c)) as usize];
        let top = at(x0, y0).lerp(at(x0 + 1.0, y0), fx);
        let bottom = at(x0, y0 + 1.0).lerp(at(x0 + 1.0, y0 + 1.0), fx);
        top.lerp(bottom, fy)
    }
}

/// Trilinear: the chain's levels `lod` falls between (level 0 is the file's).
fn sample(chain: &[Panorama], d: Vec3, lod: f32) -> Vec3 {
    let top = (chain.len() - 1) as f32;
    let lod = lod.clamp(0.0, top);
    let low = lod.floor() as usize;
    let high = (low + 1).min(chain.len() - 1);
    let t = lod - low as f32;
    let a = chain[low].bilinear(d);
    if t == 0.0 || high == low {
        return a;
    }
    a.lerp(chain[high].bilinear(d), t)
}

/// The point (s_c, t_c) of cube face `face`'s plane, |major axis| = 1 (Vulkan's face table:
/// +X (−z, −y), −X (+z, −y), +Y (+x, +z), −Y (+x, −z), +Z (+x, −y), −Z (−x, −y)).
pub(crate) fn face_point(face: u32, sc: f32, tc: f32) -> Vec3 {
    match face {
        0 => Vec3::new(1.0, -tc, -sc),
        1 => Vec3::new(-1.0, -tc, sc),
        2 => Vec3::new(sc, 1.0, tc),
        3 => Vec3::new(sc, -1.0, -tc),
        4 => Vec3::new(sc, -tc, 1.0),
        _ => Vec3::new(-sc, -tc, -1.0),
    }
}

/// The direction through the centre of texel (column, row) of cube face `face` (t = 0 at
/// row 0).
pub(crate) fn cube_direction(face: u32, size: u32, column: u32, row: u32) -> Vec3 {
    let sc = 2.0 * (column as f32 + 0.5) / size as f32 - 1.0;
    let tc = 2.0 * (row as f32 + 0.5) / size as f32 - 1.0;
    face_point(face, sc, tc).normalize()
}

/// Point i of n of the Hammersley set.
pub(crate) fn hammersley(i: u32, n: u32) -> Vec2 {
    Vec2::new(
        i as f32 / n as f32,
        i.reverse_bits() as f32 * 2.328_306_4e-10,
    )
}

/// A GGX half vector about +Z for the sample point `xi` (Karis 2013).
pub(crate) fn ggx_half_vector(xi: Vec2, alpha: f32) -> Vec3 {
    let phi = std::f32::consts::TAU * xi.x;
    let cos_theta = ((1.0 - xi.y) / (1.0 + (alpha * alpha - 1.0) * xi.y)).sqrt();
    let sin_theta = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
    Vec3::new(sin_theta * phi.cos(), sin_theta * phi.sin(), cos_theta)
}

/// One specular level's parameters, the same for the CPU prefilter and the GPU's
/// (`Renderer::prefilter_environment`).
pub(crate) struct LevelParams {
    /// The level's face side.
    pub size: u32,
    /// Level 0 is a mirror: one filtered read at `mirror_lod`, no GGX sum.
    pub mirror: bool,
    /// GGX's alpha, the perceptual roughness squared.
    pub alpha: f32,
    /// The solid angle of one texel of the panorama's level 0, on average.
    pub texel_angle: f32,
    /// The chain level a mirror level reads: the panorama averaged over one cube texel.
    pub mirror_lod: f32,
}

impl LevelParams {
    pub(crate) fn new(panorama_width: u32, panorama_height: u32, level: u32) -> LevelParams {
        let size = (SPECULAR_FACE_SIZE >> level).max(1);
        let roughness = level as f32 / (SPECULAR_LEVELS - 1) as f32;
        let texel_angle =
            4.0 * std::f32::consts::PI / (panorama_width as f32 * panorama_height as f32);
        let cube_texel = 4.0 * std::f32::consts::PI / (6.0 * (size * size) as f32);
        LevelParams {
            size,
            mirror: level == 0,
            alpha: roughness * roughness,
            texel_angle,
            mirror_lod: 0.5 * (cube_texel / texel_angle).log2(),
        }
    }
}

/// The panorama's mip chain as the GPU prefilter reads it.
pub(crate) struct FlatChain {
    /// Every level's texels, level 0 first, rows top to bottom, RGB.
    pub texels: Vec<f32>,
    /// Per level: width, height, the index of its first texel, 0.
    pub levels: Vec<[u32; 4]>,
}

impl Environment {
    /// The mip chain the prefilter samples (box-filtered halves down to 8×4), flattened.
    pub(crate) fn flat_chain(&self) -> FlatChain {
        let chain = Panorama::chain(self);
        let mut levels = Vec::with_capacity(chain.len());
        let mut first = 0u32;
        for level in &chain {
            levels.push([level.width, level.height, first, 0]);
            first += level.width * level.height;
        }
        let texels = chain
            .iter()
            .flat_map(|level| level.texels.iter().flat_map(|t| t.to_array()))
            .collect();
        FlatChain { texels, levels }
    }
}

fn specular_level(chain: &[Panorama], level: u32) -> Vec<[f32; 4]> {
    let LevelParams {
        size,
        mirror,
        alpha,
        texel_angle,
        mirror_lod,
    } = LevelParams::new(chain[0].width, chain[0].height, level);
    let faces: Vec<Vec<[f32; 4]>> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..6)
            .map(|face| {
                scope.spawn(move || {
                    let mut texels = Vec::with_capacity((size * size) as usize);
                    for row in 0..size {
                        for column in 0..size {
                            let n = cube_direction(face, size, column, row);
                            let c = if mirror {
                                sample(chain, n, mirror_lod)
                            } else {
                                prefiltered(chain, n, alpha, texel_angle)
                            };
                            texels.push([c.x, c.y, c.z, 1.0]);
                        }
                    }
                    texels
                })
            })
            .collect();
        workers
            .into_iter()
            .map(|w| {
                w.join()
                    .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
            })
            .collect()
    });
    faces.concat()
}

/// The GGX-weighted radiance about n = v = r, as Karis' prefilter with n·l weights.
fn prefiltered(chain: &[Panorama], n: Vec3, alpha: f32, texel_angle: f32) -> Vec3 {
    let (tangent, bitangent) = n.any_orthonormal_pair();
    let alpha2 = alpha * alpha;
    let (mut sum, mut weight) = (Vec3::ZERO, 0.0);
    for i in 0..SAMPLES {
        let h = ggx_half_vector(hammersley(i, SAMPLES), alpha);
        let h = tangent * h.x + bitangent * h.y + n * h.z;
        let n_dot_h = n.dot(h);
        let l = 2.0 * n_dot_h * h - n;
        let n_dot_l = n.dot(l);
        if n_dot_l <= 0.0 {
            continue;
        }
        // pdf(l) = D(h) (n·h) / (4 v·h) = D / 4 with v = n.
        let d = n_dot_h * n_dot_h * (alpha2 - 1.0) + 1.0;
        let distribution = alpha2 / (std::f32::consts::PI * d * d);
        let sample_angle = 1.0 / (SAMPLES as f32 * distribution / 4.0 + 1e-6);
        // Filament's K = 4: one level blurrier than the sample's own footprint.
        let lod = 0.5 * (sample_angle / texel_angle).log2() + 1.0;
        sum += sample(chain, l, lod) * n_dot_l;
        weight += n_dot_l;
    }
    if weight > 0.0 {
        sum / weight
    } else {
        sample(chain, n, 0.0)
    }
}

/// The real spherical harmonics of bands 0 to 2 at a unit direction, in the order
/// `PrefilteredEnvironment::irradiance` documents.
fn sh_basis(d: Vec3) -> [f32; 9] {
    [
        0.282_095,
        0.488_603 * d.y,
        0.488_603 * d.z,
        0.488_603 * d.x,
        1.092_548 * d.x * d.y,
        1.092_548 * d.y * d.z,
        0.315_392 * (3.0 * d.z * d.z - 1.0),
        1.092_548 * d.x * d.z,
        0.546_274 * (d.x * d.x - d.y * d.y),
    ]
}

/// The radiance projected on the basis, convolved with the clamped cosine (Â_l = π, 2π/3,
/// π/4), divided by π, with the basis' constants folded in.
fn irradiance_sh(environment: &Environment) -> [[f32; 3]; 9] {
    let (width, height) = (environment.width, environment.height);
    let mut projected = [glam::DVec3::ZERO; 9];
    for row in 0..height {
        let solid_angle = row_solid_angle(width, height, row);
        for column in 0..width {
            let d = panorama_direction(width, height, column, row);
            let radiance = Vec3::from(environment.texels[(row * width + column) as usize]);
            for (p, y) in projected.iter_mut().zip(sh_basis(d)) {
                *p += radiance.as_dvec3() * f64::from(y) * solid_angle;
            }
        }
    }
    finish_irradiance(&projected)
}

/// A row's exact solid angle, shared by its texels: a uniform field integrates exactly
/// however few rows the panorama has.
fn row_solid_angle(width: u32, height: u32, row: u32) -> f64 {
    let row_angle = |row: u32| f64::from(row) / f64::from(height) * std::f64::consts::PI;
    std::f64::consts::TAU / f64::from(width) * (row_angle(row).cos() - row_angle(row + 1).cos())
}

/// The coefficients from each row's sums of radiance × basis over its texels (`rows[r][i]`,
/// what shaders/irradiance.comp writes), weighed by the rows' solid angles in double
/// precision.
pub(crate) fn irradiance_from_rows(
    width: u32,
    height: u32,
    rows: &[[[f32; 3]; 9]],
) -> [[f32; 3]; 9] {
    let mut projected = [glam::DVec3::ZERO; 9];
    for (row, sums) in (0..height).zip(rows) {
        let solid_angle = row_solid_angle(width, height, row);
        for (p, sum) in projected.iter_mut().zip(sums) {
            *p += Vec3::from(*sum).as_dvec3() * solid_angle;
        }
    }
    finish_irradiance(&projected)
}

/// The projections convolved with the clamped cosine and divided by π, with the basis'
/// constants folded in.
fn finish_irradiance(projected: &[glam::DVec3; 9]) -> [[f32; 3]; 9] {
    // The basis' constants at evaluation (sh_basis without the direction), times Â_l / π.
    let constants = [
        0.282_095, 0.488_603, 0.488_603, 0.488_603, 1.092_548, 1.092_548, 0.315_392, 1.092_548,
        0.546_274,
    ];
    let band = [
        1.0,
        2.0 / 3.0,
        2.0 / 3.0,
        2.0 / 3.0,
        0.25,
        0.25,
        0.25,
        0.25,
        0.25,
    ];
    std::array::from_fn(|i| (projected[i] * constants[i] * band[i]).as_vec3().to_array())
}

/// The irradiance cube's side: the harmonics are smooth, so 32² a face filtered bilinearly
/// holds them to within half precision's step.
pub const IRRADIANCE_FACE_SIZE: u32 = 32;

impl PrefilteredEnvironment {
    /// The Lambertian radiance of a white surface facing the unit normal `n` (panorama
    /// axes), from the nine coefficients.
    pub fn irradiance_at(&self, n: Vec3) -> Vec3 {
        irradiance_at(&self.irradiance, n)
    }

    /// The harmonics at every texel centre of an `IRRADIANCE_FACE_SIZE` cube (Vulkan's
    /// layer order, RGBA, A = 1): what the shader samples, one bilinear read in place of
    /// nine coefficients (measured 13 % of a PBR frame on lavapipe, docs/speed.md).
    pub fn irradiance_cube(&self) -> Vec<[f32; 4]> {
        let size = IRRADIANCE_FACE_SIZE;
        let mut texels = Vec::with_capacity((6 * size * size) as usize);
        for face in 0..6 {
            for row in 0..size {
                for column in 0..size {
                    let e = self.irradiance_at(cube_direction(face, size, column, row));
                    texels.push([e.x.max(0.0), e.y.max(0.0), e.z.max(0.0), 1.0]);
                }
            }
        }
        texels
    }
}

fn irradiance_at(sh: &[[f32; 3]; 9], n: Vec3) -> Vec3 {
    let terms = [
        1.0,
        n.y,
        n.z,
        n.x,
        n.x * n.y,
        n.y * n.z,
        3.0 * n.z * n.z - 1.0,
        n.x * n.z,
        n.x * n.x - n.y * n.y,
    ];
    sh.iter().zip(terms).map(|(c, t)| Vec3::from(*c) * t).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_uniform_environment_stays_uniform() {
        let prefiltered = Environment::uniform(Vec3::splat(2.0)).prefilter();
        for level in &prefiltered.specular {
            for texel in level {
                assert!((texel[0] - 2.0).abs() < 1e-4, "{texel:?}");
            }
        }
        for n in [Vec3::X, Vec3::NEG_Y, Vec3::new(0.6, 0.0, 0.8)] {
            let e = irradiance_at(&prefiltered.irradiance, n);
            assert!((e - Vec3::splat(2.0)).abs().max_element() < 4e-3, "{e}");
        }
    }

    #[test]
    fn the_sky_is_up_and_the_centre_column_is_plus_x() {
        // Bright above the horizon, dark below; a red stripe down the centre column.
        let (width, height) = (64u32, 32u32);
        let mut texels = vec![[0.0f32; 3]; (width * height) as usize];
        for row in 0..height {
            for column in 0..width {
                let up = if row < height / 2 { 1.0 } else { 0.0 };
                let red = if column == width / 2 || column + 1 == width / 2 {
                    4.0
                } else {
                    0.0
                };
                texels[(row * width + column) as usize] = [up + red, up, up];
            }
        }
        let environment = Environment::from_texels(width, height, texels).expect("valid");
        let prefiltered = environment.prefilter();
        let sh = prefiltered.irradiance;
        let up = irradiance_at(&sh, Vec3::Y);
        let down = irradiance_at(&sh, Vec3::NEG_Y);
        assert!(up.y > 0.7 && down.y < 0.3, "{up} {down}");
        // The stripe lies in the +X half: red faces +X more than −X.
        let plus_x = irradiance_at(&sh, Vec3::X);
        let minus_x = irradiance_at(&sh, Vec3::NEG_X);
        assert!(
            plus_x.x - plus_x.y > minus_x.x - minus_x.y + 0.05,
            "{plus_x} {minus_x}"
        );
        // The mirror level shows the stripe on the +X face's centre.
        let level0 = &prefiltered.specular[0];
        let size = SPECULAR_FACE_SIZE as usize;
        let centre = level0[size / 2 * size + size / 2];
        assert!(centre[0] > centre[1] + 1.0, "{centre:?}");
    }
}
