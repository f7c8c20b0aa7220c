"""Gridding a :class:`~tin_refine.survey.SurfaceTin`: elevation, uncertainty and a flag per cell.

The bands come from one pass of the engine's ``grid_tin`` kernel (Rust, threads, float32
outputs written directly, no full-size temporaries); numpy only around it. Reading a
template raster needs rasterio and is imported only then.

Geometry. A north-up grid with GDAL geotransform ``(x0, cell, 0, y_top, 0, -cell)``,
pixel-is-area: cell ``(row j, column i)`` covers ``[x0 + i·cell, x0 + (i+1)·cell] ×
[y_top − (j+1)·cell, y_top − j·cell]`` and its value is the TIN's linear interpolant at the
cell's **centre**. Cells whose centre lies in no water triangle (land holes, outside the
survey boundary or hull) are nodata. A centre exactly on the domain boundary is inside.

Uncertainty (metres, **95 % confidence**, as S-44 states TVU), two bands:

- ``interpolation_uncertainty``: how far a new sounding at the cell centre may lie from
  the surface, from the seabed's structure function fitted on the survey's own soundings
  (:mod:`tin_refine.products.uncertainty`: cross-validated, with a conformal coverage
  factor);
- ``uncertainty``: that combined root-sum-square with the soundings' own uncertainty,
  interpolated linearly between the triangle's corners. Each vertex's own is what the
  input states (:attr:`SurfaceTin.uncertainty`), else the IHO S-44 allowance
  ``TVU(d) = sqrt(a² + (b·d)²)`` of ``order`` at its depth ``d = max(−z, 0)`` (default
  Order 1a: a = 0.5 m, b = 0.013; see :data:`S44_ORDERS`). The allowance is the most a
  survey of that order may err, not an estimate: it is the fallback, and the metadata
  counts the vertices that use it.

Both are NaN (nodata) in extrapolated cells. ``std`` = ``uncertainty / 1.96`` is the 1-σ
standard deviation under a normal assumption, what terrain-relative navigation filters
take.

Flag (``flag`` band, uint8; :data:`FLAG_LEGEND`):

- ``1`` measured-adjacent: a sounding lies in the cell or one of its eight neighbours;
- ``2`` interpolated: any other cell within ``max_distance`` of a sounding;
- ``3`` extrapolated: no sounding within ``max_distance`` (the distance is stated in
  every product's metadata); elevation kept, no uncertainty;
- ``0`` nodata (no water triangle) in this array; GeoTIFF and netCDF store NaN there.

A TIN that marks no vertex as a sounding (one read without its vertex layer) has
vertices of unknown source: every vertex then stands for a sounding in the
model's fit and in the distances, and no cell is flagged 1 (nothing says which vertices
were measured); the model's ``method`` says so.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import kernels
from ..errors import InputError
from ..survey import VERTEX_SOURCES, SurfaceTin
from .uncertainty import InterpolationModel, fit_structure

#: IHO S-44 6th edition (2020) TVU coefficients ``(a metres, b)`` per order.
S44_ORDERS = {
    "exclusive": (0.15, 0.0075),
    "special": (0.25, 0.0075),
    "1a": (0.5, 0.013),
    "1b": (0.5, 0.013),
    "2": (1.0, 0.023),
}

#: Flag values.
FLAG_NODATA, FLAG_MEASURED, FLAG_INTERPOLATED, FLAG_EXTRAPOLATED = 0, 1, 2, 3

#: What the flag values mean, as every product's metadata and the README state it.
FLAG_LEGEND = (
    "flag: 1 measured-adjacent (a sounding in the cell or one of its eight neighbours), "
    "2 interpolated, 3 extrapolated (no sounding within the stated max distance: "
    "elevation kept, no uncertainty); nodata (NaN in GeoTIFF and netCDF) where no water "
    "triangle holds the cell centre"
)

#: ``std = uncertainty / Z95``: the 95 % two-sided normal quantile.
Z95 = 1.959963984540054


@dataclass(frozen=True)
class UncertaintyModel:
    """How the uncertainty bands are made: the S-44 ``order`` whose allowance stands in
    for a vertex without a stated uncertainty, and optionally a given ``interpolation``
    model or ``max_distance`` (default: both fitted on the TIN's soundings)."""

    order: str = "1a"
    interpolation: InterpolationModel | None = None
    max_distance: float | None = None

    def __post_init__(self) -> None:
        if self.order not in S44_ORDERS:
            raise InputError(f"S-44 order must be one of {sorted(S44_ORDERS)}, got {self.order!r}")
        if self.max_distance is not None and not (
            math.isfinite(self.max_distance) and self.max_distance > 0
        ):
            raise InputError(f"max distance must be finite and > 0, got {self.max_distance!r}")

    @property
    def a(self) -> float:
        return S44_ORDERS[self.order][0]

    @property
    def b(self) -> float:
        return S44_ORDERS[self.order][1]

    def tvu(self, depth: np.ndarray) -> np.ndarray:
        """The S-44 allowance at ``depth`` (metres, positive down; drying heights get ``a``)."""
        d = np.maximum(np.asarray(depth, dtype=np.float64), 0.0)
        return np.sqrt(self.a**2 + (self.b * d) ** 2)


@dataclass(frozen=True)
class VertexUncertainty:
    """Each vertex's own 95 % uncertainty (``values``) and how many were stated by the
    input (``stated``) or are the S-44 allowance (``allowance``)."""

    values: np.ndarray
    stated: int
    allowance: int


def vertex_uncertainty(tin: SurfaceTin, model: UncertaintyModel) -> VertexUncertainty:
    """The input's stated uncertainty where there is one, else the S-44 allowance."""
    fallback = model.tvu(-np.asarray(tin.z, dtype=np.float64))
    if tin.uncertainty is None:
        return VertexUncertainty(fallback, 0, tin.n_vertices)
    stated = np.asarray(tin.uncertainty, dtype=np.float64)
    has = np.isfinite(stated) & (stated >= 0)
    return VertexUncertainty(np.where(has, stated, fallback), int(has.sum()), int((~has).sum()))


def describe_uncertainty(
    order: str, interpolation: InterpolationModel, stated: int, allowance: int
) -> str:
    """One paragraph for product metadata: the total, its parts and where they come from."""
    a, b = S44_ORDERS[order]
    return (
        "95% vertical uncertainty = sqrt(U_data^2 + U_interp^2). U_data: each vertex's own, "
        f"linear between a triangle's corners; {stated} vertices with the uncertainty their "
        f"input states, {allowance} with the IHO S-44 order {order} allowance "
        f"sqrt({a}^2 + ({b} d)^2) (a maximum, used where nothing is stated). U_interp: "
        + interpolation.describe()
    )


@dataclass(frozen=True)
class Grid:
    """A gridded surface: ``elevation`` (ny, nx) float32 metres **positive up** (NaN =
    nodata), ``uncertainty`` and ``interpolation_uncertainty`` (ny, nx) float32 metres at
    95 % (NaN = nodata or extrapolated), ``flag`` (ny, nx) uint8 (see the module notes);
    row 0 is the northernmost. The geometry is ``geotransform = (x0, cell, 0, y_top, 0,
    -cell)``, pixel-is-area, in ``crs``."""

    elevation: np.ndarray
    uncertainty: np.ndarray
    flag: np.ndarray
    x0: float
    y_top: float
    cell: float
    crs: str | None
    vertical_datum: str | None = None
    model: UncertaintyModel = field(default_factory=UncertaintyModel)
    interpolation_uncertainty: np.ndarray | None = None
    interpolation: InterpolationModel | None = None
    stated_vertices: int = 0
    allowance_vertices: int = 0
    #: (ny, nx) int32 triangle owning each cell centre (-1 outside), when asked for
    triangle: np.ndarray | None = field(default=None, compare=False, repr=False)
    #: (ny, nx) int32 index into ``contributors`` of the input that gave each cell its
    #: value (that of the owning triangle's corner nearest the cell's centre), -1 nodata;
    #: None when the TIN does not know its contributors.
    contributor: np.ndarray | None = None
    contributors: tuple[str, ...] = ()

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.elevation.shape[0]), int(self.elevation.shape[1]))

    @property
    def nx(self) -> int:
        return self.shape[1]

    @property
    def ny(self) -> int:
        return self.shape[0]

    @property
    def geotransform(self) -> tuple[float, float, float, float, float, float]:
        return (self.x0, self.cell, 0.0, self.y_top, 0.0, -self.cell)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` of the cells' outer edges."""
        return (
            self.x0,
            self.y_top - self.ny * self.cell,
            self.x0 + self.nx * self.cell,
            self.y_top,
        )

    @property
    def depth(self) -> np.ndarray:
        """Depth positive down (``-elevation``), float32, NaN = nodata; a cell at the
        datum is 0, not -0 (which S-102 readers print)."""
        return np.float32(0.0) - self.elevation

    @property
    def std(self) -> np.ndarray:
        """1-σ standard deviation (``uncertainty / 1.96``), float32, NaN = nodata."""
        return (self.uncertainty / np.float32(Z95)).astype(np.float32)

    @property
    def valid(self) -> np.ndarray:
        """Cells with an elevation (extrapolated ones included)."""
        return self.flag != FLAG_NODATA

    @property
    def assessed(self) -> np.ndarray:
        """Cells with an elevation and an uncertainty (not extrapolated)."""
        return self.valid & (self.flag != FLAG_EXTRAPOLATED)

    def describe_uncertainty(self) -> str:
        """The metadata paragraph of :func:`describe_uncertainty` for this grid."""
        if self.interpolation is None:
            return "95% vertical uncertainty: model not recorded"
        return describe_uncertainty(
            self.model.order, self.interpolation, self.stated_vertices, self.allowance_vertices
        )

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """``(x of each column, y of each row)`` as float64, computed exactly as the
        engine does."""
        x = self.x0 + (np.arange(self.nx) + 0.5) * self.cell
        y = self.y_top - (np.arange(self.ny) + 0.5) * self.cell
        return x, y


def interpolation_model(tin: SurfaceTin, model: UncertaintyModel) -> InterpolationModel:
    """``model.interpolation`` or the one fitted on the TIN's soundings (with
    ``model.max_distance`` when given)."""
    if model.interpolation is not None:
        if model.max_distance is None:
            return model.interpolation
        return _with_reach(model.interpolation, model.max_distance)
    data = data_vertices(tin)
    fitted = fit_structure(tin.vertices[data], tin.z[data], max_distance=model.max_distance)
    if soundings_known(tin):
        return fitted
    return dataclasses.replace(
        fitted,
        method=f"{fitted.method}; no vertex is known as a sounding: every vertex of the TIN "
        "stands for one",
    )


def soundings_known(tin: SurfaceTin) -> bool:
    """Whether the TIN says which vertices are soundings (a TIN read without its vertex
    layer, in QGIS say, does not: none is marked)."""
    return bool((np.asarray(tin.source) == VERTEX_SOURCES.index("sounding")).any())


def data_vertices(tin: SurfaceTin) -> np.ndarray:
    """The vertices the uncertainty model is fitted on and distances are measured from:
    the soundings; every vertex when no sounding is known (the surface passes through
    each, and nothing says which were measured)."""
    measured = np.asarray(tin.source) == VERTEX_SOURCES.index("sounding")
    return measured if soundings_known(tin) else np.ones(tin.n_vertices, dtype=bool)


def _with_reach(m: InterpolationModel, reach: float) -> InterpolationModel:
    return InterpolationModel(
        m.nugget, m.scale, m.exponent, m.coverage, reach, m.residuals, m.method
    )


def grid_surface(
    tin: SurfaceTin,
    cell: float | None = None,
    bounds: tuple[float, float, float, float] | None = None,
    template: str | os.PathLike[str] | None = None,
    *,
    model: UncertaintyModel | None = None,
    threads: int = 0,
    triangles: bool = False,
) -> Grid:
    """Grid ``tin`` (see the module notes for geometry, uncertainty and flag).

    Parameters
    ----------
    tin : SurfaceTin
    cell : float, the cell size in CRS units (required unless ``template`` is given)
    bounds : (xmin, ymin, xmax, ymax), optional
        The grid's extent: ``x0 = xmin``, ``y_top = ymax``, enough cells to cover
        ``xmax``/``ymin``. Default: the TIN's extent snapped outward to multiples of
        ``cell`` (so grids of one cell size line up).
    template : path of a GeoTIFF (or any raster GDAL reads), optional
        Take the grid geometry (origin, cell size, shape) from it; it must be north-up
        with square cells and, when both are known, in the TIN's CRS. Needs rasterio.
    model : UncertaintyModel, optional (default: S-44 Order 1a for vertices without a
        stated uncertainty; the interpolation model fitted on the TIN's soundings)
    threads : int, engine worker threads (default: 0, all cores up to 8)
    triangles : bool, also keep the kernel's owner band as ``Grid.triangle`` (the TAN
        products read the planes of those triangles)
    """
    model = model or UncertaintyModel()
    if template is not None:
        if cell is not None or bounds is not None:
            raise InputError("give either a template or cell/bounds, not both")
        x0, y_top, cell, nx, ny = template_geometry(template, tin.crs)
    else:
        x0, y_top, cell, nx, ny = grid_geometry(tin, cell, bounds)
    measured = data_vertices(tin)
    interpolation = interpolation_model(tin, model)
    own = vertex_uncertainty(tin, model)
    with_contributor = getattr(tin, "contributor", None) is not None
    owners = triangles or with_contributor
    raster = kernels.grid_tin(
        tin.vertices,
        tin.triangles,
        tin.z,
        measured,
        x0,
        y_top,
        cell,
        nx,
        ny,
        bands=("uncertainty", "flag", "triangle") if owners else ("uncertainty", "flag"),
        model=interpolation.as_kernel(),
        vertex_uncertainty=own.values,
        threads=threads,
    )
    flag = raster["flag"]
    if not soundings_known(tin):  # no cell is measured-adjacent when no sounding is known
        flag[flag == FLAG_MEASURED] = FLAG_INTERPOLATED
    contributor = None
    if with_contributor:
        contributor = _cell_contributor(tin, raster["triangle"], x0, y_top, cell)
    return Grid(
        elevation=raster["values"],
        uncertainty=raster["uncertainty"],
        flag=flag,
        x0=x0,
        y_top=y_top,
        cell=cell,
        crs=tin.crs,
        vertical_datum=tin.vertical_datum,
        model=model,
        interpolation_uncertainty=raster["interpolation_uncertainty"],
        interpolation=interpolation,
        stated_vertices=own.stated,
        allowance_vertices=own.allowance,
        triangle=raster["triangle"] if triangles else None,
        contributor=contributor,
        contributors=tuple(tin.contributors) if with_contributor else (),
    )


def _cell_contributor(
    tin: SurfaceTin, triangle: np.ndarray, x0: float, y_top: float, cell: float
) -> np.ndarray:
    """The contributor of each cell: that of the owning triangle's corner nearest to the
    cell's centre (the survey whose sounding the cell's value leans on most), -1 outside."""
    out = np.full(triangle.shape, -1, dtype=np.int32)
    rows, cols = np.nonzero(triangle >= 0)
    corners = np.asarray(tin.triangles)[triangle[rows, cols]]
    cx = x0 + (cols + 0.5) * cell
    cy = y_top - (rows + 0.5) * cell
    xy = np.asarray(tin.vertices)[corners]
    d2 = (xy[..., 0] - cx[:, None]) ** 2 + (xy[..., 1] - cy[:, None]) ** 2
    nearest = corners[np.arange(len(corners)), np.argmin(d2, axis=1)]
    out[rows, cols] = np.asarray(tin.contributor)[nearest]
    return out


def check_cell_size(value: Any, name: str = "cell size") -> float:
    """A user's cell size as float, or a one-line InputError naming the parameter
    (``--cell`` on the command line, ``CELL_SIZE`` in QGIS): both front ends' rule."""
    try:
        cell = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not (math.isfinite(cell) and cell > 0):
        raise InputError(f"{name} must be a positive number, got {value!r}")
    return cell


def summary(grid: Grid) -> dict[str, Any]:
    """The report's figures of a grid, as both front ends give them."""
    valid = grid.valid
    elevation = grid.elevation[valid]
    uncertainty = grid.uncertainty[grid.assessed]
    m = grid.interpolation

    def span(a: np.ndarray) -> list[float] | None:
        return [float(a.min()), float(a.max())] if a.size else None

    return {
        "nx": grid.nx,
        "ny": grid.ny,
        "cell": grid.cell,
        "geotransform": list(grid.geotransform),
        "crs": grid.crs,
        "vertical_datum": grid.vertical_datum,
        "cells": grid.nx * grid.ny,
        "valid_cells": int(valid.sum()),
        "measured_adjacent_cells": int((grid.flag == FLAG_MEASURED).sum()),
        "extrapolated_cells": int((grid.flag == FLAG_EXTRAPOLATED).sum()),
        "elevation_range": span(elevation),
        "uncertainty_range": span(uncertainty),
        "uncertainty_median": float(np.median(uncertainty)) if uncertainty.size else None,
        "uncertainty_model": grid.describe_uncertainty(),
        "interpolation_model": None
        if m is None
        else {
            "nugget_m2": m.nugget,
            "scale": m.scale,
            "exponent": m.exponent,
            "coverage_factor": m.coverage,
            "max_distance_m": m.max_distance,
            "method": m.method,
        },
        "vertices_with_stated_uncertainty": grid.stated_vertices,
        "vertices_with_s44_allowance": grid.allowance_vertices,
    }


def _check_cell(cell: float | None) -> float:
    if cell is None:
        raise InputError("a cell size is needed (or a template raster)")
    try:
        value = float(cell)
    except (TypeError, ValueError):
        raise InputError(f"cell size must be a number, got {cell!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"cell size must be finite and > 0, got {cell!r}")
    return value


#: Refuse grids beyond this many cells (2**31: int32 cell counts in some readers, and a
#: typo in --cell should fail fast, not allocate tens of gigabytes).
MAX_CELLS = 2**31


def grid_geometry(
    tin: SurfaceTin, cell: float | None, bounds: tuple[float, float, float, float] | None
) -> tuple[float, float, float, int, int]:
    """``(x0, y_top, cell, nx, ny)`` for a cell size and optional bounds (see
    :func:`grid_surface`)."""
    cell = _check_cell(cell)
    if bounds is None:
        if tin.n_vertices == 0:
            raise InputError("the TIN has no vertices: nothing to grid")
        used = np.zeros(tin.n_vertices, dtype=bool)
        used[np.asarray(tin.triangles).ravel()] = True  # linear, unlike np.unique
        xy = tin.vertices[used] if used.any() else tin.vertices
        xmin, ymin = xy.min(axis=0)
        xmax, ymax = xy.max(axis=0)
        xmin, ymin = math.floor(xmin / cell) * cell, math.floor(ymin / cell) * cell
        xmax, ymax = math.ceil(xmax / cell) * cell, math.ceil(ymax / cell) * cell
    else:
        xmin, ymin, xmax, ymax = (float(b) for b in bounds)
        if not all(map(math.isfinite, (xmin, ymin, xmax, ymax))) or xmin >= xmax or ymin >= ymax:
            raise InputError(f"bounds must be finite (xmin, ymin, xmax, ymax), got {bounds!r}")
    nx = max(1, math.ceil((xmax - xmin) / cell - 1e-9))
    ny = max(1, math.ceil((ymax - ymin) / cell - 1e-9))
    if nx * ny > MAX_CELLS:
        raise InputError(
            f"a {nx} x {ny} grid at cell size {cell:g} is too large "
            f"({nx * ny:.3g} cells > {MAX_CELLS:.3g}); use a larger cell"
        )
    return float(xmin), float(ymax), cell, int(nx), int(ny)


def _same_horizontal(a, b) -> bool:
    """Whether two rasterio CRSs agree once a vertical part (a compound CRS) is set aside."""
    import pyproj

    def horizontal(c):
        parsed = pyproj.CRS.from_wkt(c.to_wkt())
        return parsed.sub_crs_list[0] if parsed.is_compound else parsed

    return horizontal(a).equals(horizontal(b), ignore_axis_order=True)


def template_geometry(
    path: str | os.PathLike[str], crs: str | None
) -> tuple[float, float, float, int, int]:
    """``(x0, y_top, cell, nx, ny)`` of a north-up raster with square cells."""
    import rasterio
    from rasterio.crs import CRS

    try:
        with rasterio.open(path) as src:
            t = src.transform
            width, height, template_crs = src.width, src.height, src.crs
    except rasterio.errors.RasterioIOError as exc:
        raise InputError(f"{path}: cannot read the template raster: {exc}") from None
    if t.b != 0 or t.d != 0 or t.e >= 0 or t.a <= 0:
        raise InputError(f"{path}: the template must be north-up (geotransform {tuple(t)[:6]})")
    if not math.isclose(t.a, -t.e, rel_tol=1e-9):
        raise InputError(f"{path}: the template's cells are not square ({t.a} x {-t.e})")
    if crs and template_crs and not _same_horizontal(CRS.from_user_input(crs), template_crs):
        raise InputError(
            f"{path}: the template's CRS ({template_crs.to_string()}) is not the TIN's ({crs})"
        )
    return float(t.c), float(t.f), float(t.a), int(width), int(height)
