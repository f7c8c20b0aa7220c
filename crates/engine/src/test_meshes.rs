//! Meshes the unit tests of several modules share.

/// An n×n lattice of squares of side `h` from `origin`, each split into two CCW triangles
/// along alternating diagonals; vertex `j * (n + 1) + i` is at `origin + (i, j)·h`.
pub(crate) fn lattice(n: u32, h: f64, origin: [f64; 2]) -> (Vec<[f64; 2]>, Vec<[u32; 3]>) {
    let mut vertices = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            vertices.push([origin[0] + f64::from(i) * h, origin[1] + f64::from(j) * h]);
        }
    }
    let id = |i: u32, j: u32| j * (n + 1) + i;
    let mut triangles = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            if (i + j) % 2 == 0 {
                triangles.extend([[a, b, c], [a, c, d]]);
            } else {
                triangles.extend([[a, b, d], [b, c, d]]);
            }
        }
    }
    (vertices, triangles)
}
