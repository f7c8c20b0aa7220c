//! Conforming refinement: make every constraint segment a chain of Delaunay edges by
//! inserting Steiner points on it, keeping the whole mesh Delaunay.
//!
//! Terminology (Tian, Xu & Li 2009, restated in DESIGN.md §2):
//!
//! ```text
//!        x                       A *piece* [a, b] is a constraint segment or part of one.
//!       /|\        Cir(△h)      The *endpoint triangle* △h = (a, x, y) has corner a and
//!      / | \                    the opposite edge x–y crossed by the piece.
//!     a--+--Q1-------b          Its circumcircle (empty: the mesh is Delaunay) meets the
//!      \ | /                    piece again at Q1, |a Q1| = t1 = 2 d·(c − a).
//!       \|/                     Any point strictly inside Cir(△h) and on the piece makes
//!        y                      [a, point] a Delaunay edge: the circle through both that
//!                               is tangent to Cir(△h) at a lies inside it, so it is empty.
//! ```
//!
//! Steps of the driver loop (`Refiner::run`):
//! 1. pop a piece; if it is an edge, mark it finished;
//! 2. if a vertex lies exactly on it next to an end, split it there;
//! 3. otherwise cut it by the method's rule (`etcm`, `sapidis` or `bisect`);
//! 4. every finished edge that an insertion flips away goes back on the stack.

use crate::budget;
use crate::control::{Control, Poll, Stop};
use crate::finished::FinishedEdges;
use crate::hash::{FastMap, FastSet};
use crate::insert::{locate, Location};
use crate::mesh::{next_halfedge, prev_halfedge, Mesh, EMPTY, GHOST};
use crate::noding::{magnitude, Units};
use crate::order::hilbert_keys;
use crate::precision::Precision;
use crate::predicates::{incircle, orient2d};
use crate::triangulate::Triangulation;
use crate::vector::{add, distance, dot, scale, sub};

/// How pieces that are not yet edges are cut.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// ETCM: cut from the end whose endpoint circle reaches further; once the two
    /// circles overlap, cut at the middle of their overlap.
    Etcm,
    /// Reimplementation from the paper's description of Sapidis & Perucchio (1991): cut
    /// only from the head end, at the endpoint circle. It can chase between close
    /// segments without end; the Steiner budget stops it.
    Sapidis,
    /// Midpoint bisection of every piece that is not an edge (the rule CGAL's
    /// `make_conforming_Delaunay_2` applies), with the same re-queueing.
    Bisect,
}

/// A constraint segment, or part of one, still to embed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Piece {
    pub a: u32,
    pub b: u32,
    /// Index of the constraint segment it belongs to.
    pub segment: u32,
}

#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RefineStats {
    pub steiner_points: usize,
    pub pieces_processed: usize,
    /// Finished edges flipped away by a later insertion and queued again.
    pub segments_requeued: usize,
    /// Pieces split at an existing vertex lying exactly on them.
    pub split_at_vertices: usize,
    /// ETCM midpoint steps (the two endpoint circles overlapped).
    pub overlap_cuts: usize,
    /// Cuts whose guaranteed sub-edge was missing afterwards (should stay 0).
    pub guarantee_misses: usize,
    /// Cuts that fell back to the plain midpoint because no point was strictly inside.
    pub fallback_midpoints: usize,
    /// Pieces that no cut could split (too short, or the cut fell on a vertex) and that
    /// were embedded through a path of mesh edges close to the unit instead.
    pub embedded_by_path: usize,
    /// Pieces neither cut nor embedded by a path (the final check then names the segment).
    pub unembedded_pieces: usize,
    /// The Steiner budget in force at the end (given, or the default, grown if needed).
    pub steiner_budget: usize,
}

/// What stopped a refinement before every piece was embedded.
#[derive(Debug, Clone, PartialEq)]
pub struct BudgetExceeded {
    pub max_steiner: usize,
    pub piece: Piece,
    pub pieces_left: usize,
    /// The work budget (flips) ran out first, not the points: insertions into a band of
    /// nearly collinear constraints a hair apart flip more edges the more points it has.
    pub work: bool,
}

/// Why `Refiner::run` returned early.
#[derive(Debug, Clone, PartialEq)]
pub enum RefineStop {
    Budget(BudgetExceeded),
    Control(Stop),
}

pub struct Refiner<'t, 'c> {
    tri: &'t mut Triangulation,
    method: Method,
    max_steiner: usize,
    /// The inserter's flip count at which refinement stops (the work budget).
    max_flips: u64,
    /// Vertices reached by `embed_by_path`'s searches: work, like the flips.
    path_work: u64,
    /// See `Settings::grow_for`; taken when the budget grows.
    grow_for: Option<usize>,
    precision: Precision,
    control: Control<'c>,
    poll: Poll,
    /// ρ of the call: pieces no longer than this need no cut (they are Gabriel, see
    /// `precision.rs`); cuts stay at least a quarter of it from a piece's ends.
    snap: f64,
    /// δ of the call: how far from its unit a path may wander (`embed_by_path`).
    chain_tolerance: f64,
    finished: FinishedEdges,
    remain: Vec<Piece>,
    /// Per segment: its end where it meets another segment at a small angle, or `EMPTY`
    /// (see `snapped_cut`).
    segment_apex: Vec<u32>,
    /// The rays of each apex grouped into fans (see `Fans`).
    fans: Fans,
    /// Id of the first vertex added by refinement (`steiner_unit` is indexed from it).
    first_steiner: u32,
    /// Scratch space of `fan_free_reach`, kept between calls.
    reach_search: ReachSearch,
    /// Per segment: a finished piece of it was flipped away by another insertion.
    contested: Vec<bool>,
    /// [lower id, higher id] of each unit (for the directions `aligned_cut` compares).
    unit_ends: Vec<[u32; 2]>,
    /// Refinement works on *units* (segments split at the vertices lying on them, overlaps
    /// merged; `Piece::segment` is a unit id): the input segment of each unit.
    unit_segment: Vec<u32>,
    /// Unit of each vertex added by refinement, in order of addition (see `segment_of`).
    pub steiner_unit: Vec<u32>,
    /// Pieces that could be neither cut nor embedded along a path.
    pub unembedded: Vec<Piece>,
    /// Finished edges that a path embedded for a second unit (`finished` keeps one unit
    /// per edge); rare, so a list.
    shared: Vec<([u32; 2], u32)>,
    pub stats: RefineStats,
}

/// The mesh edges that refinement embedded, with the unit of each.
pub struct ConstraintEdges {
    finished: FinishedEdges,
    unit_segment: Vec<u32>,
}

impl ConstraintEdges {
    pub fn len(&self) -> usize {
        self.finished.len()
    }

    pub fn is_empty(&self) -> bool {
        self.finished.is_empty()
    }

    /// ([lower id, higher id], input segment of its unit), in no particular order (the
    /// caller renumbers them and sorts them then).
    pub fn iter(&self) -> impl Iterator<Item = ([u32; 2], u32)> + '_ {
        self.finished
            .iter()
            .map(|(edge, u)| (edge, self.unit_segment[u as usize]))
    }
}

/// What refinement knows of its units before it starts: their processing order, the
/// small-angle apexes and the fans. It depends on the coordinates alone, not on the mesh,
/// so `conform` can make it on a second thread while the triangulation is built.
pub struct Plan {
    units: Vec<[u32; 2]>,
    unit_segment: Vec<u32>,
    on_vertices: usize,
    /// Pieces noding merged into another (overlaps).
    pub merged: usize,
    remain: Vec<Piece>,
    segment_apex: Vec<u32>,
    fans: Fans,
}

impl Plan {
    /// The given segment of each unit.
    pub fn unit_segments(&self) -> &[u32] {
        &self.unit_segment
    }

    /// `coords` are the vertex coordinates the mesh will have when refinement starts.
    pub fn new(coords: &[[f64; 2]], units: Units) -> Self {
        let Units {
            ends: units,
            owner: unit_segment,
            on_vertices,
            merged,
        } = units;
        let remain = canonical_pieces(coords, &units);
        let apexes = small_angle_apexes(coords, &units);
        let segment_apex = units
            .iter()
            .map(|&[a, b]| match (apexes.contains(&a), apexes.contains(&b)) {
                (true, _) => a.min(if apexes.contains(&b) { b } else { a }),
                (false, true) => b,
                (false, false) => EMPTY,
            })
            .collect::<Vec<u32>>();
        let two_apexes: Vec<bool> = units
            .iter()
            .map(|&[a, b]| apexes.contains(&a) && apexes.contains(&b))
            .collect();
        let fans = Fans::new(coords, &units, &segment_apex, &two_apexes);
        Plan {
            units,
            unit_segment,
            on_vertices,
            merged,
            remain,
            segment_apex,
            fans,
        }
    }
}

/// Where a piece leaves its end vertex.
enum Start {
    /// The piece is already an edge.
    Edge,
    /// A vertex lies exactly on the piece, next to the end.
    Through(u32),
    /// The piece enters this (endpoint) triangle.
    Crossing(u32),
}

/// How a refinement runs: the rule, the Steiner budget, the precision of the call and
/// what may stop it.
#[derive(Debug, Clone, Copy)]
pub struct Settings<'c> {
    pub method: Method,
    pub max_steiner: usize,
    /// `Some(N + M)` when `max_steiner` is the default: on reaching it, the budget grows
    /// with the input's geometric need (`budget.rs`), once.
    pub grow_for: Option<usize>,
    pub precision: Precision,
    pub control: Control<'c>,
}

impl<'t, 'c> Refiner<'t, 'c> {
    /// Refinement of `plan`'s units, which must be made on `tri`'s coordinates.
    pub fn with_plan(tri: &'t mut Triangulation, plan: Plan, settings: Settings<'c>) -> Self {
        let Settings {
            method,
            max_steiner,
            grow_for,
            precision,
            control,
        } = settings;
        let Plan {
            units,
            unit_segment,
            on_vertices,
            remain,
            segment_apex,
            fans,
            ..
        } = plan;
        let first_steiner = tri.mesh.coords.len() as u32;
        let flips_so_far = tri.inserter.flips;
        tri.inserter.record_removed = true;
        Refiner {
            tri,
            method,
            max_steiner,
            max_flips: flips_so_far.saturating_add(budget::work(max_steiner)),
            path_work: 0,
            grow_for,
            precision,
            control,
            poll: Poll::default(),
            snap: precision.snap(),
            chain_tolerance: precision.chain_tolerance(),
            finished: FinishedEdges::with_capacity(first_steiner as usize, 2 * units.len()),
            remain,
            segment_apex,
            fans,
            first_steiner,
            reach_search: ReachSearch::default(),
            contested: vec![false; units.len()],
            unit_ends: units,
            unit_segment,
            steiner_unit: Vec::new(),
            unembedded: Vec::new(),
            shared: Vec::new(),
            stats: RefineStats {
                split_at_vertices: on_vertices,
                steiner_budget: max_steiner,
                ..RefineStats::default()
            },
        }
    }

    /// Runs to completion, or until the Steiner budget is spent or the control stops it.
    ///
    /// Every step makes progress that cannot be undone without an insertion: it marks a
    /// piece, splits it at a vertex strictly inside it, inserts a Steiner point (counted
    /// against the budget), or embeds it along a path (or gives it up). Pieces only come
    /// back when an insertion removes a finished edge. So the loop ends once the budget
    /// ends the insertions.
    pub fn run(&mut self) -> Result<(), RefineStop> {
        while let Some(piece) = self.remain.pop() {
            self.stats.pieces_processed += 1;
            self.poll.tick(&self.control).map_err(RefineStop::Control)?;
            self.step(piece).map_err(RefineStop::Budget)?;
        }
        Ok(())
    }

    /// Input segment of unit `u`.
    pub fn segment_of(&self, unit: u32) -> u32 {
        self.unit_segment[unit as usize]
    }

    /// Every embedded edge with its unit ([lower, higher], unit), edges that two units
    /// embedded listed once per unit.
    pub fn embedded(&self) -> impl Iterator<Item = ([u32; 2], u32)> + '_ {
        self.finished.iter().chain(self.shared.iter().copied())
    }

    /// [lower id, higher id] of each unit.
    pub fn unit_ends(&self) -> &[[u32; 2]] {
        &self.unit_ends
    }

    /// The mesh being refined.
    pub fn mesh(&self) -> &crate::mesh::Mesh {
        &self.tri.mesh
    }

    /// The finished edges, for the output; the mesh is free again once they are taken.
    pub fn into_constraint_edges(self) -> ConstraintEdges {
        ConstraintEdges {
            finished: self.finished,
            unit_segment: self.unit_segment,
        }
    }

    /// Embeds or cuts one piece. A cut adds at most one point, so the budget is checked
    /// only when a cut is needed: a run that needs exactly `max_steiner` points completes.
    fn step(&mut self, piece: Piece) -> Result<(), BudgetExceeded> {
        let Piece { a, b, segment } = piece;
        let (head, tail) = match (
            start_of(&self.tri.mesh, a, b),
            start_of(&self.tri.mesh, b, a),
        ) {
            (Start::Crossing(head), Start::Crossing(tail)) => (head, tail),
            (Start::Through(x), _) | (_, Start::Through(x)) => {
                self.split_at_vertex(piece, x);
                return Ok(());
            }
            _ => {
                self.mark(a, b, segment);
                return Ok(());
            }
        };
        // A path search's step (a hash look-up) costs about an eighth of a flip.
        let mut work =
            self.tri.inserter.flips + self.reach_search.work + self.path_work / 8 >= self.max_flips;
        if (self.stats.steiner_points >= self.max_steiner || work) && self.grow_budget() {
            work = false;
        }
        if self.stats.steiner_points >= self.max_steiner || work {
            return Err(BudgetExceeded {
                max_steiner: self.max_steiner,
                piece,
                pieces_left: self.remain.len() + 1,
                work,
            });
        }
        // A piece no longer than ρ is Gabriel unless a vertex of a cluster sits within
        // rounding of one of its ends (`precision.rs`): no cut can help it, a path can.
        if distance(self.point(a), self.point(b)) <= self.snap {
            self.embed_by_path(piece);
            return Ok(());
        }
        match self.method {
            Method::Etcm => self.cut_etcm(piece, head, tail),
            Method::Sapidis => self.cut_sapidis(piece, head),
            Method::Bisect => self.cut_midpoint(piece, head),
        }
        Ok(())
    }

    /// Raises a default budget to what the input's geometry needs (`budget.rs`), once;
    /// whether it grew.
    fn grow_budget(&mut self) -> bool {
        let Some(items) = self.grow_for.take() else {
            return false;
        };
        let coords = &self.tri.mesh.coords[..self.first_steiner as usize];
        let need = budget::need(coords, &self.unit_ends, self.precision);
        let grown = budget::grown(items, need);
        if grown <= self.max_steiner {
            return false;
        }
        let spent = self.max_flips - budget::work(self.max_steiner);
        self.max_steiner = grown;
        self.max_flips = spent + budget::work(grown);
        self.stats.steiner_budget = grown;
        true
    }

    fn split_at_vertex(&mut self, piece: Piece, x: u32) {
        self.stats.split_at_vertices += 1;
        self.push(x, piece.b, piece.segment);
        self.push(piece.a, x, piece.segment);
    }

    /// ETCM's rule (DESIGN.md §2, steps 4–5).
    fn cut_etcm(&mut self, piece: Piece, head: u32, tail: u32) {
        let Piece { a, b, segment } = piece;
        // At a small-angle apex ETCM's cuts land at different distances on each segment
        // and chase each other towards the apex (measured: 3× the points of bisection on
        // 0.1° fans, in geometric runs 256, 192, 160, 144, 136, ... towards a neighbour's
        // cut). The segments of a fan are therefore cut on shells around the apex, at
        // radii that ETCM's reach gives the same on every ray (`cut_fan_piece`), the whole
        // segment long: when only the pieces ending at the apex were cut so, the rest cut
        // by ETCM proper (snapped to dyadic radii) left the shells again where the rays
        // were half cut (8x1° benchmark fan: 61 points against 24). Before that, Ruppert's
        // shell bisection at the apex tied plain bisection on the benchmark fans.
        // Consecutive segments along clustered survey tracks meet at small angles too;
        // there the shared reach adds 14 % fewer points than that shell bisection did.
        let apex = self.segment_apex[segment as usize];
        if apex != EMPTY {
            let fan = self.fans.of_unit[segment as usize];
            if !self.fans.earlier_rule[fan as usize] {
                return self.cut_fan_piece(piece, head, apex);
            }
            // Fans the shared reach cannot serve (see `Fans::earlier_rule`): the earlier
            // rule, shell bisection for the pieces at the apex and ETCM snapped to the
            // apex's shells for the rest, which ends on the inputs where both the fan
            // rule and plain shell bisection ran out of budget.
            if apex == a || apex == b {
                return self.cut_midpoint(piece, head);
            }
        }
        let (pa, pb) = (self.point(a), self.point(b));
        let length = distance(pa, pb);
        let forward = scale(sub(pb, pa), 1.0 / length);
        let t1 = chord_length(&self.tri.mesh, head, a, forward);
        let t2 = chord_length(&self.tri.mesh, tail, b, scale(forward, -1.0));
        if t1 + t2 < length {
            if t1 >= t2 {
                let t1 = self
                    .aligned_cut(piece, head, a, forward, t1)
                    .or_else(|| self.snapped_cut(piece, 0.0, t1, true, true))
                    .unwrap_or(t1);
                let Some(v) = self.cut_inside(piece, head, a, forward, t1) else {
                    return;
                };
                self.finish_or_push(a, v, segment);
                self.push(v, b, segment);
            } else {
                let back = scale(forward, -1.0);
                let t2 = self
                    .aligned_cut(piece, tail, b, back, t2)
                    .unwrap_or_else(|| {
                        self.snapped_cut(piece, length - t2, length, false, true)
                            .map_or(t2, |t| length - t)
                    });
                let Some(v) = self.cut_inside(piece, tail, b, scale(forward, -1.0), t2) else {
                    return;
                };
                self.finish_or_push(v, b, segment);
                self.push(a, v, segment);
            }
            return;
        }
        self.stats.overlap_cuts += 1;
        let (lo, hi) = (length - t2, t1);
        let back = scale(forward, -1.0);
        // An aligned cut is taken only well inside the piece: between close, nearly
        // parallel units the neighbour's newest point faces this piece's far end, and
        // cutting there again and again moved each piece on by the cut margin alone (two
        // units a tenth of a nanometre apart chased each other for millions of points;
        // the share is the least that ended that chase with no measurable cost elsewhere).
        let inner = |t: f64| t > lo.max(length / 256.0) && t < hi.min(255.0 * length / 256.0);
        let middle = self
            .aligned_cut(piece, head, a, forward, hi)
            .filter(|&t| inner(t))
            .or_else(|| {
                let t = self.aligned_cut(piece, tail, b, back, length - lo)?;
                Some(length - t).filter(|&t| inner(t))
            })
            .or_else(|| self.snapped_cut(piece, lo, hi, true, false))
            .unwrap_or(0.5 * (lo + hi));
        let p = self.point_at(piece, a, middle);
        let inside_both = self.strictly_inside(head, p) && self.strictly_inside(tail, p);
        if !inside_both {
            return self.cut_midpoint(piece, head);
        }
        let Some(v) = self.insert_steiner(p, head, piece) else {
            return;
        };
        self.finish_or_push(a, v, segment);
        self.finish_or_push(v, b, segment);
    }

    /// Where in the open interval (lo, hi) of distances from `a` to cut a piece whose
    /// segment crowds others; `None` for the rest, which ETCM cuts exactly.
    ///
    /// Crowded segments are those meeting another at a small-angle apex, and those whose
    /// finished pieces a neighbour's cut has already destroyed (close, nearly parallel
    /// breaklines). Their cuts are snapped to dyadic values (multiples of a power of two)
    /// of one coordinate shared by the neighbours: the distance from the apex, or else the
    /// dominant axis coordinate. Cuts on neighbouring segments then fall on the same
    /// circles or lines across them (Ruppert's power-of-two shells, applied along the whole
    /// segment) and see each other's sub-edges under about 90°, so none blocks another.
    /// Unaligned cuts instead leave each piece blocked by the neighbour's slightly offset
    /// points, and the cuts chase each other (towards the apex, or along the lines).
    /// With `progress` the cut stays in the half of the interval towards `hi` (or `lo`
    /// when `toward_hi` is false), so it covers at least half of what the circle allows.
    fn snapped_cut(
        &self,
        piece: Piece,
        lo: f64,
        hi: f64,
        toward_hi: bool,
        progress: bool,
    ) -> Option<f64> {
        if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        let (c0, c1) = self.snap_coordinate(piece)?;
        let (x, y) = (c0 + c1 * lo, c0 + c1 * hi);
        let (mut alo, mut ahi) = (x.min(y), x.max(y));
        let width = ahi - alo;
        if progress {
            if toward_hi == (c1 > 0.0) {
                alo += PROGRESS_SHARE * width;
            } else {
                ahi -= PROGRESS_SHARE * width;
            }
        }
        dyadic_in(alo, ahi).map(|r| (r - c0) / c1)
    }

    /// For a contested piece: the distance from `end` along `dir`, in the last
    /// 1 − `PROGRESS_SHARE` of the reach `t`, of the foot of a corner of `endpoint_tri`
    /// that refinement put on another unit nearly parallel to the piece (within
    /// `APEX_ANGLE`); the farthest such foot. `None` for other pieces or without one.
    ///
    /// Why: a neighbour's pieces that were finished before this segment became contested
    /// were cut by ETCM proper, off the dyadic lines, so `snapped_cut` cannot meet them
    /// and its cuts land beside them and destroy them again. Cutting opposite the
    /// neighbour's own points puts the two lines' vertices face to face, where neither
    /// blocks the other's pieces (the same reason as the shared shells of a fan). On the
    /// parallel breaklines of the tests (1 m, 0.1 m, 1 cm apart: 17, 31, 34 points before)
    /// this gives 15, 25, 26, on the benchmark's (1 m, 0.1 m, 1 cm: 44, 51, 51) 41, 37, 42;
    /// on the paper's data 0.2–0.4 % fewer points. Only the endpoint triangle is looked
    /// at: it is where the neighbour's point that limits the reach sits, and costs nothing.
    fn aligned_cut(
        &self,
        piece: Piece,
        endpoint_tri: u32,
        end: u32,
        dir: [f64; 2],
        t: f64,
    ) -> Option<f64> {
        if !self.contested[piece.segment as usize] {
            return None;
        }
        let pe = self.point(end);
        let mut best: Option<f64> = None;
        for v in self.tri.mesh.corners(endpoint_tri) {
            if v < self.first_steiner {
                continue;
            }
            let unit = self.steiner_unit[(v - self.first_steiner) as usize];
            if unit == piece.segment {
                continue;
            }
            let [u0, u1] = self.unit_ends[unit as usize];
            let d = sub(self.point(u1), self.point(u0));
            let cross = d[0] * dir[1] - d[1] * dir[0];
            if cross.abs() > APEX_ANGLE.sin() * dot(d, d).sqrt() {
                continue;
            }
            let s = dot(sub(self.point(v), pe), dir);
            if s > PROGRESS_SHARE * t && s < t && best.is_none_or(|b| s > b) {
                best = Some(s);
            }
        }
        best
    }

    /// The shared coordinate c0 + c1·t of the point at distance t from `a` along the piece,
    /// for a crowded piece.
    fn snap_coordinate(&self, piece: Piece) -> Option<(f64, f64)> {
        let (pa, pb) = (self.point(piece.a), self.point(piece.b));
        let apex = self.segment_apex[piece.segment as usize];
        if apex != EMPTY {
            let pc = self.point(apex);
            let (da, db) = (distance(pc, pa), distance(pc, pb));
            return Some((da, if db >= da { 1.0 } else { -1.0 }));
        }
        if !self.contested[piece.segment as usize] {
            return None;
        }
        let d = sub(pb, pa);
        let axis = usize::from(d[1].abs() > d[0].abs());
        Some((pa[axis], d[axis] / distance(pa, pb)))
    }

    /// Cuts a piece of a fan's ray (a segment with a small-angle apex) on a shell, a
    /// radius around the apex, chosen so that every ray of the fan with the same piece
    /// makes the same cut.
    ///
    /// ETCM's rule, with reaches measured against the mesh *without the fan's own points*
    /// (`fan_free_reach`): from the inner end r_a outwards, the largest r such that on
    /// every ray of the fan the circle with diameter [r_a, r] holds no other vertex; from
    /// the outer end r_b inwards, likewise. The fan's points are left out because on
    /// shared shells they block nothing: a piece between two shells is Delaunay as soon as
    /// its diametral circle is free of everything else, the neighbours' points sitting on
    /// the same circles around the apex, just outside it. Each reach is the extreme over
    /// the fan, so it depends on the piece's radii and the surroundings only, not on the
    /// ray nor on which ray is cut first. The cut goes to the coarsest dyadic radius in
    /// the last `FAN_SNAP_SHARE` of the longer reach, or in the overlap when the two
    /// reaches cover the piece (both halves are then free), so rays whose ends differ by
    /// rounding still cut at the same radius. A shorter ray's far end inside the piece
    /// is a shell of its own: it sits next to the longer rays at its radius.
    ///
    /// ETCM's own endpoint circles (`cut_etcm`) see the neighbours' points, which differ
    /// from ray to ray while the rays are half cut: its cuts then leave the shells
    /// (128.06 beside 128) and chase each other. When the piece's circle is free of
    /// everything but fan points (they are not yet aligned, or float slack), Ruppert's
    /// shell bisection (`cut_midpoint`) cuts it.
    fn cut_fan_piece(&mut self, piece: Piece, hint: u32, apex: u32) {
        let Piece { a, b, segment } = piece;
        let pc = self.point(apex);
        let (ra, rb) = (distance(pc, self.point(a)), distance(pc, self.point(b)));
        let (r_in, r_out) = (ra.min(rb), ra.max(rb));
        let fan = self.fans.of_unit[segment as usize];
        let length = r_out - r_in;
        let (mut reach_out, mut reach_in) = (length, length);
        // Radii equal up to this are the same shell: relative rounding, and the absolute
        // resolution of the coordinates (at UTM magnitudes 1e-9 m, a lot on 1 mm pieces).
        let slack = 1e-9 * r_out + 64.0 * f64::EPSILON * (pc[0].abs() + pc[1].abs());
        let mut tip = f64::INFINITY;
        let mut search = std::mem::take(&mut self.reach_search);
        search.fan = fan;
        search.hint = hint;
        // Each ray's direction and whether it reaches r_b (up to rounding).
        let rays = self.fans.members(fan).iter().filter_map(|&(_, ray_end)| {
            let p = self.point(ray_end);
            let ray_length = distance(p, pc);
            (ray_length > r_in).then(|| {
                let dir = scale(sub(p, pc), 1.0 / ray_length);
                (ray_end, ray_length, dir, ray_length >= r_out - slack)
            })
        });
        for (_, ray_length, dir, _) in rays.clone() {
            // A shorter ray's far end inside the piece (see below).
            if ray_length < r_out - slack && ray_length > r_in + slack {
                tip = tip.min(ray_length);
            }
            let from = add(pc, scale(dir, r_in));
            let probe = Probe {
                from,
                dir,
                skip: [apex, EMPTY],
            };
            reach_out = self.fan_free_reach(&probe, reach_out, 0.0, &mut search);
        }
        // Inwards only when it can change the cut: not once the outward reach covers the
        // piece or gets to a shorter ray's end, and only down to where the outward cut is
        // sure (no overlap, no tip, outward the longer): 12 % fewer searches on clustered
        // data.
        let mut sure = (length - reach_out).min(reach_out);
        if tip.is_finite() {
            sure = sure.min(r_out - tip - slack);
        }
        let needed = reach_out < length && !(tip.is_finite() && r_in + reach_out >= tip - slack);
        if needed {
            // From rays that reach r_b; their own far end is where the search starts (up
            // to rounding), not an obstacle.
            for (ray_end, _, dir, _) in rays.filter(|ray| ray.3) {
                let from = add(pc, scale(dir, r_out));
                let probe = Probe {
                    from,
                    dir: scale(dir, -1.0),
                    skip: [apex, ray_end],
                };
                reach_in = self.fan_free_reach(&probe, reach_in, sure, &mut search);
                if reach_in <= sure {
                    break;
                }
            }
        } else {
            reach_in = 0.0;
        }
        self.reach_search = search;
        let (hi, lo) = (r_in + reach_out, r_out - reach_in);
        // Cut at a shorter ray's far end as soon as one side of it is free. Without this
        // (1e5 points: 2 % more on uniform data, 6 % on clustered) the cut landed on a
        // dyadic radius just short of the end, and the piece past it was still blocked.
        let at_tip = hi >= tip - slack || lo <= tip + slack;
        let shell = if tip.is_finite() && at_tip {
            Some(tip)
        } else if reach_out >= length || reach_in >= length {
            None
        } else if lo < hi {
            dyadic_in(lo, hi)
        } else if reach_out >= reach_in {
            dyadic_in(hi - FAN_SNAP_SHARE * reach_out, hi)
        } else {
            dyadic_in(lo, lo + FAN_SNAP_SHARE * reach_in)
        };
        // Well inside the piece: a cut a few ulps from an end would round onto it, or
        // leave a piece too short to embed.
        let Some(r) = shell.filter(|&r| r > r_in + slack && r < r_out - slack) else {
            return self.cut_midpoint(piece, hint);
        };
        let far = self.fans.far[segment as usize];
        let pf = self.point(far);
        let dir = scale(sub(pf, pc), 1.0 / distance(pf, pc));
        let p = add(pc, scale(dir, r));
        let Some(v) = self.insert_steiner(p, hint, piece) else {
            return;
        };
        self.push(v, b, segment);
        self.push(a, v, segment);
    }

    /// Largest t ≤ `cap` such that the open disc with diameter [from, from + t·dir] holds
    /// no vertex except `skip` (the apex, and the ray's far end when the search starts
    /// there) and the points refinement put on the rays of `fan`.
    ///
    /// A vertex x (y = x − from) with s = y·dir > 0 enters that disc once t > |y|² / s.
    /// The discs for growing t are nested (all touch `from`, centres on the ray), so the
    /// search walks the triangles meeting the current disc from `from` outwards and
    /// shrinks the disc as vertices are found; every triangle meeting the final disc is
    /// reached through edges that meet it.
    ///
    /// The fan's own points do not shrink the disc, so around an apex with many rays the
    /// search can cross thousands of them; after `REACH_SEARCH_LIMIT` triangles it gives
    /// up and returns `floor`, a reach known to be free (any smaller disc of the nested
    /// family is free too), and the caller cuts by bisection instead.
    fn fan_free_reach(&self, probe: &Probe, cap: f64, floor: f64, search: &mut ReachSearch) -> f64 {
        let Probe { from, dir, skip } = *probe;
        let m = &self.tri.mesh;
        let mut reach = cap;
        let ReachSearch {
            work,
            seen,
            epoch,
            stack,
            fan,
            hint,
        } = search;
        let (fan, hint) = (*fan, *hint);
        seen.resize(m.n_triangle_slots(), 0);
        *epoch = epoch.wrapping_add(1);
        if *epoch == 0 {
            seen.fill(0);
            *epoch = 1;
        }
        let epoch = *epoch;
        stack.clear();
        // The reach past vertex v, if v counts.
        let past = |v: u32| {
            if v == GHOST || skip.contains(&v) || self.on_fan(v, fan) {
                return f64::INFINITY;
            }
            let y = sub(m.point(v), from);
            let s = dot(y, dir);
            if s > 0.0 {
                dot(y, y) / s
            } else {
                f64::INFINITY
            }
        };
        let mut visit = |t: u32, stack: &mut Vec<u32>| {
            if seen[t as usize] != epoch && !m.is_ghost(t) {
                seen[t as usize] = epoch;
                stack.push(t);
            }
        };
        match locate(m, hint, from) {
            Location::Inside(t) => visit(t, stack),
            Location::OnEdge(e) => {
                visit(e / 3, stack);
                visit(m.twin(e) / 3, stack);
            }
            Location::OnVertex(w) => {
                for e in m.outgoing(w) {
                    visit(e / 3, stack);
                }
            }
            Location::Outside(t) => {
                for k in 0..3 {
                    visit(m.twin(3 * t + k) / 3, stack);
                }
            }
        }
        for &t in stack.iter() {
            for v in m.corners(t) {
                reach = reach.min(past(v));
            }
        }
        if reach <= floor {
            return reach;
        }
        // Each triangle entered later brings one new corner, the one across the edge it
        // was entered by; it is checked on entry.
        let mut entered = 0usize;
        while let Some(t) = stack.pop() {
            let centre = scale(dir, 0.5 * reach);
            for e in 3 * t..3 * t + 3 {
                let f = m.twin(e);
                let u = f / 3;
                if seen[u as usize] == epoch {
                    continue;
                }
                let p = sub(m.point(m.origin(e)), from);
                let q = sub(m.point(m.dest(e)), from);
                if !segment_meets_disc(p, q, centre, 0.5 * reach) {
                    continue;
                }
                seen[u as usize] = epoch;
                entered += 1;
                *work += 1;
                if entered > REACH_SEARCH_LIMIT {
                    return floor;
                }
                let w = m.origin(prev_halfedge(f));
                if w != GHOST {
                    reach = reach.min(past(w));
                    if reach <= floor {
                        return reach;
                    }
                    stack.push(u);
                }
            }
        }
        reach
    }

    /// Whether `v` was added by refinement on a ray of `fan`.
    fn on_fan(&self, v: u32, fan: u32) -> bool {
        v >= self.first_steiner
            && self.fans.of_unit[self.steiner_unit[(v - self.first_steiner) as usize] as usize]
                == fan
    }

    /// Sapidis-style: always from the head end.
    fn cut_sapidis(&mut self, piece: Piece, head: u32) {
        let Piece { a, b, segment } = piece;
        let (pa, pb) = (self.point(a), self.point(b));
        let length = distance(pa, pb);
        let forward = scale(sub(pb, pa), 1.0 / length);
        let t1 = chord_length(&self.tri.mesh, head, a, forward);
        // A circle through (or within float resolution of) the far end would cut there:
        // the rest of the piece, a few ulps long, has no direction left to embed it by
        // (the property tests found a cut 1 ulp from the end, whose chain then missed the
        // segment). Such a cut takes the midpoint instead.
        let resolution = FAR_END_ULPS * f64::EPSILON * magnitude(pa, pb);
        if t1 >= length - resolution {
            return self.cut_midpoint(piece, head);
        }
        let Some(v) = self.cut_inside(piece, head, a, forward, t1) else {
            return;
        };
        self.finish_or_push(a, v, segment);
        self.push(v, b, segment);
    }

    /// Inserts the midpoint of the piece and queues both halves. On a segment with a
    /// small-angle apex the cut moves to the coarsest dyadic distance from the apex in the
    /// middle third (Ruppert's shells): plain midpoints there chase each other forever.
    fn cut_midpoint(&mut self, piece: Piece, hint: u32) {
        let Piece { a, b, segment } = piece;
        let (pa, pb) = (self.point(a), self.point(b));
        let length = distance(pa, pb);
        let at_apex = self.segment_apex[segment as usize] != EMPTY;
        let t = if at_apex {
            self.snapped_cut(piece, length / 3.0, 2.0 * length / 3.0, true, false)
                .map_or(0.5, |t| t / length)
        } else {
            0.5
        };
        let p = self.point_at(piece, a, t * length);
        let Some(v) = self.insert_steiner(p, hint, piece) else {
            return;
        };
        self.push(v, b, segment);
        self.push(a, v, segment);
    }

    /// The point at distance `t` from `end` (an end of `piece`) towards the other end,
    /// computed on the unit's own line (from the unit's two ends), and at least
    /// `CUT_MARGIN` of ρ from both ends of the piece.
    ///
    /// Why the unit's line: every Steiner point of a unit then lies within rounding of
    /// one straight line however deeply it is cut, so noding's guarantee that no other
    /// vertex comes within ρ of the unit keeps holding for all its pieces. Computed from
    /// the piece's own ends, each generation of cuts would drift by another rounding.
    /// Why the margin: a cut a few ulps from an end leaves a piece that rounding cannot
    /// split any more; one a sixteenth of ρ long is Gabriel and needs no split.
    fn point_at(&self, piece: Piece, end: u32, t: f64) -> [f64; 2] {
        let other = if end == piece.a { piece.b } else { piece.a };
        let (pe, po) = (self.point(end), self.point(other));
        let length = distance(pe, po);
        let margin = (CUT_MARGIN * self.snap).min(0.25 * length);
        let t = t.clamp(margin, length - margin);
        let [u0, u1] = self.unit_ends[piece.segment as usize];
        let p0 = self.point(u0);
        let d = sub(self.point(u1), p0);
        let len2 = dot(d, d);
        let (se, so) = (dot(sub(pe, p0), d) / len2, dot(sub(po, p0), d) / len2);
        add(p0, scale(d, se + (so - se) * (t / length)))
    }

    /// Embeds `piece` through a path of mesh edges from one end to the other whose
    /// vertices lie within δ of its unit and within its stretch of the unit (breadth
    /// first, so the fewest edges). For the pieces no cut can split: those no longer
    /// than ρ that are not edges because a vertex of a tight cluster sits within
    /// rounding of an end, and cuts that land on an existing vertex off the piece.
    /// Such a chain meets the definition of an embedded segment (`precision.rs`). A piece
    /// without such a path is given up and counted; the final check then names its
    /// segment.
    fn embed_by_path(&mut self, piece: Piece) {
        let Piece { a, b, segment } = piece;
        let (found, reached) = self.path_near_unit(piece);
        self.path_work += reached as u64;
        match found {
            Some(path) => {
                self.stats.embedded_by_path += 1;
                for pair in path.windows(2) {
                    self.mark(pair[0], pair[1], segment);
                }
            }
            None => {
                self.stats.unembedded_pieces += 1;
                self.unembedded.push(Piece { a, b, segment });
            }
        }
    }

    /// The path of `embed_by_path`, if one is found among the first `PATH_SEARCH_LIMIT`
    /// vertices reached, and how many were reached (work, for the work budget).
    fn path_near_unit(&self, piece: Piece) -> (Option<Vec<u32>>, usize) {
        let m = &self.tri.mesh;
        let [u0, u1] = self.unit_ends[piece.segment as usize];
        let (p0, p1) = (m.point(u0), m.point(u1));
        let (pa, pb) = (m.point(piece.a), m.point(piece.b));
        let d = sub(p1, p0);
        let len = dot(d, d).sqrt();
        let tolerance = self.chain_tolerance;
        let along = |x: [f64; 2]| dot(sub(x, p0), d) / len;
        let (sa, sb) = (along(pa), along(pb));
        let (lo, hi) = (sa.min(sb) - tolerance, sa.max(sb) + tolerance);
        let near = |v: u32| {
            if v == GHOST {
                return false;
            }
            let x = m.point(v);
            let off = (d[0] * (x[1] - p0[1]) - d[1] * (x[0] - p0[0])).abs() / len;
            let s = along(x);
            off <= tolerance && s >= lo && s <= hi
        };
        // Breadth first; `parent` of each vertex reached (a map: a cluster can hold
        // thousands of vertices within δ of the unit).
        let mut queue: Vec<u32> = vec![piece.a];
        let mut parent: FastMap<u32, u32> = FastMap::default();
        parent.insert(piece.a, EMPTY);
        let mut head = 0;
        while head < queue.len() && queue.len() < PATH_SEARCH_LIMIT {
            let x = queue[head];
            head += 1;
            for e in m.outgoing(x) {
                let y = m.dest(e);
                if parent.contains_key(&y) || !(y == piece.b || near(y)) {
                    continue;
                }
                parent.insert(y, x);
                queue.push(y);
                if y == piece.b {
                    let mut path = vec![y];
                    let mut at = x;
                    while at != EMPTY {
                        path.push(at);
                        at = parent[&at];
                    }
                    return (Some(path), queue.len());
                }
            }
        }
        (None, queue.len())
    }

    /// Inserts a point on the piece at distance `t` from `end` along `dir`, pulled towards
    /// `end` until the exact incircle test puts it strictly inside the endpoint circle.
    ///
    /// Why the pull: Q1 computed in floating point lands on the circle or just outside it
    /// half of the time, and then [end, Q1] need not become an edge. A pull of a few ulps
    /// keeps the guarantee at no cost in points.
    fn cut_inside(
        &mut self,
        piece: Piece,
        endpoint_tri: u32,
        end: u32,
        dir: [f64; 2],
        t: f64,
    ) -> Option<u32> {
        let _ = dir; // the direction is the piece's own; points come from its unit's line
        let pe = self.point(end);
        let mut fraction = 1.0 - f64::EPSILON;
        while fraction > 0.4 {
            let p = self.point_at(piece, end, t * fraction);
            if p != pe && self.strictly_inside(endpoint_tri, p) {
                return self.insert_steiner(p, endpoint_tri, piece);
            }
            fraction = 1.0 - (1.0 - fraction) * 4.0;
        }
        self.stats.fallback_midpoints += 1;
        let half = 0.5 * distance(self.point(piece.a), self.point(piece.b));
        let p = self.point_at(piece, piece.a, half);
        self.insert_steiner(p, endpoint_tri, piece)
    }

    fn strictly_inside(&self, t: u32, p: [f64; 2]) -> bool {
        let [a, b, c] = self.tri.mesh.corners(t);
        let m = &self.tri.mesh;
        incircle(m.point(a), m.point(b), m.point(c), p) > 0.0
    }

    /// Inserts `p` (or reuses the vertex already there) and re-queues the finished edges
    /// the insertion flipped away.
    ///
    /// A vertex already at `p` is used when it lies strictly within the piece's stretch
    /// (the caller then splits the piece there, which is progress). Otherwise, or when `p`
    /// is an end of the piece, no split is possible: the piece is embedded along a path
    /// (`embed_by_path`) and `None` tells the caller that it is done with it.
    fn insert_steiner(&mut self, p: [f64; 2], hint: u32, piece: Piece) -> Option<u32> {
        let segment = piece.segment;
        let v = match locate(&self.tri.mesh, hint, p) {
            Location::OnVertex(w) if w != piece.a && w != piece.b && self.within(piece, w) => w,
            Location::OnVertex(_) => {
                self.embed_by_path(piece);
                return None;
            }
            loc => {
                let v = self.tri.mesh.coords.len() as u32;
                self.tri.mesh.coords.push(p);
                self.tri.mesh.vertex_edge.push(EMPTY);
                self.tri.inserter.insert_at(&mut self.tri.mesh, v, loc);
                self.steiner_unit.push(segment);
                self.stats.steiner_points += 1;
                v
            }
        };
        self.requeue_removed(segment);
        Some(v)
    }

    /// Re-queues finished edges that the last insertion (a cut on unit `by`) removed;
    /// their segments, and `by`, count as contested from then on. `by` too: its further
    /// cuts otherwise ignore the neighbour they crowd, land beside its points and destroy
    /// its pieces again (1 cm breaklines of the tests, before overlap cuts were aligned
    /// too: 34 points without, 26 with).
    fn requeue_removed(&mut self, by: u32) {
        let mut removed = self.tri.inserter.take_removed();
        for &[u, w] in &removed {
            if let Some(segment) = self.finished.remove(u, w) {
                self.stats.segments_requeued += 1;
                self.contested[segment as usize] = true;
                self.contested[by as usize] = true;
                self.push(u.min(w), u.max(w), segment);
                let edge = [u.min(w), u.max(w)];
                while let Some(k) = self.shared.iter().position(|&(e, _)| e == edge) {
                    let (_, other) = self.shared.swap_remove(k);
                    self.push(edge[0], edge[1], other);
                }
            }
        }
        removed.clear();
        self.tri.inserter.give_back_removed(removed);
    }

    /// Whether vertex `w` lies strictly between the ends of `piece` along its unit, and
    /// within δ of the unit.
    ///
    /// Along the unit's direction, not the piece's: a piece a few ρ long between vertices
    /// up to δ off the line points almost anywhere, and two such pieces could each hold
    /// the other's end "between" theirs (cut at one, then at the other, forever). Along
    /// one direction per unit, every split strictly shrinks the piece's interval.
    fn within(&self, piece: Piece, w: u32) -> bool {
        let (pa, pb, pw) = (self.point(piece.a), self.point(piece.b), self.point(w));
        let [u0, u1] = self.unit_ends[piece.segment as usize];
        let (p0, p1) = (self.point(u0), self.point(u1));
        let e = sub(p1, p0);
        let (s, end) = (dot(sub(pw, pa), e), dot(sub(pb, pa), e));
        let between = if end > 0.0 {
            s > 0.0 && s < end
        } else {
            s < 0.0 && s > end
        };
        let off = (e[0] * (pw[1] - p0[1]) - e[1] * (pw[0] - p0[0])).abs() / dot(e, e).sqrt();
        between && off <= self.chain_tolerance
    }

    fn finish_or_push(&mut self, a: u32, b: u32, segment: u32) {
        if self.tri.mesh.find_edge(a, b).is_some() {
            self.mark(a, b, segment);
        } else {
            self.stats.guarantee_misses += 1;
            self.push(a, b, segment);
        }
    }

    /// Files edge ab as embedded for unit `segment`. An edge that another unit embedded
    /// already (paths through a shared cluster) is listed for this unit in `shared` too.
    fn mark(&mut self, a: u32, b: u32, segment: u32) {
        let (u, w) = (a.min(b), a.max(b));
        match self.finished.get(u, w) {
            None => self.finished.insert_if_absent(u, w, segment),
            Some(other) if other != segment && !self.shared.contains(&([u, w], segment)) => {
                self.shared.push(([u, w], segment))
            }
            Some(_) => {}
        }
    }

    fn push(&mut self, a: u32, b: u32, segment: u32) {
        if a != b {
            self.remain.push(Piece { a, b, segment });
        }
    }

    fn point(&self, v: u32) -> [f64; 2] {
        self.tri.mesh.point(v)
    }
}

/// Units ordered along the Hilbert curve of their midpoints, then by ids. Orientation and
/// order depend only on the set of segments, so swapping endpoints or shuffling the input
/// gives the same mesh bit for bit. The stack pops from the end, so the order is reversed.
fn canonical_pieces(coords: &[[f64; 2]], units: &[[u32; 2]]) -> Vec<Piece> {
    let mids: Vec<[f64; 2]> = units
        .iter()
        .map(|&[a, b]| scale(add(coords[a as usize], coords[b as usize]), 0.5))
        .collect();
    let ids: Vec<u32> = (0..units.len() as u32).collect();
    let keys = hilbert_keys(&mids, &ids);
    let mut keyed: Vec<(u64, u32, u32, u32)> = units
        .iter()
        .zip(keys)
        .enumerate()
        .map(|(i, (&[a, b], k))| (k, a, b, i as u32))
        .collect();
    keyed.sort_unstable();
    keyed
        .into_iter()
        .rev()
        .map(|(_, a, b, segment)| Piece { a, b, segment })
        .collect()
}

/// The coarsest dyadic value strictly inside (lo, hi), if the interval is wide enough
/// against the numbers' resolution.
fn dyadic_in(lo: f64, hi: f64) -> Option<f64> {
    let mut grid = power_of_two_below(hi - lo);
    for _ in 0..4 {
        if let Some(r) = coarsest_dyadic_in(lo, hi, grid) {
            return Some(r);
        }
        grid *= 0.5;
    }
    None
}

/// Whether the closed segment p–q comes within `radius` of `centre` (with a relative
/// slack: a triangle too many only costs the search a step).
fn segment_meets_disc(p: [f64; 2], q: [f64; 2], centre: [f64; 2], radius: f64) -> bool {
    let limit = radius * radius * (1.0 + 1e-9);
    let d = sub(q, p);
    let w = sub(centre, p);
    let along = dot(w, d);
    let len2 = dot(d, d);
    if along <= 0.0 || len2 == 0.0 {
        dot(w, w) <= limit
    } else if along >= len2 {
        let v = sub(centre, q);
        dot(v, v) <= limit
    } else {
        // Squared distance to the line, |w × d|² / |d|², without the division.
        let cross = w[0] * d[1] - w[1] * d[0];
        cross * cross <= limit * len2
    }
}

/// Where `Refiner::fan_free_reach` searches: from `from` along unit `dir`, ignoring the
/// vertices in `skip`.
#[derive(Debug, Clone, Copy)]
struct Probe {
    from: [f64; 2],
    dir: [f64; 2],
    skip: [u32; 2],
}

/// State of `Refiner::fan_free_reach`: the fan searched for, a triangle to start walking
/// from, and the triangles seen and still to visit. A triangle was seen in the current
/// search when its `seen` entry is `epoch` (no clearing between searches: ~10 triangles
/// a search on clustered data).
#[derive(Debug, Default)]
struct ReachSearch {
    /// Triangles entered by all searches so far: work, counted with the flips against
    /// the work budget.
    work: u64,
    fan: u32,
    hint: u32,
    seen: Vec<u32>,
    epoch: u32,
    stack: Vec<u32>,
}

/// The rays of the small-angle apexes, grouped into *fans*: at each apex, the rays (units
/// whose `segment_apex` it is) sorted by direction and split wherever two consecutive
/// ones are `APEX_ANGLE` or more apart (across ±180° too). The rays of a fan are cut on
/// shared shells (`Refiner::cut_fan_piece`).
#[derive(Debug, Default)]
struct Fans {
    /// Fan of each unit, `EMPTY` for units without an apex.
    of_unit: Vec<u32>,
    /// (unit, its end away from the apex), grouped by fan, by unit id within one.
    rays: Vec<(u32, u32)>,
    /// Where each fan's rays start in `rays` (one more entry than fans).
    start: Vec<u32>,
    /// End of each unit away from its apex, `EMPTY` for units without an apex.
    far: Vec<u32>,
    /// Fans cut by the earlier rule (`Refiner::cut_etcm`): those with two rays less than
    /// `OVERLAP_ANGLE` apart (see there), and those with a ray that is a small-angle
    /// apex's at its other end too. Such a ray belongs to one fan only, so near its
    /// other end it is cut on shells about the wrong centre for the rays there, and the
    /// property tests found the two sets of shells chasing each other (a 1.5° fan whose
    /// ray meets another segment at 0.002° at its far end).
    earlier_rule: Vec<bool>,
}

impl Fans {
    fn new(
        coords: &[[f64; 2]],
        units: &[[u32; 2]],
        segment_apex: &[u32],
        two_apexes: &[bool],
    ) -> Self {
        let mut by_apex: Vec<(u32, f64, u32)> = units
            .iter()
            .zip(segment_apex)
            .enumerate()
            .filter(|&(_, (_, &c))| c != EMPTY)
            .map(|(u, (&[a, b], &c))| {
                let far = if c == a { b } else { a };
                let d = sub(coords[far as usize], coords[c as usize]);
                (c, d[1].atan2(d[0]), u as u32)
            })
            .collect();
        by_apex
            .sort_unstable_by(|x, y| x.0.cmp(&y.0).then(x.1.total_cmp(&y.1)).then(x.2.cmp(&y.2)));
        let mut of_unit = vec![EMPTY; units.len()];
        let mut earlier_rule_fans: Vec<u32> = Vec::new();
        let mut next = 0u32;
        for run in by_apex.chunk_by(|x, y| x.0 == y.0) {
            let first = next;
            let mut id = next;
            for (i, ray) in run.iter().enumerate() {
                if i > 0 && ray.1 - run[i - 1].1 >= APEX_ANGLE {
                    id += 1;
                }
                if (i > 0 && ray.1 - run[i - 1].1 < OVERLAP_ANGLE) || two_apexes[ray.2 as usize] {
                    earlier_rule_fans.push(id);
                }
                of_unit[ray.2 as usize] = id;
            }
            let wrap = run[0].1 + 2.0 * std::f64::consts::PI - run[run.len() - 1].1;
            if run.len() > 1 && wrap < OVERLAP_ANGLE {
                earlier_rule_fans.push(first);
            }
            if id > first && wrap < APEX_ANGLE {
                // The last fan continues the first one across ±180°.
                let last = run.iter().rev().take_while(|r| of_unit[r.2 as usize] == id);
                let last: Vec<u32> = last.map(|r| r.2).collect();
                for u in last {
                    of_unit[u as usize] = first;
                }
                for f in earlier_rule_fans.iter_mut().filter(|f| **f == id) {
                    *f = first;
                }
                next = id;
            } else {
                next = id + 1;
            }
        }
        let mut rays: Vec<(u32, u32, u32)> = by_apex
            .iter()
            .map(|&(c, _, u)| {
                let [a, b] = units[u as usize];
                (of_unit[u as usize], u, if c == a { b } else { a })
            })
            .collect();
        rays.sort_unstable();
        let mut far = vec![EMPTY; units.len()];
        for &(_, u, f) in &rays {
            far[u as usize] = f;
        }
        let mut start = vec![0u32; next as usize + 1];
        for &(f, _, _) in &rays {
            start[f as usize + 1] += 1;
        }
        for f in 0..next as usize {
            start[f + 1] += start[f];
        }
        let mut earlier_rule = vec![false; next as usize];
        for f in earlier_rule_fans {
            earlier_rule[f as usize] = true;
        }
        Fans {
            of_unit,
            rays: rays.into_iter().map(|(_, u, far)| (u, far)).collect(),
            start,
            far,
            earlier_rule,
        }
    }

    fn members(&self, fan: u32) -> &[(u32, u32)] {
        &self.rays[self.start[fan as usize] as usize..self.start[fan as usize + 1] as usize]
    }
}

/// The multiple of `grid` strictly inside (lo, hi) with the most trailing zero bits (the
/// coarsest, which neighbouring segments are most likely to share).
fn coarsest_dyadic_in(lo: f64, hi: f64, grid: f64) -> Option<f64> {
    let first = (lo / grid).floor() + 1.0;
    let last = (hi / grid).ceil() - 1.0;
    // grid >= width / 2, so at most a few multiples fit; anything else means the grid is
    // below the resolution of the numbers (or zero), and snapping is meaningless.
    let count = last - first;
    if !(0.0..=8.0).contains(&count) || !first.is_finite() || first.abs() > 1e15 {
        return None;
    }
    let mut best = first;
    for step in 1..=count as i64 {
        let k = first + step as f64;
        if (k as i64).trailing_zeros() > (best as i64).trailing_zeros() {
            best = k;
        }
    }
    let cut = best * grid;
    (cut > lo && cut < hi).then_some(cut)
}

/// Share of the fan-free reach, at its far end, in which fan cuts are snapped. The finer,
/// the closer to ETCM's full reach: on clustered data (1e5 points) 1/16 of the reach
/// added 8 % more points than 1/1024, 1/128 still 2 %; the fans need no coarser grid
/// (8 rays at 1°, 0.1°, 0.01°: 24, 16, 16 points for every share from 1/16 to 1e-6).
const FAN_SNAP_SHARE: f64 = 0.0009765625;

/// Cuts stay this share of ρ from a piece's ends (`Refiner::point_at`).
const CUT_MARGIN: f64 = 1.0 / 16.0;

/// Vertices `Refiner::path_near_unit` may reach before it gives up.
const PATH_SEARCH_LIMIT: usize = 4096;

/// Triangles one `fan_free_reach` search may enter before it settles for its floor.
const REACH_SEARCH_LIMIT: usize = 256;

/// Least share of the endpoint circle's reach a snapped cut keeps.
const PROGRESS_SHARE: f64 = 0.25;

/// Largest power of two not above `x` (x > 0).
fn power_of_two_below(x: f64) -> f64 {
    2f64.powi(x.log2().floor() as i32)
}

/// Smallest angle between constraint segments below which their shared vertex gets
/// concentric-shell cuts. Measured on the paper's data: at 60° a quarter of all segments
/// lose ETCM's reach for shell cuts and ETCM adds 8 % more points; at 5° only true slivers
/// of the constraint graph are affected and the count is ETCM's own, while fans down to
/// 0.01° stay aligned.
const APEX_ANGLE: f64 = 5.0 * std::f64::consts::PI / 180.0;

/// Rays of a fan closer than this (radians) are nearly overlapping segments, a few ulps
/// apart: radii that agree to rounding no longer keep one ray's points off the other's
/// pieces (that needs a radius mismatch below about r·θ²), and the fan rule's shared
/// shells chase each other by ulps. Such fans keep the earlier rule (`Refiner::cut_etcm`).
/// (Found by the property tests: two segments from one vertex to (100, 33.33…) and
/// (33.33…, 11.11…).)
const OVERLAP_ANGLE: f64 = 1e-6;

/// Sapidis' cut within this many ulps (of the piece's largest coordinate) of the far end
/// is taken as reaching it (see `cut_sapidis`).
const FAR_END_ULPS: f64 = 64.0;

/// Vertices where two of `segments` meet at less than `APEX_ANGLE`.
///
/// Only vertices that end two or more segments can qualify, so those are found first with a
/// degree count; their segment directions are then sorted by vertex and angle. (A map from
/// vertex to a vector of angles cost a heap allocation per vertex: 0.1 s at 1e6 points.)
fn small_angle_apexes(coords: &[[f64; 2]], segments: &[[u32; 2]]) -> FastSet<u32> {
    let mut degree = vec![0u8; coords.len()];
    for &[a, b] in segments {
        for v in [a, b] {
            degree[v as usize] = degree[v as usize].saturating_add(1);
        }
    }
    let mut directions: Vec<(u32, f64)> = Vec::new();
    for &[a, b] in segments {
        let (pa, pb) = (coords[a as usize], coords[b as usize]);
        if degree[a as usize] >= 2 {
            directions.push((a, (pb[1] - pa[1]).atan2(pb[0] - pa[0])));
        }
        if degree[b as usize] >= 2 {
            directions.push((b, (pa[1] - pb[1]).atan2(pa[0] - pb[0])));
        }
    }
    drop(degree);
    directions.sort_unstable_by(|x, y| x.0.cmp(&y.0).then(x.1.total_cmp(&y.1)));
    let mut apexes = FastSet::default();
    for run in directions.chunk_by(|x, y| x.0 == y.0) {
        let angles = run.iter().map(|&(_, angle)| angle);
        let wrap = run[0].1 + 2.0 * std::f64::consts::PI - run[run.len() - 1].1;
        let min_gap = angles
            .clone()
            .zip(angles.skip(1))
            .map(|(x, y)| y - x)
            .fold(wrap, f64::min);
        if run.len() >= 2 && min_gap < APEX_ANGLE {
            apexes.insert(run[0].0);
        }
    }
    apexes
}

/// How the piece from `a` towards `b` leaves `a`.
///
/// Rotating around `a`, the second corner of one triangle is the first corner of the next,
/// so each neighbour's side of the line a→b is computed once and carried over (this walk
/// runs twice per piece and was the hottest loop of refinement).
fn start_of(mesh: &Mesh, a: u32, b: u32) -> Start {
    let (pa, pb) = (mesh.point(a), mesh.point(b));
    let toward = sub(pb, pa);
    // Side of a→b of vertex x (ghosts have none).
    let side = |x: u32| {
        if x == GHOST {
            f64::NAN
        } else {
            orient2d(pa, mesh.point(x), pb)
        }
    };
    let mut carried: Option<(u32, f64)> = None;
    for e in mesh.outgoing(a) {
        let x = mesh.dest(e);
        if x == b {
            return Start::Edge;
        }
        if x == GHOST {
            carried = None;
            continue;
        }
        let ox = match carried {
            Some((v, o)) if v == x => o,
            _ => side(x),
        };
        // Test x before skipping ghosts: along a straight stretch of the hull, the edge
        // to the next collinear vertex leaves `a` inside a ghost triangle.
        if ox == 0.0 && dot(sub(mesh.point(x), pa), toward) > 0.0 {
            return Start::Through(x);
        }
        let y = mesh.dest(next_halfedge(e));
        if y == GHOST {
            carried = None;
            continue;
        }
        let oy = side(y);
        carried = Some((y, oy));
        if ox > 0.0 && oy < 0.0 {
            return Start::Crossing(e / 3);
        }
    }
    unreachable!("piece {a}→{b} leaves {a} through no triangle")
}

/// Length of the chord that the piece leaving `end` along unit `dir` cuts from the
/// circumcircle of triangle t (which has `end` as a corner): 2 d·(c − end), with the
/// circumcentre c computed relative to `end` for precision at UTM magnitudes.
fn chord_length(mesh: &Mesh, t: u32, end: u32, dir: [f64; 2]) -> f64 {
    let pe = mesh.point(end);
    let corners = mesh.corners(t);
    let k = corners
        .iter()
        .position(|&v| v == end)
        .expect("end is a corner");
    let p = sub(mesh.point(corners[(k + 1) % 3]), pe);
    let q = sub(mesh.point(corners[(k + 2) % 3]), pe);
    2.0 * dot(dir, circumcentre_from_origin(p, q))
}

/// Circumcentre of the triangle (0, p, q).
fn circumcentre_from_origin(p: [f64; 2], q: [f64; 2]) -> [f64; 2] {
    let d = 2.0 * (p[0] * q[1] - p[1] * q[0]);
    let (pp, qq) = (dot(p, p), dot(q, q));
    [(q[1] * pp - p[1] * qq) / d, (p[0] * qq - q[0] * pp) / d]
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn small_angle_apexes_are_the_vertices_with_a_narrow_gap() {
        // Vertex 0: segments at 0° and 3° (an apex). Vertex 4: at 0° and 90° (not one).
        // Vertex 7: one segment only. Vertex 9: 179° and 182°, 3° apart across atan2's ±180°
        // cut (an apex through the wrap-around gap).
        let deg = |d: f64| [d.to_radians().cos(), d.to_radians().sin()];
        let o = [50.0, 50.0];
        let at = |c: [f64; 2], d: f64| [c[0] + 10.0 * deg(d)[0], c[1] + 10.0 * deg(d)[1]];
        let p = [0.0, 0.0];
        let q = [100.0, 0.0];
        let coords = vec![
            p,
            at(p, 0.0),
            at(p, 3.0),
            [0.0, 100.0],
            o,
            at(o, 0.0),
            at(o, 90.0),
            [100.0, 100.0],
            [90.0, 90.0],
            q,
            at(q, 179.0),
            at(q, 182.0),
        ];
        let ids: Vec<u32> = (0..coords.len() as u32).collect();
        let tri = Triangulation::new(coords, &ids).unwrap();
        let segments = [[0, 1], [0, 2], [4, 5], [4, 6], [7, 8], [9, 10], [9, 11]];
        let mut apexes: Vec<u32> = small_angle_apexes(&tri.mesh.coords, &segments)
            .into_iter()
            .collect();
        apexes.sort_unstable();
        assert_eq!(apexes, vec![0, 9]);
    }
}
