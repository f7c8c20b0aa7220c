//! The engine's precision model: the distances below which two features are the same.
//!
//! Every coordinate is a double, so a point computed on a line (a crossing, a Steiner
//! point) lies up to about one unit in the last place of the largest coordinate off it.
//! Exact predicates see that offset; refinement cannot resolve it (there may be no double
//! between the two sides). The engine therefore fixes one scale per call, from the input:
//!
//! ```text
//!   M  = the smallest power of two >= the largest |coordinate| of the input points
//!   ε  = 2^-52 · M       the spacing of doubles near M (at most), "an ulp of M"
//!   ρ  = 2^-44 · M = 256 ε   the snap distance
//!   δ  = 2^-40 · M = 16 ρ    the chain tolerance
//! ```
//!
//! * A vertex within ρ of the open interior of a constraint piece is put on that piece
//!   (noding splits the piece there). Afterwards no vertex lies within ρ of a piece it
//!   does not end, and a piece no longer than ρ is Gabriel: its diametral disc lies within
//!   ρ of it, so holds no other vertex, and the piece is an edge of every Delaunay
//!   triangulation of the vertices.
//! * A segment is embedded when a chain of constraint edges runs from one end to the
//!   other through every input point lying exactly on it, every vertex of the chain within
//!   δ of the segment. Snapping bends a chain by at most ρ per snap, and rounding adds a
//!   few ε; δ leaves room for a few nested snaps.
//!
//! At UTM coordinates (M = 2^23) ρ is 0.48 µm and δ 7.6 µm: far below anything a survey
//! resolves, far above the rounding of any construction (ρ / ε = 256).

/// ρ as a share of the magnitude M.
pub const SNAP_RELATIVE: f64 = 1.0 / (1u64 << 44) as f64;
/// δ as a share of the magnitude M.
pub const CHAIN_RELATIVE: f64 = 1.0 / (1u64 << 40) as f64;

/// The scale of one call (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Precision {
    /// M: a power of two at least as large as every input coordinate's magnitude.
    pub magnitude: f64,
}

impl Precision {
    /// The precision of `points` (the input points; their largest coordinate sets M).
    pub fn of(points: &[[f64; 2]]) -> Self {
        let largest = points
            .iter()
            .fold(0.0f64, |m, p| m.max(p[0].abs()).max(p[1].abs()));
        Precision::with_magnitude(largest)
    }

    /// The precision for coordinates up to `largest` in magnitude.
    pub fn with_magnitude(largest: f64) -> Self {
        let floor = crate::input::MIN_MAGNITUDE;
        let m = largest.max(floor);
        // The power of two at or above m (exact: only the exponent changes).
        let mut magnitude = 2f64.powi(m.log2().ceil() as i32);
        if magnitude < m {
            magnitude *= 2.0;
        }
        Precision { magnitude }
    }

    /// ρ: vertices closer than this to a piece lie on it.
    #[inline]
    pub fn snap(&self) -> f64 {
        self.magnitude * SNAP_RELATIVE
    }

    /// δ: how far a chain's vertices may lie from the segment they embed.
    #[inline]
    pub fn chain_tolerance(&self) -> f64 {
        self.magnitude * CHAIN_RELATIVE
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn magnitude_is_the_power_of_two_at_or_above_the_largest_coordinate() {
        assert_eq!(Precision::of(&[[3.0, -5.0]]).magnitude, 8.0);
        assert_eq!(Precision::of(&[[4.0, 1.0]]).magnitude, 4.0);
        assert_eq!(
            Precision::of(&[[500_000.0, 5_000_000.0]]).magnitude,
            8_388_608.0
        );
        assert_eq!(Precision::of(&[[0.3, 0.0]]).magnitude, 0.5);
        let tiny = Precision::of(&[[0.0, 0.0]]).magnitude;
        assert_eq!(tiny, crate::input::MIN_MAGNITUDE);
    }

    #[test]
    fn snap_and_chain_tolerances_at_utm() {
        let p = Precision::of(&[[512_345.6, 5_123_456.7]]);
        assert!((p.snap() - 4.768e-7).abs() < 1e-10, "{}", p.snap());
        assert_eq!(p.chain_tolerance(), 16.0 * p.snap());
        // 256 ulps of the largest coordinate.
        assert_eq!(p.snap(), 256.0 * f64::EPSILON * p.magnitude);
    }
}
