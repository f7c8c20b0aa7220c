//! Linear interpolation of per-vertex Z on a triangulation at query points.
//!
//! The triangulation is any set of triangles: after land is removed it is neither convex
//! nor Delaunay, may have holes, and the caller may even pass overlapping triangles. So
//! point location does not walk (a walk assumes a connected, convex, manifold mesh); it uses
//! a uniform grid of triangle bounding boxes, whose cell lists are in triangle order, and
//! takes the first triangle that contains the query. That is O(1) expected per query for
//! ordinary meshes, and gives "lowest triangle index wins" on shared edges and vertices for
//! free.
//!
//! Containment is decided by the exact `orient2d`; the same signs say whether the query is a
//! vertex (two zeros) or on an edge (one zero), so vertex values come back exactly and
//! values on an edge depend on that edge alone (the same from both sides).

use crate::predicates::orient2d;

/// What to return for a query that lies in no triangle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outside {
    /// NaN.
    Nan,
    /// The value at the closest point of the boundary edges (edges of exactly one
    /// triangle), linear along that edge.
    Nearest,
}

/// Where a query lies in the triangle that contains it; corners are numbered as in the
/// triangle, edge `k` joins corners `k` and `k + 1 (mod 3)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Location {
    Vertex(usize),
    Edge(usize),
    Interior,
}

/// A uniform grid over axis-aligned boxes, each cell listing the boxes that overlap it in
/// increasing id order (compressed rows).
struct BoxGrid {
    lo: [f64; 2],
    hi: [f64; 2],
    scale: [f64; 2],
    n: [usize; 2],
    start: Vec<u32>,
    items: Vec<u32>,
}

impl BoxGrid {
    /// `boxes[k]` is `[min x, min y, max x, max y]` of the item with id `ids[k]`; `ids`
    /// must be increasing. About one cell per box, coarser where boxes overlap heavily.
    fn new(ids: &[u32], boxes: &[[f64; 4]]) -> Self {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for b in boxes {
            lo = [lo[0].min(b[0]), lo[1].min(b[1])];
            hi = [hi[0].max(b[2]), hi[1].max(b[3])];
        }
        let mut grid = BoxGrid {
            lo,
            hi,
            scale: [0.0; 2],
            n: [1, 1],
            start: Vec::new(),
            items: Vec::new(),
        };
        if boxes.is_empty() {
            grid.start = vec![0, 0];
            return grid;
        }
        let (w, h) = (hi[0] - lo[0], hi[1] - lo[1]);
        let target = boxes.len() as f64;
        let (mut nx, mut ny) = if w > 0.0 && h > 0.0 {
            let nx = (target * w / h).sqrt().ceil().clamp(1.0, target);
            (nx, (target / nx).ceil().clamp(1.0, target))
        } else if w > 0.0 {
            (target, 1.0)
        } else {
            (1.0, target.max(1.0))
        };
        loop {
            grid.set_shape(nx as usize, ny as usize);
            let cells = grid.n[0] * grid.n[1];
            let entries: usize = boxes
                .iter()
                .map(|b| {
                    let ([x0, y0], [x1, y1]) = grid.cell_range(b);
                    (x1 - x0 + 1) * (y1 - y0 + 1)
                })
                .sum();
            // Long slivers and huge offshore triangles cover many cells; past a few entries
            // per box, halving the resolution saves more memory than it costs in scans.
            if entries <= 8 * boxes.len() + cells || cells <= 16 {
                break;
            }
            nx = (nx / 2.0).ceil();
            ny = (ny / 2.0).ceil();
        }
        grid.fill(ids, boxes);
        grid
    }

    fn set_shape(&mut self, nx: usize, ny: usize) {
        self.n = [nx, ny];
        for k in 0..2 {
            let extent = self.hi[k] - self.lo[k];
            self.scale[k] = if extent > 0.0 {
                self.n[k] as f64 / extent
            } else {
                0.0
            };
        }
    }

    /// Cell number along one axis, clamped to the grid. Monotone in `v`, so a box's cell
    /// range always holds the cell of any point inside the box, whatever the rounding.
    #[inline]
    fn slot(&self, v: f64, k: usize) -> usize {
        let s = (v - self.lo[k]) * self.scale[k];
        if s >= self.n[k] as f64 {
            self.n[k] - 1
        } else if s > 0.0 {
            s as usize
        } else {
            0
        }
    }

    #[inline]
    fn cell_range(&self, b: &[f64; 4]) -> ([usize; 2], [usize; 2]) {
        (
            [self.slot(b[0], 0), self.slot(b[1], 1)],
            [self.slot(b[2], 0), self.slot(b[3], 1)],
        )
    }

    fn fill(&mut self, ids: &[u32], boxes: &[[f64; 4]]) {
        let nx = self.n[0];
        let cells = nx * self.n[1];
        let mut count = vec![0u32; cells + 1];
        let for_each_cell = |grid: &Self, b: &[f64; 4], f: &mut dyn FnMut(usize)| {
            let ([x0, y0], [x1, y1]) = grid.cell_range(b);
            for y in y0..=y1 {
                for x in x0..=x1 {
                    f(y * nx + x);
                }
            }
        };
        for b in boxes {
            for_each_cell(self, b, &mut |c| count[c + 1] += 1);
        }
        for c in 0..cells {
            count[c + 1] += count[c];
        }
        let mut fill = count.clone();
        let mut items = vec![0u32; count[cells] as usize];
        for (&id, b) in ids.iter().zip(boxes) {
            for_each_cell(self, b, &mut |c| {
                items[fill[c] as usize] = id;
                fill[c] += 1;
            });
        }
        self.start = count;
        self.items = items;
    }

    #[inline]
    fn contains(&self, p: [f64; 2]) -> bool {
        p[0] >= self.lo[0] && p[0] <= self.hi[0] && p[1] >= self.lo[1] && p[1] <= self.hi[1]
    }

    #[inline]
    fn cell_of(&self, p: [f64; 2]) -> [usize; 2] {
        [self.slot(p[0], 0), self.slot(p[1], 1)]
    }

    #[inline]
    fn items(&self, cell: [usize; 2]) -> &[u32] {
        let c = cell[1] * self.n[0] + cell[0];
        &self.items[self.start[c] as usize..self.start[c + 1] as usize]
    }

    /// Indices of `points` grouped by block of cells (those outside the grid last): a
    /// counting sort into at most 64×64 blocks, whose counters stay in cache, where one
    /// counter per cell would make the sort itself miss on every point.
    fn order(&self, points: &[[f64; 2]]) -> Vec<u32> {
        const SIDE: usize = 64;
        let block = [self.n[0].div_ceil(SIDE), self.n[1].div_ceil(SIDE)];
        let blocks = SIDE * SIDE;
        let key = |p: [f64; 2]| {
            if self.contains(p) {
                let [x, y] = self.cell_of(p);
                (y / block[1]) * SIDE + x / block[0]
            } else {
                blocks
            }
        };
        let mut start = vec![0u32; blocks + 2];
        for &p in points {
            start[key(p) + 1] += 1;
        }
        for b in 0..=blocks {
            start[b + 1] += start[b];
        }
        let mut order = vec![0u32; points.len()];
        for (i, &p) in points.iter().enumerate() {
            let k = key(p);
            order[start[k] as usize] = i as u32;
            start[k] += 1;
        }
        order
    }

    /// The left (or lower) edge of cell `i` along axis `k`, as a coordinate.
    #[inline]
    fn boundary(&self, i: usize, k: usize) -> f64 {
        self.lo[k] + i as f64 / self.scale[k]
    }
}

fn bounding_box(points: impl IntoIterator<Item = [f64; 2]>) -> [f64; 4] {
    points.into_iter().fold(
        [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ],
        |b, p| {
            [
                b[0].min(p[0]),
                b[1].min(p[1]),
                b[2].max(p[0]),
                b[3].max(p[1]),
            ]
        },
    )
}

/// Point location in an arbitrary set of triangles (see the module notes).
pub struct Locator<'a> {
    vertices: &'a [[f64; 2]],
    triangles: &'a [[u32; 3]],
    /// +1 for counter-clockwise triangles, -1 for clockwise ones, 0 for degenerate ones,
    /// which contain nothing.
    sign: Vec<f64>,
    grid: BoxGrid,
}

impl<'a> Locator<'a> {
    /// # Panics
    /// If a triangle refers to a vertex outside `vertices`, or there are `u32::MAX`
    /// triangles or more.
    pub fn new(vertices: &'a [[f64; 2]], triangles: &'a [[u32; 3]]) -> Self {
        assert!(triangles.len() < u32::MAX as usize, "too many triangles");
        let mut sign = Vec::with_capacity(triangles.len());
        let mut ids = Vec::with_capacity(triangles.len());
        let mut boxes = Vec::with_capacity(triangles.len());
        for (t, tri) in triangles.iter().enumerate() {
            let [a, b, c] = tri.map(|v| {
                assert!(
                    (v as usize) < vertices.len(),
                    "triangle {t} refers to vertex {v} of {}",
                    vertices.len()
                );
                vertices[v as usize]
            });
            let s = orient2d(a, b, c);
            // NaN coordinates give a NaN orientation: treated as degenerate.
            sign.push(if s > 0.0 {
                1.0
            } else if s < 0.0 {
                -1.0
            } else {
                0.0
            });
            if s != 0.0 && !s.is_nan() {
                ids.push(t as u32);
                boxes.push(bounding_box([a, b, c]));
            }
        }
        Locator {
            vertices,
            triangles,
            sign,
            grid: BoxGrid::new(&ids, &boxes),
        }
    }

    /// The lowest-numbered triangle containing `p` (boundary included), and where in it.
    pub fn locate(&self, p: [f64; 2]) -> Option<(u32, Location)> {
        if !self.grid.contains(p) {
            return None;
        }
        self.grid
            .items(self.grid.cell_of(p))
            .iter()
            .find_map(|&t| self.classify(t, p).map(|loc| (t, loc)))
    }

    /// Where `p` lies in triangle `t`, or `None` when outside it.
    #[inline]
    fn classify(&self, t: u32, p: [f64; 2]) -> Option<Location> {
        let s = self.sign[t as usize];
        let [a, b, c] = self.triangles[t as usize].map(|v| self.vertices[v as usize]);
        let d0 = orient2d(a, b, p) * s;
        if d0 < 0.0 {
            return None;
        }
        let d1 = orient2d(b, c, p) * s;
        if d1 < 0.0 {
            return None;
        }
        let d2 = orient2d(c, a, p) * s;
        if d2 < 0.0 {
            return None;
        }
        // A non-degenerate triangle's edge lines meet only at its corners.
        Some(match (d0 == 0.0, d1 == 0.0, d2 == 0.0) {
            (true, _, true) => Location::Vertex(0),
            (true, true, _) => Location::Vertex(1),
            (_, true, true) => Location::Vertex(2),
            (true, _, _) => Location::Edge(0),
            (_, true, _) => Location::Edge(1),
            (_, _, true) => Location::Edge(2),
            _ => Location::Interior,
        })
    }

    /// The linear interpolant of `z` at `p`, which lies in triangle `t` at `loc`.
    pub fn value(&self, z: &[f64], t: u32, loc: Location, p: [f64; 2]) -> f64 {
        value_in(self.vertices, z, self.triangles[t as usize], loc, p)
    }
}

/// The linear interpolant of `z` at `p`, which lies in the triangle of corners `tri` at
/// `loc`: a vertex's own value, on an edge the value along that edge alone, inside from
/// barycentric coordinates taken at the first corner.
pub fn value_in(
    vertices: &[[f64; 2]],
    z: &[f64],
    tri: [u32; 3],
    loc: Location,
    p: [f64; 2],
) -> f64 {
    match loc {
        Location::Vertex(k) => z[tri[k] as usize],
        Location::Edge(k) => {
            let (u, v) = (tri[k], tri[(k + 1) % 3]);
            along_edge(vertices, z, u, v, p).1
        }
        Location::Interior => {
            // Barycentric coordinates from corner a, in a frame at a: the differences of
            // nearby UTM coordinates are exact, the products stay small.
            let [a, b, c] = tri.map(|v| vertices[v as usize]);
            let [za, zb, zc] = tri.map(|v| z[v as usize]);
            let sub = |q: [f64; 2]| [q[0] - a[0], q[1] - a[1]];
            let cross = |u: [f64; 2], v: [f64; 2]| u[0] * v[1] - u[1] * v[0];
            let (ab, ac, ap) = (sub(b), sub(c), sub(p));
            let det = cross(ab, ac);
            let (wb, wc) = (cross(ap, ac) / det, cross(ab, ap) / det);
            za + wb * (zb - za) + wc * (zc - za)
        }
    }
}

/// The point of edge `uv` closest to `p`, as (squared distance, value). The edge is taken
/// from its lower-numbered end, so both triangles sharing it give the same value, and its
/// ends give their own Z exactly.
fn along_edge(vertices: &[[f64; 2]], z: &[f64], u: u32, v: u32, p: [f64; 2]) -> (f64, f64) {
    let (u, v) = if u < v { (u, v) } else { (v, u) };
    let (a, b) = (vertices[u as usize], vertices[v as usize]);
    let (za, zb) = (z[u as usize], z[v as usize]);
    let e = [b[0] - a[0], b[1] - a[1]];
    let ap = [p[0] - a[0], p[1] - a[1]];
    let len2 = e[0] * e[0] + e[1] * e[1];
    let t = if len2 > 0.0 {
        ((ap[0] * e[0] + ap[1] * e[1]) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (closest, value) = if t <= 0.0 {
        (a, za)
    } else if t >= 1.0 {
        (b, zb)
    } else {
        ([a[0] + t * e[0], a[1] + t * e[1]], za + t * (zb - za))
    };
    let (dx, dy) = (p[0] - closest[0], p[1] - closest[1]);
    (dx * dx + dy * dy, value)
}

/// Edges of exactly one non-degenerate triangle, with a grid of their boxes for nearest
/// queries. Ties in distance go to the edge listed first (by triangle, then corner).
struct Boundary {
    edges: Vec<[u32; 2]>,
    grid: BoxGrid,
    /// How far the grid's cell arithmetic may be off, as a distance.
    slack: f64,
}

impl Boundary {
    fn new(locator: &Locator<'_>) -> Self {
        let mut keyed: Vec<(u64, u32)> = Vec::with_capacity(3 * locator.triangles.len());
        for (t, tri) in locator.triangles.iter().enumerate() {
            if locator.sign[t] == 0.0 {
                continue;
            }
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                let key = (u64::from(a.min(b)) << 32) | u64::from(a.max(b));
                keyed.push((key, (3 * t + k) as u32));
            }
        }
        keyed.sort_unstable();
        let mut single: Vec<(u32, [u32; 2])> = Vec::new();
        let mut i = 0;
        while i < keyed.len() {
            let mut j = i + 1;
            while j < keyed.len() && keyed[j].0 == keyed[i].0 {
                j += 1;
            }
            if j == i + 1 {
                let key = keyed[i].0;
                single.push((keyed[i].1, [(key >> 32) as u32, key as u32]));
            }
            i = j;
        }
        single.sort_unstable();
        let edges: Vec<[u32; 2]> = single.into_iter().map(|(_, e)| e).collect();
        let ids: Vec<u32> = (0..edges.len() as u32).collect();
        let boxes: Vec<[f64; 4]> = edges
            .iter()
            .map(|e| bounding_box(e.map(|v| locator.vertices[v as usize])))
            .collect();
        let grid = BoxGrid::new(&ids, &boxes);
        let magnitude = grid
            .lo
            .iter()
            .chain(&grid.hi)
            .fold(0.0f64, |m, c| m.max(c.abs()));
        let cell: f64 = (0..2)
            .filter(|&k| grid.scale[k] > 0.0)
            .map(|k| 1.0 / grid.scale[k])
            .sum();
        Boundary {
            edges,
            grid,
            slack: 1e-9 * cell + 64.0 * f64::EPSILON * magnitude,
        }
    }

    /// Value at the closest point of the boundary: rings of cells around the query's
    /// (clamped) cell, until no unvisited cell can hold anything closer.
    fn nearest_value(&self, vertices: &[[f64; 2]], z: &[f64], p: [f64; 2]) -> f64 {
        if self.edges.is_empty() || p.iter().any(|c| !c.is_finite()) {
            return f64::NAN;
        }
        let [nx, ny] = self.grid.n.map(|n| n as isize);
        let [cx, cy] = self.grid.cell_of(p).map(|c| c as isize);
        let mut best: Option<(f64, u32, f64)> = None;
        let visit = |best: &mut Option<(f64, u32, f64)>, x: isize, y: isize| {
            for &e in self.grid.items([x as usize, y as usize]) {
                let [u, v] = self.edges[e as usize];
                let (d2, value) = along_edge(vertices, z, u, v, p);
                if best.is_none_or(|(bd, be, _)| d2 < bd || (d2 == bd && e < be)) {
                    *best = Some((d2, e, value));
                }
            }
        };
        for r in 0isize.. {
            let (x0, x1, y0, y1) = (cx - r, cx + r, cy - r, cy + r);
            for y in y0.max(0)..=y1.min(ny - 1) {
                if y == y0 || y == y1 {
                    for x in x0.max(0)..=x1.min(nx - 1) {
                        visit(&mut best, x, y);
                    }
                } else {
                    if x0 >= 0 {
                        visit(&mut best, x0, y);
                    }
                    if x1 < nx {
                        visit(&mut best, x1, y);
                    }
                }
            }
            if x0 <= 0 && y0 <= 0 && x1 >= nx - 1 && y1 >= ny - 1 {
                break;
            }
            if let Some((d2, _, _)) = best {
                // Anything not seen yet lies wholly beyond one side of the visited block.
                let mut bound = f64::INFINITY;
                if x1 < nx - 1 {
                    bound = bound.min(self.grid.boundary((x1 + 1) as usize, 0) - p[0]);
                }
                if x0 > 0 {
                    bound = bound.min(p[0] - self.grid.boundary(x0 as usize, 0));
                }
                if y1 < ny - 1 {
                    bound = bound.min(self.grid.boundary((y1 + 1) as usize, 1) - p[1]);
                }
                if y0 > 0 {
                    bound = bound.min(p[1] - self.grid.boundary(y0 as usize, 1));
                }
                let bound = bound - self.slack;
                if bound > 0.0 && d2 < bound * bound {
                    break;
                }
            }
        }
        best.map_or(f64::NAN, |(_, _, value)| value)
    }
}

/// Linear interpolation of `z` (one value per vertex) at each query: the values, and the
/// triangle each query was found in (`None` outside every triangle). On shared edges and
/// vertices the lowest-numbered triangle wins; at a vertex the value is that vertex's `z`
/// exactly. Degenerate (zero-area) triangles contain nothing. Outside, see [`Outside`].
///
/// # Panics
/// If `z` and `vertices` differ in length or a triangle refers to a missing vertex.
pub fn interpolate(
    vertices: &[[f64; 2]],
    triangles: &[[u32; 3]],
    z: &[f64],
    queries: &[[f64; 2]],
    outside: Outside,
) -> (Vec<f64>, Vec<Option<u32>>) {
    assert_eq!(z.len(), vertices.len(), "one z per vertex");
    assert!(queries.len() < u32::MAX as usize, "too many queries");
    let locator = Locator::new(vertices, triangles);
    let mut boundary: Option<Boundary> = None;
    let mut values = vec![f64::NAN; queries.len()];
    let mut found = vec![None; queries.len()];
    // Each answer depends on its query alone, so answer them cell by cell: random query
    // order otherwise makes every cell list, triangle and vertex read a cache miss
    // (measured about 5x slower at a million queries).
    for q in locator.grid.order(queries) {
        let p = queries[q as usize];
        match locator.locate(p) {
            Some((t, loc)) => {
                values[q as usize] = locator.value(z, t, loc, p);
                found[q as usize] = Some(t);
            }
            None if outside == Outside::Nearest => {
                values[q as usize] = boundary
                    .get_or_insert_with(|| Boundary::new(&locator))
                    .nearest_value(vertices, z, p);
            }
            None => {}
        }
    }
    (values, found)
}

#[cfg(test)]
mod test {
    use super::*;
    use proptest::prelude::*;

    /// Every triangle in index order: the definition of the location result.
    fn brute_locate(vertices: &[[f64; 2]], triangles: &[[u32; 3]], p: [f64; 2]) -> Option<u32> {
        triangles
            .iter()
            .position(|t| {
                let [a, b, c] = t.map(|v| vertices[v as usize]);
                let s = orient2d(a, b, c);
                let d = [orient2d(a, b, p), orient2d(b, c, p), orient2d(c, a, p)];
                s != 0.0 && d.iter().all(|&x| x * s >= 0.0)
            })
            .map(|t| t as u32)
    }

    /// Nearest boundary value by checking every edge that is in exactly one triangle.
    fn brute_nearest(
        vertices: &[[f64; 2]],
        triangles: &[[u32; 3]],
        z: &[f64],
        p: [f64; 2],
    ) -> (f64, f64) {
        let key = |a: u32, b: u32| (a.min(b), a.max(b));
        let edges: Vec<(u32, u32)> = triangles
            .iter()
            .flat_map(|t| (0..3).map(move |k| key(t[k], t[(k + 1) % 3])))
            .collect();
        let mut best = (f64::INFINITY, f64::NAN);
        for &(u, v) in &edges {
            if edges.iter().filter(|&&e| e == (u, v)).count() == 1 {
                let r = along_edge(vertices, z, u, v, p);
                if r.0 < best.0 {
                    best = r;
                }
            }
        }
        best
    }

    /// An n×n grid of unit squares, each split into two triangles along alternating diagonals,
    /// with z = 3 + 2x − y (plus an optional offset of the whole grid).
    fn grid_mesh(n: u32, origin: [f64; 2]) -> (Vec<[f64; 2]>, Vec<[u32; 3]>, Vec<f64>) {
        let (vertices, triangles) = crate::test_meshes::lattice(n, 1.0, origin);
        let z = vertices
            .iter()
            .map(|p| 3.0 + 2.0 * (p[0] - origin[0]) - (p[1] - origin[1]))
            .collect();
        (vertices, triangles, z)
    }

    #[test]
    fn empty_inputs() {
        let (v, t) = interpolate(&[], &[], &[], &[[0.0, 0.0]], Outside::Nearest);
        assert!(v[0].is_nan() && t[0].is_none());
        let (v, t) = interpolate(&[[0.0, 0.0]], &[], &[1.0], &[], Outside::Nan);
        assert!(v.is_empty() && t.is_empty());
    }

    #[test]
    fn vertices_edges_and_inside() {
        let vertices = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]];
        // The second triangle is clockwise: orientation must not matter.
        let triangles = [[0, 1, 2], [1, 2, 3]];
        let z = [0.1, 0.7, 0.3, 10.0];
        let q = [
            [0.0, 0.0],
            [1.0, 0.0],
            [1.0, 1.0],
            [0.5, 0.5],
            [0.5, 0.0],
            [0.25, 0.25],
            [2.0, 2.0],
        ];
        let (v, t) = interpolate(&vertices, &triangles, &z, &q, Outside::Nan);
        assert_eq!(&v[..3], &[0.1, 0.7, 10.0]);
        assert_eq!(&t[..4], &[Some(0), Some(0), Some(1), Some(0)]);
        assert!((v[3] - 0.5).abs() < 1e-15); // on the shared edge, midway 0.7 and 0.3
        assert!((v[4] - 0.4).abs() < 1e-15);
        assert!((v[5] - (0.1 + 0.25 * 0.6 + 0.25 * 0.2)).abs() < 1e-15);
        assert!(v[6].is_nan() && t[6].is_none());
    }

    #[test]
    fn nearest_outside_and_in_a_hole() {
        let (vertices, mut triangles, z) = grid_mesh(4, [0.0, 0.0]);
        // Remove the middle four squares' triangles: a hole from (1,1) to (3,3).
        triangles.retain(|t| {
            let c = t.iter().fold([0.0, 0.0], |s, &v| {
                [
                    s[0] + vertices[v as usize][0] / 3.0,
                    s[1] + vertices[v as usize][1] / 3.0,
                ]
            });
            !(c[0] > 1.0 && c[0] < 3.0 && c[1] > 1.0 && c[1] < 3.0)
        });
        let lin = |x: f64, y: f64| 3.0 + 2.0 * x - y;
        let q = [
            [2.0, 1.5],
            [2.9, 2.0],
            [-1.0, 2.5],
            [5.0, -3.0],
            [10.0, 10.0],
        ];
        let want = [
            lin(2.0, 1.0),
            lin(3.0, 2.0),
            lin(0.0, 2.5),
            lin(4.0, 0.0),
            lin(4.0, 4.0),
        ];
        let (v, t) = interpolate(&vertices, &triangles, &z, &q, Outside::Nearest);
        for k in 0..q.len() {
            assert!(t[k].is_none());
            assert!(
                (v[k] - want[k]).abs() < 1e-12,
                "query {k}: {} vs {}",
                v[k],
                want[k]
            );
        }
    }

    #[test]
    fn degenerate_triangles_contain_nothing() {
        let vertices = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [0.0, 1.0]];
        let triangles = [[0, 1, 2], [0, 2, 3]];
        let (_, t) = interpolate(
            &vertices,
            &triangles,
            &[0.0; 4],
            &[[1.0, 0.0]],
            Outside::Nan,
        );
        assert_eq!(t, vec![Some(1)]);
    }

    #[test]
    fn exact_at_vertices_near_utm() {
        let (vertices, triangles, _) = grid_mesh(6, [512_345.125, 5_012_345.375]);
        let z: Vec<f64> = (0..vertices.len())
            .map(|k| (k as f64 * 0.37).sin() * 40.0)
            .collect();
        let (v, t) = interpolate(&vertices, &triangles, &z, &vertices, Outside::Nan);
        assert_eq!(v, z);
        assert!(t.iter().all(Option::is_some));
    }

    fn random_mesh() -> impl Strategy<Value = (Vec<[f64; 2]>, Vec<[u32; 3]>, Vec<f64>)> {
        // Random (overlapping, mixed-orientation, sometimes degenerate) triangles over a few
        // lattice points: location must still be "first triangle containing the point".
        prop::collection::vec(
            [(0..6i32).prop_map(f64::from), (0..6i32).prop_map(f64::from)],
            3..12,
        )
        .prop_flat_map(|vertices| {
            let n = vertices.len() as u32;
            let z = prop::collection::vec(-50.0..50.0f64, vertices.len());
            (
                Just(vertices),
                prop::collection::vec([0..n, 0..n, 0..n], 0..12),
                z,
            )
        })
    }

    fn query() -> impl Strategy<Value = [f64; 2]> {
        let half = (-2..14i32).prop_map(|v| f64::from(v) * 0.5);
        prop_oneof![[half.clone(), half], [-1.0..7.0f64, -1.0..7.0f64]]
    }

    proptest! {
        #[test]
        fn location_is_brute_force(
            (vertices, triangles, z) in random_mesh(),
            queries in prop::collection::vec(query(), 1..40),
        ) {
            let (values, found) = interpolate(&vertices, &triangles, &z, &queries, Outside::Nan);
            for (k, &q) in queries.iter().enumerate() {
                prop_assert_eq!(found[k], brute_locate(&vertices, &triangles, q), "query {}", k);
                prop_assert_eq!(found[k].is_none(), values[k].is_nan());
            }
        }

        #[test]
        fn vertex_values_are_exact((vertices, triangles, z) in random_mesh()) {
            let (values, found) = interpolate(&vertices, &triangles, &z, &vertices, Outside::Nan);
            for (k, &p) in vertices.iter().enumerate() {
                if let Some(t) = found[k] {
                    // The vertex at this position: k itself or an exact copy of it.
                    let tri = triangles[t as usize];
                    // (A lower triangle of the soup may hold it without having it as a corner.)
                    if let Some(&v) = tri.iter().find(|&&v| vertices[v as usize] == p) {
                        prop_assert_eq!(values[k].to_bits(), z[v as usize].to_bits());
                    }
                }
            }
        }

        #[test]
        fn planes_are_reproduced(
            n in 1u32..8,
            origin in prop_oneof![Just([0.0, 0.0]), Just([512_000.0, 5_012_000.0])],
            queries in prop::collection::vec([-0.5..8.5f64, -0.5..8.5f64], 1..60),
            (a, b, c) in (-10.0..10.0f64, -10.0..10.0f64, -100.0..100.0f64),
        ) {
            let (vertices, triangles, _) = grid_mesh(n, origin);
            let plane = |p: [f64; 2]| c + a * (p[0] - origin[0]) + b * (p[1] - origin[1]);
            let z: Vec<f64> = vertices.iter().map(|&p| plane(p)).collect();
            let queries: Vec<[f64; 2]> =
                queries.iter().map(|q| [origin[0] + q[0], origin[1] + q[1]]).collect();
            let (values, found) = interpolate(&vertices, &triangles, &z, &queries, Outside::Nearest);
            let side = f64::from(n);
            for (k, &q) in queries.iter().enumerate() {
                let local = [q[0] - origin[0], q[1] - origin[1]];
                let inside = (0.0..=side).contains(&local[0]) && (0.0..=side).contains(&local[1]);
                prop_assert_eq!(found[k].is_some(), inside);
                let clamped = [origin[0] + local[0].clamp(0.0, side), origin[1] + local[1].clamp(0.0, side)];
                let want = plane(clamped);
                prop_assert!((values[k] - want).abs() <= 1e-9 * (1.0 + want.abs()),
                    "query {:?}: {} vs {}", local, values[k], want);
            }
        }

        #[test]
        fn nearest_is_brute_force(
            (vertices, triangles, z) in random_mesh(),
            queries in prop::collection::vec(query(), 1..20),
        ) {
            let (values, found) = interpolate(&vertices, &triangles, &z, &queries, Outside::Nearest);
            let valid: Vec<[u32; 3]> = triangles
                .iter()
                .copied()
                .filter(|t| {
                    let [a, b, c] = t.map(|v| vertices[v as usize]);
                    orient2d(a, b, c) != 0.0
                })
                .collect();
            for (k, &q) in queries.iter().enumerate() {
                if found[k].is_none() {
                    let (d2, want) = brute_nearest(&vertices, &valid, &z, q);
                    if d2.is_finite() {
                        // Same edge order and tie rule as the engine: the same edge wins.
                        prop_assert_eq!(values[k].to_bits(), want.to_bits(), "query {}", k);
                    } else {
                        prop_assert!(values[k].is_nan());
                    }
                }
            }
        }
    }
}
