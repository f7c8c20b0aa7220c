//! Points sorted into a grid of square buckets by one counting sort: a spatial index
//! built in linear time without hashing, for questions about a few points among millions
//! (which input point is at a crossing) or about every point's close neighbours (which
//! soundings have another within the merge tolerance).

/// Points sorted into square buckets over their bounding box.
pub struct BucketGrid {
    origin: [f64; 2],
    inverse_size: f64,
    columns: usize,
    rows: usize,
    /// Points of bucket `k` are `ids[start[k]..start[k + 1]]`, in increasing id order.
    start: Vec<u32>,
    ids: Vec<u32>,
}

impl BucketGrid {
    /// Buckets of about two points each, and at least `min_size` wide (so that a window of
    /// half that reach meets at most 2 x 2 buckets).
    pub fn new(points: &[[f64; 2]], min_size: f64) -> Self {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in points {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let n = points.len().max(1) as f64;
        let (width, height) = ((hi[0] - lo[0]).max(0.0), (hi[1] - lo[1]).max(0.0));
        // About two points per bucket; a flat or empty box gets a row of buckets.
        let area = width * height;
        let mut size = if area > 0.0 {
            (2.0 * area / n).sqrt()
        } else {
            (width.max(height) / n).max(f64::MIN_POSITIVE)
        }
        .max(min_size);
        // A long thin box would get a bucket per point along its length and more: at most
        // about one bucket per point.
        let count = |extent: f64, size: f64| ((extent / size) as usize).saturating_add(1);
        while count(width, size).saturating_mul(count(height, size)) > points.len() + 16 {
            size *= 2.0;
        }
        let inverse_size = 1.0 / size;
        let (columns, rows) = (count(width, size), count(height, size));
        let mut grid = BucketGrid {
            origin: if points.is_empty() { [0.0; 2] } else { lo },
            inverse_size,
            columns,
            rows,
            start: vec![0; columns * rows + 1],
            ids: vec![0; points.len()],
        };
        let buckets: Vec<u32> = points.iter().map(|&p| grid.bucket(p) as u32).collect();
        for &b in &buckets {
            grid.start[b as usize + 1] += 1;
        }
        for k in 1..grid.start.len() {
            grid.start[k] += grid.start[k - 1];
        }
        let mut fill = grid.start.clone();
        for (i, &b) in buckets.iter().enumerate() {
            grid.ids[fill[b as usize] as usize] = i as u32;
            fill[b as usize] += 1;
        }
        grid
    }

    /// Column (or row) of a coordinate, clamped into the grid: monotone in `v`, so the
    /// buckets of a window's corners bound the buckets of every point inside it.
    #[inline]
    fn slot(&self, v: f64, axis: usize, count: usize) -> usize {
        let t = ((v - self.origin[axis]) * self.inverse_size).floor();
        if t > 0.0 {
            (t as usize).min(count - 1)
        } else {
            0
        }
    }

    #[inline]
    fn bucket(&self, p: [f64; 2]) -> usize {
        self.slot(p[1], 1, self.rows) * self.columns + self.slot(p[0], 0, self.columns)
    }

    /// The side of a bucket.
    pub fn bucket_size(&self) -> f64 {
        1.0 / self.inverse_size
    }

    /// The half-width of the windows `for_each_near_segment` uses along a segment of
    /// `length` when asked for `reach`: every point within half of it is visited.
    pub fn segment_reach(&self, length: f64, reach: f64) -> f64 {
        let most = 2 * (self.columns + self.rows) + 1;
        reach.max(self.bucket_size()).max(length / most as f64)
    }

    /// Calls `f` with every point id in the buckets meeting the boxes of half-width
    /// `reach` (at least) centred along the segment p–q: every point within `reach / 2`
    /// of the segment, and some more, possibly several times.
    ///
    /// Windows are a bucket apart (or `reach`), but never more than the grid has buckets
    /// across: a grid of a few points has tiny buckets, and a long segment would
    /// otherwise be cut into billions of windows.
    pub fn for_each_near_segment(
        &self,
        p: [f64; 2],
        q: [f64; 2],
        reach: f64,
        mut f: impl FnMut(u32),
    ) {
        let length = (q[0] - p[0]).hypot(q[1] - p[1]);
        let reach = self.segment_reach(length, reach);
        let steps = (length / reach).ceil().max(1.0) as usize;
        for k in 0..=steps {
            let t = k as f64 / steps as f64;
            let x = [p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])];
            self.for_each_near(x, reach, &mut f);
        }
    }

    /// Calls `f` with every point id in the buckets meeting the box `x ± reach`.
    pub fn for_each_near(&self, x: [f64; 2], reach: f64, mut f: impl FnMut(u32)) {
        let (c0, c1) = (
            self.slot(x[0] - reach, 0, self.columns),
            self.slot(x[0] + reach, 0, self.columns),
        );
        let (r0, r1) = (
            self.slot(x[1] - reach, 1, self.rows),
            self.slot(x[1] + reach, 1, self.rows),
        );
        for r in r0..=r1 {
            for c in c0..=c1 {
                let k = r * self.columns + c;
                for &i in &self.ids[self.start[k] as usize..self.start[k + 1] as usize] {
                    f(i);
                }
            }
        }
    }
}

#[cfg(test)]
mod test {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn bucket_grid_finds_every_point_in_a_window(
            points in prop::collection::vec(
                ((0..8i32).prop_map(|v| 300_000.0 + v as f64 * 0.25), -1.0..3.0f64)
                    .prop_map(|(x, y)| [x, y]),
                0..60,
            ),
            flat in any::<bool>(),
            x in [299_999.0..300_003.0f64, -2.0..4.0f64],
            reach in prop::sample::select(vec![1e-9, 0.1, 0.3, 5.0]),
            min_size in prop::sample::select(vec![0.0, 0.2, 10.0]),
        ) {
            // Flat: every point on one line, the box of zero height.
            let points: Vec<[f64; 2]> =
                points.into_iter().map(|p| if flat { [p[0], 7.0] } else { p }).collect();
            let grid = BucketGrid::new(&points, min_size);
            let mut found = Vec::new();
            grid.for_each_near(x, reach, |i| found.push(i));
            for (i, p) in points.iter().enumerate() {
                if (p[0] - x[0]).abs() <= reach && (p[1] - x[1]).abs() <= reach {
                    prop_assert!(found.contains(&(i as u32)), "point {} missed", i);
                }
            }
            found.sort_unstable();
            found.dedup();
            prop_assert!(found.iter().all(|&i| (i as usize) < points.len()));
        }

    }
}
