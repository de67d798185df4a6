//! Ray casting against the high mesh: a compressed wide BVH (obvhs' CWBVH8, chosen over the
//! `bvh` crate by measured speed on a 1M-triangle mesh), with a Möller–Trumbore test that
//! accepts hits a hair outside a triangle, so that a ray through a shared edge or vertex never
//! falls through the crack between two triangles.

use glam::{Vec2, Vec3, Vec3A};
use obvhs::{
    cwbvh::{builder::build_cwbvh_from_tris, CwBvh},
    ray::Ray,
    triangle::Triangle,
    BvhBuildParams,
};

use crate::scene::Mesh;

/// A mesh ready for ray casts.
pub struct Target {
    bvh: CwBvh,
    /// The triangles, in the mesh's order.
    triangles: Vec<Triangle>,
}

/// Where a ray met the mesh.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub triangle: u32,
    /// Distance along the (unit) ray direction.
    pub t: f32,
    /// Barycentric weights of the triangle's corners.
    pub weights: Vec3,
}

/// Barycentric slack: a hit this far outside a triangle (in barycentric units) still counts.
const EDGE_SLACK: f32 = 1e-6;

impl Target {
    /// Builds the BVH over the mesh's triangles.
    pub fn new(mesh: &Mesh) -> Target {
        let position = |i: u32| Vec3A::from(mesh.vertices[i as usize].position);
        let triangles: Vec<Triangle> = mesh
            .indices
            .chunks_exact(3)
            .map(|t| Triangle {
                v0: position(t[0]),
                v1: position(t[1]),
                v2: position(t[2]),
            })
            .collect();
        let bvh = build_cwbvh_from_tris(
            &triangles,
            BvhBuildParams::medium_build(),
            &mut std::time::Duration::default(),
        );
        Target { bvh, triangles }
    }

    /// The hit nearest `origin` on the segment from `origin − reach·direction` to
    /// `origin + reach·direction` (`direction` unit): the high surface found on either side of
    /// the low one, preferring hits that `facing` accepts (the caller's test that the high
    /// surface faces the same way as the low one, so that the far wall of a thin shell is
    /// taken only when nothing else is there). `Hit::t` is signed, along `direction`. Every
    /// triangle the segment meets is tested (an any-hit traversal), so the answer does not
    /// depend on which side the traversal reaches first, and a surface through `origin` itself
    /// is in the middle of the segment, not at an end where rounding decides.
    pub fn nearest_on_segment(
        &self,
        origin: Vec3,
        direction: Vec3,
        reach: f32,
        facing: impl Fn(&Hit) -> bool,
    ) -> Option<Hit> {
        // obvhs picks the ray's octant from `direction < 0`, but inverts −0.0 to −∞: adding
        // +0.0 turns −0.0 into +0.0 so that the two agree (else axis-aligned rays miss).
        let direction = direction + Vec3::ZERO;
        let start = origin - direction * reach;
        let ray = Ray::new(start.into(), direction.into(), 0.0, 2.0 * reach);
        let (mut facing_best, mut any_best): (Option<Hit>, Option<Hit>) = (None, None);
        let nearer = |best: &Option<Hit>, hit: &Hit| best.is_none_or(|b| hit.t.abs() < b.t.abs());
        self.bvh.ray_traverse_anyhit(ray, |ray, id| {
            let triangle = self.bvh.primitive_indices[id];
            if let Some((t, uv)) = intersect(&self.triangles[triangle as usize], ray) {
                let hit = Hit {
                    triangle,
                    t: t - reach,
                    weights: Vec3::new(1.0 - uv.x - uv.y, uv.x, uv.y),
                };
                if nearer(&any_best, &hit) {
                    any_best = Some(hit);
                }
                if nearer(&facing_best, &hit) && facing(&hit) {
                    facing_best = Some(hit);
                }
            }
        });
        facing_best.or(any_best)
    }
}

/// Möller–Trumbore, both faces: t within the ray's range and the weights of v1 and v2.
fn intersect(triangle: &Triangle, ray: &Ray) -> Option<(f32, Vec2)> {
    let e1 = triangle.v1 - triangle.v0;
    let e2 = triangle.v2 - triangle.v0;
    let p = ray.direction.cross(e2);
    let det = e1.dot(p);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let inverse = 1.0 / det;
    let s = ray.origin - triangle.v0;
    let u = s.dot(p) * inverse;
    let q = s.cross(e1);
    let v = ray.direction.dot(q) * inverse;
    if u < -EDGE_SLACK || v < -EDGE_SLACK || u + v > 1.0 + EDGE_SLACK {
        return None;
    }
    let t = e2.dot(q) * inverse;
    (t >= ray.tmin && t <= ray.tmax).then_some((t, Vec2::new(u, v)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::analytic::Surface;

    #[test]
    fn rays_hit_the_surface_where_it_is() {
        let mesh = Surface::Bumps.grid(32, false);
        let target = Target::new(&mesh);
        for (x, y) in [(0.0, 0.0), (0.3, -0.2), (-0.7, 0.6), (0.5, 0.5)] {
            let exact = Surface::Bumps.point(x, y);
            let hit = target
                .nearest_on_segment(Vec3::new(x, y, exact.z + 0.05), Vec3::Z, 0.2, |_| true)
                .expect("a hit");
            assert!((hit.t + 0.05).abs() < 0.01, "t {} at ({x}, {y})", hit.t);
            // The weights give back the point where the segment meets the surface.
            let corners = [0, 1, 2].map(|k| {
                Vec3::from(
                    mesh.vertices[mesh.indices[3 * hit.triangle as usize + k] as usize].position,
                )
            });
            let point = (0..3).fold(Vec3::ZERO, |p, k| p + corners[k] * hit.weights[k]);
            let along = Vec3::new(x, y, exact.z + 0.05) + Vec3::Z * hit.t;
            assert!(point.distance(along) < 1e-5, "{point} against {along}");
        }
        // Through a vertex shared by six triangles (no crack), and from exactly on the surface.
        assert!(target
            .nearest_on_segment(Vec3::new(0.0, 0.0, 1.0), -Vec3::Z, 2.0, |_| true)
            .is_some());
        let on = Vec3::from(mesh.vertices[700].position) * 0.5
            + Vec3::from(mesh.vertices[701].position) * 0.5;
        let hit = target
            .nearest_on_segment(on, Vec3::Z, 0.01, |_| true)
            .expect("a hit on the surface");
        assert!(hit.t.abs() < 1e-5);
        assert!(target
            .nearest_on_segment(Vec3::new(3.0, 0.0, 1.0), -Vec3::Z, 2.0, |_| true)
            .is_none());
    }

    #[test]
    fn the_facing_test_picks_between_sheets() {
        // Two sheets 0.02 apart; the nearer loses to the farther when only the farther passes
        // the caller's facing test.
        let sheet = |z: f32| {
            [[-1.0, -1.0], [1.0, -1.0], [0.0, 1.0]].map(|[x, y]| crate::scene::Vertex {
                position: [x, y, z],
                normal: [0.0, 0.0, 1.0],
                uv: [0.0; 2],
                tangent: [1.0, 0.0, 0.0, 1.0],
                uv1: [0.0; 2],
            })
        };
        let mut vertices = sheet(0.0).to_vec();
        vertices.extend(sheet(0.02));
        let two = Target::new(&Mesh {
            vertices,
            indices: vec![0, 1, 2, 3, 4, 5],
        });
        let origin = Vec3::new(0.0, 0.0, 0.015);
        let nearest = two.nearest_on_segment(origin, Vec3::Z, 0.1, |_| true);
        assert_eq!(nearest.map(|h| h.triangle), Some(1));
        let facing = two.nearest_on_segment(origin, Vec3::Z, 0.1, |h| h.triangle == 0);
        assert_eq!(facing.map(|h| h.triangle), Some(0));
        // Nothing passes: the nearest of all.
        let fallback = two.nearest_on_segment(origin, Vec3::Z, 0.1, |_| false);
        assert_eq!(fallback.map(|h| h.triangle), Some(1));
    }
}
