"""Per-cell terrain of a gridded TIN: the depth gradient from the triangles' planes, the
slope, and the map's own 1-σ depth uncertainty.

Every cell takes the plane of the triangle that owns its centre in the DEM (the engine's
``grid_tin`` kernel, same geometry and tie rule as :func:`~tin_refine.products.grid.
grid_surface`), so the gradient is exact and constant over each triangle. Depth is
positive down (``-elevation``): ``gradient_east = ∂depth/∂east``, metres per metre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ... import kernels
from ...survey import SurfaceTin
from ..grid import Z95, Grid


def triangle_gradients(vertices: np.ndarray, triangles: np.ndarray, z: np.ndarray) -> np.ndarray:
    """``(T, 2)`` depth gradient ``(∂d/∂east, ∂d/∂north)`` of each triangle's plane,
    ``d = -z``; NaN for a triangle of zero area."""
    v = np.asarray(vertices, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64)
    z = np.ascontiguousarray(z, dtype=np.float64)
    x, y = np.ascontiguousarray(v[:, 0]), np.ascontiguousarray(v[:, 1])
    a, b, c = t[:, 0], t[:, 1], t[:, 2]
    # Differences first (UTM coordinates are large), in place: on the development VM each
    # fresh array of a million triangles costs more in page faults than the arithmetic.
    first = np.take(x, a)
    e1x = np.take(x, b)
    e1x -= first
    e2x = np.take(x, c)
    e2x -= first
    np.take(y, a, out=first)
    e1y = np.take(y, b)
    e1y -= first
    e2y = np.take(y, c)
    e2y -= first
    np.take(z, a, out=first)
    dz1 = np.take(z, b)
    dz1 -= first
    dz2 = np.take(z, c)
    dz2 -= first
    tmp = first
    det = e1x * e2y
    np.multiply(e1y, e2x, out=tmp)
    det -= tmp
    out = np.empty((len(t), 2))
    with np.errstate(divide="ignore", invalid="ignore"):
        # depth = -z, so the signs turn
        np.multiply(dz2, e1y, out=tmp)
        np.multiply(dz1, e2y, out=e1y)
        np.subtract(tmp, e1y, out=tmp)
        np.divide(tmp, det, out=out[:, 0])
        np.multiply(e2x, dz1, out=tmp)
        np.multiply(e1x, dz2, out=e1y)
        np.subtract(tmp, e1y, out=tmp)
        np.divide(tmp, det, out=out[:, 1])
    out[det == 0] = np.nan
    return out


def owner_triangles(tin: SurfaceTin, grid: Grid, *, threads: int = 0) -> np.ndarray:
    """``(ny, nx)`` int32: the triangle owning each cell centre of ``grid`` (-1 outside),
    by the kernel that gridded it: the grid's own band when it kept it
    (``grid_surface(..., triangles=True)``), else a second pass of the kernel."""
    if grid.triangle is not None:
        return grid.triangle
    raster = kernels.grid_tin(
        tin.vertices,
        tin.triangles,
        tin.z,
        np.zeros(tin.n_vertices, dtype=bool),
        grid.x0,
        grid.y_top,
        grid.cell,
        grid.nx,
        grid.ny,
        bands=("triangle",),
        threads=threads,
    )
    return raster["triangle"]


def cell_gradients(
    tin: SurfaceTin, grid: Grid, *, threads: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """``(gradient_east, gradient_north)``, each ``(ny, nx)`` float64, NaN where no
    triangle owns the cell (or where the DEM is nodata)."""
    owner = owner_triangles(tin, grid, threads=threads)
    per_triangle = triangle_gradients(tin.vertices, tin.triangles, tin.z)
    inside = (owner >= 0) & grid.valid
    east = np.full(grid.shape, np.nan)
    north = np.full(grid.shape, np.nan)
    ids = owner[inside]
    east[inside] = per_triangle[ids, 0]
    north[inside] = per_triangle[ids, 1]
    return east, north


def slope_degrees(gradient_east: np.ndarray, gradient_north: np.ndarray) -> np.ndarray:
    """Slope of the seabed, degrees from horizontal."""
    return np.degrees(np.arctan(np.hypot(gradient_east, gradient_north)))


def map_sigma(grid: Grid) -> np.ndarray:
    """``σ_m``: the 1-σ depth uncertainty of the map at each cell, float64, NaN where the
    DEM is nodata.

    The DEM's uncertainty band is a 95 % figure, so ``σ_m = U95 / 1.96``. This is the one
    place the TAN products read the DEM's uncertainty: when the DEM's uncertainty model
    changes (a separate interpolation band, say), follow it here.
    """
    return np.asarray(grid.uncertainty, dtype=np.float64) / Z95


@dataclass(frozen=True)
class Terrain:
    """What a fix reads from the map, per cell of ``grid``: the depth gradient (float64,
    NaN nodata) and ``σ_m``."""

    grid: Grid
    gradient_east: np.ndarray
    gradient_north: np.ndarray
    sigma_m: np.ndarray

    @property
    def valid(self) -> np.ndarray:
        return self.grid.valid & ~np.isnan(self.gradient_east)


def terrain_of(tin: SurfaceTin, grid: Grid, *, threads: int = 0) -> Terrain:
    """The :class:`Terrain` of ``tin`` on ``grid`` (gridded from it)."""
    east, north = cell_gradients(tin, grid, threads=threads)
    return Terrain(grid=grid, gradient_east=east, gradient_north=north, sigma_m=map_sigma(grid))
