//! The low meshes: meshoptimizer's attribute-aware simplification of the high mesh to a ladder
//! of triangle budgets, with UV seams and mesh borders locked so that every UV island keeps
//! its outline and the bake's texels stay where the low mesh's UVs say.

use std::{collections::HashMap, fmt::Write as _};

use meshopt::{SimplifyOptions, VertexDataAdapter};

use crate::{
    error::{Error, Result},
    scene::Mesh,
};

/// What the simplifier works on: positions, normals and UVs welded (tangents play no part:
/// the low mesh gets its own MikkTSpace tangents when it is loaded).
#[derive(Clone, Debug, Default)]
pub struct Welded {
    /// x, y, z, nx, ny, nz, u, v per vertex.
    pub vertices: Vec<[f32; 8]>,
    pub indices: Vec<u32>,
    /// Vertices on a UV seam (their position is shared by a vertex with other UVs).
    pub locked: Vec<bool>,
}

/// One rung of the ladder.
#[derive(Clone, Debug)]
pub struct LowMesh {
    pub welded: Welded,
    /// The simplifier's error bound, summed over the chain of simplifications that made this
    /// mesh, in object units (a distance from the high surface).
    pub error: f32,
}

impl LowMesh {
    /// Triangles in the rung.
    pub fn triangle_count(&self) -> usize {
        self.welded.indices.len() / 3
    }

    /// The mesh as OBJ text (positions, UVs and normals, one material when `mtl` names one).
    /// f32 values print in their shortest form that parses back to the same bits, so that
    /// the mesh relief renders from the file is the mesh the bake was made against.
    pub fn obj_text(&self, header: &str, mtl: Option<(&str, &str)>) -> String {
        let w = &self.welded;
        let mut text = String::with_capacity(w.vertices.len() * 96 + w.indices.len() * 12);
        for line in header.lines() {
            let _ = writeln!(text, "# {}", line.replace(char::is_control, " "));
        }
        if let Some((library, material)) = mtl {
            let _ = writeln!(text, "mtllib {library}\nusemtl {material}");
        }
        for v in &w.vertices {
            let _ = writeln!(text, "v {} {} {}", v[0], v[1], v[2]);
        }
        for v in &w.vertices {
            let _ = writeln!(text, "vt {} {}", v[6], v[7]);
        }
        for v in &w.vertices {
            let _ = writeln!(text, "vn {} {} {}", v[3], v[4], v[5]);
        }
        for t in w.indices.chunks_exact(3) {
            let [a, b, c] = [t[0] + 1, t[1] + 1, t[2] + 1];
            let _ = writeln!(text, "f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}");
        }
        text
    }
}

/// Welds `mesh` by position, normal and UV, and marks the UV-seam vertices.
pub fn weld(mesh: &Mesh) -> Welded {
    let mut index_of: HashMap<[u32; 8], u32> = HashMap::new();
    let mut welded = Welded::default();
    let mut remap = Vec::with_capacity(mesh.vertices.len());
    for v in &mesh.vertices {
        let attributes = [
            v.position[0],
            v.position[1],
            v.position[2],
            v.normal[0],
            v.normal[1],
            v.normal[2],
            v.uv[0],
            v.uv[1],
        ];
        // + 0.0 makes −0 and +0 one key.
        let key = attributes.map(|c| (c + 0.0).to_bits());
        let next = welded.vertices.len() as u32;
        let index = *index_of.entry(key).or_insert_with(|| {
            welded.vertices.push(attributes);
            next
        });
        remap.push(index);
    }
    welded.indices = mesh.indices.iter().map(|&i| remap[i as usize]).collect();
    // A position with two or more UVs lies on a seam.
    let mut uv_at: HashMap<[u32; 3], ([u32; 2], bool)> = HashMap::new();
    for v in &welded.vertices {
        let position = [v[0], v[1], v[2]].map(|c| (c + 0.0).to_bits());
        let uv = [v[6], v[7]].map(|c| (c + 0.0).to_bits());
        let entry = uv_at.entry(position).or_insert((uv, false));
        if entry.0 != uv {
            entry.1 = true;
        }
    }
    welded.locked = welded
        .vertices
        .iter()
        .map(|v| uv_at[&[v[0], v[1], v[2]].map(|c| (c + 0.0).to_bits())].1)
        .collect();
    welded
}

/// How much a UV difference counts against a position error (meshoptimizer's advice: 10 to
/// 100 for UVs, about 1 for normals).
const UV_WEIGHT: f32 = 10.0;
const NORMAL_WEIGHT: f32 = 1.0;

/// Simplifies `welded` to about `target_triangles` (the simplifier may stop above it when the
/// locks allow no more), returning the new indices and the error bound in object units.
///
/// # Errors
/// Arrays out of step (a bug: meshopt reads them by the vertex count unchecked).
fn simplify_once(welded: &Welded, target_triangles: usize) -> Result<(Vec<u32>, f32)> {
    let bytes: &[u8] = bytemuck::cast_slice(&welded.vertices);
    let adapter = VertexDataAdapter::new(bytes, size_of::<[f32; 8]>(), 0)
        .map_err(|e| Error::Internal(format!("meshopt's vertex adapter: {e}")))?;
    // Normals and UVs, the attributes weighed beside the positions.
    let attributes: Vec<f32> = welded
        .vertices
        .iter()
        .flat_map(|v| v[3..8].to_vec())
        .collect();
    // meshopt 0.7 hands these to C by pointer and reads vertex-count entries of each: they
    // must be in step, or it reads past them.
    let count = welded.vertices.len();
    if welded.locked.len() != count
        || attributes.len() != 5 * count
        || welded.indices.iter().any(|&i| i as usize >= count)
    {
        return Err(Error::Internal("simplifier arrays out of step".into()));
    }
    let weights = [
        NORMAL_WEIGHT,
        NORMAL_WEIGHT,
        NORMAL_WEIGHT,
        UV_WEIGHT,
        UV_WEIGHT,
    ];
    let mut relative_error = 0.0f32;
    let indices = meshopt::simplify_with_attributes_and_locks(
        &welded.indices,
        &adapter,
        &attributes,
        &weights,
        5 * size_of::<f32>(),
        &welded.locked,
        target_triangles * 3,
        // No error limit: the ladder is set by triangle counts, and the error is measured.
        f32::MAX,
        SimplifyOptions::LockBorder,
        Some(&mut relative_error),
    );
    let scale = meshopt::simplify_scale(&adapter);
    Ok((indices, relative_error * scale))
}

/// Drops the vertices no triangle uses.
fn compact(welded: &Welded, indices: Vec<u32>) -> Welded {
    let mut remap = vec![u32::MAX; welded.vertices.len()];
    let mut out = Welded::default();
    out.indices = indices
        .into_iter()
        .map(|i| {
            let slot = &mut remap[i as usize];
            if *slot == u32::MAX {
                *slot = out.vertices.len() as u32;
                out.vertices.push(welded.vertices[i as usize]);
                out.locked.push(welded.locked[i as usize]);
            }
            *slot
        })
        .collect();
    out
}

/// The ladder: the high mesh itself, then halving budgets down to `min_triangles`, each
/// simplified from the last (the errors add). It stops early where the locks let the
/// simplifier remove no more than a tenth of a rung's triangles.
///
/// # Errors
/// As [`simplify_once`].
pub fn ladder(high: &Welded, min_triangles: usize) -> Result<Vec<LowMesh>> {
    let mut rungs = vec![LowMesh {
        welded: high.clone(),
        error: 0.0,
    }];
    while let Some(last) = rungs.last() {
        let current = last.triangle_count();
        let target = current / 2;
        if target < min_triangles {
            break;
        }
        let (indices, error) = simplify_once(&last.welded, target)?;
        let reached = indices.len() / 3;
        if reached == 0 || reached * 10 > current * 9 {
            break;
        }
        let rung = LowMesh {
            welded: compact(&last.welded, indices),
            error: last.error + error,
        };
        rungs.push(rung);
    }
    Ok(rungs)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::analytic::Surface;

    #[test]
    fn ladder_halves_and_keeps_the_border() {
        let high = weld(&Surface::Bumps.grid(64, false));
        assert_eq!(high.indices.len() / 3, 2 * 64 * 64);
        let rungs = ladder(&high, 300).expect("ladder");
        assert!(rungs.len() >= 4, "{} rungs", rungs.len());
        for pair in rungs.windows(2) {
            assert!(pair[1].triangle_count() < pair[0].triangle_count());
            assert!(pair[1].error >= pair[0].error);
        }
        // Borders locked: the square's corners and edge midpoints are still there.
        let last = &rungs[rungs.len() - 1].welded;
        for corner in [
            [-1.0f32, -1.0],
            [1.0, -1.0],
            [1.0, 1.0],
            [-1.0, 1.0],
            [0.0, -1.0],
        ] {
            assert!(
                last.vertices
                    .iter()
                    .any(|v| v[0] == corner[0] && v[1] == corner[1]),
                "border vertex {corner:?} lost"
            );
        }
    }

    #[test]
    fn seams_are_locked() {
        // Two quads side by side whose shared edge has different UVs on each side.
        let mut mesh = Mesh::from_triangles(&crate::scene::Triangles::quad(
            -1.0,
            0.0,
            0.0,
            1.0,
            [[0.0, 0.0], [0.5, 0.0], [0.5, 1.0], [0.0, 1.0]],
        ));
        let right = Mesh::from_triangles(&crate::scene::Triangles::quad(
            0.0,
            1.0,
            0.0,
            1.0,
            [[0.6, 0.0], [1.0, 0.0], [1.0, 1.0], [0.6, 1.0]],
        ));
        let base = mesh.vertices.len() as u32;
        mesh.vertices.extend(right.vertices);
        mesh.indices.extend(right.indices.iter().map(|i| i + base));
        let welded = weld(&mesh);
        let seam: Vec<bool> = welded.vertices.iter().map(|v| v[0] == 0.0).collect();
        assert_eq!(welded.locked, seam);
    }

    #[test]
    fn obj_text_round_trips_bits() {
        let high = weld(&Surface::Bumps.grid(4, false));
        let low = LowMesh {
            welded: high.clone(),
            error: 0.0,
        };
        let text = low.obj_text("test", None);
        let loaded = crate::scene::load_obj_bytes(std::path::Path::new("low.obj"), text.as_bytes())
            .expect("own OBJ loads");
        let again = weld(&loaded.mesh);
        // Positions and UVs to the bit; normals as the loader renormalises them.
        let corners = |w: &Welded| -> Vec<[f32; 8]> {
            w.indices.iter().map(|&i| w.vertices[i as usize]).collect()
        };
        for (a, b) in corners(&again).iter().zip(&corners(&high)) {
            assert_eq!(
                [a[0], a[1], a[2], a[6], a[7]],
                [b[0], b[1], b[2], b[6], b[7]]
            );
            for k in 3..6 {
                assert!((a[k] - b[k]).abs() < 1e-6);
            }
        }
        assert_eq!(again.indices.len(), high.indices.len());
    }
}
