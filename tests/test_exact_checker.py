"""Self-tests of the independent exact checker (tests/exact.py) on hand-made meshes.

These do not need tin_refine: they make sure the checker itself catches each kind of
defect, so that a passing engine test means something.
"""

from __future__ import annotations

import math
from fractions import Fraction

import exact
import numpy as np
import pytest

# Square (0..2)^2 with its centre: 4 triangles around the centre.
SQ = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0], [1.0, 1.0]])
SQ_TRIS = np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]], dtype=np.int64)

# Same square with an added vertex (1, 0) on the segment 0-1 (index 5).
SQS = np.vstack([SQ, [[1.0, 0.0]]])
SQS_TRIS = np.array([[0, 5, 4], [5, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]], dtype=np.int64)


def kinds(rep: exact.ExactReport) -> set[str]:
    return {p[1 : p.index("]")] for p in rep.problems}


def test_good_mesh_passes() -> None:
    rep = exact.check_mesh(SQ, SQ_TRIS, SQ)
    assert rep.ok, rep.summary()
    assert rep.n_edges == 8
    assert rep.n_vertices_used == 5
    assert sorted(rep.hull) == [0, 1, 2, 3]


def test_clockwise_triangle_is_caught() -> None:
    tris = SQ_TRIS.copy()
    tris[0] = tris[0, ::-1]
    assert "not_ccw" in kinds(exact.check_mesh(SQ, tris, SQ))


def test_degenerate_triangle_is_caught() -> None:
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [1.0, 1.0]])
    tris = np.array([[0, 1, 3], [1, 2, 3], [0, 2, 1]], dtype=np.int64)
    assert "not_ccw" in kinds(exact.check_mesh(pts, tris, pts))


def test_non_delaunay_edge_is_caught() -> None:
    pts = np.array([[-1.0, 0.0], [0.0, -1.0], [1.0, 0.0], [0.0, 5.0]])
    good = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64)
    bad = np.array([[0, 1, 3], [1, 2, 3]], dtype=np.int64)
    assert exact.check_mesh(pts, good, pts).ok
    rep = exact.check_mesh(pts, bad, pts)
    assert kinds(rep) == {"not_delaunay"}, rep.summary()


def test_cocircular_points_are_delaunay_either_way() -> None:
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    for tris in ([[0, 1, 2], [0, 2, 3]], [[0, 1, 3], [1, 2, 3]]):
        rep = exact.check_mesh(pts, np.array(tris, dtype=np.int64), pts)
        assert rep.ok, rep.summary()


def test_missing_point_is_caught() -> None:
    tris = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64)
    assert "missing_point" in kinds(exact.check_mesh(SQ, tris, SQ))


def test_reflex_boundary_is_caught() -> None:
    tris = np.delete(SQS_TRIS, 1, axis=0)
    rep = exact.check_mesh(SQS, tris, SQ)
    assert "hull" in kinds(rep), rep.summary()


def test_two_components_are_caught() -> None:
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [5.0, 5.0], [6.0, 5.0], [5.0, 6.0]])
    tris = np.array([[0, 1, 2], [3, 4, 5]], dtype=np.int64)
    ks = kinds(exact.check_mesh(pts, tris, pts))
    assert "euler" in ks and "hull" in ks


def test_doubled_triangle_is_caught() -> None:
    tris = np.vstack([SQ_TRIS, SQ_TRIS[:1]])
    assert "manifold" in kinds(exact.check_mesh(SQ, tris, SQ))


def test_folded_double_cover_is_caught() -> None:
    # A hexagon triangulated twice over around its centre (each sector covered twice, the
    # link of the centre winding twice): every triangle is CCW and every directed edge is
    # used once, but the area is doubled.
    ang = [2 * math.pi * k / 6 for k in range(6)]
    ring = [[math.cos(a) * 4, math.sin(a) * 4] for a in ang]
    pts = np.array([[0.0, 0.0], *ring])
    # outer vertices 1..6; triangles (0, i, i+2) go round twice
    tris = np.array([[0, 1 + k, 1 + (k + 2) % 6] for k in range(6)], dtype=np.int64)
    rep = exact.check_mesh(pts, tris, pts)
    assert not rep.ok


def test_input_rows_are_compared_bitwise() -> None:
    pts = SQ.copy()
    verts = SQ.copy()
    verts[0, 0] = -0.0  # equal as a float, different bits
    rep = exact.check_mesh(verts, SQ_TRIS, pts)
    assert "input_rows" in kinds(rep)


def test_added_vertex_on_segment() -> None:
    seg = np.array([[0, 1]])
    cons = np.array([[0, 5], [5, 1]])
    rep = exact.check_mesh(SQS, SQS_TRIS, SQ, seg, cons)
    assert rep.ok, rep.summary()
    assert rep.chains == [[0, 5, 1]]
    # constraint edges in either direction and any order
    rep = exact.check_mesh(SQS, SQS_TRIS, SQ, seg[:, ::-1], cons[::-1, ::-1])
    assert rep.ok, rep.summary()
    assert rep.chains == [[1, 5, 0]]


def test_added_vertex_without_segment_is_stray() -> None:
    rep = exact.check_mesh(SQS, SQS_TRIS, SQ, np.zeros((0, 2), np.int64), np.zeros((0, 2)))
    assert "stray_vertex" in kinds(rep)


def test_segment_not_covered_is_caught() -> None:
    seg = np.array([[0, 1]])
    rep = exact.check_mesh(SQS, SQS_TRIS, SQ, seg, np.array([[0, 5]]))
    assert "uncovered_segment" in kinds(rep)
    rep = exact.check_mesh(SQS, SQS_TRIS, SQ, seg, np.zeros((0, 2), np.int64))
    assert "uncovered_segment" in kinds(rep)


def test_segment_through_input_vertex() -> None:
    seg = np.array([[0, 2]])
    rep = exact.check_mesh(SQ, SQ_TRIS, SQ, seg, np.array([[0, 4], [4, 2]]))
    assert rep.ok, rep.summary()
    assert rep.chains == [[0, 4, 2]]


def test_constraint_edge_that_is_not_a_mesh_edge() -> None:
    seg = np.array([[0, 2]])
    rep = exact.check_mesh(SQ, SQ_TRIS, SQ, seg, np.array([[0, 2]]))
    ks = kinds(rep)
    assert "constraint_not_edge" in ks


def test_stray_and_duplicate_constraint_edges() -> None:
    seg = np.array([[0, 2]])
    cons = np.array([[0, 4], [4, 2], [1, 2]])
    assert "stray_constraint" in kinds(exact.check_mesh(SQ, SQ_TRIS, SQ, seg, cons))
    cons = np.array([[0, 4], [4, 2], [2, 4]])
    assert "constraint_edges" in kinds(exact.check_mesh(SQ, SQ_TRIS, SQ, seg, cons))


def test_chain_must_advance() -> None:
    # Segment 0-1 along the bottom; the constraint edges go 0 -> 4 (centre, off the line)
    # -> 1: not on the segment.
    rep = exact.check_mesh(SQ, SQ_TRIS, SQ, np.array([[0, 1]]), np.array([[0, 4], [4, 1]]))
    assert "uncovered_segment" in kinds(rep)


def test_chain_tolerance_is_the_engines() -> None:
    # 2^-40 of the power of two at or above the largest input coordinate.
    seg = np.array([[0, 1]])
    cons = np.array([[0, 5], [5, 1]])
    delta = float(exact.chain_tolerance(SQ))
    assert delta == 2.0 ** -40 * 2.0 ** math.ceil(math.log2(np.abs(SQ).max()))
    for dy, ok in ((1e-16, True), (-0.9 * delta, True), (1.1 * delta, False), (1e-9, False)):
        v = SQS.copy()
        v[5, 1] = dy
        rep = exact.check_mesh(v, SQS_TRIS, SQ, seg, cons)
        assert ("uncovered_segment" not in kinds(rep)) == ok, (dy, rep.summary())


def test_zero_length_segment_is_skipped() -> None:
    rep = exact.check_mesh(SQ, SQ_TRIS, SQ, np.array([[3, 3]]), np.zeros((0, 2), np.int64))
    assert rep.ok, rep.summary()
    assert rep.chains == [None]


def test_duplicates() -> None:
    pts = np.vstack([SQ, [[2.0, 2.0]], [[-0.0, 0.0]]])  # 5 dup of 2, 6 dup of 0
    dup = np.array([0, 1, 2, 3, 4, 2, 0])
    verts = pts.copy()
    seg = np.array([[6, 5]])  # same as 0-2 through the centre
    cons = np.array([[0, 4], [4, 2]])
    rep = exact.check_mesh(verts, SQ_TRIS, pts, seg, cons, dup)
    assert rep.ok, rep.summary()
    # not merged at all
    rep = exact.check_mesh(verts, SQ_TRIS, pts, seg, cons, np.arange(7))
    assert "duplicate_of" in kinds(rep)
    # merged into a point with other coordinates
    bad = dup.copy()
    bad[5] = 1
    assert "duplicate_of" in kinds(exact.check_mesh(verts, SQ_TRIS, pts, seg, cons, bad))
    # a merged point used by a triangle
    tris = SQ_TRIS.copy()
    tris[1, 1] = 5
    assert "merged_used" in kinds(exact.check_mesh(verts, tris, pts, seg, cons, dup))


def test_dtypes_and_shapes_are_checked() -> None:
    assert "dtype" in kinds(exact.check_mesh(SQ.astype(np.float32), SQ_TRIS, SQ))
    assert "dtype" in kinds(exact.check_mesh(SQ, SQ_TRIS.astype(np.int32), SQ))
    assert "shape" in kinds(exact.check_mesh(SQ[:, :1], SQ_TRIS, SQ))
    assert "index" in kinds(exact.check_mesh(SQ, SQ_TRIS + 1, SQ))


# --- predicates ---------------------------------------------------------------------


def test_orient_exact_where_floats_fail() -> None:
    # Classic near-collinear configuration: a grid of ulp-perturbed points around (0.5, 0.5)
    # tested against the line through (12, 12) and (24, 24).
    b = (12.0, 12.0)
    c = (24.0, 24.0)
    u = math.ulp(0.5)
    xy = []
    for i in range(64):
        for j in range(64):
            xy.append([0.5 + i * u, 0.5 + j * u])
    xy.extend([b, c])
    P = np.array(xy)
    ex = exact.ExactCoords(P)
    n = len(xy) - 2
    A = np.arange(n)
    B = np.full(n, n)
    C = np.full(n, n + 1)
    exact_signs = ex.orient_signs(A, B, C, filtered=False)
    filt_signs = ex.orient_signs(A, B, C, filtered=True)
    assert np.array_equal(exact_signs, filt_signs)
    naive = np.sign(
        (P[A, 0] - P[C, 0]) * (P[B, 1] - P[C, 1]) - (P[A, 1] - P[C, 1]) * (P[B, 0] - P[C, 0])
    )
    assert np.any(naive != exact_signs)  # the configuration really is hard for floats
    for k in range(0, n, 97):
        want = exact.orient2d(P[k], b, c)
        assert exact_signs[k] == (want > 0) - (want < 0)


def test_incircle_filter_agrees_with_exact_near_utm() -> None:
    rng = np.random.default_rng(7)
    o = np.array([500_000.0, 5_000_000.0])
    # points on (or one ulp off) a circle of radius 5 mm, plus lattice points (cocircular)
    ang = rng.uniform(0, 2 * np.pi, 400)
    circ = o + 0.005 * np.c_[np.cos(ang), np.sin(ang)]
    lattice = o + 0.001 * rng.integers(-3, 4, size=(400, 2))
    P = np.vstack([circ, lattice])
    ex = exact.ExactCoords(P)
    idx = rng.integers(0, len(P), size=(3000, 4))
    idx = idx[(idx[:, 0] != idx[:, 1]) & (idx[:, 1] != idx[:, 2]) & (idx[:, 0] != idx[:, 2])]
    a, b, c, d = (idx[:, k] for k in range(4))
    e = ex.incircle_signs(a, b, c, d, filtered=False)
    f = ex.incircle_signs(a, b, c, d, filtered=True)
    assert np.array_equal(e, f)
    assert np.count_nonzero(e == 0) > 0  # cocircular lattice quadruples are present
    for k in range(0, len(idx), 111):
        want = exact.incircle(P[a[k]], P[b[k]], P[c[k]], P[d[k]])
        assert e[k] == (want > 0) - (want < 0)


def test_classify_segments() -> None:
    cs = exact.classify_segments
    assert cs((0, 0), (2, 2), (0, 2), (2, 0)) == "cross"
    assert cs((0, 0), (2, 2), (2, 2), (3, 0)) == "shared_endpoint"
    assert cs((0, 0), (2, 0), (1, 0), (1, 5)) == "touch"
    assert cs((0, 0), (2, 0), (1, 0), (3, 0)) == "overlap"
    assert cs((0, 0), (2, 0), (2, 0), (3, 0)) == "shared_endpoint"
    assert cs((0, 0), (1, 0), (2, 0), (3, 0)) == "disjoint"
    assert cs((0, 0), (1, 0), (0, 1), (1, 1)) == "disjoint"
    assert cs((0, 0), (1, 1), (3, 0), (2, 1)) == "disjoint"


def test_intersection_point_and_ulps() -> None:
    x = exact.intersection_point((0, 0), (3, 1), (0, 1), (1, 0))
    assert x == (Fraction(3, 4), Fraction(1, 4))
    assert exact.close_in_ulps((0.75, 0.25), x, 0.5)
    assert not exact.close_in_ulps((0.75 + 1e-12, 0.25), x, 4)
    assert exact.intersection_point((0, 0), (1, 1), (1, 0), (2, 1)) is None


@pytest.mark.parametrize("filtered", [False, True])
def test_grid_mesh_large(filtered: bool) -> None:
    # A 60x60 lattice split along one diagonal: all quads cocircular, so every incircle is
    # exactly zero -- the filter must send them all to the exact code.
    n = 60
    g = np.array(
        [[i * 0.001 + 500_000.0, j * 0.001 + 5_000_000.0] for j in range(n) for i in range(n)]
    )
    tris = []
    for j in range(n - 1):
        for i in range(n - 1):
            v = j * n + i
            tris.append([v, v + 1, v + n + 1])
            tris.append([v, v + n + 1, v + n])
    T = np.array(tris, dtype=np.int64)
    rep = exact.check_mesh(g, T, g, filtered=filtered)
    assert rep.ok, rep.summary()
    assert len(rep.hull) == 4 * (n - 1)


def test_chain_search_backtracks() -> None:
    # Segment 0-1 from (0, 0) to (4, 0) and a constraint edge from 0 to vertex 2, which sits
    # half an ulp off the segment's line (within tolerance) but leads nowhere: the search
    # must come back and take the direct edge 0-1.
    pts = np.array([[0.0, 0.0], [4.0, 0.0], [2.0, 2e-16], [2.0, 3.0], [2.0, -3.0]])
    tris = np.array([[0, 2, 3], [2, 1, 3], [0, 4, 1]], dtype=np.int64)
    rep = exact.check_mesh(pts, tris, pts, np.array([[0, 1], [0, 2]]), np.array([[0, 2], [0, 1]]))
    assert rep.chains[0] == [0, 1]
    assert rep.chains[1] == [0, 2]
    assert "uncovered_segment" not in kinds(rep)


def test_input_point_exactly_on_segment_must_be_in_chain() -> None:
    # The chain 0 -> 5 -> 6 -> 1 runs within tolerance of the segment but goes past input
    # point 2, which lies exactly on it.
    pts = np.array([[0.0, 0.0], [4.0, 0.0], [2.0, 0.0], [2.0, 2.0], [2.0, -2.0]])
    verts = np.vstack([pts, [[1.5, 4e-15], [2.5, 0.0]]])
    tris = np.array(
        [[0, 5, 3], [5, 6, 3], [6, 1, 3], [0, 4, 5], [5, 4, 2], [5, 2, 6], [2, 4, 6], [6, 4, 1]],
        dtype=np.int64,
    )
    cons = np.array([[0, 5], [5, 6], [6, 1]])
    rep = exact.check_mesh(verts, tris, pts, np.array([[0, 1]]), cons)
    assert rep.chains[0] is None
    assert "uncovered_segment" in kinds(rep)
    assert "through the 1 input points exactly on it" in rep.summary()


def test_chain_search_keeps_to_input_points_on_the_segment() -> None:
    # Segment 0-1 is the chain 0 -> 2 -> 1 through input point 2, exactly on it; the
    # constraint edges 0 -> 5 -> 1 of a nearly collinear neighbour run within tolerance of
    # it and pass 2 (5 has a smaller parameter than 2, so it is tried first). The search
    # must find the chain through 2 and not report it skipped (only the chain search is
    # under test: the triangles are a sketch).
    pts = np.array([[0.0, 0.0], [4.0, 0.0], [2.0, 0.0], [2.0, 2.0], [2.0, -2.0]])
    verts = np.vstack([pts, [[1.5, 4e-15]]])
    tris = np.array(
        [[0, 5, 3], [5, 2, 3], [2, 1, 3], [0, 4, 5], [5, 4, 2], [2, 4, 1]], dtype=np.int64
    )
    cons = np.array([[0, 5], [5, 1], [0, 2], [2, 1]])
    rep = exact.check_mesh(verts, tris, pts, np.array([[0, 1]]), cons)
    assert rep.chains[0] == [0, 2, 1], rep.summary()
    assert "uncovered_segment" not in kinds(rep)
