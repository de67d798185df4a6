//! A piece's surface made ready for the capped-body test (capped.rs): its triangles turned
//! to one orientation, T-junctions along its openings zipped, and its openings found as
//! loops. Real files need the first two: a part modelled facing in, or two parts whose edges
//! are cut at different points where they meet (a wall of 16 cells on a floor of 8).

use std::collections::{HashMap, HashSet};

use glam::DVec3;

/// The most points on a piece's openings for which [`zip`] looks for T-junctions (it
/// compares each opening edge with each such point).
const MOST_ZIPPED_POINTS: usize = 4096;

/// Closes the T-junctions of a piece's openings: where two parts of a surface meet with
/// their edges cut at different points (a wall of 16 cells on a floor of 8), the seam is a
/// crack of no area, each side an opening. Each triangle with opening points on its opening
/// edges (within `tolerance`) is cut into a fan from its centroid (added to `points`) through
/// them, so that the two sides' edges meet one to one. The edges split, each as its points in
/// order; `None` where the openings have more than [`MOST_ZIPPED_POINTS`] points.
pub(super) fn zip(
    corners: &mut Vec<[u32; 3]>,
    points: &mut Vec<DVec3>,
    tolerance: f64,
) -> Option<Vec<Vec<u32>>> {
    let mut along: HashMap<(u32, u32), (usize, usize)> = HashMap::with_capacity(3 * corners.len());
    for (t, c) in corners.iter().enumerate() {
        for k in 0..3 {
            along.insert((c[k], c[(k + 1) % 3]), (t, k));
        }
    }
    let mut open: Vec<(u32, u32)> = along
        .keys()
        .filter(|&&(a, b)| !along.contains_key(&(b, a)))
        .copied()
        .collect();
    open.sort_unstable();
    let mut on_openings: Vec<u32> = open.iter().flat_map(|&(a, b)| [a, b]).collect();
    on_openings.sort_unstable();
    on_openings.dedup();
    if on_openings.len() > MOST_ZIPPED_POINTS {
        return None;
    }
    // Per triangle cut, the points on each of its edges, in order from the edge's start.
    let mut cut: HashMap<usize, [Vec<u32>; 3]> = HashMap::new();
    let mut slits = Vec::new();
    for (a, b) in open {
        let (pa, pb) = (points[a as usize], points[b as usize]);
        let edge = pb - pa;
        let mut inside: Vec<(f64, u32)> = on_openings
            .iter()
            .filter(|&&p| p != a && p != b)
            .filter_map(|&p| {
                let offset = points[p as usize] - pa;
                let t = offset.dot(edge) / edge.length_squared();
                let off_line = (offset - t * edge).length();
                (t > 0.0 && t < 1.0 && off_line <= tolerance).then_some((t, p))
            })
            .collect();
        if inside.is_empty() {
            continue;
        }
        inside.sort_by(|x, y| x.0.total_cmp(&y.0));
        let inner: Vec<u32> = inside.iter().map(|&(_, p)| p).collect();
        slits.push([vec![a], inner.clone(), vec![b]].concat());
        let (t, k) = along[&(a, b)];
        cut.entry(t).or_default()[k] = inner;
    }
    let mut cut: Vec<_> = cut.into_iter().collect();
    cut.sort_unstable_by_key(|(t, _)| *t);
    for (t, edges) in cut {
        let c = corners[t];
        let outline: Vec<u32> = (0..3)
            .flat_map(|k| std::iter::once(c[k]).chain(edges[k].iter().copied()))
            .collect();
        let centroid = points.len() as u32;
        points.push(c.iter().map(|&i| points[i as usize]).sum::<DVec3>() / 3.0);
        let mut fan =
            (0..outline.len()).map(|k| [centroid, outline[k], outline[(k + 1) % outline.len()]]);
        corners[t] = fan.next()?;
        corners.extend(fan);
    }
    Some(slits)
}

/// A piece's triangles (point indices) turned, where needed, so that each edge two of them
/// share is run once each way, and which were turned: `None` where no such turning exists (an
/// edge of three triangles or more, or a one-sided surface). The first triangle keeps its
/// winding.
pub(super) fn oriented(mut corners: Vec<[u32; 3]>) -> Option<(Vec<[u32; 3]>, Vec<bool>)> {
    // The (at most two) triangles along each undirected edge; NONE for none.
    const NONE: u32 = u32::MAX;
    let mut by_edge: HashMap<(u32, u32), [u32; 2]> = HashMap::with_capacity(3 * corners.len());
    for (t, c) in corners.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (c[k], c[(k + 1) % 3]);
            let sharing = by_edge.entry((a.min(b), a.max(b))).or_insert([NONE; 2]);
            match sharing {
                [NONE, _] => sharing[0] = t as u32,
                [_, NONE] => sharing[1] = t as u32,
                _ => return None,
            }
        }
    }
    let runs = |c: &[u32; 3], (a, b): (u32, u32)| (0..3).any(|k| (c[k], c[(k + 1) % 3]) == (a, b));
    let mut flipped: Vec<Option<bool>> = vec![None; corners.len()];
    for seed in 0..corners.len() {
        if flipped[seed].is_some() {
            continue;
        }
        flipped[seed] = Some(false);
        let mut stack = vec![seed];
        while let Some(t) = stack.pop() {
            let (c, flip) = (corners[t], flipped[t] == Some(true));
            for k in 0..3 {
                // The edge as t runs it once turned; a neighbour must run it the other way.
                let (a, b) = match flip {
                    false => (c[k], c[(k + 1) % 3]),
                    true => (c[(k + 1) % 3], c[k]),
                };
                for &u in &by_edge[&(a.min(b), a.max(b))] {
                    let u = u as usize;
                    if u == t || u == NONE as usize {
                        continue;
                    }
                    let turn = runs(&corners[u], (a, b));
                    match flipped[u] {
                        None => {
                            flipped[u] = Some(turn);
                            stack.push(u);
                        }
                        Some(was) if was != turn => return None,
                        Some(_) => {}
                    }
                }
            }
        }
    }
    let flipped: Vec<bool> = flipped.into_iter().map(|f| f == Some(true)).collect();
    for (c, &flip) in corners.iter_mut().zip(&flipped) {
        if flip {
            c.swap(1, 2);
        }
    }
    Some((corners, flipped))
}

/// The openings of a piece (triangles of point indices) as loops of points, each in the
/// direction its triangles run it; `None` unless every directed edge is run once, and every
/// point on an opening has one opening edge leaving it and one arriving (no two openings
/// meeting at a point).
pub(super) fn opening_loops(corners: &[[u32; 3]]) -> Option<Vec<Vec<u32>>> {
    let mut directed: HashSet<(u32, u32)> = HashSet::with_capacity(3 * corners.len());
    for c in corners {
        for k in 0..3 {
            if !directed.insert((c[k], c[(k + 1) % 3])) {
                return None;
            }
        }
    }
    // The openings' edges, each from a point to the next: one leaving each point.
    let mut next: HashMap<u32, u32> = HashMap::new();
    for &(a, b) in &directed {
        if !directed.contains(&(b, a)) && next.insert(a, b).is_some() {
            return None;
        }
    }
    let mut loops = Vec::new();
    let mut seen: HashSet<u32> = HashSet::with_capacity(next.len());
    let mut starts: Vec<u32> = next.keys().copied().collect();
    starts.sort_unstable();
    for start in starts {
        if !seen.insert(start) {
            continue;
        }
        let mut ring = vec![start];
        let mut at = *next.get(&start)?;
        while at != start {
            if !seen.insert(at) {
                return None;
            }
            ring.push(at);
            at = *next.get(&at)?;
        }
        loops.push(ring);
    }
    Some(loops)
}
