"""The result type: a conforming Delaunay TIN as plain numpy arrays."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Tin:
    """A triangulated irregular network.

    Attributes
    ----------
    vertices : (K, 2) float64
        Rows ``[:n_input]`` are the input points, bit-identical (duplicates included, but
        not used by any triangle); then the crossing vertices made by noding; then the
        Steiner points added on constraints, in insertion order.
    triangles : (T, 3) int64
        Vertex indices, counter-clockwise.
    constraint_edges : (E, 2) int64
        Mesh edges lying on input segments, each ``[lower, higher]``, sorted.
    constraint_edge_segment : (E,) int64
        Input segment each constraint edge lies on.
    added_vertex_segment : (K - n_input,) int64
        Input segment each added vertex lies on.
    duplicate_of : (n_input,) int64
        ``i`` for a kept input point, else the index of the point it was merged into.
    n_input : int
        Number of input points.
    n_crossing_vertices : int
        Vertices added where input segments cross (counted apart from Steiner points).
    n_steiner : int
        Points the refinement method added on constraints.
    method : str
        ``"etcm"``, ``"sapidis"``, ``"bisect"`` or ``"delaunay"``.
    stats : dict
        Counters: ``duplicates_merged``, ``crossings_noded``, ``zero_length_dropped``,
        ``duplicate_segments_dropped``, ``segments_requeued``, ``split_at_vertices``,
        ``steiner_points``, ``flips``, ... Deterministic: equal for equal input.
    timings : dict
        Seconds per engine stage (``check_and_merge``, ``delaunay``, ``noding``,
        ``refine``, ``output``); kept apart from ``stats`` because they vary run to run.
    """

    vertices: np.ndarray
    triangles: np.ndarray
    constraint_edges: np.ndarray
    constraint_edge_segment: np.ndarray
    added_vertex_segment: np.ndarray
    duplicate_of: np.ndarray
    n_input: int
    n_crossing_vertices: int
    n_steiner: int
    method: str
    stats: dict[str, Any] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict, compare=False)

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_triangles(self) -> int:
        return int(self.triangles.shape[0])

    def __repr__(self) -> str:
        return (
            f"Tin(method={self.method!r}, vertices={self.n_vertices}, "
            f"triangles={self.n_triangles}, constraint_edges={len(self.constraint_edges)}, "
            f"n_steiner={self.n_steiner})"
        )
