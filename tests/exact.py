"""Independent exact checker for triangulations, used by the test-suite.

Nothing here imports ``tin_refine``: the checker only looks at plain numpy arrays, so the
tests do not have to trust ``tin_refine.validate``.

Exactness
---------
Every float64 is a dyadic rational, so ``fractions.Fraction(x)`` converts it exactly.
:class:`ExactCoords` converts all coordinates of a mesh to Fractions once and rescales them
to Python integers over one common power-of-two denominator; orient2d and incircle are then
evaluated in arbitrary-precision integers, i.e. exact rational arithmetic on the stored
coordinates (no rounding anywhere).  For large meshes an optional floating-point filter with
Shewchuk's *a priori* error bounds decides the clear cases and sends every case the bound
cannot decide to the exact integer code, so decisions are exact either way.

What :func:`check_mesh` verifies
--------------------------------
* array shapes, dtypes, index ranges, finite coordinates;
* ``vertices[:N]`` bit-identical to the input points;
* ``duplicate_of`` consistent: kept points map to themselves, merged points map to a kept
  point with equal coordinates, no two kept points coincide, merged points are unused;
* every triangle strictly counter-clockwise (exact orient2d > 0);
* every directed edge used once (a consistently oriented 2-manifold);
* every interior edge locally Delaunay (opposite vertex not strictly inside the
  circumcircle, exact incircle <= 0) -- with a convex boundary this is global Delaunay;
* every kept input point and every added vertex used by a triangle;
* the boundary edges form one cycle that turns left or goes straight at every vertex and
  winds once (a convex polygon), and the triangles' exact total area equals its area;
* Euler: V - E + T == 1;
* constraints: every constraint edge is a mesh edge, listed once; every input segment
  (endpoints mapped through ``duplicate_of``; zero-length ones skipped) is a chain of
  constraint edges from one endpoint to the other through every kept input point lying
  exactly on the open segment, in order, every chain vertex within the engine's chain
  tolerance of the closed segment and no step going back along it by more than that
  (the definition of ``precision.rs``, restated in :func:`chain_tolerance`); every
  constraint edge lies on some chain; every added vertex (index >= N) is an interior
  vertex of some chain.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

EPS = 2.0**-53
_CCW_ERRBOUND_A = (3.0 + 16.0 * EPS) * EPS
_ICC_ERRBOUND_A = (10.0 + 96.0 * EPS) * EPS
# Below this magnitude a float product may have underflowed and the a priori bounds no
# longer hold; such cases go to the exact code.
_TINY = 1e-150

Number = Union[int, float, Fraction]
FPoint = tuple[Fraction, Fraction]


# ---------------------------------------------------------------------------------------
# Scalar exact predicates on Fractions (used by tests for single questions)
# ---------------------------------------------------------------------------------------


def fpoint(p: Sequence[Number]) -> FPoint:
    """Exact rational copy of a 2-D point (floats convert exactly)."""
    return (Fraction(p[0]), Fraction(p[1]))


def orient2d(a: Sequence[Number], b: Sequence[Number], c: Sequence[Number]) -> Fraction:
    """Exact twice-signed-area of (a, b, c): > 0 counter-clockwise, 0 collinear."""
    ax, ay = fpoint(a)
    bx, by = fpoint(b)
    cx, cy = fpoint(c)
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


def incircle(
    a: Sequence[Number], b: Sequence[Number], c: Sequence[Number], d: Sequence[Number]
) -> Fraction:
    """Exact incircle determinant: > 0 iff d is strictly inside the circle through the
    counter-clockwise triangle (a, b, c)."""
    ax, ay = fpoint(a)
    bx, by = fpoint(b)
    cx, cy = fpoint(c)
    dx, dy = fpoint(d)
    adx, ady = ax - dx, ay - dy
    bdx, bdy = bx - dx, by - dy
    cdx, cdy = cx - dx, cy - dy
    alift = adx * adx + ady * ady
    blift = bdx * bdx + bdy * bdy
    clift = cdx * cdx + cdy * cdy
    return (
        alift * (bdx * cdy - cdx * bdy)
        + blift * (cdx * ady - adx * cdy)
        + clift * (adx * bdy - bdx * ady)
    )


def _sign(v: Number) -> int:
    return (v > 0) - (v < 0)


def on_closed_segment(p: Sequence[Number], a: Sequence[Number], b: Sequence[Number]) -> bool:
    """Exactly: does p lie on the closed segment [a, b]?"""
    if orient2d(a, b, p) != 0:
        return False
    px, py = fpoint(p)
    ax, ay = fpoint(a)
    bx, by = fpoint(b)
    return min(ax, bx) <= px <= max(ax, bx) and min(ay, by) <= py <= max(ay, by)


def classify_segments(
    p1: Sequence[Number], p2: Sequence[Number], q1: Sequence[Number], q2: Sequence[Number]
) -> str:
    """Exact relation of closed segments [p1, p2] and [q1, q2].

    Returns one of ``"disjoint"``, ``"shared_endpoint"`` (they meet only at an endpoint
    common to both), ``"touch"`` (an endpoint of one lies on the other, elsewhere),
    ``"cross"`` (proper crossing of the interiors), ``"overlap"`` (collinear, sharing more
    than one point).
    """
    a, b, c, d = fpoint(p1), fpoint(p2), fpoint(q1), fpoint(q2)
    o1 = _sign(orient2d(a, b, c))
    o2 = _sign(orient2d(a, b, d))
    o3 = _sign(orient2d(c, d, a))
    o4 = _sign(orient2d(c, d, b))
    if o1 == 0 and o2 == 0:
        # Collinear: project on the dominant axis.
        axis = 0 if abs(b[0] - a[0]) >= abs(b[1] - a[1]) else 1
        lo1, hi1 = sorted((a[axis], b[axis]))
        lo2, hi2 = sorted((c[axis], d[axis]))
        lo, hi = max(lo1, lo2), min(hi1, hi2)
        if lo > hi:
            return "disjoint"
        if lo < hi:
            return "overlap"
        common = {a, b} & {c, d}
        return "shared_endpoint" if common else "touch"
    if o1 * o2 > 0 or o3 * o4 > 0:
        return "disjoint"
    if o1 != 0 and o2 != 0 and o3 != 0 and o4 != 0:
        return "cross"
    if {a, b} & {c, d}:
        return "shared_endpoint"
    return "touch"


def intersection_point(
    p1: Sequence[Number], p2: Sequence[Number], q1: Sequence[Number], q2: Sequence[Number]
) -> FPoint | None:
    """Exact intersection point of the (non-parallel) lines p1p2 and q1q2, or None."""
    a, b, c, d = fpoint(p1), fpoint(p2), fpoint(q1), fpoint(q2)
    rx, ry = b[0] - a[0], b[1] - a[1]
    sx, sy = d[0] - c[0], d[1] - c[1]
    den = rx * sy - ry * sx
    if den == 0:
        return None
    t = ((c[0] - a[0]) * sy - (c[1] - a[1]) * sx) / den
    return (a[0] + t * rx, a[1] + t * ry)


def ulp(x: float) -> float:
    return math.ulp(abs(float(x)))


def chain_tolerance(points: ArrayLike) -> Fraction:
    """The engine's chain tolerance for these input points, exactly: 2^-40 M, with M the
    smallest power of two at or above the largest coordinate magnitude (at least 2^-150).
    Written from the definition in ``crates/engine/src/precision.rs``, not from its code."""
    pts = np.asarray(points, dtype=np.float64)
    largest = float(np.abs(pts).max()) if pts.size else 0.0
    m = Fraction(2) ** -150
    while m < largest:
        m *= 2
    return m / 2**40


def close_in_ulps(
    v: Sequence[float], exact: Sequence[Number], ulps: float, scale: float = 0.0
) -> bool:
    """Is float point v within ``ulps`` units in the last place of the exact point, in each
    coordinate?  The ulp is taken at the largest magnitude among the coordinates of v, of
    the exact point and ``scale`` (pass the magnitude of the input coordinates that
    define the point, e.g. a crossing's segment endpoints)."""
    mag = max(abs(float(exact[0])), abs(float(exact[1])), abs(v[0]), abs(v[1]), abs(scale))
    tol = Fraction(ulps * ulp(mag))
    return all(abs(Fraction(float(v[k])) - Fraction(exact[k])) <= tol for k in (0, 1))


# ---------------------------------------------------------------------------------------
# Exact integer coordinates for a whole mesh
# ---------------------------------------------------------------------------------------


class ExactCoords:
    """All coordinates of a mesh as integers over one common denominator ``den``."""

    def __init__(self, xy: NDArray[np.float64]):
        xy = np.asarray(xy, dtype=np.float64)
        self.xy = xy
        fracs = [Fraction(v) for v in xy.ravel().tolist()]
        den = 1
        for f in fracs:
            den = max(den, f.denominator)
        # float denominators are powers of two, so the largest one is a common multiple
        assert den & (den - 1) == 0
        nums = [f.numerator * (den // f.denominator) for f in fracs]
        self.den = den
        self.x: list[int] = nums[0::2]
        self.y: list[int] = nums[1::2]

    def orient(self, a: int, b: int, c: int) -> int:
        x, y = self.x, self.y
        return (x[b] - x[a]) * (y[c] - y[a]) - (y[b] - y[a]) * (x[c] - x[a])

    def incircle(self, a: int, b: int, c: int, d: int) -> int:
        x, y = self.x, self.y
        adx, ady = x[a] - x[d], y[a] - y[d]
        bdx, bdy = x[b] - x[d], y[b] - y[d]
        cdx, cdy = x[c] - x[d], y[c] - y[d]
        return (
            (adx * adx + ady * ady) * (bdx * cdy - cdx * bdy)
            + (bdx * bdx + bdy * bdy) * (cdx * ady - adx * cdy)
            + (cdx * cdx + cdy * cdy) * (adx * bdy - bdx * ady)
        )

    # Batched signs, optionally with a floating-point filter in front of the exact code.

    def orient_signs(
        self, a: NDArray[np.int64], b: NDArray[np.int64], c: NDArray[np.int64], filtered: bool
    ) -> NDArray[np.int8]:
        out = np.zeros(len(a), dtype=np.int8)
        if filtered and len(a):
            xy = self.xy
            with np.errstate(all="ignore"):
                left = (xy[a, 0] - xy[c, 0]) * (xy[b, 1] - xy[c, 1])
                right = (xy[a, 1] - xy[c, 1]) * (xy[b, 0] - xy[c, 0])
                det = left - right
                perm = np.abs(left) + np.abs(right)
                sure = np.isfinite(det) & (np.abs(det) > _CCW_ERRBOUND_A * perm) & (perm > _TINY)
            out[sure] = np.sign(det[sure]).astype(np.int8)
            todo = np.flatnonzero(~sure)
        else:
            todo = np.arange(len(a))
        for i in todo.tolist():
            out[i] = _sign(self.orient(int(a[i]), int(b[i]), int(c[i])))
        return out

    def incircle_signs(
        self,
        a: NDArray[np.int64],
        b: NDArray[np.int64],
        c: NDArray[np.int64],
        d: NDArray[np.int64],
        filtered: bool,
    ) -> NDArray[np.int8]:
        out = np.zeros(len(a), dtype=np.int8)
        if filtered and len(a):
            xy = self.xy
            with np.errstate(all="ignore"):
                adx, ady = xy[a, 0] - xy[d, 0], xy[a, 1] - xy[d, 1]
                bdx, bdy = xy[b, 0] - xy[d, 0], xy[b, 1] - xy[d, 1]
                cdx, cdy = xy[c, 0] - xy[d, 0], xy[c, 1] - xy[d, 1]
                bdxcdy, cdxbdy = bdx * cdy, cdx * bdy
                cdxady, adxcdy = cdx * ady, adx * cdy
                adxbdy, bdxady = adx * bdy, bdx * ady
                alift = adx * adx + ady * ady
                blift = bdx * bdx + bdy * bdy
                clift = cdx * cdx + cdy * cdy
                det = (
                    alift * (bdxcdy - cdxbdy)
                    + blift * (cdxady - adxcdy)
                    + clift * (adxbdy - bdxady)
                )
                perm = (
                    (np.abs(bdxcdy) + np.abs(cdxbdy)) * alift
                    + (np.abs(cdxady) + np.abs(adxcdy)) * blift
                    + (np.abs(adxbdy) + np.abs(bdxady)) * clift
                )
                sure = np.isfinite(det) & (np.abs(det) > _ICC_ERRBOUND_A * perm) & (perm > _TINY)
            out[sure] = np.sign(det[sure]).astype(np.int8)
            todo = np.flatnonzero(~sure)
        else:
            todo = np.arange(len(a))
        for i in todo.tolist():
            out[i] = _sign(self.incircle(int(a[i]), int(b[i]), int(c[i]), int(d[i])))
        return out


# ---------------------------------------------------------------------------------------
# The mesh checker
# ---------------------------------------------------------------------------------------


@dataclass
class ExactReport:
    problems: list[str] = field(default_factory=list)
    n_vertices_used: int = 0
    n_edges: int = 0
    n_triangles: int = 0
    hull: list[int] = field(default_factory=list)
    chains: list[list[int] | None] = field(default_factory=list)
    suppressed: int = 0

    @property
    def ok(self) -> bool:
        return not self.problems

    def summary(self, limit: int = 25) -> str:
        lines = self.problems[:limit]
        more = len(self.problems) - len(lines) + self.suppressed
        if more > 0:
            lines.append(f"... and {more} more problems")
        return "\n".join(lines)


class _Problems:
    """Collects problems, keeping only the first few of each kind."""

    def __init__(self, report: ExactReport, per_kind: int = 8):
        self.report = report
        self.per_kind = per_kind
        self.counts: dict[str, int] = defaultdict(int)

    def add(self, kind: str, msg: str) -> None:
        self.counts[kind] += 1
        if self.counts[kind] <= self.per_kind:
            self.report.problems.append(f"[{kind}] {msg}")
        else:
            self.report.suppressed += 1


def check_mesh(
    vertices: ArrayLike,
    triangles: ArrayLike,
    points: ArrayLike,
    segments: ArrayLike | None = None,
    constraint_edges: ArrayLike | None = None,
    duplicate_of: ArrayLike | None = None,
    *,
    tolerance: Fraction | None = None,
    filtered: bool | None = None,
) -> ExactReport:
    """Check a triangulation exactly; see the module docstring for the list of checks.

    ``points`` are the input points (any real dtype; compared after conversion to float64),
    ``segments`` the input segments (None: an unconstrained triangulation, constraint edges
    must then be empty if given).  ``filtered`` enables the float filter; by default it is
    used only for meshes with more than 3000 triangles.
    """
    rep = ExactReport()
    pr = _Problems(rep)

    V = np.asarray(vertices)
    T = np.asarray(triangles)
    P = np.asarray(points, dtype=np.float64)

    # ---- arrays -----------------------------------------------------------------------
    if V.ndim != 2 or V.shape[1] != 2:
        pr.add("shape", f"vertices has shape {V.shape}, expected (K, 2)")
        return rep
    if V.dtype != np.float64:
        pr.add("dtype", f"vertices dtype is {V.dtype}, expected float64")
    if T.ndim != 2 or T.shape[1] != 3:
        pr.add("shape", f"triangles has shape {T.shape}, expected (T, 3)")
        return rep
    if T.dtype != np.int64:
        pr.add("dtype", f"triangles dtype is {T.dtype}, expected int64")
    if P.ndim != 2 or P.shape[1] != 2:
        pr.add("shape", f"points has shape {P.shape}, expected (N, 2)")
        return rep
    V = V.astype(np.float64, copy=False)
    T = T.astype(np.int64, copy=False)
    K, N, NT = len(V), len(P), len(T)
    rep.n_triangles = NT
    if K < N:
        pr.add("rows", f"{K} vertices for {N} input points")
        return rep
    if not np.all(np.isfinite(V)):
        bad = np.flatnonzero(~np.all(np.isfinite(V), axis=1))
        pr.add("finite", f"non-finite vertices at rows {bad[:10].tolist()}")
        return rep
    if NT == 0:
        pr.add("empty", "no triangles")
        return rep
    if T.min() < 0 or T.max() >= K:
        pr.add("index", f"triangle indices outside [0, {K})")
        return rep

    # ---- input rows bit-identical -----------------------------------------------------
    head = np.ascontiguousarray(V[:N])
    if head.tobytes() != np.ascontiguousarray(P).tobytes():
        bits_in = np.ascontiguousarray(P).view(np.uint64)
        diff = np.flatnonzero(np.any(head.view(np.uint64) != bits_in, axis=1))
        pr.add("input_rows", f"vertices[:N] differ bitwise from the input at rows {diff[:10]}")

    # ---- duplicates -------------------------------------------------------------------
    if duplicate_of is None:
        dup = np.arange(N, dtype=np.int64)
    else:
        dup = np.asarray(duplicate_of)
        if dup.shape != (N,):
            pr.add("duplicate_of", f"duplicate_of has shape {dup.shape}, expected ({N},)")
            dup = np.arange(N, dtype=np.int64)
        else:
            if dup.dtype != np.int64:
                pr.add("dtype", f"duplicate_of dtype is {dup.dtype}, expected int64")
            dup = dup.astype(np.int64)
            if N and (dup.min() < 0 or dup.max() >= N):
                pr.add("duplicate_of", "duplicate_of has indices outside [0, N)")
                dup = np.arange(N, dtype=np.int64)
    kept = dup == np.arange(N)
    for i in np.flatnonzero(~kept).tolist():
        d = int(dup[i])
        if not kept[d]:
            pr.add("duplicate_of", f"point {i} merged into {d}, which is itself merged")
        elif not (P[i, 0] == P[d, 0] and P[i, 1] == P[d, 1]):
            pr.add("duplicate_of", f"point {i} merged into {d} but their coordinates differ")
    seen: dict[tuple[float, float], int] = {}
    for i in np.flatnonzero(kept).tolist():
        key = (float(P[i, 0]), float(P[i, 1]))  # 0.0 == -0.0, as geometry wants
        if key in seen:
            pr.add("duplicate_of", f"input points {seen[key]} and {i} coincide, neither merged")
        else:
            seen[key] = i
    for k in range(N, K):
        key = (float(V[k, 0]), float(V[k, 1]))
        if key in seen:
            pr.add("coincident", f"added vertex {k} coincides with vertex {seen[key]}")
        else:
            seen[key] = k

    ex = ExactCoords(V)
    if filtered is None:
        filtered = NT > 3000

    # ---- orientation ------------------------------------------------------------------
    a, b, c = T[:, 0], T[:, 1], T[:, 2]
    osg = ex.orient_signs(a, b, c, filtered)
    for t in np.flatnonzero(osg <= 0).tolist():
        kind = "clockwise" if osg[t] < 0 else "degenerate"
        pr.add("not_ccw", f"triangle {t} {T[t].tolist()} is {kind}")

    # ---- edges ------------------------------------------------------------------------
    src = np.concatenate([a, b, c])
    dst = np.concatenate([b, c, a])
    opp = np.concatenate([c, a, b])
    key = src * K + dst
    order = np.argsort(key, kind="stable")
    skey = key[order]
    if len(skey) > 1:
        rep_dir = np.flatnonzero(skey[1:] == skey[:-1])
        for r in rep_dir[:8].tolist():
            e = int(skey[r])
            pr.add("manifold", f"directed edge ({e // K}, {e % K}) used by two triangles")
    rkey = dst * K + src
    pos = np.searchsorted(skey, rkey)
    pos_c = np.minimum(pos, len(skey) - 1)
    has_twin = skey[pos_c] == rkey
    twin = order[pos_c]
    interior = np.flatnonzero(has_twin & (src < dst))
    boundary = np.flatnonzero(~has_twin)
    rep.n_edges = len(interior) + len(boundary)

    # ---- Delaunay ---------------------------------------------------------------------
    ia = src[interior]
    ib = dst[interior]
    ic = opp[interior]
    idd = opp[twin[interior]]
    isg = ex.incircle_signs(ia, ib, ic, idd, filtered)
    for j in np.flatnonzero(isg > 0).tolist():
        pr.add(
            "not_delaunay",
            f"edge ({ia[j]}, {ib[j]}): vertex {idd[j]} inside circumcircle of "
            f"({ia[j]}, {ib[j]}, {ic[j]})",
        )

    # ---- vertex usage and Euler -------------------------------------------------------
    used = np.zeros(K, dtype=bool)
    used[T.ravel()] = True
    rep.n_vertices_used = int(used.sum())
    for i in np.flatnonzero(kept & ~used[:N]).tolist():
        pr.add("missing_point", f"input point {i} is in no triangle")
    for i in np.flatnonzero(~kept & used[:N]).tolist():
        pr.add("merged_used", f"merged duplicate {i} is used by a triangle")
    for k in (np.flatnonzero(~used[N:]) + N).tolist():
        pr.add("unused_vertex", f"added vertex {k} is in no triangle")
    euler = rep.n_vertices_used - rep.n_edges + NT
    if euler != 1:
        pr.add("euler", f"V - E + T = {rep.n_vertices_used} - {rep.n_edges} + {NT} = {euler}")

    # ---- boundary: one convex cycle ---------------------------------------------------
    nxt: dict[int, int] = {}
    for j in boundary.tolist():
        s, d = int(src[j]), int(dst[j])
        if s in nxt:
            pr.add("hull", f"vertex {s} starts two boundary edges (pinched boundary)")
        nxt[s] = d
    if nxt:
        start = min(nxt)
        cycle = [start]
        cur = nxt[start]
        while cur != start and len(cycle) <= len(nxt):
            cycle.append(cur)
            if cur not in nxt:
                pr.add("hull", f"boundary breaks off at vertex {cur}")
                break
            cur = nxt[cur]
        if len(cycle) != len(nxt):
            pr.add("hull", f"boundary is not one cycle ({len(cycle)} of {len(nxt)} edges)")
        rep.hull = cycle
        H = len(cycle)
        turning = 0.0
        for k in range(H):
            p0, p1, p2 = cycle[k - 1], cycle[k], cycle[(k + 1) % H]
            if ex.orient(p0, p1, p2) < 0:
                pr.add("hull", f"boundary turns right (reflex) at vertex {p1}")
            ux, uy = V[p1] - V[p0]
            vx, vy = V[p2] - V[p1]
            turning += math.atan2(ux * vy - uy * vx, ux * vx + uy * vy)
        if abs(turning - 2.0 * math.pi) > 1e-6:
            pr.add("hull", f"boundary winds {turning / (2 * math.pi):.3f} times, not once")
        # exact area: triangles vs hull polygon (detects overlapping / folded coverings)
        x, y = ex.x, ex.y
        hull_area = 0
        for k in range(H):
            p, q = cycle[k], cycle[(k + 1) % H]
            hull_area += x[p] * y[q] - x[q] * y[p]
        tri_area = 0
        for t0, t1, t2 in T.tolist():
            tri_area += ex.orient(t0, t1, t2)
        if tri_area != hull_area:
            pr.add("area", "triangles' total area differs from the boundary polygon's area")
    else:
        pr.add("hull", "no boundary edges")

    # ---- constraints ------------------------------------------------------------------
    if segments is None and constraint_edges is None:
        return rep
    S = (
        np.zeros((0, 2), dtype=np.int64)
        if segments is None
        else np.asarray(segments).reshape(-1, 2).astype(np.int64)
    )
    C = (
        np.zeros((0, 2), dtype=np.int64)
        if constraint_edges is None
        else np.asarray(constraint_edges)
    )
    if C.ndim != 2 or C.shape[1] != 2:
        pr.add("constraint_edges", f"constraint_edges has shape {C.shape}, expected (E, 2)")
        return rep
    if constraint_edges is not None and C.dtype != np.int64:
        pr.add("dtype", f"constraint_edges dtype is {C.dtype}, expected int64")
    C = C.astype(np.int64)
    if len(C) and (C.min() < 0 or C.max() >= K):
        pr.add("constraint_edges", "constraint edge index out of range")
        return rep
    adj: dict[int, list[int]] = defaultdict(list)
    cset: set[tuple[int, int]] = set()
    mesh_keys = set(key.tolist())
    for u, v in C.tolist():
        e = (min(u, v), max(u, v))
        if u == v:
            pr.add("constraint_edges", f"constraint edge ({u}, {v}) is a loop")
            continue
        if e in cset:
            pr.add("constraint_edges", f"constraint edge {e} listed twice")
            continue
        cset.add(e)
        if u * K + v not in mesh_keys and v * K + u not in mesh_keys:
            pr.add("constraint_not_edge", f"constraint edge ({u}, {v}) is not a mesh edge")
        adj[u].append(v)
        adj[v].append(u)

    on_chain: set[tuple[int, int]] = set()
    interior_vertices: set[int] = set()
    kept_idx = np.flatnonzero(kept).astype(np.int64)
    x, y = ex.x, ex.y
    delta = chain_tolerance(P) if tolerance is None else Fraction(tolerance)
    for s, (s0, s1) in enumerate(S.tolist()):
        if not (0 <= s0 < N and 0 <= s1 < N):
            pr.add("segment", f"segment {s} has an index outside [0, {N})")
            rep.chains.append(None)
            continue
        p, q = int(dup[s0]), int(dup[s1])
        if x[p] == x[q] and y[p] == y[q]:
            rep.chains.append(None)  # zero length: dropped by design
            continue
        seg = _Segment(ex, p, q, delta)
        # Kept input points exactly on the open segment must be vertices of its chain, in
        # order: the chain is searched stop to stop between them.
        on_seg = _input_points_on_segment(ex, kept_idx, p, q, seg.dx, seg.dy, seg.len2)
        stops = [p] + sorted(on_seg, key=seg.t) + [q]
        chain: list[int] | None = [p]
        for a, b in zip(stops, stops[1:]):
            part = _find_chain(seg, adj, a, b)
            if part is None:
                pr.add(
                    "uncovered_segment",
                    f"segment {s} ({s0}, {s1}): no chain of constraint edges along it from "
                    f"{a} to {b}"
                    + (f" (through the {len(on_seg)} input points exactly on it)" if on_seg else ""),
                )
                chain = None
                break
            chain.extend(part[1:])
        rep.chains.append(chain)
        if chain is None:
            continue
        for k in range(len(chain) - 1):
            u, w = chain[k], chain[k + 1]
            on_chain.add((min(u, w), max(u, w)))
        interior_vertices.update(chain[1:-1])
    # Edges and added vertices off the chains found above may still lie along a segment
    # (two chains side by side along nearly-overlapping segments): decide geometrically.
    segs = []
    for s0, s1 in S.tolist():
        if 0 <= s0 < N and 0 <= s1 < N:
            p, q = int(dup[s0]), int(dup[s1])
            if x[p] != x[q] or y[p] != y[q]:
                segs.append(_Segment(ex, p, q, delta))
    for e in sorted(cset - on_chain):
        u, w = e
        if not any(g.near(u) and g.near(w) for g in segs):
            pr.add("stray_constraint", f"constraint edge {e} lies on no input segment")
    endpoints = set(adj)
    for k in range(N, K):
        if k in interior_vertices:
            continue
        if k not in endpoints or not any(g.near(k) for g in segs):
            pr.add("stray_vertex", f"added vertex {k} {V[k].tolist()} lies on no input segment")
    return rep


class _Segment:
    """An input segment p -> q with exact questions about vertices near it, at the chain
    tolerance ``delta`` (a Fraction, in coordinate units)."""

    def __init__(self, ex: ExactCoords, p: int, q: int, delta: Fraction):
        self.ex, self.p, self.q = ex, p, q
        self.dx, self.dy = ex.x[q] - ex.x[p], ex.y[q] - ex.y[p]
        self.len2 = self.dx * self.dx + self.dy * self.dy
        # delta in the integer units of ex (coordinates times den), squared, as a Fraction.
        self.d2 = (delta * ex.den) ** 2
        self._near: dict[int, bool] = {}

    def t(self, w: int) -> int:
        """Position of w along p -> q, times |pq| (integer units squared)."""
        ex = self.ex
        return (ex.x[w] - ex.x[self.p]) * self.dx + (ex.y[w] - ex.y[self.p]) * self.dy

    def back_within(self, tu: int, tw: int) -> bool:
        """Is a step from position tu to tw no more than delta backwards?"""
        back = tu - tw
        return back <= 0 or back * back <= self.d2 * self.len2

    def near(self, w: int) -> bool:
        """Is w within delta of the closed segment? (Exactly: squared distances in
        integers and one Fraction.)"""
        if w in (self.p, self.q):
            return True
        hit = self._near.get(w)
        if hit is None:
            ex = self.ex
            t = self.t(w)
            if t <= 0:
                ox, oy = ex.x[w] - ex.x[self.p], ex.y[w] - ex.y[self.p]
                hit = ox * ox + oy * oy <= self.d2
            elif t >= self.len2:
                ox, oy = ex.x[w] - ex.x[self.q], ex.y[w] - ex.y[self.q]
                hit = ox * ox + oy * oy <= self.d2
            else:
                o = ex.orient(self.p, self.q, w)
                hit = o * o <= self.d2 * self.len2
            self._near[w] = hit
        return hit


def _find_chain(seg: _Segment, adj: dict[int, list[int]], a: int, b: int) -> list[int] | None:
    """Depth-first search for a path a -> b along constraint edges whose vertices lie
    within delta of the segment and never step back along it by more than delta. The chain
    is searched stop to stop (a and b are consecutive input points on the segment), so it
    visits them in order; the step rule keeps it from going back past one, except within a
    cluster of points closer than delta, where order means nothing."""
    path = [a]
    todo = [sorted(adj.get(a, ()), key=seg.t, reverse=True)]
    seen = {a}
    while path:
        if path[-1] == b:
            return path
        u = path[-1]
        tu = seg.t(u)
        nxt = -1
        while todo[-1]:
            w = todo[-1].pop()
            if w in seen:
                continue
            if not seg.back_within(tu, seg.t(w)) or (w != b and not seg.near(w)):
                continue
            nxt = w
            break
        if nxt < 0:
            path.pop()
            todo.pop()
            continue
        seen.add(nxt)
        path.append(nxt)
        todo.append(sorted(adj.get(nxt, ()), key=seg.t, reverse=True))
    return None


def _input_points_on_segment(
    ex: ExactCoords, kept_idx: NDArray[np.int64], p: int, q: int, dx: int, dy: int, len2: int
) -> list[int]:
    """Kept input points lying exactly on the open segment pq (decided exactly)."""
    if len(kept_idx) == 0:
        return []
    xy = ex.xy
    lo = np.minimum(xy[p], xy[q])
    hi = np.maximum(xy[p], xy[q])
    pts = xy[kept_idx]
    inbox = np.all((pts >= lo) & (pts <= hi), axis=1)
    cand = kept_idx[inbox]
    cand = cand[(cand != p) & (cand != q)]
    if len(cand) == 0:
        return []
    signs = ex.orient_signs(
        np.full(len(cand), p, dtype=np.int64), np.full(len(cand), q, dtype=np.int64), cand, True
    )
    out = []
    x, y = ex.x, ex.y
    for k in cand[signs == 0].tolist():
        t = (x[k] - x[p]) * dx + (y[k] - y[p]) * dy
        if 0 < t < len2:
            out.append(k)
    return out


def check_tin(
    tin: object,
    points: ArrayLike,
    segments: ArrayLike | None = None,
    *,
    tolerance: Fraction | None = None,
    filtered: bool | None = None,
) -> ExactReport:
    """:func:`check_mesh` on an object with the attributes of ``tin_refine``'s Tin."""
    return check_mesh(
        tin.vertices,
        tin.triangles,
        points,
        segments,
        getattr(tin, "constraint_edges", None),
        getattr(tin, "duplicate_of", None),
        tolerance=tolerance,
        filtered=filtered,
    )
