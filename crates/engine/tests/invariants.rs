//! Invariants of the whole pipeline on random and adversarial inputs, checked with the
//! exact validator: every triangle CCW and Delaunay, the hull covered, every input point a
//! vertex, every segment a chain of constraint edges; plus bit-identical stability under
//! endpoint swaps, segment shuffles and reruns.

use proptest::prelude::*;
use tin_engine::validate::validate;
use tin_engine::{conforming_delaunay, Conformed, Method, Options};

const METHODS: [Method; 2] = [Method::Etcm, Method::Bisect];

fn run(points: &[[f64; 2]], segments: &[[i64; 2]], method: Method) -> Conformed {
    let options = Options {
        method,
        max_steiner: None,
    };
    conforming_delaunay(points, segments, &options).expect("valid input")
}

fn assert_valid(points: &[[f64; 2]], segments: &[[i64; 2]], out: &Conformed) {
    assert!(
        out.budget_exceeded.is_none(),
        "budget exceeded: {:?}",
        out.budget_exceeded
    );
    assert_eq!(
        &out.vertices[..points.len()],
        points,
        "input rows must be bit-identical"
    );
    let segs: Vec<[u32; 2]> = segments
        .iter()
        .map(|s| [s[0] as u32, s[1] as u32])
        .collect();
    let report = validate(
        &out.vertices,
        &out.triangles_u32(),
        &out.constraint_edges,
        out.n_input,
        &segs,
        &out.duplicate_of,
    );
    assert!(report.is_valid(), "{report:?}");
    // ETCM's cut points are pulled strictly inside the endpoint circle, so the sub-edge
    // they promise must exist right after every insertion.
    assert_eq!(
        out.stats.refine.guarantee_misses, 0,
        "{:?}",
        out.stats.refine
    );
}

/// Deterministic uniform numbers in [0, 1).
fn lcg(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed.wrapping_add(0x2545_F491_4F6C_DD1D);
    move || {
        s = s
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn scatter(n: usize, seed: u64, origin: [f64; 2], size: f64) -> Vec<[f64; 2]> {
    let mut r = lcg(seed);
    (0..n)
        .map(|_| [origin[0] + r() * size, origin[1] + r() * size])
        .collect()
}

/// Segments joining each point to a near one (they may cross: noding splits them).
fn near_segments(points: &[[f64; 2]], count: usize, seed: u64) -> Vec<[i64; 2]> {
    let mut r = lcg(seed);
    let n = points.len();
    (0..count)
        .map(|_| {
            let a = (r() * n as f64) as usize;
            let b = (a + 1 + (r() * 5.0) as usize) % n;
            [a as i64, b as i64]
        })
        .filter(|s| s[0] != s[1])
        .collect()
}

fn assert_same_mesh(a: &Conformed, b: &Conformed) {
    assert_eq!(a.vertices, b.vertices);
    assert_eq!(a.triangles, b.triangles);
    assert_eq!(a.constraint_edges, b.constraint_edges);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn random_pslgs_conform(seed in 0u64..10_000, n in 3usize..300, m in 0usize..60) {
        let points = scatter(n, seed, [0.0, 0.0], 100.0);
        let segments = near_segments(&points, m, seed ^ 0xABCD);
        for method in METHODS {
            assert_valid(&points, &segments, &run(&points, &segments, method));
        }
    }

    #[test]
    fn utm_millimetre_pslgs_conform(seed in 0u64..10_000, n in 3usize..200, m in 0usize..40) {
        let points = scatter(n, seed, [500_000.0, 5_000_000.0], 0.5);
        let segments = near_segments(&points, m, seed ^ 0x1234);
        assert_valid(&points, &segments, &run(&points, &segments, Method::Etcm));
    }

    #[test]
    fn swaps_and_shuffles_give_the_same_mesh(seed in 0u64..10_000, n in 10usize..200) {
        let points = scatter(n, seed, [0.0, 0.0], 50.0);
        let segments = near_segments(&points, n / 4, seed);
        let base = run(&points, &segments, Method::Etcm);
        let swapped: Vec<[i64; 2]> = segments.iter().map(|s| [s[1], s[0]]).collect();
        let mut shuffled = segments.clone();
        let mut r = lcg(seed);
        for i in (1..shuffled.len()).rev() {
            shuffled.swap(i, (r() * (i + 1) as f64) as usize);
        }
        assert_same_mesh(&base, &run(&points, &swapped, Method::Etcm));
        assert_same_mesh(&base, &run(&points, &shuffled, Method::Etcm));
        assert_same_mesh(&base, &run(&points, &segments, Method::Etcm));
    }

    #[test]
    fn integer_grid_pslgs_conform(seed in 0u64..10_000, m in 1usize..30) {
        // Massive cocircularity and collinearity: every grid square is cocircular.
        let points: Vec<[f64; 2]> = (0..15 * 15).map(|k| [(k % 15) as f64, (k / 15) as f64]).collect();
        let mut r = lcg(seed);
        let segments: Vec<[i64; 2]> = (0..m)
            .map(|_| [(r() * 225.0) as i64, (r() * 225.0) as i64])
            .filter(|s| s[0] != s[1])
            .collect();
        for method in METHODS {
            assert_valid(&points, &segments, &run(&points, &segments, method));
        }
    }
}

/// A fan of `k` segments from the origin, `degrees` apart, with background points.
fn fan(k: usize, degrees: f64) -> (Vec<[f64; 2]>, Vec<[i64; 2]>) {
    let mut points = vec![[0.0, 0.0]];
    let mut segments = vec![];
    for i in 0..k {
        let a = (i as f64 * degrees).to_radians();
        points.push([100.0 * a.cos(), 100.0 * a.sin()]);
        segments.push([0, i as i64 + 1]);
    }
    points.extend(scatter(200, 5, [-100.0, -100.0], 200.0));
    (points, segments)
}

fn parallel_lines(gap: f64) -> (Vec<[f64; 2]>, Vec<[i64; 2]>) {
    let mut points = vec![[0.0, 0.0], [100.0, 0.0], [0.0, gap], [100.0, gap]];
    points.extend(scatter(200, 9, [-10.0, -30.0], 120.0));
    (points, vec![[0, 1], [2, 3]])
}

/// At a small-angle apex ETCM hands the pieces that end at the apex to shell bisection and
/// cuts the rest with its own reach on the same shells (see `etcm.rs`), so on a fan it needs
/// fewer points than bisection (measured: 113, 101, 95 against 133, 286, 918).
#[test]
fn fans_at_small_angles_conform_with_fewer_points_than_bisection() {
    for degrees in [1.0, 0.1, 0.01] {
        let (points, segments) = fan(8, degrees);
        let etcm = run(&points, &segments, Method::Etcm);
        let bisect = run(&points, &segments, Method::Bisect);
        assert_valid(&points, &segments, &etcm);
        assert_valid(&points, &segments, &bisect);
        assert!(
            etcm.n_steiner() < bisect.n_steiner(),
            "fan {degrees}°: etcm {} vs bisect {}",
            etcm.n_steiner(),
            bisect.n_steiner()
        );
    }
}

#[test]
fn close_parallel_breaklines_conform() {
    for gap in [1.0, 0.01] {
        let (points, segments) = parallel_lines(gap);
        for method in METHODS {
            assert_valid(&points, &segments, &run(&points, &segments, method));
        }
    }
}

#[test]
fn sapidis_runaway_ends_at_the_budget() {
    let (points, segments) = parallel_lines(0.01);
    let options = Options {
        method: Method::Sapidis,
        max_steiner: Some(20),
    };
    let out = conforming_delaunay(&points, &segments, &options).unwrap();
    let stop = out.budget_exceeded.clone().expect("budget must stop it");
    assert_eq!(stop.max_steiner, 20);
    assert_eq!(out.n_steiner(), 20);
}

#[test]
fn segment_through_vertices_is_split_there() {
    let mut points: Vec<[f64; 2]> = (0..11).map(|i| [i as f64, 0.0]).collect();
    points.extend([[5.0, 3.0], [5.0, -3.0], [-1.0, 1.0]]);
    let segments = [[0, 10]];
    let out = run(&points, &segments, Method::Etcm);
    assert_valid(&points, &segments, &out);
    assert_eq!(out.stats.refine.split_at_vertices, 9);
    assert_eq!(out.n_steiner(), 0);
    assert_eq!(out.constraint_edges.len(), 10);
}

#[test]
fn crossing_segments_are_noded() {
    let points = [
        [0.0, 0.0],
        [2.0, 2.0],
        [0.0, 2.0],
        [2.0, 0.0],
        [1.0, 3.0],
        [3.0, 1.0],
    ];
    let segments = [[0, 1], [2, 3]];
    let out = run(&points, &segments, Method::Etcm);
    assert_valid(&points, &segments, &out);
    assert_eq!(out.stats.crossings_noded, 1);
    assert_eq!(out.vertices[6], [1.0, 1.0]);
}

#[test]
fn duplicates_and_zero_length_segments_are_counted() {
    let points = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [1.0, 1.0]];
    let segments = [[0, 4], [1, 3], [3, 2]];
    let out = run(&points, &segments, Method::Etcm);
    assert_valid(&points, &segments, &out);
    assert_eq!(out.stats.duplicates_merged, 1);
    assert_eq!(out.stats.zero_length_dropped, 1);
    assert_eq!(out.duplicate_of, vec![0, 1, 2, 1, 4]);
}

#[test]
fn one_segment_across_the_whole_set() {
    let mut points = scatter(3000, 77, [0.0, 0.0], 1000.0);
    points.extend([[-1.0, -1.0], [1001.0, 1001.0]]);
    let segments = [[3000, 3001]];
    for method in METHODS {
        assert_valid(&points, &segments, &run(&points, &segments, method));
    }
}

/// Is there a path `a -> b` of constraint edges that strictly advances along a→b at every
/// step? (`validate` tolerates steps back by its tolerance; this does not.) Steps are
/// compared by the sign of dot(w - u, b - a): the differences of nearby coordinates are
/// exact, so a one-ulp step back is seen.
fn strictly_advancing_chain(out: &Conformed, a: u32, b: u32) -> bool {
    let v = |i: u32| out.vertices[i as usize];
    let d = [v(b)[0] - v(a)[0], v(b)[1] - v(a)[1]];
    let ahead = |u: u32, w: u32| (v(w)[0] - v(u)[0]) * d[0] + (v(w)[1] - v(u)[1]) * d[1] > 0.0;
    let mut stack = vec![a];
    let mut seen = std::collections::HashSet::from([a]);
    while let Some(u) = stack.pop() {
        if u == b {
            return true;
        }
        for &[x, y] in &out.constraint_edges {
            let w = match (x == u, y == u) {
                (true, _) => y,
                (_, true) => x,
                _ => continue,
            };
            if (w == b || (ahead(u, w) && ahead(w, b))) && seen.insert(w) {
                stack.push(w);
            }
        }
    }
    false
}

/// Regression (hypothesis, random profile; sapidis reported, every method affected): on
/// the lattice of multiples of 100/9, segments 0-13 and 2-16 both pass through point 6,
/// where 6-7 ends, but in floats 6 lies a few ulps off both. Their rounded crossing became
/// a new vertex one ulp from 6, and the chain of 0-13 stepped back by that ulp between them.
#[test]
fn crossing_one_ulp_from_a_third_segments_end_is_noded_at_it() {
    let k = |i: f64, j: f64| [i * (100.0 / 9.0), j * (100.0 / 9.0)];
    let mut points = vec![[0.0, 0.0]; 20];
    for (row, (i, j)) in [
        (0, (5.0, 0.0)),
        (2, (2.0, 3.0)),
        (6, (3.0, 4.0)),
        (7, (4.0, 3.0)),
        (8, (5.0, 0.0)),
        (13, (1.0, 8.0)),
        (16, (4.0, 5.0)),
        (18, (2.0, 3.0)),
    ] {
        points[row] = k(i, j);
    }
    let segments = [[0, 13], [2, 16], [6, 7]];
    for method in [Method::Etcm, Method::Sapidis, Method::Bisect] {
        let out = run(&points, &segments, method);
        assert_valid(&points, &segments, &out);
        assert_eq!(
            out.n_crossing_vertices, 0,
            "{method:?}: all three meet at 6"
        );
        for &[a, b] in &segments {
            assert!(
                strictly_advancing_chain(&out, a as u32, b as u32),
                "{method:?}: segment {a}-{b}"
            );
        }
        let swapped: Vec<[i64; 2]> = segments.iter().rev().map(|&[a, b]| [b, a]).collect();
        assert_same_mesh(&out, &run(&points, &swapped, method));
    }
}

/// Regression (hypothesis, random profile): 0-9 and 0-14 leave 0 at 1e-7 rad, 25 lies
/// exactly on 0-14 and 14-26 crosses 0-9 next to 14, at UTM magnitude. 0-14 must be the
/// chain 0-25-14; the Python exact checker had found a chain along 0-9's vertices, all
/// within its tolerance of 0-14, that bypasses 25 (tests/exact.py now holds its search to
/// the input points on the segment).
#[test]
fn nearly_collinear_segments_keep_the_point_on_one_in_its_chain() {
    let o = [500_000.0, 5_000_000.0];
    let mut points = vec![o; 28];
    points[9] = [500_000.075, 5_000_000.000_000_007];
    points[14] = [500_000.062_5, o[1]];
    points[25] = [500_000.05, o[1]];
    points[26] = [o[0], 5_000_000.1];
    let segments = [[0, 9], [0, 14], [14, 26]];
    for method in [Method::Etcm, Method::Sapidis, Method::Bisect] {
        let out = run(&points, &segments, method);
        assert_valid(&points, &segments, &out);
        // 25 and 14 lie within the snap distance of 0-9 too (6 nm off it), so the two
        // segments share the pieces 0-25 and 25-14, filed under the lower segment.
        for edge in [[0, 25], [14, 25]] {
            assert!(out.constraint_edges.contains(&edge), "{method:?}: {edge:?}");
        }
        let swapped: Vec<[i64; 2]> = segments.iter().rev().map(|&[a, b]| [b, a]).collect();
        assert_same_mesh(&out, &run(&points, &swapped, method));
    }
}
