"""Hand-made hard cases: cocircular lattices, collinear runs, duplicates, UTM coordinates,
segments through vertices, crossings, narrow fans, close parallel breaklines."""

from __future__ import annotations

from fractions import Fraction
from typing import Any

import exact
import numpy as np
import pytest
import support
from support import assert_valid, triangulate

import tin_refine

BIG_BUDGET = 200_000


def run_or_budget(points: Any, segments: Any, method: str, **kw: Any) -> Any:
    """sapidis may legitimately run out of budget between close segments (documented)."""
    kw.setdefault("max_steiner", BIG_BUDGET)
    try:
        return triangulate(points, segments, method, **kw)
    except tin_refine.SteinerBudgetError:
        if method == "sapidis":
            pytest.xfail("sapidis exceeded its Steiner budget (documented runaway)")
        raise


def chain_of(rep: exact.ExactReport, k: int) -> list[int]:
    chain = rep.chains[k]
    assert chain is not None
    return chain


# --- 20 x 20 lattice: massive cocircularity ---------------------------------------------

N_GRID = 20


def gv(i: int, j: int) -> int:
    return j * N_GRID + i


GRID_SEGMENTS = np.array(
    [
        [gv(0, 5), gv(19, 5)],  # along a row, through 18 lattice points
        [gv(7, 0), gv(7, 19)],  # along a column, meets the row at lattice point (7, 5)
        [gv(0, 0), gv(19, 19)],  # diagonal through every (k, k)
        [gv(2, 18), gv(17, 3)],  # anti-diagonal through every (k, 20 - k)
        [gv(0, 1), gv(19, 8)],  # slope 7/19: through no lattice point, crosses the others
        [gv(3, 10), gv(16, 13)],  # slope 3/13: crosses the anti-diagonal at (8.6875, 11.3125)
    ],
    dtype=np.int64,
)


def test_grid_segments_along_lattice_lines_need_no_steiner(method: str) -> None:
    pts = support.grid(N_GRID, N_GRID)
    segs = np.array([[gv(0, 5), gv(19, 5)], [gv(7, 0), gv(7, 4)], [gv(12, 6), gv(12, 19)]])
    tin = triangulate(pts, segs, method)
    rep = assert_valid(tin, pts, segs)
    assert rep is not None
    # every lattice edge is strongly Delaunay: nothing to add
    assert tin.n_steiner == 0
    assert tin.vertices.shape == pts.shape
    assert chain_of(rep, 0) == [gv(i, 5) for i in range(N_GRID)]
    assert chain_of(rep, 2) == [gv(12, j) for j in range(6, N_GRID)]
    assert len(tin.triangles) == 2 * (N_GRID - 1) ** 2


def test_grid_along_and_across(method: str) -> None:
    pts = support.grid(N_GRID, N_GRID)
    segs = GRID_SEGMENTS
    tin = run_or_budget(pts, segs, method)
    rep = assert_valid(tin, pts, segs)
    assert rep is not None
    # lattice points on a segment are in its chain, in order
    diag = chain_of(rep, 2)
    assert [v for v in diag if v < len(pts)] == [gv(k, k) for k in range(N_GRID)]
    anti = chain_of(rep, 3)
    assert [v for v in anti if v < len(pts)] == [gv(k, 20 - k) for k in range(2, 18)]
    # proper crossings away from lattice points got a vertex each
    crossings = support.proper_crossings(pts, segs)
    assert len(crossings) == 7
    assert tin.stats["crossings_noded"] >= len(crossings)
    added = support.added_vertices(tin, len(pts))
    for X, scale in crossings:
        assert support.has_vertex_at(tin, len(pts), X, scale), X
    # the representable crossing is hit exactly
    exact_hits = np.flatnonzero((added[:, 0] == 8.6875) & (added[:, 1] == 11.3125))
    assert len(exact_hits) == 1


# --- collinear runs ---------------------------------------------------------------------


def test_collinear_run(method: str) -> None:
    run_pts = np.c_[np.arange(51.0), np.zeros(51)]
    pts = np.vstack([run_pts, [[10.0, 5.0], [30.0, -4.0], [45.0, 7.0]]])
    segs = np.array([[0, 50]])
    tin = triangulate(pts, segs, method)
    rep = assert_valid(tin, pts, segs)
    assert rep is not None
    assert chain_of(rep, 0) == list(range(51))
    assert tin.n_steiner == 0


def test_collinear_run_irregular_with_more_segments(method: str) -> None:
    r = np.random.default_rng(3)
    xs = np.sort(r.uniform(0.0, 100.0, 40))
    run_pts = np.c_[xs, np.full(40, 20.0)]
    other = np.c_[r.uniform(0, 100, 30), r.uniform(21.0, 60.0, 30)]
    pts = np.vstack([run_pts, other, [[50.0, -10.0]]])
    segs = np.array([[0, 39], [5, 45], [70, 12], [70, 30]])
    tin = run_or_budget(pts, segs, method)
    rep = assert_valid(tin, pts, segs)
    assert rep is not None
    assert [v for v in chain_of(rep, 0) if v < len(pts)] == list(range(40))


def test_collinear_run_at_utm(method: str) -> None:
    base = np.array([500_000.0, 5_000_000.0])
    k = np.arange(64.0)[:, None]
    run_pts = base + k * np.array([[1.0 / 1024, 3.0 / 1024]])  # exactly collinear
    r = np.random.default_rng(4)
    other = base + r.uniform(-0.05, 0.12, size=(40, 2)) * np.array([[1.0, 1.6]])
    pts = np.vstack([run_pts, other])
    segs = np.array([[0, 63]])
    tin = run_or_budget(pts, segs, method)
    rep = assert_valid(tin, pts, segs)
    assert rep is not None
    assert [v for v in chain_of(rep, 0) if v < len(pts)] == list(range(64))


# --- duplicates -------------------------------------------------------------------------


def test_exact_duplicates(method: str) -> None:
    r = np.random.default_rng(6)
    base = r.uniform(0.0, 50.0, size=(40, 2))
    # copies of rows 3, 3, 10, 39 at various places (one before its original)
    pts = base.copy()
    pts = np.insert(pts, 0, base[10], axis=0)  # index 0 is a copy of base[10] (now row 11)
    pts = np.vstack([pts, base[3], base[3], base[39]])  # rows 41, 42, 43
    n = len(pts)
    groups = [{0, 11}, {4, 41, 42}, {40, 43}]
    segs = np.array([[41, 20], [0, 30], [42, 43], [4, 41]])  # the last one has length 0
    tin = triangulate(pts, segs, method)
    assert_valid(tin, pts, segs)
    dup = tin.duplicate_of
    assert tin.stats["duplicates_merged"] == 4
    assert tin.stats["zero_length_dropped"] == 1
    for g in groups:
        targets = {int(dup[i]) for i in g}
        assert len(targets) == 1, (g, targets)
        (t,) = targets
        assert t in g and dup[t] == t
        assert t == min(g)  # merged into the first occurrence (documented)
    singles = set(range(n)) - set().union(*groups)
    assert all(dup[i] == i for i in singles)
    assert tin.vertices[:n].tobytes() == pts.tobytes()
    used = set(tin.triangles.ravel().tolist())
    for g in groups:
        assert len(g & used) == 1


def test_signed_zero_duplicates_keep_their_bits(method: str) -> None:
    pts = np.array([[0.0, 5.0], [4.0, 0.0], [4.0, 4.0], [-0.0, 5.0], [1.0, 1.0], [0.0, -0.0]])
    segs = np.array([[3, 2], [5, 2]])
    tin = triangulate(pts, segs, method)
    assert_valid(tin, pts, segs)
    assert tin.stats["duplicates_merged"] == 1
    assert {int(tin.duplicate_of[0]), int(tin.duplicate_of[3])} <= {0, 3}
    assert tin.vertices[:6].tobytes() == pts.tobytes()  # -0.0 stays -0.0


# --- UTM coordinates, millimetre spacing ------------------------------------------------


def test_utm_millimetre_grid(method: str) -> None:
    r = np.random.default_rng(8)
    pts = support.jittered_grid(15, 15, 0.001, (500_000.0, 5_000_000.0), r, 0.3)
    segs = np.array([[0, 224], [14, 210], [3, 200], [100, 120], [30, 44]])
    tin = run_or_budget(pts, segs, method)
    assert_valid(tin, pts, segs)
    assert tin.stats["crossings_noded"] >= 1


def test_utm_millimetre_lattice_exact_cocircular(method: str) -> None:
    # lattice at 1/1024 m (exact in binary): every unit square exactly cocircular
    pts = support.grid(16, 16, 1.0 / 1024, (500_000.0, 5_000_000.0))
    segs = np.array([[0, 255], [15, 240], [16 * 3, 16 * 3 + 15], [7, 16 * 15 + 9]])
    tin = run_or_budget(pts, segs, method)
    assert_valid(tin, pts, segs)


def test_utm_decimal_grid_exact_cocircular(method: str) -> None:
    # A 0.1 m grid at a decimal UTM origin, as gridded multibeam soundings come: the
    # coordinates are rounded, their differences exact, and the unit squares cocircular
    # or within a few ulps of it. The engine decides these tests by integer arithmetic.
    pts = support.grid(24, 24, 0.1, (323_456.78, 4_567_890.12))
    # and some a few ulps off it, so that the tests are decided by a hair
    r = np.random.default_rng(12)
    nudged = r.choice(len(pts), size=len(pts) // 3, replace=False)
    away = np.where(r.random((len(nudged), 2)) < 0.5, -np.inf, np.inf)
    for _ in range(2):
        pts[nudged] = np.nextafter(pts[nudged], away)
    segs = np.array([[0, 575], [23, 552], [24 * 5, 24 * 5 + 23], [7, 24 * 23 + 16], [30, 400]])
    tin = run_or_budget(pts, segs, method)
    assert_valid(tin, pts, segs)


def test_utm_random_pslg(method: str) -> None:
    r = np.random.default_rng(9)
    pts = np.array([500_000.0, 5_000_000.0]) + r.integers(0, 2000, size=(300, 2)) * 0.001
    pts = np.unique(pts, axis=0)
    pairs = [(int(a), int(b)) for a, b in r.integers(0, len(pts), size=(150, 2))]
    pairs = [(a, b) for a, b in pairs if np.hypot(*(pts[a] - pts[b])) < 0.6]
    segs = support.noncrossing_subset(pts, pairs)
    assert len(segs) >= 10
    tin = run_or_budget(pts, segs, method)
    assert_valid(tin, pts, segs)
    assert tin.vertices.shape[0] - len(pts) == tin.n_steiner


# --- segments through vertices, T-junctions, overlaps -----------------------------------


def test_segment_through_input_vertices(method: str) -> None:
    r = np.random.default_rng(10)
    diag = np.c_[np.arange(11.0), np.arange(11.0)]
    bg = r.uniform(-2.0, 12.0, size=(60, 2))
    bg = bg[np.abs(bg[:, 0] - bg[:, 1]) > 0.5]
    pts = np.vstack([diag, bg])
    segs = np.array([[0, 10]])
    tin = run_or_budget(pts, segs, method)
    rep = assert_valid(tin, pts, segs)
    assert rep is not None
    chain = chain_of(rep, 0)
    assert [v for v in chain if v < len(pts)] == list(range(11))
    assert tin.vertices.shape[0] - len(pts) == tin.n_steiner


def test_segment_along_hull_through_vertex(method: str) -> None:
    # the smallest input of this kind found by hypothesis: four points, one segment along
    # the convex hull through a collinear hull vertex
    pts = np.array([[0.0, 0.0], [0.0, 50.0], [100.0, 0.0], [0.0, 100.0]])
    segs = np.array([[0, 3]])
    tin = triangulate(pts, segs, method)
    rep = assert_valid(tin, pts, segs)
    assert rep is not None
    assert [v for v in chain_of(rep, 0) if v < len(pts)] == [0, 1, 3]


def test_grid_boundary_segments(method: str) -> None:
    pts = support.grid(N_GRID, N_GRID)
    segs = np.array([[gv(0, 0), gv(19, 0)], [gv(19, 19), gv(19, 0)], [gv(0, 19), gv(0, 3)]])
    tin = triangulate(pts, segs, method)
    rep = assert_valid(tin, pts, segs)
    assert rep is not None
    assert tin.n_steiner == 0
    assert chain_of(rep, 0) == [gv(i, 0) for i in range(N_GRID)]


def test_t_junction_and_overlap(method: str) -> None:
    pts = np.array(
        [
            [0.0, 0.0],
            [10.0, 0.0],
            [5.0, 0.0],
            [5.0, 5.0],  # T-junction at (5, 0)
            [3.0, 0.0],
            [14.0, 0.0],  # 4-5 overlaps 0-1 on [3, 10]
            [-2.0, -3.0],
            [16.0, -3.0],
            [7.0, 8.0],
            [2.0, 3.0],
        ]
    )
    segs = np.array([[0, 1], [2, 3], [4, 5]])
    tin = run_or_budget(pts, segs, method)
    rep = assert_valid(tin, pts, segs)
    assert rep is not None
    assert tin.vertices.shape[0] - len(pts) == tin.n_steiner  # no noding vertex
    assert 2 in chain_of(rep, 0) and 4 in chain_of(rep, 0)
    assert 1 in chain_of(rep, 2) and 2 in chain_of(rep, 2)


# --- crossings --------------------------------------------------------------------------

FRAME = np.array([[-5.0, -5.0], [15.0, -5.0], [15.0, 15.0], [-5.0, 15.0]])


def test_x_crossing(method: str) -> None:
    pts = np.vstack([[[0.0, 0.0], [10.0, 10.0], [0.0, 10.0], [10.0, 0.0]], FRAME])
    segs = np.array([[0, 1], [2, 3]])
    tin = triangulate(pts, segs, method)
    rep = assert_valid(tin, pts, segs)
    assert rep is not None
    assert tin.stats["crossings_noded"] == 1
    assert support.n_noding_vertices(tin, len(pts)) == 1
    added = support.added_vertices(tin, len(pts))
    at = np.flatnonzero((added[:, 0] == 5.0) & (added[:, 1] == 5.0))
    assert len(at) == 1
    k = len(pts) + int(at[0])
    assert k in chain_of(rep, 0) and k in chain_of(rep, 1)


def test_crossing_at_unrepresentable_point(method: str) -> None:
    pts = np.vstack([[[0.0, 0.0], [10.0, 3.0], [1.0, 7.0], [9.0, -1.0]], FRAME])
    segs = np.array([[0, 1], [2, 3]])
    X = exact.intersection_point(pts[0], pts[1], pts[2], pts[3])
    assert X is not None and float(X[0]) != X[0]
    tin = triangulate(pts, segs, method)
    rep = assert_valid(tin, pts, segs)
    assert rep is not None
    assert tin.stats["crossings_noded"] == 1
    assert support.n_noding_vertices(tin, len(pts)) == 1
    near = [
        len(pts) + k
        for k, v in enumerate(support.added_vertices(tin, len(pts)).tolist())
        if exact.close_in_ulps(v, X, 4, scale=10.0)
    ]
    assert len(near) == 1
    assert near[0] in chain_of(rep, 0) and near[0] in chain_of(rep, 1)


def test_crossing_at_utm(method: str) -> None:
    o = np.array([500_000.0, 5_000_000.0])
    local = np.vstack([[[0.0, 0.0], [0.01, 0.003], [0.001, 0.007], [0.009, -0.001]], FRAME * 1e-3])
    pts = o + local
    segs = np.array([[0, 1], [2, 3]])
    X = exact.intersection_point(pts[0], pts[1], pts[2], pts[3])
    assert X is not None
    tin = triangulate(pts, segs, method)
    assert_valid(tin, pts, segs)
    assert tin.stats["crossings_noded"] == 1
    assert support.has_vertex_at(tin, len(pts), X, 500_000.01)


def test_three_segments_through_one_point(method: str) -> None:
    pts = np.vstack(
        [[[0.0, 0.0], [10.0, 10.0], [0.0, 10.0], [10.0, 0.0], [5.0, -1.0], [5.0, 11.0]], FRAME]
    )
    segs = np.array([[0, 1], [2, 3], [4, 5]])
    tin = triangulate(pts, segs, method)
    rep = assert_valid(tin, pts, segs)
    assert rep is not None
    assert tin.stats["crossings_noded"] >= 1
    assert support.n_noding_vertices(tin, len(pts)) == 1
    added = support.added_vertices(tin, len(pts))
    at = np.flatnonzero((added[:, 0] == 5.0) & (added[:, 1] == 5.0))
    assert len(at) == 1
    k = len(pts) + int(at[0])
    assert all(k in chain_of(rep, s) for s in range(3))


def test_three_segments_through_unrepresentable_point(method: str) -> None:
    # all three cross exactly at (1/3, 1/3), which no float can hold
    pts = np.vstack(
        [[[-1.0, -1.0], [2.0, 2.0], [1.0, 0.0], [-1.0, 1.0], [0.0, 1.0], [1.0, -1.0]], FRAME / 3]
    )
    segs = np.array([[0, 1], [2, 3], [4, 5]])
    X = (Fraction(1, 3), Fraction(1, 3))
    for a, b in segs.tolist():
        assert exact.orient2d(pts[a], pts[b], X) == 0
    tin = run_or_budget(pts, segs, method)
    assert_valid(tin, pts, segs)
    assert tin.stats["crossings_noded"] >= 1
    nod = support.n_noding_vertices(tin, len(pts))
    assert 1 <= nod <= 3
    assert support.has_vertex_at(tin, len(pts), X, 2.0)


def test_many_random_crossings(method: str) -> None:
    r = np.random.default_rng(13)
    pts = r.uniform(0.0, 100.0, size=(40, 2))
    segs = r.integers(0, 40, size=(25, 2))
    segs = segs[segs[:, 0] != segs[:, 1]]
    crossings = support.proper_crossings(pts, segs)
    assert len(crossings) > 20
    tin = run_or_budget(pts, segs, method)
    assert_valid(tin, pts, segs)
    assert tin.stats["crossings_noded"] >= 1
    for X, scale in crossings:
        assert support.has_vertex_at(tin, len(pts), X, scale), X


# --- narrow fans ------------------------------------------------------------------------

FAN_ANGLES = [1.0, 0.1, 0.01]


@pytest.mark.parametrize("angle", FAN_ANGLES)
def test_fan(method: str, angle: float) -> None:
    pts, segs = support.fan(angle)
    tin = run_or_budget(pts, segs, method)
    rep = assert_valid(tin, pts, segs)
    assert rep is not None
    assert tin.vertices.shape[0] - len(pts) == tin.n_steiner
    for k in range(len(segs)):
        chain = chain_of(rep, k)
        assert chain[0] == 0 and chain[-1] == 1 + k


# ETCM cuts fans on shells at the reach the whole fan shares (etcm.rs, `cut_fan_piece`):
# measured 32, 24, 24 points at 1, 0.1, 0.01 degrees against bisection's 188, 563, 814.
@pytest.mark.parametrize("angle", FAN_ANGLES)
def test_fan_etcm_fewer_than_bisect(angle: float) -> None:
    pts, segs = support.fan(angle)
    e = triangulate(pts, segs, "etcm", max_steiner=BIG_BUDGET)
    b = triangulate(pts, segs, "bisect", max_steiner=BIG_BUDGET)
    assert e.n_steiner < b.n_steiner, (e.n_steiner, b.n_steiner)


# --- parallel breaklines ----------------------------------------------------------------

GAPS = [1.0, 0.01]


@pytest.mark.parametrize("gap", GAPS)
def test_parallel_breaklines(method: str, gap: float) -> None:
    pts, segs = support.parallel_breaklines(gap)
    tin = run_or_budget(pts, segs, method)
    rep = assert_valid(tin, pts, segs)
    assert rep is not None
    assert tin.stats["crossings_noded"] == 0
    assert tin.vertices.shape[0] - len(pts) == tin.n_steiner


# Known shortfall, kept visible: on this 1 m pair ETCM adds 15 points where midpoint
# bisection adds 14 (at 0.1 m and 1 cm ETCM wins, 25 vs 55 and 26 vs 174). ETCM's first
# pass over one line uses the gap before the other line has any point in it; those long
# pieces are lost once the other line is cut. strict, so the mark fails loudly once ETCM
# stops losing here.
PARALLEL_GAPS = [
    pytest.param(g, marks=pytest.mark.xfail(strict=True, reason="ETCM 15 vs bisect 14"))
    if g == 1.0
    else g
    for g in GAPS
]


@pytest.mark.parametrize("gap", PARALLEL_GAPS)
def test_parallel_etcm_not_worse_than_bisect(gap: float) -> None:
    pts, segs = support.parallel_breaklines(gap)
    e = triangulate(pts, segs, "etcm", max_steiner=BIG_BUDGET)
    b = triangulate(pts, segs, "bisect", max_steiner=BIG_BUDGET)
    assert e.n_steiner <= b.n_steiner, (e.n_steiner, b.n_steiner)


def test_sapidis_budget_between_close_breaklines_raises() -> None:
    pts, segs = support.parallel_breaklines(0.01)
    with pytest.raises(tin_refine.SteinerBudgetError) as info:
        triangulate(pts, segs, "sapidis", max_steiner=20)
    assert isinstance(info.value, RuntimeError)


def test_etcm_handles_close_breaklines() -> None:
    pts, segs = support.parallel_breaklines(0.01)
    tin = triangulate(pts, segs, "etcm")
    assert_valid(tin, pts, segs)


# --- one long segment -------------------------------------------------------------------


def test_one_segment_across_everything(method: str) -> None:
    r = np.random.default_rng(14)
    pts = r.uniform(0.0, 100.0, size=(300, 2))
    a, b = int(np.argmin(pts[:, 0])), int(np.argmax(pts[:, 0]))
    segs = np.array([[a, b]])
    tin = run_or_budget(pts, segs, method)
    rep = assert_valid(tin, pts, segs)
    assert rep is not None
    assert tin.n_steiner >= 1
    chain = chain_of(rep, 0)
    assert chain[0] == a and chain[-1] == b
    assert len(chain) == tin.n_steiner + 2 + sum(1 for v in chain[1:-1] if v < len(pts))


def test_larger_random_pslg_etcm() -> None:
    r = np.random.default_rng(15)
    pts = r.uniform(0.0, 1000.0, size=(3000, 2))
    segs = support.noncrossing_subset(pts, support.near_pairs(pts, r, 300, k=12))
    assert len(segs) >= 150
    tin = triangulate(pts, segs, "etcm")
    assert_valid(tin, pts, segs)
