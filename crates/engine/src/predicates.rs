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
/// Only when that bound cannot decide does an exact evaluation follow: by integers where
/// the coordinates allow it (`incircle_on_lattice`, which returns only the sign, 1, -1 or
/// 0), else by the adaptive predicate.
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
    incircle_undecided(coord(a), coord(b), coord(c), coord(d))
}

/// The exact sign where the first stage could not decide. Kept out of line so that the
/// first stage stays small enough to inline into the walk and flip loops.
#[inline(never)]
fn incircle_undecided(a: Coord<f64>, b: Coord<f64>, c: Coord<f64>, d: Coord<f64>) -> f64 {
    let point = |p: Coord<f64>| [p.x, p.y];
    incircle_on_lattice(point(a), point(b), point(c), point(d))
        .unwrap_or_else(|| robust::incircle(a, b, c, d))
}

/// The exact sign of the incircle determinant (1, -1 or 0) by integer arithmetic, when
/// the six coordinate differences are exact and, scaled by one power of two, integers
/// of at most 52 bits; `None` otherwise.
///
/// Why: the tests the first stage cannot decide are nearly all exactly cocircular points
/// of gridded data (grids of soundings, 1 m multibeam exports), and there the adaptive
/// predicate runs its exact expansions to the end, zeroing several kilobytes of scratch
/// on each call: 57 % of the triangulation time of a 1000 x 1000 grid. Between nearby
/// points of similar magnitude the differences are exact (Sterbenz), and their bits then
/// span less than 53 bits, so the determinant is a sum of three products of 105-bit
/// integers, evaluated here in 256-bit two's complement.
fn incircle_on_lattice(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> Option<f64> {
    let diffs = [
        exact_difference(a[0], d[0])?,
        exact_difference(a[1], d[1])?,
        exact_difference(b[0], d[0])?,
        exact_difference(b[1], d[1])?,
        exact_difference(c[0], d[0])?,
        exact_difference(c[1], d[1])?,
    ];
    let [adx, ady, bdx, bdy, cdx, cdy] = integers_on_one_scale(diffs)?.map(i128::from);
    let alift = adx * adx + ady * ady;
    let blift = bdx * bdx + bdy * bdy;
    let clift = cdx * cdx + cdy * cdy;
    let det = Wide::product(alift, bdx * cdy - cdx * bdy)
        .plus(Wide::product(blift, cdx * ady - adx * cdy))
        .plus(Wide::product(clift, adx * bdy - bdx * ady));
    Some(det.signum())
}

/// `x - y` if the floating-point subtraction is exact (Knuth's two-difference: the
/// rounding error it recovers is zero), else `None`.
#[inline]
fn exact_difference(x: f64, y: f64) -> Option<f64> {
    let z = x - y;
    let y_virtual = x - z;
    let x_virtual = z + y_virtual;
    let error = (x - x_virtual) + (y_virtual - y);
    (error == 0.0).then_some(z)
}

/// The values times the one power of two that makes all of them integers with the
/// fewest bits, if those fit in 52 bits (so that squares and cross products of two fit
/// in 105 bits and the determinant's terms in 210).
fn integers_on_one_scale(values: [f64; 6]) -> Option<[i64; 6]> {
    const FRACTION_BITS: u32 = 52;
    const MAX_BITS: i32 = 52;
    // value = ±mantissa · 2^exponent, with the mantissa's implicit bit where there is one.
    let parts = values.map(|v| {
        let bits = v.to_bits();
        let biased = ((bits >> FRACTION_BITS) & 0x7ff) as i32;
        let fraction = bits & ((1u64 << FRACTION_BITS) - 1);
        let (mantissa, exponent) = if biased == 0 {
            (fraction, -1074)
        } else {
            (fraction | (1u64 << FRACTION_BITS), biased - 1075)
        };
        (v < 0.0, mantissa, exponent)
    });
    // The lowest set bit over all values fixes the scale; the highest then the width.
    let nonzero = parts.iter().filter(|p| p.1 != 0);
    let lowest = nonzero
        .clone()
        .map(|&(_, m, e)| e + m.trailing_zeros() as i32)
        .min();
    let Some(lowest) = lowest else {
        return Some([0; 6]);
    };
    let highest = nonzero
        .map(|&(_, m, e)| e + (64 - m.leading_zeros()) as i32)
        .max()
        .expect("a nonzero value");
    if highest - lowest > MAX_BITS {
        return None;
    }
    Some(parts.map(|(negative, mantissa, exponent)| {
        if mantissa == 0 {
            return 0;
        }
        // The shift drops only zero bits (exponent >= lowest - trailing zeros), and the
        // result has at most MAX_BITS bits.
        let magnitude = (mantissa >> (lowest - exponent).max(0)) << (exponent - lowest).max(0);
        if negative {
            -(magnitude as i64)
        } else {
            magnitude as i64
        }
    }))
}

/// A 256-bit two's-complement integer: `high · 2^128 + low`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Wide {
    high: u128,
    low: u128,
}

impl Wide {
    /// The exact product of two integers below 2^126 in magnitude.
    fn product(x: i128, y: i128) -> Wide {
        let (u, v) = (x.unsigned_abs(), y.unsigned_abs());
        let (u1, u0) = (u >> 64, u & u128::from(u64::MAX));
        let (v1, v0) = (v >> 64, v & u128::from(u64::MAX));
        let (p00, p01, p10, p11) = (u0 * v0, u0 * v1, u1 * v0, u1 * v1);
        // `middle` is below 3 · 2^64; what it holds from bit 64 up carries into `high`.
        let middle = (p00 >> 64) + (p01 & u128::from(u64::MAX)) + (p10 & u128::from(u64::MAX));
        let magnitude = Wide {
            high: p11 + (p01 >> 64) + (p10 >> 64) + (middle >> 64),
            low: (p00 & u128::from(u64::MAX)) | (middle << 64),
        };
        if (x < 0) != (y < 0) {
            magnitude.negated()
        } else {
            magnitude
        }
    }

    fn negated(self) -> Wide {
        let low = (!self.low).wrapping_add(1);
        Wide {
            high: (!self.high).wrapping_add(u128::from(low == 0)),
            low,
        }
    }

    fn plus(self, other: Wide) -> Wide {
        let (low, carry) = self.low.overflowing_add(other.low);
        Wide {
            high: self
                .high
                .wrapping_add(other.high)
                .wrapping_add(u128::from(carry)),
            low,
        }
    }

    fn signum(self) -> f64 {
        if (self.high as i128) < 0 {
            -1.0
        } else if self.high == 0 && self.low == 0 {
            0.0
        } else {
            1.0
        }
    }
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

    /// The inlined first stage gives robust's value bit for bit where it decides, and the
    /// same sign where it does not.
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
            if incircle_on_lattice(a, b, c, d) == Some(ours) {
                assert_eq!(ours, robust_sign(a, b, c, d), "{a:?} {b:?} {c:?} {d:?}");
            } else {
                assert_eq!(ours.to_bits(), theirs.to_bits(), "{a:?} {b:?} {c:?} {d:?}");
            }
        }
    }

    fn robust_sign(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> f64 {
        let det = robust::incircle(coord(a), coord(b), coord(c), coord(d));
        if det == 0.0 {
            0.0
        } else {
            det.signum()
        }
    }

    #[test]
    fn wide_products_and_sums_are_exact() {
        // Against i128 where the result fits, with every sign combination.
        for (x, y) in [
            (3i128, 5i128),
            (1 << 60, (1 << 62) + 7),
            (-(1 << 61) - 3, 1 << 63),
        ] {
            for (sx, sy) in [(1, 1), (1, -1), (-1, 1), (-1, -1)] {
                let w = Wide::product(sx * x, sy * y);
                let expected = sx * x * sy * y;
                assert_eq!(w.low, expected as u128, "{x} {y}");
                assert_eq!(w.high, if expected < 0 { u128::MAX } else { 0 });
            }
        }
        // (2^105 - 1)^2 = 2^210 - 2^106 + 1: the high half borrows one.
        let m = (1i128 << 105) - 1;
        let w = Wide::product(m, m);
        assert_eq!(w.high, (1u128 << 82) - 1);
        assert_eq!(w.low, 1u128.wrapping_sub(1u128 << 106));
        // x·y - x·y = 0 and the sign of a sum that only the high half decides.
        let zero = Wide::product(m, m).plus(Wide::product(-m, m));
        assert_eq!((zero.high, zero.low), (0, 0));
        assert_eq!(zero.signum(), 0.0);
        let tip = Wide::product(m, m).plus(Wide::product(-m, m - 1));
        assert_eq!(tip.signum(), 1.0);
        assert_eq!(
            Wide::product(-m, m).plus(Wide::product(m, m - 1)).signum(),
            -1.0
        );
    }

    #[test]
    fn lattice_scale_rejects_what_it_cannot_hold() {
        assert_eq!(exact_difference(1e16, 1.0), None);
        assert_eq!(
            exact_difference(500_000.1, 500_000.3),
            Some(500_000.1 - 500_000.3)
        );
        // 2^29 on a scale of 2^-23 is 2^52, an integer of 53 bits: too wide.
        let wide = [2f64.powi(29), 2f64.powi(-23), 0.0, 0.0, 0.0, 0.0];
        assert_eq!(integers_on_one_scale(wide), None);
        let fits = [2f64.powi(28), -(2f64.powi(-23)), 0.75, 0.0, -3.0, 1.0];
        assert_eq!(
            integers_on_one_scale(fits),
            Some([1 << 51, -1, 3 << 21, 0, -3 << 23, 1 << 23])
        );
        assert_eq!(integers_on_one_scale([0.0; 6]), Some([0; 6]));
    }

    /// Exactly cocircular quadruples on lattices like those of gridded survey data (and
    /// their one-ulp perturbations): the integer path decides and agrees with robust.
    #[test]
    fn lattice_path_agrees_with_robust_on_grids() {
        let mut s = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move |n: u64| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s % n
        };
        let spacings = [1.0, 0.5, 0.25, 2.0, 5.0, 0.1, 0.01, 1.0 / 1024.0];
        let origins = [
            [0.0, 0.0],
            [500_000.0, 5_000_000.0],
            [323_456.78, 4_567_890.12],
            [-75.5, 38.25],
        ];
        let mut decided = 0;
        for _ in 0..200_000 {
            let h = spacings[next(spacings.len() as u64) as usize];
            let o = origins[next(origins.len() as u64) as usize];
            let at = |i: i64, j: i64| [o[0] + i as f64 * h, o[1] + j as f64 * h];
            let (ci, cj) = (next(40) as i64 - 20, next(40) as i64 - 20);
            let (u, v) = (next(6) as i64, next(6) as i64);
            // Eight lattice points at the same distance from the lattice point (ci, cj).
            let ring = [
                (u, v),
                (-v, u),
                (-u, -v),
                (v, -u),
                (v, u),
                (-u, v),
                (-v, -u),
                (u, -v),
            ];
            let mut pick = || {
                let (di, dj) = ring[next(8) as usize];
                at(ci + di, cj + dj)
            };
            let (a, b, c, mut d) = (pick(), pick(), pick(), pick());
            if next(3) == 0 {
                let k = next(2) as usize;
                d[k] = if next(2) == 0 {
                    d[k].next_up()
                } else {
                    d[k].next_down()
                };
            }
            if let Some(sign) = incircle_on_lattice(a, b, c, d) {
                decided += 1;
                assert_eq!(sign, robust_sign(a, b, c, d), "{a:?} {b:?} {c:?} {d:?}");
            }
        }
        // Most of these are decided here (the rest is left to robust).
        assert!(decided > 150_000, "{decided} decided");
    }

    proptest::proptest! {
        #[test]
        fn lattice_path_agrees_with_robust_on_any_points(
            pts in proptest::collection::vec((-1e7f64..1e7, -1e7f64..1e7), 4),
            snap in 0u32..4,
        ) {
            // Snapped to a coarse binary grid some of the time, so the path is taken.
            let q = |x: f64| if snap == 0 { x } else { (x / 2f64.powi(snap as i32 * 8)).round() };
            let p: Vec<[f64; 2]> = pts.iter().map(|&(x, y)| [q(x), q(y)]).collect();
            if let Some(sign) = incircle_on_lattice(p[0], p[1], p[2], p[3]) {
                proptest::prop_assert_eq!(sign, robust_sign(p[0], p[1], p[2], p[3]));
            }
            let ours = incircle(p[0], p[1], p[2], p[3]);
            let ours = if ours == 0.0 { 0.0 } else { ours.signum() };
            proptest::prop_assert_eq!(ours, robust_sign(p[0], p[1], p[2], p[3]));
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
