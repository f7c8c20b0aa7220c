"""Exact validation of a TIN against its input (the CLI's ``--check``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _core
from .api import _as_points, _as_segments
from .errors import ValidationError
from .model import Tin


@dataclass(frozen=True)
class ValidationReport:
    """Counts of every failed check (all zero, and ``euler_ok``, for a valid TIN)."""

    is_valid: bool
    n_vertices: int
    n_triangles: int
    n_edges: int
    not_ccw: int
    topology_errors: int
    not_delaunay: int
    missing_points: int
    uncovered_segments: int
    constraint_edges_not_in_mesh: int
    hull_errors: int
    euler_ok: bool
    problems: list[str] = field(default_factory=list)

    def __bool__(self) -> bool:
        return self.is_valid


def validate(
    tin: Tin, points: Any, segments: Any = None, /, *, raise_on_error: bool = False
) -> ValidationReport:
    """Checks ``tin`` exactly: triangles counter-clockwise and Delaunay (no vertex strictly
    inside a neighbour's circumcircle), topology and Euler's formula, the boundary a convex
    cycle (the hull is covered), every input point a vertex, every input segment a chain of
    constraint edges.

    Raises :class:`ValidationError` with the report attached when ``raise_on_error`` and
    any check fails.
    """
    pts = _as_points(points)
    segs = _as_segments(segments)
    if pts.shape[0] != tin.n_input or not np.array_equal(tin.vertices[: tin.n_input], pts):
        missing = ValidationReport(
            False,
            0,
            tin.n_triangles,
            0,
            0,
            0,
            0,
            pts.shape[0],
            0,
            0,
            0,
            False,
            ["the TIN's first rows are not the given points"],
        )
        if raise_on_error:
            raise ValidationError(missing.problems[0], report=missing)
        return missing
    out: dict[str, Any] = _core.validate(
        np.ascontiguousarray(tin.vertices, dtype=np.float64),
        np.ascontiguousarray(tin.triangles, dtype=np.int64),
        np.ascontiguousarray(tin.constraint_edges, dtype=np.int64).reshape(-1, 2),
        tin.n_input,
        segs,
        np.ascontiguousarray(tin.duplicate_of, dtype=np.int64),
    )
    report = ValidationReport(**out)
    if raise_on_error and not report.is_valid:
        first = report.problems[0] if report.problems else "validation failed"
        raise ValidationError(
            f"TIN is not a valid conforming Delaunay mesh: {first}", report=report
        )
    return report
