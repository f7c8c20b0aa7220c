"""Small array kernels of the survey pipeline, computed in the Rust engine.

Plain numpy in and out; the GIL is released while the engine runs. Every function checks
its input here and raises :class:`~tin_refine.errors.InputError` (a ``ValueError``) naming
the offending array, row or shape, so the compiled side only ever sees C-contiguous
float64 / int64 arrays of the right shape.

"Within ``tol``" means ``dx*dx + dy*dy <= tol*tol`` evaluated in float64, except that
``tol == 0`` compares coordinates for equality (``-0.0 == 0.0``).

>>> import numpy as np
>>> from tin_refine import kernels
>>> kernels.merge_close(np.array([[0.0, 0.0], [0.5, 0.0], [2.0, 0.0]]), 1.0).tolist()
[0, 0, 2]
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import _core
from .errors import InputError

__all__ = [
    "contour_lines",
    "depth_areas",
    "grid_tin",
    "interpolate",
    "merge_close",
    "nearest_within",
    "triangle_regions",
]

#: The bands :func:`grid_tin` can return besides ``values``.
GRID_BANDS = (
    "triangle",
    "measured_distance",
    "uncertainty",
    "interpolation_uncertainty",
    "flag",
)

# The engine numbers vertices with u32 and keeps the largest value as "none".
_MAX_INDEX = 2**32 - 2


def _array(a: Any, name: str) -> np.ndarray:
    try:
        return np.asarray(a)
    except (TypeError, ValueError) as exc:  # ragged lists and the like
        raise InputError(f"{name} cannot be read as an array: {exc}") from None


def _coordinates(a: Any, name: str) -> np.ndarray:
    """(N, 2) finite coordinates as C-contiguous float64; ``[]`` is (0, 2)."""
    arr = _array(a, name)
    if arr.size == 0 and (arr.ndim == 1 or (arr.ndim == 2 and arr.shape[1] == 2)):
        return np.empty((0, 2), dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(f"{name} must have shape (N, 2), got {arr.shape}")
    if not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise InputError(f"{name} must be numeric, got dtype {arr.dtype}")
    # Fortran-ordered input would cross to Rust as interleaved columns: normalise here.
    out = np.ascontiguousarray(arr, dtype=np.float64)
    finite = np.isfinite(out).all(axis=1)
    if not finite.all():
        raise InputError(f"{name}[{int(np.argmin(finite))}] is not finite")
    return out


def _indices(a: Any, name: str, k: int, n_vertices: int | None = None) -> np.ndarray:
    """(M, k) vertex indices as C-contiguous int64, each in 0..n_vertices (or in the
    engine's index range when no count is known); ``[]`` is (0, k)."""
    arr = _array(a, name)
    if arr.size == 0 and (arr.ndim == 1 or (arr.ndim == 2 and arr.shape[1] == k)):
        return np.empty((0, k), dtype=np.int64)
    if arr.ndim != 2 or arr.shape[1] != k:
        raise InputError(f"{name} must have shape (M, {k}), got {arr.shape}")
    if not np.issubdtype(arr.dtype, np.integer):
        raise InputError(f"{name} must hold integer vertex indices, got dtype {arr.dtype}")
    limit = _MAX_INDEX + 1 if n_vertices is None else n_vertices
    # Compare in the array's own dtype family so uint64 values past int64 are caught too.
    bad_rows = ((arr < 0) | (arr >= limit)).any(axis=1)
    if bad_rows.any():
        row = int(np.argmax(bad_rows))
        values = arr[row]
        value = int(values[(values < 0) | (values >= limit)][0])
        where = "" if n_vertices is None else f" of {n_vertices}"
        raise InputError(f"{name}[{row}] refers to vertex {value}, out of range{where}")
    return np.ascontiguousarray(arr, dtype=np.int64)


def _triangles(a: Any, n_vertices: int | None = None) -> np.ndarray:
    tris = _indices(a, "triangles", 3, n_vertices)
    repeated = (tris[:, 0] == tris[:, 1]) | (tris[:, 1] == tris[:, 2]) | (tris[:, 0] == tris[:, 2])
    if repeated.any():
        row = int(np.argmax(repeated))
        raise InputError(f"triangles[{row}] repeats a vertex: {tris[row].tolist()}")
    return tris


#: The smallest nonzero tolerance (2^-500): its square is still a normal double.
TOLERANCE_MIN = 2.0**-500


def _tolerance(tol: Any) -> float:
    try:
        value = float(tol)
    except (TypeError, ValueError):
        raise InputError(f"tol must be a number, got {tol!r}") from None
    if not (math.isfinite(value) and value >= 0.0):
        raise InputError(f"tol must be finite and >= 0, got {tol!r}")
    # Distances are compared squared: below this a tolerance's square underflows, and
    # "within tol" would stop meaning anything.
    if 0.0 < value < TOLERANCE_MIN:
        raise InputError(f"tol must be 0 or at least {TOLERANCE_MIN:g}, got {tol!r}")
    return value


def _call(function: Any, *args: Any) -> Any:
    # The binding re-checks what it relies on; whatever slips through is still bad input.
    try:
        return function(*args)
    except ValueError as exc:
        raise InputError(str(exc)) from None


def merge_close(xy: np.ndarray, tol: float) -> np.ndarray:
    """Leader clustering of points in input order.

    Point ``i`` joins the earliest leader within ``tol``, or else becomes a leader itself
    (``leader[i] == i``). Every point is within ``tol`` of its leader, leaders are pairwise
    farther apart than ``tol``, and the result depends only on the input (not on timing or
    hashing). ``tol == 0`` merges exact copies only.

    Parameters
    ----------
    xy : (N, 2) array of float
    tol : float, >= 0

    Returns
    -------
    (N,) int64 array: the leader index of each point.
    """
    pts = _coordinates(xy, "xy")
    return _call(_core.merge_close, pts, _tolerance(tol))


def crowded(xy: np.ndarray, tol: float) -> np.ndarray:
    """Which points have another point within ``tol`` (``tol == 0``: at the same place).

    Only these take part in :func:`merge_close`: the others lead themselves, and
    ``merge_close`` of the crowded points alone, in their order, gives each the leader it
    gets among all points. One linear pass, no hashing.

    Returns
    -------
    (N,) bool array.
    """
    pts = _coordinates(xy, "xy")
    return _call(_core.crowded, pts, _tolerance(tol))


def nearest_within(ref_xy: np.ndarray, query_xy: np.ndarray, tol: float) -> np.ndarray:
    """For each query, the index of the nearest reference point within ``tol``, or -1.

    Nearness compares the float64 squared distances; among equal ones the lowest index wins.

    Returns
    -------
    (Q,) int64 array.
    """
    reference = _coordinates(ref_xy, "ref_xy")
    queries = _coordinates(query_xy, "query_xy")
    return _call(_core.nearest_within, reference, queries, _tolerance(tol))


def triangle_regions(triangles: np.ndarray, barrier_edges: np.ndarray) -> np.ndarray:
    """Label the connected regions of a triangulation cut by barrier edges.

    Two triangles sharing an edge that is not a barrier are in the same region (an edge of
    more than two triangles joins them all; sharing only a vertex does not join).
    Barrier edges are undirected vertex pairs in either order; a barrier that is no edge of
    any triangle changes nothing.

    Parameters
    ----------
    triangles : (T, 3) array of int
    barrier_edges : (E, 2) array of int

    Returns
    -------
    (T,) int64 array of labels 0..R-1, numbered in order of each region's lowest triangle.
    """
    tris = _triangles(triangles)
    barriers = _indices(barrier_edges, "barrier_edges", 2)
    return _call(_core.triangle_regions, tris, barriers)


def interpolate(
    vertices: np.ndarray,
    triangles: np.ndarray,
    z: np.ndarray,
    queries: np.ndarray,
    outside: str = "nan",
) -> tuple[np.ndarray, np.ndarray]:
    """Linear (barycentric) interpolation of per-vertex ``z`` at query points.

    The triangles need not be convex, Delaunay, consistently oriented or connected. A query
    on an edge or vertex is inside; where several triangles contain a query the lowest
    index wins. At a vertex the value is that vertex's ``z`` exactly, and on an edge it
    depends on that edge's two ends only. Zero-area triangles contain nothing. NaN in ``z``
    is allowed and propagates.

    Parameters
    ----------
    vertices : (V, 2) array of float
    triangles : (T, 3) array of int, indices into ``vertices``
    z : (V,) array of float
    queries : (Q, 2) array of float
    outside : {"nan", "nearest"}
        For a query in no triangle: NaN, or the value at the closest point of the boundary
        edges (edges of exactly one triangle, holes included), linear along that edge.

    Returns
    -------
    values : (Q,) float64 array
    triangle : (Q,) int64 array, the containing triangle or -1 (also for "nearest").
    """
    if outside not in ("nan", "nearest"):
        raise InputError(f"outside must be 'nan' or 'nearest', got {outside!r}")
    verts = _coordinates(vertices, "vertices")
    tris = _triangles(triangles, len(verts))
    zs = _array(z, "z")
    if zs.shape != (len(verts),):
        raise InputError(f"z must have shape ({len(verts)},), one per vertex, got {zs.shape}")
    if not (np.issubdtype(zs.dtype, np.floating) or np.issubdtype(zs.dtype, np.integer)):
        raise InputError(f"z must be numeric, got dtype {zs.dtype}")
    zs = np.ascontiguousarray(zs, dtype=np.float64)
    qs = _coordinates(queries, "queries")
    return _call(_core.interpolate, verts, tris, zs, qs, outside)


def surface_values(points: np.ndarray, z: np.ndarray, queries: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``z`` on the Delaunay TIN of ``points`` at each query;
    outside its hull the value at the nearest point of the hull.

    The same values, bit for bit, as :func:`tin_refine.delaunay` followed by
    :func:`interpolate` with ``outside="nearest"``, several times faster for few queries on
    a large TIN: the engine finds them by walking its mesh instead of building the output
    arrays and a triangle grid.
    """
    pts = _coordinates(points, "points")
    zs = _array(z, "z")
    if zs.shape != (len(pts),):
        raise InputError(f"z must have shape ({len(pts)},), one per point, got {zs.shape}")
    zs = np.ascontiguousarray(zs, dtype=np.float64)
    qs = _coordinates(queries, "queries")
    return _call(_core.delaunay_values, pts, zs, qs)


def grid_tin(
    vertices: np.ndarray,
    triangles: np.ndarray,
    z: np.ndarray,
    measured: np.ndarray,
    x0: float,
    y_top: float,
    cell: float,
    nx: int,
    ny: int,
    *,
    bands: tuple[str, ...] = ("triangle", "measured_distance"),
    model: tuple[float, float, float, float, float] | None = None,
    vertex_uncertainty: np.ndarray | None = None,
    max_distance: float | None = None,
    threads: int = 0,
) -> dict[str, np.ndarray]:
    """Rasterise a TIN onto a north-up grid by linear interpolation at the cell centres,
    with the other bands asked for computed in the same pass.

    The grid has the GDAL geotransform ``(x0, cell, 0, y_top, 0, -cell)``: cell ``(row j,
    column i)`` has its centre at ``x0 + (i + 0.5) * cell``, ``y_top - (j + 0.5) * cell``.
    Inside tests are exact. A centre on an edge or vertex shared by several triangles goes
    to exactly one of them (the one holding the centre pushed an infinitesimal step east,
    then north); a centre on the domain boundary (hull, land holes) is inside. At a vertex
    the value is its ``z`` exactly; on an edge, linear along that edge alone.

    Parameters
    ----------
    vertices : (V, 2) array of float
    triangles : (T, 3) array of int, indices into ``vertices``
    z : (V,) array of float
    measured : (V,) array of bool, True for measured vertices (soundings)
    x0, y_top, cell : float, the grid's top-left corner and cell size (> 0)
    nx, ny : int, columns and rows
    bands : names of the bands to return besides ``values`` (any of :data:`GRID_BANDS`;
        default ``("triangle", "measured_distance")``); bands not asked for are neither
        computed nor allocated (``uncertainty`` and ``interpolation_uncertainty`` come
        together)
    model : ``(nugget, scale, exponent, coverage, max_distance)``, needed for the
        uncertainty bands: the structure function ``γ(h) = nugget ± scale·h^exponent``
        (exponent in (0, 2) or (2, 4), the minus sign above 2), the 95 % coverage factor
        and the distance beyond which a cell is extrapolated (see
        :mod:`tin_refine.products.uncertainty`)
    vertex_uncertainty : (V,) array of float >= 0, each vertex's own 95 % uncertainty;
        needed with ``model``
    max_distance : float, optional: without a model, the distance beyond which the flag
        says extrapolated (default: none is)
    threads : int, worker threads (default: 0, the machine's cores up to 8); the result
        does not depend on it

    Returns
    -------
    dict of (ny, nx) arrays, row 0 at the top: ``values`` float32 (NaN outside every
    triangle) and the bands asked for:

    - ``triangle`` int32: the owning triangle, -1 outside;
    - ``measured_distance`` float32: distance ``r`` from the centre to the centre of the
      nearest cell holding a measured vertex (an exact distance transform of the grid;
      within half a cell diagonal of the distance to the sounding); NaN outside or with
      no measured vertex in the grid;
    - ``uncertainty``, ``interpolation_uncertainty`` float32: the 95 % total and its
      interpolation part, ``k·σ`` with ``σ² = 2 Σ λ_k γ(d_k) − 2 Σ_{k<l} λ_k λ_l γ(d_kl)``
      (barycentric weights ``λ``, distances to the corners ``d_k``, edge lengths ``d_kl``);
      total ``sqrt((Σ λ_k U_k)² + (k·σ)²)`` with the vertices' own ``U``; NaN outside and
      in extrapolated cells;
    - ``flag`` uint8: 1 where a measured vertex lies in the cell or one of its eight
      neighbours, 3 (extrapolated) where ``r`` exceeds the max distance or there is no
      measured vertex, 2 in any other cell with a value, 0 outside.
    """
    verts = _coordinates(vertices, "vertices")
    tris = _triangles(triangles, len(verts))
    zs = _array(z, "z")
    if zs.shape != (len(verts),):
        raise InputError(f"z must have shape ({len(verts)},), one per vertex, got {zs.shape}")
    if not (np.issubdtype(zs.dtype, np.floating) or np.issubdtype(zs.dtype, np.integer)):
        raise InputError(f"z must be numeric, got dtype {zs.dtype}")
    flags = _array(measured, "measured")
    if flags.shape != (len(verts),):
        raise InputError(
            f"measured must have shape ({len(verts)},), one per vertex, got {flags.shape}"
        )
    flags = np.ascontiguousarray(flags, dtype=np.bool_)
    x0, y_top, cell = (
        _finite(v, name) for v, name in ((x0, "x0"), (y_top, "y_top"), (cell, "cell"))
    )
    if cell <= 0.0:
        raise InputError(f"cell must be > 0, got {cell!r}")
    nx, ny = _count(nx, "nx"), _count(ny, "ny")
    if isinstance(bands, str):
        bands = (bands,)
    unknown = [b for b in bands if b not in GRID_BANDS and b != "values"]
    if unknown:
        raise InputError(f"unknown band {unknown[0]!r}; expected one of {GRID_BANDS}")
    wants_model = {"uncertainty", "interpolation_uncertainty"} & set(bands)
    coefficients = None
    own = None
    if model is not None:
        try:
            coefficients = tuple(float(v) for v in model)
        except (TypeError, ValueError):
            raise InputError(
                f"model must be (nugget, scale, exponent, coverage, max_distance), got {model!r}"
            ) from None
        nugget, scale, exponent, coverage, reach = (
            coefficients if len(coefficients) == 5 else (math.nan,) * 5
        )
        if not (
            all(math.isfinite(v) and v >= 0 for v in (nugget, scale, coverage))
            and 0 < exponent < 4
            and exponent != 2
            and reach >= 0
        ):
            raise InputError(
                "model must be finite numbers (nugget, scale, exponent, coverage, "
                "max_distance) >= 0 with the exponent in (0, 2) or (2, 4), "
                f"got {model!r}"
            )
        if vertex_uncertainty is None:
            raise InputError("the uncertainty bands need vertex_uncertainty")
        own = _array(vertex_uncertainty, "vertex_uncertainty")
        if own.shape != (len(verts),):
            raise InputError(
                f"vertex_uncertainty must have shape ({len(verts)},), one per vertex, "
                f"got {own.shape}"
            )
        own = np.ascontiguousarray(own, dtype=np.float64)
        bad = np.flatnonzero(~(np.isfinite(own) & (own >= 0)))
        if bad.size:
            raise InputError(
                f"vertex_uncertainty[{bad[0]}] = {own[bad[0]]!r} is not a finite number >= 0"
            )
    elif wants_model:
        raise InputError(
            "the uncertainty bands need model=(nugget, scale, exponent, coverage, "
            "max_distance)"
        )
    reach = None if max_distance is None else _finite(max_distance, "max_distance")
    if reach is not None and reach < 0:
        raise InputError(f"max_distance must be >= 0, got {max_distance!r}")
    return _call(
        _core.grid_tin,
        verts,
        tris,
        np.ascontiguousarray(zs, dtype=np.float64),
        flags,
        x0,
        y_top,
        cell,
        nx,
        ny,
        _count(threads, "threads"),
        [str(b) for b in bands],
        coefficients,
        own,
        reach,
    )


def _finite(value: Any, name: str) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(out):
        raise InputError(f"{name} must be finite, got {value!r}")
    return out


def _count(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise InputError(f"{name} must be an integer >= 0, got {value!r}")
    return int(value)


def _contour_inputs(
    vertices: Any, triangles: Any, values: Any, levels: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    verts = _coordinates(vertices, "vertices")
    tris = _triangles(triangles, len(verts))
    vals = _array(values, "values")
    if vals.shape != (len(verts),):
        raise InputError(
            f"values must have shape ({len(verts)},), one per vertex, got {vals.shape}"
        )
    if not (np.issubdtype(vals.dtype, np.floating) or np.issubdtype(vals.dtype, np.integer)):
        raise InputError(f"values must be numeric, got dtype {vals.dtype}")
    vals = np.ascontiguousarray(vals, dtype=np.float64)
    if not np.isfinite(vals).all():
        raise InputError(f"values[{int(np.argmin(np.isfinite(vals)))}] is not finite")
    levs = _array(levels, "levels")
    if levs.ndim != 1 or not (
        np.issubdtype(levs.dtype, np.floating) or np.issubdtype(levs.dtype, np.integer)
    ):
        raise InputError(f"levels must be a 1-D numeric array, got shape {levs.shape}")
    levs = np.ascontiguousarray(levs, dtype=np.float64)
    bad = ~np.isfinite(levs)
    bad[1:] |= levs[1:] <= levs[:-1]
    if bad.any():
        raise InputError(
            f"levels[{int(np.argmax(bad))}] is not finite or not greater than the one before"
        )
    return verts, tris, vals, levs


def contour_lines(
    vertices: np.ndarray, triangles: np.ndarray, values: np.ndarray, levels: np.ndarray
) -> dict[str, Any]:
    """Contour lines of per-vertex ``values`` at strictly increasing ``levels``, computed
    exactly on the counter-clockwise ``triangles`` (a manifold mesh, holes allowed).

    Tie rule: a vertex whose value equals a level counts as greater than it ("simulation of
    simplicity"), so lines never branch and lines of different levels never meet; where
    the line passes such a vertex its point is the vertex itself. Lines run with greater
    values on their right. Each crossing point is computed from the edge's lower-numbered
    vertex, so both triangles of an edge give the same bits. Lines bounding a zero-area
    region (a vertex or edge exactly at the level with lower values all round) are dropped.

    Returns
    -------
    dict with ``xy`` (P, 2) float64; ``part_offsets`` (n + 1,) int64 (part ``i`` is
    ``xy[part_offsets[i]:part_offsets[i + 1]]``); ``part_level`` (n,) int64 index into
    ``levels``; ``part_closed`` (n,) bool (closed parts repeat their first point; open ones
    start and end on the mesh boundary); ``degenerate_dropped`` int.
    """
    return _call(_core.contour_lines, *_contour_inputs(vertices, triangles, values, levels))


def depth_areas(
    vertices: np.ndarray, triangles: np.ndarray, values: np.ndarray, levels: np.ndarray
) -> dict[str, Any]:
    """The bands of ``values`` between consecutive ``levels`` as polygons that tile the mesh.

    Band 0 is ``value < levels[0]``, band ``k`` is ``levels[k-1] <= value < levels[k]``,
    band ``L`` is ``value >= levels[-1]`` (same tie rule as :func:`contour_lines`). Each
    polygon is one connected piece of one band: exterior ring counter-clockwise, holes
    clockwise, every ring closed.

    Returns
    -------
    dict with ``xy`` (Q, 2) float64; ``ring_offsets`` (R + 1,) int64 into ``xy``;
    ``polygon_offsets`` (n + 1,) int64 into the rings (exterior first); ``polygon_band``
    (n,) int64; ``band_area`` (L + 1,) float64 plan area per band; ``degenerate_dropped``
    and ``anomalies`` ints (the latter is always 0 unless the engine has a bug).
    """
    return _call(_core.depth_areas, *_contour_inputs(vertices, triangles, values, levels))
