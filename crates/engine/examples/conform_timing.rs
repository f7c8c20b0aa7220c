//! Times `conforming_delaunay` on raw little-endian arrays written by numpy's `tofile`:
//! `cargo run --release --example conform_timing -- points.bin segments.bin [etcm|bisect|sapidis]`
use std::time::Instant;
use tin_engine::{conforming_delaunay, Method, Options};

fn read_f64(path: &str) -> Vec<f64> {
    let bytes = std::fs::read(path).expect("readable file");
    bytes
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let coords = read_f64(&args[1]);
    let points: Vec<[f64; 2]> = coords.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
    let raw = std::fs::read(&args[2]).expect("readable file");
    let ids: Vec<i64> = raw
        .chunks_exact(8)
        .map(|c| i64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    let segments: Vec<[i64; 2]> = ids.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
    let method = match args.get(3).map(String::as_str) {
        Some("bisect") => Method::Bisect,
        Some("sapidis") => Method::Sapidis,
        _ => Method::Etcm,
    };
    let t0 = Instant::now();
    let out = conforming_delaunay(
        &points,
        &segments,
        &Options {
            method,
            max_steiner: None,
        },
    )
    .unwrap();
    println!(
        "{method:?}: {:.3} s, {} steiner, timings {:?}",
        t0.elapsed().as_secs_f64(),
        out.n_steiner(),
        out.stats.timings
    );
}
