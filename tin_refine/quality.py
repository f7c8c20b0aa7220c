"""Triangle quality figures (the ETCM paper's AAR among them), vectorised with numpy."""

from __future__ import annotations

from typing import Any

import numpy as np


def _sides2_and_twice_area(vertices: np.ndarray, triangles: np.ndarray):
    """Squared side lengths (T, 3), side k opposite vertex k, and twice the plan area (T,).

    Edge vectors are taken relative to each triangle's own vertices, so UTM-sized
    coordinates keep their precision.
    """
    p = vertices[triangles]  # (T, 3, 2)
    u = p[:, 1] - p[:, 0]
    v = p[:, 2] - p[:, 0]
    w = p[:, 2] - p[:, 1]
    sides2 = np.stack(
        [w[:, 0] ** 2 + w[:, 1] ** 2, v[:, 0] ** 2 + v[:, 1] ** 2, u[:, 0] ** 2 + u[:, 1] ** 2],
        axis=1,
    )
    twice_area = np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])
    return sides2, twice_area


def _aar(sides2: np.ndarray, twice_area: np.ndarray) -> np.ndarray:
    # r/R = 4·A² / (s·a·b·c) with s the half perimeter: relative quantities only.
    lengths = np.sqrt(sides2)
    s = 0.5 * lengths.sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        aar = twice_area * twice_area / (s * lengths.prod(axis=1))
    return np.nan_to_num(aar, nan=0.0)


def _min_angles(sides2: np.ndarray, twice_area: np.ndarray) -> np.ndarray:
    # The smallest angle is opposite the shortest side a: tan A = 4·area / (b² + c² − a²).
    shortest = sides2.min(axis=1)
    return np.degrees(np.arctan2(2.0 * twice_area, sides2.sum(axis=1) - 2.0 * shortest))


def triangle_aar(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Per-triangle AAR: inradius / circumradius (0.5 for an equilateral triangle)."""
    return _aar(*_sides2_and_twice_area(vertices, triangles))


def triangle_min_angles(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Smallest interior angle of each triangle, in degrees."""
    return _min_angles(*_sides2_and_twice_area(vertices, triangles))


def quality(tin: Any) -> dict[str, Any]:
    """Quality summary of anything with ``vertices`` and ``triangles`` (a :class:`Tin` or a
    :class:`~tin_refine.survey.SurfaceTin`): ``aar_mean`` (the paper's AAR, ideal 0.5),
    ``aar_min``, ``min_angle_deg`` (smallest angle in the mesh), ``mean_min_angle_deg``,
    ``n_triangles``.

    Computed in one pass by the engine (the formulas of :func:`triangle_aar` and
    :func:`triangle_min_angles`, without their temporaries: a second in numpy on two
    million triangles, a few tens of milliseconds there)."""
    from . import _core

    vertices = np.ascontiguousarray(tin.vertices, dtype=np.float64).reshape(-1, 2)
    triangles = np.ascontiguousarray(tin.triangles, dtype=np.int64).reshape(-1, 3)
    summary = _core.quality_summary(vertices, triangles)
    if summary is None:
        return {
            "aar_mean": 0.0,
            "aar_min": 0.0,
            "min_angle_deg": 0.0,
            "mean_min_angle_deg": 0.0,
            "n_triangles": 0,
        }
    n, aar_mean, aar_min, min_angle, mean_min_angle = summary
    return {
        "aar_mean": aar_mean,
        "aar_min": aar_min,
        "min_angle_deg": min_angle,
        "mean_min_angle_deg": mean_min_angle,
        "n_triangles": n,
    }
