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
    let mut order: Vec<u32> = (0..points.len() as u32).collect();
    // Sorting by position, then index, makes the first of each run the first occurrence.
    order.sort_unstable_by(|&i, &j| {
        // Adding 0.0 turns -0.0 into 0.0, so both sort into the same run.
        let (p, q) = (points[i as usize], points[j as usize]);
        (p[0] + 0.0)
            .total_cmp(&(q[0] + 0.0))
            .then((p[1] + 0.0).total_cmp(&(q[1] + 0.0)))
            .then(i.cmp(&j))
    });
    let mut rep: Vec<u32> = (0..points.len() as u32).collect();
    let mut run_start = 0usize;
    for k in 1..order.len() {
        let (first, here) = (order[run_start] as usize, order[k] as usize);
        if same_position(points[first], points[here]) {
            rep[here] = first as u32;
        } else {
            run_start = k;
        }
    }
    rep
}

#[inline]
fn same_position(p: [f64; 2], q: [f64; 2]) -> bool {
    p[0] == q[0] && p[1] == q[1]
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
