//! Triangle meshes as the GPU draws them: welded vertices with MikkTSpace tangents.
//!
//! Meshes are built from unwelded triangles ("corners"): MikkTSpace must see the mesh before
//! any index welding (mikktspace.h), so normals are made first, tangents second, and identical
//! vertices are merged into an index list last.

use std::collections::HashMap;

use glam::Vec3;

use super::material::UvSet;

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
    /// exactly two triangles that run along it in opposite directions, and no triangle is
    /// degenerate. Then, seen from outside, every back face is hidden behind a front face and
    /// need not be drawn. `None` for an open, non-manifold or inconsistently wound mesh (or
    /// one of zero volume), which must be drawn double-sided.
    pub fn closed_winding(&self) -> Option<Winding> {
        self.welded()?.closed_winding()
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

    /// [`Mesh::closed_winding`] and [`Mesh::is_convex`] from one welding of the positions.
    pub(crate) fn closed_shape(&self) -> (Option<Winding>, bool) {
        let Some(welded) = self.welded() else {
            return (None, false);
        };
        let winding = welded.closed_winding();
        let (low, high) = self.bounds();
        let tolerance = 1e-6 * f64::from((high - low).length());
        let convex = winding.is_some_and(|winding| welded.is_convex(winding, tolerance));
        (winding, convex)
    }

    /// The triangles as corners of welded positions; `None` if an index is out of range.
    fn welded(&self) -> Option<Welded> {
        let mut ids: HashMap<[u32; 3], u32> = HashMap::new();
        let mut points = Vec::new();
        let mut corners = Vec::with_capacity(self.indices.len() / 3);
        for triangle in self.indices.chunks_exact(3) {
            let mut corner = [0; 3];
            for (id, &index) in corner.iter_mut().zip(triangle) {
                let p = self.vertices.get(index as usize)?.position;
                *id = *ids.entry(position_key(&p)).or_insert_with(|| {
                    points.push(glam::DVec3::from(p.map(f64::from)));
                    (points.len() - 1) as u32
                });
            }
            corners.push(corner);
        }
        Some(Welded { corners, points })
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

/// A mesh's surface: its triangles as corners of positions welded by value (seams split
/// vertices, not the surface), in f64.
struct Welded {
    corners: Vec<[u32; 3]>,
    points: Vec<glam::DVec3>,
}

impl Welded {
    /// [`Mesh::closed_winding`].
    fn closed_winding(&self) -> Option<Winding> {
        // Per undirected edge, how often it is run along low→high and high→low.
        let mut edges: HashMap<(u32, u32), (u32, u32)> = HashMap::new();
        let mut volume = 0.0f64;
        for corners in &self.corners {
            if corners[0] == corners[1] || corners[1] == corners[2] || corners[0] == corners[2] {
                return None;
            }
            for k in 0..3 {
                let (a, b) = (corners[k], corners[(k + 1) % 3]);
                let count = edges.entry((a.min(b), a.max(b))).or_insert((0, 0));
                if a < b {
                    count.0 += 1;
                } else {
                    count.1 += 1;
                }
            }
            let [a, b, c] = corners.map(|i| self.points[i as usize]);
            volume += a.dot(b.cross(c));
        }
        // Closed and consistent: every edge run along once each way.
        if edges.is_empty() || edges.values().any(|&count| count != (1, 1)) {
            return None;
        }
        match volume {
            v if v > 0.0 => Some(Winding::CounterClockwise),
            v if v < 0.0 => Some(Winding::Clockwise),
            _ => None,
        }
    }

    /// [`Mesh::is_convex`] for a surface whose closed winding is `winding`; an edge may bend
    /// inward by `tolerance`.
    fn is_convex(&self, winding: Winding, tolerance: f64) -> bool {
        let (corners, points) = (&self.corners, &self.points);
        let outward = match winding {
            Winding::CounterClockwise => 1.0,
            Winding::Clockwise => -1.0,
        };
        // Outward unit normals; closed_winding refused degenerate triangles, but a sliver can
        // still have a zero cross product in f64: then no plane to test against.
        let mut normals = Vec::with_capacity(corners.len());
        for c in corners {
            let [a, b, c] = c.map(|i| points[i as usize]);
            let n = outward * (b - a).cross(c - a);
            if n.length_squared() == 0.0 {
                return false;
            }
            normals.push(n.normalize());
        }
        // Every edge: the far corner of the triangle across it lies behind (or on) this
        // triangle's plane. Each directed edge is run once (closed_winding checked).
        let mut across: HashMap<(u32, u32), u32> = HashMap::with_capacity(corners.len() * 3);
        for c in corners {
            for k in 0..3 {
                across.insert((c[k], c[(k + 1) % 3]), c[(k + 2) % 3]);
            }
        }
        for (t, c) in corners.iter().enumerate() {
            for k in 0..3 {
                let Some(&far) = across.get(&(c[(k + 1) % 3], c[k])) else {
                    return false;
                };
                let p = points[c[k] as usize];
                if normals[t].dot(points[far as usize] - p) > tolerance {
                    return false;
                }
            }
        }
        // One piece (two convex pieces pass every local test, and overlap on screen).
        let mut parent: Vec<u32> = (0..points.len() as u32).collect();
        fn root(parent: &mut [u32], mut i: u32) -> u32 {
            while parent[i as usize] != i {
                parent[i as usize] = parent[parent[i as usize] as usize];
                i = parent[i as usize];
            }
            i
        }
        for c in corners {
            for k in 1..3 {
                let (a, b) = (root(&mut parent, c[0]), root(&mut parent, c[k]));
                parent[a as usize] = b;
            }
        }
        let first = root(&mut parent, 0);
        if (0..points.len() as u32).any(|i| root(&mut parent, i) != first) {
            return false;
        }
        // Each vertex's triangles wind once round it: their corner angles, seen along the
        // vertex's normal, add up to one turn (two for a surface folded through itself).
        let mut vertex_normals = vec![glam::DVec3::ZERO; points.len()];
        for (t, c) in corners.iter().enumerate() {
            for &i in c {
                vertex_normals[i as usize] += normals[t];
            }
        }
        let mut turns = vec![0.0f64; points.len()];
        for c in corners {
            for k in 0..3 {
                let (v, next, previous) = (c[k], c[(k + 1) % 3], c[(k + 2) % 3]);
                let n = vertex_normals[v as usize].normalize_or_zero();
                let flat = |i: u32| {
                    let d = points[i as usize] - points[v as usize];
                    d - n * n.dot(d)
                };
                let (a, b) = (flat(next), flat(previous));
                // Counter-clockwise about the outward normal, whichever way the mesh is wound.
                turns[v as usize] += outward * n.dot(a.cross(b)).atan2(a.dot(b));
            }
        }
        turns
            .iter()
            .all(|&turn| (turn - std::f64::consts::TAU).abs() < 0.5)
    }
}

/// A position as a welding key: its bits, with -0.0 folded into 0.0.
fn position_key(p: &[f32; 3]) -> [u32; 3] {
    p.map(|c| (c + 0.0).to_bits())
}

/// Area-weighted vertex normals, shared between corners at the same position, so that a mesh
/// split at UV seams still shades smoothly across them.
fn smooth_normals(positions: &[[f32; 3]]) -> Vec<[f32; 3]> {
    let key = position_key;
    let mut sums: HashMap<[u32; 3], Vec3> = HashMap::new();
    for triangle in positions.chunks_exact(3) {
        let face = face_normal_weighted(triangle);
        for p in triangle {
            *sums.entry(key(p)).or_insert(Vec3::ZERO) += face;
        }
    }
    positions
        .iter()
        .map(|p| sums[&key(p)].normalize_or_zero().to_array())
        .collect()
}

/// The face normal scaled by twice the triangle's area.
fn face_normal_weighted(triangle: &[[f32; 3]]) -> Vec3 {
    let [a, b, c] = [0, 1, 2].map(|i| Vec3::from(triangle[i]));
    (b - a).cross(c - a)
}

/// Replaces normals that are zero, not finite, or unnormalised: zero or NaN ones by the face
/// normal (or +Z for a zero-area face), others by their unit vector.
fn repair_normals(positions: &[[f32; 3]], normals: &mut [[f32; 3]]) {
    for (triangle, corner_normals) in positions.chunks_exact(3).zip(normals.chunks_exact_mut(3)) {
        let face = face_normal_weighted(triangle).normalize_or(Vec3::Z);
        for normal in corner_normals {
            *normal = Vec3::from(*normal).normalize_or(face).to_array();
        }
    }
}

/// MikkTSpace tangents for unwelded corners.
///
/// MikkTSpace's neighbour search is quadratic in the triangles sharing one edge (a profile of
/// 80,000 triangles on one edge spent 64% in its `get_edge`). Triangles on an edge shared by
/// more than two triangles (non-manifold, where "neighbour" means nothing anyway) get their
/// tangents alone, one triangle at a time; the manifold rest goes through MikkTSpace together,
/// so a manifold mesh's tangents are bit-for-bit what one call gives.
fn tangents(positions: &[[f32; 3]], normals: &[[f32; 3]], uvs: &[[f32; 2]]) -> Vec<[f32; 4]> {
    let triangle_count = positions.len() / 3;
    let key = position_key;
    let edge = |t: usize, e: usize| {
        let (a, b) = (
            key(&positions[3 * t + e]),
            key(&positions[3 * t + (e + 1) % 3]),
        );
        if a <= b {
            (a, b)
        } else {
            (b, a)
        }
    };
    let mut edge_counts: HashMap<([u32; 3], [u32; 3]), u32> = HashMap::new();
    for t in 0..triangle_count {
        for e in 0..3 {
            *edge_counts.entry(edge(t, e)).or_default() += 1;
        }
    }
    let manifold: Vec<bool> = (0..triangle_count)
        .map(|t| (0..3).all(|e| edge_counts[&edge(t, e)] <= 2))
        .collect();
    let mut tangents = vec![[1.0, 0.0, 0.0, 1.0]; positions.len()];
    let run = |triangles: &[usize], tangents: &mut [[f32; 4]]| {
        let corners: Vec<usize> = triangles
            .iter()
            .flat_map(|&t| [3 * t, 3 * t + 1, 3 * t + 2])
            .collect();
        let gather = |values: &[[f32; 3]]| corners.iter().map(|&i| values[i]).collect::<Vec<_>>();
        let (p, n) = (gather(positions), gather(normals));
        let uv: Vec<[f32; 2]> = corners.iter().map(|&i| uvs[i]).collect();
        let mut geometry = TangentGeometry {
            positions: &p,
            normals: &n,
            uvs: &uv,
            tangents: vec![[1.0, 0.0, 0.0, 1.0]; corners.len()],
        };
        // The error type has no variants: generation cannot fail.
        let _ = bevy_mikktspace::generate_tangents(&mut geometry);
        for (&corner, tangent) in corners.iter().zip(geometry.tangents) {
            tangents[corner] = tangent;
        }
    };
    let together: Vec<usize> = (0..triangle_count).filter(|&t| manifold[t]).collect();
    run(&together, &mut tangents);
    for t in (0..triangle_count).filter(|&t| !manifold[t]) {
        run(&[t], &mut tangents);
    }
    tangents
}

struct TangentGeometry<'a> {
    positions: &'a [[f32; 3]],
    normals: &'a [[f32; 3]],
    uvs: &'a [[f32; 2]],
    tangents: Vec<[f32; 4]>,
}

impl bevy_mikktspace::Geometry for TangentGeometry<'_> {
    fn num_faces(&self) -> usize {
        self.positions.len() / 3
    }
    fn num_vertices_of_face(&self, _face: usize) -> usize {
        3
    }
    fn position(&self, face: usize, vert: usize) -> [f32; 3] {
        self.positions[face * 3 + vert]
    }
    fn normal(&self, face: usize, vert: usize) -> [f32; 3] {
        self.normals[face * 3 + vert]
    }
    fn tex_coord(&self, face: usize, vert: usize) -> [f32; 2] {
        self.uvs[face * 3 + vert]
    }
    fn set_tangent(
        &mut self,
        tangent_space: Option<bevy_mikktspace::TangentSpace>,
        face: usize,
        vert: usize,
    ) {
        let index = face * 3 + vert;
        let normal = Vec3::from(self.normals[index]);
        let generated = tangent_space
            .map(|t| t.tangent_encoded())
            .filter(|t| t.iter().all(|c| c.is_finite()) && Vec3::from_slice(t).length() > 0.5);
        // Degenerate UVs everywhere around a vertex leave no tangent: any unit vector
        // perpendicular to the normal keeps the frame finite (the map then tilts arbitrarily,
        // but only where the UVs could not say which way is which).
        self.tangents[index] = generated.unwrap_or_else(|| {
            let t = normal.any_orthonormal_vector();
            [t.x, t.y, t.z, 1.0]
        });
    }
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
        let mut inconsistent = cube;
        inconsistent.indices.swap(1, 2);
        assert_eq!(
            inconsistent.closed_winding(),
            None,
            "one triangle wound the other way"
        );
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
