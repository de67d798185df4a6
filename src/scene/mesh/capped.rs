//! Open pieces that are convex bodies once their openings are capped (a tube, a box without
//! a lid, a cup): seen from outside, such a piece's inward faces show only through an
//! opening. A ray from an eye outside a convex body enters it once, through a face turned
//! towards the eye; where that face is the piece's own (opaque, drawn), everything of the
//! piece behind it is hidden. So an inward face is hidden wherever no opening turned towards
//! the eye covers it on screen, and the renderer culls the inward faces of the piece's
//! triangles there, cluster by cluster.

use std::{
    collections::{HashMap, HashSet},
    ops::Range,
};

use glam::{DMat4, DVec3, Vec3};

use super::{shape::Welded, Winding};

/// Consecutive triangles culled or drawn both sides together: enough that the draw calls
/// stay few, few enough that the clusters near an opening do not take the whole piece.
const CLUSTER: u32 = 32;

/// The most clusters of a run (larger ones for a larger run): each is tested every frame.
const MOST_CLUSTERS: u32 = 512;

/// A run of whole pieces, each convex once capped: their openings and clusters.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct CappedRun {
    /// The capped bodies' outward winding (all the same).
    pub winding: Winding,
    /// The bounds (min, max) of the run's positions.
    pub bounds: (Vec3, Vec3),
    caps: Vec<Cap>,
    /// Consecutive triangles (positions in the mesh's order) and their bounds.
    clusters: Vec<(Range<u32>, (DVec3, DVec3))>,
}

/// One opening: the plane it lies in (outward unit normal) and its boundary's points.
#[derive(Clone, Debug, PartialEq)]
struct Cap {
    centre: DVec3,
    normal: DVec3,
    points: Vec<DVec3>,
}

impl CappedRun {
    /// The run's triangles in order, each range marked `true` where none of its inward faces
    /// can show: for an eye at `eye` (in the mesh's space) outside the run's bounds, with
    /// `clip` the mesh's model-view-projection and every point of the bounds in front of the
    /// near plane (`inward_faces` checks both). `margin`: how far (x, y, in normalised device
    /// coordinates) rasterisation may reach beyond a triangle's exact outline.
    pub(crate) fn hidden_inward(
        &self,
        eye: DVec3,
        clip: DMat4,
        margin: (f64, f64),
    ) -> Vec<(Range<u32>, bool)> {
        let screen = |points: &mut dyn Iterator<Item = DVec3>| {
            let mut bounds = (
                f64::INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NEG_INFINITY,
            );
            for p in points {
                let c = clip * p.extend(1.0);
                let (x, y) = (c.x / c.w, c.y / c.w);
                bounds = (
                    bounds.0.min(x),
                    bounds.1.min(y),
                    bounds.2.max(x),
                    bounds.3.max(y),
                );
            }
            (
                bounds.0 - margin.0,
                bounds.1 - margin.1,
                bounds.2 + margin.0,
                bounds.3 + margin.1,
            )
        };
        // An opening shows the inside only when the eye is on its outer side; one that lies
        // in a plane through the eye shows nothing, but is kept (rounding decides the side).
        let on_plane = -1e-9 * self.size();
        let openings: Vec<_> = self
            .caps
            .iter()
            .filter(|cap| (eye - cap.centre).dot(cap.normal) >= on_plane)
            .map(|cap| screen(&mut cap.points.iter().copied()))
            .collect();
        let mut out: Vec<(Range<u32>, bool)> = Vec::new();
        for (triangles, (lo, hi)) in &self.clusters {
            let corners = (0..8).map(|k| {
                let pick = |bit: u32, a: f64, b: f64| if k & bit == 0 { a } else { b };
                DVec3::new(
                    pick(1, lo.x, hi.x),
                    pick(2, lo.y, hi.y),
                    pick(4, lo.z, hi.z),
                )
            });
            let (x0, y0, x1, y1) = screen(&mut corners.into_iter());
            // NaN bounds (nothing finite to project) overlap nothing: never hidden then.
            let hidden = x0 <= x1
                && openings
                    .iter()
                    .all(|o| x1 < o.0 || o.2 < x0 || y1 < o.1 || o.3 < y0);
            match out.last_mut() {
                Some(last) if last.1 == hidden => last.0.end = triangles.end,
                _ => out.push((triangles.clone(), hidden)),
            }
        }
        out
    }

    fn size(&self) -> f64 {
        f64::from((self.bounds.1 - self.bounds.0).length())
    }
}

/// The run of triangles `triangles` (whole pieces; `entries` their slice of `welded`, whose
/// pieces are `piece_of`) as [`CappedRun`] when every piece is a convex body once its
/// openings are capped, all wound one way; `tolerance` as for [`Welded::is_convex`].
pub(super) fn capped_run(
    welded: &Welded,
    piece_of: &[u32],
    entries: Range<usize>,
    triangles: Range<u32>,
    bounds: (Vec3, Vec3),
    tolerance: f64,
) -> Option<CappedRun> {
    let mut by_piece: HashMap<u32, Vec<usize>> = HashMap::new();
    for e in entries.clone() {
        by_piece.entry(piece_of[e]).or_default().push(e);
    }
    let mut winding = None;
    let mut caps = Vec::new();
    for members in by_piece.values() {
        let (piece_winding, piece_caps) = capped_piece(welded, members, tolerance)?;
        if *winding.get_or_insert(piece_winding) != piece_winding {
            return None;
        }
        caps.extend(piece_caps);
    }
    let mut clusters: Vec<(Range<u32>, (DVec3, DVec3))> = Vec::new();
    let size = CLUSTER.max((triangles.end - triangles.start).div_ceil(MOST_CLUSTERS));
    let mut start = triangles.start;
    let mut e = entries.start;
    while start < triangles.end {
        let end = (start + size).min(triangles.end);
        let mut cluster = (DVec3::INFINITY, DVec3::NEG_INFINITY);
        while e < entries.end && welded.triangles[e] < end {
            for &corner in &welded.corners[e] {
                let p = welded.points[corner as usize];
                cluster = (cluster.0.min(p), cluster.1.max(p));
            }
            e += 1;
        }
        clusters.push((start..end, cluster));
        start = end;
    }
    Some(CappedRun {
        winding: winding?,
        bounds,
        caps,
        clusters,
    })
}

/// One piece (its entries in `welded`) capped: its winding and its openings, when it is
/// manifold (each edge run once each way, or once along an opening), its openings are
/// loops, and capped with a fan from each loop's centre it is a convex body.
fn capped_piece(welded: &Welded, members: &[usize], tolerance: f64) -> Option<(Winding, Vec<Cap>)> {
    // The piece on its own: its points numbered from 0.
    let mut local: HashMap<u32, u32> = HashMap::new();
    let mut points = Vec::new();
    let corners: Vec<[u32; 3]> = members
        .iter()
        .map(|&e| {
            welded.corners[e].map(|c| {
                *local.entry(c).or_insert_with(|| {
                    points.push(welded.points[c as usize]);
                    points.len() as u32 - 1
                })
            })
        })
        .collect();
    let loops = opening_loops(&corners)?;
    // Each opening capped by a fan from its centre, running its edges the other way.
    let mut capped = Welded {
        corners,
        points: points.clone(),
        triangles: Vec::new(),
    };
    let mut centres = Vec::with_capacity(loops.len());
    for ring in &loops {
        let centre = ring.iter().map(|&i| points[i as usize]).sum::<DVec3>() / ring.len() as f64;
        let c = capped.points.len() as u32;
        capped.points.push(centre);
        for k in 0..ring.len() {
            let (a, b) = (ring[k], ring[(k + 1) % ring.len()]);
            capped.corners.push([c, b, a]);
        }
        centres.push(centre);
    }
    let origin = capped.points[0];
    let volume: f64 = capped
        .corners
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| capped.points[i as usize] - origin);
            a.dot(b.cross(c))
        })
        .sum();
    let (winding, outward) = match volume {
        v if v > 0.0 => (Winding::CounterClockwise, 1.0),
        v if v < 0.0 => (Winding::Clockwise, -1.0),
        _ => return None,
    };
    if !capped.is_convex(winding, tolerance) {
        return None;
    }
    let caps = loops
        .iter()
        .zip(centres)
        .map(|(ring, centre)| {
            let at = |k: usize| points[ring[k % ring.len()] as usize] - centre;
            // Newell's normal of the cap's fan, which runs the loop backwards.
            let normal: DVec3 = (0..ring.len()).map(|k| at(k + 1).cross(at(k))).sum();
            Cap {
                centre,
                normal: outward * normal.normalize_or_zero(),
                points: ring.iter().map(|&i| points[i as usize]).collect(),
            }
        })
        .collect();
    Some((winding, caps))
}

/// The openings of a piece (triangles of point indices) as loops of points, each in the
/// direction its triangles run it; `None` unless every directed edge is run once, and every
/// point on an opening has one opening edge leaving it and one arriving (no two openings
/// meeting at a point).
fn opening_loops(corners: &[[u32; 3]]) -> Option<Vec<Vec<u32>>> {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// An open tube along y (radius 0.5, y from -1 to 1) of `segments` × `rows` quads, wound
    /// outward; `bend`: its top row's points pushed out along x (no longer convex).
    fn tube(segments: u32, rows: u32, bend: bool) -> Welded {
        let mut points = Vec::new();
        for row in 0..=rows {
            let y = -1.0 + 2.0 * f64::from(row) / f64::from(rows);
            for s in 0..segments {
                let a = std::f64::consts::TAU * f64::from(s) / f64::from(segments);
                let push = if bend && row == rows { 1.0 } else { 0.0 };
                points.push(DVec3::new(0.5 * a.cos() + push, y, 0.5 * a.sin()));
            }
        }
        let at = |row: u32, s: u32| row * segments + s % segments;
        let mut corners = Vec::new();
        for row in 0..rows {
            for s in 0..segments {
                let (a, b) = (at(row, s), at(row, s + 1));
                let (c, d) = (at(row + 1, s + 1), at(row + 1, s));
                corners.push([a, d, c]);
                corners.push([a, c, b]);
            }
        }
        let triangles = (0..corners.len() as u32).collect();
        Welded {
            corners,
            points,
            triangles,
        }
    }

    fn run_of(welded: &Welded) -> Option<CappedRun> {
        let count = welded.corners.len() as u32;
        let piece_of = vec![0; count as usize];
        let bounds = (Vec3::new(-0.5, -1.0, -0.5), Vec3::new(0.5, 1.0, 0.5));
        capped_run(welded, &piece_of, 0..count as usize, 0..count, bounds, 1e-6)
    }

    #[test]
    fn a_tube_is_convex_once_capped_and_its_ends_are_its_openings() {
        let run = run_of(&tube(16, 8, false)).expect("a tube caps to a convex body");
        assert_eq!(run.caps.len(), 2);
        for cap in &run.caps {
            // Outward: away from the tube's middle, along its axis.
            let along = cap.normal.dot(DVec3::Y) * cap.centre.y.signum();
            assert!(
                along > 0.999,
                "cap at {} has normal {}",
                cap.centre,
                cap.normal
            );
            assert_eq!(cap.points.len(), 16);
        }
        assert_eq!(run.clusters.len(), 8, "256 triangles in clusters of 32");
        assert!(run_of(&tube(16, 8, true)).is_none(), "bent: not convex");
        // One quad alone caps to a body of no volume.
        let mut sheet = tube(4, 1, false);
        sheet.corners.truncate(2);
        assert!(run_of(&sheet).is_none(), "a sheet");
        // A triangle repeated runs its edges twice the same way: not manifold.
        let mut doubled = tube(16, 8, false);
        doubled.corners.push(doubled.corners[0]);
        assert!(opening_loops(&doubled.corners).is_none());
    }

    #[test]
    fn a_tube_hides_its_inside_except_through_an_end_turned_towards_the_eye() {
        let run = run_of(&tube(16, 8, false)).expect("capped");
        let view = |eye: DVec3| {
            let camera = crate::Camera {
                eye: eye.as_vec3(),
                target: Vec3::ZERO,
                up: if eye.x == 0.0 && eye.z == 0.0 {
                    Vec3::Z
                } else {
                    Vec3::Y
                },
                fov_y_degrees: 45.0,
                near: 0.1,
                far: 100.0,
            };
            let clip = camera.projection(1.0).as_dmat4() * camera.view_f64();
            run.hidden_inward(eye, clip, (0.01, 0.01))
        };
        // From the side, square on: both ends turned away; every cluster hides its inside.
        assert_eq!(view(DVec3::new(6.0, 0.0, 0.0)), vec![(0..256, true)]);
        // From above, looking down the tube: the top end shows all of its inside.
        assert_eq!(view(DVec3::new(0.1, 6.0, 0.2)), vec![(0..256, false)]);
        // From above and to the side: the clusters near the top end show, the rest do not.
        let oblique = view(DVec3::new(6.0, 3.0, 0.0));
        assert_eq!(oblique.len(), 2, "{oblique:?}");
        assert!(oblique[0].1 && !oblique[1].1, "{oblique:?}");
    }
}
