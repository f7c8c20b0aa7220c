"""Raster writers for a :class:`~tin_refine.products.grid.Grid`; every one atomic.

Formats (chosen by extension, or by ``format=``):

``tif`` (``.tif``/``.tiff``) and ``cog``
    GeoTIFF (tiled, DEFLATE) or Cloud-Optimized GeoTIFF (GDAL's COG driver, with
    overviews), written with rasterio. Three float32 bands in one file: 1 ``elevation``
    (metres, positive up), 2 ``uncertainty`` (metres, 95 %), 3 ``flag`` (1 measured-adjacent,
    2 interpolated). One file rather than a sidecar so the flag cannot be separated from its
    surface; float32 because a TIFF's bands share one type. Nodata is NaN in every band
    (a finite sentinel such as -9999 is a plausible ocean elevation). Pixel-is-area
    (``AREA_OR_POINT=Area``); the dataset tags state ``Z_POSITIVE=up``, ``VERTICAL_DATUM``,
    ``VERTICAL_UNITS``, the uncertainty model and the flag values.
``bag`` (``.bag``)
    Bathymetry Attributed Grid through GDAL's BAG driver (``Create``, GDAL >= 3.2; the
    GDAL in rasterio's wheels has it): band 1 elevation positive up, band 2 uncertainty
    (``productUncert``), nodata 1 000 000 (BAG's), the ISO 19139 XML metadata the driver
    builds, filled with the abstract, process step, vertical datum and uncertainty model.
``s102`` (``.h5``)
    IHO S-102 edition 3.0 (``INT.IHO.S-102.3.0.0``) through h5py: depth positive down,
    fill value 1 000 000, a WGS 84 / UTM CRS (EPSG 326xx/327xx in the root's
    ``horizontalCRS``), ``BathymetryCoverage/BathymetryCoverage.01/Group_001/values``
    (compound ``depth``, ``uncertainty``; rows south to north), and
    ``QualityOfBathymetryCoverage`` whose id grid marks measured-adjacent (1) and
    interpolated (2) cells, described in its ``featureAttributeTable``. No ISO metadata
    exchange file is written beside it.
``nc`` (``.nc``)
    GMT-readable netCDF (COARDS/CF, classic 64-bit-offset format, written directly by
    numpy, so no netCDF library is needed): variables ``x``, ``y`` (cell centres, y
    increasing) and ``z`` = elevation positive up, NaN fill, pixel registration
    (``node_offset = 1``), the CRS as a CF ``crs`` variable with ``spatial_ref`` (GDAL
    reads it). Beside it ``<stem>_std.nc``, the same grid of the 1-σ standard deviation
    (``uncertainty / 1.96``) for terrain-relative navigation: GMT reads one z per file.
"""

from __future__ import annotations

import datetime as _dt
import os
import re
import struct
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from ..errors import OutputError
from ..io.atomic import atomic_path, check_output
from .grid import FLAG_INTERPOLATED, FLAG_MEASURED, FLAG_NODATA, Grid

FORMATS = ("tif", "cog", "bag", "s102", "nc")
_EXTENSIONS = {".tif": "tif", ".tiff": "tif", ".bag": "bag", ".h5": "s102", ".nc": "nc"}

#: Fill value of BAG and S-102 (both specifications fix it).
BAG_NODATA = 1_000_000.0
S102_FILL = 1_000_000.0


def grid_format(path: str | os.PathLike[str], format: str | None = None) -> str:
    """The format of ``path``: ``format`` if given, else by its extension."""
    if format is not None:
        if format not in FORMATS:
            raise OutputError(f"unknown raster format {format!r}; one of {', '.join(FORMATS)}")
        return format
    suffix = Path(path).suffix.lower()
    if suffix not in _EXTENSIONS:
        raise OutputError(
            f"{path}: cannot tell the raster format from {suffix or 'no extension'!r}; "
            "use .tif, .bag, .h5 (S-102) or .nc, or --format"
        )
    return _EXTENSIONS[suffix]


def output_paths(path: str | os.PathLike[str], format: str) -> list[Path]:
    """Every file the writer of ``format`` creates for ``path``."""
    path = Path(path)
    if format == "nc":
        return [path, std_path(path)]
    return [path]


def std_path(path: str | os.PathLike[str]) -> Path:
    """``out.nc`` → ``out_std.nc``."""
    path = Path(path)
    return path.with_name(f"{path.stem}_std{path.suffix or '.nc'}")


def check_grid_outputs(
    path: str | os.PathLike[str],
    format: str | None = None,
    inputs: Iterable[str | os.PathLike[str]] = (),
    overwrite: bool = False,
) -> str:
    """Refuse bad outputs before any work; returns the format."""
    fmt = grid_format(path, format)
    for out in output_paths(path, fmt):
        check_output(out, [Path(p) for p in inputs], overwrite)
    return fmt


def write_grid(
    grid: Grid,
    path: str | os.PathLike[str],
    *,
    format: str | None = None,
    overwrite: bool = False,
    inputs: Iterable[str | os.PathLike[str]] = (),
) -> list[Path]:
    """Write ``grid`` to ``path`` in ``format`` (default: by extension); returns the files
    written. Atomic, refuses to replace an existing file without ``overwrite`` and never
    writes over one of ``inputs``."""
    fmt = check_grid_outputs(path, format, inputs, overwrite)
    writer = {
        "tif": write_geotiff,
        "cog": write_cog,
        "bag": write_bag,
        "s102": write_s102,
        "nc": write_netcdf,
    }[fmt]
    writer(grid, path, overwrite=overwrite)
    return output_paths(path, fmt)


# ---------------------------------------------------------------------------- metadata


def _datum(grid: Grid) -> str:
    return grid.vertical_datum or "unknown"


def _generator() -> str:
    from .. import __version__

    return f"tin-refine {__version__}"


def sign_tags(grid: Grid) -> dict[str, str]:
    """What a GeoTIFF (and the netCDF globals) say about heights and the other bands."""
    return {
        "Z_POSITIVE": "up",
        "Z_MEANING": "band 1 elevation above the vertical datum (depth = -elevation)",
        "VERTICAL_DATUM": _datum(grid),
        "VERTICAL_UNITS": "metre",
        "UNCERTAINTY": "band 2, metres, 95% confidence: " + grid.model.describe(),
        "FLAG_VALUES": f"band 3: {FLAG_MEASURED} measured-adjacent (a sounding in the cell or "
        f"within one cell of its centre), {FLAG_INTERPOLATED} interpolated; nodata: no "
        "water triangle",
        "GENERATOR": _generator(),
    }


# ---------------------------------------------------------------------------- GeoTIFF


def _flag_as_float(grid: Grid) -> np.ndarray:
    out = grid.flag.astype(np.float32)
    out[grid.flag == FLAG_NODATA] = np.nan
    return out


def _write_tiff(grid: Grid, path: Path, driver: str, options: dict[str, str]) -> None:
    import rasterio
    from rasterio.transform import Affine

    profile = {
        "driver": driver,
        "width": grid.nx,
        "height": grid.ny,
        "count": 3,
        "dtype": "float32",
        "nodata": np.nan,
        "crs": grid.crs,
        "transform": Affine(grid.cell, 0.0, grid.x0, 0.0, -grid.cell, grid.y_top),
        **options,
    }
    with rasterio.open(path, "w", **profile) as dst:
        dst.write(grid.elevation, 1)
        dst.write(grid.uncertainty, 2)
        dst.write(_flag_as_float(grid), 3)
        dst.update_tags(AREA_OR_POINT="Area", **sign_tags(grid))
        for band, name in enumerate(("elevation", "uncertainty", "flag"), start=1):
            dst.set_band_description(band, name)
        dst.units = ("metre", "metre", "")


def write_geotiff(grid: Grid, path: str | os.PathLike[str], *, overwrite: bool = False) -> None:
    """Tiled, DEFLATE-compressed GeoTIFF (see the module notes)."""
    options = {
        "tiled": True,
        "blockxsize": 256,
        "blockysize": 256,
        "compress": "deflate",
        "predictor": 3,
        "BIGTIFF": "IF_SAFER",
    }
    with atomic_path(Path(path), overwrite=overwrite) as tmp:
        _write_tiff(grid, tmp, "GTiff", options)


def write_cog(grid: Grid, path: str | os.PathLike[str], *, overwrite: bool = False) -> None:
    """Cloud-Optimized GeoTIFF through GDAL's COG driver; overviews by nearest neighbour
    (never a value no cell had, and flags stay flags)."""
    options = {
        "COMPRESS": "DEFLATE",
        "PREDICTOR": "YES",
        "BLOCKSIZE": "512",
        "OVERVIEW_RESAMPLING": "NEAREST",
        "BIGTIFF": "IF_SAFER",
    }
    with atomic_path(Path(path), overwrite=overwrite) as tmp:
        _write_tiff(grid, tmp, "COG", options)


# ---------------------------------------------------------------------------- BAG


def write_bag(grid: Grid, path: str | os.PathLike[str], *, overwrite: bool = False) -> None:
    """BAG 1.6 through GDAL (see the module notes): elevation positive up, uncertainty."""
    import rasterio
    from rasterio.transform import Affine

    if not grid.crs:
        raise OutputError(f"{path}: a BAG needs a CRS; the grid has none")
    elevation = np.where(grid.valid, grid.elevation, np.float32(BAG_NODATA))
    uncertainty = np.where(grid.valid, grid.uncertainty, np.float32(BAG_NODATA))
    datum = _datum(grid).replace('"', "'")
    profile = {
        "driver": "BAG",
        "width": grid.nx,
        "height": grid.ny,
        "count": 2,
        "dtype": "float32",
        "nodata": BAG_NODATA,
        "crs": grid.crs,
        "transform": Affine(grid.cell, 0.0, grid.x0, 0.0, -grid.cell, grid.y_top),
        "VAR_ABSTRACT": "Gridded bathymetry: linear interpolation of a conforming Delaunay "
        f"TIN at cell centres by {_generator()}. Elevation positive up, metres, "
        f"vertical datum {datum}.",
        "VAR_PROCESS_STEP_DESCRIPTION": "Soundings, breaklines and coastlines triangulated "
        "as a conforming Delaunay TIN (ETCM); TIN linearly interpolated at each cell "
        "centre; uncertainty: " + grid.model.describe(),
        "VAR_VERTICAL_UNCERT_CODE": "productUncert",
        "VAR_VERT_WKT": f'VERT_CS["{datum}",VERT_DATUM["{datum}",2005],UNIT["metre",1]]',
        "VAR_ORGANISATION_NAME": "unknown",
        "VAR_INDIVIDUAL_NAME": "unknown",
        "VAR_POSITION_NAME": "unknown",
    }
    with (
        atomic_path(Path(path), overwrite=overwrite) as tmp,
        rasterio.open(tmp, "w", **profile) as dst,
    ):
        dst.write(elevation, 1)
        dst.write(uncertainty, 2)


# ---------------------------------------------------------------------------- S-102

#: S-100 vertical datum codes (S-100 Part 17 / the S-57 VERDAT list) by name and
#: abbreviation, lower case.
S100_VERTICAL_DATUMS = {
    "mlws": 1, "meanlowwatersprings": 1,
    "mllws": 2, "meanlowerlowwatersprings": 2,
    "msl": 3, "meansealevel": 3,
    "llw": 4, "lowestlowwater": 4,
    "mlw": 5, "meanlowwater": 5,
    "llws": 6, "lowestlowwatersprings": 6,
    "amlws": 7, "approximatemeanlowwatersprings": 7,
    "islw": 8, "indianspringlowwater": 8,
    "lws": 9, "lowwatersprings": 9,
    "alat": 10, "approximatelowestastronomicaltide": 10,
    "nllw": 11, "nearlylowestlowwater": 11,
    "mllw": 12, "meanlowerlowwater": 12,
    "lw": 13, "lowwater": 13,
    "amlw": 14, "approximatemeanlowwater": 14,
    "amllw": 15, "approximatemeanlowerlowwater": 15,
    "mhw": 16, "meanhighwater": 16,
    "mhws": 17, "meanhighwatersprings": 17,
    "hw": 18, "highwater": 18,
    "amsl": 19, "approximatemeansealevel": 19,
    "hws": 20, "highwatersprings": 20,
    "mhhw": 21, "meanhigherhighwater": 21,
    "eslw": 22, "equinoctialspringlowwater": 22,
    "lat": 23, "lowestastronomicaltide": 23,
    "localdatum": 24,
    "igld1985": 25, "internationalgreatlakesdatum1985": 25,
    "mwl": 26, "meanwaterlevel": 26,
    "llwlt": 27, "lowerlowwaterlargetide": 27,
    "hhwlt": 28, "higherhighwaterlargetide": 28,
    "nhhw": 29, "nearlyhighesthighwater": 29,
    "hat": 30, "highestastronomicaltide": 30,
}  # fmt: skip


def s100_vertical_datum(name: str | None) -> int:
    """The S-100 code of a vertical datum name (``MLLW``, ``Lowest Astronomical Tide``,
    ...); :class:`OutputError` if it is not one."""
    key = re.sub(r"[^a-z0-9]", "", (name or "").lower())
    if key not in S100_VERTICAL_DATUMS:
        raise OutputError(
            f"S-102 needs a vertical datum from the S-100 list (MLLW, LAT, MSL, ...); the "
            f"grid's is {name or 'unknown'!r} (give it with --vertical-datum when building)"
        )
    return S100_VERTICAL_DATUMS[key]


def utm_epsg(crs: str | None) -> int:
    """The EPSG code of a WGS 84 / UTM CRS, else :class:`OutputError`."""
    match = re.fullmatch(r"\s*EPSG:(\d+)\s*", crs or "", flags=re.IGNORECASE)
    code = int(match.group(1)) if match else None
    if code is None and crs:
        try:
            import pyproj
            from pyproj.exceptions import CRSError
        except ImportError:
            pass
        else:
            try:
                code = pyproj.CRS.from_user_input(crs).to_epsg()
            except CRSError:
                code = None
    if code is None or not (32601 <= code <= 32660 or 32701 <= code <= 32760):
        raise OutputError(
            f"S-102 needs a WGS 84 / UTM CRS (EPSG:326xx or 327xx); the grid's is "
            f"{crs or 'unknown'} (rebuild the TIN with --crs EPSG:326NN)"
        )
    return int(code)


def _geographic_bounds(grid: Grid, epsg: int) -> tuple[float, float, float, float] | None:
    """(west, south, east, north) in degrees of WGS 84, from the densified grid edges."""
    try:
        import pyproj
    except ImportError:
        return None
    xmin, ymin, xmax, ymax = grid.bounds
    t = np.linspace(0.0, 1.0, 21)
    xs = np.concatenate([xmin + (xmax - xmin) * t, np.full(21, xmax), xmin + (xmax - xmin) * t,
                         np.full(21, xmin)])  # fmt: skip
    ys = np.concatenate([np.full(21, ymin), ymin + (ymax - ymin) * t, np.full(21, ymax),
                         ymin + (ymax - ymin) * t])  # fmt: skip
    to_geo = pyproj.Transformer.from_crs(epsg, 4326, always_xy=True)
    lon, lat = to_geo.transform(xs, ys)
    return float(lon.min()), float(lat.min()), float(lon.max()), float(lat.max())


def _strings(rows: list[tuple[str, ...]], names: tuple[str, ...]) -> np.ndarray:
    import h5py

    dtype = np.dtype([(n, h5py.string_dtype("utf-8")) for n in names])
    return np.array(rows, dtype=dtype)


def _set(obj, **attrs) -> None:
    for key, value in attrs.items():
        key = key.replace("__", ".")
        if isinstance(value, str):
            import h5py

            obj.attrs.create(key, value, dtype=h5py.string_dtype("utf-8", len(value) or 1))
        else:
            obj.attrs[key] = value


def _grid_instance_attrs(grid: Grid) -> dict:
    """Grid geometry of a feature instance: the south-west cell centre, spacing, counts
    and the bounds of the cell centres (CRS units: the instance's CRS is projected)."""
    x, y = grid.cell_centres()
    return {
        "gridOriginLongitude": np.float64(x[0]),
        "gridOriginLatitude": np.float64(y[-1]),
        "gridSpacingLongitudinal": np.float64(grid.cell),
        "gridSpacingLatitudinal": np.float64(grid.cell),
        "numPointsLongitudinal": np.uint32(grid.nx),
        "numPointsLatitudinal": np.uint32(grid.ny),
        "startSequence": "0,0",
        "numGRP": np.uint8(1),
        "westBoundLongitude": np.float64(x[0]),
        "eastBoundLongitude": np.float64(x[-1]),
        "southBoundLatitude": np.float64(y[-1]),
        "northBoundLatitude": np.float64(y[0]),
    }


def _container_attrs(data_coding_format: int) -> dict:
    return {
        "dataCodingFormat": np.uint8(data_coding_format),
        "dimension": np.uint8(2),
        "commonPointRule": np.uint8(2),  # low: the shoaler value where coverages meet
        "horizontalPositionUncertainty": np.float32(-1.0),  # unknown
        "verticalUncertainty": np.float32(-1.0),
        "numInstances": np.uint8(1),
        "sequencingRule.type": np.uint8(1),  # linear
        "sequencingRule.scanDirection": "Easting,Northing",
        "interpolationType": np.uint8(1),  # nearest neighbour: cells hold their values
        "dataOffsetCode": np.uint8(5),  # the value is at the cell centre
    }


def write_s102(grid: Grid, path: str | os.PathLike[str], *, overwrite: bool = False) -> None:
    """IHO S-102 edition 3.0 through h5py (see the module notes)."""
    from ..io.hdf5 import hdf5_file

    epsg = utm_epsg(grid.crs)
    datum = s100_vertical_datum(grid.vertical_datum)
    valid = grid.valid[::-1]  # S-102 rows run south to north
    values = np.empty(grid.shape, dtype=[("depth", "<f4"), ("uncertainty", "<f4")])
    values["depth"] = np.where(valid, grid.depth[::-1], np.float32(S102_FILL))
    values["uncertainty"] = np.where(valid, grid.uncertainty[::-1], np.float32(S102_FILL))
    quality = np.where(valid, grid.flag[::-1], 0).astype(np.uint32)
    now = _dt.datetime.now(_dt.timezone.utc)
    with atomic_path(Path(path), overwrite=overwrite) as tmp, hdf5_file(tmp) as f:
        _s102_root(f, grid, epsg, datum, now)
        _s102_feature_information(f)
        _s102_bathymetry(f, grid, values, now)
        _s102_quality(f, grid, quality)


def _s102_root(f, grid: Grid, epsg: int, datum: int, now: _dt.datetime) -> None:
    root = {
        "productSpecification": "INT.IHO.S-102.3.0.0",
        "issueDate": now.strftime("%Y%m%d"),
        "issueTime": now.strftime("%H%M%SZ"),
        "horizontalCRS": np.int32(epsg),
        "verticalCS": np.int32(6498),  # EPSG: depth, metres, positive down
        "verticalCoordinateBase": np.uint8(2),  # vertical datum
        "verticalDatumReference": np.uint8(1),  # the S-100 vertical datum list
        "verticalDatum": np.int32(datum),
    }
    bounds = _geographic_bounds(grid, epsg)
    if bounds is not None:
        west, south, east, north = bounds
        root.update(
            westBoundLongitude=np.float64(west),
            eastBoundLongitude=np.float64(east),
            southBoundLatitude=np.float64(south),
            northBoundLatitude=np.float64(north),
        )
    _set(f, **root)


def _s102_feature_information(f) -> None:
    import h5py

    names = ("code", "name", "uom.name", "fillValue", "datatype", "lower", "upper", "closure")
    group = f.create_group("Group_F")
    group.create_dataset(
        "featureCode",
        data=np.array(["BathymetryCoverage", "QualityOfBathymetryCoverage"], dtype=object),
        dtype=h5py.string_dtype("utf-8"),
    )
    fill = f"{S102_FILL:.1f}"
    group.create_dataset(
        "BathymetryCoverage",
        data=_strings(
            [
                ("depth", "Depth", "metres", fill, "H5T_FLOAT", "-14", "11050", "closedInterval"),
                ("uncertainty", "Uncertainty", "metres", fill, "H5T_FLOAT", "0", "",
                 "geSemiInterval"),
            ],
            names,
        ),
    )  # fmt: skip
    group.create_dataset(
        "QualityOfBathymetryCoverage",
        data=_strings([("iD", "ID", "", "0", "H5T_INTEGER", "1", "", "geSemiInterval")], names),
    )


def _s102_bathymetry(f, grid: Grid, values: np.ndarray, now: _dt.datetime) -> None:
    container = f.create_group("BathymetryCoverage")
    _set(container, **_container_attrs(2))
    instance = container.create_group("BathymetryCoverage.01")
    _set(instance, **_grid_instance_attrs(grid))
    group = instance.create_group("Group_001")
    valid = values["depth"] != np.float32(S102_FILL)
    depth, unc = values["depth"][valid], values["uncertainty"][valid]
    _set(
        group,
        minimumDepth=np.float32(depth.min() if depth.size else S102_FILL),
        maximumDepth=np.float32(depth.max() if depth.size else S102_FILL),
        minimumUncertainty=np.float32(unc.min() if unc.size else S102_FILL),
        maximumUncertainty=np.float32(unc.max() if unc.size else S102_FILL),
        timePoint=now.strftime("%Y%m%dT%H%M%SZ"),
    )
    group.create_dataset("values", data=values, chunks=True, compression="gzip")


def _s102_quality(f, grid: Grid, quality: np.ndarray) -> None:
    import h5py

    container = f.create_group("QualityOfBathymetryCoverage")
    _set(container, **_container_attrs(9))
    text = h5py.string_dtype("utf-8")
    table = np.array(
        [
            (FLAG_MEASURED, 1, 0, 0, 1, 3, "tin-refine: sounding in or within one cell"),
            (FLAG_INTERPOLATED, 1, 0, 0, 0, 3, "tin-refine: interpolated on the TIN"),
        ],
        dtype=[
            ("id", "<u4"),
            ("dataAssessment", "u1"),  # 1: assessed
            ("featuresDetected.significantFeaturesDetected", "u1"),
            ("fullSeafloorCoverageAchieved", "u1"),
            ("bathyCoverage", "u1"),  # 1: a measurement is at hand, 0: interpolated
            ("typeOfBathymetricEstimationUncertainty", "u1"),  # 3: product uncertainty
            ("sourceSurveyID", text),
        ],
    )
    container.create_dataset("featureAttributeTable", data=table)
    instance = container.create_group("QualityOfBathymetryCoverage.01")
    _set(instance, **_grid_instance_attrs(grid))
    group = instance.create_group("Group_001")
    group.create_dataset("values", data=quality, chunks=True, compression="gzip", fillvalue=0)


# ---------------------------------------------------------------------------- netCDF
#
# The classic format (Unidata's "NetCDF Classic and 64-bit Offset Format" spec): a
# big-endian header of dimensions, global attributes and variables (each with its
# attributes, type, size and file offset), then the variables' data, each padded to 4
# bytes. Version 2 (64-bit offsets) allows files past 2 GiB.

_NC_DIMENSION, _NC_VARIABLE, _NC_ATTRIBUTE = 0x0A, 0x0B, 0x0C
_NC_TYPES = {"S1": 2, ">i4": 4, ">f4": 5, ">f8": 6}


def _pad4(data: bytes) -> bytes:
    return data + b"\0" * (-len(data) % 4)


def _nc_name(name: str) -> bytes:
    raw = name.encode("utf-8")
    return struct.pack(">i", len(raw)) + _pad4(raw)


def _nc_attrs(attrs: dict) -> bytes:
    if not attrs:
        return struct.pack(">ii", 0, 0)
    out = [struct.pack(">ii", _NC_ATTRIBUTE, len(attrs))]
    for name, value in attrs.items():
        if isinstance(value, str):
            raw = value.encode("utf-8")
            out.append(_nc_name(name) + struct.pack(">ii", 2, len(raw)) + _pad4(raw))
            continue
        arr = np.atleast_1d(np.asarray(value))
        kind = ">f8" if arr.dtype == np.float64 else ">f4" if arr.dtype == np.float32 else ">i4"
        arr = arr.astype(kind)
        out.append(
            _nc_name(name) + struct.pack(">ii", _NC_TYPES[kind], arr.size) + _pad4(arr.tobytes())
        )
    return b"".join(out)


def _nc_write(path: Path, dims: dict[str, int], gattrs: dict, variables: list) -> None:
    """``variables``: ``(name, dim names, attrs, array)`` with a big-endian array."""

    def header(begins: list[int]) -> bytes:
        parts = [b"CDF\x02", struct.pack(">i", 0)]
        parts.append(struct.pack(">ii", _NC_DIMENSION, len(dims)))
        for name, size in dims.items():
            parts.append(_nc_name(name) + struct.pack(">i", size))
        parts.append(_nc_attrs(gattrs))
        parts.append(struct.pack(">ii", _NC_VARIABLE, len(variables)))
        ids = list(dims)
        for (name, vdims, attrs, data), begin in zip(variables, begins):
            parts.append(_nc_name(name) + struct.pack(">i", len(vdims)))
            parts.append(b"".join(struct.pack(">i", ids.index(d)) for d in vdims))
            parts.append(_nc_attrs(attrs))
            vsize = min(data.nbytes + (-data.nbytes % 4), 2**32 - 1)
            parts.append(struct.pack(">iIq", _NC_TYPES[data.dtype.str], vsize, begin))
        return b"".join(parts)

    size = len(header([0] * len(variables)))
    begins = []
    for _, _, _, data in variables:
        begins.append(size)
        size += data.nbytes + (-data.nbytes % 4)
    with open(path, "wb") as out:
        out.write(header(begins))
        for _, _, _, data in variables:
            data.tofile(out)
            out.write(b"\0" * (-data.nbytes % 4))


def _nc_grid(grid: Grid, values: np.ndarray, path: Path, long_name: str, meaning: str) -> None:
    x, y = grid.cell_centres()
    xmin, ymin, xmax, ymax = grid.bounds
    z = np.ascontiguousarray(values[::-1], dtype=">f4")  # rows south to north
    finite = values[np.isfinite(values)]
    zrange = [float(finite.min()), float(finite.max())] if finite.size else [np.nan, np.nan]
    wkt = _wkt(grid.crs)
    gattrs = {
        "Conventions": "CF-1.7, COARDS",
        "title": f"{long_name} gridded from a TIN by {_generator()}",
        "history": f"{_dt.datetime.now(_dt.timezone.utc):%Y-%m-%dT%H:%M:%SZ} {_generator()}",
        "node_offset": np.int32(1),  # pixel registration: values are cell means at centres
        "vertical_datum": _datum(grid),
        "z_meaning": meaning,
    }
    crs_attrs = {"grid_mapping_name": "unknown"}
    if wkt:
        crs_attrs = {"spatial_ref": wkt, "crs_wkt": wkt}
    variables = [
        ("crs", (), crs_attrs, np.zeros(1, dtype=">i4")),
        ("x", ("x",), {"long_name": "x", "standard_name": "projection_x_coordinate",
                       "units": "m", "actual_range": np.array([xmin, xmax])},
         x.astype(">f8")),
        ("y", ("y",), {"long_name": "y", "standard_name": "projection_y_coordinate",
                       "units": "m", "actual_range": np.array([ymin, ymax])},
         y[::-1].astype(">f8")),
        ("z", ("y", "x"), {"long_name": long_name, "units": "m", "grid_mapping": "crs",
                           "_FillValue": np.float32(np.nan), "comment": meaning,
                           "actual_range": np.array(zrange)}, z),
    ]  # fmt: skip
    _nc_write(path, {"x": grid.nx, "y": grid.ny}, gattrs, variables)


def _wkt(crs: str | None) -> str | None:
    if not crs:
        return None
    as_wkt = crs if crs.lstrip().upper().startswith(("PROJCS", "GEOGCS", "COMPD")) else None
    try:
        import pyproj
        from pyproj.exceptions import CRSError
    except ImportError:
        return as_wkt
    try:
        return pyproj.CRS.from_user_input(crs).to_wkt("WKT1_GDAL")
    except CRSError:
        return as_wkt


def write_netcdf(grid: Grid, path: str | os.PathLike[str], *, overwrite: bool = False) -> None:
    """GMT-readable netCDF of the elevation, and ``<stem>_std.nc`` of the 1-σ standard
    deviation (see the module notes). Both are renamed into place only when both are
    written."""
    path = Path(path)
    with (
        atomic_path(std_path(path), overwrite=overwrite) as tmp_std,
        atomic_path(path, overwrite=overwrite) as tmp,
    ):
        meaning = f"elevation above {_datum(grid)}, metres, positive up (depth = -z)"
        _nc_grid(grid, grid.elevation, tmp, "elevation", meaning)
        meaning = "1-sigma vertical standard deviation of z, metres (95% uncertainty / 1.96)"
        _nc_grid(grid, grid.std, tmp_std, "standard deviation", meaning)
