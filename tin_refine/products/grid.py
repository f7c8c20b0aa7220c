"""Gridding a :class:`~tin_refine.survey.SurfaceTin`: elevation, uncertainty and a flag per cell.

The three bands come from one pass of the engine's ``grid_tin`` kernel (Rust, threads,
float32 outputs written directly: about 9 bytes per cell and no full-size temporaries);
numpy only around it. Reading a template raster needs rasterio and is imported only then.

Geometry. A north-up grid with GDAL geotransform ``(x0, cell, 0, y_top, 0, -cell)``,
pixel-is-area: cell ``(row j, column i)`` covers ``[x0 + i·cell, x0 + (i+1)·cell] ×
[y_top − (j+1)·cell, y_top − j·cell]`` and its value is the TIN's linear interpolant at the
cell's **centre**. Cells whose centre lies in no water triangle (land holes, outside the
survey boundary or hull) are nodata. A centre exactly on the domain boundary is inside.

Uncertainty model (``uncertainty`` band, metres, **95 % confidence**, as S-44 states TVU)::

    U = sqrt( TVU(d)² + I² )
    TVU(d) = sqrt( a² + (b·d)² )                  IHO S-44 (6th ed.) total vertical uncertainty
    I      = α · ρ · min(1, r / L)  +  β · r       interpolation term

where ``d`` is the depth at the cell (``max(−elevation, 0)``, so drying heights get ``a``),
``a``, ``b`` the S-44 coefficients of the survey order (default Order 1a: a = 0.5 m,
b = 0.013; see :data:`S44_ORDERS`), ``r`` the distance from the cell centre to the nearest
measured sounding among the corners of its triangle (a triangle with none — a sliver
between coastline and breakline vertices — uses the soundings across its edges; with none
there either, ``r = L``), ``ρ`` the triangle's depth range (highest minus lowest corner),
``L`` its longest edge, ``α = 0.5`` and ``β = 0.01`` (m per m). The kernel evaluates it in
float32 on the float32 elevation, in the order written (``ρ`` and ``L`` from float64
differences, rounded once).

Why this shape. At a sounding the grid is the measurement, so its uncertainty is the
survey's own: TVU at that depth (S-44's allowance for the order; a survey's own TPU, if
known, is smaller, so this is conservative). Away from it, linear interpolation errs by
how much the seabed departs from the triangle's plane: bounded by the triangle's depth
range for a seabed that does not overshoot its corners, and reaching about half of it at
the point farthest from any sounding — hence ``α·ρ·r/L``. Relief that no sounding saw at
all grows with the distance to the nearest measurement — the ``β·r`` term, 1 cm per metre
(10 m from a sounding: +0.1 m), a deliberately plain prior that the accuracy benchmark can
calibrate. The two are added linearly (they are not independent) and combined with TVU
root-sum-square (they are). ``std`` = ``U / 1.96`` is the 1-σ standard deviation under a
normal assumption, what terrain-relative navigation filters take.

Flag (``flag`` band, uint8):

- ``1`` measured-adjacent: a sounding lies in the cell (its square, west/north edges
  included), or the nearest sounding of the cell's triangle (as for ``r`` above) is within
  one cell size of the cell centre (``r ≤ cell``);
- ``2`` interpolated: any other cell with a value;
- ``0`` nodata.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from .. import kernels
from ..errors import InputError
from ..survey import VERTEX_SOURCES, SurfaceTin

#: IHO S-44 6th edition (2020) TVU coefficients ``(a metres, b)`` per order.
S44_ORDERS = {
    "exclusive": (0.15, 0.0075),
    "special": (0.25, 0.0075),
    "1a": (0.5, 0.013),
    "1b": (0.5, 0.013),
    "2": (1.0, 0.023),
}

#: Flag values.
FLAG_NODATA, FLAG_MEASURED, FLAG_INTERPOLATED = 0, 1, 2

#: ``std = uncertainty / Z95``: the 95 % two-sided normal quantile.
Z95 = 1.959963984540054


@dataclass(frozen=True)
class UncertaintyModel:
    """Parameters of the uncertainty model of the module notes (defaults: S-44 Order 1a,
    ``alpha = 0.5``, ``beta = 0.01``)."""

    order: str = "1a"
    alpha: float = 0.5
    beta: float = 0.01

    def __post_init__(self) -> None:
        if self.order not in S44_ORDERS:
            raise InputError(f"S-44 order must be one of {sorted(S44_ORDERS)}, got {self.order!r}")
        for name in ("alpha", "beta"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"{name} must be finite and >= 0, got {value!r}")

    @property
    def a(self) -> float:
        return S44_ORDERS[self.order][0]

    @property
    def b(self) -> float:
        return S44_ORDERS[self.order][1]

    def describe(self) -> str:
        """One line for product metadata."""
        return (
            f"95% TVU: sqrt(TVU(d)^2 + I^2), TVU(d) = sqrt({self.a}^2 + ({self.b} d)^2) "
            f"(IHO S-44 order {self.order}), I = {self.alpha} * depth_range * min(1, r/L) "
            f"+ {self.beta} * r, r = distance to the nearest sounding of the cell's triangle, "
            "L = its longest edge"
        )


@dataclass(frozen=True)
class Grid:
    """A gridded surface: ``elevation`` (ny, nx) float32 metres **positive up** (NaN =
    nodata), ``uncertainty`` (ny, nx) float32 metres at 95 % (NaN = nodata), ``flag``
    (ny, nx) uint8 (see the module notes); row 0 is the northernmost. The geometry is
    ``geotransform = (x0, cell, 0, y_top, 0, -cell)``, pixel-is-area, in ``crs``."""

    elevation: np.ndarray
    uncertainty: np.ndarray
    flag: np.ndarray
    x0: float
    y_top: float
    cell: float
    crs: str | None
    vertical_datum: str | None = None
    model: UncertaintyModel = field(default_factory=UncertaintyModel)
    #: (ny, nx) int32 triangle owning each cell centre (-1 outside), when asked for
    triangle: np.ndarray | None = field(default=None, compare=False, repr=False)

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
        """Depth positive down (``-elevation``), float32, NaN = nodata."""
        return -self.elevation

    @property
    def std(self) -> np.ndarray:
        """1-σ standard deviation (``uncertainty / 1.96``), float32, NaN = nodata."""
        return (self.uncertainty / np.float32(Z95)).astype(np.float32)

    @property
    def valid(self) -> np.ndarray:
        return self.flag != FLAG_NODATA

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """``(x of each column, y of each row)`` as float64, computed exactly as the
        engine does."""
        x = self.x0 + (np.arange(self.nx) + 0.5) * self.cell
        y = self.y_top - (np.arange(self.ny) + 0.5) * self.cell
        return x, y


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
    model : UncertaintyModel, optional (default: S-44 Order 1a)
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
    measured = np.asarray(tin.source) == VERTEX_SOURCES.index("sounding")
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
        bands=("uncertainty", "flag", "triangle") if triangles else ("uncertainty", "flag"),
        model=(model.a, model.b, model.alpha, model.beta),
        threads=threads,
    )
    return Grid(
        elevation=raster["values"],
        uncertainty=raster["uncertainty"],
        flag=raster["flag"],
        x0=x0,
        y_top=y_top,
        cell=cell,
        crs=tin.crs,
        vertical_datum=tin.vertical_datum,
        model=model,
        triangle=raster.get("triangle"),
    )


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
    if crs and template_crs and CRS.from_user_input(crs) != template_crs:
        raise InputError(
            f"{path}: the template's CRS ({template_crs.to_string()}) is not the TIN's ({crs})"
        )
    return float(t.c), float(t.f), float(t.a), int(width), int(height)
