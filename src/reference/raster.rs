//! Rasterisation: clipping against the near and far planes and a guard band, vertices
//! snapped to fixed point, edge functions with the tie rule, each triangle's claims on the
//! samples it may cover, and perspective-correct attributes at a pixel.

use std::collections::HashMap;

use glam::Vec4;

use super::{shade::Attributes, Faults, FillRule};

/// Clipping's guard band, in multiples of w: ±16 in normalised device coordinates.
pub(super) const GUARD_BAND: f32 = 16.0;

/// How far (in snapping steps) a sample must be from an edge to be sure of its side: the
/// device snaps its own f32 positions, which can round to the neighbouring step.
pub(super) const MARGIN_STEPS: f64 = 2.0;

/// A triangle after clipping, in snapped fixed-point framebuffer coordinates.
pub(super) struct Triangle {
    pub(super) draw: usize,
    pub(super) x: [i64; 3],
    pub(super) y: [i64; 3],
    pub(super) z: [f32; 3],
    pub(super) inv_w: [f32; 3],
    pub(super) attributes: [Attributes; 3],
    /// Twice the signed area, in fixed units²; never 0.
    pub(super) area2: i128,
    pub(super) front_facing: bool,
    /// The triangle that continues across each edge (i → i+1), if another does.
    pub(super) across: [Option<u32>; 3],
    /// Whether each edge is a top or left edge (the tie rule).
    pub(super) top_left: [bool; 3],
    /// Whether the depth is the same at all three vertices: then every implementation
    /// interpolates it exactly, and equal depths are really equal.
    pub(super) flat_depth: bool,
}

/// One triangle's claim on one sample.
#[derive(Clone, Copy)]
pub(super) struct Hit {
    pub(super) triangle: u32,
    pub(super) depth: f32,
    /// Whether the reference's own rule covers the sample.
    pub(super) covered: bool,
    pub(super) role: Role,
    /// The edges the sample is within the snapping margin of (either side).
    pub(super) near: [bool; 3],
}

#[derive(Clone, Copy, PartialEq, Eq)]
pub(super) enum Role {
    /// Covered whatever the allowed precision does.
    Certain,
    /// Covered or not, depending on rounding and the tie rule.
    Maybe,
    /// Not covered (the injected fill rule says so).
    Excluded,
}

pub(super) type ClipVertex = (Vec4, Attributes);

/// Sutherland-Hodgman against Vulkan's near (z ≥ 0) and far (z ≤ w) planes; x and y are
/// left to the rasteriser's bounds (a guard band).
pub(super) fn clip(corners: &[ClipVertex; 3]) -> Option<Vec<ClipVertex>> {
    let mut polygon: Vec<ClipVertex> = corners.to_vec();
    // Near and far, and a guard band 16 frames wide in x and y: beyond it a vertex's snapped
    // position would not fit the fixed-point range, and no pixel of the frame changes.
    let planes: [fn(Vec4) -> f32; 6] = [
        |c| c.z,
        |c| c.w - c.z,
        |c| GUARD_BAND * c.w - c.x,
        |c| GUARD_BAND * c.w + c.x,
        |c| GUARD_BAND * c.w - c.y,
        |c| GUARD_BAND * c.w + c.y,
    ];
    for plane in planes {
        if polygon.iter().all(|v| plane(v.0) >= 0.0) {
            continue;
        }
        let mut out = Vec::new();
        for i in 0..polygon.len() {
            let (a, b) = (polygon[i], polygon[(i + 1) % polygon.len()]);
            let (da, db) = (plane(a.0), plane(b.0));
            if da >= 0.0 {
                out.push(a);
            }
            if (da >= 0.0) != (db >= 0.0) {
                // From the same end whichever way the edge is walked, so that two triangles
                // sharing it get the same intersection.
                let (a, b, da, db) = if a.0.to_array() < b.0.to_array() {
                    (a, b, da, db)
                } else {
                    (b, a, db, da)
                };
                let t = da / (da - db);
                let attributes: Attributes =
                    std::array::from_fn(|k| a.1[k] + (b.1[k] - a.1[k]) * t);
                out.push((a.0 + (b.0 - a.0) * t, attributes));
            }
        }
        polygon = out;
        if polygon.len() < 3 {
            return None;
        }
    }
    Some(polygon)
}

pub(super) fn round_half_away(v: f64) -> i64 {
    v.round() as i64
}

pub(super) fn screen_triangle(
    draw: usize,
    corners: &[ClipVertex; 3],
    (width, height): (u32, u32),
    scale: i64,
    faults: &Faults,
) -> Option<Triangle> {
    let shift = if faults.half_pixel_offset { 0.5 } else { 0.0 };
    let mut x = [0i64; 3];
    let mut y = [0i64; 3];
    let mut z = [0f32; 3];
    let mut inv_w = [0f32; 3];
    for k in 0..3 {
        let c = corners[k].0;
        if c.w <= 0.0 || !c.is_finite() {
            return None;
        }
        let (nx, ny) = (c.x / c.w, c.y / c.w);
        let fx = (f64::from(nx) * 0.5 + 0.5) * f64::from(width) + shift;
        let fy = (f64::from(ny) * 0.5 + 0.5) * f64::from(height) + shift;
        x[k] = round_half_away(fx * scale as f64);
        y[k] = round_half_away(fy * scale as f64);
        z[k] = c.z / c.w;
        inv_w[k] = 1.0 / c.w;
    }
    let area2 = i128::from(x[1] - x[0]) * i128::from(y[2] - y[0])
        - i128::from(x[2] - x[0]) * i128::from(y[1] - y[0]);
    if area2 == 0 {
        return None;
    }
    // Framebuffer y points down: Vulkan's a = −area/2 > 0 is a counter-clockwise (front) face.
    let front_facing = area2 < 0;
    let mut top_left = [false; 3];
    for i in 0..3 {
        let (dx, dy) = (x[(i + 1) % 3] - x[i], y[(i + 1) % 3] - y[i]);
        // Oriented as for positive area: the inside lies clockwise of each edge in the y-down
        // frame, so a top edge (inside below it) runs right and a left edge runs up.
        let (dx, dy) = if area2 > 0 { (dx, dy) } else { (-dx, -dy) };
        top_left[i] = (dy == 0 && dx > 0) || dy < 0;
    }
    Some(Triangle {
        draw,
        x,
        y,
        z,
        inv_w,
        attributes: [corners[0].1, corners[1].1, corners[2].1],
        area2,
        front_facing,
        across: [None; 3],
        top_left,
        flat_depth: z[0] == z[1] && z[1] == z[2],
    })
}

/// Finds, for each edge, a triangle that continues across it: the same two snapped vertices
/// with the other triangle's third vertex on the far side of the edge in the frame. A sample
/// near such an edge is covered by one triangle or the other, if it is well inside both
/// triangles' other edges (see `Hit::sealed`). (A silhouette edge shared by a front and a
/// back face has both on the same side: the background can show there.)
pub(super) fn mark_shared_edges(triangles: &mut [Triangle]) {
    type Point = (i64, i64);
    let side_of = |t: &Triangle, i: usize| -> (Point, Point, i8) {
        let a = (t.x[i], t.y[i]);
        let b = (t.x[(i + 1) % 3], t.y[(i + 1) % 3]);
        let c = (t.x[(i + 2) % 3], t.y[(i + 2) % 3]);
        let (p, q) = if a < b { (a, b) } else { (b, a) };
        let cross = i128::from(q.0 - p.0) * i128::from(c.1 - p.1)
            - i128::from(q.1 - p.1) * i128::from(c.0 - p.0);
        (p, q, cross.signum() as i8)
    };
    // The first triangle on each side of each edge.
    let mut sides: HashMap<(Point, Point), (Option<u32>, Option<u32>)> = HashMap::new();
    for (index, t) in (0u32..).zip(triangles.iter()) {
        for i in 0..3 {
            let (p, q, side) = side_of(t, i);
            let entry = sides.entry((p, q)).or_default();
            if side > 0 {
                entry.0.get_or_insert(index);
            } else if side < 0 {
                entry.1.get_or_insert(index);
            }
        }
    }
    for t in triangles.iter_mut() {
        for i in 0..3 {
            let (p, q, side) = side_of(t, i);
            let (positive, negative) = sides[&(p, q)];
            t.across[i] = match side {
                1 => negative,
                -1 => positive,
                _ => None,
            };
        }
    }
}

/// The triangle's edge functions at a point in fixed units, signed so that the inside is
/// positive: (E for edge i → i+1).
pub(super) fn edges(t: &Triangle, px: i64, py: i64) -> [i128; 3] {
    let sign: i128 = if t.area2 > 0 { 1 } else { -1 };
    std::array::from_fn(|i| {
        let (x0, y0) = (t.x[i], t.y[i]);
        let (x1, y1) = (t.x[(i + 1) % 3], t.y[(i + 1) % 3]);
        sign * (i128::from(x1 - x0) * i128::from(py - y0)
            - i128::from(y1 - y0) * i128::from(px - x0))
    })
}

pub(super) fn cover(
    t: &Triangle,
    index: u32,
    (width, height): (u32, u32),
    scale: i64,
    offsets: &[(i64, i64)],
    fill: FillRule,
    hits: &mut [Vec<Hit>],
) {
    let lo = |v: &[i64; 3]| (v.iter().min().copied().unwrap_or(0).div_euclid(scale) - 1).max(0);
    let hi = |v: &[i64; 3], size: u32| {
        (v.iter().max().copied().unwrap_or(0).div_euclid(scale) + 1).min(i64::from(size) - 1)
    };
    let lengths: [f64; 3] = std::array::from_fn(|i| {
        let dx = (t.x[(i + 1) % 3] - t.x[i]) as f64;
        let dy = (t.y[(i + 1) % 3] - t.y[i]) as f64;
        (dx * dx + dy * dy).sqrt()
    });
    let area = t.area2.unsigned_abs() as f64;
    let samples = offsets.len();
    for py in lo(&t.y)..=hi(&t.y, height) {
        for px in lo(&t.x)..=hi(&t.x, width) {
            for (s, &(ox, oy)) in offsets.iter().enumerate() {
                let e = edges(t, px * scale + ox, py * scale + oy);
                let mut near = [false; 3];
                let mut outside = false;
                let mut tie = false;
                let mut covered = true;
                for i in 0..3 {
                    let distance = e[i] as f64 / lengths[i];
                    if distance < -MARGIN_STEPS {
                        outside = true;
                        break;
                    }
                    near[i] = distance <= MARGIN_STEPS;
                    if e[i] == 0 {
                        tie = true;
                        covered &= match fill {
                            FillRule::TopLeft => t.top_left[i],
                            FillRule::Gap => false,
                            FillRule::DoubleHit => true,
                        };
                    } else {
                        covered &= e[i] > 0;
                    }
                }
                if outside {
                    continue;
                }
                let role = match (fill, tie) {
                    (FillRule::Gap, true) => Role::Excluded,
                    (FillRule::DoubleHit, true) => Role::Certain,
                    _ if near.contains(&true) => Role::Maybe,
                    _ => Role::Certain,
                };
                // Barycentrics: the weight of vertex k is the edge opposite it over the area.
                let l = [e[1] as f64 / area, e[2] as f64 / area, e[0] as f64 / area];
                let depth = (l[0] * f64::from(t.z[0])
                    + l[1] * f64::from(t.z[1])
                    + l[2] * f64::from(t.z[2])) as f32;
                let pixel = (py as u32 * width + px as u32) as usize;
                hits[pixel * samples + s].push(Hit {
                    triangle: index,
                    depth,
                    covered,
                    role,
                    near,
                });
            }
        }
    }
}

/// The triangle's attributes at a pixel centre, perspective-correct (extrapolated outside
/// the triangle, as a helper invocation's are).
pub(super) fn attributes_at(
    t: &Triangle,
    (px, py): (i64, i64),
    scale: i64,
    affine: bool,
) -> Attributes {
    let e = edges(t, px * scale + scale / 2, py * scale + scale / 2);
    let area = t.area2.unsigned_abs() as f64;
    let l = [e[1] as f64 / area, e[2] as f64 / area, e[0] as f64 / area];
    let weights: [f64; 3] = if affine {
        l
    } else {
        let p: [f64; 3] = std::array::from_fn(|k| l[k] * f64::from(t.inv_w[k]));
        let sum = p[0] + p[1] + p[2];
        p.map(|v| v / sum)
    };
    std::array::from_fn(|k| {
        (weights[0] * f64::from(t.attributes[0][k])
            + weights[1] * f64::from(t.attributes[1][k])
            + weights[2] * f64::from(t.attributes[2][k])) as f32
    })
}

/// Whether a triangle surely covers the sample that `hit` (one of the sample's hits, `list`)
/// is only near: every edge of `hit`'s triangle that the sample is near is continued across
/// by a triangle that also claims the sample, whose own near edges are each continued across
/// too. Then whichever way the snapping and the tie rule go, one of them covers it. Being
/// near a continued edge is not enough alone: where the mesh turns away from the eye, the
/// triangle across is a sliver the sample may lie outside of (measured on SwiftShader's 4
/// sub-pixel bits, where such samples showed the background).
pub(super) fn sealed(hit: &Hit, list: &[Hit], triangles: &[Triangle]) -> bool {
    let continued = |h: &Hit| {
        let t = &triangles[h.triangle as usize];
        (0..3).all(|i| !h.near[i] || t.across[i].is_some())
    };
    let claims = |triangle: u32| {
        list.iter()
            .any(|o| o.triangle == triangle && o.role != Role::Excluded && continued(o))
    };
    let t = &triangles[hit.triangle as usize];
    hit.role != Role::Excluded && (0..3).all(|i| !hit.near[i] || t.across[i].is_some_and(claims))
}
