//! Point location by walking, and incremental Delaunay insertion by Lawson flips.
//!
//! Insertion splits the triangle (or edge) holding the new point and then restores the
//! empty-circle property by flipping, exactly as in Lawson's algorithm. Ghost triangles
//! take part like any other triangle: a point conflicts with a ghost when it lies
//! strictly on the outer side of the ghost's hull edge (the circle through two points and
//! the vertex at infinity is the half-plane). So insertion outside the hull needs no
//! special case, and the flips themselves extend the hull.

use crate::mesh::{next_halfedge, prev_halfedge, Mesh, EMPTY, GHOST};
use crate::predicates::{incircle, orient2d};

/// Where a point lies relative to the current mesh.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Location {
    /// Strictly inside a real triangle.
    Inside(u32),
    /// Strictly inside the half-edge (its triangle is real; its twin may be a ghost).
    OnEdge(u32),
    /// Exactly on an existing vertex.
    OnVertex(u32),
    /// Strictly beyond the hull edge of this ghost triangle.
    Outside(u32),
}

/// Scratch space reused across insertions, so a million insertions allocate nothing.
#[derive(Debug, Default)]
pub struct Inserter {
    stack: Vec<u32>,
    /// Edges removed by flips or splits since the last `take_removed`, when recording.
    removed: Vec<[u32; 2]>,
    pub record_removed: bool,
    /// Triangle to start the next walk from.
    pub hint: u32,
    pub flips: u64,
}

impl Inserter {
    /// The edges removed since the last call; hand the buffer back with
    /// `give_back_removed` so recording stays allocation-free.
    pub fn take_removed(&mut self) -> Vec<[u32; 2]> {
        std::mem::take(&mut self.removed)
    }

    pub fn give_back_removed(&mut self, buffer: Vec<[u32; 2]>) {
        debug_assert!(buffer.is_empty());
        self.removed = buffer;
    }
}

/// Is `p` in conflict with triangle t, i.e. strictly inside its circumcircle (for a
/// ghost: strictly beyond its hull edge)?
#[inline]
pub fn in_conflict(mesh: &Mesh, t: u32, p: [f64; 2]) -> bool {
    let [a, b, c] = mesh.corners(t);
    if a == GHOST {
        orient2d(mesh.point(b), mesh.point(c), p) > 0.0
    } else if b == GHOST {
        orient2d(mesh.point(c), mesh.point(a), p) > 0.0
    } else if c == GHOST {
        orient2d(mesh.point(a), mesh.point(b), p) > 0.0
    } else {
        incircle(mesh.point(a), mesh.point(b), mesh.point(c), p) > 0.0
    }
}

/// Visibility walk from real triangle `start` to `p`.
///
/// In a Delaunay triangulation the visibility walk cannot cycle (Edelsbrunner), so no
/// randomisation is needed; we only avoid stepping straight back through the edge we came in by.
pub fn locate(mesh: &Mesh, start: u32, p: [f64; 2]) -> Location {
    let mut t = start;
    let mut came_from = EMPTY;
    'walk: loop {
        let e0 = 3 * t;
        let mut zeros = [EMPTY; 3];
        let mut n_zeros = 0;
        for e in [e0, e0 + 1, e0 + 2] {
            if e == came_from {
                continue;
            }
            let o = orient2d(mesh.point(mesh.origin(e)), mesh.point(mesh.dest(e)), p);
            if o < 0.0 {
                let f = mesh.twin(e);
                let next = f / 3;
                if mesh.is_ghost(next) {
                    return Location::Outside(next);
                }
                t = next;
                came_from = f;
                continue 'walk;
            }
            if o == 0.0 {
                zeros[n_zeros] = e;
                n_zeros += 1;
            }
        }
        return classify_closed(mesh, t, zeros, n_zeros);
    }
}

/// `p` is in the closed triangle t; `zeros` are the edges it is collinear with.
fn classify_closed(mesh: &Mesh, t: u32, zeros: [u32; 3], n_zeros: usize) -> Location {
    match n_zeros {
        0 => Location::Inside(t),
        1 => Location::OnEdge(zeros[0]),
        _ => {
            // On two edge lines: the shared corner.
            let (e, f) = (zeros[0], zeros[1]);
            let v = if mesh.dest(e) == mesh.origin(f) {
                mesh.origin(f)
            } else {
                mesh.origin(e)
            };
            Location::OnVertex(v)
        }
    }
}

impl Inserter {
    /// Inserts vertex `v` (its coordinates already in `mesh.coords`) at `loc`, then restores
    /// the Delaunay property. Returns `false` (and changes nothing) for `OnVertex`.
    pub fn insert_at(&mut self, mesh: &mut Mesh, v: u32, loc: Location) -> bool {
        match loc {
            Location::Inside(t) | Location::Outside(t) => self.split_triangle(mesh, t, v),
            Location::OnEdge(e) => self.split_edge(mesh, e, v),
            Location::OnVertex(_) => return false,
        }
        self.legalize_all(mesh, v);
        true
    }

    /// (a, b, c) with v inside → (a, b, v), (b, c, v), (c, a, v).
    fn split_triangle(&mut self, mesh: &mut Mesh, t: u32, v: u32) {
        let [a, b, c] = mesh.corners(t);
        let e = 3 * t;
        let (out_ab, out_bc, out_ca) = (mesh.twin(e), mesh.twin(e + 1), mesh.twin(e + 2));
        let t1 = mesh.push_triangle();
        let t2 = mesh.push_triangle();
        mesh.set_corners(t, a, b, v);
        mesh.set_corners(t1, b, c, v);
        mesh.set_corners(t2, c, a, v);
        mesh.link(e, out_ab);
        mesh.link(3 * t1, out_bc);
        mesh.link(3 * t2, out_ca);
        mesh.link(e + 1, 3 * t1 + 2);
        mesh.link(3 * t1 + 1, 3 * t2 + 2);
        mesh.link(3 * t2 + 1, e + 2);
        self.stack.extend_from_slice(&[e, 3 * t1, 3 * t2]);
        // Splitting a ghost leaves one real triangle among the three.
        self.hint = [t, t1, t2]
            .into_iter()
            .find(|&k| !mesh.is_ghost(k))
            .unwrap_or(t);
    }

    /// v strictly inside half-edge e = u→w of (u, w, a), twin in (w, u, b):
    /// → (u, v, a), (v, w, a), (w, v, b), (v, u, b).
    fn split_edge(&mut self, mesh: &mut Mesh, e: u32, v: u32) {
        let f = mesh.twin(e);
        let (t, s) = (e / 3, f / 3);
        let (u, w) = (mesh.origin(e), mesh.dest(e));
        let a = mesh.origin(prev_halfedge(e));
        let b = mesh.origin(prev_halfedge(f));
        if self.record_removed {
            self.removed.push([u, w]);
        }
        let out_wa = mesh.twin(next_halfedge(e));
        let out_au = mesh.twin(prev_halfedge(e));
        let out_ub = mesh.twin(next_halfedge(f));
        let out_bw = mesh.twin(prev_halfedge(f));
        let t1 = mesh.push_triangle();
        let s1 = mesh.push_triangle();
        // t = (a, u, v), t1 = (w, a, v), s = (b, w, v), s1 = (u, b, v): edge opposite v first.
        mesh.set_corners(t, a, u, v);
        mesh.set_corners(t1, w, a, v);
        mesh.set_corners(s, b, w, v);
        mesh.set_corners(s1, u, b, v);
        let (et, et1, es, es1) = (3 * t, 3 * t1, 3 * s, 3 * s1);
        mesh.link(et, out_au);
        mesh.link(et1, out_wa);
        mesh.link(es, out_bw);
        mesh.link(es1, out_ub);
        mesh.link(et + 1, es1 + 2); // u→v with v→u
        mesh.link(et1 + 1, et + 2); // a→v with v→a
        mesh.link(et1 + 2, es + 1); // v→w with w→v
        mesh.link(es1 + 1, es + 2); // b→v with v→b
        self.stack.extend_from_slice(&[et, et1, es, es1]);
        self.hint = if mesh.is_ghost(t) { t1 } else { t };
    }

    /// Flips until every edge opposite v is locally Delaunay.
    fn legalize_all(&mut self, mesh: &mut Mesh, v: u32) {
        while let Some(e) = self.stack.pop() {
            // e is the half-edge opposite v in a triangle (x, y, v).
            let f = mesh.twin(e);
            let p = mesh.point(v);
            if !in_conflict(mesh, f / 3, p) {
                continue;
            }
            self.flip(mesh, e, f);
        }
        if mesh.bulk_loading {
            // The split and every flip left `hint` on a real triangle next to v.
            return;
        }
        let t = mesh.vertex_edge[v as usize] / 3;
        self.hint = if mesh.is_ghost(t) {
            self.real_neighbour(mesh, v)
        } else {
            t
        };
    }

    fn real_neighbour(&self, mesh: &Mesh, v: u32) -> u32 {
        mesh.outgoing(v)
            .map(|e| e / 3)
            .find(|&t| !mesh.is_ghost(t))
            .unwrap_or(0)
    }

    /// Flips e = x→y of (x, y, v) with its twin y→x of (y, x, q) into (v, x, q), (q, y, v),
    /// and queues the two edges newly opposite v.
    fn flip(&mut self, mesh: &mut Mesh, e: u32, f: u32) {
        let (t, s) = (e / 3, f / 3);
        let (x, y) = (mesh.origin(e), mesh.dest(e));
        let v = mesh.origin(prev_halfedge(e));
        let q = mesh.origin(prev_halfedge(f));
        if self.record_removed {
            self.removed.push([x, y]);
        }
        self.flips += 1;
        let out_yv = mesh.twin(next_halfedge(e));
        let out_vx = mesh.twin(prev_halfedge(e));
        let out_xq = mesh.twin(next_halfedge(f));
        let out_qy = mesh.twin(prev_halfedge(f));
        // t = (x, q, v): edge x→q opposite v. s = (q, y, v): edge q→y opposite v.
        mesh.set_corners(t, x, q, v);
        mesh.set_corners(s, q, y, v);
        let (et, es) = (3 * t, 3 * s);
        mesh.link(et, out_xq);
        mesh.link(et + 1, es + 2); // q→v / v→q
        mesh.link(et + 2, out_vx);
        mesh.link(es, out_qy);
        mesh.link(es + 1, out_yv);
        self.stack.push(et);
        self.stack.push(es);
        // Keep the walk start on a real triangle next to the new vertex.
        if !mesh.is_ghost(t) {
            self.hint = t;
        } else if !mesh.is_ghost(s) {
            self.hint = s;
        }
    }
}
