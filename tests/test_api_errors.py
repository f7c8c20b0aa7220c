"""Bad input is refused with a ValueError that names the offending index; the budget error
is a RuntimeError; the result object has the documented shape."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import support

import tin_refine

PTS = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 3.0], [2.0, 1.0], [1.0, 2.0], [3.0, 2.5]])
SEGS = np.array([[0, 2], [1, 3]], dtype=np.int64)


def call(points: Any, segments: Any = SEGS, **kw: Any) -> Any:
    return tin_refine.conforming_delaunay(points, segments, **kw)


# --- non-finite coordinates ---------------------------------------------------------------


@pytest.mark.parametrize("row", [0, 3, 6])
@pytest.mark.parametrize("col", [0, 1])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_point_is_named(method: str, row: int, col: int, bad: float) -> None:
    p = PTS.copy()
    p[row, col] = bad
    with pytest.raises(ValueError, match=rf"points\[{row}\b"):
        call(p, method=method)


def test_non_finite_point_message_example() -> None:
    p = PTS.copy()
    p[3, 1] = np.nan
    with pytest.raises(ValueError, match=r"points\[3\] is not finite"):
        call(p)


def test_non_finite_in_delaunay() -> None:
    p = PTS.copy()
    p[5, 0] = np.inf
    with pytest.raises(ValueError, match=r"points\[5\b"):
        tin_refine.delaunay(p)


# --- magnitudes the exact predicates cannot handle ---------------------------------------


@pytest.mark.parametrize("bad", [5e-324, 1e-80, -1e-50, 1e46, -1e80])
def test_coordinate_magnitude_out_of_range_is_named(method: str, bad: float) -> None:
    # At 1e-80 the predicates' products underflow: refinement used to walk for ever.
    p = PTS.copy()
    p[4, 1] = bad
    with pytest.raises(ValueError, match=r"points\[4\] has coordinate .*2\^-150"):
        call(p, method=method)
    with pytest.raises(ValueError, match=r"points\[4\]"):
        tin_refine.delaunay(p)


def test_coordinate_magnitudes_at_the_limits_are_triangulated() -> None:
    for scale in (2.0**-149, 2.0**148):
        tin = call(PTS * scale)
        support.assert_valid(tin, PTS * scale, SEGS)


def test_non_finite_float32() -> None:
    p = PTS.astype(np.float32)
    p[4, 1] = np.float32("nan")
    with pytest.raises(ValueError, match=r"points\[4\b"):
        call(p)


# --- segment indices ------------------------------------------------------------------------


@pytest.mark.parametrize("value", [7, 8, 1_000_000, 2**40])
def test_segment_index_too_large_is_named(method: str, value: int) -> None:
    s = np.array([[0, 2], [1, 3], [4, value]], dtype=np.int64)
    with pytest.raises(ValueError, match=r"segments\[2\b"):
        call(PTS, s, method=method)


@pytest.mark.parametrize("value", [-1, -7, -(2**40)])
def test_negative_segment_index_is_named(method: str, value: int) -> None:
    s = np.array([[0, 2], [value, 3]], dtype=np.int64)
    with pytest.raises(ValueError, match=r"segments\[1\b"):
        call(PTS, s, method=method)


def test_segment_index_out_of_range_int32_and_uint64() -> None:
    with pytest.raises(ValueError, match=r"segments\[0\b"):
        call(PTS, np.array([[-1, 2]], dtype=np.int32))
    with pytest.raises(ValueError, match=r"segments\[1\b"):
        call(PTS, np.array([[0, 2], [2**63 + 5, 1]], dtype=np.uint64))


def test_segment_index_refers_to_n_not_k() -> None:
    # index N is out of range even though the output will have more vertices
    with pytest.raises(ValueError, match=r"segments\[0\b"):
        call(PTS, np.array([[len(PTS), 0]]))


# --- degenerate point sets ------------------------------------------------------------------


@pytest.mark.parametrize(
    "points",
    [
        np.zeros((0, 2)),
        np.array([[0.0, 0.0]]),
        np.array([[0.0, 0.0], [1.0, 1.0]]),
        np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0]]),  # collinear
        np.array([[0.0, 0.0], [1.0, 1.0], [0.0, 0.0], [1.0, 1.0]]),  # two distinct points
        np.array([[5.0, 5.0]] * 4),
        np.c_[500_000.0 + np.arange(10) / 1024, 5_000_000.0 + np.arange(10) / 512],
    ],
    ids=["empty", "one", "two", "collinear", "duplicates", "same", "utm-collinear"],
)
def test_too_few_non_collinear_points(method: str, points: Any) -> None:
    with pytest.raises(ValueError):
        call(points, support.EMPTY_SEGMENTS, method=method)
    with pytest.raises(ValueError):
        tin_refine.delaunay(points)


def test_three_points_is_enough() -> None:
    p = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    tin = call(p, np.array([[0, 1]]))
    support.assert_valid(tin, p, np.array([[0, 1]]))
    assert len(tin.triangles) == 1


# --- shapes and dtypes ----------------------------------------------------------------------


@pytest.mark.parametrize(
    "points",
    [
        np.zeros((7, 3)),
        np.zeros((7, 1)),
        np.zeros(14),
        np.zeros((7, 2, 1)),
        np.zeros((2, 7)),
    ],
    ids=["n3", "n1", "flat", "3d", "transposed"],
)
def test_points_wrong_shape(points: Any) -> None:
    with pytest.raises(ValueError):
        call(points, support.EMPTY_SEGMENTS)
    with pytest.raises(ValueError):
        tin_refine.delaunay(points)


@pytest.mark.parametrize(
    "segments",
    [
        np.array([[0, 1, 2]]),
        np.array([0, 1, 2, 3]),
        np.array([[[0, 1]]]),
        np.array([[0], [1]]),
    ],
    ids=["m3", "flat", "3d", "m1"],
)
def test_segments_wrong_shape(segments: Any) -> None:
    with pytest.raises(ValueError):
        call(PTS, segments)


@pytest.mark.parametrize(
    "segments",
    [
        np.array([[0.0, 2.0], [1.0, 3.0]]),
        np.array([[0.5, 2.0]]),
        np.array([[0, 2]], dtype=np.float32),
        np.array([["0", "2"]]),
    ],
    ids=["float-integral", "float", "float32", "str"],
)
def test_segments_non_integer_dtype(segments: Any) -> None:
    with pytest.raises(ValueError):
        call(PTS, segments)


def test_points_non_numeric() -> None:
    with pytest.raises(ValueError):
        call(np.array([["a", "b"]] * 4), support.EMPTY_SEGMENTS)


def test_empty_segments_are_fine(method: str) -> None:
    for empty in (np.zeros((0, 2), dtype=np.int64), np.zeros((0, 2), dtype=np.int32)):
        tin = call(PTS, empty, method=method)
        support.assert_valid(tin, PTS, empty)
        assert tin.n_steiner == 0


def test_unknown_method() -> None:
    with pytest.raises(ValueError):
        call(PTS, method="delaunay")


# --- the budget error ----------------------------------------------------------------------


def test_budget_error_type() -> None:
    assert issubclass(tin_refine.SteinerBudgetError, RuntimeError)
    assert not issubclass(tin_refine.SteinerBudgetError, ValueError)
    assert issubclass(tin_refine.ValidationError, Exception)


def test_budget_error_is_raised_not_value_error(method: str) -> None:
    r = np.random.default_rng(1)
    # a segment straight through the middle of a dense cloud: it needs Steiner points
    pts = np.vstack([[[0.0, 50.0], [100.0, 50.3]], r.uniform(0.0, 100.0, size=(150, 2))])
    with pytest.raises(tin_refine.SteinerBudgetError) as info:
        call(pts, np.array([[0, 1]]), method=method, max_steiner=0)
    assert isinstance(info.value, RuntimeError)


# --- the result object ----------------------------------------------------------------------


def test_result_shape(method: str) -> None:
    tin = call(PTS, SEGS, method=method)
    support.check_api_shape(tin, PTS)
    support.assert_valid(tin, PTS, SEGS)
    # the two diagonals cross at (2, 1.5)
    assert tin.stats["crossings_noded"] == 1
    added = support.added_vertices(tin, len(PTS))
    assert np.any((added[:, 0] == 2.0) & (added[:, 1] == 1.5))


def test_validation_report_fields() -> None:
    tin = call(PTS, SEGS)
    rep = tin_refine.validate(tin, PTS, SEGS)
    for name in (
        "is_valid",
        "not_delaunay",
        "not_ccw",
        "uncovered_segments",
        "missing_points",
        "hull_errors",
        "euler_ok",
        "problems",
    ):
        assert hasattr(rep, name), name
    assert isinstance(rep.problems, list)
    assert rep.is_valid is True


def test_quality_keys() -> None:
    q = tin_refine.quality(call(PTS, SEGS))
    assert {"aar_mean", "aar_min", "min_angle_deg", "n_triangles"} <= set(q)


def test_empty_segments_of_the_wrong_shape_are_refused() -> None:
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    with pytest.raises(ValueError, match=r"segments must have shape \(M, 2\)"):
        tin_refine.conforming_delaunay(pts, np.empty((0, 3), dtype=np.int64))
    assert tin_refine.conforming_delaunay(pts, []).n_triangles == 1
    assert tin_refine.conforming_delaunay(pts, np.empty((0, 2), dtype=np.int64)).n_triangles == 1
