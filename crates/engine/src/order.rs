//! Insertion order: biased randomised insertion order (BRIO) with Hilbert order inside
//! each round (Amenta, Choi & Rote 2003), and duplicate detection on the same sort.
//!
//! Random order alone keeps the expected work linear but makes every walk long and every
//! memory access a cache miss; Hilbert order alone makes walks short but can build long
//! skinny intermediate triangulations. Rounds that grow geometrically, each sorted along
//! the Hilbert curve, give both. The hash that picks the rounds uses a fixed seed, so the
//! order (and therefore the triangulation of cocircular points) is the same on every run.
//!
//! Each round is 8 times the size of the one before, not the textbook 2: every round
//! sweeps the whole mesh built so far once more, in curve order, and at a million points
//! that mesh is twice the size of the last-level cache. With rounds of 1/8 the
//! triangulation of 1e6 points ran 9 % faster (uniform; 12 % on clustered points) and of
//! 85 000 points 2 % faster, with 6 % more flips. Rounds of 1/16 and 1/32 were no faster
//! and slower on clustered points; pure Hilbert order (one round) was 35 % slower.
//!
//! All points are sorted along the curve once (a stable radix sort on 32-bit keys), and the
//! rounds are then picked out of that sorted list in one stable counting pass, so each round
//! comes out sorted without a sort of its own. Equal points have equal keys, so the same
//! sorted list finds exact duplicates (comparison sorts of the million keys were 17 % of all
//! instructions of a 1e6-point run).

/// Hilbert index of (x, y) in [0, 2^order)² (order <= 32).
///
/// The curve is walked from the top with its orientation as two flags (swap the axes,
/// complement the bits): every sub-quadrant's frame is one of those four states. A table
/// maps a state and four bits of x and of y to the next four digits and the next state, so
/// 16 levels take four look-ups. An `order` that is not a multiple of 4 is padded with
/// leading zero bits, which gives the same curve up to a transposition.
pub fn hilbert_index(x: u32, y: u32, order: u32) -> u64 {
    let chunks = order.div_ceil(4);
    let mut d: u64 = 0;
    let mut state = 0usize;
    for chunk in (0..chunks).rev() {
        let shift = 4 * chunk;
        let (xn, yn) = ((x >> shift) & 15, (y >> shift) & 15);
        let entry = HILBERT_TABLE[(state << 8) | ((xn as usize) << 4) | yn as usize];
        d = (d << 8) | u64::from(entry & 0xff);
        state = (entry >> 8) as usize;
    }
    d
}

/// One level of the curve: the digit of the quadrant (bx, by) in the frame (swap, flip),
/// and the frame of that quadrant. The lower-left and lower-right quadrants are traversed
/// transposed, the lower-right one also reflected.
const fn hilbert_step(bx: u32, by: u32, swap: u32, flip: u32) -> (u32, u32, u32) {
    let rx = (bx ^ ((bx ^ by) & swap)) ^ flip;
    let ry = (by ^ ((bx ^ by) & swap)) ^ flip;
    let turn = ry ^ 1;
    ((3 * rx) ^ ry, swap ^ turn, flip ^ (turn & rx))
}

/// `HILBERT_TABLE[state << 8 | x nibble << 4 | y nibble]` = four digits | next state << 8,
/// with state = swap | flip << 1.
const fn hilbert_table() -> [u16; 1024] {
    let mut table = [0u16; 1024];
    let mut index = 0;
    while index < 1024 {
        let (mut swap, mut flip) = ((index >> 8) as u32 & 1, (index >> 9) as u32 & 1);
        let (xn, yn) = (((index >> 4) & 15) as u32, (index & 15) as u32);
        let mut digits = 0u32;
        let mut level = 4;
        while level > 0 {
            level -= 1;
            let (digit, s, f) = hilbert_step((xn >> level) & 1, (yn >> level) & 1, swap, flip);
            digits = (digits << 2) | digit;
            swap = s;
            flip = f;
        }
        table[index] = (digits | ((swap | (flip << 1)) << 8)) as u16;
        index += 1;
    }
    table
}

static HILBERT_TABLE: [u16; 1024] = hilbert_table();

const HILBERT_ORDER: u32 = 16;

/// Maps points of the bounding box of `ids` to the 2^16 × 2^16 Hilbert grid.
struct HilbertFrame {
    lo: [f64; 2],
    scale: f64,
}

impl HilbertFrame {
    fn around(points: &[[f64; 2]], ids: impl Iterator<Item = u32>) -> Self {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for i in ids {
            let p = points[i as usize];
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let cells = ((1u32 << HILBERT_ORDER) - 1) as f64;
        let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(f64::MIN_POSITIVE);
        HilbertFrame {
            lo,
            scale: cells / span,
        }
    }

    #[inline]
    fn key(&self, p: [f64; 2]) -> u32 {
        let gx = ((p[0] - self.lo[0]) * self.scale) as u32;
        let gy = ((p[1] - self.lo[1]) * self.scale) as u32;
        hilbert_index(gx, gy, HILBERT_ORDER) as u32
    }
}

/// Hilbert keys of `points` on a 2^16 grid over their bounding box.
pub fn hilbert_keys(points: &[[f64; 2]], ids: &[u32]) -> Vec<u64> {
    let frame = HilbertFrame::around(points, ids.iter().copied());
    ids.iter()
        .map(|&i| u64::from(frame.key(points[i as usize])))
        .collect()
}

/// Sorts `items` by their upper 32 bits, stably.
///
/// One most significant digit pass splits the list into 256 buckets, then each bucket is
/// sorted by the remaining three digits, least significant first. At 1e6 points a bucket
/// holds about 4 000 items (31 KiB) and its three passes run in the core's own cache,
/// where four passes over the whole 8 MB list each went out to the shared cache.
fn radix_sort_by_high_half(items: &mut Vec<u64>) {
    let mut scratch = vec![0u64; items.len()];
    let top = |x: u64| (x >> 56) as usize;
    let mut starts = [0usize; 257];
    for &x in items.iter() {
        starts[top(x) + 1] += 1;
    }
    for d in 1..257 {
        starts[d] += starts[d - 1];
    }
    let bounds = starts;
    for &x in items.iter() {
        let d = top(x);
        scratch[starts[d]] = x;
        starts[d] += 1;
    }
    for d in 0..256 {
        let range = bounds[d]..bounds[d + 1];
        if range.len() > 1 {
            lsd_three_digits(&mut scratch[range.clone()], &mut items[range]);
        }
    }
    std::mem::swap(items, &mut scratch);
}

/// Sorts `data` stably by bits 32..56, least significant byte first, with `spare` (as
/// long) as the other buffer; the result ends in `data`.
fn lsd_three_digits(data: &mut [u64], spare: &mut [u64]) {
    let mut from_data = true;
    for shift in [32, 40, 48] {
        let (src, dst): (&[u64], &mut [u64]) = if from_data {
            (data, spare)
        } else {
            (spare, data)
        };
        let digit = |x: u64| ((x >> shift) & 255) as usize;
        let mut starts = [0usize; 256];
        for &x in src {
            starts[digit(x)] += 1;
        }
        if starts.contains(&src.len()) {
            continue; // every item has the same digit here
        }
        let mut sum = 0;
        for slot in starts.iter_mut() {
            let count = *slot;
            *slot = sum;
            sum += count;
        }
        for &x in src {
            let d = digit(x);
            dst[starts[d]] = x;
            starts[d] += 1;
        }
        from_data = !from_data;
    }
    if !from_data {
        data.copy_from_slice(spare);
    }
}

/// `(key << 32) | id` for `ids`, sorted by key; equal keys keep the order of `ids`.
fn sorted_along_hilbert(points: &[[f64; 2]], ids: impl Iterator<Item = u32> + Clone) -> Vec<u64> {
    let frame = HilbertFrame::around(points, ids.clone());
    let mut items: Vec<u64> = ids
        .map(|i| (u64::from(frame.key(points[i as usize])) << 32) | u64::from(i))
        .collect();
    radix_sort_by_high_half(&mut items);
    items
}

/// Smallest round; below this a round is not worth sorting.
const FIRST_ROUND: usize = 64;

/// Fixed seed of the round assignment: the order must be the same on every run.
const ROUND_SEED: u64 = 0x9E37_79B9_7F4A_7C15;

/// A well-mixed 64-bit hash of `x` (the splitmix64 finaliser).
#[inline]
fn mix(mut x: u64) -> u64 {
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// Each BRIO round is about `2^ROUND_GROWTH_BITS - 1` times as large as all before it.
const ROUND_GROWTH_BITS: usize = 3;

/// The number of BRIO rounds for `n` points: rounds shrink by `2^ROUND_GROWTH_BITS` down
/// to about `FIRST_ROUND`.
fn n_rounds(n: usize) -> usize {
    let mut rounds: usize = 1;
    let mut size = n;
    while size > FIRST_ROUND {
        size >>= ROUND_GROWTH_BITS;
        rounds += 1;
    }
    rounds
}

/// The BRIO round of point `id` when `last` is the last round: a hash of the id puts it in
/// the last round with probability 7/8, the one before with 7/64, and so on, so each round
/// is about 7 times as large as all before it, and the first takes the rest.
///
/// Why a hash: a seeded shuffle cut at n/2, n/4, ... gave the same rounds with exact
/// sizes, but its random swaps across the whole id array cost 20 ms at 1e6 points (40 %
/// of the ordering, and 0.1 ms at 85 000: it grew 200-fold for 12 times the points). It is
/// computed from the id where it is needed, not looked up: a table indexed by id is read
/// in Hilbert order, which is random in memory (6 ms at 1e6 points).
#[inline]
fn round_of(id: u32, last: usize) -> usize {
    // Leading zeros of a uniform hash: k with probability 2^-(k+1); 0..3 mean the last round.
    let zeros = mix(u64::from(id) ^ ROUND_SEED).leading_zeros() as usize;
    let from_last = zeros / ROUND_GROWTH_BITS;
    last.saturating_sub(from_last)
}

/// The ids of a Hilbert-sorted list of `(key << 32) | id`, round by round (see
/// `round_of`), each round in the list's order: one stable counting pass instead of a
/// sort per round.
fn brio_rounds(sorted: &[u64]) -> Vec<u32> {
    let last = n_rounds(sorted.len()) - 1;
    let rounds: Vec<u8> = sorted
        .iter()
        .map(|&item| round_of(item as u32, last) as u8)
        .collect();
    let mut starts = vec![0usize; last + 2];
    for &r in &rounds {
        starts[r as usize + 1] += 1;
    }
    for r in 1..starts.len() {
        starts[r] += starts[r - 1];
    }
    let mut order = vec![0u32; sorted.len()];
    for (&item, &r) in sorted.iter().zip(&rounds) {
        order[starts[r as usize]] = item as u32;
        starts[r as usize] += 1;
    }
    order
}

/// The BRIO order of `ids` (a permutation of them).
pub fn brio_order(points: &[[f64; 2]], ids: &[u32]) -> Vec<u32> {
    brio_rounds(&sorted_along_hilbert(points, ids.iter().copied()))
}

/// Exact duplicates and insertion order of all `points`, from one sort.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PointOrder {
    /// For each point, itself if it is the first occurrence of its position, otherwise the
    /// index of that first occurrence (as `input::duplicate_of`).
    pub duplicate_of: Vec<u32>,
    /// The first occurrences in BRIO order.
    pub order: Vec<u32>,
}

/// Runs of equal keys longer than this are checked by sorting instead of pairwise.
const PAIRWISE_RUN: usize = 16;

/// Duplicates and BRIO order of `points` (all finite).
pub fn dedupe_and_order(points: &[[f64; 2]]) -> PointOrder {
    let n = points.len() as u32;
    let mut sorted = sorted_along_hilbert(points, 0..n);
    let mut duplicate_of: Vec<u32> = (0..n).collect();
    // Equal positions have equal keys; within a run of equal keys the ids ascend (the sort
    // is stable), so the first equal point met is the first occurrence.
    // Later occurrences are marked in `sorted` as they are found, so that they can be
    // dropped in one sequential pass (looking each item's id up in `duplicate_of` instead
    // read that table in Hilbert order: a cache miss per point at 1e6 points).
    const LATER: u64 = u64::MAX;
    let mut start = 0;
    while start < sorted.len() {
        let key = sorted[start] >> 32;
        let mut end = start + 1;
        while end < sorted.len() && sorted[end] >> 32 == key {
            end += 1;
        }
        let run = &mut sorted[start..end];
        if run.len() > PAIRWISE_RUN {
            let local: Vec<[f64; 2]> = run.iter().map(|&x| points[x as u32 as usize]).collect();
            let reps = crate::input::duplicate_of(&local);
            let ids: Vec<u32> = run.iter().map(|&x| x as u32).collect();
            for (k, &rep) in reps.iter().enumerate() {
                if rep as usize != k {
                    duplicate_of[ids[k] as usize] = ids[rep as usize];
                    run[k] = LATER;
                }
            }
        } else {
            let mut later = 0u32; // bit k: run[k] repeats an earlier point of the run
            for k in 1..run.len() {
                let x = run[k] as u32;
                let p = points[x as usize];
                // -0.0 == 0.0, as for `input::duplicate_of`.
                if let Some(first) =
                    (0..k).find(|&j| later & (1 << j) == 0 && points[run[j] as u32 as usize] == p)
                {
                    duplicate_of[x as usize] = run[first] as u32;
                    later |= 1 << k;
                }
            }
            for (k, item) in run.iter_mut().enumerate() {
                if later & (1 << k) != 0 {
                    *item = LATER;
                }
            }
        }
        start = end;
    }
    sorted.retain(|&x| x != LATER);
    let order = brio_rounds(&sorted);
    PointOrder {
        duplicate_of,
        order,
    }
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
    fn radix_sort_is_stable_by_key() {
        let mut items: Vec<u64> = (0..5000u64)
            .map(|i| (((i * 7919) % 97) << 32) | i)
            .collect();
        let mut expected = items.clone();
        expected.sort_by_key(|&x| (x >> 32, x & 0xffff_ffff));
        radix_sort_by_high_half(&mut items);
        assert_eq!(items, expected);
    }

    proptest::proptest! {
        /// Keys spread over all four digits, with repeats: the order of a stable sort.
        #[test]
        fn radix_sort_matches_a_stable_sort(
            keys in proptest::collection::vec(proptest::prelude::any::<u32>(), 0..3000),
            repeats in proptest::collection::vec(0usize..3000, 0..500),
        ) {
            let mut keys = keys;
            for &r in &repeats {
                if let Some(&k) = keys.get(r % keys.len().max(1)) {
                    keys.push(k);
                    keys.push(k & 0xff00_00ff);
                }
            }
            let mut items: Vec<u64> = keys
                .iter()
                .enumerate()
                .map(|(i, &k)| (u64::from(k) << 32) | i as u64)
                .collect();
            let mut expected = items.clone();
            expected.sort_by_key(|&x| x >> 32);
            radix_sort_by_high_half(&mut items);
            proptest::prop_assert_eq!(items, expected);
        }
    }

    #[test]
    fn dedupe_agrees_with_the_sorting_reference() {
        // Many exact repeats (and -0.0), plus one long run of one position.
        let mut pts: Vec<[f64; 2]> = (0..3000)
            .map(|i| [((i * 37) % 11) as f64 * 0.5, ((i * 53) % 7) as f64 - 3.0])
            .collect();
        pts.extend((0..100).map(|_| [-0.0, 0.0]));
        pts.push([0.0, -0.0]);
        pts.extend((0..50).map(|i| [1e-9 * i as f64, 2.0]));
        let got = dedupe_and_order(&pts);
        assert_eq!(got.duplicate_of, crate::input::duplicate_of(&pts));
        let mut kept = got.order.clone();
        kept.sort_unstable();
        let expected: Vec<u32> = (0..pts.len() as u32)
            .filter(|&i| got.duplicate_of[i as usize] == i)
            .collect();
        assert_eq!(kept, expected);
    }

    #[test]
    fn brio_rounds_grow_eightfold() {
        let pts: Vec<[f64; 2]> = (0..100_000)
            .map(|i| [(i % 317) as f64, (i / 317) as f64])
            .collect();
        let ids: Vec<u32> = (0..pts.len() as u32).collect();
        let order = brio_order(&pts, &ids);
        // Each round is sorted along the curve, so the keys only drop between rounds (5
        // rounds: about 24, 171, 1 367, 10 937, 87 500 points), and the last holds 7/8 of
        // the points (a binomial count: 87 500 +- 105 is one standard deviation).
        let keys = hilbert_keys(&pts, &order);
        let drops: Vec<usize> = (1..keys.len()).filter(|&k| keys[k] < keys[k - 1]).collect();
        assert!(drops.len() <= 4, "{} drops", drops.len());
        let last = keys.len() - drops.last().copied().unwrap_or(0);
        assert!(last.abs_diff(87_500) < 600, "last round {last}");
        let before = drops[drops.len() - 1] - drops[drops.len() - 2];
        assert!(
            before.abs_diff(10_937) < 600,
            "round before the last {before}"
        );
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
