//! Normals and tangents for unwelded corners: smooth normals shared across UV seams, repairs
//! of unusable ones, and MikkTSpace tangents.

use std::collections::HashMap;

use glam::Vec3;

use super::position_key;

/// Area-weighted vertex normals, shared between corners at the same position, so that a mesh
/// split at UV seams still shades smoothly across them.
pub(super) fn smooth_normals(positions: &[[f32; 3]]) -> Vec<[f32; 3]> {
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
pub(super) fn repair_normals(positions: &[[f32; 3]], normals: &mut [[f32; 3]]) {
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
pub(super) fn tangents(
    positions: &[[f32; 3]],
    normals: &[[f32; 3]],
    uvs: &[[f32; 2]],
) -> Vec<[f32; 4]> {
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
