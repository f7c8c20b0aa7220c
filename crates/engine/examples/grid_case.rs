use tin_engine::{conforming_delaunay, Method, Options};
fn main() {
    let points: Vec<[f64; 2]> = (0..15 * 15)
        .map(|k| [(k % 15) as f64, (k / 15) as f64])
        .collect();
    let segments: Vec<[i64; 2]> = vec![
        [115, 59],
        [58, 5],
        [12, 94],
        [122, 158],
        [70, 24],
        [208, 185],
        [196, 69],
        [7, 124],
        [208, 172],
        [209, 223],
        [175, 16],
        [36, 11],
        [77, 126],
        [184, 60],
        [185, 107],
        [199, 55],
        [172, 135],
        [93, 171],
        [85, 173],
        [213, 59],
        [91, 34],
        [143, 144],
        [174, 181],
        [49, 162],
        [201, 221],
        [199, 195],
        [124, 169],
        [17, 205],
        [212, 26],
    ];
    let budget: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(20000);
    let out = conforming_delaunay(
        &points,
        &segments,
        &Options {
            method: Method::Etcm,
            max_steiner: Some(budget),
        },
    )
    .unwrap();
    println!("{:?}", out.stats);
    let base = out.n_input + out.n_crossing_vertices;
    let mut near: std::collections::BTreeMap<usize, (usize, f64)> = Default::default();
    for v in base..out.vertices.len() {
        let p = out.vertices[v];
        let (best, d) = (0..base)
            .map(|u| {
                let q = out.vertices[u];
                (u, ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt())
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        let e = near.entry(best).or_insert((0, f64::INFINITY));
        e.0 += 1;
        e.1 = e.1.min(d);
    }
    let mut v: Vec<_> = near.into_iter().collect();
    v.sort_by_key(|x| std::cmp::Reverse(x.1 .0));
    for (u, (c, d)) in v.iter().take(6) {
        println!(
            "near vertex {u} {:?}: {c} points, min dist {d:e}",
            out.vertices[*u]
        );
    }
    println!("segments by steiner count:");
    let mut cnt = vec![0; segments.len()];
    for &s in &out.added_vertex_segment[out.n_crossing_vertices..] {
        cnt[s as usize] += 1;
    }
    let mut idx: Vec<usize> = (0..segments.len()).collect();
    idx.sort_by_key(|&i| std::cmp::Reverse(cnt[i]));
    for &i in idx.iter().take(5) {
        println!(" seg {i} {:?} -> {}", segments[i], cnt[i]);
    }
}
