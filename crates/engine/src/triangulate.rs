//! Delaunay triangulation of a point set by incremental insertion in BRIO order.

use crate::control::{Control, Poll};
use crate::error::Error;
use crate::insert::{locate, Inserter};
use crate::mesh::{Mesh, EMPTY, GHOST};
use crate::order::brio_order;
use crate::predicates::orient2d;

/// A Delaunay mesh and the insertion state needed to keep adding points to it.
#[derive(Debug)]
pub struct Triangulation {
    pub mesh: Mesh,
    pub inserter: Inserter,
}

impl Triangulation {
    /// Triangulates the points `ids` of `coords` (which must be pairwise distinct).
    /// Points not listed stay in `coords` but out of the mesh.
    pub fn new(coords: Vec<[f64; 2]>, ids: &[u32]) -> Result<Self, Error> {
        let order = brio_order(&coords, ids);
        Self::build(coords, &order, &Control::none())
    }

    /// Triangulates all of `coords` (pairwise distinct), inserting them in the order given.
    ///
    /// For callers that have put the points in insertion order themselves (the pipeline
    /// stores them in BRIO order): vertex ids then follow the Hilbert curve, so the
    /// coordinates a walk or a flip reads sit next to each other in memory, and so do the
    /// neighbours that refinement's rotations visit.
    pub fn in_given_order(coords: Vec<[f64; 2]>, control: &Control) -> Result<Self, Error> {
        let order: Vec<u32> = (0..coords.len() as u32).collect();
        Self::build(coords, &order, control)
    }

    /// Room is made for as many vertices as `coords` has capacity: callers that will add
    /// points (refinement) reserve it there, so that the mesh arrays never move while
    /// they grow. A move of a block on huge pages splits them back into small ones.
    fn build(coords: Vec<[f64; 2]>, order: &[u32], control: &Control) -> Result<Self, Error> {
        let mut mesh = Mesh::with_capacity(coords.capacity());
        mesh.vertex_edge.resize(coords.len(), EMPTY);
        mesh.coords = coords;
        let seed = first_triangle(&mesh.coords, order)?;
        build_seed(&mut mesh, seed);
        mesh.bulk_loading = true;
        let mut tri = Triangulation {
            mesh,
            inserter: Inserter::default(),
        };
        let mut poll = Poll::default();
        for &v in order {
            if !seed.contains(&v) {
                tri.insert_vertex(v);
                poll.tick(control)?;
            }
        }
        tri.mesh.rebuild_vertex_edges();
        tri.inserter.hint = (0..tri.mesh.n_triangle_slots() as u32)
            .find(|&t| !tri.mesh.is_ghost(t))
            .expect("a real triangle");
        Ok(tri)
    }

    /// Inserts the existing vertex `v` (whose coordinates are in `mesh.coords`).
    /// Returns `false` if a vertex already sits at that position.
    pub fn insert_vertex(&mut self, v: u32) -> bool {
        let p = self.mesh.point(v);
        let loc = locate(&self.mesh, self.inserter.hint, p);
        self.inserter.insert_at(&mut self.mesh, v, loc)
    }

    /// Appends a new vertex at `p`, inserts it starting the walk at `hint`, and returns its id.
    pub fn add_vertex(&mut self, p: [f64; 2], hint: u32) -> u32 {
        let v = self.mesh.coords.len() as u32;
        self.mesh.coords.push(p);
        self.mesh.vertex_edge.push(EMPTY);
        self.inserter.hint = hint;
        let inserted = self.insert_vertex(v);
        debug_assert!(
            inserted,
            "new vertex {v} at {p:?} coincides with an existing one"
        );
        v
    }
}

/// The first three points of `order` that are not collinear, counter-clockwise.
fn first_triangle(coords: &[[f64; 2]], order: &[u32]) -> Result<[u32; 3], Error> {
    if order.len() < 3 {
        return Err(Error::TooFewPoints {
            distinct: order.len(),
        });
    }
    let (a, b) = (order[0], order[1]);
    let (pa, pb) = (coords[a as usize], coords[b as usize]);
    for &c in &order[2..] {
        let o = orient2d(pa, pb, coords[c as usize]);
        if o > 0.0 {
            return Ok([a, b, c]);
        }
        if o < 0.0 {
            return Ok([b, a, c]);
        }
    }
    Err(Error::AllCollinear {
        n_points: order.len(),
    })
}

/// One real triangle (a, b, c) and the three ghosts around it.
fn build_seed(mesh: &mut Mesh, [a, b, c]: [u32; 3]) {
    for _ in 0..4 {
        mesh.push_triangle();
    }
    mesh.set_corners(0, a, b, c);
    mesh.set_corners(1, b, a, GHOST);
    mesh.set_corners(2, c, b, GHOST);
    mesh.set_corners(3, a, c, GHOST);
    // Hull edges with their ghost twins.
    mesh.link(0, 3);
    mesh.link(1, 6);
    mesh.link(2, 9);
    // Ghost to ghost: x→GHOST with GHOST→x.
    mesh.link(4, 11);
    mesh.link(7, 5);
    mesh.link(10, 8);
}

#[cfg(test)]
mod test {
    use super::*;
    use crate::mesh::check;
    use crate::predicates::incircle;

    fn assert_delaunay(mesh: &Mesh) {
        check::topology(mesh).unwrap();
        for t in 0..mesh.n_triangle_slots() as u32 {
            if mesh.is_ghost(t) {
                continue;
            }
            let [a, b, c] = mesh.corners(t);
            let (pa, pb, pc) = (mesh.point(a), mesh.point(b), mesh.point(c));
            assert!(orient2d(pa, pb, pc) > 0.0, "triangle {t} not CCW");
            for e in 3 * t..3 * t + 3 {
                let f = mesh.twin(e);
                let q = mesh.origin(crate::mesh::prev_halfedge(f));
                if q != GHOST {
                    assert!(
                        incircle(pa, pb, pc, mesh.point(q)) <= 0.0,
                        "edge {e} not Delaunay"
                    );
                }
            }
        }
    }

    fn lcg_points(n: usize, seed: u64, offset: [f64; 2], scale: f64) -> Vec<[f64; 2]> {
        let mut s = seed;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..n)
            .map(|_| [offset[0] + next() * scale, offset[1] + next() * scale])
            .collect()
    }

    fn triangulate_all(pts: Vec<[f64; 2]>) -> Triangulation {
        let ids: Vec<u32> = (0..pts.len() as u32).collect();
        Triangulation::new(pts, &ids).unwrap()
    }

    #[test]
    fn random_points_are_delaunay() {
        let tri = triangulate_all(lcg_points(2000, 7, [0.0, 0.0], 1000.0));
        assert_delaunay(&tri.mesh);
        // n vertices: 2n - 2 triangles including ghosts.
        assert_eq!(tri.mesh.n_triangle_slots(), 2 * 2000 - 2);
    }

    #[test]
    fn utm_millimetre_points_are_delaunay() {
        let pts = lcg_points(3000, 11, [500_000.0, 5_000_000.0], 0.5);
        assert_delaunay(&triangulate_all(pts).mesh);
    }

    #[test]
    fn grid_is_delaunay() {
        let mut pts = vec![];
        for i in 0..30 {
            for j in 0..30 {
                pts.push([i as f64, j as f64]);
            }
        }
        let tri = triangulate_all(pts);
        assert_delaunay(&tri.mesh);
        assert_eq!(tri.mesh.real_triangles().count(), 2 * 29 * 29);
    }

    #[test]
    fn collinear_start_then_off_line() {
        let mut pts: Vec<[f64; 2]> = (0..50).map(|i| [i as f64, 2.0 * i as f64]).collect();
        pts.push([3.0, -1.0]);
        pts.push([-3.0, 10.0]);
        assert_delaunay(&triangulate_all(pts).mesh);
    }

    #[test]
    fn all_collinear_is_an_error() {
        let pts: Vec<[f64; 2]> = (0..10).map(|i| [i as f64, i as f64]).collect();
        let ids: Vec<u32> = (0..10).collect();
        assert!(matches!(
            Triangulation::new(pts, &ids),
            Err(Error::AllCollinear { n_points: 10 })
        ));
    }
}
