//! Open pieces that are convex bodies once their openings are capped (a tube, a box without
//! a lid, a cup): seen from outside, such a piece's inward faces show only through an
//! opening. A ray from an eye outside a convex body enters it once, through a face turned
//! towards the eye; where that face is the piece's own (opaque, drawn), everything of the
//! piece behind it is hidden. So an inward face is hidden wherever no opening turned towards
//! the eye covers it on screen, and the renderer culls the inward faces of the piece's
//! triangles there, cluster by cluster.

use std::{collections::HashMap, ops::Range};

use glam::{DMat4, DVec3, Vec3};

use super::{
    bounds_corners,
    seams::{opening_loops, oriented, zip},
    shape::Welded,
    Winding,
};

/// Consecutive triangles culled or drawn both sides together: enough that the draw calls
/// stay few, few enough that the clusters near an opening do not take the whole piece.
const CLUSTER: u32 = 32;

/// The most clusters of a run (larger ones for a larger run): each is tested every frame.
const MOST_CLUSTERS: u32 = 512;

/// The most points a cluster is projected by each frame: its own points up to this many
/// (a 32-triangle row of a tube has 34), its bounds' corners beyond.
const MOST_CLUSTER_POINTS: usize = 64;

/// On screen, clusters and openings are compared along this many directions, evenly spread
/// over a half turn (x and y among them): the outlines of a discrete oriented polytope, which
/// fits a tilted tube's rows and ends far closer than their rectangles do.
const SCREEN_DIRECTIONS: usize = 8;

/// A run of whole pieces, each convex once capped: their openings and clusters.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct CappedRun {
    /// The bounds (min, max) of the run's positions.
    pub bounds: (Vec3, Vec3),
    caps: Vec<Cap>,
    clusters: Vec<Cluster>,
}

/// Consecutive triangles (positions in the mesh's order), and what holds them on screen.
#[derive(Clone, Debug, PartialEq)]
struct Cluster {
    triangles: Range<u32>,
    /// The outward winding of all of them (`None` where they differ: never culled). A piece
    /// may be wound inconsistently (a box whose floor was modelled facing in, as the chest of
    /// scripts/bench_models.py): the clusters of each part follow its own triangles.
    winding: Option<Winding>,
    /// Their bounds' corners: tested first, eight points whatever the cluster's size.
    corners: [DVec3; 8],
    /// Their own points where they are few (empty otherwise): tested where the corners are
    /// not apart from an opening.
    points: Vec<DVec3>,
}

/// One opening: the plane it lies in (outward unit normal) and its boundary's points.
#[derive(Clone, Debug, PartialEq)]
struct Cap {
    centre: DVec3,
    normal: DVec3,
    points: Vec<DVec3>,
}

/// Where points project on screen along each of N directions: (least, most).
type Outline<const N: usize> = [(f64, f64); N];

impl CappedRun {
    /// The run's triangles in order, each range with its outward winding where none of its
    /// inward faces can show (`None`: both sides must be drawn): for an eye at `eye` (in the
    /// mesh's space) outside the run's bounds, with `clip` the mesh's model-view-projection
    /// and every point of the bounds in front of the near plane (`inward_faces` checks both). `margin`: how far (x, y, in normalised device
    /// coordinates) rasterisation may reach beyond a triangle's exact outline.
    pub(crate) fn hidden_inward(
        &self,
        eye: DVec3,
        clip: DMat4,
        margin: (f64, f64),
    ) -> Vec<(Range<u32>, Option<Winding>)> {
        self.hidden_along::<SCREEN_DIRECTIONS>(eye, clip, margin)
    }

    /// [`Self::hidden_inward`], clusters and openings compared along N directions on screen
    /// (2: their rectangles).
    fn hidden_along<const N: usize>(
        &self,
        eye: DVec3,
        clip: DMat4,
        margin: (f64, f64),
    ) -> Vec<(Range<u32>, Option<Winding>)> {
        // Screen positions in units of the margin, so that the slack is 1 in every direction.
        let directions: [(f64, f64); N] = std::array::from_fn(|k| {
            let angle = std::f64::consts::PI * k as f64 / N as f64;
            (angle.cos() / margin.0, angle.sin() / margin.1)
        });
        let outline = |points: &[DVec3]| -> Outline<N> {
            let mut out = [(f64::INFINITY, f64::NEG_INFINITY); N];
            for p in points {
                let c = clip * p.extend(1.0);
                let (x, y) = (c.x / c.w, c.y / c.w);
                if !(x.is_finite() && y.is_finite()) {
                    // Nothing finite to project: reaches everywhere, apart from nothing.
                    return [(f64::NEG_INFINITY, f64::INFINITY); N];
                }
                for (range, (dx, dy)) in out.iter_mut().zip(&directions) {
                    let along = x * dx + y * dy;
                    *range = (range.0.min(along), range.1.max(along));
                }
            }
            out
        };
        // Apart along one direction by more than the slack of both (the cap's outline is
        // exact, but each has a margin, as the rectangles had): the opening cannot show the
        // cluster's inside. An empty outline (no points) is apart from nothing.
        let apart = |cluster: &Outline<N>, opening: &Outline<N>| {
            cluster[0].0 <= cluster[0].1
                && cluster
                    .iter()
                    .zip(opening)
                    .any(|(c, o)| c.0 - o.1 > 2.0 || o.0 - c.1 > 2.0)
        };
        // An opening shows the inside only when the eye is on its outer side; one that lies
        // in a plane through the eye shows nothing, but is kept (rounding decides the side).
        let on_plane = -1e-9 * self.size();
        let openings: Vec<Outline<N>> = self
            .caps
            .iter()
            .filter(|cap| (eye - cap.centre).dot(cap.normal) >= on_plane)
            .map(|cap| outline(&cap.points))
            .collect();
        let mut out: Vec<(Range<u32>, Option<Winding>)> = Vec::new();
        for cluster in &self.clusters {
            // The bounds' corners first; the cluster's own points only where those are not
            // apart from an opening (few clusters: those near one on screen). Neither is
            // projected for a cluster that is never culled, or where no opening is turned
            // towards the eye.
            let (mut corners, mut own) = (None, None);
            let hidden = cluster.winding.filter(|_| {
                openings.iter().all(|opening| {
                    apart(
                        corners.get_or_insert_with(|| outline(&cluster.corners)),
                        opening,
                    ) || (!cluster.points.is_empty()
                        && apart(own.get_or_insert_with(|| outline(&cluster.points)), opening))
                })
            });
            match out.last_mut() {
                Some(last) if last.1 == hidden => last.0.end = cluster.triangles.end,
                _ => out.push((cluster.triangles.clone(), hidden)),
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
/// openings are capped; `tolerance` as for [`Welded::is_convex`].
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
    let mut caps = Vec::new();
    // Each entry's outward winding, as its triangle is stored.
    let mut outward = vec![Winding::CounterClockwise; entries.len()];
    for members in by_piece.values() {
        let (piece_caps, windings) = capped_piece(welded, members, tolerance)?;
        for (&e, winding) in members.iter().zip(windings) {
            outward[e - entries.start] = winding;
        }
        caps.extend(piece_caps);
    }
    let mut clusters = Vec::new();
    let size = CLUSTER.max((triangles.end - triangles.start).div_ceil(MOST_CLUSTERS));
    let mut start = triangles.start;
    let mut e = entries.start;
    while start < triangles.end {
        let end = (start + size).min(triangles.end);
        let mut corners = Vec::new();
        let mut winding = None;
        let mut wound_alike = true;
        while e < entries.end && welded.triangles[e] < end {
            corners.extend_from_slice(&welded.corners[e]);
            let w = outward[e - entries.start];
            wound_alike &= *winding.get_or_insert(w) == w;
            e += 1;
        }
        corners.sort_unstable();
        corners.dedup();
        let mut points: Vec<DVec3> = corners.iter().map(|&c| welded.points[c as usize]).collect();
        let (lo, hi) = points
            .iter()
            .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), &p| {
                (lo.min(p), hi.max(p))
            });
        if points.len() > MOST_CLUSTER_POINTS {
            points.clear();
        }
        clusters.push(Cluster {
            triangles: start..end,
            winding: winding.filter(|_| wound_alike),
            corners: bounds_corners((lo, hi)),
            points,
        });
        start = end;
    }
    Some(CappedRun {
        bounds,
        caps,
        clusters,
    })
}

/// One piece (its entries in `welded`) capped: its openings, and each member's outward
/// winding as its triangle is stored (a triangle orienting turned round has the other);
/// when it is manifold and orientable (each edge of two triangles or, along an opening, of
/// one), its openings are loops, and capped with a fan from each loop's centre it is a
/// convex body.
fn capped_piece(
    welded: &Welded,
    members: &[usize],
    tolerance: f64,
) -> Option<(Vec<Cap>, Vec<Winding>)> {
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
    // A piece wound one way, its openings loops, as most are; else oriented, and where the
    // openings are still not loops, T-junctions may be why: zipped, they are closed.
    let (mut corners, flipped, loops) = match opening_loops(&corners) {
        Some(loops) => (corners, vec![false; members.len()], Some(loops)),
        None => {
            let (corners, flipped) = oriented(corners)?;
            let loops = opening_loops(&corners);
            (corners, flipped, loops)
        }
    };
    let mut slits = Vec::new();
    let loops = match loops {
        Some(loops) => loops,
        None => {
            slits = zip(&mut corners, &mut points, tolerance)?;
            opening_loops(&corners)?
        }
    };
    // Each opening capped by a fan from its centre, running its edges the other way.
    let mut capped = Welded {
        corners,
        points: points.clone(),
        triangles: Vec::new(),
    };
    let mut centres = Vec::with_capacity(loops.len());
    for ring in &loops {
        let centre = ring.iter().map(|&i| points[i as usize]).sum::<DVec3>() / ring.len() as f64;
        centres.push(centre);
        let c = capped.points.len() as u32;
        capped.points.push(centre);
        for k in 0..ring.len() {
            let (a, b) = (ring[k], ring[(k + 1) % ring.len()]);
            capped.corners.push([c, b, a]);
        }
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
        .chain(slits.iter().map(|slit| slit_cap(slit, &points)))
        .collect();
    let windings = flipped
        .into_iter()
        .map(|flip| if flip { winding.reversed() } else { winding })
        .collect();
    Some((caps, windings))
}

/// A zipped edge (its points in order) as an opening turned towards every eye (no normal):
/// the rasteriser may leave a pixel open along a T-junction's crack.
fn slit_cap(slit: &[u32], points: &[DVec3]) -> Cap {
    let points: Vec<DVec3> = slit.iter().map(|&i| points[i as usize]).collect();
    Cap {
        centre: points.iter().sum::<DVec3>() / points.len() as f64,
        normal: DVec3::ZERO,
        points,
    }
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

    /// The clip transform of a square frame looking at the origin from `eye` (y up).
    fn clip_from(eye: DVec3) -> DMat4 {
        let camera = crate::Camera {
            eye: eye.as_vec3(),
            target: Vec3::ZERO,
            up: Vec3::Y,
            fov_y_degrees: 45.0,
            near: 0.1,
            far: 100.0,
        };
        camera.projection(1.0).as_dmat4() * camera.view_f64()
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
            let clip = clip_from(eye);
            run.hidden_inward(eye, clip, (0.01, 0.01))
        };
        // From the side, square on: both ends turned away; every cluster hides its inside.
        let outward = Some(Winding::CounterClockwise);
        assert_eq!(view(DVec3::new(6.0, 0.0, 0.0)), vec![(0..256, outward)]);
        // From above, looking down the tube: the top end shows all of its inside.
        assert_eq!(view(DVec3::new(0.1, 6.0, 0.2)), vec![(0..256, None)]);
        // From above and to the side: the clusters near the top end show, the rest do not.
        let oblique = view(DVec3::new(6.0, 3.0, 0.0));
        assert_eq!(oblique.len(), 2, "{oblique:?}");
        assert!(
            oblique[0].1 == outward && oblique[1].1.is_none(),
            "{oblique:?}"
        );
    }

    #[test]
    fn a_tilted_tube_hides_more_than_its_rectangles_tell() {
        // The tube turned 45° in the screen's plane, its upper end towards the eye: the
        // rectangles of its rows and of that end overlap far along the tube, their outlines
        // along the diagonals do not.
        let mut welded = tube(16, 8, false);
        let turn = DMat4::from_rotation_z(std::f64::consts::FRAC_PI_4);
        for p in &mut welded.points {
            *p = turn.transform_point3(*p);
        }
        let run = run_of(&welded).expect("capped");
        let eye = DVec3::new(-1.0, 1.6, 5.0);
        let clip = clip_from(eye);
        let hidden = |ranges: Vec<(Range<u32>, Option<Winding>)>| -> Vec<u32> {
            ranges
                .into_iter()
                .filter(|r| r.1.is_some())
                .flat_map(|r| r.0)
                .collect()
        };
        let margin = (4.0 / 512.0, 4.0 / 512.0);
        let outlines = hidden(run.hidden_inward(eye, clip, margin));
        let rectangles = hidden(run.hidden_along::<2>(eye, clip, margin));
        // Measured: 224 of the 256 triangles hidden by the outlines, 96 by the rectangles.
        assert!(rectangles.iter().all(|t| outlines.contains(t)));
        assert!(
            outlines.len() >= 6 * 32 && rectangles.len() <= 4 * 32,
            "{} hidden by the outlines, {} by the rectangles",
            outlines.len(),
            rectangles.len()
        );
    }

    #[test]
    fn a_piece_wound_inconsistently_is_oriented_and_its_parts_cull_by_their_own_winding() {
        // The tube's third row of quads (triangles 64 to 95, one cluster) turned inside out,
        // as a part modelled facing in: oriented, it caps as before, and from the side the
        // row culls its own inward faces, which are its counter-clockwise ones.
        let mut welded = tube(16, 8, false);
        for c in &mut welded.corners[64..96] {
            c.swap(1, 2);
        }
        assert!(
            opening_loops(&welded.corners).is_none(),
            "as stored, not manifold"
        );
        let run = run_of(&welded).expect("oriented, it caps");
        let eye = DVec3::new(6.0, 0.0, 0.0);
        let clip = clip_from(eye);
        let (ccw, cw) = (Some(Winding::CounterClockwise), Some(Winding::Clockwise));
        assert_eq!(
            run.hidden_inward(eye, clip, (0.01, 0.01)),
            vec![(0..64, ccw), (64..96, cw), (96..256, ccw)]
        );
        // A cluster of both windings is never culled.
        let mut straddling = tube(16, 8, false);
        for c in &mut straddling.corners[80..112] {
            c.swap(1, 2);
        }
        let run = run_of(&straddling).expect("oriented, it caps");
        assert_eq!(
            run.hidden_inward(eye, clip, (0.01, 0.01)),
            vec![(0..64, ccw), (64..128, None), (128..256, ccw)]
        );
        // An edge of three triangles has no orientation.
        let mut fin = tube(16, 8, false);
        let [a, b, _] = fin.corners[0];
        fin.points.push(DVec3::new(2.0, 0.0, 0.0));
        fin.corners.push([a, b, fin.points.len() as u32 - 1]);
        assert!(oriented(fin.corners.clone()).is_none());
    }

    /// A unit box open at the top, wound outward: walls of `wall` × 4 quads, a floor of
    /// `floor` × `floor` (fewer cells than the walls: T-junctions along its edges).
    fn open_box(wall: u32, floor: u32) -> Welded {
        let mut index: HashMap<[u64; 3], u32> = HashMap::new();
        let (mut points, mut corners) = (Vec::new(), Vec::new());
        let mut grid = |origin: DVec3, u: DVec3, v: DVec3, nu: u32, nv: u32| {
            let mut at = |i: u32, j: u32| {
                let p = origin
                    + u * (f64::from(i) / f64::from(nu))
                    + v * (f64::from(j) / f64::from(nv));
                *index
                    .entry(p.to_array().map(f64::to_bits))
                    .or_insert_with(|| {
                        points.push(p);
                        points.len() as u32 - 1
                    })
            };
            for j in 0..nv {
                for i in 0..nu {
                    let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
                    corners.push([a, b, c]);
                    corners.push([a, c, d]);
                }
            }
        };
        let (x, y, z) = (DVec3::X, DVec3::Y, DVec3::Z);
        grid(DVec3::new(-0.5, -0.5, 0.5), x, y, wall, 4);
        grid(DVec3::new(0.5, -0.5, -0.5), -x, y, wall, 4);
        grid(DVec3::new(0.5, -0.5, 0.5), -z, y, wall, 4);
        grid(DVec3::new(-0.5, -0.5, -0.5), z, y, wall, 4);
        grid(DVec3::new(-0.5, -0.5, -0.5), x, z, floor, floor);
        let triangles = (0..corners.len() as u32).collect();
        Welded {
            corners,
            points,
            triangles,
        }
    }

    #[test]
    fn t_junctions_along_an_opening_are_zipped_and_stay_openings() {
        // Walls of 8 cells on a floor of 4: the seam is a crack along the floor's four
        // edges, 16 of its edges cut where a wall's points lie on them.
        let seamed = open_box(8, 4);
        let (corners, _) = oriented(seamed.corners.clone()).expect("orientable");
        assert!(opening_loops(&corners).is_none(), "the crack is no loop");
        let run = run_of(&seamed).expect("zipped, the box caps");
        assert_eq!(run.caps.len(), 17, "the rim and 16 zipped edges");
        assert_eq!(
            run.caps.iter().filter(|c| c.normal == DVec3::ZERO).count(),
            16
        );
        assert!(
            run.caps.iter().any(|c| c.normal.dot(DVec3::Y) > 0.999),
            "the rim"
        );
        // Without T-junctions, the rim alone.
        assert_eq!(run_of(&open_box(8, 8)).expect("caps").caps.len(), 1);
        // Seen from below and to the side the rim is turned away, but the zipped seam counts
        // as open towards every eye: the clusters on it draw both sides, the others cull.
        let eye = DVec3::new(3.0, -2.0, 2.5);
        let clip = clip_from(eye);
        let ranges = run.hidden_inward(eye, clip, (0.01, 0.01));
        assert!(ranges.iter().any(|r| r.1.is_some()), "{ranges:?}");
        // The floor (its last 32 triangles, a cluster) touches the seam everywhere.
        assert_eq!(ranges.last().map(|r| r.1), Some(None), "{ranges:?}");
        // A point off the floor's edge is no T-junction: not zipped, not capped.
        let mut bent = open_box(8, 4);
        let off = bent
            .points
            .iter()
            .position(|p| *p == DVec3::new(-0.375, -0.5, 0.5));
        bent.points[off.expect("a wall point on the floor's edge")].z += 1e-3;
        assert!(run_of(&bent).is_none());
    }
}
