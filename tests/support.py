"""Shared helpers for the tin_refine tests: running the engine, checking a result with both
``tin_refine.validate`` and the independent exact checker, input generators."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import exact
import numpy as np
from numpy.typing import NDArray

import tin_refine

METHODS = ("etcm", "sapidis", "bisect")
STAT_KEYS = (
    "duplicates_merged",
    "crossings_noded",
    "zero_length_dropped",
    "segments_requeued",
    "steiner_points",
)
EMPTY_SEGMENTS = np.zeros((0, 2), dtype=np.int64)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


class EnginePanic(AssertionError):
    """A Rust panic surfaced as pyo3's PanicException (a BaseException, which hypothesis
    would not shrink): re-raised as an ordinary test failure."""


class EngineHang(AssertionError):
    """The engine did not return within the (generous) limit."""


def _worker_main(conn: Any) -> None:
    """Child process: run conforming_delaunay calls sent over ``conn``."""
    import tin_refine as tr

    while True:
        try:
            points, segments, method, kwargs = conn.recv()
        except (EOFError, KeyboardInterrupt):
            return
        try:
            tin = tr.conforming_delaunay(points, segments, method=method, **kwargs)
            conn.send(("ok", tin))
        except tr.SteinerBudgetError as exc:
            conn.send(("budget", str(exc)))
        except ValueError as exc:
            conn.send(("value", f"{type(exc).__name__}: {exc}"))
        except Exception as exc:  # noqa: BLE001 - reported to the parent
            conn.send(("error", f"{type(exc).__name__}: {exc}"))
        except BaseException as exc:  # noqa: BLE001 - pyo3's PanicException
            conn.send(("panic", f"{type(exc).__name__}: {exc}"))


class _Worker:
    """One long-lived child interpreter for engine calls, replaced after a hang, so that a
    call that never returns fails its test instead of stalling the whole suite."""

    def __init__(self) -> None:
        self.proc: Any = None
        self.conn: Any = None

    def _start(self) -> None:
        import multiprocessing

        ctx = multiprocessing.get_context("spawn")
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker_main, args=(child,), daemon=True)
        self.proc.start()
        child.close()

    def stop(self) -> None:
        if self.proc is not None:
            self.proc.kill()
            self.proc.join()
        self.proc = self.conn = None

    def call(self, points: Any, segments: Any, method: str, timeout: float, kw: Any) -> Any:
        if self.proc is None or not self.proc.is_alive():
            self._start()
        try:
            self.conn.send((points, segments, method, kw))
            if not self.conn.poll(timeout):
                self.stop()
                raise EngineHang(
                    f"{method}: conforming_delaunay did not return within {timeout:.0f} s"
                )
            reply = self.conn.recv()
        except (EOFError, OSError):
            code = self.proc.exitcode if self.proc is not None else None
            self.stop()
            raise EnginePanic(f"{method}: the engine process died (exit code {code})") from None
        status = reply[0]
        if status == "ok":
            return reply[1]
        if status == "budget":
            raise tin_refine.SteinerBudgetError(reply[1])
        if status == "value":
            raise ValueError(reply[1])
        if status == "panic":
            raise EnginePanic(f"engine panicked ({method}): {reply[1]}")
        raise RuntimeError(reply[1])


_WORKER = _Worker()


def triangulate(
    points: Any,
    segments: Any,
    method: str,
    *,
    direct: bool = False,
    timeout: float = 60.0,
    **kwargs: Any,
) -> Any:
    """conforming_delaunay, by default in a worker process with a hang guard (``timeout``
    is a liveness limit, far above any normal run, not a timing assertion).  ``direct``
    calls it in this process (needed where the exact input object matters: layouts,
    non-contiguous views, in-place modification)."""
    if not direct:
        return _WORKER.call(points, segments, method, timeout, kwargs)
    try:
        return tin_refine.conforming_delaunay(points, segments, method=method, **kwargs)
    except Exception:
        raise
    except BaseException as exc:
        if type(exc).__name__ == "PanicException":
            raise EnginePanic(f"engine panicked ({method}): {exc}") from None
        raise


def _empty(x: Any) -> bool:
    """A report field is 'clean' when it is a zero count or an empty collection."""
    if isinstance(x, bool):
        return not x
    if isinstance(x, (int, np.integer)):
        return int(x) == 0
    return len(x) == 0


def check_api_shape(tin: Any, points: Any) -> None:
    """Types, dtypes and layout promised by the API."""
    p = np.asarray(points, dtype=np.float64)
    n = len(p)
    v, t, c, d = tin.vertices, tin.triangles, tin.constraint_edges, tin.duplicate_of
    for name, arr in (("vertices", v), ("triangles", t), ("constraint_edges", c)):
        assert isinstance(arr, np.ndarray), f"{name} is {type(arr)}"
        assert arr.ndim == 2, f"{name} has shape {arr.shape}"
    assert isinstance(d, np.ndarray) and d.shape == (n,), f"duplicate_of shape {d.shape}"
    assert v.dtype == np.float64 and v.shape[1] == 2 and v.shape[0] >= n
    assert v.flags.c_contiguous, "vertices must be C-contiguous"
    assert t.dtype == np.int64 and t.shape[1] == 3
    assert c.dtype == np.int64 and c.shape[1] == 2
    assert d.dtype == np.int64
    # rows [:N] are the input points, bit for bit
    assert v[:n].tobytes() == np.ascontiguousarray(p).tobytes(), "vertices[:N] != points"
    ns = tin.n_steiner
    assert isinstance(ns, int) and not isinstance(ns, bool) and ns >= 0
    stats = tin.stats
    assert isinstance(stats, dict)
    for k in STAT_KEYS:
        assert k in stats, f"stats lacks {k!r}: {sorted(stats)}"
        val = stats[k]
        assert isinstance(val, int) and val >= 0, f"stats[{k!r}] = {val!r}"
    assert stats["steiner_points"] == ns
    n_merged = int(np.count_nonzero(d != np.arange(n)))
    assert stats["duplicates_merged"] == n_merged, (stats["duplicates_merged"], n_merged)
    added = v.shape[0] - n
    assert added >= ns, f"{added} added vertices but n_steiner = {ns}"
    if stats["crossings_noded"] == 0:
        assert added == ns, f"no crossings noded, yet {added} added vertices != n_steiner {ns}"


def check_report(report: Any) -> None:
    """A ValidationReport that says 'valid' must be clean in every field."""
    assert report.is_valid, f"validate: {report.problems}"
    assert list(report.problems) == []
    for name in ("not_delaunay", "not_ccw", "uncovered_segments", "missing_points", "hull_errors"):
        assert _empty(getattr(report, name)), f"{name} = {getattr(report, name)!r}"
    assert report.euler_ok is True


def assert_valid(
    tin: Any,
    points: Any,
    segments: Any = None,
    *,
    use_exact: bool = True,
) -> exact.ExactReport | None:
    """Full check of one result: API shape, tin_refine.validate, exact checker."""
    segs = EMPTY_SEGMENTS if segments is None else segments
    check_api_shape(tin, points)
    check_report(tin_refine.validate(tin, points, segs))
    if not use_exact:
        return None
    rep = exact.check_tin(tin, points, segs)
    assert rep.ok, "exact checker:\n" + rep.summary()
    return rep


def assert_same_mesh(a: Any, b: Any) -> None:
    assert np.array_equal(a.vertices, b.vertices)
    assert a.vertices.tobytes() == b.vertices.tobytes()
    assert np.array_equal(a.triangles, b.triangles)
    assert a.triangles.tobytes() == b.triangles.tobytes()


def added_vertices(tin: Any, n: int) -> FloatArray:
    return np.asarray(tin.vertices[n:])


def n_noding_vertices(tin: Any, n: int) -> int:
    return int(tin.vertices.shape[0] - n - tin.n_steiner)


# ---------------------------------------------------------------------------------------
# Input generators
# ---------------------------------------------------------------------------------------


def grid(nx: int, ny: int, step: float = 1.0, origin: Sequence[float] = (0.0, 0.0)) -> FloatArray:
    """Row-major lattice: index = j * nx + i for point (i, j)."""
    xs = origin[0] + step * np.arange(nx, dtype=np.float64)
    ys = origin[1] + step * np.arange(ny, dtype=np.float64)
    gx, gy = np.meshgrid(xs, ys)
    return np.ascontiguousarray(np.c_[gx.ravel(), gy.ravel()])


def jittered_grid(
    nx: int, ny: int, step: float, origin: Sequence[float], rng: np.random.Generator, jitter: float
) -> FloatArray:
    g = grid(nx, ny, step, origin)
    return g + rng.uniform(-jitter, jitter, size=g.shape) * step


def fan(
    angle_deg: float,
    n_rays: int = 8,
    radius: float = 40.0,
    apex: Sequence[float] = (50.0, 50.0),
    start_deg: float = 20.0,
    seed: int = 1,
) -> tuple[FloatArray, IntArray]:
    """``n_rays`` segments from one apex, consecutive rays ``angle_deg`` apart, inside a
    jittered background grid of spacing 10 over [0, 100]^2."""
    rng = np.random.default_rng(seed)
    bg = jittered_grid(11, 11, 10.0, (0.0, 0.0), rng, 0.2)
    apex_a = np.array(apex, dtype=np.float64)
    ang = np.radians(start_deg + angle_deg * np.arange(n_rays))
    ends = apex_a + radius * np.c_[np.cos(ang), np.sin(ang)]
    # drop background points too close to the fan (they would only test something else)
    keep = np.ones(len(bg), dtype=bool)
    for k, q in enumerate(bg):
        if np.hypot(*(q - apex_a)) < 3.0:
            keep[k] = False
            continue
        for e in ends:
            if _dist_point_segment(q, apex_a, e) < 1.0:
                keep[k] = False
    pts = np.vstack([apex_a[None, :], ends, bg[keep]])
    segs = np.array([[0, 1 + k] for k in range(n_rays)], dtype=np.int64)
    return np.ascontiguousarray(pts), segs


def parallel_breaklines(
    gap: float, length: float = 20.0, seed: int = 2
) -> tuple[FloatArray, IntArray]:
    """Two almost-aligned breaklines ``gap`` apart (their ends offset, as in real data), in a
    jittered background grid of spacing 2 over [0, 24] x [0, 20]."""
    rng = np.random.default_rng(seed)
    x0, y0 = 2.0, 9.3
    a0 = [x0, y0]
    a1 = [x0 + length, y0]
    b0 = [x0 + 0.37, y0 + gap]
    b1 = [x0 + length - 0.29, y0 + gap]
    bg = jittered_grid(13, 11, 2.0, (0.0, 0.0), rng, 0.15)
    keep = np.abs(bg[:, 1] - (y0 + gap / 2)) > 0.6 + gap / 2
    pts = np.vstack([np.array([a0, a1, b0, b1]), bg[keep]])
    segs = np.array([[0, 1], [2, 3]], dtype=np.int64)
    return np.ascontiguousarray(pts), segs


def _dist_point_segment(p: FloatArray, a: FloatArray, b: FloatArray) -> float:
    ab = b - a
    t = float(np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0))
    return float(np.hypot(*(p - (a + t * ab))))


def has_three_noncollinear(points: FloatArray) -> bool:
    if len(points) < 3:
        return False
    a = points[0]
    others = [q for q in points[1:] if not (q[0] == a[0] and q[1] == a[1])]
    if not others:
        return False
    b = others[0]
    return any(exact.orient2d(a, b, c) != 0 for c in others[1:])


def noncrossing_subset(points: FloatArray, pairs: Sequence[tuple[int, int]]) -> IntArray:
    """Greedy subset of candidate segments that meet only at shared endpoints and pass
    through no other input point (decided exactly; bounding boxes only prefilter)."""
    pts = np.asarray(points, dtype=np.float64)
    fp = [exact.fpoint(p) for p in pts.tolist()]
    chosen: list[tuple[int, int]] = []
    boxes: list[tuple[float, float, float, float]] = []
    seen: set[tuple[int, int]] = set()
    for i, j in pairs:
        if fp[i] == fp[j]:
            continue
        key = (min(i, j), max(i, j))
        if key in seen:
            continue
        lo = np.minimum(pts[i], pts[j])
        hi = np.maximum(pts[i], pts[j])
        inbox = np.flatnonzero(np.all((pts >= lo) & (pts <= hi), axis=1))
        if any(
            fp[k] not in (fp[i], fp[j]) and exact.on_closed_segment(fp[k], fp[i], fp[j])
            for k in inbox.tolist()
        ):
            continue
        ok = True
        for (a, b), (x0, y0, x1, y1) in zip(chosen, boxes):
            if x0 > hi[0] or x1 < lo[0] or y0 > hi[1] or y1 < lo[1]:
                continue
            rel = exact.classify_segments(fp[i], fp[j], fp[a], fp[b])
            if rel not in ("disjoint", "shared_endpoint"):
                ok = False
                break
        if ok:
            chosen.append((i, j))
            boxes.append((float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])))
            seen.add(key)
    return np.array(chosen, dtype=np.int64).reshape(-1, 2)


def near_pairs(
    points: FloatArray, rng: np.random.Generator, count: int, k: int = 8
) -> list[tuple[int, int]]:
    """``count`` random (point, one of its k nearest neighbours) pairs."""
    pts = np.asarray(points, dtype=np.float64)
    out = []
    for a in rng.integers(0, len(pts), size=count).tolist():
        d = np.hypot(*(pts - pts[a]).T)
        nn = np.argsort(d)[1 : k + 1]
        out.append((a, int(nn[rng.integers(0, len(nn))])))
    return out


def acute_apex(points: Any, segments: Any, limit_deg: float = 60.0) -> bool:
    """Do two segments meet at a shared end at less than ``limit_deg``?  Sapidis' rule
    cuts each at its own endpoint circle, so at such an apex the cuts of the two destroy
    each other's edges ever closer to it (the chase ETCM's fan rule and bisection's shells
    end); that baseline may run out of budget there."""
    pts = np.asarray(points, dtype=np.float64)
    segs = np.asarray(segments, dtype=np.int64).reshape(-1, 2)
    rays: dict[int, list[np.ndarray]] = {}
    for a, b in segs.tolist():
        if a != b and not np.array_equal(pts[a], pts[b]):
            rays.setdefault(a, []).append(pts[b] - pts[a])
            rays.setdefault(b, []).append(pts[a] - pts[b])
    cos_limit = np.cos(np.radians(limit_deg))
    for directions in rays.values():
        units = [d / np.hypot(*d) for d in directions]
        for i in range(len(units)):
            for j in range(i + 1, len(units)):
                if float(np.dot(units[i], units[j])) > cos_limit:
                    return True
    return False


def near_degenerate(points: Any, segments: Any, rel: float = 1e-7) -> bool:
    """Does some input point come within ``rel`` x (segment length) of a segment without
    lying exactly on it?  Conforming such a segment takes Steiner points on the scale of
    that distance -- at the limit of float64 -- so the baseline methods may run out of
    budget there (etcm may not)."""
    pts = np.asarray(points, dtype=np.float64)
    segs = np.asarray(segments, dtype=np.int64).reshape(-1, 2)
    for a, b in segs.tolist():
        pa, pb = pts[a], pts[b]
        ab = pb - pa
        L2 = float(np.dot(ab, ab))
        if L2 == 0.0:
            continue
        t = np.clip(((pts - pa) @ ab) / L2, 0.0, 1.0)
        d = np.hypot(*(pts - (pa + t[:, None] * ab)).T)
        close = np.flatnonzero(d < rel * np.sqrt(L2))
        for k in close.tolist():
            if np.array_equal(pts[k], pa) or np.array_equal(pts[k], pb):
                continue
            if exact.orient2d(pa, pb, pts[k]) != 0:
                return True
    return False


def near_touch(points: FloatArray, a: int, b: int, c: int, d: int, ulps: float = 16.0) -> bool:
    """Does an end of segment ab lie within ``ulps`` ulps (of the four ends' largest
    coordinate) of segment cd, or an end of cd of ab?  The engine puts an end that close
    (it uses 4 ulps) on the other segment, so the two then meet there, not cross."""
    pts = np.asarray(points, dtype=np.float64)
    tol = ulps * np.finfo(np.float64).eps * float(np.max(np.abs(pts[[a, b, c, d]])))

    def dist(p: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> float:
        v, w = q1 - q0, p - q0
        t = float(np.clip(np.dot(w, v) / max(float(np.dot(v, v)), 1e-300), 0.0, 1.0))
        return float(np.hypot(*(w - t * v)))

    ends = ((a, c, d), (b, c, d), (c, a, b), (d, a, b))
    return any(dist(pts[p], pts[q0], pts[q1]) <= tol for p, q0, q1 in ends)


def proper_crossings(
    points: FloatArray, segments: IntArray, skip_near_touches: bool = False
) -> list[tuple[exact.FPoint, float]]:
    """Exact points where two input segments cross properly, away from every input point
    (such a crossing needs a new vertex), each with the largest coordinate magnitude of the
    two segments' endpoints (the scale for an ulp tolerance).  Duplicates removed.  With
    ``skip_near_touches``, pairs that are a near touch (see there) are left out, and so
    are crossings within a few ulps of an input point: noding snaps those to the point."""
    fp = [exact.fpoint(p) for p in points.tolist()]
    inputs = set(fp)
    s = segments.tolist()
    out: dict[exact.FPoint, float] = {}
    for x in range(len(s)):
        for y in range(x + 1, len(s)):
            (a, b), (c, d) = s[x], s[y]
            if skip_near_touches and near_touch(points, a, b, c, d):
                continue
            if exact.classify_segments(fp[a], fp[b], fp[c], fp[d]) == "cross":
                X = exact.intersection_point(fp[a], fp[b], fp[c], fp[d])
                if X is not None and X not in inputs:
                    mag = float(np.max(np.abs(points[[a, b, c, d]])))
                    if skip_near_touches and any(
                        exact.close_in_ulps(p, X, 16.0, mag) for p in points.tolist()
                    ):
                        continue  # the engine makes that input point the crossing
                    out[X] = max(out.get(X, 0.0), mag)
    return sorted(out.items())


def has_vertex_at(tin: Any, n: int, X: exact.FPoint, scale: float, ulps: float = 4.0) -> bool:
    """Is some added vertex within ``ulps`` ulps (at magnitude ``scale``) of X?"""
    return any(exact.close_in_ulps(v, X, ulps, scale) for v in added_vertices(tin, n).tolist())


def triangle_quality(vertices: FloatArray, triangles: IntArray) -> dict[str, float]:
    """Reference quality measures computed here, independently of tin_refine.quality."""
    p = vertices[triangles]
    a = np.hypot(*(p[:, 1] - p[:, 2]).T)
    b = np.hypot(*(p[:, 2] - p[:, 0]).T)
    c = np.hypot(*(p[:, 0] - p[:, 1]).T)
    e1 = p[:, 1] - p[:, 0]
    e2 = p[:, 2] - p[:, 0]
    area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    inr = 2.0 * area / (a + b + c)
    circ = a * b * c / (4.0 * area)
    aar = inr / circ
    angles = []
    for i in range(3):
        u = p[:, (i + 1) % 3] - p[:, i]
        w = p[:, (i + 2) % 3] - p[:, i]
        cross = np.abs(u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0])
        dot = u[:, 0] * w[:, 0] + u[:, 1] * w[:, 1]
        angles.append(np.degrees(np.arctan2(cross, dot)))
    return {
        "aar_mean": float(np.mean(aar)),
        "aar_min": float(np.min(aar)),
        "min_angle_deg": float(np.min(np.stack(angles))),
        "n_triangles": float(len(triangles)),
    }


def ulps_apart(x: float, y: float) -> float:
    return abs(x - y) / math.ulp(max(abs(x), abs(y)))
