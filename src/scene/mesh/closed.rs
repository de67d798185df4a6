//! Which of a mesh's triangles make closed surfaces, and which way each is wound: the
//! renderer culls the inward faces of a draw (the whole mesh, or an index range of it such
//! as an OBJ material's part) that is made of whole closed pieces all wound one way, seen
//! from outside; a draw that is not is split into its closed and open parts, and the
//! closed ones are culled on their own (and open ones that are convex once capped, away
//! from their openings: capped.rs).

use std::{collections::HashMap, ops::Range};

use glam::Vec3;

use super::{
    capped::{capped_run, CappedRun},
    shape::Welded,
    Winding,
};

/// A mesh's surface in pieces (triangles joined along edges; two meeting at a corner only
/// are two pieces), its triangle order cut wherever no piece has triangles on both sides.
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct ClosedPieces {
    /// The triangle positions of the cuts, ascending, from 0 to the triangle count.
    cuts: Vec<u32>,
    /// The triangles between each cut and the next: whole pieces.
    runs: Vec<Run>,
    /// `closed` of every triangle, asked of each whole-mesh draw every frame.
    whole: Option<(Winding, (Vec3, Vec3))>,
    /// The runs grouped into [`Part`]s over the whole mesh, in order: closed ones of at least
    /// [`MIN_CULLED_PART`] triangles, open runs as many that are convex once capped, and
    /// open parts (everything else) between them.
    parts: Vec<Part>,
    /// The capped runs that `Part::capped` names.
    capped: Vec<CappedRun>,
}

/// The fewest triangles of whole closed pieces that a draw is split for: each part is a
/// draw call of its own, which costs more on lavapipe than culling a few triangles saves
/// (docs/speed.md, "Closed parts of an open mesh").
pub(crate) const MIN_CULLED_PART: u32 = 128;

/// Consecutive triangles of a mesh, with the winding and bounds of their pieces when they
/// are whole closed pieces wound one way, or the run they are when they are whole pieces
/// convex once capped ([`ClosedPieces::capped`]); neither: both sides must be drawn.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Part {
    pub triangles: Range<u32>,
    pub closed: Option<(Winding, (Vec3, Vec3))>,
    pub capped: Option<u32>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Run {
    winding: RunWinding,
    /// The bounds (min, max) of the run's positions (empty, min above max, for an `Empty`
    /// run).
    bounds: (Vec3, Vec3),
}

/// Whether a run's pieces are closed and wound one way.
#[derive(Clone, Copy, Debug, PartialEq)]
enum RunWinding {
    /// Only triangles with two corners at one position, which cover nothing.
    Empty,
    Closed(Winding),
    /// A piece open, non-manifold, wound inconsistently or of zero volume, or two pieces
    /// wound opposite ways.
    Open,
}

impl RunWinding {
    fn and(self, other: RunWinding) -> RunWinding {
        match (self, other) {
            (RunWinding::Empty, x) | (x, RunWinding::Empty) => x,
            (RunWinding::Closed(a), RunWinding::Closed(b)) if a == b => self,
            _ => RunWinding::Open,
        }
    }
}

impl ClosedPieces {
    /// The pieces of `welded`, the surface of a mesh of `count` triangles.
    pub(super) fn new(welded: &Welded, count: u32) -> Self {
        let triangles = &welded.triangles;
        let (piece_of, windings) = pieces(welded);
        // A cut at p where no piece has triangles both before and at or after p.
        let mut spans = vec![(u32::MAX, 0u32); windings.len()];
        for (&piece, &t) in piece_of.iter().zip(triangles) {
            let span = &mut spans[piece as usize];
            *span = (span.0.min(t), span.1.max(t));
        }
        let mut open_at = vec![0i32; count as usize + 2];
        for &(first, last) in &spans {
            open_at[first as usize + 1] += 1;
            open_at[last as usize + 1] -= 1;
        }
        let mut cuts = Vec::new();
        let mut spanning = 0;
        for p in 0..=count {
            spanning += open_at[p as usize];
            if spanning == 0 {
                cuts.push(p);
            }
        }
        // Each run's winding and bounds from the triangles welding kept (in the mesh's
        // order): the left-out ones cover nothing.
        let mut runs = vec![
            Run {
                winding: RunWinding::Empty,
                bounds: (Vec3::INFINITY, Vec3::NEG_INFINITY),
            };
            cuts.len().saturating_sub(1)
        ];
        let mut run = 0;
        // Each run's slice of the welded triangles.
        let mut entries = vec![0..0; runs.len()];
        for (e, ((&piece, &t), corners)) in piece_of
            .iter()
            .zip(triangles)
            .zip(&welded.corners)
            .enumerate()
        {
            while cuts[run + 1] <= t {
                run += 1;
                entries[run] = e..e;
            }
            entries[run].end = e + 1;
            let Run { winding, bounds } = &mut runs[run];
            *winding = winding.and(match windings[piece as usize] {
                Some(w) => RunWinding::Closed(w),
                None => RunWinding::Open,
            });
            for &corner in corners {
                let p = welded.points[corner as usize].as_vec3();
                *bounds = (bounds.0.min(p), bounds.1.max(p));
            }
        }
        // The open runs large enough to split for that are convex once capped.
        let size = runs
            .iter()
            .filter(|r| r.winding != RunWinding::Empty)
            .map(|r| r.bounds)
            .reduce(|(lo, hi), (l, h)| (lo.min(l), hi.max(h)))
            .map_or(0.0, |(lo, hi)| f64::from((hi - lo).length()));
        let mut capped = Vec::new();
        let mut capped_of = vec![None; runs.len()];
        for (r, run) in runs.iter().enumerate() {
            let triangles = cuts[r]..cuts[r + 1];
            if run.winding != RunWinding::Open || triangles.len() < MIN_CULLED_PART as usize {
                continue;
            }
            let entries = entries[r].clone();
            if let Some(c) = capped_run(
                welded,
                &piece_of,
                entries,
                triangles,
                run.bounds,
                1e-6 * size,
            ) {
                capped_of[r] = Some(capped.len() as u32);
                capped.push(c);
            }
        }
        let mut pieces = ClosedPieces {
            cuts,
            runs,
            whole: None,
            parts: Vec::new(),
            capped,
        };
        pieces.whole = pieces.closed_runs(0..count);
        pieces.parts = pieces.group_runs(&capped_of);
        pieces
    }

    /// A capped run that a [`Part`] names.
    pub(crate) fn capped(&self, index: u32) -> Option<&CappedRun> {
        self.capped.get(index as usize)
    }

    /// The runs in parts: consecutive runs closed one way (with the empty ones among them)
    /// make a closed part where they hold [`MIN_CULLED_PART`] triangles or more; a capped
    /// run (`capped_of`) is a part of its own; the rest, merged, open parts.
    fn group_runs(&self, capped_of: &[Option<u32>]) -> Vec<Part> {
        let mut parts: Vec<Part> = Vec::new();
        for ((run, span), &capped) in self.runs.iter().zip(self.cuts.windows(2)).zip(capped_of) {
            let closed = match run.winding {
                RunWinding::Closed(winding) => Some((winding, run.bounds)),
                RunWinding::Empty | RunWinding::Open => None,
            };
            let next = Part {
                triangles: span[0]..span[1],
                closed,
                capped,
            };
            match parts.last_mut() {
                _ if capped.is_some() => parts.push(next),
                Some(last) if last.capped.is_some() => parts.push(next),
                Some(last) if run.winding == RunWinding::Empty => last.triangles.end = span[1],
                Some(last) if last.closed.map(|c| c.0) == closed.map(|c| c.0) => {
                    last.triangles.end = span[1];
                    if let (Some(into), Some((_, (lo, hi)))) = (&mut last.closed, closed) {
                        into.1 = (into.1 .0.min(lo), into.1 .1.max(hi));
                    }
                }
                _ => parts.push(next),
            }
        }
        let mut grouped: Vec<Part> = Vec::with_capacity(parts.len());
        for mut part in parts {
            if part.triangles.len() < MIN_CULLED_PART as usize {
                part.closed = None;
            }
            let open = |p: &Part| p.closed.is_none() && p.capped.is_none();
            match grouped.last_mut() {
                Some(last) if open(last) && open(&part) => {
                    last.triangles.end = part.triangles.end;
                }
                _ => grouped.push(part),
            }
        }
        grouped
    }

    /// The triangles `triangles` in parts, in order: whole closed pieces wound one way where
    /// they make [`MIN_CULLED_PART`] triangles or more together, and open parts between.
    /// Empty for an empty range.
    pub(crate) fn parts(&self, triangles: Range<u32>) -> Vec<Part> {
        if triangles.is_empty() {
            return Vec::new();
        }
        let first = self
            .parts
            .partition_point(|p| p.triangles.end <= triangles.start);
        let mut out: Vec<Part> = Vec::new();
        for part in self.parts[first..].iter() {
            if part.triangles.start >= triangles.end {
                break;
            }
            let within =
                part.triangles.start.max(triangles.start)..part.triangles.end.min(triangles.end);
            // A part the range cuts into may still be whole closed pieces where it is cut; a
            // capped run must be whole.
            let whole = within == part.triangles;
            let closed = match part.closed {
                Some(_) if whole => part.closed,
                Some(_) if within.len() >= MIN_CULLED_PART as usize => {
                    self.closed_runs(within.clone())
                }
                _ => None,
            };
            let capped = part.capped.filter(|_| whole);
            match out.last_mut() {
                Some(last)
                    if last.closed.is_none()
                        && last.capped.is_none()
                        && closed.is_none()
                        && capped.is_none() =>
                {
                    last.triangles.end = within.end;
                }
                _ => out.push(Part {
                    triangles: within,
                    closed,
                    capped,
                }),
            }
        }
        out
    }

    /// The winding and bounds of the triangles `triangles` (positions in the mesh's order)
    /// when they are whole closed pieces, all wound one way: seen from outside, each
    /// piece's inward faces are hidden behind its outward ones, whatever else is drawn.
    pub(crate) fn closed(&self, triangles: Range<u32>) -> Option<(Winding, (Vec3, Vec3))> {
        match self.cuts.last() {
            Some(&count) if triangles == (0..count) => self.whole,
            _ => self.closed_runs(triangles),
        }
    }

    /// [`ClosedPieces::closed`], from the runs.
    fn closed_runs(&self, triangles: Range<u32>) -> Option<(Winding, (Vec3, Vec3))> {
        let first = self.cuts.binary_search(&triangles.start).ok()?;
        let last = self.cuts.binary_search(&triangles.end).ok()?;
        let runs = self.runs.get(first..last)?;
        let mut winding = RunWinding::Empty;
        for run in runs {
            winding = winding.and(run.winding);
            if winding == RunWinding::Open {
                return None;
            }
        }
        let RunWinding::Closed(winding) = winding else {
            return None;
        };
        let bounds = runs
            .iter()
            .filter(|r| r.winding != RunWinding::Empty)
            .map(|r| r.bounds)
            .reduce(|(lo, hi), (l, h)| (lo.min(l), hi.max(h)))?;
        Some((winding, bounds))
    }
}

/// Each corner's piece, and each piece's winding: `Some` when every edge of the piece is run
/// along once each way and the piece encloses a volume, whose sign gives the winding.
fn pieces(welded: &Welded) -> (Vec<u32>, Vec<Option<Winding>>) {
    let corners = &welded.corners;
    let mut parent: Vec<u32> = (0..corners.len() as u32).collect();
    fn root(parent: &mut [u32], mut i: u32) -> u32 {
        while parent[i as usize] != i {
            parent[i as usize] = parent[parent[i as usize] as usize];
            i = parent[i as usize];
        }
        i
    }
    // Per undirected edge: how often it is run along low→high and high→low, and the first
    // triangle along it, with which every later one is joined.
    let mut edges: HashMap<(u32, u32), (u32, u32, u32)> = HashMap::with_capacity(3 * corners.len());
    for (t, c) in corners.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (c[k], c[(k + 1) % 3]);
            let edge = edges
                .entry((a.min(b), a.max(b)))
                .or_insert((0, 0, t as u32));
            if a < b {
                edge.0 += 1;
            } else {
                edge.1 += 1;
            }
            let (x, y) = (root(&mut parent, edge.2), root(&mut parent, t as u32));
            parent[x as usize] = y;
        }
    }
    let mut ids = vec![u32::MAX; corners.len()];
    let mut piece_of = Vec::with_capacity(corners.len());
    let mut count = 0;
    for t in 0..corners.len() as u32 {
        let r = root(&mut parent, t) as usize;
        if ids[r] == u32::MAX {
            ids[r] = count;
            count += 1;
        }
        piece_of.push(ids[r]);
    }
    let mut closed = vec![true; count as usize];
    for &(forward, backward, t) in edges.values() {
        if (forward, backward) != (1, 1) {
            closed[piece_of[t as usize] as usize] = false;
        }
    }
    // Each piece's volume (six times it) from a point of its own: a small piece far from
    // the origin would lose its sign to rounding if measured from the origin.
    let mut volume = vec![0.0f64; count as usize];
    let mut origin = vec![None; count as usize];
    for (c, &piece) in corners.iter().zip(&piece_of) {
        let [a, b, c] = c.map(|i| welded.points[i as usize]);
        let o = *origin[piece as usize].get_or_insert(a);
        volume[piece as usize] += (a - o).dot((b - o).cross(c - o));
    }
    let windings = closed
        .iter()
        .zip(&volume)
        .map(|(&closed, &v)| match closed {
            true if v > 0.0 => Some(Winding::CounterClockwise),
            true if v < 0.0 => Some(Winding::Clockwise),
            _ => None,
        })
        .collect();
    (piece_of, windings)
}
