//! Noding of constraint segments by snap rounding to vertices.
//!
//! Afterwards the constraint set is a set of *pieces* (the units refinement embeds) such
//! that, with ρ the snap distance of the call (`precision.rs`):
//!
//! 1. no two pieces cross or overlap: they meet at shared ends only;
//! 2. no vertex lies within ρ of the open interior of a piece it does not end (the
//!    piece's *tube*: points at distance ≤ ρ from its line whose projection falls strictly
//!    between its ends);
//! 3. every input segment is a chain of pieces from one end to the other, through every
//!    input point lying exactly on it, each chain vertex within a few ρ of the segment.
//!
//! Two steps are repeated until nothing changes (iterated snap rounding, with hot pixels
//! centred on vertices rather than on a grid, because input points must stay
//! bit-identical):
//!
//! * **snap**: each new piece is split at every vertex in its tube, in order along it
//!   (this is how T-junctions, collinear overlaps, segments through points, and points an
//!   ulp off a segment are all handled: one rule);
//! * **cross**: pieces that still cross properly get a vertex at the crossing, rounded to
//!   double, or the vertex already within ρ of it; both are split there, and so is every
//!   other piece whose tube the new vertex falls in.
//!
//! A split bends a piece by less than ρ at the new vertex, so the new pieces are tested
//! again; in practice one or two rounds settle. Should rounding keep creating crossings,
//! noding stops after `MAX_ROUNDS` with an error naming a segment, never with a crossing
//! left in place.
//!
//! Candidates come from grids: vertices in buckets (`BucketGrid`), pieces in the cells they
//! pass through (`SegmentGrid`), so the common case of no contact costs a few linear
//! passes and a sort.

use crate::buckets::BucketGrid;
use crate::hash::{FastMap, FastSet};
use crate::mesh::EMPTY;
use crate::precision::Precision;
use crate::predicates::orient2d;
use crate::vector::{add, distance, dot, scale, sub};

/// Rounds of snapping and crossing before noding gives up.
const MAX_ROUNDS: usize = 64;

/// Marks "not yet seen" in the per-round pair stamps.
const UNSEEN: u32 = u32::MAX;

/// Segments split into the pieces refinement embeds (its *units*).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Units {
    /// [lower id, higher id] of each unit, sorted, no repeats.
    pub ends: Vec<[u32; 2]>,
    /// The given segment each unit came from (the lowest, when several gave it).
    pub owner: Vec<u32>,
    /// Vertices found in the tube of a segment or piece (and split at).
    pub on_vertices: usize,
    /// Pieces dropped because another segment already gave them (overlaps, repeats).
    pub merged: usize,
}

/// The chain of vertices each given segment became, from its first end to its second.
/// Only segments that were split are listed; the others are their own chain.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Chains {
    /// Given segments that were split, increasing.
    pub segments: Vec<u32>,
    /// Where each listed segment's vertices start in `vertices` (one more entry).
    pub start: Vec<u32>,
    pub vertices: Vec<u32>,
}

impl Chains {
    /// The chain of listed segment number `k` (not segment id `k`).
    pub fn chain(&self, k: usize) -> &[u32] {
        &self.vertices[self.start[k] as usize..self.start[k + 1] as usize]
    }
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct Noded {
    /// The given points followed by the crossing vertices (given rows bit-identical).
    pub points: Vec<[f64; 2]>,
    pub units: Units,
    /// The chains of the given segments that were split.
    pub chains: Chains,
    /// For each crossing vertex (index `>= given points`), the two given segments whose
    /// pieces crossed there (lower first).
    pub vertex_parents: Vec<[u32; 2]>,
    /// Crossing vertices created.
    pub crossings: usize,
    /// Proper crossings that fell within ρ of an existing vertex and were noded there.
    pub crossings_at_vertices: usize,
    /// Given segments dropped because both ends are the same index.
    pub zero_length: usize,
    /// Given segments dropped because the same pair was given already.
    pub duplicate_segments: usize,
}

/// Noding did not settle: rounding kept making new crossings near this given segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Unresolved {
    pub segment: u32,
}

/// Nodes `segments` (index pairs into `points`, whose duplicates must be merged already)
/// at the snap distance of `precision`; see the module documentation.
pub fn node(
    points: Vec<[f64; 2]>,
    segments: &[[u32; 2]],
    precision: Precision,
) -> Result<Noded, Unresolved> {
    let rho = precision.snap();
    let mut out = Noded {
        points,
        ..Default::default()
    };
    let mut groups = Groups::default();
    let mut pieces = given_pieces(segments, &mut out, &mut groups);
    let n_given = out.points.len();
    let given_grid = BucketGrid::new(&out.points, 0.0);
    let mut snapped = 0;
    let mut representatives: FastMap<u32, u32> = FastMap::default();
    let required: Vec<(u32, f64, u32)>;
    // The given segments themselves first: a point exactly on one must be on its chain,
    // whatever routing does to the segment's ends below.
    {
        let no_added = BucketGrid::new(&[], 0.0);
        let vertices = Vertices {
            points: &out.points,
            given: &given_grid,
            added: &no_added,
            n_given,
        };
        let cuts = snap_cuts(&vertices, &mut pieces, rho, Some(&mut representatives));
        snapped += cuts.len();
        required = points_on_segments(&out.points, &pieces, &cuts, &groups);
        pieces = split_pieces(&out.points, &pieces, cuts, &mut groups, |p| p.dirty);
    }
    // A point a chain must pass through stays where it is.
    for &(_, _, w) in &required {
        representatives.remove(&w);
    }
    pieces = route_through_representatives(segments, &pieces, &representatives, &mut groups);
    for round in 0..=MAX_ROUNDS {
        let added_grid = BucketGrid::new(&out.points[n_given..], 0.0);
        let vertices = Vertices {
            points: &out.points,
            given: &given_grid,
            added: &added_grid,
            n_given,
        };
        // Snap until no piece has a vertex in its tube; each pass splits, so it ends.
        let mut settled = false;
        for _ in 0..MAX_ROUNDS {
            let cuts = snap_cuts(&vertices, &mut pieces, rho, None);
            if cuts.is_empty() {
                settled = true;
                break;
            }
            snapped += cuts.len();
            pieces = split_pieces(&out.points, &pieces, cuts, &mut groups, |p| p.dirty);
        }
        if !settled {
            let dirty = pieces.iter().find(|p| p.dirty).map_or(0, |p| p.parent);
            return Err(Unresolved { segment: dirty });
        }
        let crossings = find_crossings(&out.points, &pieces);
        if crossings.is_empty() {
            break;
        }
        if round == MAX_ROUNDS {
            return Err(Unresolved {
                segment: pieces[crossings[0].0 as usize].parent,
            });
        }
        let cuts = cross_cuts(&mut out, &pieces, &crossings, n_given, &given_grid, rho);
        pieces = split_pieces(&out.points, &pieces, cuts, &mut groups, |_| false);
    }
    out.crossings = out.vertex_parents.len();
    out.chains =
        chains(segments, &pieces, &groups, &required).map_err(|segment| Unresolved { segment })?;
    out.units = Units {
        ends: pieces.iter().map(|p| [p.a, p.b]).collect(),
        owner: pieces.iter().map(|p| p.parent).collect(),
        on_vertices: snapped,
        merged: groups.merged,
    };
    Ok(out)
}

/// A piece of one or more given segments; `a < b` always, so a piece does not depend on
/// the orientation the segment was given in.
#[derive(Debug, Clone, Copy)]
struct Piece {
    a: u32,
    b: u32,
    /// The lowest given segment it belongs to.
    parent: u32,
    /// `EMPTY` when it belongs to `parent` alone, else its set in `Groups::sets`.
    group: u32,
    /// Made since the last snap pass: its tube has not been searched yet.
    dirty: bool,
}

impl Piece {
    fn new(u: u32, v: u32, parent: u32, group: u32) -> Self {
        Piece {
            a: u.min(v),
            b: u.max(v),
            parent,
            group,
            dirty: true,
        }
    }

    /// A piece of this one (or of its group) from u to v.
    fn part(&self, u: u32, v: u32) -> Self {
        Piece::new(u, v, self.parent, self.group)
    }
}

/// The sets of given segments that share pieces (overlaps, repeats); rare, so each set is
/// a small vector and pieces refer to one by index.
#[derive(Debug, Default)]
struct Groups {
    sets: Vec<Vec<u32>>,
    /// Pieces merged into an equal one.
    merged: usize,
}

impl Groups {
    fn members<'g>(&'g self, piece: &'g Piece) -> &'g [u32] {
        if piece.group == EMPTY {
            std::slice::from_ref(&piece.parent)
        } else {
            &self.sets[piece.group as usize]
        }
    }

    /// The piece that stands for `kept` and `later`, two equal pieces.
    fn merge(&mut self, kept: &Piece, later: &Piece) -> Piece {
        self.merged += 1;
        let dirty = kept.dirty || later.dirty;
        if kept.group == later.group && kept.parent == later.parent {
            return Piece { dirty, ..*kept };
        }
        let mut set: Vec<u32> = self.members(kept).to_vec();
        set.extend_from_slice(self.members(later));
        set.sort_unstable();
        set.dedup();
        self.sets.push(set);
        Piece {
            parent: kept.parent.min(later.parent),
            group: (self.sets.len() - 1) as u32,
            dirty,
            ..*kept
        }
    }
}

/// The given segments as canonical pieces, sorted, without zero-length ones; a segment
/// given twice shares the piece (and counts in `duplicate_segments`).
fn given_pieces(segments: &[[u32; 2]], out: &mut Noded, groups: &mut Groups) -> Vec<Piece> {
    let mut pieces: Vec<Piece> = Vec::with_capacity(segments.len());
    for (k, &[u, v]) in segments.iter().enumerate() {
        if u == v {
            out.zero_length += 1;
        } else {
            pieces.push(Piece::new(u, v, k as u32, EMPTY));
        }
    }
    let before = groups.merged;
    sort_and_merge(&mut pieces, groups);
    out.duplicate_segments = groups.merged - before;
    groups.merged = before;
    pieces
}

/// Sorts by ends and merges equal pieces. Sorting by ends only (never by input position)
/// is what makes the output independent of the order the segments were given in.
fn sort_and_merge(pieces: &mut Vec<Piece>, groups: &mut Groups) {
    pieces.sort_unstable_by_key(|p| (p.a, p.b, p.parent));
    let mut kept: Vec<Piece> = Vec::with_capacity(pieces.len());
    for p in pieces.drain(..) {
        match kept.last_mut() {
            Some(last) if (last.a, last.b) == (p.a, p.b) => *last = groups.merge(last, &p),
            _ => kept.push(p),
        }
    }
    *pieces = kept;
}

/// The vertices noding can snap to: the given points and the crossing vertices made in
/// earlier rounds, each in a bucket grid.
struct Vertices<'v> {
    points: &'v [[f64; 2]],
    given: &'v BucketGrid,
    added: &'v BucketGrid,
    n_given: usize,
}

impl Vertices<'_> {
    /// Calls `f` with every vertex that may lie within `rho` of the segment p–q (and more,
    /// possibly several times).
    fn for_each_near_segment(&self, p: [f64; 2], q: [f64; 2], rho: f64, mut f: impl FnMut(u32)) {
        self.given.for_each_near_segment(p, q, 2.0 * rho, &mut f);
        if self.n_given < self.points.len() {
            let first = self.n_given as u32;
            self.added
                .for_each_near_segment(p, q, 2.0 * rho, |v| f(v + first));
        }
    }
}

/// Is `w` in the tube of radius `rho` of the open piece p–q (`length` = |pq|)?
///
/// Points exactly on the line count when strictly between p and q (exact: along the
/// dominant axis). Points off it count when within `rho` of the line, projecting strictly
/// inside, and farther than `2 rho` from both ends. Near an end the test would flip: a
/// point w beside end a, nearly square to the piece, projects inside a–b but a projects
/// inside w–b, and snapping would split and re-form the same pieces for ever. Points
/// there form a cluster with the end; refinement embeds a piece into such a cluster along
/// a path through it (`Refiner::embed_by_path`), and two segments whose ends both lie in
/// clusters are merged by routing them through the clusters' representatives
/// (`route_through_representatives`).
#[inline]
fn in_tube(p: [f64; 2], q: [f64; 2], length: f64, w: [f64; 2], rho: f64) -> bool {
    let side = orient2d(p, q, w);
    if side == 0.0 {
        return strictly_inside(p, q, w);
    }
    let (from_p, from_q) = (sub(w, p), sub(w, q));
    let clear = 4.0 * rho * rho;
    // |side| is twice the area of (p, q, w): the distance times |pq|.
    side.abs() <= rho * length
        && dot(from_p, sub(q, p)) > 0.0
        && dot(from_q, sub(p, q)) > 0.0
        && dot(from_p, from_p) > clear
        && dot(from_q, from_q) > clear
}

/// Routes every piece that ends at a given segment's end through the representative of
/// that end's cluster (the lowest-numbered given point within ρ of it in both axes, found
/// by the first snap pass): a–b becomes a–r(a), r(a)–r(b), r(b)–b (pieces of length 0 left
/// out). Two segments given twice up to rounding (their ends within ρ of each other) then
/// share their middle piece; no tube test could merge them, since near its ends a piece
/// snaps nothing (`in_tube`). In the common case no end has a point within ρ and nothing
/// changes.
fn route_through_representatives(
    segments: &[[u32; 2]],
    pieces: &[Piece],
    rep: &FastMap<u32, u32>,
    groups: &mut Groups,
) -> Vec<Piece> {
    if rep.is_empty() {
        return pieces.to_vec();
    }
    let ends: FastSet<u32> = segments.iter().flatten().copied().collect();
    let routed = |x: u32| {
        if ends.contains(&x) {
            rep.get(&x).copied().unwrap_or(x)
        } else {
            x
        }
    };
    let mut next = Vec::with_capacity(pieces.len() + 2 * rep.len());
    for p in pieces {
        let (ra, rb) = (routed(p.a), routed(p.b));
        if (ra, rb) == (p.a, p.b) {
            next.push(*p);
            continue;
        }
        for [x, y] in [[p.a, ra], [ra, rb], [rb, p.b]] {
            if x != y {
                next.push(p.part(x, y));
            }
        }
    }
    sort_and_merge(&mut next, groups);
    next
}

/// Where a vertex cuts a piece: sorted by piece, then by position along it.
#[derive(Clone, Copy)]
struct Cut {
    piece: u32,
    along: f64,
    vertex: u32,
}

/// Every vertex in the tube of a dirty piece, as cuts; marks the pieces searched clean.
///
/// With `representatives`, also files every end of a searched piece that has a lower
/// numbered vertex within ρ in both axes under the lowest such one (see
/// `route_through_representatives`): the windows at the ends see every such vertex, so
/// the common case of no cluster costs no query of its own.
fn snap_cuts(
    vertices: &Vertices,
    pieces: &mut [Piece],
    rho: f64,
    mut representatives: Option<&mut FastMap<u32, u32>>,
) -> Vec<Cut> {
    let mut cuts = Vec::new();
    let mut found: Vec<u32> = Vec::new();
    let with_reps = representatives.is_some();
    for (k, piece) in pieces.iter_mut().enumerate().filter(|(_, p)| p.dirty) {
        piece.dirty = false;
        let (p, q) = (
            vertices.points[piece.a as usize],
            vertices.points[piece.b as usize],
        );
        let d = sub(q, p);
        let length = distance(p, q);
        let band = rho * length * (1.0 + 4.0 * f64::EPSILON);
        found.clear();
        let mut reps = [piece.a, piece.b];
        let (lo, hi) = (
            [p[0].min(q[0]) - rho, p[1].min(q[1]) - rho],
            [p[0].max(q[0]) + rho, p[1].max(q[1]) + rho],
        );
        vertices.for_each_near_segment(p, q, rho, |v| {
            let w = vertices.points[v as usize];
            // The windows hold many points beyond the piece's box; all within ρ of it or
            // of an end are inside it.
            let outside = w[0] < lo[0] || w[0] > hi[0] || w[1] < lo[1] || w[1] > hi[1];
            if outside || v == piece.a || v == piece.b {
                return;
            }
            if with_reps {
                for (end, x) in [p, q].into_iter().enumerate() {
                    if v < reps[end] && (w[0] - x[0]).abs() <= rho && (w[1] - x[1]).abs() <= rho {
                        reps[end] = v;
                    }
                }
            }
            // The floating-point cross product with Shewchuk's bound on its error: almost
            // every vertex seen is clearly off the tube, and needs no exact predicate.
            let (l, r) = (d[0] * (w[1] - p[1]), d[1] * (w[0] - p[0]));
            let clearly_off = (l - r).abs() - ORIENT_ERROR * (l.abs() + r.abs()) > band;
            if !clearly_off && in_tube(p, q, length, w, rho) {
                found.push(v);
            }
        });
        if let Some(map) = representatives.as_deref_mut() {
            for (end, x) in [piece.a, piece.b].into_iter().enumerate() {
                if reps[end] != x {
                    let rep = map.entry(x).or_insert(reps[end]);
                    *rep = (*rep).min(reps[end]);
                }
            }
        }
        found.sort_unstable();
        found.dedup();
        cuts.extend(found.iter().map(|&v| Cut {
            piece: k as u32,
            along: along(p, q, vertices.points[v as usize]),
            vertex: v,
        }));
    }
    cuts
}

/// Shewchuk's a priori bound on the error of a 2 x 2 orientation determinant evaluated in
/// doubles, relative to the sum of the magnitudes of its two products (ccwerrboundA).
const ORIENT_ERROR: f64 = (3.0 + 16.0 * f64::EPSILON) * (f64::EPSILON / 2.0);

/// Squared distance from `w` to the closed segment p–q.
#[inline]
pub(crate) fn distance2_to_segment(p: [f64; 2], q: [f64; 2], w: [f64; 2]) -> f64 {
    let d = sub(q, p);
    let t = (dot(sub(w, p), d) / dot(d, d)).clamp(0.0, 1.0);
    let x = sub(w, add(p, scale(d, t)));
    dot(x, x)
}

/// Position of `x` along p -> q: the coordinate on the dominant axis, negated if it
/// decreases from p to q. Exact for points on the line, so vertices a few ulps apart on
/// it are never put in the wrong order; nearly so for points within ρ of it.
#[inline]
fn along(p: [f64; 2], q: [f64; 2], x: [f64; 2]) -> f64 {
    let k = dominant_axis(p, q);
    if q[k] > p[k] {
        x[k]
    } else {
        -x[k]
    }
}

/// Replaces each piece with cuts by its chain of pieces (dirty) and keeps the others with
/// `keep_dirty(piece)`; then sorts and merges.
fn split_pieces(
    points: &[[f64; 2]],
    pieces: &[Piece],
    mut cuts: Vec<Cut>,
    groups: &mut Groups,
    keep_dirty: impl Fn(&Piece) -> bool,
) -> Vec<Piece> {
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
            push_chain(points, piece, mine, &mut next);
        }
    }
    sort_and_merge(&mut next, groups);
    next
}

/// Emits `a -> cut vertices -> b` as pieces (in the order of the cuts along a -> b).
fn push_chain(points: &[[f64; 2]], piece: &Piece, cuts: &[Cut], next: &mut Vec<Piece>) {
    let (pa, pb) = (points[piece.a as usize], points[piece.b as usize]);
    // Cuts were sorted by position along a -> b; `along` measured from the piece's own
    // orientation, which is a -> b.
    debug_assert!(cuts
        .windows(2)
        .all(|w| along(pa, pb, points[w[0].vertex as usize])
            <= along(pa, pb, points[w[1].vertex as usize])));
    let mut from = piece.a;
    for v in cuts.iter().map(|c| c.vertex) {
        if v != from && v != piece.a && v != piece.b {
            next.push(piece.part(from, v));
            from = v;
        }
    }
    next.push(piece.part(from, piece.b));
}

/// `(i, j)`, `i < j`: pieces that cross at one point interior to both (exactly). Pairs are
/// taken where at least one piece is new since the last search (`dirty` is cleared by the
/// snap pass, so "new" is: split or made this round, marked by `fresh`).
fn find_crossings(points: &[[f64; 2]], pieces: &[Piece]) -> Vec<(u32, u32)> {
    let mut found = Vec::new();
    if pieces.len() < 2 {
        return found;
    }
    let ends: Vec<Ends> = pieces
        .iter()
        .map(|p| [points[p.a as usize], points[p.b as usize]])
        .collect();
    let grid = SegmentGrid::build(&ends, 0.0);
    let mut seen_by = vec![UNSEEN; pieces.len()];
    for i in 0..pieces.len() {
        let [p, q] = ends[i];
        grid.for_each_cell(p, q, |cell| {
            for &j in grid.members(cell) {
                let j = j as usize;
                // Each pair once, from its lower piece.
                if j <= i || seen_by[j] == i as u32 {
                    continue;
                }
                seen_by[j] = i as u32;
                let [r, s] = ends[j];
                if boxes_overlap(p, q, r, s) && properly_cross(p, q, r, s) {
                    found.push((i as u32, j as u32));
                }
            }
        });
    }
    found.sort_unstable();
    found
}

/// Do the open segments p–q and r–s cross at a single point interior to both?
#[inline]
fn properly_cross(p: [f64; 2], q: [f64; 2], r: [f64; 2], s: [f64; 2]) -> bool {
    let (r_side, s_side) = (orient2d(p, q, r), orient2d(p, q, s));
    if !opposite(r_side, s_side) {
        return false;
    }
    opposite(orient2d(r, s, p), orient2d(r, s, q))
}

/// Places a vertex at every crossing (the vertex within ρ of it if there is one, else a new
/// one) and returns the cuts: both crossing pieces, and every other piece whose tube a new
/// vertex falls in. Crossings are visited in sorted order, so vertex numbering is
/// deterministic.
fn cross_cuts(
    out: &mut Noded,
    pieces: &[Piece],
    crossings: &[(u32, u32)],
    n_given: usize,
    given_grid: &BucketGrid,
    rho: f64,
) -> Vec<Cut> {
    let first_new = out.points.len();
    let added_grid = BucketGrid::new(&out.points[n_given..], 0.0);
    let mut made_now = NearIndex::new(rho);
    let mut cuts = Vec::with_capacity(2 * crossings.len());
    for &(i, j) in crossings {
        let (pi, pj) = (&pieces[i as usize], &pieces[j as usize]);
        let [p, q] = [pi.a, pi.b].map(|v| out.points[v as usize]);
        let [r, s] = [pj.a, pj.b].map(|v| out.points[v as usize]);
        let x = crossing_point(p, q, r, s);
        let existing = {
            let vertices = Vertices {
                points: &out.points,
                given: given_grid,
                added: &added_grid,
                n_given,
            };
            nearest_within(&vertices, &made_now, x, rho, first_new)
        };
        let vertex = match existing {
            Some(v) => {
                out.crossings_at_vertices += 1;
                v
            }
            None => {
                let v = out.points.len() as u32;
                out.points.push(x);
                made_now.insert(v, x);
                let (s1, s2) = (pi.parent, pj.parent);
                out.vertex_parents.push([s1.min(s2), s1.max(s2)]);
                v
            }
        };
        for (k, piece) in [(i, pi), (j, pj)] {
            if piece.a != vertex && piece.b != vertex {
                let (pa, pb) = (out.points[piece.a as usize], out.points[piece.b as usize]);
                cuts.push(Cut {
                    piece: k,
                    along: along(pa, pb, out.points[vertex as usize]),
                    vertex,
                });
            }
        }
    }
    // New vertices may also fall in the tubes of pieces that did not cross.
    if out.points.len() > first_new {
        let ends: Vec<Ends> = pieces
            .iter()
            .map(|p| [out.points[p.a as usize], out.points[p.b as usize]])
            .collect();
        let grid = SegmentGrid::build(&ends, rho);
        for v in first_new..out.points.len() {
            let w = out.points[v];
            grid.for_each_cell(w, w, |cell| {
                for &k in grid.members(cell) {
                    let piece = &pieces[k as usize];
                    let [p, q] = ends[k as usize];
                    let v = v as u32;
                    if piece.a != v && piece.b != v && in_tube(p, q, distance(p, q), w, rho) {
                        cuts.push(Cut {
                            piece: k,
                            along: along(p, q, w),
                            vertex: v,
                        });
                    }
                }
            });
        }
        cuts.sort_unstable_by_key(|c| (c.piece, c.vertex));
        cuts.dedup_by_key(|c| (c.piece, c.vertex));
    }
    cuts
}

/// The lowest-numbered vertex within `rho` of `x` (in both axes): given points, crossing
/// vertices of earlier rounds, and those made this round (ids from `first_new`).
fn nearest_within(
    vertices: &Vertices,
    made_now: &NearIndex,
    x: [f64; 2],
    rho: f64,
    first_new: usize,
) -> Option<u32> {
    let close = |w: [f64; 2]| (w[0] - x[0]).abs() <= rho && (w[1] - x[1]).abs() <= rho;
    let mut best: Option<u32> = None;
    let mut consider = |v: u32| {
        if (v as usize) < first_new
            && close(vertices.points[v as usize])
            && best.is_none_or(|b| v < b)
        {
            best = Some(v);
        }
    };
    // Twice the reach: a window's bucket rounding may not hold every point `close` accepts.
    vertices.given.for_each_near(x, 2.0 * rho, &mut consider);
    if vertices.n_given < first_new {
        vertices
            .added
            .for_each_near(x, 2.0 * rho, |v| consider(v + vertices.n_given as u32));
    }
    best.or_else(|| made_now.lowest_near(x, &close))
}

/// The crossing vertices made in one round, by cells of side ρ (a star of segments
/// through one point makes many crossings within ρ of each other, which must become one).
struct NearIndex {
    cell: f64,
    cells: FastMap<(i64, i64), Vec<Placed>>,
}

/// A vertex and where it is.
type Placed = (u32, [f64; 2]);

impl NearIndex {
    fn new(rho: f64) -> Self {
        NearIndex {
            cell: rho,
            cells: FastMap::default(),
        }
    }

    fn key(&self, x: [f64; 2]) -> (i64, i64) {
        (
            (x[0] / self.cell).floor() as i64,
            (x[1] / self.cell).floor() as i64,
        )
    }

    fn insert(&mut self, v: u32, x: [f64; 2]) {
        let key = self.key(x);
        self.cells.entry(key).or_default().push((v, x));
    }

    fn lowest_near(&self, x: [f64; 2], close: &impl Fn([f64; 2]) -> bool) -> Option<u32> {
        let (cx, cy) = self.key(x);
        let mut best: Option<u32> = None;
        for i in cx - 1..=cx + 1 {
            for j in cy - 1..=cy + 1 {
                for &(v, w) in self.cells.get(&(i, j)).into_iter().flatten() {
                    if close(w) && best.is_none_or(|b| v < b) {
                        best = Some(v);
                    }
                }
            }
        }
        best
    }
}

/// `(given segment, position along it, vertex)` for every vertex exactly on a given
/// segment, from the first snap pass's `cuts` on the given segments' own pieces: the
/// points each segment's chain must pass through, in order.
fn points_on_segments(
    points: &[[f64; 2]],
    pieces: &[Piece],
    cuts: &[Cut],
    groups: &Groups,
) -> Vec<(u32, f64, u32)> {
    let mut required = Vec::new();
    for cut in cuts {
        let piece = &pieces[cut.piece as usize];
        let (p, q) = (points[piece.a as usize], points[piece.b as usize]);
        if orient2d(p, q, points[cut.vertex as usize]) != 0.0 {
            continue;
        }
        for &s in groups.members(piece) {
            required.push((s, cut.along, cut.vertex));
        }
    }
    required.sort_unstable_by(|x, y| x.0.cmp(&y.0).then(x.1.total_cmp(&y.1)));
    required
}

/// The chains of the given segments that were split: each segment's pieces joined from
/// its first end to its second through the points lying exactly on it (`required`, by
/// segment and position along its canonical orientation), by breadth-first paths between
/// consecutive ones, so that a spur left by two near vertices snapped in swapped order is
/// stepped over. `Err(segment)` if a chain is broken, which the construction rules out.
fn chains(
    segments: &[[u32; 2]],
    pieces: &[Piece],
    groups: &Groups,
    required: &[(u32, f64, u32)],
) -> Result<Chains, u32> {
    let mut by_segment: Vec<(u32, u32, u32)> = Vec::new();
    let mut count = vec![0u32; segments.len()];
    for p in pieces {
        for &s in groups.members(p) {
            count[s as usize] += 1;
        }
    }
    for p in pieces {
        for &s in groups.members(p) {
            let [u, v] = segments[s as usize];
            let whole = count[s as usize] == 1 && (p.a, p.b) == (u.min(v), u.max(v));
            if !whole {
                by_segment.push((s, p.a, p.b));
            }
        }
    }
    by_segment.sort_unstable();
    let mut out = Chains::default();
    out.start.push(0);
    let mut rest = required;
    for run in by_segment.chunk_by(|x, y| x.0 == y.0) {
        let s = run[0].0;
        let [u, v] = segments[s as usize];
        while rest.first().is_some_and(|r| r.0 < s) {
            rest = &rest[1..];
        }
        let n = rest.iter().take_while(|r| r.0 == s).count();
        // Positions are along the canonical orientation (lower id first): as given, or
        // reversed.
        let mut stops: Vec<u32> = rest[..n].iter().map(|r| r.2).collect();
        if u > v {
            stops.reverse();
        }
        stops.insert(0, u);
        stops.push(v);
        let graph = PieceGraph::new(run);
        let mut chain = vec![u];
        for pair in stops.windows(2) {
            let path = graph.path(pair[0], pair[1]).ok_or(s)?;
            chain.extend_from_slice(&path[1..]);
        }
        out.segments.push(s);
        out.vertices.extend(chain);
        out.start.push(out.vertices.len() as u32);
    }
    Ok(out)
}

/// The pieces of one segment as a graph, for the paths between its stops.
struct PieceGraph {
    neighbours: FastMap<u32, Vec<u32>>,
}

impl PieceGraph {
    fn new(edges: &[(u32, u32, u32)]) -> Self {
        let mut neighbours: FastMap<u32, Vec<u32>> = FastMap::default();
        for &(_, a, b) in edges {
            neighbours.entry(a).or_default().push(b);
            neighbours.entry(b).or_default().push(a);
        }
        for list in neighbours.values_mut() {
            list.sort_unstable();
        }
        PieceGraph { neighbours }
    }

    /// A shortest path from `from` to `to`: the piece between them when there is one (the
    /// common case, so that a segment through a thousand points on it costs a thousand
    /// look-ups), else breadth first.
    fn path(&self, from: u32, to: u32) -> Option<Vec<u32>> {
        let of = |x: u32| self.neighbours.get(&x).map_or(&[][..], |v| &v[..]);
        if of(from).binary_search(&to).is_ok() {
            return Some(vec![from, to]);
        }
        let mut previous: FastMap<u32, u32> = FastMap::default();
        previous.insert(from, EMPTY);
        let mut queue = std::collections::VecDeque::from([from]);
        while let Some(x) = queue.pop_front() {
            if x == to {
                break;
            }
            for &y in of(x) {
                if let std::collections::hash_map::Entry::Vacant(e) = previous.entry(y) {
                    e.insert(x);
                    queue.push_back(y);
                }
            }
        }
        let mut path = vec![to];
        let mut x = *previous.get(&to)?;
        while x != EMPTY {
            path.push(x);
            x = previous[&x];
        }
        path.reverse();
        Some(path)
    }
}

/// Are `x` and `y` nonzero and of opposite signs?
#[inline]
fn opposite(x: f64, y: f64) -> bool {
    (x > 0.0 && y < 0.0) || (x < 0.0 && y > 0.0)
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

/// Cheap rejection before the predicates: do the boxes of `pq` and `rs` overlap?
#[inline]
fn boxes_overlap(p: [f64; 2], q: [f64; 2], r: [f64; 2], s: [f64; 2]) -> bool {
    (0..2).all(|k| p[k].min(q[k]) <= r[k].max(s[k]) && r[k].min(s[k]) <= p[k].max(q[k]))
}

/// The largest coordinate magnitude of p and q: the scale of their rounding errors.
#[inline]
pub(crate) fn magnitude(p: [f64; 2], q: [f64; 2]) -> f64 {
    p[0].abs().max(p[1].abs()).max(q[0].abs()).max(q[1].abs())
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

/// Both endpoints of a piece.
type Ends = [[f64; 2]; 2];

/// A uniform grid of square cells over the pieces, each piece registered in the cells it
/// passes through (not its whole bounding box, so a long diagonal costs cells in proportion
/// to its length), padded by `reach`: two segments that cross share the cell of the
/// crossing, and a point within `reach` of a segment lies in one of its cells.
struct SegmentGrid {
    origin: [f64; 2],
    cell: f64,
    nx: usize,
    ny: usize,
    /// Slack on every cell range: `reach`, plus more than the rounding of the cell
    /// computations, so registration is conservative.
    pad: f64,
    start: Vec<u32>,
    members: Vec<u32>,
}

impl SegmentGrid {
    fn build(ends: &[Ends], reach: f64) -> Self {
        let mut grid = Self::layout(ends, reach);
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
    fn layout(ends: &[Ends], reach: f64) -> Self {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        let mut total_length = 0.0;
        for &[p, q] in ends {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]).min(q[k]);
                hi[k] = hi[k].max(p[k]).max(q[k]);
            }
            total_length += distance(p, q);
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
            pad: reach + 1e-9 * cell + 64.0 * f64::EPSILON * magnitude,
            start: Vec::new(),
            members: Vec::new(),
        }
    }

    #[inline]
    fn members(&self, cell: usize) -> &[u32] {
        &self.members[self.start[cell] as usize..self.start[cell + 1] as usize]
    }

    /// Cell index along one axis; monotone in `x`, clamped to the grid.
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

    fn run(points: &[[f64; 2]], segments: &[[u32; 2]]) -> Noded {
        node(points.to_vec(), segments, Precision::of(points)).expect("noding settles")
    }

    /// The chain of given segment `s` (its own two ends when it was not split).
    fn chain_of(r: &Noded, segments: &[[u32; 2]], s: usize) -> Vec<u32> {
        match r.chains.segments.binary_search(&(s as u32)) {
            Ok(k) => r.chains.chain(k).to_vec(),
            Err(_) => segments[s].to_vec(),
        }
    }

    fn exactly_inside(p: [f64; 2], q: [f64; 2], x: [f64; 2]) -> bool {
        orient2d(p, q, x) == 0.0 && strictly_inside(p, q, x)
    }

    /// Everything noding promises, by brute force over all pairs.
    fn assert_noded(points: &[[f64; 2]], segments: &[[u32; 2]], r: &Noded) {
        let rho = Precision::of(points).snap();
        let delta = Precision::of(points).chain_tolerance();
        let same_bits = |p: &[f64; 2], q: &[f64; 2]| p.map(f64::to_bits) == q.map(f64::to_bits);
        assert!(points.iter().zip(&r.points).all(|(p, q)| same_bits(p, q)));
        let units = &r.units.ends;
        assert!(units.iter().all(|u| u[0] < u[1]));
        assert!(units.windows(2).all(|w| w[0] < w[1]), "sorted, no repeats");
        assert_eq!(r.units.owner.len(), units.len());
        let at = |v: u32| r.points[v as usize];
        for (i, &[a, b]) in units.iter().enumerate() {
            let (p, q) = (at(a), at(b));
            for &[c, d] in &units[i + 1..] {
                assert!(
                    !properly_cross(p, q, at(c), at(d)),
                    "{a}-{b} crosses {c}-{d}"
                );
            }
            let length = distance(p, q);
            for (v, &w) in r.points.iter().enumerate() {
                let v = v as u32;
                if v == a || v == b {
                    continue;
                }
                assert!(!exactly_inside(p, q, w), "vertex {v} lies on unit {a}-{b}");
                assert!(
                    !in_tube(p, q, length, w, rho),
                    "vertex {v} in the tube of {a}-{b}"
                );
            }
        }
        for (s, &[u, v]) in segments.iter().enumerate() {
            if u == v {
                continue;
            }
            let chain = chain_of(r, segments, s);
            assert_eq!(
                (chain[0], *chain.last().unwrap()),
                (u, v),
                "segment {s}: {chain:?}"
            );
            for pair in chain.windows(2) {
                let unit = [pair[0].min(pair[1]), pair[0].max(pair[1])];
                assert!(
                    units.binary_search(&unit).is_ok(),
                    "segment {s}: {unit:?} not a unit"
                );
            }
            let (p, q) = (at(u), at(v));
            for &w in &chain {
                let off = distance2_to_segment(p, q, at(w)).sqrt();
                assert!(off <= delta, "segment {s}: chain vertex {w} is {off} off");
            }
            for (w, &x) in points.iter().enumerate() {
                if exactly_inside(p, q, x) {
                    assert!(
                        chain.contains(&(w as u32)),
                        "segment {s} skips point {w} on it"
                    );
                }
            }
        }
    }

    #[test]
    fn two_crossing_segments_make_one_vertex_and_four_units() {
        let points = [[0.0, 0.0], [2.0, 2.0], [0.0, 2.0], [2.0, 0.0]];
        let segments = [[0, 1], [2, 3]];
        let r = run(&points, &segments);
        assert_noded(&points, &segments, &r);
        assert_eq!(r.crossings, 1);
        assert_eq!(r.points[4], [1.0, 1.0]);
        assert_eq!(r.units.ends, vec![[0, 4], [1, 4], [2, 4], [3, 4]]);
        assert_eq!(r.units.owner, vec![0, 0, 1, 1]);
        assert_eq!(r.vertex_parents, vec![[0, 1]]);
        assert_eq!(chain_of(&r, &segments, 0), vec![0, 4, 1]);
    }

    #[test]
    fn three_segments_through_an_unrepresentable_point_share_one_vertex() {
        // All three cross exactly at (1/3, 1/3), which no f64 holds; each pair rounds the
        // crossing a little differently, and the snap makes them one vertex.
        let points = [
            [-1.0, -1.0],
            [2.0, 2.0],
            [1.0, 0.0],
            [-1.0, 1.0],
            [0.0, 1.0],
            [1.0, -1.0],
        ];
        let segments = [[0, 1], [2, 3], [4, 5]];
        let r = run(&points, &segments);
        assert_noded(&points, &segments, &r);
        assert_eq!(r.points.len(), points.len() + 1, "{:?}", &r.points[6..]);
        assert_eq!(r.units.ends.len(), 6);
        let x = r.points[6];
        assert!((x[0] - 1.0 / 3.0).abs() < 1e-15 && (x[1] - 1.0 / 3.0).abs() < 1e-15);
    }

    #[test]
    fn an_end_within_the_snap_distance_of_a_segment_is_put_on_it() {
        // Point 2 lies 0.4 ρ above the segment 0-1 at UTM magnitude (about 400 ulps of its
        // own coordinate); 2-3 leaves it upwards: 0-1 is split there.
        let y = 5_000_000.0f64;
        let rho = Precision::with_magnitude(y).snap();
        let points = [
            [500_000.0, y],
            [500_010.0, y],
            [500_004.0, y + 0.4 * rho],
            [500_004.0, y + 5.0],
        ];
        let segments = [[0, 1], [2, 3]];
        let r = run(&points, &segments);
        assert_noded(&points, &segments, &r);
        assert_eq!(r.units.ends, vec![[0, 2], [1, 2], [2, 3]]);
        assert_eq!(chain_of(&r, &segments, 0), vec![0, 2, 1]);
        // Twice ρ off is a separate feature: 0-1 stays whole.
        let mut far = points;
        far[2][1] = y + 2.0 * rho;
        let r = run(&far, &segments);
        assert_eq!(r.units.ends, vec![[0, 1], [2, 3]]);
    }

    #[test]
    fn a_sounding_an_ulp_off_a_breakline_joins_its_chain() {
        // Not only segment ends: any vertex in the tube (issue 13, a sounding 0.5 ulp off a
        // piece between two snapped ends made refinement fold the chain back on itself).
        let points = [
            [0.0, 0.0],
            [10.0, 10.0],
            [5.0, f64::from_bits(5.0f64.to_bits() + 1)],
        ];
        let segments = [[0, 1]];
        let r = run(&points, &segments);
        assert_noded(&points, &segments, &r);
        assert_eq!(chain_of(&r, &segments, 0), vec![0, 2, 1]);
    }

    #[test]
    fn a_cluster_at_an_end_settles() {
        // Issue 13, case 1: points 0 and 3 within a few ulps of segment 1-2's end 2.
        let points = [
            [349.7025033688167, -93.70250336881665],
            [93.70250336881621, 349.7025033688168],
            [349.70250336881674, -93.70250336881666],
            [349.70250336881674, -93.70250336881662],
        ];
        let segments = [[1, 2]];
        let r = run(&points, &segments);
        assert_noded(&points, &segments, &r);
    }

    #[test]
    fn a_segment_given_twice_up_to_rounding_shares_its_middle() {
        // 2-3 is 0-1 with both ends moved by an ulp: the same segment to the snap distance.
        let up = |x: f64| f64::from_bits(x.to_bits() + 1);
        let points = [
            [0.25, 0.5],
            [7.5, 3.25],
            [up(0.25), 0.5],
            [7.5, up(3.25)],
            [3.0, 9.0],
        ];
        let segments = [[0, 1], [2, 3]];
        let r = run(&points, &segments);
        assert_noded(&points, &segments, &r);
        assert_eq!(r.units.ends, vec![[0, 1], [0, 2], [1, 3]]);
        assert_eq!(chain_of(&r, &segments, 1), vec![2, 0, 1, 3]);
        assert_eq!(r.units.merged, 1);
    }

    #[test]
    fn crossing_next_to_a_third_segments_end_snaps_onto_that_input_point() {
        // On the lattice of multiples of 100/9, 0-1 and 2-3 both pass through (3, 4) * 100/9,
        // where 4-5 ends; in floats point 4 lies a few ulps off both lines.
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
        let r = run(&points, &segments);
        assert_noded(&points, &segments, &r);
        assert_eq!(r.points.len(), points.len(), "{:?}", &r.points[6..]);
        assert_eq!(r.units.ends, vec![[0, 4], [1, 4], [2, 4], [3, 4], [4, 5]]);
        for seed in 1..6 {
            let again = run(&points, &permuted(&segments, seed));
            assert_eq!(again.points, r.points, "seed {seed}");
            assert_eq!(again.units.ends, r.units.ends, "seed {seed}");
        }
    }

    #[test]
    fn crossing_on_an_existing_point_reuses_it() {
        let points = [[0.0, 0.0], [2.0, 2.0], [0.0, 2.0], [2.0, 0.0], [1.0, 1.0]];
        let segments = [[0, 1], [2, 3]];
        let r = run(&points, &segments);
        assert_noded(&points, &segments, &r);
        assert_eq!(r.crossings, 0);
        assert_eq!(r.units.ends, vec![[0, 4], [1, 4], [2, 4], [3, 4]]);
    }

    #[test]
    fn shared_ends_t_junctions_and_overlaps() {
        let points = [
            [0.0, 0.0],
            [4.0, 0.0],
            [2.0, 0.0],
            [2.0, 3.0],
            [1.0, 0.0],
            [6.0, 0.0],
            [0.0, 5.0],
        ];
        // Shared end (0), T-junction (2 on 0-1), collinear overlap (4-5 over 0-1, with 2
        // inside both).
        let segments = [[0, 1], [2, 3], [4, 5], [0, 6]];
        let r = run(&points, &segments);
        assert_noded(&points, &segments, &r);
        assert_eq!((r.crossings, r.units.merged), (0, 2));
        assert_eq!(
            r.units.ends,
            vec![[0, 4], [0, 6], [1, 2], [1, 5], [2, 3], [2, 4]]
        );
        assert_eq!(r.units.owner, vec![0, 3, 0, 2, 1, 0]);
        assert_eq!(chain_of(&r, &segments, 2), vec![4, 2, 1, 5]);
    }

    #[test]
    fn contained_segment_is_absorbed() {
        let points = [[0.0, 0.0], [8.0, 4.0], [2.0, 1.0], [6.0, 3.0]];
        let segments = [[2, 3], [0, 1], [3, 2]];
        let r = run(&points, &segments);
        assert_noded(&points, &segments, &r);
        assert_eq!((r.units.merged, r.duplicate_segments), (1, 1));
        assert_eq!(r.units.ends, vec![[0, 2], [1, 3], [2, 3]]);
        assert_eq!(r.units.owner, vec![1, 1, 0]);
    }

    #[test]
    fn zero_length_and_repeated_segments_are_dropped() {
        let points = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
        let segments = [[1, 2], [0, 0], [0, 1], [2, 1], [1, 0], [1, 2]];
        let r = run(&points, &segments);
        assert_eq!((r.zero_length, r.duplicate_segments), (1, 3));
        assert_eq!(r.units.ends, vec![[0, 1], [1, 2]]);
        assert_eq!(r.units.owner, vec![2, 0], "lowest input index of each pair");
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
        let r = run(&points, &segments);
        assert_noded(&points, &segments, &r);
        assert_eq!(r.crossings, 100);
        assert_eq!(r.units.ends.len(), 20 * 11);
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
        let r = run(&points, &segments);
        assert_noded(&points, &segments, &r);
        assert_eq!(r.crossings, 100);
        let mm = 0.001;
        let points = [
            [o[0], o[1]],
            [o[0] + 3.0 * mm, o[1] + 1.0 * mm],
            [o[0] + 1.0 * mm, o[1] + 2.0 * mm],
            [o[0] + 2.0 * mm, o[1] - 1.0 * mm],
        ];
        let segments = [[0, 1], [2, 3]];
        let r = run(&points, &segments);
        assert_noded(&points, &segments, &r);
        let x = r.points[4];
        let expected = [o[0] + 1.5 * mm, o[1] + 0.5 * mm];
        assert!(
            (x[0] - expected[0]).abs() < 4e-9 && (x[1] - expected[1]).abs() < 4e-9,
            "{x:?}"
        );
    }

    /// `n` lines through (0.1, 1/3) scaled by `radius`, whose crossings are all within a
    /// few ulps of a point no float holds (the star of issue 13).
    fn star(n: usize, radius: f64) -> (Vec<[f64; 2]>, Vec<[u32; 2]>) {
        let c = [0.1 * radius / 100.0, radius / 300.0];
        let mut points = Vec::new();
        for k in 0..n {
            let a = std::f64::consts::PI * k as f64 / n as f64;
            points.push([a.cos() * radius + c[0], a.sin() * radius + c[1]]);
        }
        for k in 0..n {
            let p = points[k];
            points.push([2.0 * c[0] - p[0], 2.0 * c[1] - p[1]]);
        }
        let segments = (0..n as u32).map(|k| [k, k + n as u32]).collect();
        (points, segments)
    }

    #[test]
    fn a_star_of_lines_through_one_point_meets_in_one_vertex() {
        for (n, radius) in [(40, 1.0), (150, 100.0), (60, 512_345.0)] {
            let (points, segments) = star(n, radius);
            let r = run(&points, &segments);
            assert_noded(&points, &segments, &r);
            assert_eq!(r.crossings, 1, "n = {n}: {:?}", &r.points[2 * n..]);
            assert_eq!(r.units.ends.len(), 2 * n);
        }
    }

    #[test]
    fn long_segment_across_many_short_ones() {
        let mut points = vec![[0.0, 0.0], [400.0, 400.0]];
        let mut segments = vec![[0, 1]];
        for k in 0..400 {
            let x = k as f64 + 0.5;
            segments.push([points.len() as u32, points.len() as u32 + 1]);
            points.extend([[x, x - 0.25], [x, x + 0.25]]);
        }
        let r = run(&points, &segments);
        assert_eq!(r.crossings, 400);
        assert_eq!(
            chain_of(&r, &segments, 0).len(),
            402,
            "the diagonal is a chain"
        );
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
        let (mut points, segments) = star(25, 1.0);
        let (more_points, more_segments) = line_grid(6, [0.1, 0.2]);
        let shift = points.len() as u32;
        let mut all = segments.clone();
        all.extend(more_segments.iter().map(|s| [s[0] + shift, s[1] + shift]));
        points.extend(more_points);
        let reference = run(&points, &all);
        for seed in 1..6 {
            let r = run(&points, &permuted(&all, seed));
            assert_eq!(r.points, reference.points, "seed {seed}");
            assert_eq!(r.units.ends, reference.units.ends, "seed {seed}");
            assert_eq!(r.crossings, reference.crossings);
        }
    }

    /// Distinct points (by exact position) from raw coordinates.
    fn distinct(raw: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
        let mut seen = std::collections::HashSet::new();
        raw.into_iter()
            .filter(|p| seen.insert(((p[0] + 0.0).to_bits(), (p[1] + 0.0).to_bits())))
            .collect()
    }

    fn random_input(
        coord: impl Strategy<Value = f64> + Clone,
    ) -> impl Strategy<Value = (Vec<[f64; 2]>, Vec<[u32; 2]>)> {
        prop::collection::vec([coord.clone(), coord], 3..40)
            .prop_map(distinct)
            .prop_flat_map(|points| {
                let n = points.len() as u32;
                (Just(points), prop::collection::vec([0..n, 0..n], 1..40))
            })
    }

    /// Points a few ulps (0..=4 in each axis) from points on the segments between lattice
    /// points: ends near other segments' interiors and ends, near-collinear overlaps.
    fn nudged_input() -> impl Strategy<Value = (Vec<[f64; 2]>, Vec<[u32; 2]>)> {
        let lattice = prop::collection::vec((0..7i32, 0..7i32), 2..8);
        let picks = prop::collection::vec(
            (0..64usize, 0..64usize, 0.0..1.0f64, -4..=4i64, -4..=4i64),
            1..20,
        );
        (lattice, picks, any::<bool>()).prop_map(|(lattice, picks, utm)| {
            let o = if utm {
                [500_000.0, 5_000_000.0]
            } else {
                [0.0, 0.0]
            };
            let base: Vec<[f64; 2]> = lattice
                .iter()
                .map(|&(x, y)| [o[0] + x as f64 / 3.0, o[1] + y as f64 / 7.0])
                .collect();
            // Ulps of v's own magnitude (0 stays 0: its neighbours are subnormal, which the
            // engine refuses at the door, `input.rs`).
            let nudge = |v: f64, k: i64| {
                if v == 0.0 {
                    v
                } else {
                    f64::from_bits((v.abs().to_bits() as i64 + k) as u64).copysign(v)
                }
            };
            let mut points = base.clone();
            for &(i, j, t, kx, ky) in &picks {
                let (p, q) = (base[i % base.len()], base[j % base.len()]);
                let x = [p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])];
                points.push([nudge(x[0], kx), nudge(x[1], ky)]);
            }
            let points = distinct(points);
            let n = points.len() as u32;
            let segments = picks
                .iter()
                .map(|&(i, j, _, kx, ky)| {
                    [
                        (i as u32).wrapping_mul(7).wrapping_add(kx as u32) % n,
                        (j as u32).wrapping_mul(3).wrapping_add(ky as u32) % n,
                    ]
                })
                .collect();
            (points, segments)
        })
    }

    proptest! {
        #[test]
        fn random_segments_are_noded_cleanly((points, segments) in random_input(0.0..1.0f64)) {
            let r = run(&points, &segments);
            assert_noded(&points, &segments, &r);
        }

        #[test]
        fn degenerate_integer_segments_are_noded_cleanly(
            (points, segments) in random_input((0..6i32).prop_map(|v| 512_000.0 + v as f64))
        ) {
            let r = run(&points, &segments);
            assert_noded(&points, &segments, &r);
        }

        #[test]
        fn nearly_degenerate_segments_are_noded_cleanly((points, segments) in nudged_input()) {
            let r = run(&points, &segments);
            assert_noded(&points, &segments, &r);
        }

        #[test]
        fn result_ignores_segment_order_and_orientation(
            (points, segments) in nudged_input(), seed in 1..u64::MAX
        ) {
            let a = run(&points, &segments);
            let b = run(&points, &permuted(&segments, seed));
            prop_assert_eq!(a.points, b.points);
            prop_assert_eq!(a.units.ends, b.units.ends);
        }
    }
}
