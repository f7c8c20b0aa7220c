"""Files of the TAN products (rasterio and pyogrio: I/O only, not for QGIS's Python).

``write_tan_raster``
    The per-cell map as one tiled GeoTIFF (512 × 512, ZSTD, floating-point predictor) of
    float32 bands in the order of :data:`~.cellmap.BANDS`, each described by its name
    (``position_bound_m`` ...) and unit, NaN nodata, pixel-is-area, with dataset tags
    giving the window, heading, sensor, class thresholds and the formulas, and band
    statistics over the finite values.
``write_vehicle_map``
    The DEM the vehicle's TAN filter loads: through the project's raster writers
    (:mod:`tin_refine.products.rasters`) as a GMT netCDF grid (``.nc``: elevation, and
    ``<stem>_std.nc`` of the 1-σ uncertainty) or a COG (``.tif``: elevation, 95 %
    uncertainty, flag).
``write_suitability``
    The class raster alone: ``.tif`` a one-band uint8 COG (0 none … 3 good, 255 nodata,
    with a colour table), ``.nc`` a GMT netCDF grid of the class (NaN nodata).
``write_track_gpkg``
    The points along planned tracks, one layer ``tan_track``.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from ...errors import OutputError
from ...io.atomic import atomic_path, check_output
from .cellmap import BANDS, TanMap
from .information import CLASSES
from .metadata import band_statistics, tan_tags
from .track import TrackResult

RASTER_SUFFIXES = (".tif", ".tiff")
VEHICLE_SUFFIXES = (".nc", ".tif", ".tiff")
TRACK_SUFFIXES = (".gpkg",)
SUITABILITY_NODATA = 255
CLASS_COLOURS = {
    0: (170, 170, 170, 255),  # none: grey
    1: (215, 48, 39, 255),  # poor: red
    2: (253, 174, 97, 255),  # fair: orange
    3: (26, 152, 80, 255),  # good: green
}


def check_suffix(path: str | os.PathLike[str], allowed: Sequence[str], what: str) -> Path:
    path = Path(path)
    if path.suffix.lower() not in allowed:
        raise OutputError(f"{path}: {what} is written as {' or '.join(allowed)}")
    return path


def write_tan_raster(tan: TanMap, path: str | os.PathLike[str], *, overwrite: bool = False) -> Path:
    """The per-cell map as a tiled GeoTIFF (see the module notes)."""
    import rasterio
    from rasterio.transform import Affine

    path = check_suffix(path, RASTER_SUFFIXES, "the TAN map")
    g = tan.grid
    profile = {
        "driver": "GTiff",
        "width": g.nx,
        "height": g.ny,
        "count": len(BANDS),
        "dtype": "float32",
        "nodata": np.nan,
        "crs": g.crs,
        "transform": Affine(g.cell, 0.0, g.x0, 0.0, -g.cell, g.y_top),
        # ZSTD at level 1 and no overviews: on these noisy float bands DEFLATE compresses
        # no better at twice the time, and the COG driver's copy and overviews took longer
        # than the whole map (gdal_translate -of COG makes one).
        "tiled": True,
        "blockxsize": 512,
        "blockysize": 512,
        "compress": "zstd",
        "zstd_level": 1,
        "predictor": 3,
        "BIGTIFF": "IF_SAFER",
        "NUM_THREADS": "ALL_CPUS",
    }
    with (
        atomic_path(path, overwrite=overwrite) as tmp,
        rasterio.open(tmp, "w", **profile) as dst,
    ):
        for k, (name, unit, meaning) in enumerate(BANDS, start=1):
            dst.write(tan.bands[name], k)
            dst.set_band_description(k, name)
            dst.update_tags(k, meaning=meaning, **band_statistics(tan.bands[name]))
        dst.units = tuple(unit for _, unit, _ in BANDS)
        dst.update_tags(AREA_OR_POINT="Area", **tan_tags(tan))
    return path


def write_vehicle_map(
    tan: TanMap,
    path: str | os.PathLike[str],
    *,
    overwrite: bool = False,
    inputs: Iterable[str | os.PathLike[str]] = (),
) -> list[Path]:
    """The DEM of ``tan`` for the vehicle, by the project's raster writers."""
    from ..rasters import write_grid

    path = check_suffix(path, VEHICLE_SUFFIXES, "the vehicle's map")
    fmt = "nc" if path.suffix.lower() == ".nc" else "cog"
    return write_grid(tan.grid, path, format=fmt, overwrite=overwrite, inputs=inputs)


def write_suitability(
    tan: TanMap, path: str | os.PathLike[str], *, overwrite: bool = False
) -> Path:
    """The class raster (see the module notes)."""
    path = check_suffix(path, VEHICLE_SUFFIXES, "the suitability raster")
    classes = tan.bands["suitability"]
    if path.suffix.lower() == ".nc":
        from ..metadata import ProductMetadata
        from ..rasters import _nc_grid

        meaning = "TAN suitability: 0 none, 1 poor, 2 fair, 3 good; " + (
            tan.options.thresholds.describe()
        )
        band = ("z", classes, {"long_name": "TAN suitability class", "comment": meaning})
        with atomic_path(path, overwrite=overwrite) as tmp:
            _nc_grid(tan.grid, [band], tmp, "TAN suitability class", ProductMetadata())
        return path
    import rasterio
    from rasterio.transform import Affine

    g = tan.grid
    codes = np.where(np.isnan(classes), SUITABILITY_NODATA, classes).astype(np.uint8)
    profile = {
        "driver": "COG",
        "width": g.nx,
        "height": g.ny,
        "count": 1,
        "dtype": "uint8",
        "nodata": SUITABILITY_NODATA,
        "crs": g.crs,
        "transform": Affine(g.cell, 0.0, g.x0, 0.0, -g.cell, g.y_top),
        "COMPRESS": "DEFLATE",
        "BLOCKSIZE": "512",
        "OVERVIEW_RESAMPLING": "NEAREST",
    }
    tags = tan_tags(tan)
    with (
        atomic_path(path, overwrite=overwrite) as tmp,
        rasterio.open(tmp, "w", **profile) as dst,
    ):
        dst.write(codes, 1)
        dst.set_band_description(1, "suitability")
        dst.write_colormap(1, CLASS_COLOURS)
        dst.update_tags(1, **{f"CLASS_{code}": name for code, name in enumerate(CLASSES)})
        dst.update_tags(
            AREA_OR_POINT="Area",
            **{k: tags[k] for k in ("TAN_PRODUCT", "TAN_FIX", "TAN_SENSOR", "TAN_CLASSES")},
        )
    return path


#: Fields of the track layer: (name, array key or None for derived, description).
TRACK_FIELDS = (
    ("track", "feature id of the planned line"),
    ("distance_m", "distance along the line from its start"),
    ("heading_deg", "heading of the line, clockwise from grid north"),
    ("depth_m", "map depth at the point (positive down)"),
    ("bound_m", "posterior Cramer-Rao bound sqrt(trace(P)) of the position, 2-D RMS"),
    ("worst_axis_m", "1-sigma of the least-known axis"),
    ("worst_axis_azimuth_deg", "direction of that axis, clockwise from grid north"),
    ("fix_bound_m", "bound of a fix from the last window of track alone"),
    ("class", "suitability of that fix: none, poor, fair, good"),
    ("since_good_fix_m", "track distance since the last good fix (the start counts)"),
    ("dead_reckoning_m", "2-D RMS without terrain aiding (drift and the start alone)"),
    ("footprints_off_map", "depths of the last window that fell off the map"),
)


def write_track_gpkg(
    results: Sequence[TrackResult],
    path: str | os.PathLike[str],
    crs: str | None,
    *,
    overwrite: bool = False,
    inputs: Iterable[str | os.PathLike[str]] = (),
    metadata: dict[str, str] | None = None,
) -> Path:
    """Points of every track in one layer ``tan_track`` (see :data:`TRACK_FIELDS`)."""
    from pyogrio import raw

    path = check_suffix(path, TRACK_SUFFIXES, "the track points")
    check_output(path, [Path(p) for p in inputs], overwrite)
    if not results:
        raise OutputError(f"{path}: no track to write")
    cols: dict[str, list[np.ndarray]] = {name: [] for name, _ in TRACK_FIELDS}
    xy = []
    for r in results:
        p = r.points
        n = len(p["x"])
        xy.append(np.column_stack([p["x"], p["y"]]))
        for name, _ in TRACK_FIELDS:
            if name == "track":
                cols[name].append(np.full(n, r.track, dtype=np.int64))
            elif name == "class":
                cols[name].append(np.array([CLASSES[c] for c in p["class_code"]], dtype=object))
            else:
                cols[name].append(np.asarray(p[name]))
    fields = {name: np.concatenate(parts) for name, parts in cols.items()}
    points = np.concatenate(xy)
    wkb = np.array(
        [b"\x01\x01\x00\x00\x00" + np.asarray(q, dtype="<f8").tobytes() for q in points],
        dtype=object,
    )
    meta = {"fields": "; ".join(f"{n}: {d}" for n, d in TRACK_FIELDS), **(metadata or {})}
    with atomic_path(path, overwrite=overwrite) as tmp:
        raw.write(
            str(tmp),
            wkb,
            list(fields.values()),
            list(fields),
            layer="tan_track",
            driver="GPKG",
            geometry_type="Point",
            crs=crs,
            promote_to_multi=False,
            layer_metadata=meta,
            dataset_options={"VERSION": "1.3"},
        )
    return path
