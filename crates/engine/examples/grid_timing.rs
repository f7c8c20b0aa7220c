//! Times rasterising the Delaunay TIN of N uniform random points onto a grid of C cells.
//! `cargo run --release --example grid_timing -- 1000000 100000000 [threads]`
use std::time::Instant;
use tin_engine::grid::{grid_tin, GridSpec, Raster};

fn main() {
    let arg = |k: usize, default: usize| {
        std::env::args()
            .nth(k)
            .and_then(|s| s.parse().ok())
            .unwrap_or(default)
    };
    let (n, cells, threads) = (arg(1, 1_000_000), arg(2, 100_000_000), arg(3, 0));
    let mut s: u64 = 42;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 * 10_000.0
    };
    // UTM-like coordinates: the exact predicates must cope with large offsets.
    let pts: Vec<[f64; 2]> = (0..n)
        .map(|_| [500_000.0 + next(), 5_000_000.0 + next()])
        .collect();
    let t0 = Instant::now();
    let tin = tin_engine::delaunay(&pts).expect("a triangulation");
    let dt = t0.elapsed().as_secs_f64();
    let z: Vec<f64> = tin
        .vertices
        .iter()
        .map(|p| -((p[0] - 505_000.0).hypot(p[1] - 5_005_000.0)) / 100.0)
        .collect();
    let measured = vec![true; z.len()];
    let side = (cells as f64).sqrt().round() as usize;
    let spec = GridSpec {
        x0: 500_000.0,
        y_top: 5_010_000.0,
        cell: 10_000.0 / side as f64,
        nx: side,
        ny: side,
    };
    let t0 = Instant::now();
    let r: Raster<f32> = grid_tin(
        &tin.vertices,
        &tin.triangles_u32(),
        &z,
        &measured,
        spec,
        threads,
    );
    let secs = t0.elapsed().as_secs_f64();
    let inside = r.triangle.iter().filter(|&&t| t >= 0).count();
    println!(
        "{n} points ({} triangles, Delaunay {dt:.2} s): {} cells in {secs:.2} s, {:.0} cells/s, {inside} inside",
        tin.triangles.len(),
        spec.len(),
        spec.len() as f64 / secs
    );
}
