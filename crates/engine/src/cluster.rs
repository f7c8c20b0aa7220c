//! Points close to each other: leader clustering (`merge_close`, for merging soundings
//! within a tolerance) and the nearest reference point within a tolerance
//! (`nearest_within`, for matching points between layers).
//!
//! "Within `tol`" is one floating-point formula everywhere, `dx*dx + dy*dy <= tol*tol`
//! evaluated in `f64` without fused operations (see [`within`]), so that a numpy brute
//! force written the same way agrees bit for bit, and `tol == 0` (exact equality) is handled
//! by comparing coordinates instead, where squaring tiny differences could underflow.
//!
//! Both use a hash of square cells. A pair within `tol` may be one rounding past `tol` in
//! exact arithmetic, and cell numbers are rounded too, so the cells to search are not taken
//! as "the 3×3 around the point's cell" but as the cells of the points `p ± reach` (with
//! `reach` a hair more than `tol`): cell numbering is monotone in the coordinate, so every
//! point within `tol` lies in that window whatever the rounding.

use crate::buckets::BucketGrid;
use crate::hash::{fast_map_with_capacity, FastMap};

/// Squared distance, evaluated as the documented formula (Rust never fuses `a*b + c`).
#[inline]
pub fn distance2(p: [f64; 2], q: [f64; 2]) -> f64 {
    let dx = p[0] - q[0];
    let dy = p[1] - q[1];
    dx * dx + dy * dy
}

/// Are `p` and `q` within `tol` of each other, in the sense used by this module?
#[inline]
pub fn within(p: [f64; 2], q: [f64; 2], tol: f64) -> bool {
    if tol == 0.0 {
        p[0] == q[0] && p[1] == q[1]
    } else {
        distance2(p, q) <= tol * tol
    }
}

/// Marks "no point" in the intrusive lists below.
const NONE: u32 = u32::MAX;

/// Cells are twice the tolerance wide: the search window (about `2·tol` across) then meets
/// 2×2 cells instead of 3×3, and hash look-ups, not distance tests, are the cost.
const CELL_FACTOR: f64 = 2.0;

/// Cell numbering and search windows for one tolerance.
#[derive(Clone, Copy)]
struct Cells {
    size: f64,
    reach: f64,
}

impl Cells {
    fn new(tol: f64) -> Self {
        debug_assert!(tol > 0.0 && tol.is_finite());
        // A pair passing `within` is at most about 3 ulps (relative) beyond `tol` in exact
        // arithmetic; 1e-12 covers that with room to spare and costs nothing.
        Cells {
            size: tol * CELL_FACTOR,
            reach: tol * (1.0 + 1e-12),
        }
    }

    /// Cell number along one axis. Monotone in `v` (division and floor are; the cast
    /// saturates), which is all the window argument needs.
    #[inline]
    fn slot(&self, v: f64) -> i64 {
        (v / self.size).floor() as i64
    }

    #[inline]
    fn cell(&self, p: [f64; 2]) -> (i64, i64) {
        (self.slot(p[0]), self.slot(p[1]))
    }

    /// Calls `f` for every cell that can hold a point within `tol` of `p`.
    #[inline]
    fn for_each_near(&self, p: [f64; 2], mut f: impl FnMut((i64, i64))) {
        let (x0, x1) = (self.slot(p[0] - self.reach), self.slot(p[0] + self.reach));
        let (y0, y1) = (self.slot(p[1] - self.reach), self.slot(p[1] + self.reach));
        for cx in x0..=x1 {
            for cy in y0..=y1 {
                f((cx, cy));
            }
        }
    }
}

/// Exact position as a hash key; `+ 0.0` folds -0.0 into 0.0, which compare equal.
#[inline]
fn position_key(p: [f64; 2]) -> (u64, u64) {
    ((p[0] + 0.0).to_bits(), (p[1] + 0.0).to_bits())
}

fn check_len(n: usize) {
    assert!(n < NONE as usize, "at most {} points", NONE - 1);
}

fn check_tol(tol: f64) {
    assert!(
        tol.is_finite() && tol >= 0.0,
        "tolerance must be finite and >= 0, got {tol}"
    );
}

/// Leader clustering in input order: point `i` joins the earliest leader within `tol`
/// (see [`within`]), or else becomes a leader itself (`leader[i] == i`).
///
/// Leaders are created in input order, so "earliest" is "lowest index". Every point is
/// within `tol` of its leader and leaders are pairwise farther apart than `tol`; a point may
/// be within `tol` of a later leader it did not join (clustering is not transitive).
/// Expected time is linear for coordinates that are finite; non-finite points only ever
/// lead themselves.
///
/// # Panics
/// If `tol` is negative, NaN or infinite, or there are `u32::MAX` points or more.
pub fn merge_close(points: &[[f64; 2]], tol: f64) -> Vec<u32> {
    check_tol(tol);
    check_len(points.len());
    if tol == 0.0 {
        return merge_exact(points);
    }
    let cells = Cells::new(tol);
    let tol2 = tol * tol;
    let mut leader = Vec::with_capacity(points.len());
    // Leaders only, in an arena of their own, as lists threaded from the head stored per
    // cell; a cell holds a bounded number of leaders because they are more than `tol`
    // apart. Keeping each leader's position beside its link costs one cache line per
    // leader visited instead of two (random input order makes every visit a miss).
    struct Leader {
        p: [f64; 2],
        index: u32,
        next: u32,
    }
    let mut arena: Vec<Leader> = Vec::new();
    let mut head: FastMap<(i64, i64), u32> = fast_map_with_capacity(points.len() / 4 + 16);
    for (i, &p) in points.iter().enumerate() {
        let mut best = NONE;
        cells.for_each_near(p, |cell| {
            let mut slot = head.get(&cell).copied().unwrap_or(NONE);
            while slot != NONE {
                let l = &arena[slot as usize];
                if l.index < best && distance2(p, l.p) <= tol2 {
                    best = l.index;
                }
                slot = l.next;
            }
        });
        if best == NONE {
            best = i as u32;
            let slot = arena.len() as u32;
            let next = head.insert(cells.cell(p), slot).unwrap_or(NONE);
            arena.push(Leader {
                p,
                index: best,
                next,
            });
        }
        leader.push(best);
    }
    leader
}

/// Which points have another point within `tol` (see [`within`]; `tol == 0`: another at
/// the same position).
///
/// Only these take part in [`merge_close`]: a point with no other within `tol` leads
/// itself and is within `tol` of no leader, so `merge_close` of the crowded points alone,
/// in their relative order, gives every point the leader it gets among all. For survey
/// soundings at a centimetre tolerance that is a handful of points, and this linear pass
/// (a bucket grid, no hashing) replaces a hash look-up per sounding in random order.
///
/// # Panics
/// If `tol` is negative, NaN or infinite, or there are `u32::MAX` points or more.
pub fn crowded(points: &[[f64; 2]], tol: f64) -> Vec<bool> {
    check_tol(tol);
    check_len(points.len());
    let mut out = vec![false; points.len()];
    if tol == 0.0 {
        let mut order: Vec<((u64, u64), u32)> = points
            .iter()
            .enumerate()
            .map(|(i, &p)| (position_key(p), i as u32))
            .collect();
        order.sort_unstable();
        for pair in order.windows(2) {
            if pair[0].0 == pair[1].0 {
                out[pair[0].1 as usize] = true;
                out[pair[1].1 as usize] = true;
            }
        }
        return out;
    }
    let reach = Cells::new(tol).reach;
    let FiniteGrid {
        finite,
        coords,
        grid,
    } = FiniteGrid::new(points, reach);
    for (k, &p) in coords.iter().enumerate() {
        if out[finite[k] as usize] {
            continue;
        }
        grid.for_each_near(p, reach, |j| {
            if j as usize != k && within(p, coords[j as usize], tol) {
                out[finite[k] as usize] = true;
                out[finite[j as usize] as usize] = true;
            }
        });
    }
    out
}

/// The finite points in a bucket grid whose windows of `reach` meet at most 2 x 2 buckets.
/// Non-finite points are within any tolerance of nothing and would stretch the grid's box.
struct FiniteGrid {
    /// Index of each gridded point among the caller's points.
    finite: Vec<u32>,
    coords: Vec<[f64; 2]>,
    grid: BucketGrid,
}

impl FiniteGrid {
    fn new(points: &[[f64; 2]], reach: f64) -> Self {
        let finite: Vec<u32> = (0..points.len() as u32)
            .filter(|&i| points[i as usize].iter().all(|v| v.is_finite()))
            .collect();
        let coords: Vec<[f64; 2]> = finite.iter().map(|&i| points[i as usize]).collect();
        let grid = BucketGrid::new(&coords, 2.0 * reach);
        FiniteGrid {
            finite,
            coords,
            grid,
        }
    }
}

fn merge_exact(points: &[[f64; 2]]) -> Vec<u32> {
    let mut first: FastMap<(u64, u64), u32> = fast_map_with_capacity(points.len());
    points
        .iter()
        .enumerate()
        .map(|(i, &p)| *first.entry(position_key(p)).or_insert(i as u32))
        .collect()
}

/// For each query, the reference point nearest to it among those within `tol` (see
/// [`within`]), or `None`. "Nearest" compares the computed squared distances; among equal
/// ones the lowest index wins.
///
/// # Panics
/// If `tol` is negative, NaN or infinite, or there are `u32::MAX` reference points or more.
pub fn nearest_within(reference: &[[f64; 2]], queries: &[[f64; 2]], tol: f64) -> Vec<Option<u32>> {
    check_tol(tol);
    check_len(reference.len());
    if reference.is_empty() {
        return vec![None; queries.len()];
    }
    if tol == 0.0 {
        let mut first: FastMap<(u64, u64), u32> = fast_map_with_capacity(reference.len());
        for (i, &p) in reference.iter().enumerate() {
            first.entry(position_key(p)).or_insert(i as u32);
        }
        return queries
            .iter()
            .map(|&q| first.get(&position_key(q)).copied())
            .collect();
    }
    let reach = Cells::new(tol).reach;
    let tol2 = tol * tol;
    // No hashing: for a million soundings and a few thousand line vertices, building a
    // hashed cell index was nearly all the cost.
    let FiniteGrid {
        finite,
        coords,
        grid,
    } = FiniteGrid::new(reference, reach);
    queries
        .iter()
        .map(|&q| {
            let mut best: Option<(f64, u32)> = None;
            grid.for_each_near(q, reach, |k| {
                let (r, j) = (coords[k as usize], finite[k as usize]);
                let d2 = distance2(q, r);
                let better = match best {
                    None => true,
                    Some((bd, bj)) => d2 < bd || (d2 == bd && j < bj),
                };
                if d2 <= tol2 && better {
                    best = Some((d2, j));
                }
            });
            best.map(|(_, j)| j)
        })
        .collect()
}

#[cfg(test)]
mod test {
    use super::*;
    use proptest::prelude::*;

    /// The definition: another point within `tol`, checked against every point.
    fn brute_crowded(points: &[[f64; 2]], tol: f64) -> Vec<bool> {
        (0..points.len())
            .map(|i| (0..points.len()).any(|j| j != i && within(points[i], points[j], tol)))
            .collect()
    }

    /// merge_close of the crowded points alone, spread back: the claim in `crowded`.
    fn merge_through_crowded(points: &[[f64; 2]], tol: f64) -> Vec<u32> {
        let mask = crowded(points, tol);
        let picked: Vec<u32> = (0..points.len() as u32)
            .filter(|&i| mask[i as usize])
            .collect();
        let sub: Vec<[f64; 2]> = picked.iter().map(|&i| points[i as usize]).collect();
        let mut out: Vec<u32> = (0..points.len() as u32).collect();
        for (k, l) in merge_close(&sub, tol).into_iter().enumerate() {
            out[picked[k] as usize] = picked[l as usize];
        }
        out
    }

    /// The definition, point by point, against every earlier leader.
    fn brute_merge(points: &[[f64; 2]], tol: f64) -> Vec<u32> {
        let mut leaders: Vec<u32> = Vec::new();
        let mut out = Vec::new();
        for (i, &p) in points.iter().enumerate() {
            match leaders
                .iter()
                .find(|&&j| within(p, points[j as usize], tol))
            {
                Some(&j) => out.push(j),
                None => {
                    leaders.push(i as u32);
                    out.push(i as u32);
                }
            }
        }
        out
    }

    fn brute_nearest(reference: &[[f64; 2]], q: [f64; 2], tol: f64) -> Option<u32> {
        let mut best: Option<(f64, u32)> = None;
        for (j, &r) in reference.iter().enumerate() {
            let d2 = distance2(q, r);
            if within(q, r, tol) && best.is_none_or(|(bd, _)| d2 < bd) {
                best = Some((d2, j as u32));
            }
        }
        best.map(|(_, j)| j)
    }

    #[test]
    fn empty() {
        assert!(merge_close(&[], 1.0).is_empty());
        assert!(merge_close(&[], 0.0).is_empty());
        assert_eq!(nearest_within(&[], &[[0.0, 0.0]], 1.0), vec![None]);
        assert!(nearest_within(&[[0.0, 0.0]], &[], 1.0).is_empty());
    }

    #[test]
    fn leaders_in_input_order() {
        // 1 is within tol of 0; 2 is within tol of 1 but not of 0, so it leads; 3 is within
        // tol of both leaders 0 and 2 and joins the earlier one.
        let pts = [[0.0, 0.0], [0.9, 0.0], [1.8, 0.0], [0.95, 0.1]];
        assert_eq!(merge_close(&pts, 1.0), vec![0, 0, 2, 0]);
    }

    #[test]
    fn distance_equal_to_tol_merges() {
        let pts = [[0.0, 0.0], [3.0, 4.0], [6.0, 8.0]];
        assert_eq!(merge_close(&pts, 5.0), vec![0, 0, 2]);
        let reference = [[0.0, 0.0], [30.0, 40.0]];
        assert_eq!(
            nearest_within(&reference, &[[3.0, 4.0]], 5.0),
            vec![Some(0)]
        );
        assert_eq!(nearest_within(&reference, &[[3.0, 4.0]], 4.99), vec![None]);
    }

    #[test]
    fn zero_tolerance_merges_exact_copies_only() {
        let pts = [
            [1.0, 2.0],
            [1.0, 2.0 + f64::EPSILON * 2.0],
            [1.0, 2.0],
            [-0.0, 0.0],
            [0.0, -0.0],
        ];
        assert_eq!(merge_close(&pts, 0.0), vec![0, 1, 0, 3, 3]);
        assert_eq!(
            nearest_within(&pts, &[[1.0, 2.0], [0.0, 0.0], [5.0, 5.0]], 0.0),
            vec![Some(0), Some(3), None]
        );
        // 1e-200 apart: the square underflows to 0, so the general formula would merge them.
        assert_eq!(merge_close(&[[0.0, 0.0], [1e-200, 0.0]], 0.0), vec![0, 1]);
    }

    #[test]
    fn negative_and_utm_coordinates() {
        let pts = [
            [-0.5, -0.5],
            [0.4, 0.4],
            [500_000.25, 5_000_000.5],
            [500_000.75, 5_000_000.5],
        ];
        assert_eq!(merge_close(&pts, 1.3), vec![0, 0, 2, 2]);
        assert_eq!(merge_close(&pts, 0.5), vec![0, 1, 2, 2]);
        assert_eq!(merge_close(&pts, 0.49), vec![0, 1, 2, 3]);
    }

    #[test]
    fn nearest_ties_go_to_lowest_index() {
        let reference = [[2.0, 0.0], [0.0, 0.0], [1.0, 1.0], [0.0, 0.0]];
        let q = [[1.0, 0.0], [0.0, 0.0], [10.0, 10.0]];
        assert_eq!(
            nearest_within(&reference, &q, 1.0),
            vec![Some(0), Some(1), None]
        );
    }

    #[test]
    fn merge_agrees_with_brute_force_at_cell_edges() {
        // Points on a lattice of the cell size and of the tolerance: distances equal to tol
        // everywhere, and many on cell boundaries.
        let tol = 0.1;
        let pts: Vec<[f64; 2]> = (0..400)
            .map(|k| [(k % 20) as f64 * tol, (k / 20) as f64 * tol * 0.5])
            .collect();
        assert_eq!(merge_close(&pts, tol), brute_merge(&pts, tol));
    }

    fn coordinates() -> impl Strategy<Value = Vec<[f64; 2]>> {
        // Few distinct values so that duplicates and distances of exactly tol are common.
        let grid = (-8i32..8).prop_map(|v| v as f64 * 0.25);
        let any = -3.0..3.0f64;
        prop_oneof![
            prop::collection::vec([grid.clone(), grid], 0..120),
            prop::collection::vec([any.clone(), any], 0..120),
        ]
    }

    fn tolerance() -> impl Strategy<Value = f64> {
        prop_oneof![Just(0.0), Just(0.25), Just(0.5), 0.0..2.0f64]
    }

    proptest! {
        #[test]
        fn merge_is_the_definition(points in coordinates(), tol in tolerance()) {
            let leader = merge_close(&points, tol);
            prop_assert_eq!(&leader, &brute_merge(&points, tol));
            for (i, &l) in leader.iter().enumerate() {
                let l = l as usize;
                prop_assert!(l <= i && leader[l] as usize == l);
                prop_assert!(within(points[i], points[l], tol));
            }
            let leaders: Vec<usize> = (0..points.len()).filter(|&i| leader[i] as usize == i).collect();
            for (k, &a) in leaders.iter().enumerate() {
                for &b in &leaders[k + 1..] {
                    prop_assert!(!within(points[a], points[b], tol), "leaders {} and {}", a, b);
                }
            }
        }

        #[test]
        fn crowded_is_the_definition_and_merges_alike(points in coordinates(), tol in tolerance()) {
            prop_assert_eq!(crowded(&points, tol), brute_crowded(&points, tol));
            prop_assert_eq!(merge_through_crowded(&points, tol), merge_close(&points, tol));
        }

        #[test]
        fn crowded_near_utm_merges_alike(
            offsets in prop::collection::vec([0..40i32, 0..40i32], 0..120),
            tol in prop_oneof![Just(0.0), Just(0.01), Just(0.02), 0.001..0.05f64],
        ) {
            let points: Vec<[f64; 2]> = offsets
                .iter()
                .map(|o| [512_345.67 + o[0] as f64 * 0.005, 5_012_345.67 + o[1] as f64 * 0.005])
                .collect();
            prop_assert_eq!(crowded(&points, tol), brute_crowded(&points, tol));
            prop_assert_eq!(merge_through_crowded(&points, tol), merge_close(&points, tol));
        }

        #[test]
        fn merge_near_utm_is_the_definition(
            offsets in prop::collection::vec([0..40i32, 0..40i32], 0..120),
            tol in prop_oneof![Just(0.01), Just(0.02), 0.001..0.05f64],
        ) {
            let points: Vec<[f64; 2]> = offsets
                .iter()
                .map(|o| [512_345.67 + o[0] as f64 * 0.005, 5_012_345.67 + o[1] as f64 * 0.005])
                .collect();
            prop_assert_eq!(merge_close(&points, tol), brute_merge(&points, tol));
        }

        #[test]
        fn nearest_is_brute_force(
            reference in coordinates(), queries in coordinates(), tol in tolerance()
        ) {
            let got = nearest_within(&reference, &queries, tol);
            for (k, &q) in queries.iter().enumerate() {
                prop_assert_eq!(got[k], brute_nearest(&reference, q, tol), "query {}", k);
            }
        }
    }
}
