//! libFuzzer target: bytes become a small PSLG built to hit the hard cases (points on a
//! small integer lattice, points placed on the line through two others, each nudged by a
//! few ulps, at a scale and a UTM-like offset), run through every method. A mesh that the
//! exact validator rejects, a budget stop, a conformity error or a panic is a finding;
//! an input the engine documents as unusable (collinear, too few points) is not.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tin_engine::validate::validate;
use tin_engine::{conforming_delaunay_with, Control, Error, Method, Options};

fn nudged(value: f64, ulps: i8) -> f64 {
    if value == 0.0 || !value.is_finite() {
        return value;
    }
    f64::from_bits((value.to_bits() as i64 + i64::from(ulps)) as u64)
}

fn pslg(data: &[u8]) -> Option<(Vec<[f64; 2]>, Vec<[i64; 2]>, Method)> {
    let (&head, rest) = data.split_first()?;
    let method = [Method::Etcm, Method::Sapidis, Method::Bisect][usize::from(head % 3)];
    let scale = 2f64.powi(i32::from(head / 3 % 8) * 3 - 9);
    let offset = if head & 0x80 != 0 {
        [500_000.0, 5_000_000.0]
    } else {
        [0.0, 0.0]
    };
    let mut points: Vec<[f64; 2]> = Vec::new();
    let mut segments = Vec::new();
    for record in rest.chunks_exact(4) {
        let [kind, a, b, c] = [record[0], record[1], record[2], record[3]];
        match kind % 4 {
            0 | 1 => {
                let x = f64::from(a as i8) * scale + offset[0];
                let y = f64::from(b as i8) * scale + offset[1];
                points.push([nudged(x, c as i8 % 8), nudged(y, (c as i8) / 16)]);
            }
            2 if points.len() >= 2 => {
                let p = points[usize::from(a) % points.len()];
                let q = points[usize::from(b) % points.len()];
                let t = f64::from(c) / 255.0;
                let on = [p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])];
                points.push([nudged(on[0], kind as i8 / 32), on[1]]);
            }
            _ if points.len() >= 2 => {
                let n = points.len();
                let (i, j) = (usize::from(a) % n, usize::from(b) % n);
                if i != j {
                    segments.push([i as i64, j as i64]);
                }
            }
            _ => {}
        }
    }
    (points.len() >= 3).then_some((points, segments, method))
}

fuzz_target!(|data: &[u8]| {
    let Some((points, segments, method)) = pslg(data) else {
        return;
    };
    let options = Options {
        method,
        max_steiner: None,
    };
    let out = match conforming_delaunay_with(&points, &segments, &options, &Control::none()) {
        Ok(out) => out,
        Err(Error::TooFewPoints { .. } | Error::AllCollinear { .. }) => return,
        Err(err) => panic!("{method:?}: {err}"),
    };
    assert!(
        out.budget_exceeded.is_none(),
        "{method:?}: budget stop on {} points: {:?}",
        points.len(),
        out.budget_exceeded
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
    assert!(report.is_valid(), "{method:?}: {:?}", report.problems);
});
