"""Invariant checks on a :class:`tin_refine.SurfaceTin` (the pipeline's output).

The engine's exact checks live in ``exact.py``; these are the survey-level ones, fast
enough for tens of thousands of triangles: lines are chains of edges, soundings are
vertices, no triangle lies on land, triangles are CCW and locally Delaunay.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def edge_set(triangles: np.ndarray) -> set[tuple[int, int]]:
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    e = np.sort(e, axis=1)
    return set(map(tuple, e.tolist()))


def vertex_index(vertices: np.ndarray) -> dict[tuple[float, float], int]:
    return {(float(x), float(y)): i for i, (x, y) in enumerate(vertices)}


def nearest_vertex(vertices: np.ndarray, p: np.ndarray) -> tuple[int, float]:
    d = np.hypot(*(vertices - p).T)
    i = int(np.argmin(d))
    return i, float(d[i])


def missing_chain_pieces(
    vertices: np.ndarray,
    triangles: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    tol: float,
    edges: set[tuple[int, int]] | None = None,
    end_tol: float | None = None,
) -> list[tuple[int, int]]:
    """The consecutive vertex pairs along segment ``a``-``b`` that are not mesh edges.

    The segment's ends are the mesh vertices nearest ``a`` and ``b`` (within ``end_tol``,
    default ``tol``: a line vertex may have snapped to a sounding); the mesh vertices within
    ``tol`` of the segment between those, ordered along it, must be joined by edges (a
    chain). Returns ``[]`` when the segment is a chain of edges, ``[(-1, -1)]`` when an end
    is not a vertex.
    """
    edges = edge_set(triangles) if edges is None else edges
    end_tol = tol if end_tol is None else end_tol
    ia, da = nearest_vertex(vertices, np.asarray(a, dtype=float))
    ib, db = nearest_vertex(vertices, np.asarray(b, dtype=float))
    if da > end_tol or db > end_tol or ia == ib:
        return [(-1, -1)]
    a, b = vertices[ia], vertices[ib]
    d = b - a
    length = float(np.hypot(*d))
    rel = vertices - a
    t = rel @ d / (length * length)
    perp = np.abs(rel[:, 0] * d[1] - rel[:, 1] * d[0]) / length
    slack = tol / length
    on = np.flatnonzero((perp <= tol) & (t > slack) & (t < 1 - slack))
    chain = [ia, *on[np.argsort(t[on])].tolist(), ib]
    bad = []
    for u, v in zip(chain[:-1], chain[1:]):
        if (min(u, v), max(u, v)) not in edges:
            bad.append((int(u), int(v)))
    return bad


def assert_ccw(vertices: np.ndarray, triangles: np.ndarray) -> None:
    p = vertices[triangles]
    cross = (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 1, 1] - p[:, 0, 1]) * (
        p[:, 2, 0] - p[:, 0, 0]
    )
    assert (cross > 0).all(), f"{int((cross <= 0).sum())} triangles not counter-clockwise"


def locally_delaunay_violations(vertices: np.ndarray, triangles: np.ndarray) -> int:
    """Pairs of adjacent triangles where a vertex is clearly inside the other's circumcircle
    (float incircle with a relative guard: the engine's exact tests cover the ties)."""
    a = triangles[:, [1, 2, 0]].ravel()
    b = triangles[:, [2, 0, 1]].ravel()
    opposite = triangles.ravel()
    key = np.minimum(a, b) * len(vertices) + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    same = key[order][1:] == key[order][:-1]
    i, j = order[:-1][same], order[1:][same]
    tri_i = triangles[i // 3]
    d = vertices[opposite[j]]
    pa, pb, pc = (vertices[tri_i[:, k]] for k in range(3))
    center = (pa + pb + pc) / 3.0
    pa, pb, pc, d = pa - center, pb - center, pc - center, d - center
    scale = np.max(np.abs(np.stack([pa, pb, pc, d])), axis=(0, 2))

    def lift(p: np.ndarray) -> np.ndarray:
        return (p**2).sum(axis=1)

    det = (
        (pa[:, 0] - d[:, 0])
        * (
            (pb[:, 1] - d[:, 1]) * (lift(pc) - lift(d))
            - (pc[:, 1] - d[:, 1]) * (lift(pb) - lift(d))
        )
        - (pa[:, 1] - d[:, 1])
        * (
            (pb[:, 0] - d[:, 0]) * (lift(pc) - lift(d))
            - (pc[:, 0] - d[:, 0]) * (lift(pb) - lift(d))
        )
        + (lift(pa) - lift(d))
        * (
            (pb[:, 0] - d[:, 0]) * (pc[:, 1] - d[:, 1])
            - (pc[:, 0] - d[:, 0]) * (pb[:, 1] - d[:, 1])
        )
    )
    return int((det > 1e-9 * scale**4).sum())


def points_in_polygon(points: np.ndarray, ring: np.ndarray) -> np.ndarray:
    """Even-odd test of each point against one closed ring."""
    a, b = ring[:-1], ring[1:]
    qx, qy = points[:, :1], points[:, 1:2]
    straddle = (a[:, 1] > qy) != (b[:, 1] > qy)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = a[:, 0] + (qy - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return ((straddle & (qx < x)).sum(axis=1) % 2) == 1


def centroids(surface: Any) -> np.ndarray:
    return surface.vertices[surface.triangles].mean(axis=1)
