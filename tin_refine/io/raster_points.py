"""Soundings from a gridded survey: every valid cell of a BAG or a GeoTIFF as one sounding
at the cell centre (rasterio, GDAL's BAG and GTiff drivers).

A resurvey or a neighbouring office's surface often arrives as a BAG; a chart office
merges it with chart soundings and lines. What a reader would expect:

- Z is the elevation band (band 1, or the band named by ``z_field``). A BAG's elevation
  is positive up by its specification; a GeoTIFF's band says so when it is described
  ``elevation`` (up) or ``depth`` (down), else ``z_positive`` must be given.
- The soundings' own 95 % uncertainty is the band described ``uncertainty`` (a BAG's
  band 2, BlueTopo's band 2). A BAG whose ``verticalUncertaintyType`` is a standard
  deviation (raw, CUBE or historical) holds 1 σ: it is scaled by 1.96 to 95 %.
- Cells that are no-data (the band's no-data value or NaN) are not soundings; a cell
  with an elevation but no-data uncertainty states none (the S-44 allowance applies).
- The CRS is the raster's horizontal part; the vertical datum the name of its vertical
  part when the raster is compound (GDAL reads it from a BAG's WKT or a GeoTIFF's keys).
- ``fid`` is the cell's index ``row * width + column``, so a message names the cell.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..errors import SurveyError
from ..field_rules import check_uncertainty
from ..survey import Points
from . import layers

#: Suffixes read as gridded soundings.
RASTER_SUFFIXES = (".bag", ".tif", ".tiff")

#: BAG vertical uncertainty codes that mean one standard deviation (the BAG code list).
_STD_DEV_CODES = re.compile(r"raw\s*_?std\s*_?dev|cube\s*_?std\s*_?dev|historical\s*_?std\s*_?dev",
                            re.IGNORECASE)  # fmt: skip
_UNCERTAINTY_TYPE = re.compile(
    r"verticalUncertaintyType>\s*(?:<[^>]*codeListValue=\"([^\"]*)\"[^>]*>)?\s*([^<]*)<",
    re.IGNORECASE,
)


def is_raster(path: Path) -> bool:
    return path.suffix.lower() in RASTER_SUFFIXES


def read_raster_points(
    path: str | Path,
    *,
    z_field: str | None = None,
    z_positive: str | None = None,
    vertical_datum: str | None = None,
    assume_crs: str | None = None,
) -> Points:
    """The valid cells of the raster at ``path`` as :class:`Points` (module notes)."""
    import rasterio

    path = Path(path)
    layers.check_exists(path)
    where = str(path)
    try:
        src = rasterio.open(path)
    except rasterio.errors.RasterioError as exc:
        raise SurveyError(f"{path}: cannot open as a raster: {layers._one_line(exc)}") from None
    with src:
        t = src.transform
        if t.b != 0 or t.d != 0:
            raise SurveyError(f"{path}: the grid is rotated; only north-up grids are read")
        names = [(d or "").strip().lower() for d in src.descriptions]
        band = _elevation_band(names, z_field, where)
        z = src.read(band).astype(np.float64)
        nodata = src.nodatavals[band - 1]
        u_band = names.index("uncertainty") + 1 if "uncertainty" in names else None
        u = src.read(u_band).astype(np.float64) if u_band else None
        u_nodata = src.nodatavals[u_band - 1] if u_band else None
        bag_xml = "".join(src.tags(ns="xml:BAG").values()) if "xml:BAG" in src.tag_namespaces() else ""
        crs, datum = _crs_and_datum(src.crs)
        width = src.width
    valid = np.isfinite(z) & ((z != nodata) if nodata is not None else True)
    rows, cols = np.nonzero(valid)
    if rows.size == 0:
        raise SurveyError(f"{path}: band {band} has no valid cell (all no-data)")
    xy = np.column_stack([t.c + (cols + 0.5) * t.a, t.f + (rows + 0.5) * t.e])
    fid = rows.astype(np.int64) * width + cols
    sign = z_positive or ("up" if path.suffix.lower() == ".bag" else _stated_sign(names[band - 1]))
    if sign is None:
        raise SurveyError(
            f"{where}: band {band} ({names[band - 1] or 'no description'}) does not say "
            "whether it holds elevation or depth; pass --z-positive up or down"
        )
    elevation = 0.0 - z[valid] if sign == "down" else z[valid]  # 0.0 - z: no -0.0
    uncertainty = None
    if u is not None:
        stated = u[valid]
        stated[~np.isfinite(stated) | ((stated == u_nodata) if u_nodata is not None else False)] = np.nan
        if bag_xml and _is_std_dev(bag_xml):
            stated = stated * 1.96
        uncertainty = check_uncertainty(stated, fid, "uncertainty band", where, item="cell")
    return Points(
        xy=np.ascontiguousarray(xy),
        z=np.ascontiguousarray(elevation),
        fid=fid,
        source=where,
        crs=crs or assume_crs,
        vertical_datum=vertical_datum or datum,
        uncertainty=uncertainty,
    )


def _elevation_band(names: list[str], z_field: str | None, where: str) -> int:
    if z_field is None:
        return 1
    wanted = z_field.strip().lower()
    if wanted in names:
        return names.index(wanted) + 1
    if wanted.isdigit() and 1 <= int(wanted) <= len(names):
        return int(wanted)
    listing = ", ".join(f"{i + 1} {n or '(no description)'}" for i, n in enumerate(names))
    raise SurveyError(f"{where}: no band {z_field!r} (bands: {listing})")


def _stated_sign(description: str) -> str | None:
    if description in ("elevation", "height"):
        return "up"
    if description in ("depth",):
        return "down"
    return None


def _is_std_dev(bag_xml: str) -> bool:
    found = _UNCERTAINTY_TYPE.search(bag_xml)
    if found is None:
        return False
    return _STD_DEV_CODES.search(" ".join(g or "" for g in found.groups())) is not None


def _crs_and_datum(crs) -> tuple[str | None, str | None]:
    if crs is None:
        return None, None
    import pyproj

    parsed = pyproj.CRS.from_wkt(crs.to_wkt())
    datum = None
    if parsed.is_compound:
        horizontal, vertical = parsed.sub_crs_list[0], parsed.sub_crs_list[-1]
        # The datum's name, else the vertical CRS's (BlueTopo: datum "unknown", CRS "navd88").
        for name in (vertical.datum.name if vertical.datum is not None else None, vertical.name):
            if name and name.strip().lower() not in ("unknown", "unnamed"):
                datum = name
                break
        parsed = horizontal
    if parsed.is_bound:  # a BAG's WKT may carry TOWGS84: the CRS is its source
        parsed = parsed.source_crs
    return layers.crs_string(parsed.to_wkt()), datum
