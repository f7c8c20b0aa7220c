"""A gridded surface (DEM) of a TIN, written as a Cloud-Optimized GeoTIFF through QGIS's
own GDAL.

Gridding is the core's ``tin_refine.products.grid.grid_surface`` (numpy and the engine's
``grid_tin``; its only rasterio use, reading a template, is not called here: a template's
geometry is read with QGIS's GDAL instead). The file is what the command line's
``tin-refine grid`` writes for ``.tif`` (``tin_refine/products/rasters.py``, there with
rasterio): a COG (512 x 512 tiles, DEFLATE with the predictor, nearest-neighbour
overviews) of the float32 bands ``elevation`` (metres, positive up), ``uncertainty``
(metres, 95 %), ``flag`` (1 measured-adjacent, 2 interpolated, 3 extrapolated),
``interpolation_uncertainty`` (metres, 95 %) and, for a TIN whose vertices layer names
their inputs, ``contributor`` (the input each cell leans on, numbered as in the
``CONTRIBUTORS`` tag, its names in a GDAL raster attribute table in ``.tif.aux.xml``),
NaN nodata in every band, ``AREA_OR_POINT=Area`` and the same dataset tags
(``Z_POSITIVE``, ``VERTICAL_DATUM``, ``VERTICAL_UNITS``, the uncertainty model, the flag
values). Bands, tags and table are the command line's own functions
(``rasters.band_arrays``, ``band_names``, ``contributor_tags``, ``contributor_table_xml``;
that module pulls in rasterio, h5py and pyproj only inside its writers). Written under
the command line's output rule (``tin_refine.io.atomic``), so a failure leaves nothing
behind. One difference: the command line's CRS is compound (the height CRS
of the vertical datum, through pyproj, which is not imported inside QGIS); here the datum
is the ``VERTICAL_DATUM`` tag.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from tin_refine.errors import InputError, OutputError
from tin_refine.products.grid import (
    Grid,
    UncertaintyModel,
    check_cell_size,
)
from tin_refine.products.grid import summary as grid_summary

#: Creation options of the command line's Cloud-Optimized GeoTIFF (``rasters.write_cog``,
#: what ``tin-refine grid`` writes for ``.tif``).
COG_OPTIONS = (
    "COMPRESS=DEFLATE",
    "PREDICTOR=YES",
    "BLOCKSIZE=512",
    "OVERVIEW_RESAMPLING=NEAREST",
    "BIGTIFF=IF_SAFER",
)
EXTENSIONS = (".tif", ".tiff")


def check_cell(value, name: str = "CELL_SIZE") -> float:
    """A cell size as float, or :class:`InputError` in one line (the command line's rule
    for ``--cell``, one function: ``tin_refine.products.grid.check_cell_size``)."""
    return check_cell_size(value, name)


def check_destination(path: str, name: str = "OUTPUT_DEM") -> None:
    """Refuse a DEM destination this writer cannot make, before any work."""
    suffix = Path(path).suffix.lower()
    if suffix not in EXTENSIONS:
        raise OutputError(f"{path}: {name} is written as GeoTIFF; use a .tif file name")
    if not Path(path).parent.is_dir():
        raise OutputError(f"{path}: directory {Path(path).parent} does not exist")


def template_geometry(layer, tin_crs) -> tuple[float, float, float, int, int]:
    """``(x0, y_top, cell, nx, ny)`` of a north-up raster layer with square cells, read
    with QGIS's GDAL (the rules of ``grid.template_geometry``)."""
    from osgeo import gdal

    path = layer.source()
    gdal.PushErrorHandler("CPLQuietErrorHandler")
    try:
        ds = gdal.Open(path)
        if ds is None:
            raise InputError(f"{path}: cannot read the template raster: {gdal.GetLastErrorMsg()}")
        t = ds.GetGeoTransform()
        width, height = ds.RasterXSize, ds.RasterYSize
        ds = None
    finally:
        gdal.PopErrorHandler()
    if t[2] != 0 or t[4] != 0 or t[5] >= 0 or t[1] <= 0:
        raise InputError(f"{path}: the template must be north-up (geotransform {tuple(t)})")
    if not math.isclose(t[1], -t[5], rel_tol=1e-9):
        raise InputError(f"{path}: the template's cells are not square ({t[1]} x {-t[5]})")
    crs = layer.crs()
    if crs.isValid() and tin_crs is not None and tin_crs.isValid() and crs != tin_crs:
        raise InputError(
            f"{path}: the template's CRS ({crs.authid() or crs.description()}) is not the "
            f"TIN's ({tin_crs.authid() or tin_crs.description()})"
        )
    return float(t[0]), float(t[3]), float(t[1]), int(width), int(height)


def grid(
    tin,
    cell: float | None = None,
    bounds: tuple[float, float, float, float] | None = None,
    template: tuple[float, float, float, int, int] | None = None,
    order: str = "1a",
    triangles: bool = False,
) -> Grid:
    """Grid ``tin`` with ``grid_surface``: by cell size (and optional bounds), or on a
    template's geometry ``(x0, y_top, cell, nx, ny)``; ``triangles`` keeps the owner band
    (``Grid.triangle``)."""
    from tin_refine.products.grid import grid_surface

    model = UncertaintyModel(order=order)
    if template is None:
        return grid_surface(tin, cell, bounds=bounds, model=model, triangles=triangles)
    x0, y_top, cell, nx, ny = template
    # The same grid by its bounds; a cell is computed from the origin and its own index
    # alone, so an extra column or row from rounding is cut off without changing any cell.
    out = grid_surface(
        tin,
        cell,
        bounds=(x0, y_top - ny * cell, x0 + nx * cell, y_top),
        model=model,
        triangles=triangles,
    )
    if out.nx < nx or out.ny < ny:
        raise InputError(f"the template's grid ({nx} x {ny}) could not be reproduced")
    if (out.nx, out.ny) == (nx, ny):
        return out
    return dataclasses.replace(
        out,
        elevation=np.ascontiguousarray(out.elevation[:ny, :nx]),
        uncertainty=np.ascontiguousarray(out.uncertainty[:ny, :nx]),
        flag=np.ascontiguousarray(out.flag[:ny, :nx]),
        interpolation_uncertainty=np.ascontiguousarray(out.interpolation_uncertainty[:ny, :nx]),
        triangle=None if out.triangle is None else np.ascontiguousarray(out.triangle[:ny, :nx]),
        contributor=None
        if out.contributor is None
        else np.ascontiguousarray(out.contributor[:ny, :nx]),
    )


def summary(g: Grid) -> dict:
    """The command line's grid figures (``tin_refine.products.grid.summary``); its notes
    are about BAG and S-102 metadata, which this GeoTIFF writer never needs."""
    return {**grid_summary(g), "notes": []}


def write_geotiff(g: Grid, path: str, crs_wkt: str | None = None) -> list[str]:
    """The Cloud-Optimized GeoTIFF of ``g`` at ``path`` (replaced if it exists) under the
    command line's output rule (``tin_refine.io.atomic``: a temporary beside the target,
    read back, renamed); the files written (with its ``.aux.xml`` table of contributors
    when it has a contributor band, as the command line's ``write_grid`` lists them).
    ``crs_wkt``: the CRS as WKT (default: ``g.crs``)."""
    from tin_refine.io.atomic import atomic_files
    from tin_refine.products.rasters import contributor_table_xml, contributor_tags, rat_path

    target = Path(path)
    check_destination(str(target))
    table = rat_path(target)
    tags = {"AREA_OR_POINT": "Area", **contributor_tags(g)}
    if g.contributor is None:
        # a table left by an earlier DEM would be read as this one's
        with atomic_files([target], overwrite=True, remove_on_install=[table]) as tmpdir:
            _write(g, tmpdir / target.name, tags, crs_wkt)
        return [str(target)]
    # The table first, the GeoTIFF a reader opens last, as one set.
    with atomic_files([table, target], overwrite=True) as tmpdir:
        _write(g, tmpdir / target.name, tags, crs_wkt)
        aux = tmpdir / table.name
        aux.unlink(missing_ok=True)  # GDAL's own side file, if it wrote one: ours replaces it
        aux.write_text(contributor_table_xml(g), encoding="utf-8")
    return [str(target), str(table)]


def write_bands(
    g: Grid,
    path: str,
    bands: list[tuple[str, str, np.ndarray]],
    tags: dict[str, str],
    crs_wkt: str | None = None,
    band_tags: list[dict[str, str]] | None = None,
) -> None:
    """float32 ``bands`` ``(name, unit, array)`` on the grid of ``g`` as a Cloud-Optimized
    GeoTIFF at ``path`` (replaced if it exists), atomically, with the DEM's creation
    options; ``band_tags``: metadata items of each band."""
    _atomic(path, lambda tmp: _write_bands(g, tmp, bands, tags, crs_wkt, band_tags))


def _atomic(path: str, write) -> None:
    """``write(tmp)`` a file beside ``path`` under the command line's output rule; on any
    error nothing is left."""
    from tin_refine.io.atomic import atomic_path

    target = Path(path)
    check_destination(str(target))
    with atomic_path(target, overwrite=True) as tmp:
        write(tmp)


def _crs_wkt(g: Grid, path: Path) -> str | None:
    """The horizontal CRS as GDAL reads it. (The command line compounds it with the height
    CRS of the vertical datum through pyproj, which is not imported inside QGIS: here the
    datum is the ``VERTICAL_DATUM`` tag only.)"""
    from osgeo import osr

    if not g.crs:
        return None
    srs = osr.SpatialReference()
    if srs.SetFromUserInput(g.crs) != 0:
        raise OutputError(f"{path}: GDAL does not know the CRS {g.crs!r}")
    return srs.ExportToWkt()


def _write(g: Grid, path: Path, tags: dict[str, str], crs_wkt: str | None) -> None:
    """The DEM's bands, the command line's (``rasters.band_arrays`` and ``band_names``)."""
    from tin_refine.products.rasters import band_arrays, band_names

    units = ("metre", "metre", "", "metre", "")
    bands = list(zip(band_names(g), units, band_arrays(g)))
    _write_bands(g, path, bands, tags, crs_wkt)


def _write_bands(
    g: Grid,
    path: Path,
    bands: list[tuple[str, str, np.ndarray]],
    tags: dict[str, str],
    crs_wkt: str | None,
    band_tags: list[dict[str, str]] | None = None,
) -> None:
    """Bands into an in-memory dataset, then GDAL's COG driver copies it out (the COG
    driver writes by copy only, as rasterio does for the command line)."""
    from osgeo import gdal

    mem = out = None
    gdal.PushErrorHandler("CPLQuietErrorHandler")
    gdal.ErrorReset()
    try:
        mem = gdal.GetDriverByName("MEM").Create("", g.nx, g.ny, len(bands), gdal.GDT_Float32)
        mem.SetGeoTransform(g.geotransform)
        wkt = crs_wkt if crs_wkt is not None else _crs_wkt(g, path)
        if wkt:
            mem.SetProjection(wkt)
        for key, value in tags.items():
            mem.SetMetadataItem(key, value)
        for k, (name, unit, data) in enumerate(bands, start=1):
            band = mem.GetRasterBand(k)
            band.SetNoDataValue(float("nan"))
            band.SetDescription(name)
            if unit:
                band.SetUnitType(unit)
            for key, value in (band_tags[k - 1] if band_tags else {}).items():
                band.SetMetadataItem(key, value)
            band.WriteArray(np.ascontiguousarray(data, dtype=np.float32))
        out = gdal.GetDriverByName("COG").CreateCopy(str(path), mem, 0, list(COG_OPTIONS))
        if out is None:
            raise OutputError(f"{path}: GDAL cannot write it: {gdal.GetLastErrorMsg()}")
        out = None  # close: GDAL writes the last tiles and the header now
        if gdal.GetLastErrorType() >= gdal.CE_Failure:
            raise OutputError(f"{path}: GDAL failed writing it: {gdal.GetLastErrorMsg()}")
    finally:
        out = mem = None
        gdal.PopErrorHandler()
