//! Insertion order: biased randomised insertion order (BRIO) with Hilbert order inside
//! each round (Amenta, Choi & Rote 2003).
//!
//! Random order alone keeps the expected work linear but makes every walk long and every
//! memory access a cache miss; Hilbert order alone makes walks short but can build long
//! skinny intermediate triangulations. Rounds of doubling size, each sorted along the
//! Hilbert curve, give both. The shuffle uses a fixed seed, so the order (and therefore
//! the triangulation of cocircular points) is the same on every run.

/// Hilbert index of (x, y) in [0, 2^order)² (order <= 31).
///
/// The curve is walked from the top bit down with its orientation as two flags (swap the
/// axes, complement the bits): every sub-quadrant's frame is one of those four, so there is
/// no need to transform the remaining bits of x and y, and the loop body has no branches
/// worth mispredicting. Same curve as the textbook "rotate the quadrant" formulation.
pub fn hilbert_index(x: u32, y: u32, order: u32) -> u64 {
    let mut d: u64 = 0;
    let (mut swap, mut flip) = (0u32, 0u32);
    for level in (0..order).rev() {
        let (bx, by) = ((x >> level) & 1, (y >> level) & 1);
        // The bits in the current quadrant's own frame.
        let rx = (bx ^ ((bx ^ by) & swap)) ^ flip;
        let ry = (by ^ ((bx ^ by) & swap)) ^ flip;
        d = (d << 2) | u64::from((3 * rx) ^ ry);
        // The lower-left and lower-right quadrants are traversed transposed, the
        // lower-right one also reflected.
        let turn = ry ^ 1;
        swap ^= turn;
        flip ^= turn & rx;
    }
    d
}

const HILBERT_ORDER: u32 = 16;

/// Hilbert keys of `points` on a 2^16 grid over their bounding box.
pub fn hilbert_keys(points: &[[f64; 2]], ids: &[u32]) -> Vec<u64> {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for &i in ids {
        let p = points[i as usize];
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let cells = ((1u32 << HILBERT_ORDER) - 1) as f64;
    let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(f64::MIN_POSITIVE);
    let scale = cells / span;
    ids.iter()
        .map(|&i| {
            let p = points[i as usize];
            let gx = ((p[0] - lo[0]) * scale) as u32;
            let gy = ((p[1] - lo[1]) * scale) as u32;
            hilbert_index(gx, gy, HILBERT_ORDER)
        })
        .collect()
}

/// Deterministic xorshift generator: the shuffle must be the same on every run.
struct XorShift(u64);

impl XorShift {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
}

/// Smallest round; below this a round is not worth sorting.
const FIRST_ROUND: usize = 64;

/// The BRIO order of `ids` (a permutation of them).
///
/// The Hilbert keys are computed once, over the bounding box of all `ids`, while reading
/// the points in the order given: computed per round after the shuffle, every key read a
/// point at a random address, which cost more than the sorting (a cache miss per point at
/// 1e6). Keys then travel with their ids through the shuffle.
pub fn brio_order(points: &[[f64; 2]], ids: &[u32]) -> Vec<u32> {
    let keys = hilbert_keys(points, ids);
    let mut keyed: Vec<(u64, u32)> = keys.into_iter().zip(ids.iter().copied()).collect();
    let mut rng = XorShift(0x9E37_79B9_7F4A_7C15);
    for i in (1..keyed.len()).rev() {
        let j = (rng.next() % (i as u64 + 1)) as usize;
        keyed.swap(i, j);
    }
    // Rounds end at n, n/2, n/4, ... so each round is as large as all before it.
    let mut ends = vec![keyed.len()];
    while *ends.last().unwrap() > FIRST_ROUND {
        let last = *ends.last().unwrap();
        ends.push(last / 2);
    }
    ends.push(0);
    ends.reverse();
    for w in ends.windows(2) {
        keyed[w[0]..w[1]].sort_unstable();
    }
    keyed.into_iter().map(|(_, id)| id).collect()
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn hilbert_visits_each_cell_once_and_adjacently() {
        let order = 4;
        let n = 1u32 << order;
        let mut by_index = vec![(0u32, 0u32); (n * n) as usize];
        for x in 0..n {
            for y in 0..n {
                by_index[hilbert_index(x, y, order) as usize] = (x, y);
            }
        }
        for w in by_index.windows(2) {
            let dx = w[0].0.abs_diff(w[1].0);
            let dy = w[0].1.abs_diff(w[1].1);
            assert_eq!(dx + dy, 1, "{:?} -> {:?}", w[0], w[1]);
        }
    }

    /// The textbook formulation: transform the remaining bits at every level.
    fn hilbert_reference(mut x: u32, mut y: u32, order: u32) -> u64 {
        let mut d: u64 = 0;
        let mut s: u32 = 1 << (order - 1);
        while s > 0 {
            let rx = u32::from(x & s > 0);
            let ry = u32::from(y & s > 0);
            d += (s as u64) * (s as u64) * ((3 * rx) ^ ry) as u64;
            if ry == 0 {
                if rx == 1 {
                    x = !x;
                    y = !y;
                }
                std::mem::swap(&mut x, &mut y);
            }
            s >>= 1;
        }
        d
    }

    #[test]
    fn hilbert_matches_the_reference() {
        let mut s = 12345u64;
        for _ in 0..10_000 {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let (x, y) = ((s as u32) & 0xffff, ((s >> 32) as u32) & 0xffff);
            assert_eq!(hilbert_index(x, y, 16), hilbert_reference(x, y, 16));
        }
    }

    #[test]
    fn brio_is_a_deterministic_permutation() {
        let pts: Vec<[f64; 2]> = (0..1000)
            .map(|i| [(i * 37 % 101) as f64, (i * 53 % 97) as f64])
            .collect();
        let ids: Vec<u32> = (0..1000).collect();
        let a = brio_order(&pts, &ids);
        let b = brio_order(&pts, &ids);
        assert_eq!(a, b);
        let mut sorted = a.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, ids);
    }
}
