"""Hypothesis strategies for random point sets and PSLGs."""

from __future__ import annotations

from typing import Any

import numpy as np
import support
from hypothesis import assume
from hypothesis import strategies as st

# (scale, origin x, origin y): unit square, UTM at millimetre scale, km scale off-origin,
# sub-millimetre near the origin.
FRAMES = [
    (1.0, 0.0, 0.0),
    (0.001, 500_000.0, 5_000_000.0),
    (1000.0, -300_000.0, 200_000.0),
    (1e-4, 0.0, 0.0),
]


@st.composite
def point_sets(draw: Any, min_n: int = 3, max_n: int = 40, duplicates: bool = False) -> Any:
    """(N, 2) float64 points with at least three non-collinear ones.

    Half of the sets are lattice points (many collinear and cocircular subsets), half are
    decimals with 9 digits; ``duplicates`` allows exactly repeated points."""
    n = draw(st.integers(min_n, max_n))
    scale, ox, oy = draw(st.sampled_from(FRAMES))
    if draw(st.booleans()):
        cell = st.tuples(st.integers(0, 9), st.integers(0, 9))
        ij = draw(st.lists(cell, min_size=n, max_size=n, unique=not duplicates))
        xy = np.array(ij, dtype=np.float64) * (100.0 / 9.0)
    else:
        coord = st.floats(0.0, 1.0, allow_nan=False, allow_infinity=False).map(
            lambda v: round(v, 9)
        )
        xy = np.array(
            draw(st.lists(st.tuples(coord, coord), min_size=n, max_size=n, unique=not duplicates)),
            dtype=np.float64,
        )
        xy *= 100.0
    pts = np.ascontiguousarray(np.c_[ox + scale * xy[:, 0], oy + scale * xy[:, 1]])
    if duplicates and len(pts) > 3 and draw(st.booleans()):
        # repeat a few rows exactly, at random positions
        k = draw(st.integers(1, 4))
        src = draw(st.lists(st.integers(0, len(pts) - 1), min_size=k, max_size=k))
        for s in src:
            at = draw(st.integers(0, len(pts)))
            pts = np.insert(pts, at, pts[s], axis=0)
    if not duplicates:
        assume(len(np.unique(pts, axis=0)) == len(pts))
    assume(support.has_three_noncollinear(pts))
    return pts


def index_pairs(n: int, max_size: int = 12, allow_loops: bool = False) -> Any:
    idx = st.integers(0, n - 1)
    pair = st.tuples(idx, idx)
    if not allow_loops:
        pair = pair.filter(lambda p: p[0] != p[1])
    return st.lists(pair, min_size=0, max_size=max_size)


@st.composite
def noncrossing_pslgs(draw: Any, max_n: int = 40, max_segments: int = 12) -> Any:
    pts = draw(point_sets(max_n=max_n))
    pairs = draw(index_pairs(len(pts), max_size=max_segments * 2))
    segs = support.noncrossing_subset(pts, pairs)[:max_segments]
    return pts, segs


@st.composite
def crossing_pslgs(draw: Any, max_n: int = 30, max_segments: int = 10) -> Any:
    """Arbitrary segments between (possibly duplicated) points: crossings, overlaps,
    T-junctions, repeated and zero-length segments."""
    pts = draw(point_sets(max_n=max_n, duplicates=True))
    pairs = draw(index_pairs(len(pts), max_size=max_segments, allow_loops=True))
    segs = np.array(pairs, dtype=np.int64).reshape(-1, 2)
    return pts, segs
