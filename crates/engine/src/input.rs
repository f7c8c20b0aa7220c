//! Checks at the boundary, and merging of exact duplicate points.

use crate::error::Error;

/// Every coordinate finite, every segment index inside `0..n_points`.
pub fn check_input(points: &[[f64; 2]], segments: &[[i64; 2]]) -> Result<(), Error> {
    if let Some(index) = points
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(Error::NonFinite { index });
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
