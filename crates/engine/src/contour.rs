//! Contour lines and depth areas (the bands between levels), computed exactly on the
//! triangles of a TIN with one value per vertex.
//!
//! Terminology
//! -----------
//! - *value* `f(v)`: the per-vertex scalar. In this project it is **depth, positive down**
//!   (the Python layer passes `-z`), so "deeper" means "greater value"; any scalar works.
//! - *levels* `c_0 < c_1 < … < c_{L-1}`: finite, strictly increasing.
//! - *band* `k` in `0..=L`: band 0 is `f < c_0`, band `k` is `c_{k-1} <= f < c_k`,
//!   band `L` is `f >= c_{L-1}`. A vertex's band is the number of levels `<= f(v)`.
//! - *side* `3 t + k`: the directed side of triangle `t` from corner `k` to corner `k + 1`;
//!   triangles are counter-clockwise, so the triangle lies on the left of each of its sides.
//! - *edge*: an undirected mesh edge, shared by one side (domain boundary) or two.
//! - *node*: a point where band boundaries meet: the crossing of an edge by a level, or
//!   a TIN vertex where the domain boundary passes.
//!
//! The tie rule (simulation of simplicity)
//! ---------------------------------------
//! A vertex whose value equals a level counts as **deeper** than that level, as if its value
//! were raised by an infinitesimal (a sounding of exactly 10 m lies in the 10–20 m band).
//! So no vertex is ever *on* a level: an edge is crossed by level `c` exactly when its two
//! ends lie on different sides, each triangle is cut by a level in at most one segment
//! joining two different sides, and the segments of one level form a 1-manifold: a crossed
//! interior edge is shared by exactly two segments, a crossed boundary edge ends a
//! polyline. Lines therefore never branch, and the lines of different levels cross every
//! edge at different points, in level order along it, so they never cross or touch.
//! Without the rule a vertex exactly at a level (common: soundings rounded to decimetres,
//! coastline vertices at 0) would need a case analysis per triangle, and that analysis
//! must agree between the triangles around the vertex, which is where contourers break.
//!
//! Geometrically the crossing is placed on the vertex itself (the infinitesimal rounds to
//! zero), so a line may pass through a vertex exactly at its level. Where such vertices are
//! surrounded by shallower ones the perturbed deep region is an infinitesimal sliver around
//! a point, an edge or a chain of edges, and its lines collapse onto them. Three clean-ups,
//! all decided combinatorially or by exact equality of points, never by a tolerance:
//! 1. Lines and rings bounding a band *component* (connected set of band pieces) of zero
//!    area are dropped (`Banding::is_null_piece`).
//! 2. A *wall* — a segment along an edge whose two ends are exactly at the level with
//!    shallower water on both sides (or on its only side, on the domain boundary) — is not
//!    a contour: the sea bed only touches the level there. Lines are cut at walls and the
//!    pieces joined again at the wall's vertices (`join_fragments`); for the bands the two
//!    sides of a wall cancel, so the shallower band is one region across it.
//! 3. Repeated points and back-and-forth spikes are removed from lines; band rings are
//!    traced through such vertices with the sharpest left turn and split where they still
//!    touch themselves, so each ring is simple.
//!
//! What remains is the real geometry of the level set: at a saddle exactly at a level the
//! level set is an X, and two lines of that level touch at the vertex (as band polygons
//! touch there); a terrace edge exactly at the level (deeper water across it) is a contour
//! along a TIN edge. Lines of *different* levels never meet.
//!
//! Crossing points are computed from the edge's lower-numbered end (and equal to a vertex
//! when that vertex is at the level), so both triangles of an edge get bit-identical points.
//!
//! Orientation: contour lines run with the deeper side (greater value) on their **right**,
//! so a closed line around a hole is clockwise and one around a shoal counter-clockwise.
//! Band rings have their band on the left: exterior rings counter-clockwise, holes clockwise.

use crate::hash::{fast_map_with_capacity, FastMap};
use crate::predicates::orient2d;
use std::fmt;

const EMPTY: u32 = u32::MAX;

/// What is wrong with the input of [`contour_lines`] or [`depth_areas`].
#[derive(Debug, Clone, PartialEq)]
pub enum ContourError {
    /// `values` must hold one value per vertex.
    ValuesLength {
        values: usize,
        vertices: usize,
    },
    NonFiniteCoordinate {
        index: usize,
    },
    NonFiniteValue {
        index: usize,
    },
    /// `levels[index]` is not finite or not greater than the level before it.
    Levels {
        index: usize,
    },
    VertexOutOfRange {
        triangle: usize,
        vertex: u32,
    },
    /// Clockwise or zero-area triangle.
    NotCounterClockwise {
        triangle: usize,
    },
    /// An edge of more than two triangles, or of two with the same direction.
    NonManifoldEdge {
        a: u32,
        b: u32,
    },
    /// More triangles (or edges times levels) than the flat indices can number.
    TooLarge,
}

impl fmt::Display for ContourError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ContourError::ValuesLength { values, vertices } => {
                write!(f, "{values} values for {vertices} vertices")
            }
            ContourError::NonFiniteCoordinate { index } => {
                write!(f, "vertices[{index}] is not finite")
            }
            ContourError::NonFiniteValue { index } => write!(f, "values[{index}] is not finite"),
            ContourError::Levels { index } => write!(
                f,
                "levels[{index}] is not finite or not greater than the level before it"
            ),
            ContourError::VertexOutOfRange { triangle, vertex } => {
                write!(f, "triangles[{triangle}] refers to vertex {vertex}, out of range")
            }
            ContourError::NotCounterClockwise { triangle } => {
                write!(f, "triangles[{triangle}] is not counter-clockwise")
            }
            ContourError::NonManifoldEdge { a, b } => write!(
                f,
                "edge ({a}, {b}) belongs to more than two triangles or to two with the same direction"
            ),
            ContourError::TooLarge => write!(f, "too many triangles or levels"),
        }
    }
}

impl std::error::Error for ContourError {}

/// Contour polylines of all levels, flat: part `p` is `xy[part_offsets[p]..part_offsets[p + 1]]`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Contours {
    pub xy: Vec<[f64; 2]>,
    pub part_offsets: Vec<usize>,
    /// Index into `levels` of each part.
    pub part_level: Vec<u32>,
    /// Closed parts repeat their first point at the end; open parts start and end on the
    /// domain boundary.
    pub part_closed: Vec<bool>,
    /// Parts dropped because they bound a zero-area deep region or collapsed to a point.
    pub degenerate_dropped: usize,
}

/// Band polygons, flat: polygon `q` has rings `polygon_offsets[q]..polygon_offsets[q + 1]`,
/// its exterior first; ring `r` is `xy[ring_offsets[r]..ring_offsets[r + 1]]`, closed.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DepthAreas {
    pub xy: Vec<[f64; 2]>,
    pub ring_offsets: Vec<usize>,
    pub polygon_offsets: Vec<usize>,
    /// Band (0..=L) of each polygon.
    pub polygon_band: Vec<u32>,
    /// Plan area of each band (L + 1 values), from the rings.
    pub band_area: Vec<f64>,
    /// Traced rings dropped for enclosing zero area (the stretches of zero-area band
    /// components are left out before tracing and not counted).
    pub degenerate_dropped: usize,
    /// Rings that did not close, and holes that no exterior of their component contains.
    /// Zero on every survey-like input tested; seen only on needles a few ulps wide (points
    /// 1e-45 apart), where rounded crossing points misplace a ring. Counted so callers can
    /// refuse the result rather than the code hiding a gap.
    pub anomalies: usize,
}

fn check_input(
    vertices: &[[f64; 2]],
    triangles: &[[u32; 3]],
    values: &[f64],
    levels: &[f64],
) -> Result<(), ContourError> {
    if values.len() != vertices.len() {
        return Err(ContourError::ValuesLength {
            values: values.len(),
            vertices: vertices.len(),
        });
    }
    if let Some(index) = vertices
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(ContourError::NonFiniteCoordinate { index });
    }
    if let Some(index) = values.iter().position(|v| !v.is_finite()) {
        return Err(ContourError::NonFiniteValue { index });
    }
    if let Some(index) =
        (0..levels.len()).find(|&i| !levels[i].is_finite() || (i > 0 && levels[i] <= levels[i - 1]))
    {
        return Err(ContourError::Levels { index });
    }
    if 3 * triangles.len() as u64 >= u64::from(EMPTY) {
        return Err(ContourError::TooLarge);
    }
    for (t, tri) in triangles.iter().enumerate() {
        if let Some(&vertex) = tri.iter().find(|&&v| v as usize >= vertices.len()) {
            return Err(ContourError::VertexOutOfRange {
                triangle: t,
                vertex,
            });
        }
        let [a, b, c] = tri.map(|v| vertices[v as usize]);
        if orient2d(a, b, c) <= 0.0 {
            return Err(ContourError::NotCounterClockwise { triangle: t });
        }
    }
    Ok(())
}

// ------------------------------------------------------------------------------ topology

/// Edges of the triangles and the sides on them (see the module terminology).
struct Topology {
    /// Edge of each side: `side_edge[t][k]` for side `3 t + k`.
    side_edge: Vec<[u32; 3]>,
    /// The side or two sides on each edge; the second is `EMPTY` on the domain boundary.
    edge_sides: Vec<[u32; 2]>,
    /// The ends of each edge, lower vertex id first.
    edge_ends: Vec<[u32; 2]>,
}

#[inline]
fn next_side(side: u32) -> u32 {
    if side % 3 == 2 {
        side - 2
    } else {
        side + 1
    }
}

impl Topology {
    fn new(triangles: &[[u32; 3]]) -> Result<Self, ContourError> {
        let start = |side: u32| triangles[side as usize / 3][side as usize % 3];
        let mut keyed: Vec<(u64, u32)> = Vec::with_capacity(3 * triangles.len());
        for (t, tri) in triangles.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                let key = (u64::from(a.min(b)) << 32) | u64::from(a.max(b));
                keyed.push((key, (3 * t + k) as u32));
            }
        }
        keyed.sort_unstable();
        let mut topo = Topology {
            side_edge: vec![[EMPTY; 3]; triangles.len()],
            edge_sides: Vec::with_capacity(keyed.len() / 2 + 1),
            edge_ends: Vec::with_capacity(keyed.len() / 2 + 1),
        };
        let mut i = 0;
        while i < keyed.len() {
            let key = keyed[i].0;
            let j = i + keyed[i..].iter().take_while(|e| e.0 == key).count();
            let ends = [(key >> 32) as u32, key as u32];
            let pair_ok = j - i == 2 && start(keyed[i].1) != start(keyed[i + 1].1);
            if j - i > 2 || (j - i == 2 && !pair_ok) {
                return Err(ContourError::NonManifoldEdge {
                    a: ends[0],
                    b: ends[1],
                });
            }
            let e = topo.edge_ends.len() as u32;
            topo.edge_ends.push(ends);
            topo.edge_sides
                .push([keyed[i].1, if j - i == 2 { keyed[i + 1].1 } else { EMPTY }]);
            for &(_, side) in &keyed[i..j] {
                topo.side_edge[side as usize / 3][side as usize % 3] = e;
            }
            i = j;
        }
        Ok(topo)
    }

    #[inline]
    fn edge_of(&self, side: u32) -> u32 {
        self.side_edge[side as usize / 3][side as usize % 3]
    }

    #[inline]
    fn is_boundary(&self, edge: u32) -> bool {
        self.edge_sides[edge as usize][1] == EMPTY
    }

    /// The side across the edge of `side`, or `EMPTY` on the domain boundary.
    #[inline]
    fn twin(&self, side: u32) -> u32 {
        let [s0, s1] = self.edge_sides[self.edge_of(side) as usize];
        if s0 == side {
            s1
        } else {
            s0
        }
    }

    /// The boundary side that follows boundary side `side` (a → b) around the domain:
    /// the first boundary side leaving b found by turning through the triangles around b
    /// on the domain's side. At a pinch vertex (two boundary loops through b) this picks
    /// the one of the same wedge, which a lookup by vertex could not.
    fn next_boundary(&self, side: u32) -> u32 {
        let mut cur = next_side(side);
        for _ in 0..self.side_edge.len() * 3 {
            let across = self.twin(cur);
            if across == EMPTY {
                return cur;
            }
            cur = next_side(across);
        }
        unreachable!("the fan around a boundary vertex ends on the boundary")
    }
}

// ------------------------------------------------------------------------------- banding

/// A contour segment of one level inside triangle `tri`: from the crossing on edge `entry`
/// to the crossing on edge `exit`, deeper side on the right.
#[derive(Debug, Clone, Copy)]
struct Segment {
    tri: u32,
    entry: u32,
    exit: u32,
}

/// Union–find whose roots are the lowest member, so labels do not depend on union order.
struct Components {
    parent: Vec<u32>,
}

impl Components {
    fn find(&mut self, mut x: u32) -> u32 {
        while self.parent[x as usize] != x {
            let up = self.parent[self.parent[x as usize] as usize];
            self.parent[x as usize] = up;
            x = up;
        }
        x
    }

    fn union(&mut self, a: u32, b: u32) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            let (lo, hi) = (ra.min(rb), ra.max(rb));
            self.parent[hi as usize] = lo;
        }
    }
}

/// Everything both products share: vertex bands, the segments of every level, and the
/// band *pieces* (the part of band `k` in triangle `t`, one per band the triangle spans)
/// grouped into connected components, each known to have area or not.
struct Banding<'a> {
    vertices: &'a [[f64; 2]],
    triangles: &'a [[u32; 3]],
    values: &'a [f64],
    levels: &'a [f64],
    topo: Topology,
    band: Vec<u32>,
    segments: Vec<Vec<Segment>>,
    /// Piece `(t, k)` is `piece_start[t] + k - lowest band of t`.
    piece_start: Vec<u32>,
    components: Components,
    /// Per component root: whether any of its pieces has area.
    has_area: Vec<bool>,
}

impl<'a> Banding<'a> {
    fn new(
        vertices: &'a [[f64; 2]],
        triangles: &'a [[u32; 3]],
        values: &'a [f64],
        levels: &'a [f64],
    ) -> Result<Self, ContourError> {
        check_input(vertices, triangles, values, levels)?;
        let topo = Topology::new(triangles)?;
        if (topo.edge_ends.len() as u64 + 1)
            .checked_mul(levels.len() as u64 + 1)
            .is_none_or(|n| n > u64::MAX / 4)
        {
            return Err(ContourError::TooLarge);
        }
        let band = values
            .iter()
            .map(|&v| levels.partition_point(|&c| c <= v) as u32)
            .collect();
        let mut banding = Banding {
            vertices,
            triangles,
            values,
            levels,
            topo,
            band,
            segments: vec![Vec::new(); levels.len()],
            piece_start: Vec::with_capacity(triangles.len() + 1),
            components: Components { parent: Vec::new() },
            has_area: Vec::new(),
        };
        banding.cut_triangles();
        banding.join_pieces()?;
        Ok(banding)
    }

    #[inline]
    fn band_range(&self, t: usize) -> (u32, u32) {
        let b = self.triangles[t].map(|v| self.band[v as usize]);
        (b[0].min(b[1]).min(b[2]), b[0].max(b[1]).max(b[2]))
    }

    #[inline]
    fn piece(&self, t: u32, k: u32) -> u32 {
        self.piece_start[t as usize] + k - self.band_range(t as usize).0
    }

    /// The segments of every level, in triangle order. For level `j` a corner is deep when
    /// its band is above `j`; going round the triangle counter-clockwise, the segment
    /// enters on the side that goes from shallow to deep and leaves on the side that goes
    /// from deep to shallow, which puts the deep corners on its right.
    fn cut_triangles(&mut self) {
        for (t, tri) in self.triangles.iter().enumerate() {
            let (lo, hi) = self.band_range(t);
            let bands = tri.map(|v| self.band[v as usize]);
            for j in lo..hi {
                let deep = bands.map(|b| b > j);
                let side_from = |up: bool| {
                    (0..3)
                        .find(|&k| deep[k] != up && deep[(k + 1) % 3] == up)
                        .expect("a cut triangle has a crossing side each way")
                };
                let edge = |k: usize| self.topo.side_edge[t][k];
                self.segments[j as usize].push(Segment {
                    tri: t as u32,
                    entry: edge(side_from(true)),
                    exit: edge(side_from(false)),
                });
            }
        }
    }

    /// Band pieces across an interior edge are one region where the band has a stretch of
    /// the edge, i.e. for every band between those of the edge's ends.
    fn join_pieces(&mut self) -> Result<(), ContourError> {
        let mut next = 0u64;
        for t in 0..self.triangles.len() {
            let (lo, hi) = self.band_range(t);
            self.piece_start
                .push(u32::try_from(next).map_err(|_| ContourError::TooLarge)?);
            next += u64::from(hi - lo + 1);
        }
        let n = u32::try_from(next).map_err(|_| ContourError::TooLarge)?;
        if n == EMPTY {
            return Err(ContourError::TooLarge);
        }
        self.piece_start.push(n);
        self.components.parent = (0..n).collect();
        for e in 0..self.topo.edge_ends.len() {
            let [s0, s1] = self.topo.edge_sides[e];
            if s1 == EMPTY {
                continue;
            }
            let [a, b] = self.topo.edge_ends[e].map(|v| self.band[v as usize]);
            for k in a.min(b)..=a.max(b) {
                let (p, q) = (self.piece(s0 / 3, k), self.piece(s1 / 3, k));
                self.components.union(p, q);
            }
        }
        self.join_across_walls();
        self.has_area = vec![false; n as usize];
        for t in 0..self.triangles.len() {
            let (lo, hi) = self.band_range(t);
            for k in lo..=hi {
                if !self.is_null_piece(t, k) {
                    let root = self.components.find(self.piece(t as u32, k));
                    self.has_area[root as usize] = true;
                }
            }
        }
        Ok(())
    }

    /// A wall (see `is_wall`) is no boundary in the limit: the shallower band's pieces on
    /// its two sides are one region.
    fn join_across_walls(&mut self) {
        for j in 0..self.levels.len() {
            for s in 0..self.segments[j].len() {
                let seg = self.segments[j][s];
                let Some(across) = self.wall_across(&seg, j) else {
                    continue;
                };
                if across != EMPTY {
                    let (p, q) = (
                        self.piece(seg.tri, j as u32),
                        self.piece(across / 3, j as u32),
                    );
                    self.components.union(p, q);
                }
            }
        }
    }

    /// Whether piece `(t, k)` has zero area. Only the deepest band of a triangle can: when
    /// the triangle's deepest value equals the level `c_{k-1}` the band starts at, band `k`
    /// holds just that vertex or edge (by the tie rule). A triangle flat at the level is
    /// wholly band `k` and has area.
    fn is_null_piece(&self, t: usize, k: u32) -> bool {
        let (lo, hi) = self.band_range(t);
        if k != hi || lo == hi {
            return false;
        }
        let deepest = self.triangles[t]
            .iter()
            .map(|&v| self.values[v as usize])
            .fold(f64::NEG_INFINITY, f64::max);
        deepest == self.levels[k as usize - 1]
    }

    fn component_has_area(&mut self, t: u32, k: u32) -> bool {
        let root = self.components.find(self.piece(t, k));
        self.has_area[root as usize]
    }

    /// Where level `j` crosses `edge`, from the lower-numbered end so both triangles of the
    /// edge get the same bits; exactly a vertex when that vertex is at the level.
    fn crossing(&self, edge: u32, j: usize) -> [f64; 2] {
        let [u, w] = self.topo.edge_ends[edge as usize];
        let (pu, pw) = (self.vertices[u as usize], self.vertices[w as usize]);
        let (fu, fw, c) = (
            self.values[u as usize],
            self.values[w as usize],
            self.levels[j],
        );
        if fu == c {
            return pu;
        }
        if fw == c {
            return pw;
        }
        debug_assert!((fu < c) != (fw < c), "level {j} does not cross edge {edge}");
        let t = (c - fu) / (fw - fu);
        let lerp = |a: f64, b: f64| (a + t * (b - a)).clamp(a.min(b), a.max(b));
        [lerp(pu[0], pw[0]), lerp(pu[1], pw[1])]
    }
}

// ------------------------------------------------------------------------- point cleanup

/// Drops repeated points and back-and-forth spikes (`A B A` → `A`) from an open polyline.
fn clean_open(points: impl IntoIterator<Item = [f64; 2]>) -> Vec<[f64; 2]> {
    let mut out: Vec<[f64; 2]> = Vec::new();
    for p in points {
        if out.last() == Some(&p) {
            continue;
        }
        if out.len() >= 2 && out[out.len() - 2] == p {
            out.pop();
            continue;
        }
        out.push(p);
    }
    out
}

/// [`clean_open`] for a cyclic sequence (first point not repeated), across the wrap too.
fn clean_closed(points: impl IntoIterator<Item = [f64; 2]>) -> Vec<[f64; 2]> {
    let mut ring = clean_open(points);
    loop {
        let n = ring.len();
        if n >= 2 && ring[0] == ring[n - 1] {
            ring.pop();
        } else if n >= 3 && ring[1] == ring[n - 1] {
            // … B, A, B … across the wrap: A is a spike.
            ring.pop();
            ring.remove(0);
        } else if n >= 3 && ring[n - 2] == ring[0] {
            ring.truncate(n - 2);
        } else {
            return ring;
        }
    }
}

/// Twice the signed area of a ring (first point not repeated), in a frame at its first
/// point so UTM coordinates keep their precision.
fn ring_area2(ring: &[[f64; 2]]) -> f64 {
    let o = ring[0];
    let mut sum = 0.0;
    for w in ring.windows(2) {
        let (a, b) = (
            [w[0][0] - o[0], w[0][1] - o[1]],
            [w[1][0] - o[0], w[1][1] - o[1]],
        );
        sum += a[0] * b[1] - a[1] * b[0];
    }
    sum
}

// ------------------------------------------------------------------------------ contours

/// Contour lines of `values` at `levels` on the counter-clockwise `triangles`.
///
/// Parts come level by level; within a level the open ones first, in the order of the
/// triangle holding their first segment, then the closed ones, each starting at its
/// lowest-numbered triangle. Deeper side (greater value) on the right. See the module
/// notes for the tie rule and what is dropped.
pub fn contour_lines(
    vertices: &[[f64; 2]],
    triangles: &[[u32; 3]],
    values: &[f64],
    levels: &[f64],
) -> Result<Contours, ContourError> {
    let mut banding = Banding::new(vertices, triangles, values, levels)?;
    let mut out = Contours {
        part_offsets: vec![0],
        ..Contours::default()
    };
    let mut by_entry = vec![EMPTY; banding.topo.edge_ends.len()];
    for j in 0..levels.len() {
        let segments = std::mem::take(&mut banding.segments[j]);
        let mut lines = Vec::new();
        let mut fragments = Vec::new();
        for chain in trace_level(&segments, &banding.topo, &mut by_entry) {
            let first = segments[chain.members[0] as usize];
            if !banding.component_has_area(first.tri, j as u32 + 1) {
                out.degenerate_dropped += 1;
                continue;
            }
            banding.split_at_walls(&segments, &chain, j, &mut lines, &mut fragments);
        }
        lines.extend(join_fragments(fragments));
        for (points, closed) in lines {
            out.push_part(points, closed, j);
        }
        banding.segments[j] = segments;
    }
    Ok(out)
}

impl Contours {
    /// Cleans and appends one line of level `j`, or counts it as degenerate.
    fn push_part(&mut self, points: Vec<[f64; 2]>, closed: bool, j: usize) {
        let mut points = if closed {
            clean_closed(points)
        } else {
            clean_open(points)
        };
        if points.len() < if closed { 3 } else { 2 } {
            self.degenerate_dropped += 1;
            return;
        }
        if closed {
            points.push(points[0]);
        }
        self.xy.extend_from_slice(&points);
        self.part_offsets.push(self.xy.len());
        self.part_level.push(j as u32);
        self.part_closed.push(closed);
    }
}

/// A piece of a chain between walls (see `Banding::is_wall`): its points, and whether each
/// end was cut at a wall (and so must be joined again to another fragment there).
struct Fragment {
    points: Vec<[f64; 2]>,
    cut_start: bool,
    cut_end: bool,
}

impl Banding<'_> {
    /// Whether segment `s` of level `j` runs along an edge of its triangle whose two ends
    /// are exactly at the level while the triangle across it (if any) is shallower too: the
    /// two sides of a zero-width deep sliver (or one side, on the domain boundary). Such a
    /// segment is not a contour: the sea bed only touches the level there. A segment along
    /// an edge with deeper water across it is a real contour (a terrace at the level).
    fn is_wall(&self, s: &Segment, j: usize) -> bool {
        self.wall_across(s, j).is_some()
    }

    /// For a wall, the side across it (`EMPTY` on the domain boundary); `None` otherwise.
    fn wall_across(&self, s: &Segment, j: usize) -> Option<u32> {
        let tri = self.triangles[s.tri as usize];
        let level = self.levels[j];
        let deep = tri.map(|v| self.band[v as usize] > j as u32);
        let k = (0..3).find(|&k| deep[k] && deep[(k + 1) % 3] && !deep[(k + 2) % 3])?;
        if self.values[tri[k] as usize] != level || self.values[tri[(k + 1) % 3] as usize] != level
        {
            return None;
        }
        let across = self.topo.twin(3 * s.tri + k as u32);
        if across == EMPTY {
            return Some(EMPTY);
        }
        let far = self.triangles[across as usize / 3][(across as usize % 3 + 2) % 3];
        (self.band[far as usize] <= j as u32).then_some(across)
    }

    /// A chain as one line, or as fragments between its walls.
    fn split_at_walls(
        &self,
        segments: &[Segment],
        chain: &Chain,
        j: usize,
        lines: &mut Vec<(Vec<[f64; 2]>, bool)>,
        fragments: &mut Vec<Fragment>,
    ) {
        let members = &chain.members;
        let wall: Vec<bool> = members
            .iter()
            .map(|&m| self.is_wall(&segments[m as usize], j))
            .collect();
        let point = |m: u32, exit: bool| {
            let s = segments[m as usize];
            self.crossing(if exit { s.exit } else { s.entry }, j)
        };
        let Some(first_wall) = wall.iter().position(|&w| w) else {
            let mut points: Vec<[f64; 2]> = std::iter::once(point(members[0], false))
                .chain(members.iter().map(|&m| point(m, true)))
                .collect();
            if chain.closed {
                points.pop();
            }
            lines.push((points, chain.closed));
            return;
        };
        // A loop is walked from just after a wall, so no fragment wraps round.
        let n = members.len();
        let offset = if chain.closed { first_wall + 1 } else { 0 };
        let mut current: Option<Fragment> = None;
        let mut after_wall = chain.closed;
        for i in (0..n).map(|i| (i + offset) % n) {
            if wall[i] {
                if let Some(mut f) = current.take() {
                    f.cut_end = true;
                    fragments.push(f);
                }
                after_wall = true;
                continue;
            }
            let f = current.get_or_insert_with(|| Fragment {
                points: vec![point(members[i], false)],
                cut_start: after_wall,
                cut_end: false,
            });
            f.points.push(point(members[i], true));
            after_wall = false;
        }
        fragments.extend(current);
    }
}

/// Joins fragments end to start where they were cut at the same point (a vertex at the
/// level), first come first served in fragment order. Each removed wall pair leaves one cut
/// end and one cut start at each of its two vertices, so cuts pair up except on the domain
/// boundary, where the line then ends.
fn join_fragments(fragments: Vec<Fragment>) -> Vec<(Vec<[f64; 2]>, bool)> {
    use std::collections::VecDeque;
    let key = |p: [f64; 2]| (p[0].to_bits(), p[1].to_bits());
    let mut starts: FastMap<(u64, u64), VecDeque<usize>> = FastMap::default();
    for (i, f) in fragments.iter().enumerate() {
        if f.cut_start {
            starts.entry(key(f.points[0])).or_default().push_back(i);
        }
    }
    let mut next = vec![usize::MAX; fragments.len()];
    let mut has_before = vec![false; fragments.len()];
    for (i, f) in fragments.iter().enumerate() {
        if f.cut_end {
            let end = key(*f.points.last().expect("fragments have points"));
            if let Some(n) = starts.get_mut(&end).and_then(VecDeque::pop_front) {
                next[i] = n;
                has_before[n] = true;
            }
        }
    }
    let mut used = vec![false; fragments.len()];
    let mut lines = Vec::new();
    let heads = (0..fragments.len())
        .filter(|&i| !has_before[i])
        .map(|i| (i, false));
    let rest = (0..fragments.len()).map(|i| (i, true));
    for (head, closed) in heads.chain(rest).collect::<Vec<_>>() {
        if used[head] {
            continue;
        }
        let mut points: Vec<[f64; 2]> = Vec::new();
        let mut cur = head;
        while cur != usize::MAX && !used[cur] {
            used[cur] = true;
            let skip = usize::from(!points.is_empty());
            points.extend_from_slice(&fragments[cur].points[skip..]);
            cur = next[cur];
        }
        if closed {
            points.pop(); // the loop's first point again
        }
        lines.push((points, closed));
    }
    lines
}

struct Chain {
    members: Vec<u32>,
    closed: bool,
}

/// Joins one level's segments into chains: each segment continues with the one entering
/// through the edge it leaves by. Open chains start on a boundary edge; the rest are loops.
/// `by_entry` is all `EMPTY` on entry and on return (reused across levels).
fn trace_level(segments: &[Segment], topo: &Topology, by_entry: &mut [u32]) -> Vec<Chain> {
    for (i, s) in segments.iter().enumerate() {
        debug_assert_eq!(
            by_entry[s.entry as usize], EMPTY,
            "two segments enter one edge"
        );
        by_entry[s.entry as usize] = i as u32;
    }
    let mut used = vec![false; segments.len()];
    let mut chains = Vec::new();
    let starts = (0..segments.len()).filter(|&i| topo.is_boundary(segments[i].entry));
    let loops = 0..segments.len();
    for (i, closed) in starts.map(|i| (i, false)).chain(loops.map(|i| (i, true))) {
        if used[i] {
            continue;
        }
        let mut members = Vec::new();
        let mut cur = i as u32;
        loop {
            used[cur as usize] = true;
            members.push(cur);
            let next = by_entry[segments[cur as usize].exit as usize];
            if next == EMPTY || next == i as u32 {
                debug_assert_eq!(next == EMPTY, !closed);
                break;
            }
            cur = next;
        }
        chains.push(Chain { members, closed });
    }
    for s in segments {
        by_entry[s.entry as usize] = EMPTY;
    }
    chains
}

// ---------------------------------------------------------------------------- depth areas

/// A directed stretch of a band's boundary, band on its left: half a contour segment, or a
/// stretch of a domain boundary side between nodes.
#[derive(Debug, Clone, Copy)]
struct Piece {
    band: u32,
    tri: u32,
    from: u64,
    to: u64,
}

/// Node numbering: crossing of edge `e` by level `j` is `e * L + j`; the TIN vertex where
/// boundary side `s` starts is `E * L + s` (per side, not per vertex: see `next_boundary`).
struct Nodes {
    n_levels: u64,
    corner_base: u64,
}

impl Nodes {
    fn crossing(&self, edge: u32, j: u32) -> u64 {
        u64::from(edge) * self.n_levels + u64::from(j)
    }

    fn corner(&self, side: u32) -> u64 {
        self.corner_base + u64::from(side)
    }
}

impl Banding<'_> {
    fn node_xy(&self, nodes: &Nodes, node: u64) -> [f64; 2] {
        if node >= nodes.corner_base {
            let side = (node - nodes.corner_base) as usize;
            self.vertices[self.triangles[side / 3][side % 3] as usize]
        } else {
            let edge = (node / nodes.n_levels) as u32;
            self.crossing(edge, (node % nodes.n_levels) as usize)
        }
    }

    /// Every band's boundary as pieces: both halves of each contour segment (the shallower
    /// band keeps the segment's direction, the deeper one reverses it), then the domain
    /// boundary sides cut at the levels they cross.
    fn boundary_pieces(&self, nodes: &Nodes) -> Vec<Piece> {
        let mut pieces = Vec::new();
        for (j, segments) in self.segments.iter().enumerate() {
            let j = j as u32;
            for s in segments {
                let (a, b) = (nodes.crossing(s.entry, j), nodes.crossing(s.exit, j));
                pieces.push(Piece {
                    band: j,
                    tri: s.tri,
                    from: a,
                    to: b,
                });
                pieces.push(Piece {
                    band: j + 1,
                    tri: s.tri,
                    from: b,
                    to: a,
                });
            }
        }
        for (e, &[side, other]) in self.topo.edge_sides.iter().enumerate() {
            if other == EMPTY {
                self.cut_boundary_side(nodes, e as u32, side, &mut pieces);
            }
        }
        pieces
    }

    /// Boundary side `a → b` walked from a: the band changes at each level it crosses.
    fn cut_boundary_side(&self, nodes: &Nodes, edge: u32, side: u32, pieces: &mut Vec<Piece>) {
        let tri = side / 3;
        let corners = self.triangles[tri as usize];
        let k = side as usize % 3;
        let (ba, bb) = (
            self.band[corners[k] as usize],
            self.band[corners[(k + 1) % 3] as usize],
        );
        let mut from = nodes.corner(side);
        let mut band = ba;
        while band != bb {
            // Going deeper the next node is level `band`, going shallower level `band - 1`.
            let (level, next_band) = if bb > band {
                (band, band + 1)
            } else {
                (band - 1, band - 1)
            };
            let to = nodes.crossing(edge, level);
            pieces.push(Piece {
                band,
                tri,
                from,
                to,
            });
            from = to;
            band = next_band;
        }
        let to = nodes.corner(self.topo.next_boundary(side));
        pieces.push(Piece {
            band,
            tri,
            from,
            to,
        });
    }
}

/// A directed boundary stretch of one band with its two end positions, band on its left;
/// `tri` is the triangle whose band piece it bounds.
#[derive(Debug, Clone, Copy)]
struct Stretch {
    band: u32,
    tri: u32,
    from: [f64; 2],
    to: [f64; 2],
}

/// Position as a map key; `+ 0.0` makes -0.0 and 0.0 one key.
#[inline]
fn key(p: [f64; 2]) -> (u64, u64) {
    ((p[0] + 0.0).to_bits(), (p[1] + 0.0).to_bits())
}

struct Ring {
    root: u32,
    band: u32,
    points: Vec<[f64; 2]>,
    area2: f64,
}

/// The bands between consecutive `levels` as polygons (see [`DepthAreas`]).
///
/// Steps:
/// 1. Every band's boundary as pieces between nodes: both halves of each contour segment
///    and the domain boundary sides cut at the levels (`boundary_pieces`). Pieces of
///    zero-area band components are dropped (see the module notes).
/// 2. The pieces as stretches between positions; zero-length ones (at a vertex exactly at
///    a level) dropped, and pairs of opposite stretches of one band cancelled: they are the
///    two sides of a wall, a zero-width slit, or the back and forth of a spike, and keeping
///    them would make rings run along themselves (invalid polygons).
/// 3. Rings traced by position (`trace_loops`): where several stretches of a band leave
///    one point (a vertex at a level, a pinch of the domain) the sharpest left turn is
///    taken, which keeps touching regions apart; a ring that still visits a point twice
///    is split there into simple rings (`split_loop`).
/// 4. Rings grouped by band component: counter-clockwise ones are exteriors, clockwise
///    ones holes, each hole given to the exterior of its component that contains it.
///
/// Polygons come by band, then by component (lowest band piece, i.e. triangle order).
pub fn depth_areas(
    vertices: &[[f64; 2]],
    triangles: &[[u32; 3]],
    values: &[f64],
    levels: &[f64],
) -> Result<DepthAreas, ContourError> {
    let mut banding = Banding::new(vertices, triangles, values, levels)?;
    let n_levels = (levels.len() as u64).max(1);
    let nodes = Nodes {
        n_levels,
        corner_base: banding.topo.edge_ends.len() as u64 * n_levels,
    };
    let mut out = DepthAreas {
        ring_offsets: vec![0],
        polygon_offsets: vec![0],
        band_area: vec![0.0; levels.len() + 1],
        ..DepthAreas::default()
    };
    let mut stretches = Vec::new();
    for piece in banding.boundary_pieces(&nodes) {
        if !banding.component_has_area(piece.tri, piece.band) {
            continue;
        }
        let (from, to) = (
            banding.node_xy(&nodes, piece.from),
            banding.node_xy(&nodes, piece.to),
        );
        if key(from) != key(to) {
            stretches.push(Stretch {
                band: piece.band,
                tri: piece.tri,
                from,
                to,
            });
        }
    }
    let stretches = cancel_opposites(stretches);
    let mut rings = Vec::new();
    for (band, members) in trace_loops(&stretches, &mut out.anomalies) {
        for (points, tris) in split_loop(&stretches, &members) {
            let area2 = if points.len() >= 3 {
                ring_area2(&points)
            } else {
                0.0
            };
            if area2 == 0.0 {
                out.degenerate_dropped += 1;
                continue;
            }
            let root = banding.components.find(banding.piece(tris, band));
            rings.push(Ring {
                root,
                band,
                points,
                area2,
            });
        }
    }
    assemble_polygons(rings, &mut out);
    Ok(out)
}

/// Step 2: keeps, of the stretches between two points in one band, only the surplus of
/// one direction over the other (in input order).
fn cancel_opposites(stretches: Vec<Stretch>) -> Vec<Stretch> {
    let ends = |s: &Stretch| {
        let (a, b) = (key(s.from), key(s.to));
        (s.band, a.min(b), a.max(b))
    };
    let mut order: Vec<usize> = (0..stretches.len()).collect();
    order.sort_by_key(|&i| ends(&stretches[i])); // stable: input order within a group
    let mut keep = vec![false; stretches.len()];
    let mut i = 0;
    while i < order.len() {
        let group = ends(&stretches[order[i]]);
        let n = order[i..]
            .iter()
            .take_while(|&&k| ends(&stretches[k]) == group)
            .count();
        let (forward, backward): (Vec<usize>, Vec<usize>) = order[i..i + n]
            .iter()
            .partition(|&&k| key(stretches[k].from) == group.1);
        let surplus = if forward.len() > backward.len() {
            &forward[backward.len()..]
        } else {
            &backward[forward.len()..]
        };
        for &k in surplus {
            keep[k] = true;
        }
        i += n;
    }
    stretches
        .into_iter()
        .zip(keep)
        .filter_map(|(s, k)| k.then_some(s))
        .collect()
}

/// Angular class of `r` seen from `p`, clockwise from the ray `p → q`: 0 the ray itself,
/// 1 its right half-plane, 2 straight on, 3 its left half-plane (exact signs).
fn clockwise_class(p: [f64; 2], q: [f64; 2], r: [f64; 2]) -> u8 {
    let o = orient2d(p, q, r);
    if o < 0.0 {
        1
    } else if o > 0.0 {
        3
    } else if (q[0] - p[0]) * (r[0] - p[0]) + (q[1] - p[1]) * (r[1] - p[1]) > 0.0 {
        0
    } else {
        2
    }
}

/// Of the stretches leaving `p`, the first clockwise from the ray back to `q` (where the
/// ring came from): the sharpest left turn.
fn sharpest_left(stretches: &[Stretch], p: [f64; 2], q: [f64; 2], leaving: &[usize]) -> usize {
    let mut best = leaving[0];
    for &c in &leaving[1..] {
        let (rb, rc) = (stretches[best].to, stretches[c].to);
        let (kb, kc) = (clockwise_class(p, q, rb), clockwise_class(p, q, rc));
        // In one half-plane, c comes first when best lies clockwise of it.
        if kc < kb || (kc == kb && kc % 2 == 1 && orient2d(p, rc, rb) < 0.0) {
            best = c;
        }
    }
    best
}

/// Step 3: rings of stretches. At each point the choice depends only on the stretch
/// arriving, and the stretches of a band alternate in and out around every point, so the
/// choices pair arrivals with departures one to one and every ring closes.
fn trace_loops(stretches: &[Stretch], anomalies: &mut usize) -> Vec<(u32, Vec<usize>)> {
    let mut leaving: FastMap<(u32, (u64, u64)), Vec<usize>> =
        fast_map_with_capacity(stretches.len());
    for (i, s) in stretches.iter().enumerate() {
        leaving.entry((s.band, key(s.from))).or_default().push(i);
    }
    let mut used = vec![false; stretches.len()];
    let mut loops = Vec::new();
    for start in 0..stretches.len() {
        if used[start] {
            continue;
        }
        let band = stretches[start].band;
        let mut members = Vec::new();
        let mut cur = start;
        loop {
            used[cur] = true;
            members.push(cur);
            let s = stretches[cur];
            let next = match leaving.get(&(band, key(s.to))).map(Vec::as_slice) {
                Some([only]) => *only,
                Some(many) if !many.is_empty() => sharpest_left(stretches, s.to, s.from, many),
                _ => {
                    *anomalies += 1; // an open boundary: cannot happen (see above)
                    break;
                }
            };
            if next == start {
                break;
            }
            if used[next] {
                *anomalies += 1;
                break;
            }
            cur = next;
        }
        loops.push((band, members));
    }
    loops
}

/// Step 3, end: a ring through some point twice is cut there into simple rings. Returns
/// each ring's points (first not repeated) and a triangle beside it.
fn split_loop(stretches: &[Stretch], members: &[usize]) -> Vec<(Vec<[f64; 2]>, u32)> {
    let mut out = Vec::new();
    let mut stack: Vec<([f64; 2], u32)> = Vec::with_capacity(members.len());
    let mut seen: FastMap<(u64, u64), usize> = FastMap::default();
    for &m in members {
        let s = stretches[m];
        if let Some(&at) = seen.get(&key(s.from)) {
            // The points after the first visit of s.from form a loop closed by this visit.
            let tail = stack.split_off(at);
            for (p, _) in &tail[1..] {
                seen.remove(&key(*p));
            }
            let tri = tail[0].1;
            out.push((tail.into_iter().map(|(p, _)| p).collect(), tri));
        }
        seen.insert(key(s.from), stack.len());
        stack.push((s.from, s.tri));
    }
    if !stack.is_empty() {
        let tri = stack[0].1;
        out.push((stack.into_iter().map(|(p, _)| p).collect(), tri));
    }
    out
}

/// Even-odd containment of `p` in a ring (first point not repeated), with exact side tests;
/// a point on the ring counts as outside.
fn in_ring(ring: &[[f64; 2]], p: [f64; 2]) -> bool {
    let mut inside = false;
    for i in 0..ring.len() {
        let (a, b) = (ring[i], ring[(i + 1) % ring.len()]);
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let s = orient2d(a, b, p);
            if s != 0.0 && (s > 0.0) == (b[1] > a[1]) {
                inside = !inside;
            }
        }
    }
    inside
}

/// Step 4: polygons in (band, component) order; within a component the exteriors by
/// decreasing area, each hole given to the smallest exterior containing the midpoint of
/// its first side (a hole shares no side with an exterior of its band after step 2).
fn assemble_polygons(mut rings: Vec<Ring>, out: &mut DepthAreas) {
    rings.sort_by_key(|r| (r.band, r.root)); // stable: trace order within a component
    let mut i = 0;
    while i < rings.len() {
        let j = i + rings[i..]
            .iter()
            .take_while(|r| r.root == rings[i].root)
            .count();
        let group = &rings[i..j];
        let mut exteriors: Vec<&Ring> = group.iter().filter(|r| r.area2 > 0.0).collect();
        exteriors.sort_by(|a, b| b.area2.total_cmp(&a.area2));
        let mut holes_of: Vec<Vec<&Ring>> = vec![Vec::new(); exteriors.len()];
        for hole in group.iter().filter(|r| r.area2 < 0.0) {
            let owner = if exteriors.len() == 1 {
                Some(0)
            } else {
                let (a, b) = (hole.points[0], hole.points[1]);
                let mid = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
                (0..exteriors.len())
                    .rev()
                    .find(|&e| in_ring(&exteriors[e].points, mid))
            };
            match owner {
                Some(e) => holes_of[e].push(hole),
                None => out.anomalies += 1,
            }
        }
        for (exterior, holes) in exteriors.iter().zip(&holes_of) {
            push_polygon(exterior, holes, out);
        }
        i = j;
    }
}

fn push_polygon(exterior: &Ring, holes: &[&Ring], out: &mut DepthAreas) {
    for ring in std::iter::once(exterior).chain(holes.iter().copied()) {
        out.xy.extend_from_slice(&ring.points);
        out.xy.push(ring.points[0]);
        out.ring_offsets.push(out.xy.len());
        out.band_area[ring.band as usize] += 0.5 * ring.area2;
    }
    out.polygon_offsets.push(out.ring_offsets.len() - 1);
    out.polygon_band.push(exterior.band);
}

#[cfg(test)]
mod test {
    use super::*;
    use proptest::prelude::*;

    // ------------------------------------------------------------------ fixtures

    /// An n×n grid of unit squares (two CCW triangles each, alternating diagonals).
    fn grid_mesh(n: u32, origin: [f64; 2]) -> (Vec<[f64; 2]>, Vec<[u32; 3]>) {
        crate::test_meshes::lattice(n, 1.0, origin)
    }

    /// A hexagon fan around vertex 0 (at the origin), the ring at radius 1, then an outer
    /// ring of six at radius 2 joined to it: vertices 0, 1..=6, 7..=12.
    fn rings_mesh() -> (Vec<[f64; 2]>, Vec<[u32; 3]>) {
        let mut vertices = vec![[0.0, 0.0]];
        for r in [1.0, 2.0] {
            for k in 0..6 {
                let a = std::f64::consts::PI / 3.0 * f64::from(k);
                vertices.push([r * a.cos(), r * a.sin()]);
            }
        }
        let mut triangles = Vec::new();
        for k in 0..6u32 {
            let (i0, i1) = (1 + k, 1 + (k + 1) % 6);
            let (o0, o1) = (7 + k, 7 + (k + 1) % 6);
            triangles.push([0, i0, i1]);
            triangles.push([i0, o0, o1]);
            triangles.push([i0, o1, i1]);
        }
        (vertices, triangles)
    }

    fn parts(c: &Contours) -> Vec<&[[f64; 2]]> {
        c.part_offsets
            .windows(2)
            .map(|w| &c.xy[w[0]..w[1]])
            .collect()
    }

    fn rings(d: &DepthAreas) -> Vec<&[[f64; 2]]> {
        d.ring_offsets
            .windows(2)
            .map(|w| &d.xy[w[0]..w[1]])
            .collect()
    }

    // ---------------------------------------------------------- property checks

    fn tin_area(vertices: &[[f64; 2]], triangles: &[[u32; 3]]) -> f64 {
        triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|v| vertices[v as usize]);
                0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))
            })
            .sum()
    }

    fn edges_of(triangles: &[[u32; 3]]) -> Vec<([u32; 2], usize)> {
        let mut all: Vec<[u32; 2]> = triangles
            .iter()
            .flat_map(|t| (0..3).map(move |k| [t[k].min(t[(k + 1) % 3]), t[k].max(t[(k + 1) % 3])]))
            .collect();
        all.sort_unstable();
        let mut out: Vec<([u32; 2], usize)> = Vec::new();
        for e in all {
            match out.last_mut() {
                Some((last, n)) if *last == e => *n += 1,
                _ => out.push((e, 1)),
            }
        }
        out
    }

    /// Distance from `p` to segment `ab`, and the parameter of the closest point.
    fn to_segment(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> (f64, f64) {
        let e = [b[0] - a[0], b[1] - a[1]];
        let len2 = e[0] * e[0] + e[1] * e[1];
        let t = (((p[0] - a[0]) * e[0] + (p[1] - a[1]) * e[1]) / len2).clamp(0.0, 1.0);
        let q = [a[0] + t * e[0], a[1] + t * e[1]];
        (((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt(), t)
    }

    fn on_segment(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> bool {
        orient2d(a, b, p) == 0.0
            && p[0] >= a[0].min(b[0])
            && p[0] <= a[0].max(b[0])
            && p[1] >= a[1].min(b[1])
            && p[1] <= a[1].max(b[1])
    }

    /// Whether closed segments ab and cd share a point (exact).
    fn meet(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
        let s = |x: f64| x.partial_cmp(&0.0).unwrap() as i32;
        let (o1, o2) = (s(orient2d(a, b, c)), s(orient2d(a, b, d)));
        let (o3, o4) = (s(orient2d(c, d, a)), s(orient2d(c, d, b)));
        if o1 * o2 < 0 && o3 * o4 < 0 {
            return true;
        }
        on_segment(a, b, c) || on_segment(a, b, d) || on_segment(c, d, a) || on_segment(c, d, b)
    }

    fn scale(vertices: &[[f64; 2]], values: &[f64]) -> (f64, f64) {
        let xy = vertices
            .iter()
            .flat_map(|p| p.iter())
            .fold(1.0f64, |m, v| m.max(v.abs()));
        let f = values.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        (xy, f)
    }

    /// A segment of the output: (level, part, index in part, from, to).
    type Seg = (u32, usize, usize, [f64; 2], [f64; 2]);
    type RandomTin = (Vec<[f64; 2]>, Vec<[u32; 3]>, Vec<f64>, Vec<f64>);

    /// The contour properties of the module notes, checked from scratch.
    fn check_contours(
        vertices: &[[f64; 2]],
        triangles: &[[u32; 3]],
        values: &[f64],
        levels: &[f64],
        c: &Contours,
    ) -> Result<(), String> {
        let edges = edges_of(triangles);
        let (sxy, sf) = scale(vertices, values);
        let (tol_xy, tol_f) = (1e-9 * sxy, 1e-9 * sf);
        let on_boundary = |p: [f64; 2]| {
            edges.iter().any(|&([u, w], n)| {
                n == 1 && to_segment(vertices[u as usize], vertices[w as usize], p).0 <= tol_xy
            })
        };
        let on_level_edge = |p: [f64; 2], level: f64| {
            edges.iter().any(|&([u, w], _)| {
                let (d, t) = to_segment(vertices[u as usize], vertices[w as usize], p);
                let (fu, fw) = (values[u as usize], values[w as usize]);
                d <= tol_xy && (fu + t * (fw - fu) - level).abs() <= tol_f
            })
        };
        let level_vertex = |p: [f64; 2], level: f64| {
            (0..vertices.len()).any(|v| vertices[v] == p && values[v] == level)
        };
        let all = parts(c);
        // Segments: (level, part, index in part, a, b).
        let mut segs: Vec<Seg> = Vec::new();
        for (k, part) in all.iter().enumerate() {
            let level = levels[c.part_level[k] as usize];
            let closed = c.part_closed[k];
            if part.len() < 2 || (closed && (part.len() < 4 || part[0] != part[part.len() - 1])) {
                return Err(format!("part {k} too short or not closed: {part:?}"));
            }
            let ends_on_boundary = on_boundary(part[0]) && on_boundary(part[part.len() - 1]);
            if !closed && !ends_on_boundary {
                return Err(format!("open part {k} does not end on the boundary"));
            }
            for (i, w) in part.windows(2).enumerate() {
                if w[0] == w[1] {
                    return Err(format!("part {k} repeats a point"));
                }
                segs.push((c.part_level[k], k, i, w[0], w[1]));
            }
            if let Some(p) = part.iter().find(|&&p| !on_level_edge(p, level)) {
                return Err(format!(
                    "part {k}: {p:?} is not on an edge at level {level}"
                ));
            }
        }
        for (x, &(lx, kx, ix, a, b)) in segs.iter().enumerate() {
            for &(ly, ky, iy, p, q) in &segs[x + 1..] {
                if !meet(a, b, p, q) {
                    continue;
                }
                if lx != ly {
                    return Err(format!(
                        "levels {lx} and {ly} meet: {a:?}-{b:?} / {p:?}-{q:?}"
                    ));
                }
                let n = parts(c)[kx].len() - 1;
                let adjacent =
                    kx == ky && (iy == ix + 1 || (c.part_closed[kx] && ix == 0 && iy == n - 1));
                if adjacent {
                    continue;
                }
                let level = levels[lx as usize];
                let shared = [a, b].into_iter().find(|s| *s == p || *s == q);
                let collinear = orient2d(a, b, p) == 0.0 && orient2d(a, b, q) == 0.0;
                let level_edge =
                    |u: [f64; 2], w: [f64; 2]| level_vertex(u, level) && level_vertex(w, level);
                let ok = shared.is_some_and(|s| level_vertex(s, level))
                    && (!collinear || (level_edge(a, b) && level_edge(p, q)));
                if !ok {
                    return Err(format!(
                        "level {lx} meets itself: {a:?}-{b:?} / {p:?}-{q:?}"
                    ));
                }
            }
        }
        check_orientation(vertices, triangles, values, levels, &segs)
    }

    /// Deeper on the right: the gradient in the triangle around a segment's midpoint
    /// points to the segment's right.
    fn check_orientation(
        vertices: &[[f64; 2]],
        triangles: &[[u32; 3]],
        values: &[f64],
        levels: &[f64],
        segs: &[Seg],
    ) -> Result<(), String> {
        for &(j, k, _, a, b) in segs {
            let at_level = |p: [f64; 2]| {
                (0..vertices.len()).any(|v| vertices[v] == p && values[v] == levels[j as usize])
            };
            if at_level(a) && at_level(b) {
                continue; // along an edge (a terrace at the level): rounding picks the side
            }
            let m = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
            let Some(t) = triangles.iter().find(|t| {
                let [p, q, r] = t.map(|v| vertices[v as usize]);
                orient2d(p, q, m) > 0.0 && orient2d(q, r, m) > 0.0 && orient2d(r, p, m) > 0.0
            }) else {
                continue; // along an edge: either side
            };
            let [p, q, r] = t.map(|v| vertices[v as usize]);
            let [fp, fq, fr] = t.map(|v| values[v as usize]);
            let det = (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]);
            let gx = ((fq - fp) * (r[1] - p[1]) - (fr - fp) * (q[1] - p[1])) / det;
            let gy = ((fr - fp) * (q[0] - p[0]) - (fq - fp) * (r[0] - p[0])) / det;
            let right = [b[1] - a[1], a[0] - b[0]];
            if gx * right[0] + gy * right[1] <= 0.0 {
                return Err(format!("part {k}: deeper side not on the right at {m:?}"));
            }
        }
        Ok(())
    }

    /// Even-odd containment; `None` when `p` lies on a ring.
    fn in_rings(rings: &[&[[f64; 2]]], p: [f64; 2]) -> Option<bool> {
        let mut inside = false;
        for ring in rings {
            for w in ring.windows(2) {
                let (a, b) = (w[0], w[1]);
                if on_segment(a, b, p) {
                    return None;
                }
                if (a[1] > p[1]) != (b[1] > p[1]) {
                    // Exact side test instead of a computed crossing abscissa.
                    let s = orient2d(a, b, p);
                    if (s > 0.0) == (b[1] > a[1]) {
                        inside = !inside;
                    }
                }
            }
        }
        Some(inside)
    }

    fn check_areas(
        vertices: &[[f64; 2]],
        triangles: &[[u32; 3]],
        values: &[f64],
        levels: &[f64],
        d: &DepthAreas,
    ) -> Result<(), String> {
        if d.anomalies != 0 {
            return Err(format!("{} anomalies", d.anomalies));
        }
        let all = rings(d);
        for (q, w) in d.polygon_offsets.windows(2).enumerate() {
            for (r, ring) in all.iter().enumerate().take(w[1]).skip(w[0]) {
                if ring.len() < 4 || ring[0] != ring[ring.len() - 1] {
                    return Err(format!("ring {r} not closed"));
                }
                let a = ring_area2(&ring[..ring.len() - 1]);
                if (r == w[0]) != (a > 0.0) {
                    return Err(format!("polygon {q} ring {r}: wrong orientation ({a})"));
                }
            }
        }
        // Simple rings, and no side shared by two rings of one band (either direction).
        let mut sides = std::collections::HashSet::new();
        for (q, w) in d.polygon_offsets.windows(2).enumerate() {
            for ring in &all[w[0]..w[1]] {
                let open = &ring[..ring.len() - 1];
                let mut seen = std::collections::HashSet::new();
                if !open.iter().all(|p| seen.insert(key(*p))) {
                    return Err(format!("polygon {q}: a ring visits a point twice"));
                }
                for k in 0..open.len() {
                    let (a, b) = (key(open[k]), key(open[(k + 1) % open.len()]));
                    if !sides.insert((d.polygon_band[q], a.min(b), a.max(b))) {
                        return Err(format!("polygon {q}: a side is on two rings of its band"));
                    }
                }
            }
        }
        let total: f64 = d.band_area.iter().sum();
        let want = tin_area(vertices, triangles);
        if (total - want).abs() > 1e-9 * want.abs().max(1e-300) {
            return Err(format!("band areas sum to {total}, TIN area {want}"));
        }
        let (_, sf) = scale(vertices, values);
        let polygons: Vec<Vec<&[[f64; 2]]>> = d
            .polygon_offsets
            .windows(2)
            .map(|w| all[w[0]..w[1]].to_vec())
            .collect();
        for t in triangles {
            let [a, b, c] = t.map(|v| vertices[v as usize]);
            let [fa, fb, fc] = t.map(|v| values[v as usize]);
            for wts in [
                [1.0, 1.0, 1.0],
                [4.0, 1.0, 1.0],
                [1.0, 4.0, 1.0],
                [1.0, 1.0, 4.0],
            ] {
                let s = wts[0] + wts[1] + wts[2];
                let (wa, wb, wc) = (wts[0] / s, wts[1] / s, wts[2] / s);
                let p = [
                    wa * a[0] + wb * b[0] + wc * c[0],
                    wa * a[1] + wb * b[1] + wc * c[1],
                ];
                let f = wa * fa + wb * fb + wc * fc;
                if levels.iter().any(|&l| (l - f).abs() <= 1e-9 * sf) {
                    continue;
                }
                let mut hits = Vec::new();
                let mut on_ring = false;
                for (q, poly) in polygons.iter().enumerate() {
                    match in_rings(poly, p) {
                        None => on_ring = true,
                        Some(true) => hits.push(q),
                        Some(false) => {}
                    }
                }
                if on_ring {
                    continue;
                }
                let band = levels.partition_point(|&l| l <= f) as u32;
                if hits.len() != 1 || d.polygon_band[hits[0]] != band {
                    return Err(format!(
                        "point {p:?} (value {f}, band {band}) is in polygons {hits:?}"
                    ));
                }
            }
        }
        Ok(())
    }

    fn check_all(
        vertices: &[[f64; 2]],
        triangles: &[[u32; 3]],
        values: &[f64],
        levels: &[f64],
    ) -> Result<(Contours, DepthAreas), String> {
        let c = contour_lines(vertices, triangles, values, levels).map_err(|e| e.to_string())?;
        check_contours(vertices, triangles, values, levels, &c)?;
        let d = depth_areas(vertices, triangles, values, levels).map_err(|e| e.to_string())?;
        check_areas(vertices, triangles, values, levels, &d)?;
        Ok((c, d))
    }

    // ------------------------------------------------------------------- cases

    #[test]
    fn plane_gives_straight_lines_upwards() {
        let (vertices, triangles) = grid_mesh(4, [0.0, 0.0]);
        let values: Vec<f64> = vertices.iter().map(|p| p[0]).collect();
        let levels = [0.5, 2.0, 3.25];
        let (c, d) = check_all(&vertices, &triangles, &values, &levels).unwrap();
        assert_eq!(c.part_level, vec![0, 1, 2]);
        assert_eq!(c.part_closed, vec![false; 3]);
        for (k, part) in parts(&c).iter().enumerate() {
            assert!(part.iter().all(|p| p[0] == levels[k]), "{part:?}");
            // Deeper (greater x) on the right: the lines run up the y axis.
            assert!(part.windows(2).all(|w| w[1][1] > w[0][1]), "{part:?}");
        }
        assert_eq!(d.polygon_band, vec![0, 1, 2, 3]);
        let want = [0.5, 1.5, 1.25, 0.75].map(|w| 4.0 * w);
        for (a, w) in d.band_area.iter().zip(want) {
            assert!((a - w).abs() < 1e-12, "{:?}", d.band_area);
        }
    }

    #[test]
    fn line_through_a_vertex_at_the_level() {
        let (vertices, triangles) = grid_mesh(2, [0.0, 0.0]);
        // Vertex 4 is the centre (1, 1); value x + y puts the diagonal x + y = 2 at level.
        let values: Vec<f64> = vertices.iter().map(|p| p[0] + p[1]).collect();
        let (c, _) = check_all(&vertices, &triangles, &values, &[2.0]).unwrap();
        assert_eq!(parts(&c), vec![&[[2.0, 0.0], [1.0, 1.0], [0.0, 2.0]][..]]);
    }

    #[test]
    fn hole_exactly_at_the_level_gives_nothing() {
        let (vertices, triangles) = rings_mesh();
        let mut values = vec![1.0; vertices.len()];
        values[0] = 5.0; // a pit whose bottom is exactly at the level
        let (c, d) = check_all(&vertices, &triangles, &values, &[5.0]).unwrap();
        assert!(c.part_offsets.len() == 1 && c.degenerate_dropped == 1);
        assert_eq!(d.polygon_band, vec![0]);
        // The pit's ring and the hole it would make in band 0 collapse to a point.
        assert_eq!(rings(&d).len(), 1);
        // A shoal exactly at the level: deeper-or-equal everywhere, no line at all.
        values = vec![9.0; vertices.len()];
        values[0] = 5.0;
        let (c, d) = check_all(&vertices, &triangles, &values, &[5.0]).unwrap();
        assert!(c.part_offsets.len() == 1 && c.degenerate_dropped == 0);
        assert_eq!(d.polygon_band, vec![1]);
    }

    #[test]
    fn loop_of_edges_at_the_level_gives_nothing() {
        let (vertices, triangles) = rings_mesh();
        let mut values = vec![1.0; vertices.len()];
        values[1..=6].fill(5.0);
        let (c, d) = check_all(&vertices, &triangles, &values, &[5.0]).unwrap();
        assert_eq!(c.part_offsets.len(), 1);
        // The zero-width loop is no boundary: band 0 is one disc.
        assert_eq!(d.polygon_band, vec![0]);
        assert_eq!(rings(&d).len(), 1);
    }

    #[test]
    fn pit_and_ring_levels() {
        let (vertices, triangles) = rings_mesh();
        let mut values = vec![1.0; vertices.len()];
        values[1..=6].fill(4.0);
        values[0] = 9.0;
        let (c, d) = check_all(&vertices, &triangles, &values, &[2.0, 5.0]).unwrap();
        assert_eq!(c.part_level, vec![0, 1]);
        assert_eq!(c.part_closed, vec![true, true]);
        // Around a pit, deeper on the right: clockwise.
        for part in parts(&c) {
            assert!(ring_area2(&part[..part.len() - 1]) < 0.0);
        }
        // Band 0 is an annulus (exterior + hole), bands 1 and 2 discs.
        assert_eq!(d.polygon_band, vec![0, 1, 2]);
        assert_eq!(d.polygon_offsets, vec![0, 2, 4, 5]);
    }

    #[test]
    fn saddle_at_the_level_touches_at_the_vertex() {
        let (vertices, triangles) = grid_mesh(2, [0.0, 0.0]);
        // f = (x - 1)(y - 1) at the grid points: a saddle at the centre, exactly at 0.
        let values: Vec<f64> = vertices
            .iter()
            .map(|p| (p[0] - 1.0) * (p[1] - 1.0))
            .collect();
        let (c, d) = check_all(&vertices, &triangles, &values, &[0.0]).unwrap();
        assert!(c.xy.contains(&[1.0, 1.0]));
        assert!(d.polygon_band.contains(&0) && d.polygon_band.contains(&1));
    }

    #[test]
    fn pinched_domain_and_boundary_vertices_at_levels() {
        // Two squares touching at one corner (vertex 2): the boundary passes it twice.
        let vertices = [
            [0.0, 0.0],
            [1.0, 0.0],
            [1.0, 1.0],
            [0.0, 1.0],
            [2.0, 1.0],
            [2.0, 2.0],
            [1.0, 2.0],
        ];
        let triangles = [[0, 1, 2], [0, 2, 3], [2, 4, 5], [2, 5, 6]];
        let values = [0.0, 1.0, 2.0, 1.0, 3.0, 4.0, 3.0];
        for levels in [&[1.0, 2.0, 3.0][..], &[0.5, 2.5], &[2.0], &[]] {
            let (_, d) = check_all(&vertices, &triangles, &values, levels).unwrap();
            assert!((d.band_area.iter().sum::<f64>() - 2.0).abs() < 1e-12);
        }
    }

    #[test]
    fn utm_coordinates_keep_their_area() {
        let (vertices, triangles) = grid_mesh(6, [512_345.125, 5_012_345.375]);
        let values: Vec<f64> = (0..vertices.len())
            .map(|k| ((k as f64) * 0.37).sin() * 8.0)
            .collect();
        let (_, d) = check_all(&vertices, &triangles, &values, &[-4.0, 0.0, 2.0, 5.0]).unwrap();
        assert!((d.band_area.iter().sum::<f64>() - 36.0).abs() < 36.0 * 1e-9);
    }

    #[test]
    fn crossings_are_the_same_from_both_sides() {
        let (vertices, triangles) = grid_mesh(3, [0.0, 0.0]);
        let values: Vec<f64> = (0..vertices.len())
            .map(|k| ((k as f64) * 1.3).cos() * 3.0)
            .collect();
        let c = contour_lines(&vertices, &triangles, &values, &[0.1]).unwrap();
        // Reversing each triangle's corner order (rotated, still CCW) must not move a point.
        let rotated: Vec<[u32; 3]> = triangles.iter().map(|t| [t[1], t[2], t[0]]).collect();
        let r = contour_lines(&vertices, &rotated, &values, &[0.1]).unwrap();
        let mut a: Vec<[u64; 2]> = c.xy.iter().map(|p| p.map(f64::to_bits)).collect();
        let mut b: Vec<[u64; 2]> = r.xy.iter().map(|p| p.map(f64::to_bits)).collect();
        a.sort_unstable();
        b.sort_unstable();
        a.dedup();
        b.dedup();
        assert_eq!(a, b);
    }

    #[test]
    fn bad_input_is_refused() {
        let (vertices, triangles) = grid_mesh(1, [0.0, 0.0]);
        let values = [0.0; 4];
        let err = |v: &[[f64; 2]], t: &[[u32; 3]], f: &[f64], l: &[f64]| {
            contour_lines(v, t, f, l).unwrap_err()
        };
        assert_eq!(
            err(&vertices, &triangles, &values, &[1.0, 1.0]),
            ContourError::Levels { index: 1 }
        );
        assert_eq!(
            err(&vertices, &triangles, &values[..3], &[]),
            ContourError::ValuesLength {
                values: 3,
                vertices: 4
            }
        );
        assert_eq!(
            err(&vertices, &[[0, 2, 1]], &values, &[]),
            ContourError::NotCounterClockwise { triangle: 0 }
        );
        assert_eq!(
            err(&vertices, &[[0, 1, 9]], &values, &[]),
            ContourError::VertexOutOfRange {
                triangle: 0,
                vertex: 9
            }
        );
        assert!(matches!(
            err(&vertices, &[triangles[0], triangles[0]], &values, &[]),
            ContourError::NonManifoldEdge { .. }
        ));
        assert_eq!(
            err(&vertices, &triangles, &[0.0, f64::NAN, 0.0, 0.0], &[]),
            ContourError::NonFiniteValue { index: 1 }
        );
    }

    #[test]
    fn empty_mesh() {
        let c = contour_lines(&[], &[], &[], &[1.0]).unwrap();
        assert_eq!(c.part_offsets, vec![0]);
        let d = depth_areas(&[], &[], &[], &[1.0]).unwrap();
        assert_eq!(d.polygon_offsets, vec![0]);
        assert_eq!(d.band_area, vec![0.0, 0.0]);
    }

    // ---------------------------------------------------------------- proptest

    const LEVELS: [f64; 5] = [-1.0, 0.0, 1.0, 1.5, 3.0];

    /// A Delaunay triangulation of random points (lattice or not), some triangles removed
    /// to make holes, pinches and a non-convex domain, values often exactly at levels.
    fn random_tin() -> impl Strategy<Value = RandomTin> {
        let coordinate = prop_oneof![(0..12i32).prop_map(f64::from), 0.0..12.0f64];
        let value = prop_oneof![
            (0..LEVELS.len()).prop_map(|i| LEVELS[i]),
            // A hair off a level: crossings a nanometre from a vertex.
            (0..LEVELS.len(), any::<bool>())
                .prop_map(|(i, up)| LEVELS[i] + if up { 1e-9 } else { -1e-9 }),
            (-4..8i32).prop_map(|v| f64::from(v) * 0.5),
            -2.0..4.0f64,
        ];
        (
            prop::collection::vec([coordinate.clone(), coordinate], 4..40),
            prop::collection::vec(value, 40),
            prop::collection::vec(any::<bool>(), 5),
            prop::collection::vec(0..100u32, 120),
            0..60u32,
        )
            .prop_map(|(points, values, pick, drop, percent)| {
                let levels: Vec<f64> = LEVELS
                    .iter()
                    .zip(&pick)
                    .filter(|(_, &p)| p)
                    .map(|(&l, _)| l)
                    .collect();
                let tin = crate::conform::delaunay(&points).ok();
                let (vertices, triangles) = match tin {
                    Some(t) => {
                        let triangles = t.triangles_u32();
                        (t.vertices, triangles)
                    }
                    None => (points.clone(), Vec::new()),
                };
                let kept = triangles
                    .iter()
                    .zip(drop.iter().cycle())
                    .filter(|(_, &d)| d >= percent)
                    .map(|(&t, _)| t)
                    .collect();
                let values = (0..vertices.len())
                    .map(|v| values[v % values.len()])
                    .collect();
                (vertices, kept, values, levels)
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(400))]

        #[test]
        fn contours_and_areas_have_their_properties(
            (vertices, triangles, values, levels) in random_tin(),
        ) {
            if let Err(problem) = check_all(&vertices, &triangles, &values, &levels) {
                prop_assert!(false, "{}", problem);
            }
        }

        #[test]
        fn same_input_same_bits((vertices, triangles, values, levels) in random_tin()) {
            let a = contour_lines(&vertices, &triangles, &values, &levels).unwrap();
            let b = contour_lines(&vertices, &triangles, &values, &levels).unwrap();
            prop_assert_eq!(a, b);
        }
    }
}
