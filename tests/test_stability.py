"""Determinism: the output does not depend on segment direction, segment order, the
memory layout or dtype of the input, or on the run."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import strategies as sts
import support
from hypothesis import given, settings
from support import METHODS, assert_same_mesh, triangulate

import tin_refine

BUDGET = 200_000


def _cases() -> dict[str, tuple[Any, Any]]:
    r = np.random.default_rng(21)
    pts = r.uniform(0.0, 100.0, size=(150, 2))
    pairs = [(int(a), int(b)) for a, b in r.integers(0, 150, size=(150, 2))]
    pairs = [(a, b) for a, b in pairs if np.hypot(*(pts[a] - pts[b])) < 40.0]
    noncrossing = (pts, support.noncrossing_subset(pts, pairs))

    cpts = r.uniform(0.0, 100.0, size=(60, 2))
    csegs = r.integers(0, 60, size=(18, 2))
    crossing = (cpts, csegs[csegs[:, 0] != csegs[:, 1]])

    g = support.grid(20, 20)
    lattice = (
        g,
        np.array([[5 * 20, 5 * 20 + 19], [0, 399], [19, 380], [20, 20 * 8 + 19], [3, 395]]),
    )

    dpts = np.vstack([pts[:50], pts[7:9], pts[20:21]])
    dsegs = np.array([[50, 30], [7, 40], [51, 10], [52, 45], [8, 51]])
    duplicates = (dpts, dsegs)

    return {
        "noncrossing": noncrossing,
        "crossing": crossing,
        "lattice": lattice,
        "fan": support.fan(0.1),
        "duplicates": duplicates,
    }


CASES = _cases()


def _run(points: Any, segments: Any, method: str, direct: bool = False) -> Any:
    try:
        return triangulate(points, segments, method, max_steiner=BUDGET, direct=direct)
    except tin_refine.SteinerBudgetError:
        if method == "sapidis":
            pytest.xfail("sapidis exceeded its Steiner budget (documented runaway)")
        raise


@pytest.mark.parametrize("case", sorted(CASES))
def test_swapped_endpoints(method: str, case: str) -> None:
    pts, segs = CASES[case]
    base = _run(pts, segs, method)
    swapped = _run(pts, np.ascontiguousarray(segs[:, ::-1]), method)
    assert_same_mesh(base, swapped)
    assert base.n_steiner == swapped.n_steiner


@pytest.mark.parametrize("case", sorted(CASES))
def test_shuffled_segments(method: str, case: str) -> None:
    pts, segs = CASES[case]
    base = _run(pts, segs, method)
    r = np.random.default_rng(99)
    for _ in range(3):
        perm = r.permutation(len(segs))
        flip = r.random(len(segs)) < 0.5
        s = segs[perm].copy()
        s[flip] = s[flip][:, ::-1]
        other = _run(pts, s, method)
        assert_same_mesh(base, other)


@pytest.mark.parametrize("case", sorted(CASES))
def test_two_runs_identical(method: str, case: str) -> None:
    pts, segs = CASES[case]
    a = _run(pts, segs, method)
    b = _run(pts.copy(), segs.copy(), method)
    assert_same_mesh(a, b)
    assert a.constraint_edges.tobytes() == b.constraint_edges.tobytes()
    assert a.duplicate_of.tobytes() == b.duplicate_of.tobytes()
    assert a.stats == b.stats


@pytest.mark.parametrize("method", METHODS)
@settings(max_examples=25)
@given(pslg=sts.crossing_pslgs())
def test_order_independence_property(method: str, pslg: Any) -> None:
    pts, segs = pslg
    try:
        base = triangulate(pts, segs, method, max_steiner=5_000, timeout=20.0)
    except tin_refine.SteinerBudgetError:
        if method != "etcm" and support.near_degenerate(pts, segs):
            return
        raise
    if len(segs) == 0:
        return
    perm = np.random.default_rng(len(segs)).permutation(len(segs))
    other = triangulate(
        pts, np.ascontiguousarray(segs[perm][:, ::-1]), method, max_steiner=5_000, timeout=20.0
    )
    assert_same_mesh(base, other)


# --- layouts and dtypes -----------------------------------------------------------------


def test_layouts_and_dtypes_give_the_same_mesh(method: str) -> None:
    pts, segs = CASES["noncrossing"]
    base = _run(pts, segs, method)
    variants = [
        (np.asfortranarray(pts), segs),
        (pts, segs.astype(np.int32)),
        (pts, segs.astype(np.uint32)),
        (pts, np.asfortranarray(segs)),
        (np.vstack([pts, pts])[: len(pts)], segs),
        (np.repeat(pts, 2, axis=0)[::2], segs),  # non-contiguous view
    ]
    for p, s in variants:
        assert_same_mesh(base, _run(p, s, method, direct=True))


def test_input_rows_bit_identical_float64(method: str) -> None:
    pts, segs = CASES["noncrossing"]
    tin = _run(pts, segs, method)
    assert np.array_equal(tin.vertices[: len(pts)], pts)
    assert tin.vertices[: len(pts)].tobytes() == pts.tobytes()


def test_input_rows_bit_identical_fortran(method: str) -> None:
    pts, segs = CASES["noncrossing"]
    f = np.asfortranarray(pts)
    tin = _run(f, segs, method, direct=True)
    assert tin.vertices.flags.c_contiguous
    assert tin.vertices[: len(pts)].tobytes() == pts.tobytes()


def test_input_rows_float32_and_int(method: str) -> None:
    r = np.random.default_rng(22)
    p32 = r.uniform(0.0, 100.0, size=(80, 2)).astype(np.float32)
    segs = support.noncrossing_subset(p32.astype(np.float64), [(0, 1), (2, 3), (4, 5), (6, 7)])
    tin = _run(p32, segs, method, direct=True)
    want = p32.astype(np.float64)
    assert tin.vertices.dtype == np.float64
    assert tin.vertices[: len(want)].tobytes() == want.tobytes()
    support.assert_valid(tin, want, segs)

    pint = r.integers(-1000, 1000, size=(80, 2))
    pint = np.unique(pint, axis=0)
    segs = support.noncrossing_subset(pint.astype(np.float64), [(0, 1), (2, 3), (4, 5)])
    tin = _run(pint, segs, method, direct=True)
    want = pint.astype(np.float64)
    assert tin.vertices[: len(want)].tobytes() == want.tobytes()
    support.assert_valid(tin, want, segs)


def test_input_is_not_modified(method: str) -> None:
    pts, segs = CASES["duplicates"]
    p, s = pts.copy(), segs.copy()
    _run(p, s, method, direct=True)
    assert p.tobytes() == pts.tobytes() and s.tobytes() == segs.tobytes()


def test_delaunay_is_deterministic() -> None:
    g = support.grid(20, 20)
    a = tin_refine.delaunay(g)
    b = tin_refine.delaunay(np.asfortranarray(g))
    assert_same_mesh(a, b)
    support.assert_valid(a, g)
