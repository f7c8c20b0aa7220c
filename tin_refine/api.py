"""The public triangulation API: numpy in, :class:`Tin` out."""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

import numpy as np

from . import _core
from .errors import Cancelled, ConformityError, InputError, SteinerBudgetError, TimeLimitError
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
    timeout: float | None = None,
    cancel: Callable[[], bool] | None = None,
) -> Tin:
    """Conforming Delaunay triangulation: every segment becomes a chain of edges and
    every triangle stays Delaunay under exact predicates.

    A segment is embedded when a chain of constraint edges runs from one end to the other
    through every input point lying exactly on it, each chain vertex within
    ``2**-40 * M`` of the segment (M: the power of two at or above the largest input
    coordinate; 7.6 µm at UTM coordinates). Points closer than ``2**-44 * M`` to a
    segment are put on its chain. The engine checks this exactly before it returns.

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
        Steiner budget (default: from the input's geometry, ``tin.stats["steiner_budget"]``
        says what it was).
    timeout : float, optional
        Seconds after which the call stops with :class:`TimeLimitError` (default: none).
        Ctrl-C (or any Python signal handler that raises) interrupts a call within a few
        milliseconds of work, on the main thread.
    cancel : callable, optional
        Called every few milliseconds of work, on any thread (a QGIS task's
        ``feedback.isCanceled``); when it returns true the call stops with
        :class:`Cancelled`.

    Raises
    ------
    InputError (a ValueError)
        For malformed input; the message names the offending index.
    SteinerBudgetError (a RuntimeError)
        When the budget runs out; ``exc.tin`` holds the partial (Delaunay) mesh.
    ConformityError (a RuntimeError)
        When a segment cannot be embedded; no mesh is returned.
    TimeLimitError (a TimeoutError)
        When ``timeout`` passes.
    Cancelled
        When ``cancel()`` returned true.
    """
    if method not in METHODS:
        raise InputError(f"method must be one of {METHODS}, got {method!r}")
    if max_steiner is not None and max_steiner < 0:
        raise InputError(f"max_steiner must be >= 0, got {max_steiner}")
    if timeout is not None and not (timeout >= 0 and np.isfinite(timeout)):
        raise InputError(f"timeout must be a finite number of seconds >= 0, got {timeout}")
    pts = _as_points(points)
    segs = _as_segments(segments)
    out = _call_engine(pts, segs, method, max_steiner, timeout, cancel)
    tin = _tin_from_core(out, method)
    if "budget_exceeded" in out:
        budget, segment, a, b, left, work = out["budget_exceeded"]
        spent = (
            "work budget (edge flips and search steps) spent before the Steiner budget of "
            f"{budget} points"
            if work
            else f"Steiner budget of {budget} points spent"
        )
        raise SteinerBudgetError(
            f"{method}: {spent} with {left} pieces left; stopped on segment {segment} "
            f"(piece between vertices {a} and {b})",
            tin=tin,
            segment=int(segment),
        )
    return tin


def _call_engine(
    pts: np.ndarray,
    segs: np.ndarray,
    method: str,
    max_steiner: int | None,
    timeout: float | None,
    cancel: Callable[[], bool] | None,
) -> dict[str, Any]:
    """The binding's call, its errors mapped onto tin_refine's."""
    poll = None
    if cancel is not None:
        # The engine stops on whatever its poll raises.
        def poll() -> None:
            if cancel():
                raise Cancelled(f"cancelled during the engine ({method})")

    try:
        return _core.conforming_delaunay(pts, segs, method, max_steiner, timeout, poll)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    except TimeoutError as exc:
        raise TimeLimitError(str(exc)) from None
    except RuntimeError as exc:
        text = str(exc)
        if not text.startswith("not conforming: "):
            raise
        found = re.search(r"segments\[(\d+)\]", text)
        raise ConformityError(
            text[len("not conforming: ") :], segment=int(found.group(1)) if found else None
        ) from None


def release_memory() -> int:
    """Hands the freed large arrays that the engine keeps for reuse back to the system.

    Freed blocks of 256 KiB and up (at most 1 GiB) stay mapped so that the next call does
    not pay the kernel again for fresh pages: at a million points that was about a sixth
    of the run. A long-lived process can call this after its last call of a batch; the
    QGIS plugin does after each algorithm. Returns the bytes handed back.
    """
    return int(_core.release_memory())


def delaunay(
    points: Any, /, *, timeout: float | None = None, cancel: Callable[[], bool] | None = None
) -> Tin:
    """Plain Delaunay triangulation of ``points`` (exact predicates, duplicates merged);
    ``timeout`` and ``cancel`` as for :func:`conforming_delaunay`."""
    pts = _as_points(points)
    out = _call_engine(pts, np.empty((0, 2), dtype=np.int64), "etcm", None, timeout, cancel)
    return _tin_from_core(out, "delaunay")
