//! Checks at the boundary, and merging of exact duplicate points.

use crate::error::Error;

/// The smallest nonzero coordinate magnitude accepted.
///
/// Shewchuk's predicates are exact only while no intermediate value underflows or
/// overflows. Nonzero coordinates of at least 2^-150 differ by at least 2^-202 where they
/// differ, so incircle's degree-4 terms, tails included, stay above 2^-808 and the
/// smallest parts of their expansions far above the 2^-1022 where underflow begins. At
/// 1e-80 m the refinement's walks looped for ever on wrong signs.
pub const MIN_MAGNITUDE: f64 = 1.0 / (1u128 << 100) as f64 / (1u64 << 50) as f64;
/// The largest coordinate magnitude accepted (degree-4 terms stay below 2^606).
pub const MAX_MAGNITUDE: f64 = (1u128 << 100) as f64 * (1u64 << 50) as f64;

/// Every coordinate finite and 0 or of a magnitude the predicates handle exactly, every
/// segment index inside `0..n_points`.
pub fn check_input(points: &[[f64; 2]], segments: &[[i64; 2]]) -> Result<(), Error> {
    if let Some(index) = points
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(Error::NonFinite { index });
    }
    let usable = |x: f64| x == 0.0 || (MIN_MAGNITUDE..=MAX_MAGNITUDE).contains(&x.abs());
    if let Some(index) = points.iter().position(|p| !(usable(p[0]) && usable(p[1]))) {
        let p = points[index];
        let value = if usable(p[0]) { p[1] } else { p[0] };
        return Err(Error::MagnitudeOutOfRange { index, value });
    }
    let n_points = points.len();
    for (segment, s) in segments.iter().enumerate() {
        for &index in s {
            if index < 0 || index as usize >= n_points {
                return Err(Error::SegmentIndexOutOfRange {
                    segment,
                    index,
                    n_points,
                });
            }
        }
    }
    Ok(())
}

/// For each point, itself if it is the first occurrence of its position, otherwise the
/// index of that first occurrence. -0.0 and 0.0 are the same position.
pub fn duplicate_of(points: &[[f64; 2]]) -> Vec<u32> {
    // Sorting by position, then index, makes the first of each run the first occurrence.
    // Integer keys sort several times faster than a comparator over the coordinates.
    let mut keyed: Vec<(u64, u64, u32)> = points
        .iter()
        .enumerate()
        .map(|(i, p)| (sortable_bits(p[0]), sortable_bits(p[1]), i as u32))
        .collect();
    keyed.sort_unstable();
    let mut rep: Vec<u32> = (0..points.len() as u32).collect();
    let mut run_start = 0usize;
    for k in 1..keyed.len() {
        let (first, here) = (keyed[run_start], keyed[k]);
        if (first.0, first.1) == (here.0, here.1) {
            rep[here.2 as usize] = first.2;
        } else {
            run_start = k;
        }
    }
    rep
}

/// Bits of a finite f64 as a u64 in the same order as the numbers; -0.0 maps like 0.0
/// (adding 0.0 turns -0.0 into 0.0).
#[inline]
fn sortable_bits(x: f64) -> u64 {
    let bits = (x + 0.0).to_bits();
    if bits >> 63 == 1 {
        !bits
    } else {
        bits | (1 << 63)
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn magnitudes_the_predicates_cannot_handle_name_the_index() {
        assert_eq!(MIN_MAGNITUDE, 2f64.powi(-150));
        assert_eq!(MAX_MAGNITUDE, 2f64.powi(150));
        let ok = [[0.0, -0.0], [MIN_MAGNITUDE, -MAX_MAGNITUDE], [1.0, 5e6]];
        assert_eq!(check_input(&ok, &[]), Ok(()));
        for bad in [5e-324, 1e-50, -1e-46, 1e46, -2e45] {
            let pts = [[0.0, 0.0], [1.0, 1.0], [2.0, bad]];
            assert_eq!(
                check_input(&pts, &[]),
                Err(Error::MagnitudeOutOfRange {
                    index: 2,
                    value: bad
                })
            );
        }
        let msg = check_input(&[[1e-60, 0.0]], &[]).unwrap_err().to_string();
        assert!(msg.starts_with("points[0] has coordinate 1e-60"), "{msg}");
    }

    #[test]
    fn non_finite_names_the_index() {
        let pts = [[0.0, 0.0], [1.0, f64::NAN]];
        assert_eq!(check_input(&pts, &[]), Err(Error::NonFinite { index: 1 }));
    }

    #[test]
    fn out_of_range_names_segment_and_index() {
        let pts = [[0.0, 0.0], [1.0, 0.0]];
        let err = check_input(&pts, &[[0, 1], [1, 2]]).unwrap_err();
        assert_eq!(
            err.to_string(),
            "segments[1] refers to point 2, outside 0..2"
        );
        assert!(check_input(&pts, &[[-1, 0]]).is_err());
    }

    #[test]
    fn sortable_bits_keep_order() {
        let xs = [-1e300, -2.5, -1e-300, 0.0, 1e-300, 3.0, 5e6, 1e300];
        for w in xs.windows(2) {
            assert!(sortable_bits(w[0]) < sortable_bits(w[1]), "{w:?}");
        }
        assert_eq!(sortable_bits(-0.0), sortable_bits(0.0));
    }

    #[test]
    fn duplicates_point_at_first_occurrence() {
        let pts = [
            [1.0, 1.0],
            [0.0, 0.0],
            [1.0, 1.0],
            [-0.0, 0.0],
            [1.0, 1.0],
            [-0.0, 5.0],
            [0.0, -0.0],
        ];
        assert_eq!(duplicate_of(&pts), vec![0, 1, 0, 1, 0, 5, 1]);
    }
}
