//! Exact geometric predicates.
//!
//! Both predicates are evaluated on the stored `f64` coordinates with Shewchuk's adaptive
//! exact arithmetic (the `robust` crate), so their *sign* is always right, whatever the
//! magnitude of the coordinates (UTM northings near 5e6 with millimetre spacing included).
//! Constructions (circumcentres, cut points) are not exact; they are computed in a local
//! frame (see `etcm.rs`) and then checked with these predicates.

use robust::Coord;

#[inline]
fn coord(p: [f64; 2]) -> Coord<f64> {
    Coord { x: p[0], y: p[1] }
}

/// Positive when `a`, `b`, `c` turn counter-clockwise, negative when clockwise, zero when
/// collinear. The magnitude is twice the signed area (approximately).
#[inline]
pub fn orient2d(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    robust::orient2d(coord(a), coord(b), coord(c))
}

/// Positive when `d` lies strictly inside the circle through the counter-clockwise
/// triangle `a`, `b`, `c`; negative outside; zero on the circle.
#[inline]
pub fn incircle(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> f64 {
    robust::incircle(coord(a), coord(b), coord(c), coord(d))
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn orient_signs() {
        assert!(orient2d([0.0, 0.0], [1.0, 0.0], [0.0, 1.0]) > 0.0);
        assert!(orient2d([0.0, 0.0], [0.0, 1.0], [1.0, 0.0]) < 0.0);
        assert_eq!(orient2d([0.0, 0.0], [1.0, 1.0], [2.0, 2.0]), 0.0);
    }

    #[test]
    fn orient_exact_near_utm() {
        // Points exactly on the line y = x + 4.5e6 at UTM magnitude, spaced 1/1024 m: naive
        // evaluation gets the sign wrong for many of these, the adaptive one returns zero.
        let base = [500_000.0, 5_000_000.0];
        for k in 1..200 {
            let t = k as f64 / 1024.0;
            let a = base;
            let b = [base[0] + 1.0, base[1] + 1.0];
            let c = [base[0] + t, base[1] + t];
            assert_eq!(orient2d(a, b, c), 0.0, "k = {k}");
        }
    }

    #[test]
    fn incircle_cocircular_grid() {
        let a = [0.0, 0.0];
        let b = [1.0, 0.0];
        let c = [1.0, 1.0];
        assert_eq!(incircle(a, b, c, [0.0, 1.0]), 0.0);
        assert!(incircle(a, b, c, [0.5, 0.5]) > 0.0);
        assert!(incircle(a, b, c, [2.0, 2.0]) < 0.0);
    }

    #[test]
    fn incircle_exact_near_utm() {
        let o = [500_000.0, 5_000_000.0];
        let p = |x: f64, y: f64| [o[0] + x * 0.001, o[1] + y * 0.001];
        assert_eq!(
            incircle(p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0), p(0.0, 1.0)),
            0.0
        );
        assert!(incircle(p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0), p(0.5, 0.5)) > 0.0);
    }
}
