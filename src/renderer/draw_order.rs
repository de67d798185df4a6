//! The order a frame's draws are submitted in: nearest first, so that the depth test rejects
//! the fragments of farther draws before they are shaded, wherever that cannot change the
//! picture.
//!
//! Submission order decides only ties: two fragments at one depth in one pixel, where the
//! first drawn wins (the depth test is LESS). Two draws whose depth ranges (their bounds'
//! corners, in the depth buffer's own values, with a margin above its precision) do not
//! overlap can never tie, so they may go in either order. The draws are sorted by their
//! nearest depth, and that order is kept only if every pair it swaps is such a pair; else
//! the frame keeps the file's order whole (a decal drawn after the wall it lies on stays
//! after it).

use glam::{DMat4, Vec3};

/// Depth-buffer values closer than this may round to one value (D24 steps by 6e-8, D32's
/// float by at most that near 1): ranges must be apart by more to be told apart.
const DEPTH_MARGIN: f64 = 1e-6;

/// A draw's depth range: the least and greatest depth-buffer value of its bounds' corners
/// under `model_view_projection`. A corner at or behind the eye gives the whole line: such a
/// draw is kept where the file put it relative to every other.
pub(crate) fn depth_range(model_view_projection: DMat4, (min, max): (Vec3, Vec3)) -> (f64, f64) {
    let mut range = (f64::INFINITY, f64::NEG_INFINITY);
    for corner in crate::scene::bounds_corners((min.as_dvec3(), max.as_dvec3())) {
        let clip = model_view_projection * corner.extend(1.0);
        if clip.w.is_nan() || clip.w <= 0.0 {
            return (f64::NEG_INFINITY, f64::INFINITY);
        }
        let depth = clip.z / clip.w;
        range = (range.0.min(depth), range.1.max(depth));
    }
    range
}

/// The submission order, nearest first (by each range's near end, ties in the file's
/// order), or `None` when that order would swap two draws whose ranges overlap.
pub(super) fn front_to_back(ranges: &[(f64, f64)]) -> Option<Vec<usize>> {
    let mut order: Vec<usize> = (0..ranges.len()).collect();
    order.sort_by(|&a, &b| ranges[a].0.total_cmp(&ranges[b].0));
    // Walk the new order; each draw must start beyond the far end of every draw placed before
    // it that the file had after it. A Fenwick tree over the file's positions, reversed, keeps
    // the greatest far end among the draws placed so far that the file has after a position.
    let n = ranges.len();
    let mut tree = vec![f64::NEG_INFINITY; n + 1];
    for &draw in &order {
        let (near, far) = ranges[draw];
        // Positions after `draw` in the file are positions 1..=n-1-draw reversed.
        let mut at = n - 1 - draw;
        let mut farthest = f64::NEG_INFINITY;
        while at > 0 {
            farthest = farthest.max(tree[at]);
            at &= at - 1;
        }
        if farthest > f64::NEG_INFINITY && farthest >= near - DEPTH_MARGIN {
            return None;
        }
        let mut at = n - draw;
        while at <= n {
            tree[at] = tree[at].max(far);
            at += at & at.wrapping_neg();
        }
    }
    Some(order)
}

/// Blended draws farthest first (glTF's BLEND, the sample viewer's order): by the middle of
/// each draw's depth range, ties in the frame's order. Takes (draw index, depth range) and
/// returns the draw indices in drawing order.
pub(crate) fn back_to_front(draws: &[(u32, (f64, f64))]) -> Vec<u32> {
    let mut order: Vec<(u32, f64)> = draws
        .iter()
        .map(|&(index, (near, far))| (index, 0.5 * (near + far)))
        .collect();
    order.sort_by(|a, b| b.1.total_cmp(&a.1));
    order.into_iter().map(|(index, _)| index).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn disjoint_ranges_go_nearest_first() {
        let ranges = [(0.9, 0.95), (0.5, 0.6), (0.7, 0.8)];
        assert_eq!(front_to_back(&ranges), Some(vec![1, 2, 0]));
    }

    #[test]
    fn a_swap_of_overlapping_ranges_keeps_the_files_order() {
        // The second starts nearer but reaches into the first's range: a tie is possible.
        assert_eq!(front_to_back(&[(0.5, 0.5), (0.4, 0.5)]), None);
        // Overlapping ranges already in nearest-first order are not swapped: kept.
        assert_eq!(front_to_back(&[(0.4, 0.5), (0.45, 0.6)]), Some(vec![0, 1]));
        // Within the margin counts as overlapping.
        assert_eq!(front_to_back(&[(0.5, 0.6), (0.1, 0.5 - 1e-7)]), None);
        assert_eq!(front_to_back(&[(0.5, 0.6), (0.1, 0.4)]), Some(vec![1, 0]));
    }

    #[test]
    fn a_draw_through_the_eye_is_never_moved_past_another() {
        let through = (f64::NEG_INFINITY, f64::INFINITY);
        assert_eq!(front_to_back(&[(0.5, 0.6), through]), None);
        assert_eq!(front_to_back(&[through, (0.5, 0.6)]), Some(vec![0, 1]));
    }

    #[test]
    fn only_pairs_the_file_ordered_the_other_way_are_checked() {
        // 2 moves before 1 and 0; it must clear both, and does; 1 and 0 overlap each other
        // but keep their file order.
        let ranges = [(0.6, 0.9), (0.7, 0.8), (0.1, 0.2)];
        assert_eq!(front_to_back(&ranges), Some(vec![2, 0, 1]));
        // Now 2 reaches into the ranges of the two it would move before.
        let ranges = [(0.6, 0.9), (0.7, 0.8), (0.1, 0.75)];
        assert_eq!(front_to_back(&ranges), None);
    }

    #[test]
    fn blended_draws_go_farthest_first_ties_in_order() {
        let draws = [
            (0, (0.2, 0.4)),
            (1, (0.5, 0.9)),
            (2, (0.1, 0.5)),
            (3, (0.6, 0.8)),
        ];
        // Middles 0.3, 0.7, 0.3, 0.7: the far pair first, each pair in the frame's order.
        assert_eq!(super::back_to_front(&draws), [1, 3, 0, 2]);
    }
}
