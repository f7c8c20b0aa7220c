"""The figures of the quality report that come from the arrays, before anything is drawn.

The HTML (:mod:`.report`) and the pictures (:mod:`.report_figures`) take what this module
computes: the thin triangles and how many lie on constraints, depth ranges without a
negative zero, extents to the metre, and the quick-look grid of depth, uncertainty and
flag (the same :func:`~tin_refine.products.grid.grid_surface` as the DEM, at picture
resolution). Only numpy and the core: no matplotlib here.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import TinRefineError
from ..survey import SurfaceTin
from .grid import Grid, UncertaintyModel, grid_surface
from .uncertainty import InterpolationModel

#: Longest side, in cells, of the quick-look grid.
QUICKLOOK_PIXELS = 600
#: Smallest angles under this (degrees) make a triangle "thin" in the report.
THIN_DEGREES = 1.0


def plain(value: float) -> float:
    """``value`` with a negative zero made ``0.0`` (a depth of ``-0`` reads as a sign error)."""
    return 0.0 if value == 0 else float(value)


@dataclass(frozen=True)
class ThinTriangles:
    """Triangles whose smallest angle is under :data:`THIN_DEGREES`: how many, and how
    many of them have at least one edge on a constraint (a breakline, coastline, contour,
    land or boundary edge)."""

    count: int
    on_constraint: int
    under_5: int

    def sentence(self) -> str:
        """Why a conforming Delaunay TIN has them, with the counts."""
        if self.count == 0:
            return (
                f"No triangle has an angle under {THIN_DEGREES:g}°. ({self.under_5:,} have one "
                "under 5°.)"
            )
        share = 100.0 * self.on_constraint / self.count
        return (
            f"{self.count:,} triangles have an angle under {THIN_DEGREES:g}° (and "
            f"{self.under_5:,} under 5°); {self.on_constraint:,} of them ({share:.0f} %) have an "
            "edge on a constraint. A conforming Delaunay TIN keeps every sounding where it "
            "was measured and adds points only on the constraint lines, until each "
            "constraint segment is an edge of the Delaunay triangulation; it adds none to "
            "improve angles, since a point off the lines would carry an invented depth. "
            "Where a line's vertices (a coastline's digitised points, the Steiner points "
            "that split a segment) lie close together and nearly in a row, the triangle "
            "joining two neighbours on the line to a sounding farther off is thin. Thin "
            "triangles do not bias the surface: linear interpolation on them is still "
            "exact at their corners and along the line."
        )


def thin_triangles(tin: SurfaceTin, angles: np.ndarray) -> ThinTriangles:
    """:class:`ThinTriangles` of ``tin`` from its smallest angles (degrees, one per
    triangle)."""
    thin = np.flatnonzero(angles < THIN_DEGREES)
    under_5 = int((angles < 5.0).sum())
    if thin.size == 0 or len(tin.constraint_edges) == 0:
        return ThinTriangles(int(thin.size), 0, under_5)
    n = np.int64(tin.n_vertices)
    c = np.sort(np.asarray(tin.constraint_edges, dtype=np.int64), axis=1)
    keys = np.unique(c[:, 0] * n + c[:, 1])
    tri = np.asarray(tin.triangles, dtype=np.int64)[thin]
    on = np.zeros(len(thin), dtype=bool)
    for a, b in ((0, 1), (1, 2), (2, 0)):
        e = np.sort(tri[:, [a, b]], axis=1)
        on |= np.isin(e[:, 0] * n + e[:, 1], keys)
    return ThinTriangles(int(thin.size), int(on.sum()), under_5)


def metres_per_unit(crs: str | None) -> float | None:
    """Metres per unit of the working CRS's axes; ``None`` for a geographic CRS (degrees
    have no one length). Without pyproj, or no CRS: metres assumed."""
    if not crs:
        return 1.0
    try:
        import pyproj

        parsed = pyproj.CRS.from_user_input(crs)
    except Exception:  # noqa: BLE001 - an unreadable CRS: the report still shows metres
        return 1.0
    if parsed.is_compound:
        parsed = parsed.sub_crs_list[0]
    if parsed.is_geographic:
        return None
    axes = parsed.axis_info
    return float(axes[0].unit_conversion_factor) if axes else 1.0


def nice_length(span: float) -> float:
    """A round length (1, 2 or 5 × 10^k) of at most a quarter of ``span``."""
    target = max(span, 1e-9) / 4.0
    power = 10.0 ** math.floor(math.log10(target))
    for step in (5.0, 2.0, 1.0):
        if step * power <= target:
            return step * power
    return power


def length_text(metres: float) -> str:
    return f"{metres / 1000:g} km" if metres >= 1000 else f"{metres:g} m"


def extent_text(lo: np.ndarray, hi: np.ndarray) -> str:
    """The working-CRS extent to the metre."""
    return (
        f"{lo[0]:.0f} … {hi[0]:.0f}, {lo[1]:.0f} … {hi[1]:.0f} "
        f"({hi[0] - lo[0]:.0f} × {hi[1] - lo[1]:.0f})"
    )


def degrees_text(value: float) -> str:
    """Degrees to 6 decimals (0.11 m of latitude), trailing zeros dropped."""
    text = f"{plain(round(float(value), 6)):.6f}".rstrip("0").rstrip(".")
    return "0" if text in ("", "-0") else text


def given_model(summary: dict, model: UncertaintyModel) -> UncertaintyModel:
    """``model`` with the interpolation model the build's DEM fitted (``summary["dem"]``),
    so the quick look shows the DEM's uncertainty without fitting it again."""
    figures = (summary.get("dem") or {}).get("interpolation_model")
    if model.interpolation is not None or not figures:
        return model
    try:
        fitted = InterpolationModel(
            nugget=float(figures["nugget_m2"]),
            scale=float(figures["scale"]),
            exponent=float(figures["exponent"]),
            coverage=float(figures["coverage_factor"]),
            max_distance=float(figures["max_distance_m"]),
            method=str(figures.get("method", "the DEM's")),
        )
    except (KeyError, TypeError, ValueError, TinRefineError):
        return model
    return dataclasses.replace(model, interpolation=fitted, max_distance=None)


def quicklook_grid(
    tin: SurfaceTin, summary: dict, model: UncertaintyModel | None = None
) -> tuple[Grid | None, str]:
    """The quick-look grid (longest side :data:`QUICKLOOK_PIXELS` cells) with its
    uncertainty and flag, or ``None`` and why not."""
    if tin.n_triangles == 0:
        return None, "The TIN has no triangles: nothing to draw."
    used = np.zeros(tin.n_vertices, dtype=bool)
    used[np.asarray(tin.triangles).ravel()] = True
    xy = tin.vertices[used]
    span = float(np.max(xy.max(axis=0) - xy.min(axis=0)))
    if not span > 0:
        return None, "The TIN has no extent: nothing to draw."
    model = given_model(summary, model or UncertaintyModel())
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    cell = span / QUICKLOOK_PIXELS
    try:
        grid = grid_surface(tin, cell, bounds=(lo[0], lo[1], hi[0], hi[1]), model=model)
    except TinRefineError as exc:
        return None, f"No quick look of the uncertainty: {exc}"
    return grid, ""


def uncertainty_figures(grid: Grid) -> dict[str, Any]:
    """Median, 95th percentile and maximum of the uncertainty over the assessed cells,
    and the cell counts by flag."""
    u = grid.uncertainty[grid.assessed].astype(np.float64)
    out: dict[str, Any] = {"assessed_cells": int(u.size)}
    if u.size:
        out |= {
            "median": float(np.median(u)),
            "p95": float(np.percentile(u, 95)),
            "max": float(u.max()),
        }
    return out
