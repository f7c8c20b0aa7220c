//! Noding of constraint segments: afterwards no two segments meet except at shared endpoints.
//!
//! Two kinds of contact are resolved, both with exact predicates:
//!
//! * an endpoint of one segment lying exactly in the open interior of another (T-junctions,
//!   and the ends of collinear overlaps): the segment is split at that existing vertex, and
//!   the pieces two overlapping segments now share are kept once;
//! * a proper crossing (at one point interior to both): both are split at a new vertex placed
//!   at the crossing.
//!
//! Touches are resolved first, so an overlapping stretch is a single piece by the time
//! crossings are looked for, and a third segment crossing it makes one vertex, not one per
//! overlapping segment (two rounded crossings a few ulps apart leave two nearly coincident
//! polylines that refinement cannot tell apart).
//!
//! Crossing vertices are rounded to `f64`, so they lie a few ulps off both lines and the
//! pieces around them may, in near-degenerate cases, cross or touch other pieces again;
//! detection is repeated on the new pieces for a bounded number of rounds.
//!
//! Candidate pairs come from a uniform grid over the segments, so the common case of no
//! contact at all costs a few linear passes and a sort.

use crate::buckets::BucketGrid;
use crate::hash::FastMap;
use crate::predicates::orient2d;

/// Detection/splitting rounds before giving up on rounding-induced crossings.
const MAX_ROUNDS: usize = 16;

/// Marks "not yet seen" in the per-round pair stamps.
const UNSEEN: u32 = u32::MAX;

#[derive(Debug, Clone, Default, PartialEq)]
pub struct NodingResult {
    /// The input points followed by the new crossing vertices (input rows bit-identical).
    pub points: Vec<[f64; 2]>,
    /// Noded segments: no two cross in their interiors, and no segment has a vertex of another
    /// in its interior (so no two overlap). Each is `[a, b]` with `a < b`, no zero-length, no
    /// duplicates, sorted.
    pub segments: Vec<[u32; 2]>,
    /// For each noded segment, the input segment it came from (the lowest input index when
    /// several input segments give the same piece).
    pub parent: Vec<u32>,
    /// For each new vertex (index `>= points_in.len()`), the two input segments whose crossing
    /// made it (lower index first).
    pub vertex_parents: Vec<[u32; 2]>,
    /// Crossing vertices created. Splits at existing vertices (touches) are not counted.
    pub crossings: usize,
    /// Splits of a piece at an existing vertex lying in its interior (the ends of
    /// T-junctions and of collinear overlaps).
    pub touches: usize,
    /// Proper crossings that rounded onto (within a few ulps of) an input point, an end of
    /// one of the two pieces or another one, and were noded there, without a new vertex.
    pub crossings_at_ends: usize,
    /// Input segments dropped because both ends are the same index.
    pub zero_length: usize,
    /// Input segments dropped because the same pair was already given (either orientation).
    pub duplicate_segments: usize,
    /// Pieces dropped after splitting because a piece of another segment already had the same
    /// two ends: the shared stretches of collinear overlaps (and, rarely, two pieces cut at the
    /// same rounded crossing vertex).
    pub overlaps: usize,
    /// Proper crossings still present after the last round (0 unless rounding kept creating
    /// new crossings for `MAX_ROUNDS` rounds).
    pub unresolved: usize,
}

/// Splits touching and properly crossing segments; see [`NodingResult`].
///
/// `segments` index into `points`; indices must be valid and duplicate points merged (no two
/// distinct indices used by segments at the same position).
pub fn node_segments(points: &[[f64; 2]], segments: &[[u32; 2]]) -> NodingResult {
    node_segments_of(points.to_vec(), segments)
}

/// [`node_segments`] on points it may keep: they become `NodingResult::points`.
pub fn node_segments_of(points: Vec<[f64; 2]>, segments: &[[u32; 2]]) -> NodingResult {
    let mut out = NodingResult {
        points,
        ..Default::default()
    };
    let mut pieces = input_pieces(segments, &mut out);
    let mut vertex_at: Option<PointIndex> = None;
    for round in 0..=MAX_ROUNDS {
        let mut contacts = find_contacts(&out.points, &pieces);
        // The crossings found belong to pieces about to be split: scan again. One scan
        // suffices for exact touches (they make no vertex, and every endpoint inside a
        // piece was found in that piece's parent, see `split_at_touches`); a piece bent
        // by a near touch may come within the tolerance of one more endpoint.
        let mut touch_scans = 0;
        while !contacts.touches.is_empty() && touch_scans < MAX_ROUNDS {
            out.touches += contacts.touches.len();
            pieces = split_at_touches(&mut out, &pieces, &contacts.touches);
            contacts = find_contacts(&out.points, &pieces);
            touch_scans += 1;
        }
        let crossings = contacts.crossings;
        if crossings.is_empty() {
            break;
        }
        if round == MAX_ROUNDS {
            out.unresolved = crossings.len();
            break;
        }
        // Built on the first crossing only: the crossing-free common case never pays for it.
        let index = vertex_at.get_or_insert_with(|| PointIndex::new(&out.points));
        pieces = split_at_crossings(&mut out, index, &pieces, &crossings);
    }
    out.crossings = out.vertex_parents.len();
    out.segments = pieces.iter().map(|p| [p.a, p.b]).collect();
    out.parent = pieces.iter().map(|p| p.parent).collect();
    out
}

/// A piece of an input segment; `a < b` always, so a piece does not depend on the
/// orientation the segment was given in.
#[derive(Debug, Clone, Copy)]
struct Piece {
    a: u32,
    b: u32,
    parent: u32,
    /// Created (or split) since its pairs were last tested: only pairs involving a dirty piece
    /// need testing again.
    dirty: bool,
}

impl Piece {
    fn new(u: u32, v: u32, parent: u32, dirty: bool) -> Self {
        Piece {
            a: u.min(v),
            b: u.max(v),
            parent,
            dirty,
        }
    }
}

/// The input segments as canonical pieces, sorted, without zero-length or repeated ones.
fn input_pieces(segments: &[[u32; 2]], out: &mut NodingResult) -> Vec<Piece> {
    let mut pieces: Vec<Piece> = Vec::with_capacity(segments.len());
    for (k, &[u, v]) in segments.iter().enumerate() {
        if u == v {
            out.zero_length += 1;
        } else {
            pieces.push(Piece::new(u, v, k as u32, true));
        }
    }
    out.duplicate_segments = sort_and_merge(&mut pieces);
    pieces
}

/// Sorts by endpoints and merges equal pieces, keeping the lowest parent; returns how many
/// were merged away. Sorting by endpoints only (never by input position) is what makes the
/// output independent of the order the segments were given in.
fn sort_and_merge(pieces: &mut Vec<Piece>) -> usize {
    let given = pieces.len();
    pieces.sort_unstable_by_key(|p| (p.a, p.b, p.parent));
    pieces.dedup_by(|later, kept| {
        let same = (later.a, later.b) == (kept.a, kept.b);
        kept.dirty |= same && later.dirty;
        same
    });
    given - pieces.len()
}

#[inline]
fn endpoints(points: &[[f64; 2]], p: &Piece) -> ([f64; 2], [f64; 2]) {
    (points[p.a as usize], points[p.b as usize])
}

/// Are `x` and `y` nonzero and of opposite signs?
#[inline]
fn opposite(x: f64, y: f64) -> bool {
    (x > 0.0 && y < 0.0) || (x < 0.0 && y > 0.0)
}

/// Are `x` and `y` nonzero and of the same sign?
#[inline]
fn same_side(x: f64, y: f64) -> bool {
    (x > 0.0 && y > 0.0) || (x < 0.0 && y < 0.0)
}

/// The axis along which `pq` (not zero-length) changes most; along it, points of the line
/// are ordered exactly as along the segment.
#[inline]
fn dominant_axis(p: [f64; 2], q: [f64; 2]) -> usize {
    usize::from((q[1] - p[1]).abs() > (q[0] - p[0]).abs())
}

/// Is `x`, known to lie exactly on the line `pq`, strictly between `p` and `q`? Exact: it
/// only compares coordinates along an axis on which `p` and `q` differ.
#[inline]
fn strictly_inside(p: [f64; 2], q: [f64; 2], x: [f64; 2]) -> bool {
    let k = dominant_axis(p, q);
    (p[k] < x[k] && x[k] < q[k]) || (q[k] < x[k] && x[k] < p[k])
}

/// Cheap rejection before the predicates: do the boxes of `pq` and `rs`, grown by
/// `slack`, overlap? (Grown, or a near touch of a horizontal piece would be missed.)
#[inline]
fn boxes_overlap(p: [f64; 2], q: [f64; 2], r: [f64; 2], s: [f64; 2], slack: f64) -> bool {
    (0..2).all(|k| {
        p[k].min(q[k]) - slack <= r[k].max(s[k]) && r[k].min(s[k]) - slack <= p[k].max(q[k])
    })
}

/// Largest distance of a *near touch* (an endpoint that counts as lying on another
/// piece) to a piece whose coordinates reach `magnitude`: the same few ulps within which
/// a crossing is snapped onto a vertex. Rounding cannot tell such a point from one on the
/// line, and refinement cannot either: a segment passing an ulp from a vertex of two
/// segments that run along it (a sliver of three segments) made every method, ETCM
/// included, cut towards that vertex until the Steiner budget ran out.
#[inline]
fn near_distance(magnitude: f64) -> f64 {
    SNAP_ULPS * f64::EPSILON * magnitude
}

/// The largest coordinate magnitude of p and q: the scale of their rounding errors.
#[inline]
pub(crate) fn magnitude(p: [f64; 2], q: [f64; 2]) -> f64 {
    p[0].abs().max(p[1].abs()).max(q[0].abs()).max(q[1].abs())
}

/// `side` = orient2d(p, q, x), or zero when `x` lies within `near` of the line `pq`
/// (`side` is twice the area, so |side| / |pq| is the distance).
#[inline]
fn snapped(side: f64, p: [f64; 2], q: [f64; 2], near: f64) -> f64 {
    let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
    // |dx| + |dy| >= |pq|: the cheap test lets almost every side through untouched.
    if side == 0.0 || side.abs() > near * (dx.abs() + dy.abs()) {
        return side;
    }
    if side.abs() <= near * dx.hypot(dy) {
        0.0
    } else {
        side
    }
}

/// The crossing of two properly crossing segments, rounded to `f64`.
///
/// Interpolates along the shorter segment from its own first endpoint (a local frame, so UTM
/// magnitudes cost no precision), at the ratio of its endpoints' orientations relative to the
/// other segment. Those come from the adaptive predicate and are accurate even when the
/// crossing is close to an endpoint; the sizeable error left is the final rounding.
fn crossing_point(p: [f64; 2], q: [f64; 2], r: [f64; 2], s: [f64; 2]) -> [f64; 2] {
    let len2 = |u: [f64; 2], v: [f64; 2]| (v[0] - u[0]).powi(2) + (v[1] - u[1]).powi(2);
    let ((p, q), (r, s)) = if len2(p, q) <= len2(r, s) {
        ((p, q), (r, s))
    } else {
        ((r, s), (p, q))
    };
    let (op, oq) = (orient2d(r, s, p), orient2d(r, s, q));
    let t = (op / (op - oq)).clamp(0.0, 1.0);
    [p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]
}

/// Both endpoints of every piece, copied once per round: detection reads them in grid
/// order, and a compact array is far kinder to the cache than the whole point table.
type Ends = [[f64; 2]; 2];

/// What one scan finds among the pairs of pieces of which at least one is dirty.
#[derive(Default)]
struct Contacts {
    /// `(piece, vertex)`: an endpoint of another piece lies exactly in the open interior of
    /// `piece`. Sorted, no repeats.
    touches: Vec<(u32, u32)>,
    /// `(i, j)`, `i < j`: the pieces properly cross. Sorted.
    crossings: Vec<(u32, u32)>,
}

/// All touches and proper crossings among pairs with a dirty piece. Each pair is tested once:
/// `seen_by[j] == i` while piece `i` scans its cells.
fn find_contacts(points: &[[f64; 2]], pieces: &[Piece]) -> Contacts {
    let mut found = Contacts::default();
    if pieces.len() < 2 {
        return found;
    }
    let ends: Vec<Ends> = pieces
        .iter()
        .map(|p| [points[p.a as usize], points[p.b as usize]])
        .collect();
    let grid = SegmentGrid::build(&ends);
    let mut seen_by = vec![UNSEEN; pieces.len()];
    for i in (0..pieces.len()).filter(|&i| pieces[i].dirty) {
        let [p, q] = ends[i];
        grid.for_each_cell(p, q, |cell| {
            for &j in grid.members(cell) {
                let j = j as usize;
                // Dirty-dirty pairs are taken from the lower index only.
                let fresh = j != i && seen_by[j] != i as u32;
                if !fresh || (pieces[j].dirty && j < i) {
                    continue;
                }
                seen_by[j] = i as u32;
                let [r, s] = ends[j];
                let near = near_distance(magnitude(p, q).max(magnitude(r, s)));
                if boxes_overlap(p, q, r, s, near) {
                    record_contact(&mut found, pieces, &ends, i, j, near);
                }
            }
        });
    }
    found.touches.sort_unstable();
    found.touches.dedup();
    found.crossings.sort_unstable();
    found
}

/// Records how pieces `i` and `j` meet, if they do other than at a shared endpoint. The four
/// orientations of each one's endpoints against the other's line answer both questions: a
/// zero is an endpoint on the other's line (a touch if also strictly inside the other), and
/// strictly opposite signs on both sides are a proper crossing.
fn record_contact(
    found: &mut Contacts,
    pieces: &[Piece],
    ends: &[Ends],
    i: usize,
    j: usize,
    near: f64,
) {
    let ([p, q], [r, s]) = (ends[i], ends[j]);
    // Endpoints within `near` of the other's line count as on it (near touches).
    let (r_side, s_side) = (
        snapped(orient2d(p, q, r), p, q, near),
        snapped(orient2d(p, q, s), p, q, near),
    );
    if same_side(r_side, s_side) {
        return; // the common case: rs entirely on one side of pq
    }
    let (pi, pj) = (&pieces[i], &pieces[j]);
    // An end of rs on pq is a touch whatever p and q do: when rs leaves a near touch
    // almost along pq, p and q may both lie on one side of the line rs.
    for (side, x, vertex) in [(r_side, r, pj.a), (s_side, s, pj.b)] {
        if side == 0.0 && strictly_inside(p, q, x) {
            found.touches.push((i as u32, vertex));
        }
    }
    let (p_side, q_side) = (
        snapped(orient2d(r, s, p), r, s, near),
        snapped(orient2d(r, s, q), r, s, near),
    );
    if same_side(p_side, q_side) {
        return;
    }
    if opposite(r_side, s_side) && opposite(p_side, q_side) {
        found.crossings.push((i.min(j) as u32, i.max(j) as u32));
        return;
    }
    for (side, x, vertex) in [(p_side, p, pi.a), (q_side, q, pi.b)] {
        if side == 0.0 && strictly_inside(r, s, x) {
            found.touches.push((j as u32, vertex));
        }
    }
}

/// Exact position -> lowest point index there, so a rounded crossing that lands on an
/// existing point (or on an earlier crossing vertex) reuses it.
///
/// A crossing is also snapped within a few ulps onto any vertex already there, input points
/// included: three segments through one point that no float can hold (such as (1/3, 1/3))
/// otherwise make two or three crossing vertices an ulp apart, or a crossing vertex an ulp
/// from the input point where a third segment ends, and the chain along each segment then
/// steps backwards by an ulp between them.
///
/// Finds the vertex at (or within `snap` of) a crossing: the input points in a grid of
/// buckets (one counting sort, about two points per bucket), the few vertices the noding
/// makes in hash maps beside them.
///
/// Why not hash maps for all: they are built on the first crossing, and for a million
/// soundings with a handful of crossing breaklines two million hash inserts cost 0.35 s,
/// half the engine's time on such a survey; the counting sort costs a few milliseconds.
struct PointIndex {
    inputs: BucketGrid,
    at: FastMap<(u64, u64), u32>,
    /// First added vertex of each cell of side `snap`; the others follow through
    /// `next_in_cell` (indexed by vertex id − `n_input`).
    near: FastMap<(i64, i64), u32>,
    next_in_cell: Vec<u32>,
    snap: f64,
    /// Vertices below this id are input points.
    n_input: usize,
}

/// Crossing vertices closer than this many ulps of the largest coordinate to a vertex are
/// that vertex; endpoints this close to a piece lie on it (`near_distance`).
const SNAP_ULPS: f64 = 4.0;

/// Position key; adding 0.0 folds -0.0 into 0.0, which compares equal.
#[inline]
fn position_key(p: [f64; 2]) -> (u64, u64) {
    ((p[0] + 0.0).to_bits(), (p[1] + 0.0).to_bits())
}

impl PointIndex {
    fn new(points: &[[f64; 2]]) -> Self {
        let magnitude = points
            .iter()
            .fold(f64::MIN_POSITIVE, |m, p| m.max(p[0].abs()).max(p[1].abs()));
        PointIndex {
            inputs: BucketGrid::new(points, 0.0),
            at: FastMap::default(),
            near: FastMap::default(),
            next_in_cell: Vec::new(),
            snap: SNAP_ULPS * f64::EPSILON * magnitude,
            n_input: points.len(),
        }
    }

    /// Adds vertex `v` (the next id after the inputs and earlier added ones) at `x`.
    fn register_added(&mut self, v: u32, x: [f64; 2]) {
        debug_assert_eq!(v as usize, self.n_input + self.next_in_cell.len());
        self.at.insert(position_key(x), v);
        let cell = self.cell(x);
        let head = self.near.entry(cell).or_insert(UNSEEN);
        self.next_in_cell.push(*head);
        *head = v;
    }

    fn is_close(&self, p: [f64; 2], x: [f64; 2]) -> bool {
        (p[0] - x[0]).abs() <= self.snap && (p[1] - x[1]).abs() <= self.snap
    }

    fn cell(&self, x: [f64; 2]) -> (i64, i64) {
        (
            (x[0] / self.snap).floor() as i64,
            (x[1] / self.snap).floor() as i64,
        )
    }

    /// The input point exactly at `x` (the lowest id), else the lowest input within
    /// `snap` of it (in both axes); `exact` says which.
    fn input_near(&self, x: [f64; 2], points: &[[f64; 2]]) -> Option<(u32, bool)> {
        let (mut exact, mut close): (Option<u32>, Option<u32>) = (None, None);
        // Twice `snap`: the window's rounded corners still hold every point `is_close`
        // accepts.
        self.inputs.for_each_near(x, 2.0 * self.snap, |i| {
            let p = points[i as usize];
            if p[0] == x[0] && p[1] == x[1] {
                exact = Some(exact.map_or(i, |e| e.min(i)));
            } else if self.is_close(p, x) {
                close = Some(close.map_or(i, |c| c.min(i)));
            }
        });
        match (exact, close) {
            (Some(e), _) => Some((e, true)),
            (None, Some(c)) => Some((c, false)),
            (None, None) => None,
        }
    }

    /// The lowest added vertex within `snap` of `x` (in both axes).
    fn added_near(&self, x: [f64; 2], points: &[[f64; 2]]) -> Option<u32> {
        let (cx, cy) = self.cell(x);
        let mut best: Option<u32> = None;
        for key in (cx - 1..=cx + 1).flat_map(|i| (cy - 1..=cy + 1).map(move |j| (i, j))) {
            let mut v = self.near.get(&key).copied().unwrap_or(UNSEEN);
            while v != UNSEEN {
                if self.is_close(points[v as usize], x) && best.is_none_or(|b| v < b) {
                    best = Some(v);
                }
                v = self.next_in_cell[v as usize - self.n_input];
            }
        }
        best
    }

    /// The vertex at `x`, appended to `out.points` if there is none yet: an input or added
    /// vertex at exactly `x`, else the lowest-numbered vertex within `snap` of it (inputs
    /// are numbered below added ones, and an added vertex never sits where another
    /// vertex is).
    fn vertex_at(&mut self, x: [f64; 2], parents: [u32; 2], out: &mut NodingResult) -> u32 {
        let input = self.input_near(x, &out.points);
        if let Some((v, true)) = input {
            return v;
        }
        if let Some(&v) = self.at.get(&position_key(x)) {
            return v;
        }
        if let Some((v, false)) = input {
            return v;
        }
        if let Some(v) = self.added_near(x, &out.points) {
            return v;
        }
        let v = out.points.len() as u32;
        self.register_added(v, x);
        out.points.push(x);
        out.vertex_parents
            .push([parents[0].min(parents[1]), parents[0].max(parents[1])]);
        v
    }
}

/// Where a vertex cuts a piece: sorted by piece, then by position along it.
#[derive(Clone, Copy)]
struct Cut {
    piece: u32,
    along: f64,
    vertex: u32,
}

/// Position of `x` along piece `a -> b`, relative to `a` (local frame); monotone in the
/// parameter, which is all the chain order needs.
fn along(points: &[[f64; 2]], piece: &Piece, x: [f64; 2]) -> f64 {
    let (a, b) = endpoints(points, piece);
    (x[0] - a[0]) * (b[0] - a[0]) + (x[1] - a[1]) * (b[1] - a[1])
}

/// Position of `x`, lying exactly on piece `a -> b`, along it: the coordinate on the dominant
/// axis, negated if it decreases from `a` to `b`. Exact, unlike [`along`], so vertices a few
/// ulps apart on the same line are never put in the wrong order.
fn along_exactly(points: &[[f64; 2]], piece: &Piece, x: [f64; 2]) -> f64 {
    let (a, b) = endpoints(points, piece);
    let k = dominant_axis(a, b);
    if b[k] > a[k] {
        x[k]
    } else {
        -x[k]
    }
}

/// Splits each touched piece at the vertices lying in it, then keeps once the pieces that
/// overlapping segments now share (counted in `out.overlaps`). Makes no vertex.
///
/// Untouched pieces keep their dirty flag (their pairs with the new pieces, and the pairs
/// this round's scan tested before the split, still need the crossing test), and the split
/// ones are dirty. Afterwards no endpoint lies inside a piece: a piece's interior is part of
/// its parent's, whose pairs were all tested if either side was dirty (and earlier, when
/// both were clean), and every endpoint is an old one.
fn split_at_touches(
    out: &mut NodingResult,
    pieces: &[Piece],
    touches: &[(u32, u32)],
) -> Vec<Piece> {
    let cuts = touches
        .iter()
        .map(|&(piece, vertex)| Cut {
            piece,
            along: along_exactly(
                &out.points,
                &pieces[piece as usize],
                out.points[vertex as usize],
            ),
            vertex,
        })
        .collect();
    let (next, merged) = split_pieces(pieces, cuts, |p| p.dirty);
    out.overlaps += merged;
    next
}

/// Places a vertex at every crossing and splits each crossed piece into a chain; the new
/// pieces are dirty, the untouched ones clean. Crossings are visited in sorted order so
/// vertex numbering is deterministic.
fn split_at_crossings(
    out: &mut NodingResult,
    index: &mut PointIndex,
    pieces: &[Piece],
    crossings: &[(u32, u32)],
) -> Vec<Piece> {
    let mut cuts = Vec::with_capacity(2 * crossings.len());
    for &(i, j) in crossings {
        let (pi, pj) = (&pieces[i as usize], &pieces[j as usize]);
        let ((p, q), (r, s)) = (endpoints(&out.points, pi), endpoints(&out.points, pj));
        let x = crossing_point(p, q, r, s);
        // A crossing that rounds onto (within a few ulps of) an end of either piece is that
        // end: the other piece is then cut at it like at a T-junction. A new vertex there
        // would sit just past the end and make the chain step backwards.
        let near_end = [(pi.a, p), (pi.b, q), (pj.a, r), (pj.b, s)]
            .into_iter()
            .find(|&(_, e)| index.is_close(e, x))
            .map(|(v, _)| v);
        out.crossings_at_ends += usize::from(near_end.is_some());
        let vertex = near_end.unwrap_or_else(|| {
            let v = index.vertex_at(x, [pi.parent, pj.parent], out);
            // Snapped onto an input point that ends neither piece (a third segment's end,
            // or a lone point): noded there without a new vertex, like at an end.
            out.crossings_at_ends += usize::from((v as usize) < index.n_input);
            v
        });
        for (k, piece) in [(i, pi), (j, pj)] {
            if piece.a == vertex || piece.b == vertex {
                continue;
            }
            let along = along(&out.points, piece, x);
            cuts.push(Cut {
                piece: k,
                along,
                vertex,
            });
        }
    }
    // Two pieces cut at the same rounded vertex can coincide on one side of it.
    let (next, merged) = split_pieces(pieces, cuts, |_| false);
    out.overlaps += merged;
    next
}

/// Replaces each piece with cuts by its chain of pieces (dirty) and keeps the others with
/// `keep_dirty(piece)`; then sorts and merges, returning the pieces and how many merged away.
fn split_pieces(
    pieces: &[Piece],
    mut cuts: Vec<Cut>,
    keep_dirty: impl Fn(&Piece) -> bool,
) -> (Vec<Piece>, usize) {
    cuts.sort_unstable_by(|c, d| {
        (c.piece.cmp(&d.piece))
            .then(c.along.total_cmp(&d.along))
            .then(c.vertex.cmp(&d.vertex))
    });
    let mut next = Vec::with_capacity(pieces.len() + cuts.len());
    let mut rest = &cuts[..];
    for (k, piece) in pieces.iter().enumerate() {
        let n = rest.iter().take_while(|c| c.piece == k as u32).count();
        let (mine, later) = rest.split_at(n);
        rest = later;
        if mine.is_empty() {
            next.push(Piece {
                dirty: keep_dirty(piece),
                ..*piece
            });
        } else {
            push_chain(piece, mine, &mut next);
        }
    }
    let merged = sort_and_merge(&mut next);
    (next, merged)
}

/// Emits `a -> cut vertices -> b` as pieces. A rounded crossing can land exactly on an
/// endpoint of the piece (or repeat a vertex): those cuts would make zero-length pieces.
fn push_chain(piece: &Piece, cuts: &[Cut], next: &mut Vec<Piece>) {
    let mut from = piece.a;
    for v in cuts.iter().map(|c| c.vertex) {
        if v != from && v != piece.a && v != piece.b {
            next.push(Piece::new(from, v, piece.parent, true));
            from = v;
        }
    }
    next.push(Piece::new(from, piece.b, piece.parent, true));
}

/// A uniform grid of square cells over the pieces, each piece registered in the cells it
/// passes through (not its whole bounding box, so a long diagonal costs cells in proportion
/// to its length). Two segments that cross share the cell of the crossing.
struct SegmentGrid {
    origin: [f64; 2],
    cell: f64,
    nx: usize,
    ny: usize,
    /// Slack on every cell range, larger than the rounding of the cell computations, so
    /// registration is conservative.
    pad: f64,
    start: Vec<u32>,
    members: Vec<u32>,
}

impl SegmentGrid {
    fn build(ends: &[Ends]) -> Self {
        let mut grid = Self::layout(ends);
        let n_cells = grid.nx * grid.ny;
        let mut start = vec![0u32; n_cells + 1];
        for &[p, q] in ends {
            grid.for_each_cell(p, q, |c| start[c + 1] += 1);
        }
        for c in 0..n_cells {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut members = vec![0u32; start[n_cells] as usize];
        for (k, &[p, q]) in ends.iter().enumerate() {
            grid.for_each_cell(p, q, |c| {
                members[fill[c] as usize] = k as u32;
                fill[c] += 1;
            });
        }
        grid.start = start;
        grid.members = members;
        grid
    }

    /// Cell size from the mean piece length (a typical piece touches a few cells), enlarged
    /// when that would give far more cells than pieces (a few short segments far apart).
    fn layout(ends: &[Ends]) -> Self {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        let mut total_length = 0.0;
        for &[p, q] in ends {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]).min(q[k]);
                hi[k] = hi[k].max(p[k]).max(q[k]);
            }
            total_length += ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt();
        }
        let (w, h) = (hi[0] - lo[0], hi[1] - lo[1]);
        let max_cells = (2 * ends.len()).max(16) as f64;
        let mean = total_length / ends.len() as f64;
        let mut cell = mean
            .max((w * h / max_cells).sqrt())
            .max((w + h) / max_cells);
        if !(cell.is_finite() && cell > 0.0) {
            cell = 1.0; // all pieces degenerate; any size works
        }
        let magnitude = lo.iter().chain(&hi).fold(0.0f64, |m, c| m.max(c.abs()));
        SegmentGrid {
            origin: lo,
            cell,
            nx: (w / cell) as usize + 1,
            ny: (h / cell) as usize + 1,
            pad: 1e-9 * cell + 64.0 * f64::EPSILON * magnitude,
            start: Vec::new(),
            members: Vec::new(),
        }
    }

    #[inline]
    fn members(&self, cell: usize) -> &[u32] {
        &self.members[self.start[cell] as usize..self.start[cell + 1] as usize]
    }

    /// Cell index along one axis; monotone in `x`, clamped to the grid. Truncation is floor
    /// here because negative values (only ever `-pad` below the origin) clamp to 0 anyway.
    #[inline]
    fn slot(&self, x: f64, axis: usize, n: usize) -> usize {
        let s = (x - self.origin[axis]) / self.cell;
        (s.max(0.0) as usize).min(n - 1)
    }

    /// Calls `f` for every cell the segment `pq` passes through (padded): column by column,
    /// the rows spanned by the segment over that column's x-range.
    fn for_each_cell(&self, p: [f64; 2], q: [f64; 2], mut f: impl FnMut(usize)) {
        let (p, q) = if p[0] <= q[0] { (p, q) } else { (q, p) };
        let (y_lo, y_hi) = (p[1].min(q[1]), p[1].max(q[1]));
        let col_lo = self.slot(p[0] - self.pad, 0, self.nx);
        let col_hi = self.slot(q[0] + self.pad, 0, self.nx);
        for col in col_lo..=col_hi {
            let (mut a, mut b) = (y_lo, y_hi);
            if col_lo != col_hi && q[0] > p[0] {
                let left = self.origin[0] + col as f64 * self.cell - self.pad;
                let right = left + self.cell + 2.0 * self.pad;
                let y_at =
                    |x: f64| p[1] + (x.clamp(p[0], q[0]) - p[0]) * (q[1] - p[1]) / (q[0] - p[0]);
                let (ya, yb) = (y_at(left), y_at(right));
                a = ya.min(yb).max(y_lo);
                b = ya.max(yb).min(y_hi);
            }
            let row_lo = self.slot(a - self.pad, 1, self.ny);
            let row_hi = self.slot(b + self.pad, 1, self.ny);
            for row in row_lo..=row_hi {
                f(row * self.nx + col);
            }
        }
    }
}

#[cfg(test)]
mod test {
    use super::*;
    use proptest::prelude::*;

    /// Do the open segments `pq` and `rs` cross at a single point interior to both? Written
    /// apart from `record_contact`, from the definition.
    fn properly_cross(p: [f64; 2], q: [f64; 2], r: [f64; 2], s: [f64; 2]) -> bool {
        opposite(orient2d(p, q, r), orient2d(p, q, s))
            && opposite(orient2d(r, s, p), orient2d(r, s, q))
    }

    /// Is `x` exactly on the segment `pq`, strictly between its ends? By dot products from
    /// both ends: for `x` on the line, `x - p` is a multiple of `q - p`, so both terms of each
    /// product have its sign and rounding cannot flip it.
    fn inside(p: [f64; 2], q: [f64; 2], x: [f64; 2]) -> bool {
        let dot = |o: [f64; 2], e: [f64; 2]| {
            (x[0] - o[0]) * (e[0] - o[0]) + (x[1] - o[1]) * (e[1] - o[1])
        };
        orient2d(p, q, x) == 0.0 && dot(p, q) > 0.0 && dot(q, p) > 0.0
    }

    /// Pairs among `segments` satisfying `test`, by testing every pair.
    fn brute_force_pairs(
        points: &[[f64; 2]],
        segments: &[[u32; 2]],
        test: impl Fn([f64; 2], [f64; 2], [f64; 2], [f64; 2]) -> bool,
    ) -> usize {
        let at = |s: [u32; 2]| (points[s[0] as usize], points[s[1] as usize]);
        let mut n = 0;
        for (k, &s) in segments.iter().enumerate() {
            for &t in &segments[k + 1..] {
                let ((p, q), (r, s)) = (at(s), at(t));
                n += usize::from(test(p, q, r, s));
            }
        }
        n
    }

    /// Proper crossings among `segments`.
    fn brute_force_crossings(points: &[[f64; 2]], segments: &[[u32; 2]]) -> usize {
        brute_force_pairs(points, segments, properly_cross)
    }

    /// Pairs of `segments` where an endpoint of one lies in the open interior of the other.
    fn brute_force_touches(points: &[[f64; 2]], segments: &[[u32; 2]]) -> usize {
        brute_force_pairs(points, segments, |p, q, r, s| {
            inside(p, q, r) || inside(p, q, s) || inside(r, s, p) || inside(r, s, q)
        })
    }

    /// Pairs of `segments` that are collinear and share a stretch of positive length.
    fn brute_force_overlaps(points: &[[f64; 2]], segments: &[[u32; 2]]) -> usize {
        brute_force_pairs(points, segments, |p, q, r, s| {
            let collinear = orient2d(p, q, r) == 0.0 && orient2d(p, q, s) == 0.0;
            // Along the dominant axis of pq, the two intervals overlap with positive length.
            let k = dominant_axis(p, q);
            let (lo, hi) = (
                p[k].min(q[k]).max(r[k].min(s[k])),
                p[k].max(q[k]).min(r[k].max(s[k])),
            );
            collinear && lo < hi
        })
    }

    /// The documented shape of a result, plus "no proper crossing left".
    fn assert_well_formed(points: &[[f64; 2]], r: &NodingResult) {
        assert_eq!(r.points.len(), points.len() + r.crossings);
        let same_bits = |p: &[f64; 2], q: &[f64; 2]| p.map(f64::to_bits) == q.map(f64::to_bits);
        assert!(points.iter().zip(&r.points).all(|(p, q)| same_bits(p, q)));
        assert!(r.segments.iter().all(|s| s[0] < s[1]));
        assert!(
            r.segments.windows(2).all(|w| w[0] < w[1]),
            "sorted, no duplicates"
        );
        assert_eq!(r.parent.len(), r.segments.len());
        assert_eq!(r.vertex_parents.len(), r.crossings);
        assert!(r.vertex_parents.iter().all(|p| p[0] <= p[1]));
        assert_eq!(r.unresolved, 0);
        assert_eq!(brute_force_crossings(&r.points, &r.segments), 0);
        assert_eq!(brute_force_touches(&r.points, &r.segments), 0);
    }

    /// Each noded piece lies on its parent segment, up to the rounding of crossing vertices.
    fn assert_pieces_on_parents(r: &NodingResult, input: &[[u32; 2]]) {
        for (s, &parent) in r.segments.iter().zip(&r.parent) {
            let [i, j] = input[parent as usize];
            let (p, q) = (r.points[i as usize], r.points[j as usize]);
            let len = (q[0] - p[0]).hypot(q[1] - p[1]);
            for &v in s {
                let x = r.points[v as usize];
                let off = ((q[0] - p[0]) * (x[1] - p[1]) - (q[1] - p[1]) * (x[0] - p[0])) / len;
                let scale = p.iter().chain(&q).fold(1.0f64, |m, c| m.max(c.abs()));
                assert!(
                    off.abs() <= 1e-9 * scale,
                    "vertex {v} is {off} off segment {parent}"
                );
            }
        }
    }

    #[test]
    fn two_crossing_segments_make_one_vertex_and_four_pieces() {
        let points = [[0.0, 0.0], [2.0, 2.0], [0.0, 2.0], [2.0, 0.0]];
        let r = node_segments(&points, &[[0, 1], [2, 3]]);
        assert_well_formed(&points, &r);
        assert_eq!(r.crossings, 1);
        assert_eq!(r.points[4], [1.0, 1.0]);
        assert_eq!(r.segments, vec![[0, 4], [1, 4], [2, 4], [3, 4]]);
        assert_eq!(r.parent, vec![0, 0, 1, 1]);
        assert_eq!(r.vertex_parents, vec![[0, 1]]);
    }

    #[test]
    fn three_segments_through_an_unrepresentable_point_share_one_vertex() {
        // All three cross exactly at (1/3, 1/3), which no f64 holds; each pair rounds the
        // crossing a little differently, and the snap must make them one vertex.
        let points = [
            [-1.0, -1.0],
            [2.0, 2.0],
            [1.0, 0.0],
            [-1.0, 1.0],
            [0.0, 1.0],
            [1.0, -1.0],
        ];
        let r = node_segments(&points, &[[0, 1], [2, 3], [4, 5]]);
        assert_eq!(
            r.points.len(),
            points.len() + 1,
            "{:?}",
            &r.points[points.len()..]
        );
        assert_eq!(r.segments.len(), 6);
        let x = r.points[6];
        assert!((x[0] - 1.0 / 3.0).abs() < 1e-15 && (x[1] - 1.0 / 3.0).abs() < 1e-15);
    }

    #[test]
    fn an_end_one_ulp_off_a_horizontal_segment_is_a_near_touch() {
        // Point 2 is the next float above the segment 0-1, at UTM magnitude; 2-3 leaves it
        // upwards. Exactly, 2 is off 0-1; within rounding it is on it, so 0-1 is split.
        let y = 5_000_000.0f64;
        let points = [
            [500_000.0, y],
            [500_010.0, y],
            [500_004.0, f64::from_bits(y.to_bits() + 1)],
            [500_004.0, y + 5.0],
        ];
        let r = node_segments(&points, &[[0, 1], [2, 3]]);
        assert_eq!(r.touches, 1, "{r:?}");
        assert_eq!(r.segments, vec![[0, 2], [1, 2], [2, 3]]);
        // Ten ulps off is not a touch: 0-1 stays whole.
        let mut far = points;
        far[2][1] = f64::from_bits(y.to_bits() + 10);
        let r = node_segments(&far, &[[0, 1], [2, 3]]);
        assert_eq!((r.touches, r.segments.len()), (0, 2), "{r:?}");
    }

    #[test]
    fn crossing_next_to_a_third_segments_end_snaps_onto_that_input_point() {
        // Regression (hypothesis, random profile): on the lattice of multiples of 100/9,
        // 0-1 and 2-3 both pass through (3, 4) * 100/9, where 4-5 ends. In floats point 4
        // lies a few ulps off both lines, so 0-1 and 2-3 cross properly and their crossing
        // rounded to one ulp from point 4, which ends neither piece: it became a new vertex
        // there, and the chain along 0-1 stepped one ulp backwards between the two. (Later
        // snapped onto point 4 as a crossing at an end; now point 4 is a near touch of
        // both lines and they are split there before any crossing is computed.)
        let k = |i: f64, j: f64| [i * (100.0 / 9.0), j * (100.0 / 9.0)];
        let points = [
            k(5.0, 0.0),
            k(1.0, 8.0),
            k(2.0, 3.0),
            k(4.0, 5.0),
            k(3.0, 4.0),
            k(4.0, 3.0),
        ];
        let segments = [[0, 1], [2, 3], [4, 5]];
        let r = node_segments(&points, &segments);
        assert_well_formed(&points, &r);
        assert_pieces_on_parents(&r, &segments);
        assert_eq!(r.points.len(), points.len(), "{:?}", &r.points[6..]);
        assert_eq!((r.crossings_at_ends, r.touches), (0, 2), "{r:?}");
        assert_eq!(r.segments, vec![[0, 4], [1, 4], [2, 4], [3, 4], [4, 5]]);
        for seed in 1..6 {
            let again = node_segments(&points, &permuted(&segments, seed));
            assert_eq!(again.points, r.points, "seed {seed}");
            assert_eq!(again.segments, r.segments, "seed {seed}");
        }
    }

    #[test]
    fn crossing_rounding_next_to_an_end_snaps_to_it() {
        // Lattice points scaled by 100/9: (3, 6)·c ends segment A and lies, up to rounding,
        // on segment B, so the computed crossing falls an ulp from that end.
        let c = 100.0 / 9.0;
        let points = [
            [6.0 * c, 9.0 * c],
            [3.0 * c, 6.0 * c],
            [0.0, 9.0 * c],
            [5.0 * c, 4.0 * c],
        ];
        let r = node_segments(&points, &[[0, 1], [2, 3]]);
        assert_eq!(
            r.points.len(),
            points.len(),
            "no new vertex: {:?}",
            &r.points[4..]
        );
        assert!(
            r.segments.contains(&[1, 2]) && r.segments.contains(&[1, 3]),
            "{:?}",
            r.segments
        );
    }

    #[test]
    fn crossing_on_an_existing_point_reuses_it() {
        let points = [[0.0, 0.0], [2.0, 2.0], [0.0, 2.0], [2.0, 0.0], [1.0, 1.0]];
        let r = node_segments(&points, &[[0, 1], [2, 3]]);
        assert_well_formed(&points, &r);
        assert_eq!(r.crossings, 0);
        assert_eq!(r.segments, vec![[0, 4], [1, 4], [2, 4], [3, 4]]);
    }

    #[test]
    fn shared_endpoints_are_left_alone_and_touches_split() {
        let points = [
            [0.0, 0.0],
            [4.0, 0.0],
            [2.0, 0.0],
            [2.0, 3.0],
            [1.0, 0.0],
            [6.0, 0.0],
            [0.0, 5.0],
        ];
        // Shared endpoint (0), T-junction (2 on 0-1), collinear overlap (4-5 over 0-1, with 2
        // inside both).
        let segments = [[0, 1], [2, 3], [4, 5], [0, 6]];
        let r = node_segments(&points, &segments);
        assert_well_formed(&points, &r);
        assert_eq!((r.crossings, r.overlaps), (0, 2));
        assert_eq!(
            r.segments,
            vec![[0, 4], [0, 6], [1, 2], [1, 5], [2, 3], [2, 4]]
        );
        assert_eq!(r.parent, vec![0, 3, 0, 2, 1, 0]);
    }

    #[test]
    fn t_junction_splits_without_a_new_vertex() {
        let points = [[0.0, 0.0], [2.0, 0.0], [1.0, 0.0], [1.0, 1.0]];
        let r = node_segments(&points, &[[0, 1], [2, 3]]);
        assert_well_formed(&points, &r);
        assert_eq!(r.points, points);
        assert_eq!((r.crossings, r.overlaps), (0, 0));
        assert_eq!(r.segments, vec![[0, 2], [1, 2], [2, 3]]);
        assert_eq!(r.parent, vec![0, 0, 1]);
    }

    #[test]
    fn partial_overlap_keeps_the_shared_stretch_once() {
        let points = [[0.0, 0.0], [2.0, 0.0], [1.0, 0.0], [3.0, 0.0]];
        let r = node_segments(&points, &[[0, 1], [2, 3]]);
        assert_well_formed(&points, &r);
        assert_eq!((r.crossings, r.overlaps, r.duplicate_segments), (0, 1, 0));
        // (0,0)-(1,0), (1,0)-(2,0), (2,0)-(3,0).
        assert_eq!(r.segments, vec![[0, 2], [1, 2], [1, 3]]);
        assert_eq!(
            r.parent,
            vec![0, 0, 1],
            "shared stretch from the lower segment"
        );
        // The same with the roles of the two segments exchanged.
        let r = node_segments(&points, &[[3, 2], [1, 0]]);
        assert_eq!(r.segments, vec![[0, 2], [1, 2], [1, 3]]);
        assert_eq!(r.parent, vec![1, 0, 0]);
    }

    #[test]
    fn contained_segment_is_absorbed() {
        let points = [[0.0, 0.0], [4.0, 0.0], [1.0, 0.0], [2.0, 0.0]];
        let r = node_segments(&points, &[[0, 1], [2, 3]]);
        assert_well_formed(&points, &r);
        assert_eq!((r.crossings, r.overlaps), (0, 1));
        assert_eq!(r.segments, vec![[0, 2], [1, 3], [2, 3]]);
        assert_eq!(r.parent, vec![0, 0, 0]);
        // Containment along a slanted line, and a segment given twice besides.
        let points = [[0.0, 0.0], [8.0, 4.0], [2.0, 1.0], [6.0, 3.0]];
        let r = node_segments(&points, &[[2, 3], [0, 1], [3, 2]]);
        assert_well_formed(&points, &r);
        assert_eq!((r.overlaps, r.duplicate_segments), (1, 1));
        assert_eq!(r.segments, vec![[0, 2], [1, 3], [2, 3]]);
        assert_eq!(r.parent, vec![1, 1, 0]);
    }

    /// Points `k -> (k % 15, k / 15)` of a 15 x 15 integer grid.
    fn integer_grid() -> Vec<[f64; 2]> {
        (0..15 * 15)
            .map(|k| [(k % 15) as f64, (k / 15) as f64])
            .collect()
    }

    #[test]
    fn crossing_an_overlap_makes_one_vertex() {
        let points = integer_grid();
        let at = |x: u32, y: u32| y * 15 + x;
        // A = (3,14)-(14,3) and B = (10,7)-(14,3) overlap on (10,7)-(14,3); C = (11,4)-(13,7)
        // crosses there at (11.8, 5.2), which rounds off the line x + y = 17.
        let segments = [
            [at(3, 14), at(14, 3)],
            [at(10, 7), at(14, 3)],
            [at(11, 4), at(13, 7)],
        ];
        let r = node_segments(&points, &segments);
        assert_well_formed(&points, &r);
        assert_eq!((r.crossings, r.overlaps), (1, 1));
        assert_eq!(r.segments.len(), 5);
        assert_eq!(brute_force_overlaps(&r.points, &r.segments), 0);
        assert_pieces_on_parents(&r, &segments);
    }

    #[test]
    fn overlaps_crossed_on_an_integer_grid_regression() {
        let points = integer_grid();
        let segments: Vec<[u32; 2]> = vec![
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
        let r = node_segments(&points, &segments);
        assert_well_formed(&points, &r);
        assert!(r.overlaps >= 1, "{r:?}");
        assert_eq!(brute_force_overlaps(&r.points, &r.segments), 0);
        assert_eq!(brute_force_crossings(&r.points, &r.segments), 0);
        assert_pieces_on_parents(&r, &segments);
        for seed in 1..6 {
            let again = node_segments(&points, &permuted(&segments, seed));
            assert_eq!(again.points, r.points, "seed {seed}");
            assert_eq!(again.segments, r.segments, "seed {seed}");
        }
    }

    #[test]
    fn zero_length_and_repeated_segments_are_dropped() {
        let points = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
        let r = node_segments(&points, &[[1, 2], [0, 0], [0, 1], [2, 1], [1, 0], [1, 2]]);
        assert_eq!((r.zero_length, r.duplicate_segments), (1, 3));
        assert_eq!(r.segments, vec![[0, 1], [1, 2]]);
        assert_eq!(r.parent, vec![2, 0], "lowest input index of each pair");
    }

    /// `n` horizontal and `n` vertical lines through the square [0, n]^2, offset by `o`.
    fn line_grid(n: usize, o: [f64; 2]) -> (Vec<[f64; 2]>, Vec<[u32; 2]>) {
        let mut points = Vec::new();
        let mut segments = Vec::new();
        for k in 0..n {
            let c = k as f64 + 0.5;
            for [p, q] in [[[0.0, c], [n as f64, c]], [[c, 0.0], [c, n as f64]]] {
                segments.push([points.len() as u32, points.len() as u32 + 1]);
                points.push([o[0] + p[0], o[1] + p[1]]);
                points.push([o[0] + q[0], o[1] + q[1]]);
            }
        }
        (points, segments)
    }

    #[test]
    fn ten_by_ten_lines_cross_a_hundred_times() {
        let (points, segments) = line_grid(10, [0.0, 0.0]);
        let r = node_segments(&points, &segments);
        assert_well_formed(&points, &r);
        assert_eq!(r.crossings, 100);
        assert_eq!(r.segments.len(), 20 * 11);
        assert_pieces_on_parents(&r, &segments);
        // Crossings of grid lines at half-integers are exact.
        let mut made: Vec<[f64; 2]> = r.points[points.len()..].to_vec();
        made.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
        let expected: Vec<[f64; 2]> = (0..10)
            .flat_map(|x| (0..10).map(move |y| [x as f64 + 0.5, y as f64 + 0.5]))
            .collect();
        assert_eq!(made, expected);
    }

    #[test]
    fn utm_sized_crossings_are_accurate() {
        let o = [512_345.678, 5_123_456.789];
        let (points, segments) = line_grid(10, o);
        let r = node_segments(&points, &segments);
        assert_well_formed(&points, &r);
        assert_eq!(r.crossings, 100);
        // A slanted pair at millimetre scale: the crossing is where the lines meet, to the
        // rounding of the coordinates (about 1e-9 at this magnitude).
        let mm = 0.001;
        let points = [
            [o[0], o[1]],
            [o[0] + 3.0 * mm, o[1] + 1.0 * mm],
            [o[0] + 1.0 * mm, o[1] + 2.0 * mm],
            [o[0] + 2.0 * mm, o[1] - 1.0 * mm],
        ];
        let r = node_segments(&points, &[[0, 1], [2, 3]]);
        assert_well_formed(&points, &r);
        let x = r.points[4];
        assert_pieces_on_parents(&r, &[[0, 1], [2, 3]]);
        // Exact crossing in the local frame: t = 5/10 along 0 -> 1 => (1.5 mm, 0.5 mm).
        let expected = [o[0] + 1.5 * mm, o[1] + 0.5 * mm];
        assert!(
            (x[0] - expected[0]).abs() < 4e-9 && (x[1] - expected[1]).abs() < 4e-9,
            "{x:?}"
        );
    }

    /// `n` lines through nearly the same point, every pair crossing near it.
    fn star(n: usize, centre: [f64; 2], radius: f64) -> (Vec<[f64; 2]>, Vec<[u32; 2]>) {
        let mut points = Vec::new();
        let mut segments = Vec::new();
        for k in 0..n {
            let angle = std::f64::consts::PI * (k as f64 + 0.1) / n as f64;
            let (dx, dy) = (radius * angle.cos(), radius * angle.sin());
            // Offsetting each line by its own tiny amount makes the crossings distinct.
            let wobble = 1e-12 * radius * (k as f64);
            segments.push([points.len() as u32, points.len() as u32 + 1]);
            points.push([centre[0] - dx + wobble, centre[1] - dy]);
            points.push([centre[0] + dx + wobble, centre[1] + dy]);
        }
        (points, segments)
    }

    #[test]
    fn star_of_lines_through_nearly_one_point() {
        for (centre, radius) in [([0.3, 0.7], 1.0), ([512_345.678, 5_123_456.789], 100.0)] {
            let (points, segments) = star(40, centre, radius);
            let r = node_segments(&points, &segments);
            assert_well_formed(&points, &r);
            assert!(r.crossings >= 1);
            assert_pieces_on_parents(&r, &segments);
        }
    }

    #[test]
    fn long_segment_across_many_short_ones() {
        // 400 short vertical sticks along the diagonal, all crossed by one long diagonal.
        let mut points = vec![[0.0, 0.0], [400.0, 400.0]];
        let mut segments = vec![[0, 1]];
        for k in 0..400 {
            let x = k as f64 + 0.5;
            segments.push([points.len() as u32, points.len() as u32 + 1]);
            points.extend([[x, x - 0.25], [x, x + 0.25]]);
        }
        let r = node_segments(&points, &segments);
        assert_well_formed(&points, &r);
        assert_eq!(r.crossings, 400);
        let long: Vec<_> = r.parent.iter().filter(|&&p| p == 0).collect();
        assert_eq!(long.len(), 401, "the diagonal is split into a chain");
    }

    /// Deterministic xorshift for test inputs.
    fn rng(mut seed: u64) -> impl FnMut() -> u64 {
        move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        }
    }

    fn permuted(segments: &[[u32; 2]], seed: u64) -> Vec<[u32; 2]> {
        let mut next = rng(seed);
        let mut s: Vec<[u32; 2]> = segments.to_vec();
        for k in (1..s.len()).rev() {
            s.swap(k, (next() % (k as u64 + 1)) as usize);
        }
        s.iter_mut()
            .filter(|_| next().is_multiple_of(2))
            .for_each(|e| e.reverse());
        s
    }

    #[test]
    fn shuffled_and_swapped_input_gives_identical_output() {
        let (points, segments) = star(25, [0.3, 0.7], 1.0);
        let (mut more_points, more_segments) = line_grid(6, [0.1, 0.2]);
        let shift = points.len() as u32;
        let mut all = segments.clone();
        all.extend(more_segments.iter().map(|s| [s[0] + shift, s[1] + shift]));
        let mut pts = points.clone();
        pts.append(&mut more_points);
        let reference = node_segments(&pts, &all);
        for seed in 1..6 {
            let r = node_segments(&pts, &permuted(&all, seed));
            assert_eq!(r.points, reference.points, "seed {seed}");
            assert_eq!(r.segments, reference.segments, "seed {seed}");
            assert_eq!(r.crossings, reference.crossings);
        }
    }

    /// Distinct points (by exact position) from raw coordinates.
    fn distinct(raw: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
        let mut seen = std::collections::HashSet::new();
        raw.into_iter()
            .filter(|p| seen.insert(position_key(*p)))
            .collect()
    }

    fn random_input(
        coord: impl Strategy<Value = f64> + Clone,
    ) -> impl Strategy<Value = (Vec<[f64; 2]>, Vec<[u32; 2]>)> {
        prop::collection::vec([coord.clone(), coord], 2..40)
            .prop_map(distinct)
            .prop_flat_map(|points| {
                let n = points.len() as u32;
                let segment = [0..n, 0..n];
                (Just(points), prop::collection::vec(segment, 1..40))
            })
    }

    proptest! {
        #[test]
        fn random_segments_are_noded_cleanly((points, segments) in random_input(0.0..1.0f64)) {
            let r = node_segments(&points, &segments);
            assert_well_formed(&points, &r);
            assert_pieces_on_parents(&r, &segments);
        }

        #[test]
        fn degenerate_integer_segments_are_noded_cleanly(
            (points, segments) in random_input((0..6i32).prop_map(|v| 512_000.0 + v as f64))
        ) {
            let r = node_segments(&points, &segments);
            assert_well_formed(&points, &r);
            assert_pieces_on_parents(&r, &segments);
            prop_assert_eq!(brute_force_overlaps(&r.points, &r.segments), 0);
        }

        #[test]
        fn integer_result_ignores_segment_order_and_orientation(
            (points, segments) in random_input((0..6i32).prop_map(|v| 512_000.0 + v as f64)),
            seed in 1..u64::MAX
        ) {
            let a = node_segments(&points, &segments);
            let b = node_segments(&points, &permuted(&segments, seed));
            prop_assert_eq!(a.points, b.points);
            prop_assert_eq!(a.segments, b.segments);
            prop_assert_eq!(a.overlaps + a.duplicate_segments, b.overlaps + b.duplicate_segments);
        }

        #[test]
        fn result_ignores_segment_order_and_orientation(
            (points, segments) in random_input(0.0..1.0f64), seed in 1..u64::MAX
        ) {
            let a = node_segments(&points, &segments);
            let b = node_segments(&points, &permuted(&segments, seed));
            prop_assert_eq!(a.points, b.points);
            prop_assert_eq!(a.segments, b.segments);
        }
    }

    /// `side x side` jittered grid points at UTM magnitude and `n` distinct grid edges between
    /// neighbours: nothing crosses, the common case.
    fn crossing_free(side: usize, n: usize) -> (Vec<[f64; 2]>, Vec<[u32; 2]>) {
        let mut next = rng(0x9e37_79b9_7f4a_7c15);
        let mut jitter = || (next() >> 11) as f64 / (1u64 << 53) as f64 * 0.2 - 0.1;
        let points: Vec<[f64; 2]> = (0..side * side)
            .map(|k| {
                [
                    500_000.0 + (k % side) as f64 + jitter(),
                    5_000_000.0 + (k / side) as f64 + jitter(),
                ]
            })
            .collect();
        let mut pick = rng(42);
        let mut segments: Vec<[u32; 2]> = (0..n)
            .map(|_| {
                let k = (pick() % (side * (side - 1)) as u64) as u32;
                let (x, y) = (k % (side as u32 - 1), k / (side as u32 - 1));
                let horizontal = [y * side as u32 + x, y * side as u32 + x + 1];
                let vertical = [x * side as u32 + y, (x + 1) * side as u32 + y];
                if pick().is_multiple_of(2) {
                    horizontal
                } else {
                    vertical
                }
            })
            .collect();
        segments.sort_unstable();
        segments.dedup();
        (points, segments)
    }

    #[test]
    #[ignore = "timing: cargo test --release --lib noding -- --ignored --nocapture"]
    fn timing_150k_segments_without_crossings() {
        let (points, mut segments) = crossing_free(1000, 160_000);
        segments.truncate(150_000);
        let segments = permuted(&segments, 7);
        let start = std::time::Instant::now();
        let r = node_segments(&points, &segments);
        let elapsed = start.elapsed();
        println!(
            "node {} segments among {} points: {elapsed:?}",
            segments.len(),
            points.len()
        );
        assert_eq!((r.crossings, r.segments.len()), (0, segments.len()));
        // Where the time goes.
        let t = std::time::Instant::now();
        let pieces = input_pieces(&segments, &mut NodingResult::default());
        let t_pieces = t.elapsed();
        let ends: Vec<Ends> = pieces
            .iter()
            .map(|p| [points[p.a as usize], points[p.b as usize]])
            .collect();
        let grid = SegmentGrid::build(&ends);
        let t_grid = t.elapsed();
        let cells = (grid.nx * grid.ny, grid.members.len());
        let contacts = find_contacts(&points, &pieces);
        assert!(contacts.crossings.is_empty() && contacts.touches.is_empty());
        let t_all = t.elapsed();
        println!("  pieces {t_pieces:?}, +grid {t_grid:?}, pieces+detection {t_all:?}, (cells, entries) {cells:?}");
    }

    #[test]
    #[ignore = "timing: cargo test --release --lib noding -- --ignored --nocapture"]
    fn timing_crossing_grid() {
        let (points, segments) = line_grid(300, [500_000.0, 5_000_000.0]);
        let start = std::time::Instant::now();
        let r = node_segments(&points, &segments);
        println!("node {}x{} line grid: {:?}", 300, 300, start.elapsed());
        assert_eq!(r.crossings, 90_000);
    }
    #[test]
    #[ignore = "stress: cargo test --release --lib noding -- --ignored --nocapture"]
    fn stress_dense_random_and_exact_stars() {
        let mut next = rng(12345);
        let mut unit = || (next() >> 11) as f64 / (1u64 << 53) as f64;
        let o = [512_345.678, 5_123_456.789];
        let points: Vec<[f64; 2]> = (0..800)
            .map(|_| [o[0] + 100.0 * unit(), o[1] + 100.0 * unit()])
            .collect();
        let segments: Vec<[u32; 2]> = (0..400).map(|k| [2 * k, 2 * k + 1]).collect();
        let r = node_segments(&points, &segments);
        println!(
            "random: {} crossings, {} pieces",
            r.crossings,
            r.segments.len()
        );
        assert_well_formed(&points, &r);
        // Lines all through (0.5, 0.5) exactly (endpoints symmetric about it).
        for n in [50, 200] {
            let mut points = Vec::new();
            for k in 0..n {
                let a = std::f64::consts::PI * (k as f64 + 0.37) / n as f64;
                let d = [0.25 * a.cos(), 0.25 * a.sin()];
                points.push([0.5 - d[0], 0.5 - d[1]]);
                points.push([0.5 + d[0], 0.5 + d[1]]);
            }
            let segments: Vec<[u32; 2]> = (0..n as u32).map(|k| [2 * k, 2 * k + 1]).collect();
            let r = node_segments(&points, &segments);
            println!(
                "exact star {n}: {} crossings, {} pieces, unresolved {}",
                r.crossings,
                r.segments.len(),
                r.unresolved
            );
            assert_well_formed(&points, &r);
        }
    }
}
