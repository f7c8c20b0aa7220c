"""Per-triangle figures of a TIN, numpy only.

The same numbers as the GeoPackage/Shapefile writer's (``tin_refine.io.gpkg``) in a module
without pyogrio/pyproj/shapely, so that the QGIS plugin can import it inside QGIS's own
Python; tests/test_qgis_plugin.py checks the two agree bit for bit (the writer can import
these instead of keeping its copy).
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: Fields of the ``triangles`` layer, in this order.
TRIANGLE_FIELDS = ("depth_min", "depth_max", "depth_mean", "slope", "aar", "area")


def triangle_corners(tin: Any) -> np.ndarray:
    """``(T, 3, 3)`` float64: X, Y, Z of each triangle's three vertices, in order.

    ``tin`` has ``vertices`` (K, 2), ``z`` (K,) elevation positive up and ``triangles``
    (T, 3), as :class:`tin_refine.survey.SurfaceTin`.
    """
    xyz = np.empty((len(tin.vertices), 3), dtype=np.float64)
    xyz[:, :2] = tin.vertices
    xyz[:, 2] = tin.z
    return xyz[np.asarray(tin.triangles, dtype=np.int64).reshape(-1, 3)]


def triangle_attributes(tin: Any, corners: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Per-triangle figures of the ``triangles`` layer (:data:`TRIANGLE_FIELDS`), float64.

    Depths are positive down (``-z``). Computed from edge vectors relative to each
    triangle's first vertex, so UTM coordinates near 5e6 keep their precision. ``slope`` is
    the angle in degrees between the triangle's plane and the horizontal, assuming Z and
    the CRS share a unit (metres); ``aar`` is ``8 A² / (a b c (a + b + c))`` = inradius /
    circumradius in plan (0.5 for an equilateral triangle, 0 for a degenerate one);
    ``area`` the plan area. ``corners`` is :func:`triangle_corners`, if the caller has it.
    """
    if corners is None:
        corners = triangle_corners(tin)
    e1 = corners[:, 1] - corners[:, 0]  # (T, 3): dx, dy, dz
    e2 = corners[:, 2] - corners[:, 0]
    # Normal of the plane: e1 × e2; nz is twice the signed plan area (> 0 for CCW).
    nx = e1[:, 1] * e2[:, 2] - e1[:, 2] * e2[:, 1]
    ny = e1[:, 2] * e2[:, 0] - e1[:, 0] * e2[:, 2]
    nz = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    area = 0.5 * np.abs(nz)
    slope = np.degrees(np.arctan2(np.hypot(nx, ny), np.abs(nz)))
    a = np.hypot(e2[:, 0] - e1[:, 0], e2[:, 1] - e1[:, 1])
    b = np.hypot(e2[:, 0], e2[:, 1])
    c = np.hypot(e1[:, 0], e1[:, 1])
    denominator = a * b * c * (a + b + c)
    aar = np.divide(8.0 * area * area, denominator, out=np.zeros_like(area), where=denominator > 0)
    z = corners[:, :, 2]
    return {
        "depth_min": -z.max(axis=1),
        "depth_max": -z.min(axis=1),
        "depth_mean": -(z[:, 0] + z[:, 1] + z[:, 2]) / 3.0,
        "slope": slope,
        "aar": aar,
        "area": area,
    }


#: Fields of the ``vertices`` layer, in this order (``contributor`` only for a TIN that
#: knows where its vertices came from).
VERTEX_FIELDS = ("z", "depth", "source", "contributor")


def vertex_attributes(tin: Any) -> dict[str, np.ndarray]:
    """Per-vertex fields of the ``vertices`` layer (:data:`VERTEX_FIELDS`): ``z``
    (elevation, positive up), ``depth`` (``-z``), ``source`` (the name of its source code,
    ``tin_refine.survey.VERTEX_SOURCES``) and, when ``tin.contributor`` is set, the name of
    the input it came from. Codes that name nothing are refused (ValueError naming the
    first vertex)."""
    from .survey import VERTEX_SOURCES

    z = np.ascontiguousarray(tin.z, dtype=np.float64)
    out = {"z": z, "depth": -z, "source": names_of(tin.source, VERTEX_SOURCES, "vertex")}
    contributor = getattr(tin, "contributor", None)
    if contributor is not None:
        out["contributor"] = names_of(contributor, tuple(tin.contributors), "vertex")
    return out


def names_of(codes: Any, names: tuple[str, ...], what: str) -> np.ndarray:
    """``names[codes]`` as an object array; a code out of range is refused, naming it."""
    codes = np.asarray(codes).astype(np.int64, copy=False)
    if codes.size and (codes.min() < 0 or codes.max() >= len(names)):
        bad = int(np.flatnonzero((codes < 0) | (codes >= len(names)))[0])
        raise ValueError(f"{what} {bad}: code {codes[bad]} is not one of {names}")
    return np.array(names, dtype=object)[codes]


def codes_of(names: Any) -> tuple[np.ndarray, tuple[str, ...]]:
    """The inverse of :func:`names_of` for a layer read back: int32 codes into the distinct
    names, numbered in order of first appearance (both TIN readers' rule for a vertices
    layer's ``contributor``, so the CLI and QGIS number the contributors alike)."""
    text = [str(n) for n in names]
    distinct = tuple(dict.fromkeys(text))
    lookup = {name: k for k, name in enumerate(distinct)}
    return np.array([lookup[n] for n in text], dtype=np.int32), distinct
