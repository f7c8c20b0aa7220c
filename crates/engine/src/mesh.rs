//! Triangle mesh topology on flat arrays, in the style of delaunator.
//!
//! ```text
//!            c
//!           / \        Triangle t owns half-edges 3t, 3t+1, 3t+2, counter-clockwise.
//!   prev(e)/   \next(e) Half-edge e runs from `triangles[e]` to `triangles[next(e)]`.
//!         /  t  \      `halfedges[e]` is its twin in the neighbouring triangle.
//!        a---e-->b
//! ```
//!
//! (Corners and twins interleaved per triangle, one cache line per triangle read, made
//! the triangulation of 1e6 points 9 % slower: the index arithmetic costs more than the
//! second line, which the prefetcher streams in beside the first.)
//!
//! The convex hull is closed by *ghost triangles*: every hull edge a→b (interior on its
//! left) has a twin b→a in a triangle (b, a, GHOST) whose third vertex is the vertex at
//! infinity. Every half-edge therefore has a twin, rotation around any vertex is a closed
//! cycle, and insertion outside the hull is the same code as insertion inside (a ghost
//! triangle "contains" the open half-plane beyond its hull edge).

/// No half-edge / no triangle.
pub const EMPTY: u32 = u32::MAX;
/// The vertex at infinity of ghost triangles.
pub const GHOST: u32 = u32::MAX - 1;

#[inline]
pub fn next_halfedge(e: u32) -> u32 {
    if e % 3 == 2 {
        e - 2
    } else {
        e + 1
    }
}

#[inline]
pub fn prev_halfedge(e: u32) -> u32 {
    if e.is_multiple_of(3) {
        e + 2
    } else {
        e - 1
    }
}

/// Key of the undirected edge {a, b}, independent of direction.
#[inline]
pub fn edge_key(a: u32, b: u32) -> u64 {
    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
    ((lo as u64) << 32) | hi as u64
}

#[derive(Debug, Clone, Default)]
pub struct Mesh {
    /// Vertex coordinates; the index is the vertex id.
    pub coords: Vec<[f64; 2]>,
    /// Origin vertex of each half-edge (3 per triangle).
    pub triangles: Vec<u32>,
    /// Twin of each half-edge.
    pub halfedges: Vec<u32>,
    /// One half-edge leaving each vertex, `EMPTY` while the vertex is not in the mesh.
    /// Not maintained while `bulk_loading` (see `rebuild_vertex_edges`).
    pub vertex_edge: Vec<u32>,
    /// While set, `set_corners` skips `vertex_edge`: during the bulk build nothing rotates
    /// around vertices, and three scattered writes per rewritten triangle cost ~10 %.
    pub bulk_loading: bool,
}

impl Mesh {
    pub fn with_capacity(n_vertices: usize) -> Self {
        let n_half = 6 * n_vertices + 16;
        Mesh {
            coords: Vec::with_capacity(n_vertices),
            triangles: Vec::with_capacity(n_half),
            halfedges: Vec::with_capacity(n_half),
            vertex_edge: Vec::with_capacity(n_vertices),
            bulk_loading: false,
        }
    }

    #[inline]
    pub fn n_triangle_slots(&self) -> usize {
        self.triangles.len() / 3
    }

    #[inline]
    pub fn origin(&self, e: u32) -> u32 {
        self.triangles[e as usize]
    }

    #[inline]
    pub fn dest(&self, e: u32) -> u32 {
        self.triangles[next_halfedge(e) as usize]
    }

    #[inline]
    pub fn twin(&self, e: u32) -> u32 {
        self.halfedges[e as usize]
    }

    #[inline]
    pub fn point(&self, v: u32) -> [f64; 2] {
        self.coords[v as usize]
    }

    /// The three vertices of triangle t.
    #[inline]
    pub fn corners(&self, t: u32) -> [u32; 3] {
        let i = 3 * t as usize;
        [
            self.triangles[i],
            self.triangles[i + 1],
            self.triangles[i + 2],
        ]
    }

    #[inline]
    pub fn is_ghost(&self, t: u32) -> bool {
        self.corners(t).contains(&GHOST)
    }

    /// Appends an unlinked triangle slot and returns its index.
    pub fn push_triangle(&mut self) -> u32 {
        let t = self.n_triangle_slots() as u32;
        self.triangles.extend_from_slice(&[EMPTY; 3]);
        self.halfedges.extend_from_slice(&[EMPTY; 3]);
        t
    }

    /// Writes the corners of triangle t and points each real corner's `vertex_edge` at it.
    #[inline]
    pub fn set_corners(&mut self, t: u32, a: u32, b: u32, c: u32) {
        let e = 3 * t;
        for (k, v) in [a, b, c].into_iter().enumerate() {
            self.triangles[(e as usize) + k] = v;
            if v != GHOST && !self.bulk_loading {
                self.vertex_edge[v as usize] = e + k as u32;
            }
        }
    }

    /// Recomputes every `vertex_edge` in one sequential pass and ends bulk loading.
    pub fn rebuild_vertex_edges(&mut self) {
        for (e, &v) in self.triangles.iter().enumerate() {
            if v != GHOST {
                self.vertex_edge[v as usize] = e as u32;
            }
        }
        self.bulk_loading = false;
    }

    /// Makes half-edges e and f twins (either may be `EMPTY`).
    #[inline]
    pub fn link(&mut self, e: u32, f: u32) {
        if e != EMPTY {
            self.halfedges[e as usize] = f;
        }
        if f != EMPTY {
            self.halfedges[f as usize] = e;
        }
    }

    /// Half-edges leaving vertex v, counter-clockwise, ghost triangles included.
    pub fn outgoing(&self, v: u32) -> Outgoing<'_> {
        let start = self.vertex_edge[v as usize];
        Outgoing {
            mesh: self,
            start,
            current: start,
        }
    }

    /// The half-edge a→b, if a and b are joined by an edge.
    pub fn find_edge(&self, a: u32, b: u32) -> Option<u32> {
        self.outgoing(a).find(|&e| self.dest(e) == b)
    }

    /// Real (non-ghost) triangles as vertex triples.
    pub fn real_triangles(&self) -> impl Iterator<Item = [u32; 3]> + '_ {
        (0..self.n_triangle_slots() as u32)
            .map(|t| self.corners(t))
            .filter(|c| !c.contains(&GHOST))
    }
}

pub struct Outgoing<'a> {
    mesh: &'a Mesh,
    start: u32,
    current: u32,
}

impl Iterator for Outgoing<'_> {
    type Item = u32;

    fn next(&mut self) -> Option<u32> {
        if self.current == EMPTY {
            return None;
        }
        let e = self.current;
        // Rotate counter-clockwise: the twin of the half-edge that ends at v in this
        // triangle leaves v in the next triangle.
        let turned = self.mesh.twin(prev_halfedge(e));
        self.current = if turned == self.start { EMPTY } else { turned };
        Some(e)
    }
}

#[cfg(test)]
pub(crate) mod check {
    //! Topology validator used by the tests after every mutation.
    use super::*;

    pub fn topology(mesh: &Mesh) -> Result<(), String> {
        let n = mesh.triangles.len();
        for e in 0..n as u32 {
            let f = mesh.twin(e);
            if f == EMPTY || f as usize >= n {
                return Err(format!("half-edge {e} has no twin"));
            }
            if mesh.twin(f) != e {
                return Err(format!("twins of {e} and {f} disagree"));
            }
            if mesh.origin(e) != mesh.dest(f) || mesh.dest(e) != mesh.origin(f) {
                return Err(format!("half-edges {e} and {f} do not run opposite ways"));
            }
        }
        for (v, &e) in mesh.vertex_edge.iter().enumerate() {
            if e != EMPTY && mesh.origin(e) != v as u32 {
                return Err(format!("vertex_edge of {v} does not leave {v}"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn halfedge_cycles() {
        for t in 0..4u32 {
            let e = 3 * t;
            assert_eq!(next_halfedge(next_halfedge(next_halfedge(e))), e);
            assert_eq!(prev_halfedge(next_halfedge(e + 1)), e + 1);
        }
    }

    #[test]
    fn edge_key_ignores_direction() {
        assert_eq!(edge_key(3, 9), edge_key(9, 3));
        assert_ne!(edge_key(3, 9), edge_key(3, 8));
    }
}
