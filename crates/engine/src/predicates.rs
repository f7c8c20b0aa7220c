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
///
/// The first, floating-point stage is `robust::incircle`'s own, restated here so that it
/// inlines into the flip and walk loops (a call per test was 15 % of triangulation time):
/// the same operations in the same order, so the same value, and the same error bound.
/// Only when that bound cannot decide is the adaptive predicate called.
#[inline]
pub fn incircle(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> f64 {
    // Shewchuk's bound for the first stage, with his epsilon (half an ulp of 1).
    const HALF_ULP: f64 = f64::EPSILON / 2.0;
    const FIRST_STAGE_BOUND: f64 = (10.0 + 96.0 * HALF_ULP) * HALF_ULP;
    let (adx, bdx, cdx) = (a[0] - d[0], b[0] - d[0], c[0] - d[0]);
    let (ady, bdy, cdy) = (a[1] - d[1], b[1] - d[1], c[1] - d[1]);
    let (bdxcdy, cdxbdy) = (bdx * cdy, cdx * bdy);
    let alift = adx * adx + ady * ady;
    let (cdxady, adxcdy) = (cdx * ady, adx * cdy);
    let blift = bdx * bdx + bdy * bdy;
    let (adxbdy, bdxady) = (adx * bdy, bdx * ady);
    let clift = cdx * cdx + cdy * cdy;
    let det = alift * (bdxcdy - cdxbdy) + blift * (cdxady - adxcdy) + clift * (adxbdy - bdxady);
    let permanent = (bdxcdy.abs() + cdxbdy.abs()) * alift
        + (cdxady.abs() + adxcdy.abs()) * blift
        + (adxbdy.abs() + bdxady.abs()) * clift;
    let bound = FIRST_STAGE_BOUND * permanent;
    if det > bound || -det > bound {
        return det;
    }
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

    /// The inlined first stage gives robust's value bit for bit, decided or not.
    #[test]
    fn incircle_matches_robust_exactly() {
        let mut s = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for k in 0..20_000 {
            // Alternately random and nearly cocircular (a grid at UTM magnitude).
            let base = if k % 2 == 0 {
                [0.0, 0.0]
            } else {
                [500_000.0, 5_000_000.0]
            };
            let mut p = || {
                if k % 4 < 2 {
                    [base[0] + next(), base[1] + next()]
                } else {
                    let (i, j) = ((next() * 4.0).floor(), (next() * 4.0).floor());
                    [base[0] + i / 1024.0, base[1] + j / 1024.0]
                }
            };
            let (a, b, c, d) = (p(), p(), p(), p());
            let ours = incircle(a, b, c, d);
            let theirs = robust::incircle(coord(a), coord(b), coord(c), coord(d));
            assert_eq!(ours.to_bits(), theirs.to_bits(), "{a:?} {b:?} {c:?} {d:?}");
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
