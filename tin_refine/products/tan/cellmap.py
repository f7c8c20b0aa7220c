"""The per-cell terrain-aided navigation map of a TIN (``tin-refine tan -o TAN.tif``).

For every cell of the DEM's grid: the depth gradient from the TIN's planes and the slope;
the roughness in a ``window × window`` square; and the Fisher information, bounds and
suitability class of a fix made while the vehicle runs ``window`` metres along
``heading`` through the cell, with the depths its sensor gathers on the way (see
:mod:`.sensors` and :mod:`.information`). Numpy and the engine only: the QGIS plugin
calls this inside QGIS's Python.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ...errors import InputError
from ...survey import SurfaceTin
from ..grid import Grid, UncertaintyModel, grid_surface
from . import information as info
from .roughness import relief, roughness
from .sensors import Sensor, fix_footprints
from .terrain import Terrain, slope_degrees, terrain_of
from .windows import CellPattern, WindowSums, complete

#: The bands of a TAN map, in file order: (name, unit, description).
BANDS = (
    ("depth_gradient_east", "m/m", "d(depth)/d(east) of the TIN's plane at the cell centre"),
    ("depth_gradient_north", "m/m", "d(depth)/d(north) of the TIN's plane at the cell centre"),
    ("slope_deg", "degree", "seabed slope from horizontal"),
    ("roughness_m", "metre", "std of depth about the window's least-squares plane"),
    ("relief_m", "metre", "std of the depths a fix reads"),
    ("fisher_ee", "m-2", "Fisher information of a fix, east-east"),
    ("fisher_en", "m-2", "Fisher information of a fix, east-north"),
    ("fisher_nn", "m-2", "Fisher information of a fix, north-north"),
    ("position_bound_m", "metre", "Cramer-Rao bound sqrt(trace(J^-1)) of a fix (inf: none)"),
    ("worst_axis_m", "metre", "sqrt of the largest eigenvalue of J^-1 (inf: none)"),
    ("worst_axis_azimuth_deg", "degree", "direction of the worst axis, clockwise from grid north"),
    ("suitability", "", "class: 0 none, 1 poor, 2 fair, 3 good"),
    ("noise_sigma_m", "metre", "RMS over the fix of sqrt(sigma_s^2/n + sigma_m^2)"),
    ("map_sigma_m", "metre", "1-sigma map uncertainty used (95% uncertainty / 1.96)"),
)
BAND_NAMES = tuple(name for name, _, _ in BANDS)


@dataclass(frozen=True)
class TanOptions:
    """How a fix is made: over ``window`` metres (the fix's track length and the side of
    the roughness square), along ``heading`` (degrees clockwise from grid north), with
    ``sensor``; classes by ``thresholds``."""

    window: float = 100.0
    heading: float = 0.0
    sensor: Sensor = field(default_factory=Sensor)
    thresholds: info.Thresholds = field(default_factory=info.Thresholds)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.window) and self.window > 0):
            raise InputError(f"the window must be finite and > 0 metres, got {self.window!r}")
        if not math.isfinite(self.heading):
            raise InputError(
                f"the heading must be a finite number of degrees, got {self.heading!r}"
            )


@dataclass(frozen=True)
class TanMap:
    """A TAN map on ``grid`` (the DEM it was computed from): ``bands`` by name
    (:data:`BANDS`, each ``(ny, nx)`` float32, NaN nodata)."""

    terrain: Terrain
    grid: Grid
    bands: dict[str, np.ndarray]
    options: TanOptions
    window_cells: int
    fix_cells: int
    fix_footprints: int

    @property
    def window_m(self) -> float:
        """The roughness square's side as gridded (an odd number of cells)."""
        return self.window_cells * self.grid.cell

    def summary(self) -> dict:
        """Figures for the JSON summary."""
        cls = self.bands["suitability"]
        bound = self.bands["position_bound_m"]
        finite = bound[np.isfinite(bound)]
        counts = {
            name: int(np.count_nonzero(cls == code)) for code, name in enumerate(info.CLASSES)
        }
        return {
            "nx": self.grid.nx,
            "ny": self.grid.ny,
            "cell": self.grid.cell,
            "geotransform": list(self.grid.geotransform),
            "crs": self.grid.crs,
            "window_m": self.window_m,
            "window_cells": self.window_cells,
            "heading_deg": self.options.heading,
            "sensor": self.options.sensor.describe(),
            "fix_cells": self.fix_cells,
            "fix_footprints": self.fix_footprints,
            "thresholds": self.options.thresholds.describe(),
            "cells_with_data": int(np.count_nonzero(self.grid.valid)),
            "cells_with_bound": int(np.count_nonzero(~np.isnan(bound))),
            "class_cells": counts,
            "position_bound_median_m": float(np.median(finite)) if finite.size else None,
        }


def tan_map(
    tin: SurfaceTin,
    cell: float | None = None,
    *,
    bounds: tuple[float, float, float, float] | None = None,
    options: TanOptions | None = None,
    model: UncertaintyModel | None = None,
    grid: Grid | None = None,
    threads: int = 0,
) -> TanMap:
    """The TAN map of ``tin`` (see the module notes).

    ``cell`` defaults to the sensor's resolution (:meth:`Sensor.resolution`); ``bounds``
    and ``model`` are those of :func:`~tin_refine.products.grid.grid_surface`, which
    grids the DEM the map lies on; or give that ``grid`` itself (made from ``tin``).
    """
    options = options or TanOptions()
    if grid is None:
        cell = options.sensor.resolution() if cell is None else cell
        grid = grid_surface(tin, cell, bounds=bounds, model=model, threads=threads, triangles=True)
    terrain = terrain_of(tin, grid, threads=threads)
    return map_of_terrain(terrain, options)


def map_of_terrain(terrain: Terrain, options: TanOptions) -> TanMap:
    """The TAN map of a :class:`~.terrain.Terrain` (what :func:`tan_map` computes after
    gridding)."""
    grid, cell, valid = terrain.grid, terrain.grid.cell, terrain.valid
    east, north, sigma_m = terrain.gradient_east, terrain.gradient_north, terrain.sigma_m
    # the odd number of cells nearest to the window
    half = max(1, math.floor((options.window / cell - 1.0) / 2.0 + 0.5))
    offsets, steps = fix_footprints(options.sensor, options.window, options.heading, cell)
    pattern = CellPattern.from_footprints(offsets, steps, cell)
    sums = WindowSums(grid.shape)
    weight = info.measurement_weight(options.sensor.sigma, sigma_m, pattern.mean_count)
    fix_ok = complete(~valid, pattern, sums)
    fisher = []
    term = np.empty(grid.shape)
    for a, b in ((east, east), (east, north), (north, north)):
        np.multiply(a, b, out=term)
        term *= weight
        term[~valid] = 0.0
        j = sums(term, pattern)
        j[~fix_ok] = np.nan
        fisher.append(j)
    del term, weight
    b = info.bounds(*fisher)
    spread = relief(grid.depth, valid, pattern, sums, ok=fix_ok)
    noise = np.where(valid, np.square(sigma_m), 0.0)
    noise = sums(noise, pattern, out=noise)
    noise /= pattern.cells
    noise += options.sensor.sigma**2 / pattern.mean_count
    np.sqrt(noise, out=noise)
    noise[~fix_ok] = np.nan
    square = CellPattern.square(half)
    same = sorted(zip(square.dj, square.di)) == sorted(zip(pattern.dj, pattern.di))
    square_ok = fix_ok if same else None  # the default multibeam fix reads the square
    bands = {
        "depth_gradient_east": east,
        "depth_gradient_north": north,
        "slope_deg": slope_degrees(east, north),
        "roughness_m": roughness(grid.depth, valid, half, sums, ok=square_ok),
        "relief_m": spread,
        "fisher_ee": fisher[0],
        "fisher_en": fisher[1],
        "fisher_nn": fisher[2],
        "position_bound_m": b.position,
        "worst_axis_m": b.worst,
        "worst_axis_azimuth_deg": b.azimuth,
        "suitability": info.classify(b.position, options.thresholds, spread / noise),
        "noise_sigma_m": noise,
        "map_sigma_m": sigma_m,
    }
    bands = {name: np.ascontiguousarray(bands[name], dtype=np.float32) for name in BAND_NAMES}
    return TanMap(
        terrain=terrain,
        grid=grid,
        bands=bands,
        options=options,
        window_cells=2 * half + 1,
        fix_cells=pattern.cells,
        fix_footprints=pattern.footprints,
    )
