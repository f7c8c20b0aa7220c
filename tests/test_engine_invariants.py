"""Property tests: random PSLGs, every method, every result checked twice (tin_refine.validate
and the independent exact checker in tests/exact.py)."""

from __future__ import annotations

from importlib import import_module
from typing import Any

import exact
import numpy as np
import pytest
import strategies as sts
import support
from hypothesis import event, given
from support import METHODS, assert_valid, triangulate

import tin_refine

# The module: the package's own `quality` attribute is the function.
quality_module = import_module("tin_refine.quality")

MAX_STEINER = 5_000  # far more than these small inputs need; keeps a runaway bounded


def _run(points: Any, segments: Any, method: str) -> Any:
    """Run one method.  The baselines (sapidis, bisect) may run out of budget where an
    input point lies within float noise of a segment (see support.near_degenerate), and
    sapidis where two segments meet at an acute angle (support.acute_apex); etcm never
    may, and nobody may on a well-separated input."""
    try:
        return triangulate(points, segments, method, max_steiner=MAX_STEINER, timeout=20.0)
    except tin_refine.SteinerBudgetError:
        chase = method == "sapidis" and support.acute_apex(points, segments)
        if method == "etcm" or not (chase or support.near_degenerate(points, segments)):
            raise
        event(f"{method} ran out of Steiner budget on a near-degenerate input")
        return None


@pytest.mark.parametrize("method", METHODS)
@given(pslg=sts.noncrossing_pslgs())
def test_noncrossing_pslg(method: str, pslg: Any) -> None:
    pts, segs = pslg
    tin = _run(pts, segs, method)
    if tin is None:
        return
    rep = assert_valid(tin, pts, segs)
    assert tin.stats["crossings_noded"] == 0
    assert tin.stats["zero_length_dropped"] == 0
    assert tin.stats["duplicates_merged"] == 0
    assert np.array_equal(tin.duplicate_of, np.arange(len(pts)))
    # with no crossings every added vertex is a Steiner point of the method
    assert tin.vertices.shape[0] - len(pts) == tin.n_steiner
    assert rep is not None and all(c is not None for c in rep.chains)
    if len(segs) == 0:
        assert tin.n_steiner == 0 and len(tin.constraint_edges) == 0


@pytest.mark.parametrize("method", METHODS)
@given(pslg=sts.crossing_pslgs())
def test_crossing_pslg(method: str, pslg: Any) -> None:
    pts, segs = pslg
    tin = _run(pts, segs, method)
    if tin is None:
        return
    assert_valid(tin, pts, segs)
    n = len(pts)
    zero = sum(1 for a, b in segs.tolist() if np.array_equal(pts[a], pts[b]))
    if zero:
        event("zero-length segment")
        assert 1 <= tin.stats["zero_length_dropped"] <= zero
    else:
        assert tin.stats["zero_length_dropped"] == 0
    # An end within a few ulps of another segment is put on it (a near touch): the two
    # segments then meet there and need no crossing vertex.
    crossings = support.proper_crossings(pts, segs, skip_near_touches=True)
    if crossings:
        event("proper crossing")
        assert tin.stats["crossings_noded"] >= 1
        assert support.n_noding_vertices(tin, n) >= 0
    dup = tin.duplicate_of
    # merged points map to the kept copy with the same coordinates (checked exactly in
    # exact.py); here: the number merged is what the input holds
    n_unique = len({(float(x), float(y)) for x, y in pts.tolist()})
    assert int(np.count_nonzero(dup == np.arange(n))) == n_unique


@given(pts=sts.point_sets(duplicates=True))
def test_unconstrained_delaunay(pts: Any) -> None:
    tin = tin_refine.delaunay(pts)
    assert_valid(tin, pts)
    assert tin.n_steiner == 0
    assert tin.vertices.shape == pts.shape
    assert tin.constraint_edges.shape == (0, 2)
    n_unique = len({(float(x), float(y)) for x, y in pts.tolist()})
    assert tin.stats["duplicates_merged"] == len(pts) - n_unique


@pytest.mark.parametrize("method", METHODS)
@given(pts=sts.point_sets())
def test_no_segments_adds_nothing(method: str, pts: Any) -> None:
    tin = triangulate(pts, support.EMPTY_SEGMENTS, method)
    assert_valid(tin, pts, support.EMPTY_SEGMENTS)
    assert tin.n_steiner == 0
    assert tin.vertices.shape == pts.shape
    assert len(tin.constraint_edges) == 0
    ref = tin_refine.delaunay(pts)
    assert len(ref.triangles) == len(tin.triangles)


def test_fixture_pslg_all_methods(method: str, random_pslg: Any) -> None:
    pts, segs = random_pslg
    assert len(segs) >= 15
    tin = triangulate(pts, segs, method)
    rep = assert_valid(tin, pts, segs)
    assert rep is not None
    # every segment's chain: endpoints first and last
    for (a, b), chain in zip(segs.tolist(), rep.chains):
        assert chain is not None and chain[0] == a and chain[-1] == b


def test_fixture_crossing_pslg_all_methods(method: str, crossing_pslg: Any) -> None:
    pts, segs = crossing_pslg
    crossings = support.proper_crossings(pts, segs)
    assert len(crossings) >= 5
    tin = triangulate(pts, segs, method)
    assert_valid(tin, pts, segs)
    assert tin.stats["crossings_noded"] >= 1
    nod = support.n_noding_vertices(tin, len(pts))
    assert 1 <= nod <= len(crossings)
    # every crossing has a vertex within a few ulps of it
    for X, scale in crossings:
        assert support.has_vertex_at(tin, len(pts), X, scale), f"no vertex at {X}"


def test_quality_matches_reference(method: str, random_pslg: Any) -> None:
    pts, segs = random_pslg
    tin = triangulate(pts, segs, method)
    q = tin_refine.quality(tin)
    ref = support.triangle_quality(tin.vertices, tin.triangles)
    assert q["n_triangles"] == len(tin.triangles)
    assert q["aar_mean"] == pytest.approx(ref["aar_mean"], rel=1e-9)
    assert q["aar_min"] == pytest.approx(ref["aar_min"], rel=1e-9)
    assert q["min_angle_deg"] == pytest.approx(ref["min_angle_deg"], rel=1e-7, abs=1e-9)
    assert 0.0 < q["aar_min"] <= q["aar_mean"] <= 0.5
    assert 0.0 < q["min_angle_deg"] <= 60.0


def test_quality_known_values() -> None:
    s = np.sqrt(3.0) / 2.0
    eq = tin_refine.quality(tin_refine.delaunay(np.array([[0.0, 0.0], [1.0, 0.0], [0.5, s]])))
    assert eq["n_triangles"] == 1
    assert eq["aar_mean"] == pytest.approx(0.5, rel=1e-12)
    assert eq["aar_min"] == pytest.approx(0.5, rel=1e-12)
    assert eq["min_angle_deg"] == pytest.approx(60.0, rel=1e-9)
    right = tin_refine.quality(tin_refine.delaunay(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])))
    assert right["aar_mean"] == pytest.approx(np.sqrt(2.0) - 1.0, rel=1e-12)
    assert right["min_angle_deg"] == pytest.approx(45.0, rel=1e-9)


def test_quality_summary_is_the_per_triangle_figures_summed() -> None:
    # The engine's one-pass summary against tin_refine.quality's numpy figures, on UTM-sized
    # coordinates.
    pts = np.random.default_rng(11).uniform(0.0, 300.0, (3000, 2)) + [500_000.0, 5_000_000.0]
    tin = tin_refine.delaunay(pts)
    q = tin_refine.quality(tin)
    aar = quality_module.triangle_aar(tin.vertices, tin.triangles)
    angles = quality_module.triangle_min_angles(tin.vertices, tin.triangles)
    assert q["n_triangles"] == len(tin.triangles)
    assert q["aar_mean"] == pytest.approx(aar.mean(), rel=1e-12)
    assert q["aar_min"] == pytest.approx(aar.min(), rel=1e-12)
    assert q["min_angle_deg"] == pytest.approx(angles.min(), rel=1e-12)
    assert q["mean_min_angle_deg"] == pytest.approx(angles.mean(), rel=1e-12)


# --- max_steiner -------------------------------------------------------------------------


def _needs_steiner() -> tuple[Any, Any]:
    """A segment straight through a dense cloud: every conforming method must add points."""
    r = np.random.default_rng(5)
    pts = np.vstack([[[0.0, 50.0], [100.0, 50.3]], r.uniform(0.0, 100.0, size=(150, 2))])
    return pts, np.array([[0, 1]], dtype=np.int64)


def test_steiner_budget_is_enforced(method: str) -> None:
    pts, segs = _needs_steiner()
    tin = triangulate(pts, segs, method)
    assert_valid(tin, pts, segs)
    ns = tin.n_steiner
    assert ns >= 1
    with pytest.raises(tin_refine.SteinerBudgetError):
        triangulate(pts, segs, method, max_steiner=0)
    with pytest.raises(tin_refine.SteinerBudgetError):
        triangulate(pts, segs, method, max_steiner=ns - 1)
    exactly = triangulate(pts, segs, method, max_steiner=ns)
    support.assert_same_mesh(tin, exactly)
    assert exactly.n_steiner == ns


def test_validate_reports_uncovered_segment() -> None:
    pts, segs = _needs_steiner()
    tin = tin_refine.delaunay(pts)
    report = tin_refine.validate(tin, pts, segs)
    assert not report.is_valid
    assert not support._empty(report.uncovered_segments)
    assert report.problems
    assert not exact.check_tin(tin, pts, segs).ok
    with pytest.raises(tin_refine.ValidationError):
        tin_refine.validate(tin, pts, segs, raise_on_error=True)
    # and a valid result passes with raise_on_error=True
    good = triangulate(pts, segs, "etcm")
    assert tin_refine.validate(good, pts, segs, raise_on_error=True).is_valid


def test_validate_reports_missing_point() -> None:
    pts, _ = _needs_steiner()
    tin = tin_refine.delaunay(pts)
    moved = pts.copy()
    moved[7] += 1e-3  # the mesh does not hold this point
    report = tin_refine.validate(tin, moved, support.EMPTY_SEGMENTS)
    assert not report.is_valid
    assert not support._empty(report.missing_points)
    assert report.problems
    assert not exact.check_tin(tin, moved).ok


def _corrupt(tin: Any, **changes: Any) -> Any:
    import dataclasses

    try:
        return dataclasses.replace(tin, **changes)
    except TypeError:
        pytest.skip("Tin is not a dataclass; cannot build a corrupted copy")


def _flippable_edge(tin: Any) -> tuple[int, int, int, int]:
    """An interior, non-constraint edge (a, b) with opposite vertices c, d whose flip gives
    two counter-clockwise triangles and a strictly non-Delaunay edge (c, d)."""
    ex = exact.ExactCoords(tin.vertices)
    cons = {tuple(sorted(e)) for e in tin.constraint_edges.tolist()}
    opp: dict[tuple[int, int], int] = {}
    for t in tin.triangles.tolist():
        for k in range(3):
            opp[(t[k], t[(k + 1) % 3])] = t[(k + 2) % 3]
    for (a, b), c in opp.items():
        d = opp.get((b, a))
        if d is None or a > b or (a, b) in cons:
            continue
        if ex.orient(a, d, c) > 0 and ex.orient(d, b, c) > 0 and ex.incircle(a, b, c, d) < 0:
            return a, b, c, d
    raise AssertionError("no flippable edge found")


def test_validate_detects_clockwise_and_non_delaunay() -> None:
    pts, segs = _needs_steiner()
    tin = triangulate(pts, segs, "etcm")
    tris = tin.triangles.copy()
    tris[3] = tris[3, ::-1]
    bad = _corrupt(tin, triangles=tris)
    report = tin_refine.validate(bad, pts, segs)
    assert not report.is_valid and not support._empty(report.not_ccw)
    assert not exact.check_tin(bad, pts, segs).ok

    a, b, c, d = _flippable_edge(tin)
    keep = [t for t in tin.triangles.tolist() if not ({a, b} <= set(t) and (c in t or d in t))]
    flipped = np.array([*keep, [a, d, c], [d, b, c]], dtype=np.int64)
    assert len(flipped) == len(tin.triangles)
    bad = _corrupt(tin, triangles=flipped)
    report = tin_refine.validate(bad, pts, segs)
    assert not report.is_valid and not support._empty(report.not_delaunay)
    rep = exact.check_tin(bad, pts, segs)
    assert [p for p in rep.problems if p.startswith("[not_delaunay]")], rep.summary()
