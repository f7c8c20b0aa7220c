//! The default limits of a refinement: how many Steiner points and how many edge flips
//! it may spend, from the input's size and, when that is not enough, its geometry.
//!
//! Refinement starts with `floor` (ten points per input point and segment, and 100 000
//! more: far above what ETCM needs on survey data). Should it reach that, the geometric
//! need of the input (`need`) is computed once and the budget raised to four times it, up
//! to `ceiling`. The need is Σ length / clearance over the units: bisection needs pieces
//! no longer than their distance to the nearest other vertex, so about that many points
//! away from small angles (ETCM far fewer). The ceiling, 64 points per input item and a
//! million more, stops inputs whose features lie closer than anything a survey resolves
//! (segments a hair apart over a long stretch, which need about length / gap points) in
//! seconds, with the budget error naming where, instead of running for hours.
//!
//! The work budget bounds the flips and the steps of the fan and path searches: 32 per
//! point of the Steiner budget. ETCM does a handful per point. A thousand per point is a
//! band of nearly collinear constraints, where every new point's cavity spans the band
//! and time grows with the square of the points, or a star of many rays through nearby
//! but distinct crossings (no shared apex, so no shared shells: about 1/angle points per
//! pair of neighbouring rays and doubling of the radius); the work budget ends them in
//! seconds, long before the point budget would.

use crate::buckets::BucketGrid;
use crate::noding::distance2_to_segment;
use crate::precision::Precision;

/// The budget a refinement starts with: `10 (N + M) + 100 000`.
pub fn floor(items: usize) -> usize {
    10 * items + 100_000
}

/// The most the default budget grows to: `64 (N + M) + 1 000 000`.
pub fn ceiling(items: usize) -> usize {
    64 * items + 1_000_000
}

/// The default budget for `items` input points and segments whose units need `need`
/// points (see [`need`]): four times the need, within [`floor`, `ceiling`].
pub fn grown(items: usize, need: f64) -> usize {
    let wanted = floor(items) as f64 + 4.0 * need;
    (wanted.min(ceiling(items) as f64) as usize).max(floor(items))
}

/// Work (edge flips, and triangles entered by the fan searches) refinement may do with a
/// Steiner budget of `points`.
pub fn work(points: usize) -> u64 {
    32 * points as u64 + 1_000_000
}

/// Σ over `units` (pairs of indices into `coords`) of ⌈length / clearance⌉, the clearance
/// of a unit being its distance to the nearest vertex of `coords` that is neither one of
/// its ends nor within 2ρ of one (those are clusters, which refinement embeds along paths,
/// without cuts), at least ρ, and at most as far as a bucket grid's window along the unit
/// looks (half a bucket: beyond that a unit needs few points anyway).
pub fn need(coords: &[[f64; 2]], units: &[[u32; 2]], precision: Precision) -> f64 {
    let rho = precision.snap();
    let grid = BucketGrid::new(coords, 0.0);
    let clear = 4.0 * rho * rho;
    let mut total = 0.0;
    for &[a, b] in units {
        let (p, q) = (coords[a as usize], coords[b as usize]);
        let length = (q[0] - p[0]).hypot(q[1] - p[1]);
        let reach = grid.segment_reach(length, 2.0 * rho);
        let mut nearest2 = (0.5 * reach) * (0.5 * reach);
        grid.for_each_near_segment(p, q, 2.0 * rho, |v| {
            if v == a || v == b {
                return;
            }
            let w = coords[v as usize];
            let (dp, dq) = ([w[0] - p[0], w[1] - p[1]], [w[0] - q[0], w[1] - q[1]]);
            if dp[0] * dp[0] + dp[1] * dp[1] > clear && dq[0] * dq[0] + dq[1] * dq[1] > clear {
                nearest2 = nearest2.min(distance2_to_segment(p, q, w));
            }
        });
        total += (length / nearest2.sqrt().max(rho)).ceil();
    }
    total
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn budget_grows_with_the_need_between_floor_and_ceiling() {
        assert_eq!(grown(10, 0.0), floor(10));
        assert_eq!(grown(10, 1000.0), floor(10) + 4000);
        assert_eq!(grown(10, 1e12), ceiling(10));
        assert!(work(floor(10)) > 32 * floor(10) as u64);
    }

    #[test]
    fn need_is_length_over_the_gap_to_the_nearest_vertex() {
        // A segment of length 10 with a point 0.01 beside its middle: 1000 pieces.
        let coords = [
            [0.0, 0.0],
            [10.0, 0.0],
            [5.0, 0.01],
            [5.0, 30.0],
            [-20.0, 40.0],
        ];
        let p = Precision::of(&coords);
        let n = need(&coords, &[[0, 1]], p);
        assert!((999.0..=1001.0).contains(&n), "{n}");
        // A point within 2ρ of an end is a cluster, not a gap.
        let rho = p.snap();
        let clustered = [
            [0.0, 0.0],
            [10.0, 0.0],
            [rho, rho],
            [5.0, 30.0],
            [-20.0, 40.0],
        ];
        assert!(need(&clustered, &[[0, 1]], p) < 100.0);
    }
}
