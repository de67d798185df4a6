//! Analytic surfaces whose exact shape and normal are known in closed form, and what the
//! speed/accuracy study builds from them: dense displaced meshes, low-poly base meshes, and
//! normal maps baked into the base mesh's own MikkTSpace frame.
//!
//! Each surface is a height field z = h(x, y) over the square [-1, 1]², with texture
//! coordinates u = (x + 1) / 2, v = (y + 1) / 2 (v up, OBJ convention).

use glam::{Mat3, Vec2, Vec3};
use image::{Rgba, RgbaImage};

use super::{
    material::Rgba16Image,
    mesh::{Mesh, Vertex},
};

/// A height field with its exact gradient.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Surface {
    /// A sum of smooth Gaussian bumps of several sizes.
    Bumps,
    /// A high-frequency egg-crate pattern (12 periods across), the hard case for every method.
    Ripples,
    /// The plane z = 0 (well parametrised; every method should agree on it).
    Plane,
}

/// (centre x, centre y, sigma, amplitude)
const BUMPS: [(f32, f32, f32, f32); 7] = [
    (-0.45, -0.35, 0.22, 0.16),
    (0.40, -0.45, 0.16, 0.12),
    (0.05, 0.10, 0.30, 0.20),
    (-0.55, 0.50, 0.12, 0.10),
    (0.55, 0.45, 0.20, -0.12),
    (0.10, -0.70, 0.10, 0.08),
    (-0.10, 0.65, 0.08, 0.06),
];
const RIPPLE_AMPLITUDE: f32 = 0.012;
const RIPPLE_FREQUENCY: f32 = 12.0 * std::f32::consts::PI; // 12 periods over 2 units

impl Surface {
    pub const STUDIED: [Surface; 2] = [Surface::Bumps, Surface::Ripples];

    pub fn name(self) -> &'static str {
        match self {
            Surface::Bumps => "bumps",
            Surface::Ripples => "ripples",
            Surface::Plane => "plane",
        }
    }

    /// Height and its gradient (dh/dx, dh/dy) at (x, y).
    pub fn height_and_gradient(self, x: f32, y: f32) -> (f32, Vec2) {
        match self {
            Surface::Plane => (0.0, Vec2::ZERO),
            Surface::Bumps => {
                BUMPS
                    .iter()
                    .fold((0.0, Vec2::ZERO), |(h, g), &(cx, cy, sigma, a)| {
                        let d = Vec2::new(x - cx, y - cy);
                        let value = a * (-d.length_squared() / (2.0 * sigma * sigma)).exp();
                        (h + value, g - d * (value / (sigma * sigma)))
                    })
            }
            Surface::Ripples => {
                let (sx, cx) = (RIPPLE_FREQUENCY * x).sin_cos();
                let (sy, cy) = (RIPPLE_FREQUENCY * y).sin_cos();
                let a = RIPPLE_AMPLITUDE;
                (
                    a * sx * sy,
                    Vec2::new(
                        a * RIPPLE_FREQUENCY * cx * sy,
                        a * RIPPLE_FREQUENCY * sx * cy,
                    ),
                )
            }
        }
    }

    /// The surface point at (x, y).
    pub fn point(self, x: f32, y: f32) -> Vec3 {
        Vec3::new(x, y, self.height_and_gradient(x, y).0)
    }

    /// The exact unit normal at (x, y): normalize(−dh/dx, −dh/dy, 1).
    pub fn normal(self, x: f32, y: f32) -> Vec3 {
        let (_, g) = self.height_and_gradient(x, y);
        Vec3::new(-g.x, -g.y, 1.0).normalize()
    }

    /// A grid of `cells`×`cells` squares (2 triangles each) with its vertices on the surface
    /// and the exact normal at each vertex. With `mikktspace`, tangents come from MikkTSpace
    /// (what a normal map is baked against); otherwise they are the exact ∂P/∂x, for dense
    /// meshes drawn without a map, where MikkTSpace over a million triangles buys nothing.
    pub fn grid(self, cells: u32, mikktspace: bool) -> Mesh {
        let n = cells.max(1);
        let mut vertices = Vec::with_capacity(((n + 1) * (n + 1)) as usize);
        for j in 0..=n {
            for i in 0..=n {
                let (u, v) = (i as f32 / n as f32, j as f32 / n as f32);
                let (x, y) = (u * 2.0 - 1.0, v * 2.0 - 1.0);
                let (h, g) = self.height_and_gradient(x, y);
                let tangent = Vec3::new(1.0, 0.0, g.x).normalize();
                vertices.push(Vertex {
                    position: [x, y, h],
                    normal: Vec3::new(-g.x, -g.y, 1.0).normalize().to_array(),
                    uv: [u, v],
                    tangent: [tangent.x, tangent.y, tangent.z, 1.0],
                    uv1: [0.0; 2],
                });
            }
        }
        let index = |i: u32, j: u32| j * (n + 1) + i;
        let mut indices = Vec::with_capacity((n * n * 6) as usize);
        for j in 0..n {
            for i in 0..n {
                let (a, b, c, d) = (
                    index(i, j),
                    index(i + 1, j),
                    index(i + 1, j + 1),
                    index(i, j + 1),
                );
                indices.extend_from_slice(&[a, b, c, a, c, d]);
            }
        }
        if mikktspace {
            Mesh::from_indexed(&vertices, &indices)
        } else {
            Mesh { vertices, indices }
        }
    }

    /// Bakes a `size`² tangent-space normal map (OpenGL convention, UNORM8) of the exact normal
    /// against `base`, a [`Surface::grid`] of `cells` built with MikkTSpace: per texel, the
    /// frame is what the shaders interpolate there (T, B = w·cross(N, T), N from the vertices,
    /// barycentric in the texel's triangle), and the stored n solves mTbn · n = N_exact.
    pub fn bake_normal_map(self, base: &Mesh, cells: u32, size: u32) -> RgbaImage {
        let normals = self.bake_normals(base, cells, size);
        RgbaImage::from_fn(size, size, |x, y| encode(normals[(y * size + x) as usize]))
    }

    /// The same bake stored with 16 bits a channel (UNORM16: 0 is still not exact, but off by
    /// 1/65535 instead of 1/255).
    pub fn bake_normal_map_16(self, base: &Mesh, cells: u32, size: u32) -> Rgba16Image {
        let normals = self.bake_normals(base, cells, size);
        Rgba16Image::from_fn(size, size, |x, y| {
            super::procedural::encode_normal_16(normals[(y * size + x) as usize])
        })
    }

    /// Unit tangent-space normals per texel, row-major from the top row.
    fn bake_normals(self, base: &Mesh, cells: u32, size: u32) -> Vec<Vec3> {
        let n = cells.max(1);
        let texel = |px: u32, row: u32| {
            let u = (px as f32 + 0.5) / size as f32;
            let v = 1.0 - (row as f32 + 0.5) / size as f32;
            let (cu, cv) = (u * n as f32, v * n as f32);
            let (i, j) = ((cu as u32).min(n - 1), (cv as u32).min(n - 1));
            let (s, t) = (cu - i as f32, cv - j as f32);
            let cell = (j * n + i) as usize;
            // Triangles (a, b, c) below the diagonal and (a, c, d) above it, as in `grid`.
            let (triangle, weights) = if s >= t {
                (2 * cell, [1.0 - s, s - t, t])
            } else {
                (2 * cell + 1, [1.0 - t, s, t - s])
            };
            let corners =
                [0, 1, 2].map(|k| &base.vertices[base.indices[3 * triangle + k] as usize]);
            let frame = interpolated_frame(corners, Vec3::from(weights));
            let exact = self.normal(u * 2.0 - 1.0, v * 2.0 - 1.0);
            to_tangent_space(frame, exact)
        };
        (0..size * size)
            .map(|i| texel(i % size, i / size))
            .collect()
    }
}

/// The tangent frame the shaders interpolate at a point of a triangle: the corners' tangents,
/// bitangents (w · cross(N, T), per vertex) and normals, each blended by the barycentric
/// `weights` and left unnormalised, as the rasteriser hands them to the fragment shader.
/// A normal map baked against this frame is in sync with the renderer (MikkTSpace's rule).
pub fn interpolated_frame(corners: [&Vertex; 3], weights: Vec3) -> Mat3 {
    let mut tbn = [Vec3::ZERO; 3];
    for (vertex, w) in corners.iter().zip(weights.to_array()) {
        let normal = Vec3::from(vertex.normal);
        let tangent = Vec3::from_slice(&vertex.tangent);
        tbn[0] += tangent * w;
        tbn[1] += vertex.tangent[3] * normal.cross(tangent) * w;
        tbn[2] += normal * w;
    }
    Mat3::from_cols(tbn[0], tbn[1], tbn[2])
}

/// The unit tangent-space normal n that the shader's N = normalize(mTbn · n) turns into the
/// direction `target` (object space), for the interpolated `frame`.
pub fn to_tangent_space(frame: Mat3, target: Vec3) -> Vec3 {
    (frame.inverse() * target).normalize_or(Vec3::Z)
}

fn encode(n: Vec3) -> Rgba<u8> {
    super::procedural::encode_normal(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradients_match_finite_differences() {
        for surface in [Surface::Bumps, Surface::Ripples] {
            for &(x, y) in &[(0.1f32, -0.3f32), (-0.6, 0.45), (0.77, 0.02)] {
                let e = 1e-3;
                let (_, g) = surface.height_and_gradient(x, y);
                let dx = (surface.point(x + e, y).z - surface.point(x - e, y).z) / (2.0 * e);
                let dy = (surface.point(x, y + e).z - surface.point(x, y - e).z) / (2.0 * e);
                assert!(
                    (g.x - dx).abs() < 2e-2 * (1.0 + dx.abs()),
                    "{surface:?} dx {} vs {dx}",
                    g.x
                );
                assert!(
                    (g.y - dy).abs() < 2e-2 * (1.0 + dy.abs()),
                    "{surface:?} dy {} vs {dy}",
                    g.y
                );
            }
        }
    }

    #[test]
    fn grid_keeps_corner_order_for_baking() {
        let mesh = Surface::Bumps.grid(3, true);
        assert_eq!(mesh.triangle_count(), 18);
        // Triangle 0 is (a, b, c) of cell (0, 0): positions at grid corners (0,0), (1,0), (1,1).
        let p = |k: usize| Vec3::from(mesh.vertices[mesh.indices[k] as usize].position);
        let step = 2.0 / 3.0;
        assert!((p(0).truncate() - Vec2::new(-1.0, -1.0)).length() < 1e-6);
        assert!((p(1).truncate() - Vec2::new(-1.0 + step, -1.0)).length() < 1e-6);
        assert!((p(2).truncate() - Vec2::new(-1.0 + step, -1.0 + step)).length() < 1e-6);
    }
}
