use tin_engine::{conforming_delaunay, Method, Options};
fn lcg(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed.wrapping_add(0x2545_F491_4F6C_DD1D);
    move || {
        s = s
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}
fn main() {
    let points: Vec<[f64; 2]> = (0..15 * 15)
        .map(|k| [(k % 15) as f64, (k / 15) as f64])
        .collect();
    for seed in 0..2000u64 {
        for m in [1usize, 3, 8, 15, 29] {
            let mut r = lcg(seed);
            let segments: Vec<[i64; 2]> = (0..m)
                .map(|_| [(r() * 225.0) as i64, (r() * 225.0) as i64])
                .filter(|s| s[0] != s[1])
                .collect();
            for method in [Method::Etcm, Method::Bisect] {
                let out = conforming_delaunay(
                    &points,
                    &segments,
                    &Options {
                        method,
                        max_steiner: Some(20000),
                    },
                )
                .unwrap();
                if out.budget_exceeded.is_some() || out.stats.refine.pieces_processed > 100000 {
                    println!(
                        "seed {seed} m {m} {method:?}: {:?} {:?}",
                        out.budget_exceeded, out.stats.refine
                    );
                    println!("{segments:?}");
                    return;
                }
            }
        }
    }
    println!("none");
}
