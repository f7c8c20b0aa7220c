"""Terrains for the TAN validation (``tan_validation.py``): gridded depths turned into a
TIN, and that TIN's exact linear interpolant and gradient, fast, for the filter.

A :class:`GridTerrain` holds depths at the nodes of a regular grid (``z[j, i]`` at
``x0 + i d``, ``y0 + j d``; rows northward; NaN = no data). Its TIN splits every grid
square along the diagonal from its south-west to its north-east corner (a square with
three valid corners keeps the one triangle they make), so the TIN the products see
(:meth:`surface_tin`, through the project's own gridding and planes) and the function the
filter evaluates (:meth:`depth`, :meth:`gradient`) are the same surface.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tin_refine.survey import VERTEX_SOURCES, SurfaceTin


@dataclass(frozen=True)
class GridTerrain:
    name: str
    z: np.ndarray  # (ny, nx) depth positive down, rows northward, NaN = none
    x0: float
    y0: float
    d: float
    crs: str

    def surface_tin(self) -> SurfaceTin:
        valid = ~np.isnan(self.z)
        ids = np.full(self.z.shape, -1, dtype=np.int64)
        ids[valid] = np.arange(int(valid.sum()))
        jj, ii = np.nonzero(valid)
        xy = np.column_stack([self.x0 + ii * self.d, self.y0 + jj * self.d])
        sw, se = ids[:-1, :-1], ids[:-1, 1:]
        nw, ne = ids[1:, :-1], ids[1:, 1:]
        lower = np.stack([sw, se, ne], axis=-1).reshape(-1, 3)  # counter-clockwise
        upper = np.stack([sw, ne, nw], axis=-1).reshape(-1, 3)
        tri = np.concatenate([lower, upper])
        tri = tri[(tri >= 0).all(axis=1)]
        return SurfaceTin(
            vertices=xy,
            z=-self.z[valid].astype(np.float64),
            source=np.full(len(xy), VERTEX_SOURCES.index("sounding"), dtype=np.uint8),
            triangles=tri,
            constraint_edges=np.empty((0, 2), dtype=np.int64),
            constraint_kind=np.empty(0, dtype=np.uint8),
            crs=self.crs,
        )

    def _locate(self, xy: np.ndarray):
        u = (xy[..., 0] - self.x0) / self.d
        v = (xy[..., 1] - self.y0) / self.d
        i = np.floor(u).astype(np.int64)
        j = np.floor(v).astype(np.int64)
        ny, nx = self.z.shape
        inside = (i >= 0) & (i < nx - 1) & (j >= 0) & (j < ny - 1)
        i, j = np.where(inside, i, 0), np.where(inside, j, 0)
        fu, fv = u - i, v - j
        z = self.z
        z00, z10, z01, z11 = z[j, i], z[j, i + 1], z[j + 1, i], z[j + 1, i + 1]
        lower = fv <= fu  # the south-east triangle (sw, se, ne)
        return inside, fu, fv, z00, z10, z01, z11, lower

    def depth(self, xy: np.ndarray) -> np.ndarray:
        """The TIN's depth at points ``(..., 2)``; NaN off the TIN."""
        inside, fu, fv, z00, z10, z01, z11, lower = self._locate(xy)
        h = np.where(
            lower,
            z00 + fu * (z10 - z00) + fv * (z11 - z10),
            z00 + fv * (z01 - z00) + fu * (z11 - z01),
        )
        return np.where(inside, h, np.nan)

    def gradient(self, xy: np.ndarray) -> np.ndarray:
        """The depth gradient ``(..., 2)`` (east, north) of the triangle at each point."""
        inside, _, _, z00, z10, z01, z11, lower = self._locate(xy)
        gx = np.where(lower, z10 - z00, z11 - z01) / self.d
        gy = np.where(lower, z11 - z10, z01 - z00) / self.d
        out = np.stack([gx, gy], axis=-1)
        out[~inside] = np.nan
        return out


def synthetic(kind: str, n: int = 401, d: float = 5.0) -> GridTerrain:
    """``flat`` (100 m), ``ridge`` (a 20 m Gaussian ridge, 150 m wide, its axis at 30°
    from north, the same all along), ``seamount`` (80 m high, 300 m wide, on 200 m) or
    ``hummocks`` (300 random Gaussian mounds and hollows, 20–60 m wide, 2–8 m high, on
    100 m; fixed seed)."""
    c = np.arange(n) * d
    x, y = np.meshgrid(c - c.mean(), c - c.mean())
    if kind == "flat":
        z = np.full(x.shape, 100.0)
    elif kind == "ridge":
        axis = np.radians(30.0)
        across = x * np.cos(axis) - y * np.sin(axis)
        z = 100.0 - 20.0 * np.exp(-0.5 * (across / 150.0) ** 2)
    elif kind == "seamount":
        z = 200.0 - 80.0 * np.exp(-0.5 * (x * x + y * y) / 300.0**2)
    elif kind == "hummocks":
        rng = np.random.default_rng(1999)
        z = np.full(x.shape, 100.0)
        half = c.mean()
        for _ in range(300):
            cx, cy = rng.uniform(-half, half, 2)
            width, height = rng.uniform(20.0, 60.0), rng.uniform(2.0, 8.0) * rng.choice([-1, 1])
            z -= height * np.exp(-0.5 * ((x - cx) ** 2 + (y - cy) ** 2) / width**2)
    else:
        raise ValueError(kind)
    return GridTerrain(kind, z, 500_000.0, 5_000_000.0, d, "EPSG:32618")


def from_bag(
    name: str, path: Path, crs: str, window: tuple[int, int, int, int] | None = None
) -> GridTerrain:
    """A BAG's elevation grid (GDAL's BAG driver through rasterio) as depths, in ``crs``
    (its horizontal CRS); ``window`` ``(row, col, rows, cols)`` cuts it (rows from the
    top, as the file stores them)."""
    import rasterio
    from rasterio.windows import Window

    with rasterio.open(path) as src:
        win = Window(window[1], window[0], window[3], window[2]) if window else None
        e = src.read(1, window=win).astype(np.float64)
        t = src.window_transform(win) if win else src.transform
        nodata = src.nodata
    e[e == nodata] = np.nan
    d = float(t.a)
    rows = e.shape[0]
    # node (row r from the top, col c) sits at the cell centre: x0 + (c + 0.5) d, ...
    x0 = float(t.c) + 0.5 * d
    y0 = float(t.f) - (rows - 0.5) * d
    return GridTerrain(name, -e[::-1].copy(), x0, y0, d, crs)
