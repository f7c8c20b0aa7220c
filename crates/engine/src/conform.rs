//! The whole pipeline from points and segments to a conforming Delaunay mesh:
//! check input → merge duplicates → (node ‖ Delaunay) → refine → check → flat output.

use crate::budget;
use crate::control::Control;
use crate::error::Error;
use crate::etcm::{BudgetExceeded, Method, Plan, RefineStats, RefineStop, Refiner, Settings};
use crate::input::check_input;
use crate::insert::{locate, Location as Walked};
use crate::interp::{interpolate, value_in, Location as At, Outside as InterpOutside};
use crate::mesh::{Mesh, EMPTY};
use crate::noding::{node, Chains};
use crate::order::{dedupe_and_order, PointOrder};
use crate::precision::Precision;
use crate::triangulate::Triangulation;

#[derive(Debug, Clone)]
pub struct Options {
    pub method: Method,
    /// Most Steiner points refinement may add; `None` picks a generous default.
    pub max_steiner: Option<usize>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            method: Method::Etcm,
            max_steiner: None,
        }
    }
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct Stats {
    pub duplicates_merged: usize,
    pub crossings_noded: usize,
    pub zero_length_dropped: usize,
    pub duplicate_segments_dropped: usize,
    pub flips: u64,
    /// The Steiner budget the call ran with (given, or the default for its input).
    pub steiner_budget: usize,
    pub refine: RefineStats,
    /// Seconds spent in each stage, in pipeline order.
    pub timings: Timings,
}

/// Wall-clock seconds of the stages on the calling thread. Noding of large inputs runs on
/// a second thread during `delaunay`; `noding` is then only what is left after it (the
/// wait, if the triangulation finished first, and the crossing vertices' insertion).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Timings {
    pub check_and_merge: f64,
    pub noding: f64,
    pub delaunay: f64,
    pub refine: f64,
    /// The exact check that every segment is embedded, before anything is returned.
    pub check: f64,
    pub output: f64,
}

/// A conforming Delaunay mesh. Vertex rows: the `n_input` input points (bit-identical,
/// duplicates included but unused), then the crossing vertices made by noding, then the
/// Steiner points in the order they were added.
#[derive(Debug, Clone)]
pub struct Conformed {
    pub vertices: Vec<[f64; 2]>,
    /// Counter-clockwise triangles.
    pub triangles: Vec<[i64; 3]>,
    /// Mesh edges lying on input segments, each [lower id, higher id], sorted.
    pub constraint_edges: Vec<[u32; 2]>,
    /// Input segment of each constraint edge.
    pub constraint_edge_segment: Vec<u32>,
    /// Input segment that each added vertex (row `n_input + k`) lies on.
    pub added_vertex_segment: Vec<u32>,
    pub n_input: usize,
    pub n_crossing_vertices: usize,
    pub duplicate_of: Vec<u32>,
    pub stats: Stats,
    /// Set when refinement stopped at the Steiner budget; the mesh is then Delaunay but
    /// not every segment is embedded.
    pub budget_exceeded: Option<BudgetExceeded>,
}

impl Conformed {
    pub fn n_steiner(&self) -> usize {
        self.stats.refine.steiner_points
    }

    /// The triangles with the engine's own index type, for the interpolation, gridding
    /// and validation functions that take them so.
    pub fn triangles_u32(&self) -> Vec<[u32; 3]> {
        self.triangles.iter().map(|t| t.map(|v| v as u32)).collect()
    }
}

/// Conforming Delaunay triangulation of `points` with every segment embedded as a chain
/// of edges. Segments are pairs of indices into `points`.
pub fn conforming_delaunay(
    points: &[[f64; 2]],
    segments: &[[i64; 2]],
    options: &Options,
) -> Result<Conformed, Error> {
    conforming_delaunay_with(points, segments, options, &Control::none())
}

/// [`conforming_delaunay`] that `control` can stop (its deadline, its cancel callback),
/// with `Error::TimedOut` or `Error::Cancelled`.
pub fn conforming_delaunay_with(
    points: &[[f64; 2]],
    segments: &[[i64; 2]],
    options: &Options,
    control: &Control,
) -> Result<Conformed, Error> {
    let beside = points.len() + segments.len() >= BESIDE_FROM;
    conform(points, segments, options, control, beside)
}

/// [`conforming_delaunay`], noding and the output's constraint edges on a second thread
/// when `beside` (and there are segments), otherwise on this one; the result is the same.
fn conform(
    points: &[[f64; 2]],
    segments: &[[i64; 2]],
    options: &Options,
    control: &Control,
    beside: bool,
) -> Result<Conformed, Error> {
    let mut clock = Clock::start();
    check_input(points, segments)?;
    let precision = Precision::of(points);
    // The mesh numbers its vertices in insertion (BRIO) order, not input order: ids then
    // follow the Hilbert curve, so the coordinates and triangles that a walk, a flip or a
    // rotation around a vertex touches are close in memory. With input order every such
    // access is a cache miss at 1e6 points. `order[v]` is the input row of mesh vertex v.
    let PointOrder {
        duplicate_of: dup,
        order,
    } = dedupe_and_order(points);
    let n_kept = order.len();
    // Segment ids along the way: input → non-zero-length (mesh ids) → noded units. The
    // mesh ids of the segments' ends need the inverse of `order`: a scatter across the
    // whole id range, so it is made beside the triangulation with noding (below).
    let segment_ids = || -> (Vec<[u32; 2]>, Vec<u32>) {
        let mut internal = vec![EMPTY; points.len()];
        for (v, &i) in order.iter().enumerate() {
            internal[i as usize] = v as u32;
        }
        segments
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let end = |k: usize| internal[dup[s[k] as usize] as usize];
                ([end(0), end(1)], i as u32)
            })
            .filter(|(s, _)| s[0] != s[1])
            .unzip()
    };
    // Noding and the refinement plan need the coordinates only: for large inputs they are
    // made on a second thread beside the triangulation.
    let gather = || order.iter().map(|&i| points[i as usize]);
    let early_job = || {
        let (nonzero, nonzero_input) = segment_ids();
        let coords: Vec<[f64; 2]> = if nonzero.is_empty() {
            Vec::new()
        } else {
            gather().collect()
        };
        let noded = node(coords, &nonzero, precision).map(|mut noded| {
            let units = std::mem::take(&mut noded.units);
            let plan = Plan::new(&noded.points, units);
            (noded, plan)
        });
        (nonzero, nonzero_input, noded)
    };
    let triangulate = || {
        // Room for the vertices noding and refinement will add (ETCM adds about one per
        // segment, bisection 1.6), so the mesh arrays do not move while they grow.
        let mut coords: Vec<[f64; 2]> = Vec::with_capacity(n_kept + 2 * segments.len() + 1024);
        coords.extend(gather());
        Triangulation::in_given_order(coords, control)
    };
    let check_and_merge = clock.lap();
    let (built, (nonzero, nonzero_input, noded)) = if beside && !segments.is_empty() {
        std::thread::scope(|scope| {
            let job = scope.spawn(early_job);
            let built = triangulate();
            let early = job
                .join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
            (built, early)
        })
    } else {
        let early = early_job();
        (triangulate(), early)
    };
    let mut tri = built?;
    let delaunay = clock.lap();
    let (mut noded, plan) = noded.map_err(|u| Error::NodingUnresolved {
        segment: nonzero_input[u.segment as usize] as usize,
    })?;
    // Crossing vertices go into the mesh after the points (ids from `n_kept` on).
    let crossing_points = noded.points.split_off(n_kept.min(noded.points.len()));
    let n_crossing_vertices = crossing_points.len();
    for p in crossing_points {
        let hint = tri.inserter.hint;
        tri.add_vertex(p, hint);
    }
    noded.points = Vec::new();
    let unit_input = plan.unit_segments().to_vec();
    let merged_units = plan.merged;
    let input_of = |unit: u32| nonzero_input[unit_input[unit as usize] as usize];
    let noding = clock.lap();
    let items = points.len() + segments.len();
    let settings = Settings {
        method: options.method,
        max_steiner: options.max_steiner.unwrap_or(budget::floor(items)),
        grow_for: options.max_steiner.is_none().then_some(items),
        precision,
        control: *control,
    };
    let mut refiner = Refiner::with_plan(&mut tri, plan, settings);
    let stopped = refiner.run().err();
    let budget_exceeded = match stopped {
        Some(RefineStop::Control(stop)) => return Err(stop.into()),
        Some(RefineStop::Budget(b)) => Some(b),
        None => None,
    };
    let refine = clock.lap();
    if budget_exceeded.is_none() {
        check_embedded(&refiner, &noded.chains, &unit_input).map_err(|(segment, reason)| {
            Error::NotConforming {
                segment: nonzero_input[segment as usize] as usize,
                reason,
            }
        })?;
    }
    let check = clock.lap();
    // Back to output numbering: input rows, then noding's and refinement's vertices in the
    // order they were made (mesh ids from `n_kept` on are already in that order).
    let shift = (points.len() - n_kept) as u32;
    let external = |v: u32| {
        if (v as usize) < n_kept {
            order[v as usize]
        } else {
            v + shift
        }
    };
    let budget_exceeded = budget_exceeded.map(|mut b| {
        b.piece.segment = input_of(b.piece.segment);
        b.piece.a = external(b.piece.a);
        b.piece.b = external(b.piece.b);
        b
    });
    let refine_stats = refiner.stats.clone();
    let mut added_vertex_segment: Vec<u32> = noded
        .vertex_parents
        .iter()
        .map(|p| nonzero_input[p[0] as usize])
        .collect();
    added_vertex_segment.extend(refiner.steiner_unit.iter().map(|&u| input_of(u)));
    let embedded: Vec<([u32; 2], u32)> = refiner.embedded().collect();
    drop(refiner);
    let stats = Stats {
        duplicates_merged: n_kept.abs_diff(points.len()),
        crossings_noded: noded.crossings + noded.crossings_at_vertices,
        zero_length_dropped: segments.len() - nonzero.len(),
        duplicate_segments_dropped: noded.duplicate_segments + merged_units,
        flips: tri.inserter.flips,
        steiner_budget: refine_stats.steiner_budget,
        refine: refine_stats,
        timings: Timings {
            check_and_merge,
            noding,
            delaunay,
            refine,
            check,
            output: 0.0,
        },
    };
    // Topology is no longer needed: free it before the output copy to lower the peak.
    tri.mesh.halfedges = Vec::new();
    tri.mesh.vertex_edge = Vec::new();
    // The constraint edges (renumbered and sorted) and the triangles (renumbered) are
    // independent: for large inputs the edges are made on a second thread.
    let constraint_edges = || {
        let mut edges: Vec<([u32; 2], u32)> = Vec::with_capacity(embedded.len());
        edges.extend(embedded.iter().map(|&([a, b], u)| {
            let (a, b) = (external(a), external(b));
            ([a.min(b), a.max(b)], input_of(u))
        }));
        edges.sort_unstable();
        // An edge two units embedded (a path through a shared cluster) is listed once.
        edges.dedup_by_key(|e| e.0);
        edges
    };
    let triangles = || {
        let mut triangles = Vec::with_capacity(tri.mesh.n_triangle_slots());
        triangles.extend(
            tri.mesh
                .real_triangles()
                .map(|[a, b, c]| [external(a), external(b), external(c)].map(i64::from)),
        );
        triangles
    };
    let (edges, triangles) = if beside {
        std::thread::scope(|scope| {
            let job = scope.spawn(constraint_edges);
            let triangles = triangles();
            let edges = job
                .join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
            (edges, triangles)
        })
    } else {
        (constraint_edges(), triangles())
    };
    drop(embedded);
    tri.mesh.triangles = Vec::new();
    let mut vertices = Vec::with_capacity(points.len() + tri.mesh.coords.len() - n_kept);
    vertices.extend_from_slice(points);
    vertices.extend_from_slice(&tri.mesh.coords[n_kept..]);
    drop(tri);
    let mut out = Conformed {
        triangles,
        vertices,
        constraint_edge_segment: edges.iter().map(|&(_, s)| s).collect(),
        constraint_edges: edges.into_iter().map(|(e, _)| e).collect(),
        added_vertex_segment,
        n_input: points.len(),
        n_crossing_vertices,
        duplicate_of: dup,
        stats,
        budget_exceeded,
    };
    out.stats.timings.output = clock.lap();
    Ok(out)
}

/// The final exact check: every unit is a path of embedded edges, each an edge of the
/// mesh, from one end to the other; and every split segment's chain runs through units.
/// `Err((given segment, reason))` names the first segment that is not embedded.
///
/// Cheap beside the build (a sort of the embedded edges and a walk per unit), and the
/// last line of defence: refinement's rules are meant to embed every unit, and a piece it
/// gives up, a path it misses, or an edge a later insertion removed unnoticed would
/// otherwise leave a mesh that is not conforming without an error.
fn check_embedded(
    refiner: &Refiner,
    chains: &Chains,
    unit_input: &[u32],
) -> Result<(), (u32, String)> {
    let mesh: &Mesh = refiner.mesh();
    let units = refiner.unit_ends();
    let mut by_unit: Vec<(u32, u32, u32)> =
        refiner.embedded().map(|([a, b], u)| (u, a, b)).collect();
    by_unit.sort_unstable();
    for &(u, a, b) in &by_unit {
        if mesh.find_edge(a, b).is_none() {
            let reason = format!("its embedded edge ({a}, {b}) is not an edge of the mesh");
            return Err((unit_input[u as usize], reason));
        }
    }
    let mut rest = &by_unit[..];
    for (u, &[a, b]) in units.iter().enumerate() {
        let n = rest.iter().take_while(|e| e.0 == u as u32).count();
        let (mine, later) = rest.split_at(n);
        rest = later;
        let whole = n == 1 && (mine[0].1, mine[0].2) == (a, b);
        if !whole && !connects(mine, a, b) {
            let reason = format!(
                "its piece between vertices {a} and {b} is not a chain of edges ({n} edges embedded)"
            );
            return Err((unit_input[u], reason));
        }
    }
    for (k, &s) in chains.segments.iter().enumerate() {
        for pair in chains.chain(k).windows(2) {
            let piece = [pair[0].min(pair[1]), pair[0].max(pair[1])];
            if units.binary_search(&piece).is_err() {
                let reason = format!("its chain's piece {piece:?} is not a unit");
                return Err((s, reason));
            }
        }
    }
    Ok(())
}

/// Whether the edges `(_, x, y)` connect `a` to `b` (breadth first over adjacency lists
/// made by one sort: a unit cut into a hundred thousand pieces is checked in linear time).
fn connects(edges: &[(u32, u32, u32)], a: u32, b: u32) -> bool {
    if edges.len() <= SMALL_PATH {
        return connects_small(edges, a, b);
    }
    let mut half: Vec<(u32, u32)> = Vec::with_capacity(2 * edges.len());
    for &(_, u, w) in edges {
        half.push((u, w));
        half.push((w, u));
    }
    half.sort_unstable();
    let neighbours = |x: u32| {
        let start = half.partition_point(|&(u, _)| u < x);
        half[start..]
            .iter()
            .take_while(move |&&(u, _)| u == x)
            .map(|&(_, w)| w)
    };
    let mut reached: crate::hash::FastSet<u32> = crate::hash::FastSet::default();
    reached.insert(a);
    let mut queue = vec![a];
    while let Some(x) = queue.pop() {
        for y in neighbours(x) {
            if y == b {
                return true;
            }
            if reached.insert(y) {
                queue.push(y);
            }
        }
    }
    false
}

/// Units cut into at most this many edges (nearly all) are checked without allocating.
const SMALL_PATH: usize = 32;

/// `connects` for a few edges: grows the set reached from `a` by scans of the list.
fn connects_small(edges: &[(u32, u32, u32)], a: u32, b: u32) -> bool {
    let mut reached = [EMPTY; SMALL_PATH + 1];
    reached[0] = a;
    let mut n = 1;
    let mut used = [false; SMALL_PATH];
    let mut grew = true;
    while grew {
        grew = false;
        for (k, &(_, u, w)) in edges.iter().enumerate() {
            if used[k] {
                continue;
            }
            let (has_u, has_w) = (reached[..n].contains(&u), reached[..n].contains(&w));
            if has_u || has_w {
                let new = if has_u { w } else { u };
                if new == b {
                    return true;
                }
                used[k] = true;
                if !reached[..n].contains(&new) {
                    reached[n] = new;
                    n += 1;
                }
                grew = true;
            }
        }
    }
    false
}

/// Inputs from this size on (points plus segments) are noded on a second thread while
/// the triangulation is built; below it a thread costs more than it saves. The same inputs
/// make their output's constraint edges on a second thread while the triangles are
/// renumbered.
const BESIDE_FROM: usize = 20_000;

/// Lap timer for the stage timings.
struct Clock(std::time::Instant);

impl Clock {
    fn start() -> Self {
        Clock(std::time::Instant::now())
    }

    /// Seconds since the last lap.
    fn lap(&mut self) -> f64 {
        let now = std::time::Instant::now();
        let seconds = (now - self.0).as_secs_f64();
        self.0 = now;
        seconds
    }
}

/// Plain Delaunay triangulation (no segments).
pub fn delaunay(points: &[[f64; 2]]) -> Result<Conformed, Error> {
    conforming_delaunay(points, &[], &Options::default())
}

/// Linear interpolation of `z` (one value per point) on the Delaunay triangulation of
/// `points`, at each query; outside the hull the value at the nearest point of the hull.
///
/// The same values, bit for bit, as [`delaunay`] followed by [`interpolate`] with
/// `Outside::Nearest`, without the output arrays or the triangle grid that
/// `interpolate` builds: queries are found by walking the mesh from the previous one.
/// For a few thousand breakline vertices on a TIN of a million soundings the grid cost
/// as much as the triangulation. Queries outside the hull go to `interpolate` after all.
pub fn delaunay_values(
    points: &[[f64; 2]],
    z: &[f64],
    queries: &[[f64; 2]],
) -> Result<Vec<f64>, Error> {
    assert_eq!(z.len(), points.len(), "one z per point");
    check_input(points, &[])?;
    let PointOrder { order, .. } = dedupe_and_order(points);
    let coords: Vec<[f64; 2]> = order.iter().map(|&i| points[i as usize]).collect();
    let tri = Triangulation::in_given_order(coords, &Control::none())?;
    // Values are computed with the input numbering and the mesh's corner order, as the
    // output of `delaunay` has them, so that they match `interpolate` on it exactly.
    let corners = |t: u32| tri.mesh.corners(t).map(|v| order[v as usize]);
    let mut values = vec![f64::NAN; queries.len()];
    let mut outside = Vec::new();
    let mut hint = tri.inserter.hint;
    for (q, &p) in queries.iter().enumerate() {
        values[q] = match locate(&tri.mesh, hint, p) {
            Walked::Inside(t) => {
                hint = t;
                value_in(points, z, corners(t), At::Interior, p)
            }
            Walked::OnEdge(e) => {
                hint = e / 3;
                value_in(points, z, corners(e / 3), At::Edge((e % 3) as usize), p)
            }
            Walked::OnVertex(v) => z[order[v as usize] as usize],
            Walked::Outside(_) => {
                outside.push(q);
                continue;
            }
        };
    }
    if !outside.is_empty() {
        let triangles: Vec<[u32; 3]> = tri
            .mesh
            .real_triangles()
            .map(|c| c.map(|v| order[v as usize]))
            .collect();
        let beyond: Vec<[f64; 2]> = outside.iter().map(|&q| queries[q]).collect();
        let (found, _) = interpolate(points, &triangles, z, &beyond, InterpOutside::Nearest);
        for (&q, v) in outside.iter().zip(found) {
            values[q] = v;
        }
    }
    Ok(values)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// `connects` by a plain search over the whole list, for comparison.
    fn connects_reference(edges: &[(u32, u32, u32)], a: u32, b: u32) -> bool {
        let mut reached = vec![a];
        loop {
            let before = reached.len();
            for &(_, u, w) in edges {
                for (x, y) in [(u, w), (w, u)] {
                    if reached.contains(&x) && !reached.contains(&y) {
                        reached.push(y);
                    }
                }
            }
            if reached.contains(&b) {
                return true;
            }
            if reached.len() == before {
                return false;
            }
        }
    }

    proptest! {
        #[test]
        fn small_and_large_connects_agree_with_a_plain_search(
            edges in proptest::collection::vec((0u32..12, 0u32..12), 0..40),
            a in 0u32..12,
            b in 0u32..12,
        ) {
            prop_assume!(a != b);
            let edges: Vec<(u32, u32, u32)> = edges.into_iter().map(|(u, w)| (0, u, w)).collect();
            prop_assert_eq!(connects(&edges, a, b), connects_reference(&edges, a, b));
            if edges.len() <= SMALL_PATH {
                prop_assert_eq!(connects_small(&edges, a, b), connects_reference(&edges, a, b));
            }
        }
    }

    /// The definition: the plain triangulation, then the grid interpolation on it.
    fn reference(points: &[[f64; 2]], z: &[f64], queries: &[[f64; 2]]) -> Vec<f64> {
        let d = delaunay(points).unwrap();
        interpolate(
            &d.vertices,
            &d.triangles_u32(),
            z,
            queries,
            InterpOutside::Nearest,
        )
        .0
    }

    fn same_bits(a: &[f64], b: &[f64]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
    }

    /// Points on a jittered grid and segments between near neighbours, those along the
    /// exact rows running through grid points; with `crossing`, two more that cross, so
    /// both paths of noding are taken.
    fn crowded_case(crossing: bool) -> (Vec<[f64; 2]>, Vec<[i64; 2]>) {
        let side = 150i64;
        let mut s = 0x9e37_79b9u64;
        let mut jitter = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 40) as f64 / (1u64 << 24) as f64 * 0.3
        };
        let mut points = Vec::new();
        for i in 0..side {
            for j in 0..side {
                // Every third row is left exact, so segments along it run through points.
                let (dx, dy) = if i % 3 == 0 {
                    (0.0, 0.0)
                } else {
                    (jitter(), jitter())
                };
                points.push([j as f64 + dx, i as f64 + dy]);
            }
        }
        let id = |i: i64, j: i64| i * side + j;
        let mut segments = Vec::new();
        for k in 0..side / 3 - 1 {
            segments.push([id(3 * k, 1), id(3 * k, 5)]);
            segments.push([id(3 * k + 1, 7), id(3 * k + 2, 9)]);
        }
        if crossing {
            segments.push([id(40, 40), id(44, 44)]);
            segments.push([id(40, 44), id(44, 40)]);
        }
        (points, segments)
    }

    #[test]
    fn noding_beside_the_triangulation_gives_the_same_mesh() {
        for crossing in [false, true] {
            let (points, segments) = crowded_case(crossing);
            let options = Options::default();
            let none = Control::none();
            let alone = conform(&points, &segments, &options, &none, false).unwrap();
            let beside = conform(&points, &segments, &options, &none, true).unwrap();
            assert_eq!(alone.vertices, beside.vertices);
            assert_eq!(alone.triangles, beside.triangles);
            assert_eq!(alone.constraint_edges, beside.constraint_edges);
            assert_eq!(
                alone.constraint_edge_segment,
                beside.constraint_edge_segment
            );
            assert_eq!(alone.added_vertex_segment, beside.added_vertex_segment);
            assert_eq!(alone.stats.refine, beside.stats.refine);
            assert_eq!(alone.stats.crossings_noded, usize::from(crossing));
            assert!(
                alone.stats.refine.split_at_vertices > 0,
                "segments through points"
            );
            let report = crate::validate::validate(
                &alone.vertices,
                &alone.triangles_u32(),
                &alone.constraint_edges,
                alone.n_input,
                &segments
                    .iter()
                    .map(|s| [s[0] as u32, s[1] as u32])
                    .collect::<Vec<_>>(),
                &alone.duplicate_of,
            );
            assert!(report.is_valid(), "{report:?}");
        }
    }

    proptest! {
        #[test]
        fn walked_values_are_the_grid_interpolation(
            // Integer lattice (cocircular points, queries on vertices and edges) near UTM
            // coordinates, with duplicates.
            points in prop::collection::vec((0..12i32, 0..12i32), 3..80),
            queries in prop::collection::vec((-6..30i32, -6..30i32), 1..60),
            seed in 0..1000u32,
        ) {
            let at = |(x, y): (i32, i32), s: f64| [500_000.0 + x as f64 * s, 4_000_000.0 + y as f64 * s];
            let pts: Vec<[f64; 2]> = points.iter().map(|&p| at(p, 1.0)).collect();
            let qs: Vec<[f64; 2]> = queries.iter().map(|&q| at(q, 0.5)).collect();
            let z: Vec<f64> = (0..pts.len()).map(|i| ((i as u32 * 7919 + seed) % 101) as f64 * 0.37 - 9.0).collect();
            match delaunay(&pts) {
                Err(_) => prop_assert!(delaunay_values(&pts, &z, &qs).is_err()),
                Ok(_) => {
                    let walked = delaunay_values(&pts, &z, &qs).unwrap();
                    prop_assert!(same_bits(&walked, &reference(&pts, &z, &qs)));
                }
            }
        }
    }

    #[test]
    fn random_points_and_queries_inside_and_out() {
        let mut state = 12345u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let pts: Vec<[f64; 2]> = (0..2000)
            .map(|_| [360_000.0 + next() * 500.0, 4_240_000.0 + next() * 500.0])
            .collect();
        let z: Vec<f64> = (0..pts.len()).map(|_| -30.0 * next()).collect();
        let qs: Vec<[f64; 2]> = (0..500)
            .map(|_| [359_900.0 + next() * 700.0, 4_239_900.0 + next() * 700.0])
            .collect();
        let walked = delaunay_values(&pts, &z, &qs).unwrap();
        assert!(walked.iter().all(|v| v.is_finite()));
        assert!(same_bits(&walked, &reference(&pts, &z, &qs)));
    }
}
