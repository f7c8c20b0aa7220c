//! Quality summary of a triangulation in one pass: the ETCM paper's AAR (inradius over
//! circumradius, 0.5 for an equilateral triangle) and the smallest angles.
//!
//! The same formulas as `tin_refine/quality.py` (which stays the reference for small
//! meshes and the documentation of the figures), without its (T, 3, 2) temporaries: a
//! build report on two million triangles took a second in numpy and takes a few tens of
//! milliseconds here. Side vectors are taken between each triangle's own vertices, so UTM
//! coordinates keep their precision.

/// Sums and extremes over all triangles; see [`summarise`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Summary {
    pub n_triangles: usize,
    pub aar_mean: f64,
    pub aar_min: f64,
    /// Smallest interior angle in the mesh, degrees.
    pub min_angle_deg: f64,
    /// Mean over triangles of each triangle's smallest angle, degrees.
    pub mean_min_angle_deg: f64,
}

/// AAR and smallest angle (degrees) of one triangle.
///
/// AAR = r/R = 4·A² / (s·a·b·c) with s the half perimeter, written with twice the area
/// `w`: w² / (s·a·b·c). The smallest angle is opposite the shortest side a:
/// tan A = 4·area / (b² + c² − a²) = 2w / (b² + c² − a²). A degenerate triangle has AAR 0.
pub fn triangle_figures(p0: [f64; 2], p1: [f64; 2], p2: [f64; 2]) -> (f64, f64) {
    let u = [p1[0] - p0[0], p1[1] - p0[1]];
    let v = [p2[0] - p0[0], p2[1] - p0[1]];
    let w = [p2[0] - p1[0], p2[1] - p1[1]];
    let sides2 = [
        w[0] * w[0] + w[1] * w[1],
        v[0] * v[0] + v[1] * v[1],
        u[0] * u[0] + u[1] * u[1],
    ];
    let twice_area = (u[0] * v[1] - u[1] * v[0]).abs();
    let lengths = sides2.map(f64::sqrt);
    let s = 0.5 * (lengths[0] + lengths[1] + lengths[2]);
    let aar = twice_area * twice_area / (s * lengths[0] * lengths[1] * lengths[2]);
    let aar = if aar.is_nan() { 0.0 } else { aar };
    let shortest = sides2[0].min(sides2[1]).min(sides2[2]);
    let total = sides2[0] + sides2[1] + sides2[2];
    let angle = (2.0 * twice_area)
        .atan2(total - 2.0 * shortest)
        .to_degrees();
    (aar, angle)
}

/// The summary of `triangles` over `vertices`; `None` for no triangles.
///
/// Means are summed in blocks (a sum per 4096 triangles, then the sum of those) so that
/// two million terms lose no more than numpy's pairwise summation does.
pub fn summarise(vertices: &[[f64; 2]], triangles: &[[u32; 3]]) -> Option<Summary> {
    if triangles.is_empty() {
        return None;
    }
    const BLOCK: usize = 4096;
    let (mut aar_total, mut angle_total) = (0.0, 0.0);
    let (mut aar_min, mut angle_min) = (f64::INFINITY, f64::INFINITY);
    for block in triangles.chunks(BLOCK) {
        let (mut aar_sum, mut angle_sum) = (0.0, 0.0);
        for &[a, b, c] in block {
            let (aar, angle) = triangle_figures(
                vertices[a as usize],
                vertices[b as usize],
                vertices[c as usize],
            );
            aar_sum += aar;
            angle_sum += angle;
            aar_min = aar_min.min(aar);
            angle_min = angle_min.min(angle);
        }
        aar_total += aar_sum;
        angle_total += angle_sum;
    }
    let n = triangles.len() as f64;
    Some(Summary {
        n_triangles: triangles.len(),
        aar_mean: aar_total / n,
        aar_min,
        min_angle_deg: angle_min,
        mean_min_angle_deg: angle_total / n,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs().max(1e-300)
    }

    #[test]
    fn equilateral_and_right_triangles() {
        let s = 3f64.sqrt() / 2.0;
        let (aar, angle) = triangle_figures([0.0, 0.0], [1.0, 0.0], [0.5, s]);
        assert!(close(aar, 0.5, 1e-12) && close(angle, 60.0, 1e-9));
        let (aar, angle) = triangle_figures([0.0, 0.0], [1.0, 0.0], [0.0, 1.0]);
        assert!(close(aar, 2f64.sqrt() - 1.0, 1e-12) && close(angle, 45.0, 1e-9));
    }

    #[test]
    fn degenerate_triangle_has_zero_aar_and_angle() {
        let (aar, angle) = triangle_figures([0.0, 0.0], [1.0, 0.0], [2.0, 0.0]);
        assert_eq!((aar, angle), (0.0, 0.0));
        let (aar, _) = triangle_figures([1.0, 1.0], [1.0, 1.0], [1.0, 1.0]);
        assert_eq!(aar, 0.0);
    }

    #[test]
    fn utm_sized_coordinates_keep_their_precision() {
        let o = [500_000.0, 5_000_000.0];
        let s = 3f64.sqrt() / 2.0 * 0.001;
        let (aar, angle) = triangle_figures(o, [o[0] + 0.001, o[1]], [o[0] + 0.0005, o[1] + s]);
        assert!(close(aar, 0.5, 1e-6) && close(angle, 60.0, 1e-6));
    }

    #[test]
    fn summary_means_minima_and_count() {
        let vertices = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]];
        let triangles = [[0, 1, 2], [1, 3, 2]];
        let q = summarise(&vertices, &triangles).unwrap();
        assert_eq!(q.n_triangles, 2);
        assert!(close(q.aar_mean, 2f64.sqrt() - 1.0, 1e-12));
        assert!(close(q.aar_min, 2f64.sqrt() - 1.0, 1e-12));
        assert!(close(q.min_angle_deg, 45.0, 1e-9));
        assert!(close(q.mean_min_angle_deg, 45.0, 1e-9));
        assert_eq!(summarise(&vertices, &[]), None);
    }
}
