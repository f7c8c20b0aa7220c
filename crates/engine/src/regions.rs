//! Regions of a triangulation cut by barrier edges (coastlines, survey boundaries): two
//! triangles sharing an edge that is not a barrier are in the same region.
//!
//! After conforming refinement every coastline is a chain of mesh edges, so a flood fill
//! that never crosses one labels land and water apart; deciding which label is water is
//! the caller's business.

/// Undirected edge key.
#[inline]
fn edge_key(a: u32, b: u32) -> u64 {
    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
    (u64::from(lo) << 32) | u64::from(hi)
}

/// Region label per triangle, numbered 0, 1, … in order of each region's lowest triangle
/// index. Edges are undirected vertex pairs; an edge shared by more than two triangles joins
/// them all. Barrier edges that are no edge of any triangle change nothing; a repeated
/// vertex in a triangle makes no edge of itself.
pub fn triangle_regions(triangles: &[[u32; 3]], barrier_edges: &[[u32; 2]]) -> Vec<u32> {
    const UNSET: u32 = u32::MAX;
    let incident = Incidence::new(triangles);
    let mut barriers: Vec<u64> = barrier_edges.iter().map(|e| edge_key(e[0], e[1])).collect();
    barriers.sort_unstable();
    barriers.dedup();
    let is_barrier =
        |a: u32, b: u32| !barriers.is_empty() && barriers.binary_search(&edge_key(a, b)).is_ok();

    let mut label = vec![UNSET; triangles.len()];
    let mut stack = Vec::new();
    let mut n_regions = 0;
    // Seeds taken in index order make each region's label follow its lowest triangle.
    for seed in 0..triangles.len() {
        if label[seed] != UNSET {
            continue;
        }
        label[seed] = n_regions;
        stack.push(seed as u32);
        while let Some(t) = stack.pop() {
            let tri = triangles[t as usize];
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                if a == b || is_barrier(a, b) {
                    continue;
                }
                for &s in incident.of(a) {
                    if label[s as usize] == UNSET && triangles[s as usize].contains(&b) {
                        label[s as usize] = n_regions;
                        stack.push(s);
                    }
                }
            }
        }
        n_regions += 1;
    }
    label
}

/// The triangles around each vertex, in compressed rows (counting sort by vertex).
struct Incidence {
    start: Vec<u32>,
    triangles: Vec<u32>,
}

impl Incidence {
    fn new(triangles: &[[u32; 3]]) -> Self {
        assert!(
            triangles.len() < (u32::MAX / 3) as usize,
            "too many triangles"
        );
        let n_vertices = triangles
            .iter()
            .flatten()
            .map(|&v| v as usize + 1)
            .max()
            .unwrap_or(0);
        let mut start = vec![0u32; n_vertices + 1];
        for tri in triangles {
            for &v in tri {
                start[v as usize + 1] += 1;
            }
        }
        for v in 0..n_vertices {
            start[v + 1] += start[v];
        }
        let mut fill = start.clone();
        let mut out = vec![0u32; start[n_vertices] as usize];
        for (t, tri) in triangles.iter().enumerate() {
            for &v in tri {
                out[fill[v as usize] as usize] = t as u32;
                fill[v as usize] += 1;
            }
        }
        Incidence {
            start,
            triangles: out,
        }
    }

    #[inline]
    fn of(&self, v: u32) -> &[u32] {
        let v = v as usize;
        if v + 1 >= self.start.len() {
            return &[];
        }
        &self.triangles[self.start[v] as usize..self.start[v + 1] as usize]
    }
}

#[cfg(test)]
mod test {
    use super::*;
    use proptest::prelude::*;

    /// Union–find over every pair of triangles sharing a non-barrier edge, then labels by
    /// lowest member: independent of the flood fill and the incidence rows.
    fn brute_regions(triangles: &[[u32; 3]], barriers: &[[u32; 2]]) -> Vec<u32> {
        let n = triangles.len();
        let mut parent: Vec<usize> = (0..n).collect();
        fn find(parent: &mut [usize], mut x: usize) -> usize {
            while parent[x] != x {
                parent[x] = parent[parent[x]];
                x = parent[x];
            }
            x
        }
        let edges = |t: &[u32; 3]| {
            (0..3)
                .map(|k| (t[k], t[(k + 1) % 3]))
                .filter(|(a, b)| a != b)
                .map(|(a, b)| (a.min(b), a.max(b)))
                .collect::<Vec<_>>()
        };
        let blocked = |e: (u32, u32)| {
            barriers
                .iter()
                .any(|b| (b[0].min(b[1]), b[0].max(b[1])) == e)
        };
        for i in 0..n {
            for j in i + 1..n {
                let shared = edges(&triangles[i])
                    .into_iter()
                    .any(|e| !blocked(e) && edges(&triangles[j]).contains(&e));
                if shared {
                    let (ri, rj) = (find(&mut parent, i), find(&mut parent, j));
                    parent[ri.max(rj)] = ri.min(rj);
                }
            }
        }
        let mut label_of_root = vec![u32::MAX; n];
        let mut next = 0;
        (0..n)
            .map(|t| {
                let r = find(&mut parent, t);
                if label_of_root[r] == u32::MAX {
                    label_of_root[r] = next;
                    next += 1;
                }
                label_of_root[r]
            })
            .collect()
    }

    /// A strip of 2·n triangles over vertices 0..2n+2 (bottom row even, top row odd).
    fn strip(n: u32) -> Vec<[u32; 3]> {
        (0..n)
            .flat_map(|i| {
                let (a, b, c, d) = (2 * i, 2 * i + 2, 2 * i + 3, 2 * i + 1);
                [[a, b, c], [a, c, d]]
            })
            .collect()
    }

    #[test]
    fn empty() {
        assert!(triangle_regions(&[], &[]).is_empty());
        assert!(triangle_regions(&[], &[[0, 1]]).is_empty());
    }

    #[test]
    fn one_region_without_barriers() {
        assert_eq!(triangle_regions(&strip(4), &[]), vec![0; 8]);
    }

    #[test]
    fn barriers_cut_the_strip_either_way_round() {
        // Cut between quads 1 and 2 (edge 5-4 reversed) and inside quad 3 (diagonal 6-9).
        let labels = triangle_regions(&strip(4), &[[5, 4], [6, 9], [100, 200]]);
        // Quad 3's first triangle touches the rest only across the cut diagonal.
        assert_eq!(labels, vec![0, 0, 0, 0, 1, 1, 2, 1]);
    }

    #[test]
    fn labels_follow_lowest_triangle() {
        // Two separate triangles listed with the later-numbered component first.
        let tris = [[10, 11, 12], [0, 1, 2], [11, 12, 13], [1, 2, 3]];
        assert_eq!(triangle_regions(&tris, &[]), vec![0, 1, 0, 1]);
    }

    #[test]
    fn vertex_contact_does_not_join() {
        let tris = [[0, 1, 2], [0, 3, 4]];
        assert_eq!(triangle_regions(&tris, &[]), vec![0, 1]);
    }

    #[test]
    fn non_manifold_edge_joins_all_three() {
        let tris = [[0, 1, 2], [1, 0, 3], [0, 1, 4], [5, 6, 7]];
        assert_eq!(triangle_regions(&tris, &[]), vec![0, 0, 0, 1]);
        assert_eq!(triangle_regions(&tris, &[[1, 0]]), vec![0, 1, 2, 3]);
    }

    fn soup() -> impl Strategy<Value = (Vec<[u32; 3]>, Vec<[u32; 2]>)> {
        // Random triangles over few vertices share many edges (often non-manifold).
        (3u32..12).prop_flat_map(|n| {
            let tri = [0..n, 0..n, 0..n];
            (
                prop::collection::vec(tri, 0..30),
                prop::collection::vec([0..n + 2, 0..n + 2], 0..12),
            )
        })
    }

    proptest! {
        #[test]
        fn agrees_with_union_find((tris, barriers) in soup()) {
            prop_assert_eq!(triangle_regions(&tris, &barriers), brute_regions(&tris, &barriers));
        }

        #[test]
        fn strip_cut_by_random_diagonals(n in 1u32..30, cuts in prop::collection::vec(0u32..30, 0..8)) {
            let tris = strip(n);
            let barriers: Vec<[u32; 2]> = cuts.iter().map(|&i| [2 * i, 2 * i + 3]).collect();
            prop_assert_eq!(triangle_regions(&tris, &barriers), brute_regions(&tris, &barriers));
        }
    }
}
