//! mesh.frag's ENVIRONMENT reads on the CPU: the prefiltered cube sampled as the Vulkan spec
//! defines cube sampling ("Cube Map Face Selection and Transformations", "Cube Map Edge
//! Handling", "Texel Filtering"), the BRDF table bilinear and clamped, the irradiance cube;
//! over the texels as the device holds them (RGBA16F).

use glam::{Vec2, Vec3};

use crate::{
    scene::{
        brdf_table, face_point, PrefilteredEnvironment, BRDF_TABLE_SIZE, IRRADIANCE_FACE_SIZE,
        SPECULAR_FACE_SIZE,
    },
    FrameDesc,
};

/// The environment as the frame's shaders see it.
pub(crate) struct ReferenceEnvironment {
    pub intensity: f32,
    /// The irradiance cube's six faces, rounded to half as uploaded.
    irradiance: Vec<Vec3>,
    /// Each level's six faces, rounded to half as uploaded.
    specular: Vec<Vec<Vec3>>,
    brdf: Vec<Vec2>,
}

fn half(c: f32) -> f32 {
    half::f16::from_f32(c.min(65504.0)).to_f32()
}

impl ReferenceEnvironment {
    pub fn new(frame: &FrameDesc, prefiltered: &PrefilteredEnvironment) -> ReferenceEnvironment {
        ReferenceEnvironment {
            intensity: frame.environment.map_or(0.0, |e| e.intensity),
            irradiance: prefiltered
                .irradiance_cube()
                .iter()
                .map(|t| Vec3::new(half(t[0]), half(t[1]), half(t[2])))
                .collect(),
            specular: prefiltered
                .specular
                .iter()
                .map(|level| {
                    level
                        .iter()
                        .map(|t| Vec3::new(half(t[0]), half(t[1]), half(t[2])))
                        .collect()
                })
                .collect(),
            brdf: brdf_table()
                .iter()
                .map(|&[a, b]| Vec2::new(half(a), half(b)))
                .collect(),
        }
    }

    /// mesh.frag's irradiance read: the irradiance cube, bilinear, at a normal in shading
    /// space, which for a frame lit by an environment is its axes (`uniforms::shading_view`).
    pub fn irradiance(&self, n: Vec3) -> Vec3 {
        bilinear(&self.irradiance, IRRADIANCE_FACE_SIZE, n)
    }

    /// textureLod of the specular cube at a shading-space direction: the level's clamped,
    /// linear between levels (the sampler's LINEAR mipmap mode).
    pub fn reflected(&self, d: Vec3, lod: f32) -> Vec3 {
        let top = (self.specular.len() - 1) as f32;
        let lod = lod.clamp(0.0, top);
        // The finer level (the floor) and the coarser one after it.
        let finer = lod.floor() as usize;
        let coarser = (finer + 1).min(self.specular.len() - 1);
        let t = lod - finer as f32;
        let level = |k: usize| bilinear(&self.specular[k], (SPECULAR_FACE_SIZE >> k).max(1), d);
        let a = level(finer);
        if t == 0.0 {
            return a;
        }
        a.lerp(level(coarser), t)
    }

    /// sky.frag's colour of every pixel of `frame`, top row first: the view ray through the
    /// pixel's centre (where the one triangle's clip position is interpolated), turned into
    /// the panorama's axes, the sharpest level read there, times the intensity, exposed and
    /// toned. The ray's scale and turn are the frame uniforms' own, made once.
    pub fn sky(&self, frame: &FrameDesc) -> Vec<Vec3> {
        let [tx, ty] = crate::renderer::uniforms::view_tangents(frame);
        let axes = crate::renderer::uniforms::view_to_environment(frame)
            .map_or(glam::Mat3::IDENTITY, |m| m.as_mat3());
        let (width, height) = (frame.width, frame.height);
        let clip = |p: u32, size: u32| (p as f32 + 0.5) / size as f32 * 2.0 - 1.0;
        (0..height)
            .flat_map(|y| (0..width).map(move |x| (x, y)))
            .map(|(x, y)| {
                let ray = Vec3::new(clip(x, width) * tx, -clip(y, height) * ty, -1.0);
                frame
                    .tone
                    .apply(self.reflected(axes * ray, 0.0) * self.intensity)
            })
            .collect()
    }

    /// The BRDF table's (A, B) at (n·v, roughness): bilinear, clamped to the edge.
    pub fn brdf(&self, n_dot_v: f32, roughness: f32) -> Vec2 {
        let size = BRDF_TABLE_SIZE as i64;
        let (u, v) = (n_dot_v * size as f32 - 0.5, roughness * size as f32 - 0.5);
        let (i, j) = (u.floor(), v.floor());
        let (a, b) = (u - i, v - j);
        let at = |x: i64, y: i64| {
            let (x, y) = (x.clamp(0, size - 1), y.clamp(0, size - 1));
            self.brdf[(y * size + x) as usize]
        };
        let (i, j) = (i as i64, j as i64);
        let top = at(i, j).lerp(at(i + 1, j), a);
        let bottom = at(i, j + 1).lerp(at(i + 1, j + 1), a);
        top.lerp(bottom, b)
    }
}

/// Bilinear in one level of a cube (six `size`² faces), across faces where the footprint
/// leaves one (cube map edge handling: the texel beyond an edge is the adjacent face's; at a
/// corner, where the spec leaves the texel to the implementation, the one the direction
/// lands on).
fn bilinear(faces: &[Vec3], size: u32, d: Vec3) -> Vec3 {
    let (face, s, t) = face_coordinates(d);
    let (u, v) = (s * size as f32 - 0.5, t * size as f32 - 0.5);
    let (i, j) = (u.floor(), v.floor());
    let (a, b) = (u - i, v - j);
    let (i, j) = (i as i64, j as i64);
    let at = |x: i64, y: i64| texel(faces, size, face, x, y);
    let top = at(i, j).lerp(at(i + 1, j), a);
    let bottom = at(i, j + 1).lerp(at(i + 1, j + 1), a);
    top.lerp(bottom, b)
}

/// Texel (x, y) of a face, or, beyond its edge, the texel of the face the extended face
/// plane's point lies on.
fn texel(faces: &[Vec3], size: u32, face: u32, x: i64, y: i64) -> Vec3 {
    let n = i64::from(size);
    let (face, x, y) = if (0..n).contains(&x) && (0..n).contains(&y) {
        (face, x, y)
    } else {
        let sc = 2.0 * (x as f32 + 0.5) / size as f32 - 1.0;
        let tc = 2.0 * (y as f32 + 0.5) / size as f32 - 1.0;
        let (face, s, t) = face_coordinates(face_point(face, sc, tc));
        let clamp = |c: f32| ((c * size as f32).floor() as i64).clamp(0, n - 1);
        (face, clamp(s), clamp(t))
    };
    faces[(i64::from(face) * n * n + y * n + x) as usize]
}

/// The Vulkan cube face a direction selects (ties: z over y over x) and its (s, t) in [0, 1].
fn face_coordinates(d: Vec3) -> (u32, f32, f32) {
    let (ax, ay, az) = (d.x.abs(), d.y.abs(), d.z.abs());
    let (face, sc, tc, ma) = if az >= ax && az >= ay {
        if d.z >= 0.0 {
            (4, d.x, -d.y, az)
        } else {
            (5, -d.x, -d.y, az)
        }
    } else if ay >= ax {
        if d.y >= 0.0 {
            (2, d.x, d.z, ay)
        } else {
            (3, d.x, -d.z, ay)
        }
    } else if d.x >= 0.0 {
        (0, -d.z, -d.y, ax)
    } else {
        (1, d.z, -d.y, ax)
    };
    (face, 0.5 * (sc / ma + 1.0), 0.5 * (tc / ma + 1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn face_selection_inverts_the_face_points() {
        for face in 0..6 {
            for (sc, tc) in [(0.0, 0.0), (0.5, -0.25), (-0.9, 0.7)] {
                let (f, s, t) = face_coordinates(face_point(face, sc, tc));
                assert_eq!(f, face);
                assert!((2.0 * s - 1.0 - sc).abs() < 1e-6 && (2.0 * t - 1.0 - tc).abs() < 1e-6);
            }
        }
    }
}
