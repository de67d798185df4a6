//! Triangle meshes as the GPU draws them: welded vertices with MikkTSpace tangents.
//!
//! Meshes are built from unwelded triangles ("corners"): MikkTSpace must see the mesh before
//! any index welding (mikktspace.h), so normals are made first, tangents second, and identical
//! vertices are merged into an index list last.

use std::collections::HashMap;

use glam::{BVec3, DVec3, Vec3};

use super::material::UvSet;

mod capped;
mod closed;
mod order;
mod seams;
mod shape;
mod tangents;

pub(crate) use closed::ClosedPieces;
pub use order::{order_for_overdraw, Reordered, OVERDRAW_KEPT_AT_MOST};

use shape::Welded;
use tangents::{repair_normals, smooth_normals, tangents};

/// One vertex as the vertex shader reads it (56 bytes, interleaved).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Vertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
    /// Texture coordinate in OBJ convention: v = 0 is the bottom row of the image.
    pub uv: [f32; 2],
    /// MikkTSpace tangent; w = ±1 is the handedness: bitangent = w · cross(normal, tangent).
    pub tangent: [f32; 4],
    /// A second texture coordinate set (glTF's TEXCOORD_1), same convention as `uv`; a
    /// material picks per texture which set it reads ([`crate::scene::UvSet`]).
    pub uv1: [f32; 2],
}

/// Which way round a closed mesh's triangles run, seen from outside (right-handed, as OBJ and
/// glTF define their outward faces: counter-clockwise).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Winding {
    CounterClockwise,
    Clockwise,
}

impl Winding {
    /// The other way round: the winding of the same triangles turned over.
    pub(crate) fn reversed(self) -> Self {
        match self {
            Winding::CounterClockwise => Winding::Clockwise,
            Winding::Clockwise => Winding::CounterClockwise,
        }
    }
}

/// The eight corners of the box with bounds (`lo`, `hi`), in f64: corner k takes the high
/// x, y and z where bits 0, 1 and 2 of k are set.
pub(crate) fn bounds_corners((lo, hi): (DVec3, DVec3)) -> [DVec3; 8] {
    std::array::from_fn(|k| DVec3::select(BVec3::new(k & 1 == 0, k & 2 == 0, k & 4 == 0), lo, hi))
}

/// An indexed triangle mesh.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    pub vertices: Vec<Vertex>,
    pub indices: Vec<u32>,
}

/// Unwelded triangles: each run of three entries is one triangle.
#[derive(Clone, Debug, Default)]
pub struct Triangles {
    pub positions: Vec<[f32; 3]>,
    /// Per-corner normals; `None` means "generate smooth normals".
    pub normals: Option<Vec<[f32; 3]>>,
    pub uvs: Vec<[f32; 2]>,
}

impl Triangles {
    /// Two triangles covering `[x0, x1] × [y0, y1]` at z = 0, facing +Z, with a UV per corner in the
    /// order (x0,y0), (x1,y0), (x1,y1), (x0,y1).
    pub fn quad(x0: f32, x1: f32, y0: f32, y1: f32, uvs: [[f32; 2]; 4]) -> Triangles {
        let corners = [[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]];
        let order = [0, 1, 2, 0, 2, 3];
        Triangles {
            positions: order.iter().map(|&i| corners[i]).collect(),
            normals: Some(vec![[0.0, 0.0, 1.0]; 6]),
            uvs: order.iter().map(|&i| uvs[i]).collect(),
        }
    }
}

impl Mesh {
    /// Builds a mesh: smooth normals where none are given (or where a given one has no length),
    /// MikkTSpace tangents, then welding.
    ///
    /// `triangles.positions.len()` must be a multiple of 3 and every array the same length.
    pub fn from_triangles(triangles: &Triangles) -> Mesh {
        let corner_count = triangles.positions.len() / 3 * 3;
        let positions = &triangles.positions[..corner_count];
        let normals = match &triangles.normals {
            Some(normals) if normals.len() >= corner_count => normals[..corner_count].to_vec(),
            _ => smooth_normals(positions),
        };
        let uvs: Vec<[f32; 2]> = (0..corner_count)
            .map(|i| triangles.uvs.get(i).copied().unwrap_or([0.0, 0.0]))
            .collect();
        Mesh::from_corners(
            positions,
            normals,
            (&uvs, &vec![[0.0; 2]; corner_count]),
            UvSet::First,
        )
    }

    /// Builds a mesh from unwelded triangles with normals and both UV sets given (each slice
    /// one entry per corner): MikkTSpace tangents from the `tangent_set` coordinates (those
    /// of the normal map, as glTF says), then welding. Normals without length are repaired.
    pub(crate) fn from_corners(
        positions: &[[f32; 3]],
        mut normals: Vec<[f32; 3]>,
        (uvs, uvs1): (&[[f32; 2]], &[[f32; 2]]),
        tangent_set: UvSet,
    ) -> Mesh {
        repair_normals(positions, &mut normals);
        let tangent_uvs = match tangent_set {
            UvSet::First => uvs,
            UvSet::Second => uvs1,
        };
        let tangents = tangents(positions, &normals, tangent_uvs);
        let corners = (0..positions.len()).map(|i| Vertex {
            position: positions[i],
            normal: normals[i],
            uv: uvs[i],
            tangent: tangents[i],
            uv1: uvs1[i],
        });
        weld(corners)
    }

    /// Builds a mesh from indexed vertices (normals and uvs used, tangents regenerated).
    pub fn from_indexed(vertices: &[Vertex], indices: &[u32]) -> Mesh {
        let corner = |i: &u32| vertices[*i as usize];
        let triangles = Triangles {
            positions: indices.iter().map(|i| corner(i).position).collect(),
            normals: Some(indices.iter().map(|i| corner(i).normal).collect()),
            uvs: indices.iter().map(|i| corner(i).uv).collect(),
        };
        Mesh::from_triangles(&triangles)
    }

    /// The number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.indices.len() / 3
    }

    /// How the mesh faces outward, when it is closed and consistently wound: every edge
    /// (between positions, so that vertices split at seams count as one) is shared by
    /// exactly two triangles that run along it in opposite directions (triangles with two
    /// corners at one position, which cover nothing, are left out), and every piece (its
    /// triangles joined along edges) encloses a volume on the same side. Then, seen from
    /// outside, every back face is hidden behind a front face and need not be drawn. `None`
    /// for an open, non-manifold or inconsistently wound mesh, one of zero volume, or one
    /// with pieces wound opposite ways (a part turned inside out), which must be drawn
    /// double-sided.
    pub fn closed_winding(&self) -> Option<Winding> {
        let welded = self.welded()?;
        let count = (self.indices.len() / 3) as u32;
        let pieces = ClosedPieces::new(&welded, count);
        pieces.closed(0..count).map(|(winding, _)| winding)
    }

    /// Whether the mesh is a closed convex surface: closed and consistently wound
    /// ([`Mesh::closed_winding`]), in one piece, bent outward (or flat)
    /// at every edge, and wound once around every vertex. Seen from outside with its inward
    /// faces culled, no two of its triangles then cover the same pixel, so it needs no depth
    /// test. Local checks suffice: a closed surface convex at every edge and every vertex is
    /// the boundary of a convex body (van Heijenoort, 1952); a vertex whose faces wind round
    /// it twice (convex edges, but the surface crossing itself) is the case the edge test
    /// alone misses. An edge may bend inward by 1e-6 of the mesh's size (flat faces split
    /// into triangles round to either side); the faces either side of such an edge overlap
    /// by at most that much.
    pub fn is_convex(&self) -> bool {
        self.closed_shape().1
    }

    /// The mesh's closed pieces ([`ClosedPieces`], which give [`Mesh::closed_winding`] for
    /// the whole mesh) and [`Mesh::is_convex`], from one welding of the positions.
    pub(crate) fn closed_shape(&self) -> (ClosedPieces, bool) {
        let Some(welded) = self.welded() else {
            return (ClosedPieces::default(), false);
        };
        let count = (self.indices.len() / 3) as u32;
        let pieces = ClosedPieces::new(&welded, count);
        let (low, high) = self.bounds();
        let tolerance = 1e-6 * f64::from((high - low).length());
        let convex = pieces
            .closed(0..count)
            .is_some_and(|(winding, _)| welded.is_convex(winding, tolerance));
        (pieces, convex)
    }

    /// The triangles as corners of welded positions; `None` if an index is out of range.
    /// A triangle with two corners at one position (a UV sphere's pole, a collapsed edge) is
    /// left out: it covers nothing, and the edge it runs along twice (once each way) would
    /// otherwise make a closed surface look open.
    fn welded(&self) -> Option<Welded> {
        let mut ids: HashMap<[u32; 3], u32> = HashMap::new();
        let mut points = Vec::new();
        let mut corners = Vec::with_capacity(self.indices.len() / 3);
        let mut triangles = Vec::with_capacity(self.indices.len() / 3);
        for (t, triangle) in self.indices.chunks_exact(3).enumerate() {
            let mut keys = [[0u32; 3]; 3];
            let mut positions = [[0f32; 3]; 3];
            for k in 0..3 {
                positions[k] = self.vertices.get(triangle[k] as usize)?.position;
                keys[k] = position_key(&positions[k]);
            }
            if keys[0] == keys[1] || keys[1] == keys[2] || keys[0] == keys[2] {
                continue;
            }
            let corner = std::array::from_fn(|k| {
                *ids.entry(keys[k]).or_insert_with(|| {
                    points.push(glam::DVec3::from(positions[k].map(f64::from)));
                    (points.len() - 1) as u32
                })
            });
            corners.push(corner);
            triangles.push(t as u32);
        }
        Some(Welded {
            corners,
            points,
            triangles,
        })
    }

    /// Axis-aligned bounds (min, max); both zero for an empty mesh.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let mut points = self.vertices.iter().map(|v| Vec3::from(v.position));
        let Some(first) = points.next() else {
            return (Vec3::ZERO, Vec3::ZERO);
        };
        points.fold((first, first), |(lo, hi), p| (lo.min(p), hi.max(p)))
    }
}

/// A position as a welding key: its bits, with -0.0 folded into 0.0.
fn position_key(p: &[f32; 3]) -> [u32; 3] {
    p.map(|c| (c + 0.0).to_bits())
}

/// Merges bit-identical vertices into an index list, keeping first-seen order.
fn weld(corners: impl Iterator<Item = Vertex>) -> Mesh {
    let mut mesh = Mesh::default();
    let mut seen: HashMap<[u32; 14], u32> = HashMap::new();
    for vertex in corners {
        let mut key = [0u32; 14];
        let fields = vertex
            .position
            .iter()
            .chain(&vertex.normal)
            .chain(&vertex.uv)
            .chain(&vertex.tangent)
            .chain(&vertex.uv1);
        for (slot, value) in key.iter_mut().zip(fields) {
            *slot = (value + 0.0).to_bits(); // + 0.0 folds -0.0 into 0.0
        }
        let index = *seen.entry(key).or_insert_with(|| {
            mesh.vertices.push(vertex);
            (mesh.vertices.len() - 1) as u32
        });
        mesh.indices.push(index);
    }
    mesh
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_box_has_eight_corners_each_picking_low_or_high_per_axis() {
        let (lo, hi) = (DVec3::new(-1.0, 0.0, 2.0), DVec3::new(1.0, 3.0, 5.0));
        let corners = bounds_corners((lo, hi));
        for (k, corner) in corners.iter().enumerate() {
            let pick = |bit: usize, a: f64, b: f64| if k & bit == 0 { a } else { b };
            let expected = DVec3::new(
                pick(1, lo.x, hi.x),
                pick(2, lo.y, hi.y),
                pick(4, lo.z, hi.z),
            );
            assert_eq!(*corner, expected, "corner {k}");
        }
    }

    #[test]
    fn closed_meshes_know_their_outward_winding_and_open_ones_are_double_sided() {
        let cube = crate::scene::default_scene().expect("default scene").mesh;
        assert_eq!(cube.closed_winding(), Some(Winding::CounterClockwise));
        let mut flipped = cube.clone();
        for triangle in flipped.indices.chunks_exact_mut(3) {
            triangle.swap(1, 2);
        }
        assert_eq!(flipped.closed_winding(), Some(Winding::Clockwise));
        let mut open = cube.clone();
        open.indices.truncate(open.indices.len() - 3);
        assert_eq!(open.closed_winding(), None, "a missing triangle opens it");
        // A triangle with two corners at one position (a pole, a collapsed edge) covers
        // nothing: the cube with one stays closed and convex.
        let mut collapsed = cube.clone();
        let [a, b] = [collapsed.indices[0], collapsed.indices[1]];
        collapsed.indices.extend([a, a, b]);
        assert_eq!(collapsed.closed_winding(), Some(Winding::CounterClockwise));
        assert!(collapsed.is_convex());
        let mut inconsistent = cube;
        inconsistent.indices.swap(1, 2);
        assert_eq!(
            inconsistent.closed_winding(),
            None,
            "one triangle wound the other way"
        );
    }

    /// The default cube and a half-size copy beside it, wound the same way or turned inside
    /// out (its triangles reversed, as a mirrored part exported without flipping them).
    fn two_cubes(second_inside_out: bool) -> Mesh {
        let cube = crate::scene::default_scene().expect("default scene").mesh;
        let mut two = cube.clone();
        let offset = two.vertices.len() as u32;
        two.vertices.extend(cube.vertices.iter().map(|v| Vertex {
            position: [
                v.position[0] * 0.5 + 2.0,
                v.position[1] * 0.5,
                v.position[2] * 0.5,
            ],
            ..*v
        }));
        for t in cube.indices.chunks_exact(3) {
            let t = match second_inside_out {
                false => [t[0], t[1], t[2]],
                true => [t[0], t[2], t[1]],
            };
            two.indices.extend(t.map(|i| i + offset));
        }
        two
    }

    #[test]
    fn closed_pieces_are_found_by_range_and_pieces_wound_both_ways_are_not_closed() {
        let one = (crate::scene::default_scene()
            .expect("default scene")
            .mesh
            .indices
            .len()
            / 3) as u32;
        let same = two_cubes(false);
        let (pieces, convex) = same.closed_shape();
        assert!(!convex, "two pieces");
        assert_eq!(same.closed_winding(), Some(Winding::CounterClockwise));
        let winding =
            |pieces: &ClosedPieces, r: std::ops::Range<u32>| pieces.closed(r).map(|c| c.0);
        assert_eq!(winding(&pieces, 0..one), Some(Winding::CounterClockwise));
        assert_eq!(
            winding(&pieces, one..2 * one),
            Some(Winding::CounterClockwise)
        );
        assert_eq!(winding(&pieces, 0..one / 2), None, "half a cube is open");
        assert_eq!(winding(&pieces, 2..one + 2), None, "parts of two cubes");
        let (_, bounds) = pieces.closed(one..2 * one).expect("the second cube");
        assert!(
            bounds.0.x >= 1.0,
            "the second cube's own bounds: {bounds:?}"
        );
        // One piece inside out: its faces seen from outside are its back faces, so culling
        // the whole mesh one way would cull the near side of one cube or the other.
        let mixed = two_cubes(true);
        let (pieces, _) = mixed.closed_shape();
        assert_eq!(mixed.closed_winding(), None);
        assert_eq!(winding(&pieces, 0..one), Some(Winding::CounterClockwise));
        assert_eq!(winding(&pieces, one..2 * one), Some(Winding::Clockwise));
    }

    /// Copies of the default cube in a row, one per entry; each `true` one missing a triangle.
    fn cubes(open: &[bool]) -> Mesh {
        let cube = crate::scene::default_scene().expect("default scene").mesh;
        let mut row = Mesh {
            vertices: Vec::new(),
            indices: Vec::new(),
        };
        for (k, &open) in open.iter().enumerate() {
            let offset = row.vertices.len() as u32;
            row.vertices.extend(cube.vertices.iter().map(|v| Vertex {
                position: [v.position[0] + 3.0 * k as f32, v.position[1], v.position[2]],
                ..*v
            }));
            let keep = cube.indices.len() - if open { 3 } else { 0 };
            row.indices
                .extend(cube.indices[..keep].iter().map(|i| i + offset));
        }
        row
    }

    #[test]
    fn an_open_mesh_splits_into_its_closed_parts_of_enough_triangles() {
        use super::closed::{Part, MIN_CULLED_PART};
        // 12 closed cubes (144 triangles, a part), an open one (11), 11 closed (132, a part).
        let layout: Vec<bool> = (0..24).map(|k| k == 12).collect();
        let (pieces, _) = cubes(&layout).closed_shape();
        let kinds = |parts: Vec<Part>| -> Vec<(std::ops::Range<u32>, bool)> {
            parts
                .into_iter()
                .map(|p| (p.triangles, p.closed.is_some()))
                .collect()
        };
        const { assert!(132 >= MIN_CULLED_PART && 120 < MIN_CULLED_PART) };
        assert_eq!(
            kinds(pieces.parts(0..287)),
            vec![(0..144, true), (144..155, false), (155..287, true)]
        );
        let (_, bounds) = pieces.parts(0..287)[2].closed.expect("closed");
        assert!(
            bounds.0.x > 3.0 * 12.0,
            "the last part's own bounds: {bounds:?}"
        );
        // A range cutting into a part at a cube's edge: the whole cubes left are a part
        // where there are enough of them (132 are, 120 are not: merged with the open part).
        assert_eq!(
            kinds(pieces.parts(12..287)),
            vec![(12..144, true), (144..155, false), (155..287, true)]
        );
        assert_eq!(
            kinds(pieces.parts(24..287)),
            vec![(24..155, false), (155..287, true)]
        );
        assert_eq!(
            kinds(pieces.parts(0..275)),
            vec![(0..144, true), (144..275, false)]
        );
        assert_eq!(
            kinds(pieces.parts(5..150)),
            vec![(5..150, false)],
            "cut into a cube: not whole pieces"
        );
        assert!(pieces.parts(7..7).is_empty());
        let small: Vec<bool> = (0..21).map(|k| k == 10).collect();
        let (pieces, _) = cubes(&small).closed_shape();
        assert_eq!(kinds(pieces.parts(0..251)), vec![(0..251, false)]);
    }

    fn quad(mirror_u: bool) -> Triangles {
        let u = |x: f32| if mirror_u { 1.0 - x } else { x };
        let positions = vec![
            [0., 0., 0.],
            [1., 0., 0.],
            [1., 1., 0.],
            [0., 0., 0.],
            [1., 1., 0.],
            [0., 1., 0.],
        ];
        let uvs = positions
            .iter()
            .map(|p: &[f32; 3]| [u(p[0]), p[1]])
            .collect();
        Triangles {
            positions,
            normals: None,
            uvs,
        }
    }

    #[test]
    fn tangents_follow_u_and_mirroring_flips_handedness() {
        let plain = Mesh::from_triangles(&quad(false));
        let mirrored = Mesh::from_triangles(&quad(true));
        for v in &plain.vertices {
            assert!(
                (Vec3::from_slice(&v.tangent) - Vec3::X).length() < 1e-5,
                "{v:?}"
            );
            assert_eq!(v.tangent[3], 1.0);
            assert_eq!(v.normal, [0.0, 0.0, 1.0]);
        }
        for v in &mirrored.vertices {
            assert!(
                (Vec3::from_slice(&v.tangent) + Vec3::X).length() < 1e-5,
                "{v:?}"
            );
            assert_eq!(v.tangent[3], -1.0);
        }
        assert_eq!(plain.vertices.len(), 4, "shared corners are welded");
        assert_eq!(plain.indices.len(), 6);
    }

    #[test]
    fn degenerate_uvs_and_normals_stay_finite() {
        let triangles = Triangles {
            positions: vec![
                [0., 0., 0.],
                [1., 0., 0.],
                [0., 1., 0.],
                [0., 0., 0.],
                [0., 0., 0.],
                [0., 0., 0.],
            ],
            normals: Some(vec![
                [0.0; 3],
                [f32::NAN, 0., 0.],
                [0., 0., 2.],
                [0.0; 3],
                [0.0; 3],
                [0.0; 3],
            ]),
            uvs: vec![[0.5, 0.5]; 6],
        };
        let mesh = Mesh::from_triangles(&triangles);
        for v in &mesh.vertices {
            let n = Vec3::from(v.normal);
            assert!((n.length() - 1.0).abs() < 1e-5, "{v:?}");
            assert!(v.tangent.iter().all(|c| c.is_finite()), "{v:?}");
            assert!(
                (Vec3::from_slice(&v.tangent).length() - 1.0).abs() < 1e-3,
                "{v:?}"
            );
        }
    }

    #[test]
    fn smooth_normals_average_across_uv_seams() {
        // Two faces of a roof sharing an edge, with different UVs on each side of the edge.
        let positions = vec![
            [0., 0., 0.],
            [1., 0., 1.],
            [0., 1., 0.],
            [0., 1., 0.],
            [1., 0., 1.],
            [0., 1., 1.],
        ];
        let mut positions2 = positions.clone();
        positions2[3..].copy_from_slice(&[[0., 1., 0.], [-1., 0., 1.], [0., 0., 0.]]);
        let uvs = vec![
            [0., 0.],
            [1., 0.],
            [0., 1.],
            [0.5, 0.5],
            [0.7, 0.2],
            [0.1, 0.9],
        ];
        // The faces' normals are (-1, 0, 1) and (1, 0, 1), of equal area: the shared edge's
        // smooth normal is their average, +Z, on both sides of the UV seam.
        let mesh = Mesh::from_triangles(&Triangles {
            positions: positions2,
            normals: None,
            uvs,
        });
        let on_edge: Vec<&Vertex> = mesh
            .vertices
            .iter()
            .filter(|v| v.position == [0., 0., 0.])
            .collect();
        assert_eq!(on_edge.len(), 2, "one vertex per side of the seam");
        assert_ne!(on_edge[0].uv, on_edge[1].uv);
        for vertex in on_edge {
            let n = Vec3::from(vertex.normal);
            assert!(
                (n - Vec3::Z).length() < 1e-6,
                "normal {n} is not the average"
            );
        }
    }
}
