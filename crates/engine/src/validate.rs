//! Exact checks of a finished conforming Delaunay triangulation.
//!
//! Everything that is a yes/no geometric question (orientation, empty circumcircle, convex
//! boundary turn) is answered with the exact predicates, so a report of zero problems means
//! the mesh really is a counter-clockwise, Delaunay, convex-boundary triangulated disk. The
//! only tolerance is in segment coverage, the engine's definition of an embedded segment
//! (`precision.rs`): a chain of constraint edges from one end to the other through every
//! input point lying exactly on the segment, every chain vertex within δ of it (Steiner
//! and crossing vertices are rounded to `f64`, and noding snaps vertices within ρ).

use crate::buckets::BucketGrid;
use crate::hash::{fast_map_with_capacity, FastMap};
use crate::precision::Precision;
use crate::predicates::{incircle, orient2d};

/// At most this many problem descriptions are kept in the report.
const MAX_PROBLEMS: usize = 20;

/// Marks "no vertex" / "no triangle" in index tables.
const NONE: u32 = u32::MAX;

#[derive(Debug, Clone, Default)]
pub struct ValidationReport {
    /// Vertices used by at least one triangle.
    pub n_vertices: usize,
    pub n_triangles: usize,
    pub n_edges: usize,
    /// Triangles with `orient2d <= 0`.
    pub not_ccw: usize,
    /// Directed edge used twice, index out of range, repeated vertex in a triangle.
    pub topology_errors: usize,
    /// Interior edges whose opposite vertex lies strictly inside the other circumcircle.
    pub not_delaunay: usize,
    /// Kept input points not used by any triangle.
    pub missing_points: usize,
    /// Input segments that are not a chain of constraint edges.
    pub uncovered_segments: usize,
    pub constraint_edges_not_in_mesh: usize,
    /// Boundary not one closed cycle, or a clockwise boundary turn.
    pub hull_errors: usize,
    /// `V - E + T == 1`: the mesh is a triangulated disk.
    pub euler_ok: bool,
    /// The first few problems, each naming the indices involved.
    pub problems: Vec<String>,
}

impl ValidationReport {
    pub fn is_valid(&self) -> bool {
        self.not_ccw == 0
            && self.topology_errors == 0
            && self.not_delaunay == 0
            && self.missing_points == 0
            && self.uncovered_segments == 0
            && self.constraint_edges_not_in_mesh == 0
            && self.hull_errors == 0
            && self.euler_ok
    }

    /// Records a problem; the message is only formatted while there is room for it.
    fn note(&mut self, message: impl FnOnce() -> String) {
        if self.problems.len() < MAX_PROBLEMS {
            self.problems.push(message());
        }
    }
}

/// Checks a finished conforming triangulation exactly; see [`ValidationReport`] for what is
/// counted. `vertices[..n_input]` are the input points, `segments` the original input
/// segments and `duplicate_of[i]` the kept point an input point was merged into.
pub fn validate(
    vertices: &[[f64; 2]],
    triangles: &[[u32; 3]],
    constraint_edges: &[[u32; 2]],
    n_input: usize,
    segments: &[[u32; 2]],
    duplicate_of: &[u32],
) -> ValidationReport {
    let mut report = ValidationReport {
        n_triangles: triangles.len(),
        ..Default::default()
    };
    let shape = check_triangle_shapes(vertices, triangles, &mut report);
    let edges = DirectedEdges::build(vertices.len(), triangles, &shape, &mut report);
    let boundary = check_edges(vertices, triangles, &shape, &edges, &mut report);
    check_boundary(vertices, &boundary, &mut report);
    let used = used_vertices(vertices.len(), triangles, &shape);
    report.n_vertices = used.iter().filter(|&&u| u).count();
    check_missing_points(&used, n_input, duplicate_of, &mut report);
    let euler = report.n_vertices as i64 - report.n_edges as i64 + triangles.len() as i64;
    report.euler_ok = euler == 1;
    if !report.euler_ok {
        report.note(|| format!("Euler characteristic V - E + T = {euler}, expected 1"));
    }
    check_constraint_edges(constraint_edges, &edges, &mut report);
    check_segment_coverage(
        vertices,
        constraint_edges,
        n_input,
        segments,
        duplicate_of,
        &mut report,
    );
    report
}

/// What the per-triangle checks found; `Broken` triangles stay out of the edge table.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Shape {
    Ccw,
    NotCcw,
    Broken,
}

fn check_triangle_shapes(
    vertices: &[[f64; 2]],
    triangles: &[[u32; 3]],
    report: &mut ValidationReport,
) -> Vec<Shape> {
    let n = vertices.len();
    let mut shape = Vec::with_capacity(triangles.len());
    for (t, &[a, b, c]) in triangles.iter().enumerate() {
        if [a, b, c].iter().any(|&v| v as usize >= n) {
            report.topology_errors += 1;
            report.note(|| format!("triangle {t} ({a}, {b}, {c}) has a vertex index >= {n}"));
            shape.push(Shape::Broken);
        } else if a == b || b == c || c == a {
            report.topology_errors += 1;
            report.note(|| format!("triangle {t} ({a}, {b}, {c}) repeats a vertex"));
            shape.push(Shape::Broken);
        } else if orient2d(
            vertices[a as usize],
            vertices[b as usize],
            vertices[c as usize],
        ) <= 0.0
        {
            report.not_ccw += 1;
            report.note(|| format!("triangle {t} ({a}, {b}, {c}) is not counter-clockwise"));
            shape.push(Shape::NotCcw);
        } else {
            shape.push(Shape::Ccw);
        }
    }
    shape
}

/// The three directed edges of a triangle, each with the vertex opposite to it.
#[inline]
fn directed_edges([a, b, c]: [u32; 3]) -> [(u32, u32, u32); 3] {
    [(a, b, c), (b, c, a), (c, a, b)]
}

/// Directed edge (a, b) -> the triangle that uses it (the lowest-numbered one, if several
/// do), stored as compressed rows per origin vertex sorted by destination. At millions of
/// edges this beats a hash table several times over: rows are built in two linear passes and
/// a triangle's neighbours live in nearby rows.
struct DirectedEdges {
    start: Vec<u32>,
    /// `(destination, triangle)`, grouped by origin vertex.
    out: Vec<(u32, u32)>,
}

impl DirectedEdges {
    fn build(
        n_vertices: usize,
        triangles: &[[u32; 3]],
        shape: &[Shape],
        report: &mut ValidationReport,
    ) -> Self {
        let usable = || {
            (triangles.iter().zip(shape).enumerate())
                .filter(|(_, (_, &s))| s != Shape::Broken)
                .map(|(t, (&tri, _))| (t as u32, tri))
        };
        let mut start = vec![0u32; n_vertices + 1];
        for (_, tri) in usable() {
            tri.iter().for_each(|&v| start[v as usize + 1] += 1);
        }
        for v in 0..n_vertices {
            start[v + 1] += start[v];
        }
        let mut fill = start.clone();
        let mut out = vec![(0, 0); start[n_vertices] as usize];
        for (t, tri) in usable() {
            for (a, b, _) in directed_edges(tri) {
                out[fill[a as usize] as usize] = (b, t);
                fill[a as usize] += 1;
            }
        }
        let edges = DirectedEdges { start, out };
        edges.sort_rows_and_report_repeats(report)
    }

    /// A manifold mesh uses each direction of an edge once; a second use means a fold, a
    /// repeated triangle, or an edge shared by more than two triangles.
    fn sort_rows_and_report_repeats(mut self, report: &mut ValidationReport) -> Self {
        for a in 0..self.start.len() - 1 {
            let row = &mut self.out[self.start[a] as usize..self.start[a + 1] as usize];
            row.sort_unstable();
            for pair in row.windows(2) {
                let [(b, first), (b2, t)] = [pair[0], pair[1]];
                if b == b2 {
                    report.topology_errors += 1;
                    report.note(|| {
                        format!("edge ({a}, {b}) is used in the same direction by triangles {first} and {t}")
                    });
                }
            }
        }
        self
    }

    #[inline]
    fn owner(&self, a: u32, b: u32) -> Option<u32> {
        let a = a as usize;
        let row = &self.out[self.start[a] as usize..self.start[a + 1] as usize];
        let k = row.partition_point(|&(to, _)| to < b);
        row.get(k).filter(|&&(to, _)| to == b).map(|&(_, t)| t)
    }

    fn contains_undirected(&self, a: u32, b: u32) -> bool {
        let in_range = (a as usize) < self.start.len() - 1 && (b as usize) < self.start.len() - 1;
        in_range && (self.owner(a, b).is_some() || self.owner(b, a).is_some())
    }
}

/// The vertex of `tri` that is neither `a` nor `b`.
#[inline]
fn third_vertex(tri: [u32; 3], a: u32, b: u32) -> u32 {
    tri.into_iter().find(|&v| v != a && v != b).unwrap_or(NONE)
}

/// Counts edges, runs the empty-circle test on every interior edge and returns the boundary
/// edges (directed edges without a twin), in triangle order.
fn check_edges(
    vertices: &[[f64; 2]],
    triangles: &[[u32; 3]],
    shape: &[Shape],
    edges: &DirectedEdges,
    report: &mut ValidationReport,
) -> Vec<[u32; 2]> {
    let mut boundary = Vec::new();
    for (t, &tri) in triangles.iter().enumerate() {
        for (a, b, c) in directed_edges(tri) {
            if shape[t] == Shape::Broken || edges.owner(a, b) != Some(t as u32) {
                continue; // a repeated use, already reported: count each edge once
            }
            match edges.owner(b, a) {
                None => {
                    boundary.push([a, b]);
                    report.n_edges += 1;
                }
                Some(twin) if a < b => {
                    report.n_edges += 1; // the twin's visit (b > a) skips it
                    let triangle_pair = (t as u32, twin);
                    check_empty_circle(
                        vertices,
                        triangles,
                        shape,
                        triangle_pair,
                        [a, b, c],
                        report,
                    );
                }
                Some(_) => {}
            }
        }
    }
    boundary
}

/// The Delaunay test of interior edge (a, b) between triangle `t = (a, b, c)` and its twin
/// `(b, a, d)`: `d` must not lie strictly inside the circle through a, b, c.
fn check_empty_circle(
    vertices: &[[f64; 2]],
    triangles: &[[u32; 3]],
    shape: &[Shape],
    (t, twin): (u32, u32),
    [a, b, c]: [u32; 3],
    report: &mut ValidationReport,
) {
    // incircle's sign is only meaningful for counter-clockwise triangles; the others are
    // reported already.
    if shape[t as usize] != Shape::Ccw || shape[twin as usize] != Shape::Ccw {
        return;
    }
    let d = third_vertex(triangles[twin as usize], a, b);
    let [pa, pb, pc, pd] = [a, b, c, d].map(|v| vtx(vertices, v));
    if incircle(pa, pb, pc, pd) > 0.0 {
        report.not_delaunay += 1;
        report.note(|| {
            format!("edge ({a}, {b}) is not Delaunay: vertex {d} of triangle {twin} is inside the circumcircle of triangle {t} ({a}, {b}, {c})")
        });
    }
}

#[inline]
fn vtx(vertices: &[[f64; 2]], v: u32) -> [f64; 2] {
    vertices[v as usize]
}

/// The boundary of a triangulated disk is one counter-clockwise cycle; the hull of the input
/// must be convex, so no turn along it may be clockwise (straight turns are fine: input
/// points on a hull edge).
fn check_boundary(vertices: &[[f64; 2]], boundary: &[[u32; 2]], report: &mut ValidationReport) {
    let Some(&[start, _]) = boundary.first() else {
        return; // no triangles, or broken topology: Euler and topology already say so
    };
    let mut next: FastMap<u32, u32> = fast_map_with_capacity(boundary.len());
    for &[a, b] in boundary {
        if let Some(other) = next.insert(a, b) {
            report.hull_errors += 1;
            report.note(|| {
                format!("boundary vertex {a} has two outgoing boundary edges (to {other} and {b})")
            });
        }
    }
    let cycle_len = walk_cycle(&next, start, boundary.len());
    if cycle_len != Some(boundary.len()) {
        report.hull_errors += 1;
        report.note(|| {
            format!("boundary is not one closed cycle: the walk from vertex {start} covers {cycle_len:?} of {} boundary edges", boundary.len())
        });
    }
    for &[a, b] in boundary {
        let Some(&c) = next.get(&b) else { continue };
        if orient2d(vtx(vertices, a), vtx(vertices, b), vtx(vertices, c)) < 0.0 {
            report.hull_errors += 1;
            report.note(|| {
                format!("boundary turns clockwise at vertex {b} ({a}, {b}, {c}): not convex")
            });
        }
    }
}

/// Length of the cycle through `start`, or `None` if the walk dead-ends or runs longer than
/// `limit` without coming back.
fn walk_cycle(next: &FastMap<u32, u32>, start: u32, limit: usize) -> Option<usize> {
    let mut v = start;
    for steps in 1..=limit {
        v = *next.get(&v)?;
        if v == start {
            return Some(steps);
        }
    }
    None
}

fn used_vertices(n: usize, triangles: &[[u32; 3]], shape: &[Shape]) -> Vec<bool> {
    let mut used = vec![false; n];
    for (tri, &s) in triangles.iter().zip(shape) {
        if s != Shape::Broken {
            tri.iter().for_each(|&v| used[v as usize] = true);
        }
    }
    used
}

/// The kept point an input point was merged into (itself when the table has no entry).
#[inline]
fn kept_point(duplicate_of: &[u32], i: u32) -> u32 {
    duplicate_of.get(i as usize).copied().unwrap_or(i)
}

fn check_missing_points(
    used: &[bool],
    n_input: usize,
    duplicate_of: &[u32],
    report: &mut ValidationReport,
) {
    for i in 0..n_input as u32 {
        let is_kept = kept_point(duplicate_of, i) == i;
        if is_kept && !used.get(i as usize).copied().unwrap_or(false) {
            report.missing_points += 1;
            report.note(|| format!("input point {i} is not a vertex of any triangle"));
        }
    }
}

fn check_constraint_edges(
    constraint_edges: &[[u32; 2]],
    edges: &DirectedEdges,
    report: &mut ValidationReport,
) {
    for (k, &[a, b]) in constraint_edges.iter().enumerate() {
        if !edges.contains_undirected(a, b) {
            report.constraint_edges_not_in_mesh += 1;
            report
                .note(|| format!("constraint edge {k} ({a}, {b}) is not an edge of any triangle"));
        }
    }
}

/// Undirected adjacency of the constraint edges, in compressed rows.
struct ConstraintGraph {
    start: Vec<u32>,
    neighbours: Vec<u32>,
}

impl ConstraintGraph {
    fn build(n: usize, constraint_edges: &[[u32; 2]]) -> Self {
        let usable = |&&[a, b]: &&[u32; 2]| a != b && (a as usize) < n && (b as usize) < n;
        let mut start = vec![0u32; n + 1];
        for &[a, b] in constraint_edges.iter().filter(usable) {
            start[a as usize + 1] += 1;
            start[b as usize + 1] += 1;
        }
        for v in 0..n {
            start[v + 1] += start[v];
        }
        let mut fill = start.clone();
        let mut neighbours = vec![0u32; start[n] as usize];
        for &[a, b] in constraint_edges.iter().filter(usable) {
            for (from, to) in [(a, b), (b, a)] {
                neighbours[fill[from as usize] as usize] = to;
                fill[from as usize] += 1;
            }
        }
        ConstraintGraph { start, neighbours }
    }

    #[inline]
    fn of(&self, v: u32) -> &[u32] {
        let v = v as usize;
        &self.neighbours[self.start[v] as usize..self.start[v + 1] as usize]
    }
}

/// An input segment p -> q, placing vertices by parameter along it and distance from it.
struct SegmentProbe {
    p: [f64; 2],
    d: [f64; 2],
    len2: f64,
    tolerance: f64,
}

impl SegmentProbe {
    fn new(p: [f64; 2], q: [f64; 2], tolerance: f64) -> Self {
        let d = [q[0] - p[0], q[1] - p[1]];
        let len2 = d[0] * d[0] + d[1] * d[1];
        SegmentProbe {
            p,
            d,
            len2,
            tolerance,
        }
    }

    /// The tolerance as a parameter step along the segment.
    fn slack(&self) -> f64 {
        self.tolerance / self.len2.sqrt()
    }

    /// `(t, distance)` of `w` from the segment's line: t = 0 at p, 1 at q. Computed
    /// relative to `p` so that UTM-sized coordinates keep their precision.
    fn place(&self, w: [f64; 2]) -> (f64, f64) {
        let r = [w[0] - self.p[0], w[1] - self.p[1]];
        let t = (r[0] * self.d[0] + r[1] * self.d[1]) / self.len2;
        let distance = (r[0] * self.d[1] - r[1] * self.d[0]).abs() / self.len2.sqrt();
        (t, distance)
    }
}

/// Reusable buffers of the coverage search (no allocation per segment).
struct CoverageSearch {
    visited_by: Vec<u32>,
    stamp: u32,
    stack: Vec<(u32, f64)>,
    candidates: Vec<(f64, u32, f64)>,
}

impl CoverageSearch {
    /// Is there a path `from -> to` of constraint edges whose vertices lie within the
    /// probe's tolerance of its segment, within the stretch from `t_from` to `t_to` of it
    /// (up to the tolerance), and advance along it (up to the tolerance)? Reachability
    /// from a vertex only depends on the vertex, so each is expanded once per search and
    /// the search is linear. Neighbours closest to the line go first, so fans of nearly
    /// parallel segments sharing an apex find their own chain straight away.
    fn covers(
        &mut self,
        graph: &ConstraintGraph,
        vertices: &[[f64; 2]],
        probe: &SegmentProbe,
        (from, t_from): (u32, f64),
        (to, t_to): (u32, f64),
    ) -> bool {
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.visited_by.fill(NONE);
            self.stamp = 1;
        }
        let stamp = self.stamp;
        let slack = probe.slack();
        let (lo, hi) = (t_from - slack, t_to + slack);
        self.stack.clear();
        self.stack.push((from, t_from));
        self.visited_by[from as usize] = stamp;
        while let Some((u, tu)) = self.stack.pop() {
            self.candidates.clear();
            for &w in graph.of(u) {
                if self.visited_by[w as usize] == stamp {
                    continue;
                }
                // Rounded Steiner points a few ulps apart may step back by up to the
                // tolerance; the visited stamps still keep the search finite. The target
                // too is reached only without going back (a chain that runs past a stop
                // and returns to it does not visit the stops in order).
                let (tw, distance) = probe.place(vtx(vertices, w));
                if w == to {
                    if tw > tu - slack {
                        return true;
                    }
                    continue; // not visited: it may still be reached the right way
                }
                if distance <= probe.tolerance && tw >= lo && tw <= hi && tw > tu - slack {
                    self.candidates.push((distance, w, tw));
                }
            }
            // Farthest first onto the stack, so the closest is expanded next.
            self.candidates
                .sort_unstable_by(|x, y| y.0.total_cmp(&x.0).then(y.1.cmp(&x.1)));
            for &(_, w, tw) in &self.candidates {
                self.visited_by[w as usize] = stamp;
                self.stack.push((w, tw));
            }
        }
        false
    }
}

/// Is `x`, known to lie exactly on the line `pq`, strictly between `p` and `q`? Exact: it
/// only compares coordinates along an axis on which `p` and `q` differ.
fn strictly_between(p: [f64; 2], q: [f64; 2], x: [f64; 2]) -> bool {
    let k = usize::from((q[1] - p[1]).abs() > (q[0] - p[0]).abs());
    (p[k] < x[k] && x[k] < q[k]) || (q[k] < x[k] && x[k] < p[k])
}

/// The kept input points lying exactly on the open segment p–q (exact orientation), in
/// order from p, found in a bucket grid of the kept input points.
fn points_exactly_on(
    vertices: &[[f64; 2]],
    grid: &BucketGrid,
    kept: &[u32],
    (i, j): (u32, u32),
    found: &mut Vec<(f64, u32)>,
) {
    found.clear();
    let (p, q) = (vtx(vertices, i), vtx(vertices, j));
    let k = usize::from((q[1] - p[1]).abs() > (q[0] - p[0]).abs());
    let sign = if q[k] > p[k] { 1.0 } else { -1.0 };
    grid.for_each_near_segment(p, q, 0.0, |g| {
        let w = kept[g as usize];
        let pw = vtx(vertices, w);
        if w != i && w != j && orient2d(p, q, pw) == 0.0 && strictly_between(p, q, pw) {
            found.push((sign * pw[k], w));
        }
    });
    found.sort_unstable_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
    found.dedup_by_key(|x| x.1);
}

/// Each input segment must be a chain of constraint edges from one end to the other
/// through every kept input point lying exactly on it (in order), every vertex of the
/// chain within δ (`precision.rs`, from the input points) of the segment.
fn check_segment_coverage(
    vertices: &[[f64; 2]],
    constraint_edges: &[[u32; 2]],
    n_input: usize,
    segments: &[[u32; 2]],
    duplicate_of: &[u32],
    report: &mut ValidationReport,
) {
    let n = vertices.len();
    let graph = ConstraintGraph::build(n, constraint_edges);
    let tolerance = Precision::of(&vertices[..n_input.min(n)]).chain_tolerance();
    let kept: Vec<u32> = (0..n_input.min(n) as u32)
        .filter(|&i| kept_point(duplicate_of, i) == i)
        .collect();
    let kept_coords: Vec<[f64; 2]> = kept.iter().map(|&i| vtx(vertices, i)).collect();
    let grid = BucketGrid::new(&kept_coords, 0.0);
    drop(kept_coords);
    let mut search = CoverageSearch {
        visited_by: vec![NONE; n],
        stamp: 0,
        stack: Vec::new(),
        candidates: Vec::new(),
    };
    let mut on: Vec<(f64, u32)> = Vec::new();
    for (k, &[a, b]) in segments.iter().enumerate() {
        let (i, j) = (kept_point(duplicate_of, a), kept_point(duplicate_of, b));
        if i == j {
            continue; // zero length once duplicates are merged: nothing to cover
        }
        let in_range = (i as usize) < n && (j as usize) < n;
        if !in_range {
            report.uncovered_segments += 1;
            report.note(|| {
                format!("input segment {k} ({a}, {b}) refers to a vertex outside the mesh")
            });
            continue;
        }
        points_exactly_on(vertices, &grid, &kept, (i, j), &mut on);
        let probe = SegmentProbe::new(vtx(vertices, i), vtx(vertices, j), tolerance);
        let mut stops: Vec<(u32, f64)> = Vec::with_capacity(on.len() + 2);
        stops.push((i, 0.0));
        stops.extend(
            on.iter()
                .map(|&(_, w)| (w, probe.place(vtx(vertices, w)).0)),
        );
        stops.push((j, 1.0));
        // Stop to stop, so the chain visits them in order: the step rule keeps it from
        // going back past one, except within a cluster of points closer than δ, where
        // order means nothing.
        let broken = stops
            .windows(2)
            .find(|pair| !search.covers(&graph, vertices, &probe, pair[0], pair[1]));
        if let Some(pair) = broken {
            report.uncovered_segments += 1;
            let (from, to) = (pair[0].0, pair[1].0);
            report.note(|| {
                if on.is_empty() {
                    format!("input segment {k} ({a}, {b}) is not covered by a chain of constraint edges from {i} to {j}")
                } else {
                    format!("input segment {k} ({a}, {b}) is not covered by a chain of constraint edges from {i} to {j} through the {} input points lying exactly on it (broken between {from} and {to})", on.len())
                }
            });
        }
    }
}

#[cfg(test)]
mod test {
    use super::*;

    fn identity(n: usize) -> Vec<u32> {
        (0..n as u32).collect()
    }

    /// Validates a mesh whose vertices are all input points.
    fn check(
        vertices: &[[f64; 2]],
        triangles: &[[u32; 3]],
        constraints: &[[u32; 2]],
        segments: &[[u32; 2]],
    ) -> ValidationReport {
        let n = vertices.len();
        validate(vertices, triangles, constraints, n, segments, &identity(n))
    }

    const SQUARE: [[f64; 2]; 4] = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];

    /// Diamond 0..4 around centre vertex 4, which splits segment (0, 1) in two.
    fn diamond_with_centre(centre: [f64; 2]) -> (Vec<[f64; 2]>, Vec<[u32; 3]>) {
        let vertices = vec![[0.0, 0.0], [2.0, 0.0], [1.0, 1.0], [1.0, -1.0], centre];
        let triangles = vec![[0, 3, 4], [3, 1, 4], [1, 2, 4], [2, 0, 4]];
        (vertices, triangles)
    }

    #[test]
    fn square_with_diagonal_is_valid() {
        let r = check(&SQUARE, &[[0, 1, 2], [0, 2, 3]], &[[0, 2]], &[[0, 2]]);
        assert!(r.is_valid(), "{r:?}");
        assert_eq!((r.n_vertices, r.n_edges, r.n_triangles), (4, 5, 2));
        assert!(r.euler_ok);
        assert!(r.problems.is_empty());
    }

    #[test]
    fn wrong_diagonal_of_a_rhombus_is_not_delaunay() {
        let v = [[0.0, 0.0], [1.0, -0.3], [2.0, 0.0], [1.0, 0.3]];
        let r = check(&v, &[[0, 1, 2], [0, 2, 3]], &[], &[]);
        assert_eq!(r.not_delaunay, 1);
        assert!(!r.is_valid());
        assert!(
            r.problems[0].contains("edge (0, 2) is not Delaunay"),
            "{:?}",
            r.problems
        );
        let flipped = check(&v, &[[0, 1, 3], [1, 2, 3]], &[], &[]);
        assert!(flipped.is_valid(), "{flipped:?}");
    }

    #[test]
    fn cocircular_square_is_delaunay_either_way() {
        for tris in [[[0, 1, 2], [0, 2, 3]], [[0, 1, 3], [1, 2, 3]]] {
            assert_eq!(check(&SQUARE, &tris, &[], &[]).not_delaunay, 0);
        }
    }

    #[test]
    fn clockwise_triangle_is_flagged() {
        let r = check(&SQUARE[..3], &[[0, 2, 1]], &[], &[]);
        assert_eq!(r.not_ccw, 1);
        assert!(!r.is_valid());
        assert_eq!(
            r.problems[0],
            "triangle 0 (0, 2, 1) is not counter-clockwise"
        );
        let flat = check(
            &[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]],
            &[[0, 1, 2]],
            &[],
            &[],
        );
        assert_eq!(flat.not_ccw, 1);
    }

    #[test]
    fn unused_input_point_is_missing_unless_merged() {
        let mut v = SQUARE.to_vec();
        v.push([0.5, 0.25]); // 4: not triangulated
        v.push([0.0, 0.0]); // 5: duplicate of 0
        let dup = [0, 1, 2, 3, 4, 0];
        let r = validate(&v, &[[0, 1, 2], [0, 2, 3]], &[], 6, &[[5, 2]], &dup);
        assert_eq!(r.missing_points, 1);
        assert_eq!(r.n_vertices, 4);
        assert!(r.problems[0].contains("input point 4"), "{:?}", r.problems);
        // Segment (5, 2) maps to (0, 2), which is not a constraint edge here.
        assert_eq!(r.uncovered_segments, 1);
    }

    #[test]
    fn segment_covered_through_steiner_point_slightly_off_the_line() {
        let (v, t) = diamond_with_centre([1.0, 1e-12]);
        let r = check(&v[..], &t, &[[0, 4], [4, 1]], &[[0, 1]]);
        assert!(r.is_valid(), "{r:?}");
        assert_eq!((r.n_vertices, r.n_edges), (5, 8));
    }

    #[test]
    fn segment_covered_at_utm_magnitude_by_a_rounded_midpoint() {
        let o: [f64; 2] = [512_345.678, 5_123_456.789];
        let a = [o[0], o[1]];
        let b = [o[0] + 2.0 * 0.001 + 1e-9, o[1] + 0.3 * 0.001];
        let m = [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
        let tolerance = Precision::of(&[a, b]).chain_tolerance();
        // Next float up in y: one ulp off the line, as a rounded Steiner point would be.
        let off = [m[0], f64::from_bits(m[1].to_bits() + 1)];
        let probe = SegmentProbe::new(a, b, tolerance);
        assert!(probe.place(off).1 <= tolerance);
        let far = [m[0], m[1] + 1e-4];
        assert!(
            probe.place(far).1 > tolerance,
            "a tenth of a millimetre is not rounding"
        );
    }

    /// Segment 0-1 along the x axis with input point 2 exactly on it and input point 3 a
    /// picometre below it, triangulated with both.
    fn two_points_on_and_near_a_segment() -> (Vec<[f64; 2]>, Vec<[u32; 3]>) {
        let v = vec![
            [0.0, 0.0],
            [2.0, 0.0],
            [1.0, 0.0],
            [1.0, -1e-12],
            [1.0, 1.0],
            [1.0, -1.0],
        ];
        let t = vec![
            [0, 2, 4],
            [2, 1, 4],
            [0, 3, 2],
            [3, 1, 2],
            [0, 5, 3],
            [5, 1, 3],
        ];
        (v, t)
    }

    #[test]
    fn a_chain_must_pass_through_every_input_point_exactly_on_its_segment() {
        let (v, t) = two_points_on_and_near_a_segment();
        // Through 2 (exactly on): embedded.
        let through = check(&v, &t, &[[0, 2], [1, 2]], &[[0, 1]]);
        assert!(through.is_valid(), "{through:?}");
        // Through 3 (within δ, but not exactly on) only: 2 is skipped, not embedded.
        let around = check(&v, &t, &[[0, 3], [1, 3]], &[[0, 1]]);
        assert_eq!(around.uncovered_segments, 1, "{around:?}");
        assert!(around.problems[0].contains("through the 1 input points lying exactly on it"));
        // Through 3 and then 2 is fine: 3 is within δ and 2 is on the chain.
        let both = check(&v, &t, &[[0, 3], [2, 3], [1, 2]], &[[0, 1]]);
        assert!(both.is_valid(), "{both:?}");
    }

    #[test]
    fn chain_vertices_within_rounding_of_an_end_count() {
        // A chain that reaches the end through a vertex one ulp beyond it (t rounds to 1)
        // is a chain within δ: the end's neighbourhood is part of the closed segment.
        let end = [2.0, 0.0];
        let beyond = [f64::from_bits(2.0f64.to_bits() + 1), 0.0];
        let v = vec![[0.0, 0.0], end, beyond, [1.0, 1.0], [1.0, -1.0]];
        let probe = SegmentProbe::new(v[0], v[1], Precision::of(&v).chain_tolerance());
        let (t, distance) = probe.place(beyond);
        assert!(t > 1.0 && t <= 1.0 + probe.slack() && distance == 0.0);
    }

    #[test]
    fn segment_not_covered_is_flagged() {
        let (v, t) = diamond_with_centre([1.0, 0.0]);
        let half = check(&v, &t, &[[0, 4]], &[[0, 1]]);
        assert_eq!(half.uncovered_segments, 1);
        assert!(half.problems[0].starts_with("input segment 0 (0, 1)"));
        // A chain of mesh edges through a vertex far off the segment does not count.
        let detour = check(&v, &t, &[[0, 2], [2, 1]], &[[0, 1]]);
        assert_eq!(detour.uncovered_segments, 1);
        // A chain that goes backwards along the segment does not count either.
        let (v2, t2) = diamond_with_centre([1.0, 0.0]);
        let back = check(&v2, &t2, &[[0, 4], [4, 1]], &[[4, 1], [0, 4]]);
        assert_eq!(back.uncovered_segments, 0);
    }

    #[test]
    fn constraint_edge_must_be_a_mesh_edge() {
        let (v, t) = diamond_with_centre([1.0, 1e-3]);
        let r = check(&v, &t, &[[0, 1]], &[[0, 1]]);
        assert_eq!(r.constraint_edges_not_in_mesh, 1);
        assert_eq!(
            r.uncovered_segments, 0,
            "(0, 1) itself is a chain of one edge"
        );
        assert!(!r.is_valid());
    }

    #[test]
    fn fan_of_nearly_parallel_segments_shares_an_apex() {
        // Apex 0 and chains 0 -> m_k -> e_k at 0.01 degree steps: each segment must find its
        // own midpoint among neighbours that are all nearly on it.
        let mut v = vec![[0.0, 0.0]];
        let mut constraints = Vec::new();
        let mut segments = Vec::new();
        for k in 0..5 {
            let angle = (k as f64 * 0.01f64).to_radians();
            let end = [1000.0 * angle.cos(), 1000.0 * angle.sin()];
            let (mid, e) = (v.len() as u32, v.len() as u32 + 1);
            v.push([end[0] / 2.0, end[1] / 2.0]);
            v.push(end);
            constraints.extend([[0, mid], [mid, e]]);
            segments.push([0, e]);
        }
        let graph = ConstraintGraph::build(v.len(), &constraints);
        let mut search = CoverageSearch {
            visited_by: vec![NONE; v.len()],
            stamp: 0,
            stack: Vec::new(),
            candidates: Vec::new(),
        };
        let tolerance = Precision::of(&v).chain_tolerance();
        let probe_of = |i: u32, j: u32| SegmentProbe::new(v[i as usize], v[j as usize], tolerance);
        for &[i, j] in &segments {
            let probe = probe_of(i, j);
            assert!(
                search.covers(&graph, &v, &probe, (i, 0.0), (j, 1.0)),
                "segment {i}-{j}"
            );
        }
        // A chain hopping from ray 0 (midpoint 1) to the end of ray 1 (vertex 4) is rejected:
        // at 500 m, 0.01 degree is 8.7 cm off the line.
        let hop = ConstraintGraph::build(v.len(), &[[0, 1], [1, 4]]);
        assert!(!search.covers(&hop, &v, &probe_of(0, 4), (0, 0.0), (4, 1.0)));
    }

    #[test]
    fn input_point_exactly_on_a_segment_is_a_legal_chain_member() {
        let (v, t) = diamond_with_centre([1.0, 0.0]);
        let r = check(&v, &t, &[[0, 4], [4, 1]], &[[0, 1]]);
        assert!(r.is_valid(), "{r:?}");
    }

    #[test]
    fn non_convex_boundary_is_flagged() {
        let v = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [1.0, 1.0], [0.0, 2.0]];
        let r = check(&v, &[[0, 1, 3], [1, 2, 3], [0, 3, 4]], &[], &[]);
        assert_eq!(r.hull_errors, 1, "{r:?}");
        assert!(r.euler_ok && r.not_delaunay == 0 && r.topology_errors == 0);
        assert!(r.problems[0].contains("clockwise at vertex 3"));
    }

    #[test]
    fn straight_boundary_turn_is_convex() {
        // Vertex 1 lies on the hull edge (0, 2).
        let v = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [1.0, 1.0]];
        let r = check(&v, &[[0, 1, 3], [1, 2, 3]], &[], &[]);
        assert!(r.is_valid(), "{r:?}");
    }

    #[test]
    fn euler_detects_two_components_and_holes() {
        let v = [
            [0.0, 0.0],
            [1.0, 0.0],
            [0.0, 1.0],
            [5.0, 0.0],
            [6.0, 0.0],
            [5.0, 1.0],
        ];
        let r = check(&v, &[[0, 1, 2], [3, 4, 5]], &[], &[]);
        assert!(!r.euler_ok);
        assert_eq!(r.hull_errors, 1, "two boundary cycles");
        // A square annulus: outer square 0..4, inner square 4..8, eight triangles.
        let ring = [
            [0.0, 0.0],
            [3.0, 0.0],
            [3.0, 3.0],
            [0.0, 3.0],
            [1.0, 1.0],
            [2.0, 1.0],
            [2.0, 2.0],
            [1.0, 2.0],
        ];
        let tris = [
            [0, 1, 5],
            [0, 5, 4],
            [1, 2, 6],
            [1, 6, 5],
            [2, 3, 7],
            [2, 7, 6],
            [3, 0, 4],
            [3, 4, 7],
        ];
        let r = check(&ring, &tris, &[], &[]);
        assert!(!r.euler_ok, "V - E + T = 0 for an annulus");
        assert!(r.hull_errors >= 1);
    }

    #[test]
    fn topology_errors() {
        let r = check(&SQUARE, &[[0, 1, 2], [0, 1, 2]], &[], &[]);
        assert_eq!(r.topology_errors, 3, "each directed edge used twice");
        let r = check(&SQUARE, &[[0, 1, 7], [0, 0, 1]], &[], &[]);
        assert_eq!(r.topology_errors, 2);
        assert!(r.problems[0].contains("index >= 4") && r.problems[1].contains("repeats"));
        assert!(!r.is_valid());
    }

    #[test]
    fn problem_list_is_capped() {
        let v: Vec<[f64; 2]> = (0..100).map(|i| [i as f64, (i * i % 7) as f64]).collect();
        let r = check(&v, &[], &[], &[]);
        assert_eq!(r.missing_points, 100);
        assert_eq!(r.problems.len(), MAX_PROBLEMS);
    }

    /// A `side x side` grid with jittered interior points, each square split along its
    /// Delaunay diagonal, at UTM magnitude. The jitter is small, so only the two triangles of
    /// a square compete; the boundary rows stay straight, so the hull is convex.
    fn jittered_grid(side: usize) -> (Vec<[f64; 2]>, Vec<[u32; 3]>) {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut jitter = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 0.01 - 0.005
        };
        let o = [500_000.0, 5_000_000.0];
        let mut v = Vec::with_capacity(side * side);
        for y in 0..side {
            for x in 0..side {
                let interior = x > 0 && y > 0 && x + 1 < side && y + 1 < side;
                let (jx, jy) = if interior {
                    (jitter(), jitter())
                } else {
                    (0.0, 0.0)
                };
                v.push([o[0] + x as f64 + jx, o[1] + y as f64 + jy]);
            }
        }
        let id = |x: usize, y: usize| (y * side + x) as u32;
        let mut t = Vec::with_capacity(2 * (side - 1) * (side - 1));
        for y in 0..side - 1 {
            for x in 0..side - 1 {
                let [a, b, c, d] = [id(x, y), id(x + 1, y), id(x + 1, y + 1), id(x, y + 1)];
                let p = |i: u32| v[i as usize];
                if incircle(p(a), p(b), p(c), p(d)) > 0.0 {
                    t.extend([[a, b, d], [b, c, d]]);
                } else {
                    t.extend([[a, b, c], [a, c, d]]);
                }
            }
        }
        (v, t)
    }

    #[test]
    fn jittered_grid_is_valid() {
        let (v, t) = jittered_grid(30);
        // The bottom row as one segment, covered through the 28 input points on it.
        let constraints: Vec<[u32; 2]> = (0..29).map(|x| [x, x + 1]).collect();
        let r = check(&v, &t, &constraints, &[[0, 29]]);
        assert!(r.is_valid(), "{r:?}");
        // Interior jittered points are off the line from 30 to 59: a chain through them fails.
        let row: Vec<[u32; 2]> = (30..59).map(|x| [x, x + 1]).collect();
        let r = check(&v, &t, &row, &[[30, 59]]);
        assert_eq!(r.uncovered_segments, 1);
    }

    #[test]
    #[ignore = "timing: cargo test --release --lib validate -- --ignored --nocapture"]
    fn timing_one_million_points() {
        let (v, t) = jittered_grid(1000);
        // Constrain every horizontal grid edge; segments are whole rows (boundary rows) and
        // the single grid edges (interior rows, which are not straight).
        let id = |x: u32, y: u32| y * 1000 + x;
        let constraints: Vec<[u32; 2]> = (0..1000)
            .flat_map(|y| (0..999).map(move |x| [id(x, y), id(x + 1, y)]))
            .collect();
        let mut segments: Vec<[u32; 2]> = constraints[999..998 * 999].to_vec();
        segments.extend([[id(0, 0), id(999, 0)], [id(0, 999), id(999, 999)]]);
        let start = std::time::Instant::now();
        let r = check(&v, &t, &constraints, &segments);
        let elapsed = start.elapsed();
        println!(
            "validate {} points, {} triangles, {} constraint edges, {} segments: {elapsed:?}",
            v.len(),
            t.len(),
            constraints.len(),
            segments.len()
        );
        assert!(r.is_valid(), "{r:?}");
        assert_eq!(r.n_triangles, 1998 * 999);
    }
}
