//! Hard small cases (fans, close parallel lines) for each method, validated.
//! `cargo run --release --example etcm_demo`
use std::time::Instant;
use tin_engine::{conforming_delaunay, Method, Options};

fn rng(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn run(name: &str, pts: &[[f64; 2]], segs: &[[i64; 2]]) {
    for method in [Method::Etcm, Method::Bisect, Method::Sapidis] {
        let t0 = Instant::now();
        let out = conforming_delaunay(
            pts,
            segs,
            &Options {
                method,
                max_steiner: Some(200_000),
            },
        )
        .unwrap();
        let dt = t0.elapsed().as_secs_f64();
        let segs_u: Vec<[u32; 2]> = segs.iter().map(|s| [s[0] as u32, s[1] as u32]).collect();
        let rep = tin_engine::validate::validate(
            &out.vertices,
            &out.triangles_u32(),
            &out.constraint_edges,
            out.n_input,
            &segs_u,
            &out.duplicate_of,
        );
        println!(
            "{name:>12} {method:?}: steiner {} requeued {} misses {} fallback {} overlap {} budget {:?} valid {} {:.3}s {:?}",
            out.n_steiner(), out.stats.refine.segments_requeued, out.stats.refine.guarantee_misses,
            out.stats.refine.fallback_midpoints, out.stats.refine.overlap_cuts,
            out.budget_exceeded.is_some(), rep.is_valid(), dt, rep.problems.first()
        );
    }
}

fn main() {
    // Fan
    for deg in [1.0f64, 0.1, 0.01] {
        let mut pts = vec![[0.0, 0.0]];
        let mut segs = vec![];
        for k in 0..8 {
            let a = (k as f64 * deg).to_radians();
            pts.push([100.0 * a.cos(), 100.0 * a.sin()]);
            segs.push([0, k as i64 + 1]);
        }
        let mut r = rng(5);
        for _ in 0..200 {
            pts.push([r() * 200.0 - 100.0, r() * 200.0 - 100.0]);
        }
        run(&format!("fan {deg}"), &pts, &segs);
    }
    for gap in [1.0, 0.01] {
        let mut pts = vec![[0.0, 0.0], [100.0, 0.0], [0.0, gap], [100.0, gap]];
        let segs = vec![[0, 1], [2, 3]];
        let mut r = rng(9);
        for _ in 0..200 {
            pts.push([r() * 120.0 - 10.0, r() * 60.0 - 30.0]);
        }
        run(&format!("par {gap}"), &pts, &segs);
    }
}
