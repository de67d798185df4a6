//! A mesh's surface with its positions welded by value, and whether it is convex (whether it
//! is closed, and which way it is wound: closed.rs).

use std::collections::HashMap;

#[cfg(doc)]
use super::Mesh;
use super::Winding;

/// A mesh's surface: its triangles as corners of positions welded by value (seams split
/// vertices, not the surface), in f64.
pub(super) struct Welded {
    pub(super) corners: Vec<[u32; 3]>,
    pub(super) points: Vec<glam::DVec3>,
    /// Each entry of `corners`' triangle in the mesh's order (the welding leaves some out).
    pub(super) triangles: Vec<u32>,
}

impl Welded {
    /// [`Mesh::is_convex`] for a surface whose closed winding is `winding`; an edge may bend
    /// inward by `tolerance`.
    pub(super) fn is_convex(&self, winding: Winding, tolerance: f64) -> bool {
        let outward = match winding {
            Winding::CounterClockwise => 1.0,
            Winding::Clockwise => -1.0,
        };
        let Some(normals) = self.outward_normals(outward) else {
            return false;
        };
        self.bends_outward(&normals, tolerance)
            && self.is_one_piece()
            && self.winds_once(&normals, outward)
    }

    /// Outward unit normals; welding left out triangles with a repeated corner, but a sliver can
    /// still have a zero cross product in f64: then no plane to test against (`None`).
    fn outward_normals(&self, outward: f64) -> Option<Vec<glam::DVec3>> {
        let (corners, points) = (&self.corners, &self.points);
        let mut normals = Vec::with_capacity(corners.len());
        for c in corners {
            let [a, b, c] = c.map(|i| points[i as usize]);
            let n = outward * (b - a).cross(c - a);
            if n.length_squared() == 0.0 {
                return None;
            }
            normals.push(n.normalize());
        }
        Some(normals)
    }

    /// Every edge: the far corner of the triangle across it lies behind (or on) this
    /// triangle's plane, give or take `tolerance`. Each directed edge is run once
    /// (closed_winding checked: closed.rs).
    fn bends_outward(&self, normals: &[glam::DVec3], tolerance: f64) -> bool {
        let (corners, points) = (&self.corners, &self.points);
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
        true
    }

    /// One piece (two convex pieces pass every local test, and overlap on screen).
    fn is_one_piece(&self) -> bool {
        let (corners, points) = (&self.corners, &self.points);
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
        !(0..points.len() as u32).any(|i| root(&mut parent, i) != first)
    }

    /// Each vertex's triangles wind once round it: their corner angles, seen along the
    /// vertex's normal, add up to one turn (two for a surface folded through itself).
    fn winds_once(&self, normals: &[glam::DVec3], outward: f64) -> bool {
        let (corners, points) = (&self.corners, &self.points);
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
