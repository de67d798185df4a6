//! Triangle order for less overdraw, where meshoptimizer's own measure says it pays.
//!
//! A software rasteriser shades a hidden fragment whenever its triangle comes before the one
//! that hides it. meshoptimizer's overdraw order (after its vertex-cache order) puts the
//! triangles that tend to be in front first. On lavapipe it pays on a mesh of many small
//! parts (0.65-0.79 of the frame's instructions on 25 to 400 small open boxes) and costs on
//! a character of long open parts (1.13), where it cuts little overdraw and gives up the
//! file's coherent order. So the order is measured at load: meshoptimizer's software
//! rasteriser counts the overdraw of both orders from six directions, and the new order is
//! kept only where it cuts that overdraw to [`OVERDRAW_KEPT_AT_MOST`] of the file's or less
//! (docs/speed.md, "Triangle order").

use std::ops::Range;

use super::Mesh;

/// The share of the file order's overdraw (meshoptimizer's measure) at or below which the
/// overdraw order is kept: the boxes measured 0.33-0.58 (and gained), the character 0.92
/// (and lost), the open chest 1.0 (no change).
pub const OVERDRAW_KEPT_AT_MOST: f32 = 0.8;

/// How much the overdraw order may cost the vertex cache (meshoptimizer's advice: 1.05).
const VERTEX_CACHE_SLACK: f32 = 1.05;

/// What ordering a range for overdraw did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reordered {
    /// meshoptimizer's overdraw (pixels shaded over pixels covered, six directions) in the
    /// file's order and in the overdraw order.
    pub overdraw_before: f32,
    pub overdraw_after: f32,
    /// Whether the range is now in the overdraw order.
    pub kept: bool,
}

/// Puts the triangles of `range` in meshoptimizer's vertex-cache then overdraw order when
/// that cuts its overdraw to `keep_at_most` of the file order's or less (any ratio: always
/// keep it); else leaves the range as it was. The same triangles, each with its corners in
/// the same cyclic order (so its winding is kept); only which triangle comes first changes,
/// which decides only exact depth ties. `None`: a range that is not whole triangles of the
/// mesh's vertices (never made by relief's loaders), left as it is.
pub fn order_for_overdraw(
    mesh: &mut Mesh,
    range: Range<u32>,
    keep_at_most: f32,
) -> Option<Reordered> {
    let positions: Vec<[f32; 3]> = mesh.vertices.iter().map(|v| v.position).collect();
    let indices = mesh
        .indices
        .get_mut(range.start as usize..range.end as usize)?;
    // meshoptimizer reads every index as a vertex unchecked.
    if indices.len() % 3 != 0 || indices.iter().any(|&i| i as usize >= positions.len()) {
        return None;
    }
    let before = meshopt::analyze_overdraw_decoder(indices, &positions).overdraw;
    let mut ordered = meshopt::optimize_vertex_cache(indices, positions.len());
    meshopt::optimize_overdraw_in_place_decoder(&mut ordered, &positions, VERTEX_CACHE_SLACK);
    let after = meshopt::analyze_overdraw_decoder(&ordered, &positions).overdraw;
    let kept = after <= keep_at_most * before;
    if kept {
        indices.copy_from_slice(&ordered);
    }
    Some(Reordered {
        overdraw_before: before,
        overdraw_after: after,
        kept,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Vertex;
    use glam::Vec3;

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
        let done = order_for_overdraw(&mut two, 36..72, f32::INFINITY).expect("whole triangles");
        assert!(done.kept);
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
        assert_eq!(order_for_overdraw(&mut broken, 36..72, f32::INFINITY), None);
        assert_eq!(broken, kept);
        // A closed cube has no overdraw to cut: a ratio below 1 keeps the file's order.
        let mut cube = cube();
        let file = cube.clone();
        let done = order_for_overdraw(&mut cube, 0..36, OVERDRAW_KEPT_AT_MOST).expect("whole");
        assert!(
            !done.kept && done.overdraw_after >= done.overdraw_before * 0.99,
            "{done:?}"
        );
        assert_eq!(cube, file);
    }
}
