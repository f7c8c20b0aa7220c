"""Generators of hard planar straight-line graphs for the engine, by family.

Each family is a function ``(rng, n) -> (points, segments)`` making an input of about
``n`` points from a numpy ``Generator``; :func:`transformed` then rotates, translates to UTM
magnitudes or scales it. Used by ``tests/test_engine_robustness.py`` (a few seeds per run)
and ``benchmarks/fuzz_campaign.py`` (thousands, with a table of outcomes).

The families are the near-degeneracies that break meshers on real data (issue 13):

* ``end_ulps``: points a few ulps from a segment's end;
* ``interior_ulps``: points a few ulps from a segment's interior;
* ``collinear_overlap``: segments overlapping along one line, their ends computed on it in
  floating point (so a few ulps off it) and nudged by a few more;
* ``concurrent_star``: lines through a centre no double holds (their crossings a few ulps
  apart);
* ``epsilon_grid``: a small grid of points a few ulps apart (every point a cluster with its
  neighbours), rotated, with segments between grid points;
* ``rotated_grid``: a lattice rotated by an arbitrary angle (near-collinear and
  near-cocircular everywhere) with segments along and across it;
* ``close_parallel``: nearly parallel segments a small fraction of their length apart
  (features, not rounding: a mesher must separate them);
* ``random_small``: uniform points and random segments, crossings and all;
* ``lattice``: a small lattice of unrepresentable steps with random segments (overlaps,
  segments through points, crossings a few ulps off lattice points);
* ``near_duplicates``: random points with near-duplicates within 1e-12 relative.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
Input = tuple[FloatArray, IntArray]
Family = Callable[[np.random.Generator, int], Input]


def nudge(x: FloatArray, k: NDArray[np.int64]) -> FloatArray:
    """Each value moved by ``k`` ulps of its own magnitude (0 stays 0: its neighbours are
    subnormal, which the engine refuses)."""
    x = np.asarray(x, dtype=np.float64)
    bits = np.abs(x).view(np.int64) + k
    out = np.abs(bits).view(np.float64) * np.sign(x)
    return np.where(x == 0.0, 0.0, out)


def _segments(rng: np.random.Generator, n_points: int, n: int) -> IntArray:
    s = rng.integers(0, n_points, size=(n, 2))
    return s[s[:, 0] != s[:, 1]].astype(np.int64)


def _background(rng: np.random.Generator, k: int, scale: float = 10.0) -> FloatArray:
    return rng.uniform(-scale, scale, size=(k, 2))


def end_ulps(rng: np.random.Generator, n: int) -> Input:
    k = max(n - 2, 4)
    a, b = rng.uniform(-100, 100, size=(2, 2))
    near = np.repeat(b[None], int(rng.integers(1, 5)), axis=0)
    near = nudge(near, rng.integers(-4, 5, size=near.shape))
    pts = np.vstack([a, b, near, _background(rng, k - len(near), 100.0)])
    segs = [[0, 1]] + _segments(rng, len(pts), int(rng.integers(0, 3))).tolist()
    return pts, np.array(segs, dtype=np.int64)


def interior_ulps(rng: np.random.Generator, n: int) -> Input:
    a, b = rng.uniform(-100, 100, size=(2, 2))
    m = int(rng.integers(1, 6))
    t = rng.uniform(0, 1, size=(m, 1))
    on = a + t * (b - a)
    on = nudge(on, rng.integers(-4, 5, size=on.shape))
    pts = np.vstack([a, b, on, _background(rng, max(n - 2 - m, 3), 100.0)])
    extra = []
    for i in range(m):  # some of the near points start segments of their own
        if rng.random() < 0.5:
            extra.append([2 + i, int(rng.integers(2 + m, len(pts)))])
    return pts, np.array([[0, 1]] + extra, dtype=np.int64)


def collinear_overlap(rng: np.random.Generator, n: int) -> Input:
    a, b = rng.uniform(-10, 10, size=(2, 2))
    m = max(4, min(n, 12))
    t = np.sort(rng.uniform(-0.2, 1.2, size=(m, 1)), axis=0)
    on = a + t * (b - a)
    on = nudge(on, rng.integers(-4, 5, size=on.shape) * (rng.random(on.shape) < 0.5))
    pts = np.vstack([on, _background(rng, 3, 20.0)])
    segs = _segments(rng, m, int(rng.integers(2, 8)))
    return pts, segs


def concurrent_star(rng: np.random.Generator, n: int) -> Input:
    k = int(rng.integers(3, max(4, n // 2) + 1))
    centre = np.array([0.1, 1.0 / 3.0]) * rng.choice([1.0, 7.0, 1e3])
    ang = np.sort(rng.uniform(0, np.pi, size=k))
    radius = rng.uniform(1, 100)
    a = np.c_[np.cos(ang), np.sin(ang)] * radius + centre
    pts = np.vstack([a, 2 * centre - a])
    segs = np.c_[np.arange(k), np.arange(k) + k].astype(np.int64)
    return pts, segs


def epsilon_grid(rng: np.random.Generator, n: int) -> Input:
    side = int(rng.integers(2, 6))
    base = rng.uniform(-50, 50, size=2)
    ij = np.array([(i, j) for i in range(side) for j in range(side)], dtype=np.int64)
    pts = nudge(np.repeat(base[None], len(ij), axis=0), ij * int(rng.integers(1, 4)))
    far = _background(rng, 4, 100.0)
    pts = np.vstack([pts, far])
    segs = _segments(rng, len(pts), int(rng.integers(2, 10)))
    return pts, segs


def rotated_grid(rng: np.random.Generator, n: int) -> Input:
    side = max(3, int(np.sqrt(n)))
    step = rng.choice([1.0, 0.1, 1e-3])
    g = np.array([(i, j) for i in range(side) for j in range(side)], dtype=float) * step
    th = rng.uniform(0, np.pi)
    rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    pts = g @ rot.T
    idx = lambda i, j: i * side + j
    segs = []
    for _ in range(int(rng.integers(1, 6))):
        i, j = rng.integers(0, side, size=2)
        k = int(rng.integers(1, side))
        if rng.random() < 0.5 and j + k < side:
            segs.append([idx(i, j), idx(i, j + k)])  # along a grid line
        else:
            segs.append([idx(i, j), int(rng.integers(0, side * side))])
    segs = [s for s in segs if s[0] != s[1]]
    return pts, np.array(segs, dtype=np.int64).reshape(-1, 2)


def close_parallel(rng: np.random.Generator, n: int) -> Input:
    length = rng.uniform(1, 100)
    gap = length * rng.choice([1e-2, 1e-3, 1e-4, 1e-5, 1e-6])
    k = int(rng.integers(2, 5))
    th = rng.uniform(0, np.pi)
    d = np.array([np.cos(th), np.sin(th)])
    normal = np.array([-d[1], d[0]])
    pts, segs = [], []
    for i in range(k):
        shift = rng.uniform(-0.3, 0.3) * length
        a = i * gap * normal + shift * d
        b = a + length * d * rng.uniform(0.7, 1.3)
        segs.append([len(pts), len(pts) + 1])
        pts.extend([a, b])
    pts.extend(_background(rng, 3, 2 * length))
    return np.array(pts), np.array(segs, dtype=np.int64)


def random_small(rng: np.random.Generator, n: int) -> Input:
    pts = rng.uniform(0, 1, size=(max(n, 3), 2))
    return pts, _segments(rng, len(pts), int(rng.integers(1, max(2, n // 2))))


def lattice(rng: np.random.Generator, n: int) -> Input:
    """Points of a small lattice of unrepresentable steps (multiples of 100/9 or 1/3, scaled
    to millimetres or kilometres), with random segments: collinear overlaps, segments
    through points, crossings on and a few ulps off lattice points."""
    step = rng.choice([100.0 / 9.0, 1.0 / 3.0]) * rng.choice([1e-3, 1.0, 1e3])
    side = int(rng.integers(3, 8))
    ij = rng.integers(0, side, size=(max(n, 4), 2))
    pts = np.unique(ij, axis=0).astype(float) * step
    return pts, _segments(rng, len(pts), int(rng.integers(2, 12)))


def near_duplicates(rng: np.random.Generator, n: int) -> Input:
    pts = rng.uniform(-1, 1, size=(max(n // 2, 3), 2))
    dup = pts[rng.integers(0, len(pts), size=max(n // 2, 1))]
    dup = dup * (1 + 1e-12 * rng.standard_normal(dup.shape))
    pts = np.vstack([pts, dup])
    return pts, _segments(rng, len(pts), int(rng.integers(1, max(2, n // 3))))


FAMILIES: dict[str, Family] = {
    "end_ulps": end_ulps,
    "interior_ulps": interior_ulps,
    "collinear_overlap": collinear_overlap,
    "concurrent_star": concurrent_star,
    "epsilon_grid": epsilon_grid,
    "rotated_grid": rotated_grid,
    "close_parallel": close_parallel,
    "random_small": random_small,
    "lattice": lattice,
    "near_duplicates": near_duplicates,
}

TRANSFORMS = ("identity", "rotate", "utm", "scale_down", "scale_up")


def transformed(points: FloatArray, how: str, rng: np.random.Generator) -> FloatArray:
    """The same input rotated by an arbitrary angle, moved to UTM magnitudes or scaled by
    1e-3 or 1e3 (each rounding the coordinates anew)."""
    if how == "identity":
        return points
    if how == "rotate":
        th = rng.uniform(0, 2 * np.pi)
        rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        return points @ rot.T
    if how == "utm":
        return points + np.array([500_000.0, 5_000_000.0])
    if how == "scale_down":
        return points * 1e-3
    if how == "scale_up":
        return points * 1e3
    raise ValueError(f"unknown transform {how!r}")


def make(family: str, seed: int, n: int = 12, how: str = "identity") -> Input:
    """Input number ``seed`` of ``family``, about ``n`` points, transformed ``how``."""
    rng = np.random.default_rng([seed, list(FAMILIES).index(family)])
    points, segments = FAMILIES[family](rng, n)
    points = np.ascontiguousarray(transformed(np.asarray(points, float), how, rng))
    return points, np.ascontiguousarray(np.asarray(segments, dtype=np.int64).reshape(-1, 2))
