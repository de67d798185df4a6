//! Triangle order for less overdraw, where a mesh's depth complexity says it pays.
//!
//! A software rasteriser shades a hidden fragment whenever its triangle comes before the one
//! that hides it. meshoptimizer's overdraw order (after its vertex-cache order) puts the
//! triangles that tend to be in front first. It pays on a mesh with many layers (measured:
//! 0.69-0.79 of the frame on 400 small open boxes) and costs where there are few, since it
//! gives up some vertex-cache order (1.07-1.18 on an open chest and a character): so it is
//! applied only from a measured depth complexity up ([`OVERDRAW_ORDER_FROM`], docs/speed.md).

use std::ops::Range;

use glam::Vec3;

use super::Mesh;

/// The depth complexity from which a range is put in overdraw order: measured with
/// `scripts/frame-instructions` on open boxes scattered through a volume at rising counts
/// (docs/speed.md, "Overdraw order").
pub const OVERDRAW_ORDER_FROM: f32 = 2.5;

/// How much the overdraw order may cost the vertex cache (meshoptimizer's advice: 1.05).
const VERTEX_CACHE_SLACK: f32 = 1.05;

/// The mean number of times a random line through the range's bounding box crosses its
/// triangles: 2 × their area / the box's surface area (Cauchy-Crofton). A convex mesh that
/// fills its box gives 2, a sphere 1.05, a flat sheet 1; layers of parts give more.
pub fn depth_complexity(mesh: &Mesh, range: Range<u32>) -> f32 {
    let Some(indices) = mesh.indices.get(range.start as usize..range.end as usize) else {
        return 0.0;
    };
    let position = |i: u32| {
        mesh.vertices
            .get(i as usize)
            .map_or(Vec3::ZERO, |v| Vec3::from(v.position))
    };
    let mut area = 0.0f64;
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for triangle in indices.chunks_exact(3) {
        let [a, b, c] = [0, 1, 2].map(|k| position(triangle[k]));
        area += 0.5 * f64::from((b - a).cross(c - a).length());
        lo = lo.min(a).min(b).min(c);
        hi = hi.max(a).max(b).max(c);
    }
    let size = (hi - lo).max(Vec3::ZERO);
    let box_area = 2.0 * f64::from(size.x * size.y + size.y * size.z + size.z * size.x);
    if !(box_area > 0.0 && area.is_finite()) {
        return 0.0;
    }
    (2.0 * area / box_area) as f32
}

/// Puts the triangles of `range` in meshoptimizer's vertex-cache then overdraw order. The
/// same triangles, each with its corners in the same cyclic order (so its winding is kept);
/// only which triangle comes first changes, which decides only exact depth ties.
pub fn order_for_overdraw(mesh: &mut Mesh, range: Range<u32>) {
    let positions: Vec<[f32; 3]> = mesh.vertices.iter().map(|v| v.position).collect();
    let Some(indices) = mesh
        .indices
        .get_mut(range.start as usize..range.end as usize)
    else {
        return;
    };
    // meshoptimizer reads every index as a vertex: an out-of-range one (never made by
    // relief's loaders) leaves the order as it is.
    if indices.len() % 3 != 0 || indices.iter().any(|&i| i as usize >= positions.len()) {
        return;
    }
    meshopt::optimize_vertex_cache_in_place(indices, positions.len());
    meshopt::optimize_overdraw_in_place_decoder(indices, &positions, VERTEX_CACHE_SLACK);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Vertex;

    fn mesh(positions: &[[f32; 3]], indices: &[u32]) -> Mesh {
        Mesh {
            vertices: positions
                .iter()
                .map(|&position| Vertex {
                    position,
                    ..Vertex::default()
                })
                .collect(),
            indices: indices.to_vec(),
        }
    }

    /// A closed unit cube (12 triangles, outward).
    fn cube() -> Mesh {
        let p = |i: u32| [(i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32];
        let positions: Vec<[f32; 3]> = (0..8).map(p).collect();
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let indices: Vec<u32> = quads
            .iter()
            .flat_map(|q| [q[0], q[1], q[2], q[0], q[2], q[3]])
            .collect();
        mesh(&positions, &indices)
    }

    #[test]
    fn a_cube_crosses_twice_a_sheet_once_and_stacked_sheets_once_each() {
        let cube = cube();
        assert!((depth_complexity(&cube, 0..36) - 2.0).abs() < 1e-5);
        // Five parallel unit squares, 0.25 apart: a 1 × 1 × 1 box.
        let mut positions = Vec::new();
        let mut indices = Vec::new();
        for layer in 0..5 {
            let z = layer as f32 * 0.25;
            let base = positions.len() as u32;
            positions.extend([[0.0, 0.0, z], [1.0, 0.0, z], [1.0, 1.0, z], [0.0, 1.0, z]]);
            indices.extend([0, 1, 2, 0, 2, 3].map(|k| base + k));
        }
        let sheets = mesh(&positions, &indices);
        assert!((depth_complexity(&sheets, 0..6) - 1.0).abs() < 1e-5);
        // 5 unit squares in a box of surface 6: 10 / 6.
        assert!((depth_complexity(&sheets, 0..30) - 10.0 / 6.0).abs() < 1e-5);
        assert_eq!(depth_complexity(&sheets, 0..0), 0.0);
        assert_eq!(depth_complexity(&sheets, 0..300), 0.0);
    }

    #[test]
    fn the_order_keeps_every_triangle_and_its_winding_and_stays_in_its_range() {
        let mut two = cube();
        let offset = two.vertices.len() as u32;
        let second = cube();
        two.vertices.extend(second.vertices.iter().map(|v| Vertex {
            position: (Vec3::from(v.position) + Vec3::new(0.2, 0.3, 2.0)).to_array(),
            ..*v
        }));
        two.indices
            .extend(second.indices.iter().map(|i| i + offset));
        let before = two.clone();
        order_for_overdraw(&mut two, 36..72);
        assert_eq!(two.indices[..36], before.indices[..36]);
        // Each triangle as its rotation starting at its smallest index: the winding kept.
        let canonical = |indices: &[u32]| {
            let mut triangles: Vec<[u32; 3]> = indices
                .chunks_exact(3)
                .map(|t| {
                    let k = (0..3).min_by_key(|&k| t[k]).unwrap_or(0);
                    [t[k], t[(k + 1) % 3], t[(k + 2) % 3]]
                })
                .collect();
            triangles.sort_unstable();
            triangles
        };
        assert_eq!(
            canonical(&two.indices[36..]),
            canonical(&before.indices[36..])
        );
        // An index past the vertices leaves the range as it was.
        let mut broken = before.clone();
        broken.indices[40] = 1000;
        let kept = broken.clone();
        order_for_overdraw(&mut broken, 36..72);
        assert_eq!(broken, kept);
    }
}
