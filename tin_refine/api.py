"""The public triangulation API: numpy in, :class:`Tin` out."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _core
from .errors import InputError, SteinerBudgetError
from .model import Tin

METHODS = ("etcm", "sapidis", "bisect")


def _as_points(points: Any) -> np.ndarray:
    try:
        arr = np.asarray(points)
    except (TypeError, ValueError) as exc:  # e.g. ragged lists
        raise InputError(f"points cannot be read as an array: {exc}") from None
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(f"points must have shape (N, 2), got {arr.shape}")
    if not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise InputError(f"points must be numeric, got dtype {arr.dtype}")
    # Normalise once (the Fortran-order trap: a column-major array would cross as
    # interleaved columns). float32 and integers widen exactly.
    return np.ascontiguousarray(arr, dtype=np.float64)


def _as_segments(segments: Any) -> np.ndarray:
    if segments is None:
        return np.empty((0, 2), dtype=np.int64)
    arr = np.asarray(segments)
    if arr.size == 0 and (arr.ndim == 1 or arr.shape[-1] == 2):
        return np.empty((0, 2), dtype=np.int64)  # [] or a (0, 2) array
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(f"segments must have shape (M, 2), got {arr.shape}")
    if not np.issubdtype(arr.dtype, np.integer):
        raise InputError(f"segments must hold integer point indices, got dtype {arr.dtype}")
    if arr.dtype == np.uint64 and arr.size and int(arr.max()) > np.iinfo(np.int64).max:
        bad = int(np.argmax(arr.max(axis=1)))
        raise InputError(f"segments[{bad}] refers to point {int(arr[bad].max())}, out of range")
    return np.ascontiguousarray(arr, dtype=np.int64)


def _tin_from_core(out: dict[str, Any], method: str) -> Tin:
    stats = dict(out["stats"])
    timings = stats.pop("timings")
    return Tin(
        vertices=out["vertices"],
        triangles=out["triangles"],
        constraint_edges=out["constraint_edges"],
        constraint_edge_segment=out["constraint_edge_segment"],
        added_vertex_segment=out["added_vertex_segment"],
        duplicate_of=out["duplicate_of"],
        n_input=int(out["n_input"]),
        n_crossing_vertices=int(out["n_crossing_vertices"]),
        n_steiner=int(stats["steiner_points"]),
        method=method,
        stats=stats,
        timings=timings,
    )


def conforming_delaunay(
    points: Any,
    segments: Any = None,
    /,
    *,
    method: str = "etcm",
    max_steiner: int | None = None,
) -> Tin:
    """Conforming Delaunay triangulation: every segment becomes a chain of edges and
    every triangle stays Delaunay under exact predicates.

    Parameters
    ----------
    points : (N, 2) array_like of float
        Point coordinates. Exact duplicates are merged into their first occurrence.
    segments : (M, 2) array_like of int, optional
        Constraint segments as pairs of indices into ``points``. Crossing segments are
        split at their intersection; a segment through a point is split there;
        zero-length segments are dropped (each counted in ``tin.stats``).
    method : {"etcm", "sapidis", "bisect"}
        Refinement rule (default: "etcm"). "sapidis" and "bisect" are reimplementations
        from the ETCM paper's description, for comparison.
    max_steiner : int, optional
        Steiner budget (default: 10·(N + M) + 100 000).

    Raises
    ------
    InputError (a ValueError)
        For malformed input; the message names the offending index.
    SteinerBudgetError (a RuntimeError)
        When the budget runs out; ``exc.tin`` holds the partial (Delaunay) mesh.
    """
    if method not in METHODS:
        raise InputError(f"method must be one of {METHODS}, got {method!r}")
    if max_steiner is not None and max_steiner < 0:
        raise InputError(f"max_steiner must be >= 0, got {max_steiner}")
    pts = _as_points(points)
    segs = _as_segments(segments)
    try:
        out = _core.conforming_delaunay(pts, segs, method, max_steiner)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    tin = _tin_from_core(out, method)
    if "budget_exceeded" in out:
        budget, segment, a, b, left = out["budget_exceeded"]
        raise SteinerBudgetError(
            f"{method}: Steiner budget of {budget} points spent with {left} pieces left; "
            f"stopped on segment {segment} (piece between vertices {a} and {b})",
            tin=tin,
            segment=int(segment),
        )
    return tin


def release_memory() -> int:
    """Hands the freed large arrays that the engine keeps for reuse back to the system.

    Freed blocks of 256 KiB and up (at most 1 GiB) stay mapped so that the next call does
    not pay the kernel again for fresh pages: at a million points that was about a sixth
    of the run. A long-lived process can call this after its last call of a batch; the
    QGIS plugin does after each algorithm. Returns the bytes handed back.
    """
    return int(_core.release_memory())


def delaunay(points: Any, /) -> Tin:
    """Plain Delaunay triangulation of ``points`` (exact predicates, duplicates merged)."""
    pts = _as_points(points)
    try:
        out = _core.conforming_delaunay(pts, np.empty((0, 2), dtype=np.int64), "etcm", None)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    return _tin_from_core(out, "delaunay")
