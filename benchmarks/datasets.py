"""Deterministic benchmark data sets for tin-refine.

Three families:

* :func:`paper_uniform` -- the data of Tian, Xu & Li (2009): ``N`` uniform random
  points in ``[0, 1000]^2`` and ``round(0.15 * N)`` pairwise non-crossing feature
  segments whose endpoints are data points and which are *not* edges of the
  Delaunay triangulation of the points (so every one of them needs work).
* :func:`clustered` -- dense survey lines (many parallel tracks with a small
  along-track spacing and noise) beside a sparse uniform background, with
  segments chosen the same way and in the same ratio.
* :func:`hard_cases` -- small adversarial inputs: fans of segments sharing an
  apex at tiny angles, and pairs of parallel breaklines very close together.

Every generator is a pure function of its arguments (fixed seeds), so the same
call always returns bit-identical arrays.

Segment selection
-----------------
For each point (in a seeded random order) one candidate segment goes to a random
one of its ``k`` nearest neighbours that is not a Delaunay edge.  Candidates are
binned into a uniform grid by bounding box, all pairs sharing a cell are tested,
and a greedy pass in candidate order keeps a candidate unless it crosses or
touches an already kept one.  Two segments may share an endpoint, but must not
overlap there.  The orientation test is a floating-point determinant with a
forward error bound: a result whose sign is not certain counts as zero, i.e.
as touching, so uncertain pairs are rejected (conservative, never a false
"non-crossing").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

DOMAIN = 1000.0
SEGMENT_RATIO = 0.15

# Relative error bound for a 2x2 orientation determinant computed in doubles
# (Shewchuk's ccwerrboundA is (3 + 16 eps) eps; we use a slightly looser one).
_ORIENT_ERR = 4.0 * np.finfo(np.float64).eps


@dataclass
class Dataset:
    """A benchmark input: points, constraint segments and a description."""

    name: str
    family: str
    points: FloatArray
    segments: IntArray
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def n_points(self) -> int:
        return int(self.points.shape[0])

    @property
    def n_segments(self) -> int:
        return int(self.segments.shape[0])


# ---------------------------------------------------------------------------
# geometry helpers
# ---------------------------------------------------------------------------


def _orient_sign(
    ax: FloatArray,
    ay: FloatArray,
    bx: FloatArray,
    by: FloatArray,
    cx: FloatArray,
    cy: FloatArray,
) -> NDArray[np.int8]:
    """Sign of orient(a, b, c) with uncertain results mapped to 0."""
    acx = ax - cx
    bcx = bx - cx
    acy = ay - cy
    bcy = by - cy
    left = acx * bcy
    right = acy * bcx
    det = left - right
    bound = _ORIENT_ERR * (np.abs(left) + np.abs(right))
    out = np.zeros(det.shape, dtype=np.int8)
    out[det > bound] = 1
    out[det < -bound] = -1
    return out


def segments_conflict(points: FloatArray, s: IntArray, t: IntArray) -> NDArray[np.bool_]:
    """Vectorised test: does segment ``s[i]`` cross, touch or overlap ``t[i]``?

    Segments that only share an endpoint (and are not collinear there in the
    same direction) do not conflict.  Identical segments conflict.
    """
    s = np.asarray(s, dtype=np.int64)
    t = np.asarray(t, dtype=np.int64)
    out = np.zeros(s.shape[0], dtype=bool)
    if s.shape[0] == 0:
        return out
    s0, s1, t0, t1 = s[:, 0], s[:, 1], t[:, 0], t[:, 1]
    same = ((s0 == t0) & (s1 == t1)) | ((s0 == t1) & (s1 == t0))
    shared = ((s0 == t0) | (s0 == t1) | (s1 == t0) | (s1 == t1)) & ~same
    out[same] = True

    # --- pairs sharing exactly one endpoint: conflict iff collinear overlap
    idx = np.flatnonzero(shared)
    if idx.size:
        a0, a1, b0, b1 = s0[idx], s1[idx], t0[idx], t1[idx]
        # common vertex c, other ends p (of s) and q (of t)
        c = np.where((a0 == b0) | (a0 == b1), a0, a1)
        p = np.where(a0 == c, a1, a0)
        q = np.where(b0 == c, b1, b0)
        cx, cy = points[c, 0], points[c, 1]
        px, py = points[p, 0], points[p, 1]
        qx, qy = points[q, 0], points[q, 1]
        o = _orient_sign(cx, cy, px, py, qx, qy)
        dot = (px - cx) * (qx - cx) + (py - cy) * (qy - cy)
        out[idx] = (o == 0) & (dot > 0)

    # --- disjoint index pairs: classic straddle test with touching
    idx = np.flatnonzero(~shared & ~same)
    if idx.size:
        a0, a1, b0, b1 = s0[idx], s1[idx], t0[idx], t1[idx]
        ax, ay = points[a0, 0], points[a0, 1]
        bx, by = points[a1, 0], points[a1, 1]
        cx, cy = points[b0, 0], points[b0, 1]
        dx, dy = points[b1, 0], points[b1, 1]
        o1 = _orient_sign(ax, ay, bx, by, cx, cy).astype(np.int16)
        o2 = _orient_sign(ax, ay, bx, by, dx, dy).astype(np.int16)
        o3 = _orient_sign(cx, cy, dx, dy, ax, ay).astype(np.int16)
        o4 = _orient_sign(cx, cy, dx, dy, bx, by).astype(np.int16)
        general = (o1 * o2 <= 0) & (o3 * o4 <= 0)
        collinear = (o1 == 0) & (o2 == 0)
        # collinear: conflict iff the bounding boxes meet
        boxes = (
            (np.maximum(ax, bx) >= np.minimum(cx, dx))
            & (np.maximum(cx, dx) >= np.minimum(ax, bx))
            & (np.maximum(ay, by) >= np.minimum(cy, dy))
            & (np.maximum(cy, dy) >= np.minimum(ay, by))
        )
        out[idx] = np.where(collinear, boxes, general)
    return out


def _unique_int(x: IntArray) -> IntArray:
    """Sorted unique values (sort based; numpy's hash-based unique is slow here)."""
    s = np.sort(x)
    if s.size == 0:
        return s
    return s[np.r_[True, s[1:] != s[:-1]]]


def _first_occurrence(x: IntArray) -> IntArray:
    """Indices of the first occurrence of each distinct value, in input order."""
    order = np.argsort(x, kind="stable")
    s = x[order]
    if s.size == 0:
        return order
    first = order[np.r_[True, s[1:] != s[:-1]]]
    first.sort()
    return first


def _spatial_order(points: FloatArray) -> IntArray:
    """A boustrophedon grid order; makes Qhull markedly faster on big inputs."""
    n = points.shape[0]
    lo = points.min(axis=0)
    ext = float(np.max(points.max(axis=0) - lo)) or 1.0
    cells = max(1, int(math.sqrt(n)))
    g = np.minimum(((points - lo) / ext * cells).astype(np.int64), cells - 1)
    col = np.where(g[:, 1] % 2 == 0, g[:, 0], -g[:, 0])
    return np.lexsort((col, g[:, 1]))


def delaunay_edge_keys(points: FloatArray) -> IntArray:
    """Sorted unique keys ``min * N + max`` of the Delaunay edges of ``points``."""
    from scipy.spatial import Delaunay  # lazy: benchmark workers need no scipy

    n = points.shape[0]
    order = _spatial_order(points)
    simp = order[Delaunay(points[order]).simplices.astype(np.int64)]
    e = np.concatenate([simp[:, [0, 1]], simp[:, [1, 2]], simp[:, [2, 0]]])
    lo = np.minimum(e[:, 0], e[:, 1])
    hi = np.maximum(e[:, 0], e[:, 1])
    return _unique_int(lo * n + hi)


def _in_sorted(keys: IntArray, sorted_keys: IntArray) -> NDArray[np.bool_]:
    """Membership of ``keys`` in the sorted array ``sorted_keys``."""
    if sorted_keys.size == 0:
        return np.zeros(keys.shape, dtype=bool)
    order = np.argsort(keys)
    q = keys[order]  # sorted queries keep the binary searches cache friendly
    pos = np.minimum(np.searchsorted(sorted_keys, q), sorted_keys.size - 1)
    out = np.empty(keys.shape, dtype=bool)
    out[order] = sorted_keys[pos] == q
    return out


def _grid_pairs(points: FloatArray, segs: IntArray) -> tuple[IntArray, IntArray]:
    """All index pairs (i < j) of segments whose bounding boxes share a grid cell."""
    m = segs.shape[0]
    p0 = points[segs[:, 0]]
    p1 = points[segs[:, 1]]
    lo = np.minimum(p0, p1)
    hi = np.maximum(p0, p1)
    length = np.linalg.norm(p1 - p0, axis=1)
    bb_lo = points.min(axis=0)
    extent = float(np.max(points.max(axis=0) - bb_lo)) or 1.0
    # cell about the size of a typical segment, but not so small that a huge
    # number of cells is needed
    h = max(float(np.quantile(length, 0.9)), extent / 4096.0, 1e-12)
    ncell = math.ceil(extent / h) + 1
    c_lo = np.floor((lo - bb_lo) / h).astype(np.int64)
    c_hi = np.floor((hi - bb_lo) / h).astype(np.int64)
    nx = c_hi[:, 0] - c_lo[:, 0] + 1
    ny = c_hi[:, 1] - c_lo[:, 1] + 1
    cnt = nx * ny
    seg_id = np.repeat(np.arange(m, dtype=np.int64), cnt)
    start = np.repeat(np.cumsum(cnt) - cnt, cnt)
    local = np.arange(seg_id.size, dtype=np.int64) - start
    nxr = np.repeat(nx, cnt)
    cx = np.repeat(c_lo[:, 0], cnt) + local % nxr
    cy = np.repeat(c_lo[:, 1], cnt) + local // nxr
    cell = cx * ncell + cy
    order = np.lexsort((seg_id, cell))
    cell = cell[order]
    seg_id = seg_id[order]
    # group boundaries
    firsts = np.flatnonzero(np.r_[True, cell[1:] != cell[:-1]])
    sizes = np.diff(np.r_[firsts, cell.size])
    group_end = np.repeat(firsts + sizes, sizes)
    a_list: list[IntArray] = []
    b_list: list[IntArray] = []
    pos = np.arange(cell.size, dtype=np.int64)
    d = 1
    alive = pos + d < group_end
    while alive.any():
        i = pos[alive]
        a_list.append(seg_id[i])
        b_list.append(seg_id[i + d])
        d += 1
        alive = pos + d < group_end
    if not a_list:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty
    a = np.concatenate(a_list)
    b = np.concatenate(b_list)
    lo_i = np.minimum(a, b)
    hi_i = np.maximum(a, b)
    key = _unique_int(lo_i * m + hi_i)
    return key // m, key % m


def _greedy_independent(
    m: int, a: IntArray, b: IntArray, blocked: NDArray[np.bool_]
) -> NDArray[np.bool_]:
    """Sequential greedy (in index order) on the conflict graph, vectorised.

    ``a < b`` are conflicting pairs; ``blocked`` marks candidates rejected up
    front.  Returns the set the sequential rule "keep i unless it conflicts
    with a kept j < i" would keep, computed by rounds over the dependency graph.
    """
    UNKNOWN, KEEP, DROP = 0, 1, 2
    state = np.zeros(m, dtype=np.int8)
    state[blocked] = DROP
    while True:
        unknown = state == UNKNOWN
        if not unknown.any():
            break
        # a candidate with a kept predecessor is dropped
        kept_pred = np.zeros(m, dtype=bool)
        kept_pred[b[state[a] == KEEP]] = True
        state[unknown & kept_pred] = DROP
        unknown = state == UNKNOWN
        # a candidate whose predecessors are all decided-dropped is kept
        open_pred = np.zeros(m, dtype=bool)
        open_pred[b[state[a] == UNKNOWN]] = True
        state[unknown & ~open_pred] = KEEP
    return state == KEEP


def feature_segments(
    points: FloatArray,
    n_segments: int,
    seed: int,
    k: int = 8,
    max_rounds: int = 12,
) -> IntArray:
    """Choose ``n_segments`` non-crossing, non-Delaunay segments between points.

    Raises ``RuntimeError`` if that many cannot be found.
    """
    from scipy.spatial import cKDTree

    n = points.shape[0]
    rng = np.random.default_rng(seed)
    dt_keys = delaunay_edge_keys(points)
    kk = min(k, n - 1)
    _, nbr = cKDTree(points).query(points, k=kk + 1, workers=-1)
    nbr = np.asarray(nbr, dtype=np.int64)[:, 1:]
    lo = np.minimum(np.arange(n)[:, None], nbr)
    hi = np.maximum(np.arange(n)[:, None], nbr)
    ok = ~_in_sorted((lo * n + hi).ravel(), dt_keys).reshape(n, kk)
    ok &= nbr != np.arange(n)[:, None]

    accepted = np.zeros((0, 2), dtype=np.int64)
    accepted_keys = np.zeros(0, dtype=np.int64)
    for _ in range(max_rounds):
        need = n_segments - accepted.shape[0]
        if need <= 0:
            break
        # one candidate per point: a random admissible neighbour
        score = rng.random((n, kk))
        score[~ok] = -1.0
        choice = np.argmax(score, axis=1)
        has = score[np.arange(n), choice] >= 0.0
        src = np.flatnonzero(has)
        dst = nbr[src, choice[src]]
        order = rng.permutation(src.size)
        src, dst = src[order], dst[order]
        keys = np.minimum(src, dst) * n + np.maximum(src, dst)
        first = _first_occurrence(keys)
        src, dst, keys = src[first], dst[first], keys[first]
        fresh = ~_in_sorted(keys, accepted_keys)
        src, dst, keys = src[fresh], dst[fresh], keys[fresh]
        # limit the batch: a moderate surplus keeps the conflict graph sparse
        limit = max(3 * need, 1000)
        src, dst, keys = src[:limit], dst[:limit], keys[:limit]
        if src.size == 0:
            break
        cand = np.stack([src, dst], axis=1)
        na = accepted.shape[0]
        allsegs = np.concatenate([accepted, cand])
        a, b = _grid_pairs(points, allsegs)
        conf = segments_conflict(points, allsegs[a], allsegs[b])
        a, b = a[conf], b[conf]
        m = allsegs.shape[0]
        blocked = np.zeros(m, dtype=bool)
        # candidates conflicting with an already accepted segment are dropped
        with_acc = a < na
        blocked[b[with_acc]] = True
        a, b = a[~with_acc], b[~with_acc]
        blocked[:na] = True  # accepted ones are not re-decided
        keep = _greedy_independent(m, a, b, blocked)
        new = np.flatnonzero(keep[na:])[:need]
        accepted = np.concatenate([accepted, cand[new]])
        accepted_keys = np.concatenate([accepted_keys, keys[new]])
        accepted_keys.sort()
    if accepted.shape[0] < n_segments:
        raise RuntimeError(f"found only {accepted.shape[0]} of {n_segments} non-crossing segments")
    return accepted[:n_segments]


def check_segments(points: FloatArray, segments: IntArray) -> None:
    """Assert that ``segments`` are pairwise non-crossing (slow-ish, for tests)."""
    a, b = _grid_pairs(points, segments)
    conf = segments_conflict(points, segments[a], segments[b])
    if conf.any():
        i = int(np.flatnonzero(conf)[0])
        raise AssertionError(f"segments {a[i]} and {b[i]} conflict")


# ---------------------------------------------------------------------------
# generators
# ---------------------------------------------------------------------------


def _dedupe_points(points: FloatArray) -> FloatArray:
    """Drop exact duplicate rows, keeping first occurrences in input order."""
    order = np.lexsort((points[:, 1], points[:, 0]))
    s = points[order]
    dup = np.zeros(points.shape[0], dtype=bool)
    dup[order[1:]] = np.all(s[1:] == s[:-1], axis=1)
    return np.ascontiguousarray(points[~dup])


def paper_uniform(n: int, seed: int = 2009, k: int = 8) -> Dataset:
    """The paper's data: ``n`` uniform points, ``round(0.15 n)`` feature segments."""
    rng = np.random.default_rng([seed, n])
    pts = _dedupe_points(rng.uniform(0.0, DOMAIN, size=(n, 2)))
    while pts.shape[0] < n:  # practically never
        extra = rng.uniform(0.0, DOMAIN, size=(n - pts.shape[0], 2))
        pts = _dedupe_points(np.concatenate([pts, extra]))
    n_seg = round(SEGMENT_RATIO * n)
    segs = feature_segments(pts, n_seg, seed=seed * 7 + n, k=k)
    return Dataset(
        name=f"uniform-{n}",
        family="uniform",
        points=pts,
        segments=segs,
        meta={"n": n, "seed": seed, "k": k, "domain": DOMAIN},
    )


def clustered(
    n: int,
    seed: int = 77,
    line_fraction: float = 0.8,
    aspect: float = 20.0,
    angle_deg: float = 20.0,
    k: int = 8,
) -> Dataset:
    """Dense survey lines in a rotated square block plus a uniform background.

    ``line_fraction`` of the points lie on parallel tracks inside a 500 x 500
    block (rotated by ``angle_deg``); the cross-track spacing is ``aspect``
    times the along-track spacing.  Along-track positions are jittered by 10 %
    of the spacing and cross-track by 5 %.  The rest is uniform in the domain.
    """
    rng = np.random.default_rng([seed, n])
    n_line = round(line_fraction * n)
    side = 500.0
    along = math.sqrt(side * side / (aspect * n_line))
    cross = aspect * along
    n_tracks = max(1, int(side // cross))
    per_track = math.ceil(n_line / n_tracks)
    t = (np.arange(per_track) + 0.5) * (side / per_track)
    spacing = side / per_track
    u = np.tile(t, n_tracks)[:n_line]
    v = np.repeat((np.arange(n_tracks) + 0.5) * (side / n_tracks), per_track)[:n_line]
    u = u + rng.normal(0.0, 0.1 * spacing, n_line)
    v = v + rng.normal(0.0, 0.05 * spacing, n_line)
    th = math.radians(angle_deg)
    c, s = math.cos(th), math.sin(th)
    u0, v0 = u - side / 2, v - side / 2
    centre = (420.0, 500.0)
    lx = centre[0] + c * u0 - s * v0
    ly = centre[1] + s * u0 + c * v0
    lines = np.stack([lx, ly], axis=1)
    bg = rng.uniform(0.0, DOMAIN, size=(n - n_line, 2))
    pts = _dedupe_points(np.concatenate([lines, bg]))
    while pts.shape[0] < n:
        extra = rng.uniform(0.0, DOMAIN, size=(n - pts.shape[0], 2))
        pts = _dedupe_points(np.concatenate([pts, extra]))
    n_seg = round(SEGMENT_RATIO * n)
    segs = feature_segments(pts, n_seg, seed=seed * 7 + n, k=k)
    return Dataset(
        name=f"clustered-{n}",
        family="clustered",
        points=pts,
        segments=segs,
        meta={
            "n": n,
            "seed": seed,
            "tracks": n_tracks,
            "along_spacing": spacing,
            "cross_spacing": side / n_tracks,
            "line_fraction": line_fraction,
            "k": k,
        },
    )


def _background(rng: np.random.Generator, n_bg: int) -> FloatArray:
    return rng.uniform(0.0, DOMAIN, size=(n_bg, 2))


def fan(
    angle_deg: float, k: int = 8, length: float = 300.0, n_bg: int = 200, seed: int = 5
) -> Dataset:
    """``k`` segments from a common apex, consecutive ones ``angle_deg`` apart."""
    rng = np.random.default_rng([seed, k, n_bg])
    apex = np.array([[503.25, 497.5]])
    base = math.radians(17.0)
    ang = base + np.radians(angle_deg) * np.arange(k)
    tips = apex + length * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    bg = _background(rng, n_bg)
    pts = np.concatenate([apex, tips, bg])
    segs = np.stack([np.zeros(k, dtype=np.int64), np.arange(1, k + 1, dtype=np.int64)], axis=1)
    return Dataset(
        name=f"fan-{k}x{angle_deg:g}deg",
        family="fan",
        points=pts,
        segments=segs,
        meta={"angle_deg": angle_deg, "k": k, "length": length, "n_bg": n_bg},
    )


def parallel_lines(
    gap: float, pieces: int = 4, length: float = 800.0, n_bg: int = 200, seed: int = 6
) -> Dataset:
    """Two parallel breaklines ``gap`` apart, each split into ``pieces`` segments.

    The break points of the second line are staggered by a third of a piece.
    """
    rng = np.random.default_rng([seed, pieces, n_bg])
    th = math.radians(7.0)
    d = np.array([math.cos(th), math.sin(th)])
    nrm = np.array([-d[1], d[0]])
    start = np.array([100.0, 400.0])
    t1 = np.linspace(0.0, length, pieces + 1)
    t2 = t1 + length / pieces / 3.0
    l1 = start + t1[:, None] * d
    l2 = start + gap * nrm + t2[:, None] * d
    bg = _background(rng, n_bg)
    pts = np.concatenate([l1, l2, bg])
    i1 = np.arange(pieces + 1, dtype=np.int64)
    i2 = i1 + pieces + 1
    segs = np.concatenate(
        [np.stack([i1[:-1], i1[1:]], axis=1), np.stack([i2[:-1], i2[1:]], axis=1)]
    )
    return Dataset(
        name=f"parallel-{gap:g}m",
        family="parallel",
        points=pts,
        segments=segs,
        meta={"gap": gap, "pieces": pieces, "length": length, "n_bg": n_bg},
    )


def hard_cases() -> list[Dataset]:
    """The small adversarial suite: fans at 1, 0.1, 0.01 degrees; gaps 1 m, 1 cm."""
    out = [fan(a) for a in (1.0, 0.1, 0.01)]
    out += [parallel_lines(g) for g in (1.0, 0.01)]
    return out


def paper_sizes(max_n: int = 1_000_000, count: int = 15, min_n: int = 1000) -> list[int]:
    """Geometrically spread sizes from ``min_n`` to ``max_n`` (rounded, unique)."""
    if max_n <= min_n:
        return [max_n]
    sizes = np.unique(np.round(np.geomspace(min_n, max_n, count)).astype(np.int64))
    return [int(x) for x in sizes]


if __name__ == "__main__":
    import sys
    import time

    n_arg = int(sys.argv[1]) if len(sys.argv) > 1 else 100_000
    for gen in (paper_uniform, clustered):
        t0 = time.perf_counter()
        ds = gen(n_arg)
        dt = time.perf_counter() - t0
        print(f"{ds.name}: {ds.n_points} points, {ds.n_segments} segments in {dt:.2f} s")
        t0 = time.perf_counter()
        check_segments(ds.points, ds.segments)
        print(f"  non-crossing check ok ({time.perf_counter() - t0:.2f} s)")
    for ds in hard_cases():
        print(f"{ds.name}: {ds.n_points} points, {ds.n_segments} segments")
