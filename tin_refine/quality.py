"""Triangle quality figures (the ETCM paper's AAR among them), vectorised with numpy."""

from __future__ import annotations

from typing import Any

import numpy as np

from .model import Tin


def triangle_aar(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Per-triangle AAR: inradius / circumradius (0.5 for an equilateral triangle).

    r/R = 4·area² ... written as (s−a)(s−b)(s−c)·8 / (abc·... ) would overflow for UTM
    coordinates; the side-length form r/R = 4·A² / (s·a·b·c) keeps everything relative.
    """
    p = vertices[triangles]  # (T, 3, 2)
    a = np.linalg.norm(p[:, 1] - p[:, 2], axis=1)
    b = np.linalg.norm(p[:, 2] - p[:, 0], axis=1)
    c = np.linalg.norm(p[:, 0] - p[:, 1], axis=1)
    d1 = p[:, 1] - p[:, 0]
    d2 = p[:, 2] - p[:, 0]
    area = 0.5 * np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
    s = 0.5 * (a + b + c)
    with np.errstate(divide="ignore", invalid="ignore"):
        aar = 4.0 * area * area / (s * a * b * c)
    return np.nan_to_num(aar, nan=0.0)


def triangle_min_angles(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Smallest interior angle of each triangle, in degrees."""
    p = vertices[triangles]
    angles = []
    for k in range(3):
        u = p[:, (k + 1) % 3] - p[:, k]
        v = p[:, (k + 2) % 3] - p[:, k]
        cross = np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])
        dot = (u * v).sum(axis=1)
        angles.append(np.degrees(np.arctan2(cross, dot)))
    return np.min(np.stack(angles, axis=1), axis=1)


def quality(tin: Tin) -> dict[str, Any]:
    """Quality summary: ``aar_mean`` (the paper's AAR, ideal 0.5), ``aar_min``,
    ``min_angle_deg`` (smallest angle in the mesh), ``mean_min_angle_deg``, ``n_triangles``."""
    if tin.n_triangles == 0:
        return {
            "aar_mean": 0.0,
            "aar_min": 0.0,
            "min_angle_deg": 0.0,
            "mean_min_angle_deg": 0.0,
            "n_triangles": 0,
        }
    aar = triangle_aar(tin.vertices, tin.triangles)
    angles = triangle_min_angles(tin.vertices, tin.triangles)
    return {
        "aar_mean": float(aar.mean()),
        "aar_min": float(aar.min()),
        "min_angle_deg": float(angles.min()),
        "mean_min_angle_deg": float(angles.mean()),
        "n_triangles": int(tin.n_triangles),
    }
