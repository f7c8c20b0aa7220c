//! Per-triangle figures of the `triangles` layer, computed while its rows are encoded.
//!
//! The formulas and the order of every operation are those of
//! `tin_refine/attributes.py::triangle_attributes` (numpy), which the QGIS plugin and the
//! Shapefile writer use: IEEE arithmetic in the same order gives the same bits, and
//! `hypot`/`atan2` are the C library's in both. (numpy's SIMD `arctan2` may differ in the
//! last bit, so `slope` is compared to 1e-12 relative by the tests, the rest exactly.)
//! Computing them here instead of in numpy saves a second of temporaries on two million
//! triangles and runs beside SQLite on the encoding thread.

/// One figure; the discriminant is its place in [`figures`]' array.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Figure {
    DepthMin = 0,
    DepthMax = 1,
    DepthMean = 2,
    Slope = 3,
    Aar = 4,
    Area = 5,
}

/// How many figures [`figures`] returns.
pub const COUNT: usize = 6;

impl Figure {
    /// The figure of a `triangles` field name, as `attributes.TRIANGLE_FIELDS` names them.
    pub fn from_name(name: &str) -> Option<Figure> {
        Some(match name {
            "depth_min" => Figure::DepthMin,
            "depth_max" => Figure::DepthMax,
            "depth_mean" => Figure::DepthMean,
            "slope" => Figure::Slope,
            "aar" => Figure::Aar,
            "area" => Figure::Area,
            _ => return None,
        })
    }
}

/// All figures of the triangle with corners `c` (x, y, z elevation up), indexed by
/// [`Figure`]: depths positive down, slope in degrees from the horizontal, AAR
/// 8A²/(abc(a+b+c)) in plan (0 when degenerate), plan area.
pub fn figures(c: &[[f64; 3]; 3]) -> [f64; COUNT] {
    let e1 = [c[1][0] - c[0][0], c[1][1] - c[0][1], c[1][2] - c[0][2]];
    let e2 = [c[2][0] - c[0][0], c[2][1] - c[0][1], c[2][2] - c[0][2]];
    let nx = e1[1] * e2[2] - e1[2] * e2[1];
    let ny = e1[2] * e2[0] - e1[0] * e2[2];
    let nz = e1[0] * e2[1] - e1[1] * e2[0];
    let area = 0.5 * nz.abs();
    let slope = nx.hypot(ny).atan2(nz.abs()).to_degrees();
    let a = (e2[0] - e1[0]).hypot(e2[1] - e1[1]);
    let b = e2[0].hypot(e2[1]);
    let cc = e1[0].hypot(e1[1]);
    let denominator = a * b * cc * (a + b + cc);
    let aar = if denominator > 0.0 {
        8.0 * area * area / denominator
    } else {
        0.0
    };
    let (z0, z1, z2) = (c[0][2], c[1][2], c[2][2]);
    [
        -z0.max(z1).max(z2),
        -z0.min(z1).min(z2),
        -(z0 + z1 + z2) / 3.0,
        slope,
        aar,
        area,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_right_triangle() {
        let f = figures(&[[0.0, 0.0, -2.0], [2.0, 0.0, -2.0], [0.0, 2.0, -2.0]]);
        assert_eq!(f[Figure::DepthMin as usize], 2.0);
        assert_eq!(f[Figure::DepthMax as usize], 2.0);
        assert_eq!(f[Figure::DepthMean as usize], 2.0);
        assert_eq!(f[Figure::Slope as usize], 0.0);
        assert_eq!(f[Figure::Area as usize], 2.0);
        assert!((f[Figure::Aar as usize] - (2f64.sqrt() - 1.0)).abs() < 1e-15);
    }

    #[test]
    fn slope_of_a_45_degree_plane_and_depth_order() {
        // z = -x: rises one metre per metre towards -x.
        let f = figures(&[[0.0, 0.0, 0.0], [1.0, 0.0, -1.0], [0.0, 1.0, 0.0]]);
        assert!((f[Figure::Slope as usize] - 45.0).abs() < 1e-12);
        assert_eq!(f[Figure::DepthMin as usize], 0.0);
        assert_eq!(f[Figure::DepthMax as usize], 1.0);
        assert_eq!(f[Figure::DepthMean as usize], 1.0 / 3.0);
    }

    #[test]
    fn degenerate_triangle_has_zero_aar() {
        let f = figures(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]);
        assert_eq!(f[Figure::Aar as usize], 0.0);
        assert_eq!(f[Figure::Area as usize], 0.0);
    }

    #[test]
    fn names_are_the_fields_of_the_triangles_layer() {
        for (i, name) in [
            "depth_min",
            "depth_max",
            "depth_mean",
            "slope",
            "aar",
            "area",
        ]
        .iter()
        .enumerate()
        {
            assert_eq!(Figure::from_name(name).map(|f| f as usize), Some(i));
        }
        assert_eq!(Figure::from_name("depth"), None);
    }
}
