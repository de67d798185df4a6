//! The low mesh's UV layout rasterised on the CPU: which triangle, and where in it, each
//! texel of the map belongs to; then padding, so that mip levels never average the empty
//! background into an island.
//!
//! Coverage is conservative: a texel whose square the triangle touches at all is baked, at
//! the point of the triangle nearest the texel's centre; a texel whose centre the triangle
//! covers takes that triangle over any that only touch it. So bilinear filtering at an
//! island's edge reads texels baked from the island itself.

use std::collections::VecDeque;

use glam::{Vec2, Vec3};

/// Where a texel lies on the low mesh.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TexelSample {
    pub triangle: u32,
    /// Barycentric weights of the triangle's three corners.
    pub weights: Vec3,
}

/// The rasterised layout: one optional sample per texel, row-major from the top row (v = 1).
#[derive(Clone, Debug)]
pub struct Layout {
    pub size: u32,
    pub samples: Vec<Option<TexelSample>>,
    /// Texels whose centre lies strictly inside two or more triangles: the bake is ambiguous
    /// there (overlapping or mirrored-over islands), and the first triangle keeps the texel.
    pub overlapping: usize,
    /// Texels whose centre some triangle covers.
    pub centre_covered: usize,
}

/// Texel-space position of a UV: x along u, y down from v = 1.
fn texel_space(uv: [f32; 2], size: u32) -> Vec2 {
    Vec2::new(uv[0] * size as f32, (1.0 - uv[1]) * size as f32)
}

/// Barycentric weights of `p` in (a, b, c), which must not be degenerate.
fn barycentric(p: Vec2, [a, b, c]: [Vec2; 3]) -> Vec3 {
    let area = (b - a).perp_dot(c - a);
    let wa = (b - p).perp_dot(c - p) / area;
    let wb = (c - p).perp_dot(a - p) / area;
    Vec3::new(wa, wb, 1.0 - wa - wb)
}

/// The point of the triangle nearest `p`, as barycentric weights.
fn nearest_weights(p: Vec2, corners: [Vec2; 3]) -> Vec3 {
    let inside = barycentric(p, corners);
    if inside.min_element() >= 0.0 {
        return inside;
    }
    let mut best = (f32::MAX, Vec3::ZERO);
    for k in 0..3 {
        let (i, j) = (k, (k + 1) % 3);
        let (a, b) = (corners[i], corners[j]);
        let edge = b - a;
        let t = ((p - a).dot(edge) / edge.length_squared().max(f32::MIN_POSITIVE)).clamp(0.0, 1.0);
        let distance = (a + edge * t).distance_squared(p);
        if distance < best.0 {
            let mut weights = Vec3::ZERO;
            weights[i] = 1.0 - t;
            weights[j] = t;
            best = (distance, weights);
        }
    }
    best.1
}

/// Rasterises every triangle (`uvs` per corner, three per triangle) into a `size`² layout.
pub fn rasterise(uvs: &[[f32; 2]], size: u32) -> Layout {
    let n = size as usize;
    let mut samples: Vec<Option<TexelSample>> = vec![None; n * n];
    // 0 empty, 1 touched only, 2 centre covered.
    let mut rank = vec![0u8; n * n];
    let mut overlapped = vec![false; n * n];
    for (triangle, corners) in uvs.chunks_exact(3).enumerate() {
        let mut points = [0, 1, 2].map(|k| texel_space(corners[k], size));
        let mut area = (points[1] - points[0]).perp_dot(points[2] - points[0]);
        if area == 0.0 || !area.is_finite() {
            continue;
        }
        // Counter-clockwise in texel space, so that every edge function is ≥ 0 inside.
        let mut order = [0usize, 1, 2];
        if area < 0.0 {
            points.swap(1, 2);
            order.swap(1, 2);
            area = -area;
        }
        let min = points[0].min(points[1]).min(points[2]);
        let max = points[0].max(points[1]).max(points[2]);
        let x0 = (min.x.floor().max(0.0)) as usize;
        let y0 = (min.y.floor().max(0.0)) as usize;
        let x1 = (max.x.ceil().min(size as f32)) as usize;
        let y1 = (max.y.ceil().min(size as f32)) as usize;
        // Edge functions e(p) = (b − a) × (p − a); the texel square reaches the edge's inner
        // side when e at its centre plus half its extent along the edge normal is ≥ 0.
        let edges = [0, 1, 2].map(|k| (points[k], points[(k + 1) % 3]));
        for y in y0..y1 {
            for x in x0..x1 {
                let centre = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                let mut inside = true;
                let mut strictly = true;
                let mut touches = true;
                for (a, b) in edges {
                    let edge = b - a;
                    let e = edge.perp_dot(centre - a);
                    let reach = 0.5 * (edge.x.abs() + edge.y.abs());
                    inside &= e >= 0.0;
                    strictly &= e > 1e-4 * area.sqrt();
                    touches &= e + reach >= 0.0;
                }
                if !touches {
                    continue;
                }
                let texel = y * n + x;
                let new_rank = if inside { 2 } else { 1 };
                if strictly && rank[texel] == 2 {
                    overlapped[texel] = true;
                }
                if new_rank <= rank[texel] {
                    continue;
                }
                rank[texel] = new_rank;
                let weights = nearest_weights(centre, points);
                // Back to the triangle's own corner order.
                let mut ordered = Vec3::ZERO;
                for (slot, &corner) in order.iter().enumerate() {
                    ordered[corner] = weights[slot];
                }
                samples[texel] = Some(TexelSample {
                    triangle: triangle as u32,
                    weights: ordered,
                });
            }
        }
    }
    Layout {
        size,
        centre_covered: rank.iter().filter(|&&r| r == 2).count(),
        samples,
        overlapping: overlapped.iter().filter(|&&o| o).count(),
    }
}

/// Fills up to `padding` texels around every island (`None`: every empty texel) with the
/// value of the nearest baked texel, breadth first; what is left keeps `background`.
pub fn pad<T: Copy>(
    size: u32,
    values: &mut [T],
    baked: &[bool],
    padding: Option<u32>,
    background: T,
) {
    let n = size as usize;
    let mut distance = vec![u32::MAX; n * n];
    let mut queue = VecDeque::new();
    for (texel, &is_baked) in baked.iter().enumerate() {
        if is_baked {
            distance[texel] = 0;
            queue.push_back(texel);
        } else {
            values[texel] = background;
        }
    }
    let limit = padding.unwrap_or(u32::MAX);
    while let Some(texel) = queue.pop_front() {
        let d = distance[texel];
        if d >= limit {
            continue;
        }
        let (x, y) = (texel % n, texel / n);
        let neighbours = [
            (x > 0).then(|| texel - 1),
            (x + 1 < n).then(|| texel + 1),
            (y > 0).then(|| texel - n),
            (y + 1 < n).then(|| texel + n),
        ];
        for next in neighbours.into_iter().flatten() {
            if distance[next] == u32::MAX {
                distance[next] = d + 1;
                values[next] = values[texel];
                queue.push_back(next);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_square_covers_every_texel_once() {
        let uvs = [
            [0.0, 0.0],
            [1.0, 0.0],
            [1.0, 1.0],
            [0.0, 0.0],
            [1.0, 1.0],
            [0.0, 1.0],
        ];
        let layout = rasterise(&uvs, 16);
        assert!(layout.samples.iter().all(Option::is_some));
        assert_eq!(layout.overlapping, 0);
        assert_eq!(layout.centre_covered, 256);
        for (texel, sample) in layout.samples.iter().enumerate() {
            let sample = sample.expect("covered");
            assert!((sample.weights.element_sum() - 1.0).abs() < 1e-5);
            assert!(sample.weights.min_element() >= -1e-5);
            // The weights give back the texel's centre in UV (v up, row 0 at v = 1).
            let corners = &uvs[3 * sample.triangle as usize..3 * sample.triangle as usize + 3];
            let uv = (0..3).fold(Vec2::ZERO, |uv, k| {
                uv + Vec2::from(corners[k]) * sample.weights[k]
            });
            let (x, y) = ((texel % 16) as f32, (texel / 16) as f32);
            let centre = Vec2::new((x + 0.5) / 16.0, 1.0 - (y + 0.5) / 16.0);
            assert!(
                uv.distance(centre) < 1e-5,
                "texel {texel}: {uv} against {centre}"
            );
        }
    }

    #[test]
    fn coverage_is_conservative_and_overlaps_count() {
        // A thin triangle crossing texel centres of no row still bakes the texels it touches.
        let sliver = [[0.1, 0.52], [0.9, 0.52], [0.9, 0.53]];
        let layout = rasterise(&sliver, 8);
        assert_eq!(layout.centre_covered, 0);
        assert!(layout.samples.iter().flatten().count() >= 3);
        // The same triangle twice: every centre it covers overlaps.
        let twice = [
            [0.0, 0.0],
            [1.0, 0.0],
            [0.0, 1.0],
            [0.0, 0.0],
            [1.0, 0.0],
            [0.0, 1.0],
        ];
        let layout = rasterise(&twice, 8);
        assert!(layout.overlapping >= 20, "{}", layout.overlapping);
        assert!(layout.overlapping <= layout.centre_covered);
    }

    #[test]
    fn padding_fills_outward() {
        let mut values = vec![0u8; 25];
        let mut baked = vec![false; 25];
        baked[12] = true;
        values[12] = 7;
        pad(5, &mut values, &baked, Some(1), 9);
        assert_eq!(values[12], 7);
        assert_eq!([values[7], values[11], values[13], values[17]], [7; 4]);
        assert_eq!(values[0], 9);
        pad(5, &mut values, &baked, None, 9);
        assert!(values.iter().all(|&v| v == 7));
    }
}
