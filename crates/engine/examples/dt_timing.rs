//! Times the unconstrained Delaunay triangulation of N uniform random points.
//! `cargo run --release --example dt_timing -- 1000000`
use std::time::Instant;
use tin_engine::triangulate::Triangulation;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1_000_000);
    let mut s: u64 = 42;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 * 1000.0
    };
    let pts: Vec<[f64; 2]> = (0..n).map(|_| [next(), next()]).collect();
    let ids: Vec<u32> = (0..n as u32).collect();
    let t0 = Instant::now();
    let tri = Triangulation::new(pts, &ids).unwrap();
    let dt = t0.elapsed().as_secs_f64();
    println!(
        "n = {n}: {dt:.3} s, {} triangle slots, {} flips",
        tri.mesh.n_triangle_slots(),
        tri.inserter.flips
    );
}
