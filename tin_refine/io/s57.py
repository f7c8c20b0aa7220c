"""Reading soundings and lines from S-57 chart cells (GDAL's S57 driver via pyogrio)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# SPLIT_MULTIPOINT gives one feature per sounding; ADD_SOUNDG_DEPTH adds its depth field.
# RETURN_LINKAGES off and UPDATES=APPLY are the defaults; updates .001… beside the .000
# are applied by GDAL.
S57_OPTIONS = "SPLIT_MULTIPOINT=ON,ADD_SOUNDG_DEPTH=ON"


@dataclass(frozen=True)
class ChartLines:
    """Polylines of one layer: ``vertices`` (K, 2) lon/lat, ``parts`` start offsets
    (P + 1,), and one attribute value per part (``NaN`` when absent)."""

    vertices: np.ndarray
    parts: np.ndarray
    values: np.ndarray


def _gdal_env() -> None:
    import os

    os.environ.setdefault("OGR_S57_OPTIONS", S57_OPTIONS)


def read_soundings(path: str) -> np.ndarray:
    """SOUNDG soundings as (N, 3) lon, lat, depth (metres, positive down)."""
    _gdal_env()
    import pyogrio
    import shapely

    geometry = pyogrio.raw.read(path, layer="SOUNDG")[2]
    geoms = shapely.from_wkb(geometry)
    coords = shapely.get_coordinates(geoms, include_z=True)
    return np.ascontiguousarray(coords, dtype=np.float64)


def read_lines(path: str, layer: str, value_field: str | None = None) -> ChartLines:
    """Line (or polygon-ring) features of ``layer`` as polylines, with ``value_field``."""
    _gdal_env()
    import pyogrio
    import shapely

    meta, _, geometry, fields = pyogrio.raw.read(path, layer=layer)
    geoms = shapely.from_wkb(geometry)
    values_per_feature = np.full(len(geoms), np.nan)
    if value_field is not None:
        names = list(meta["fields"])
        if value_field in names:
            values_per_feature = np.asarray(fields[names.index(value_field)], dtype=float)
    vertices, parts, values = [], [0], []
    for geom, value in zip(geoms, values_per_feature):
        if geom is None:
            continue
        for line in _linework(geom):
            xy = shapely.get_coordinates(line)
            if len(xy) >= 2:
                vertices.append(xy)
                parts.append(parts[-1] + len(xy))
                values.append(value)
    if not vertices:
        return ChartLines(np.empty((0, 2)), np.zeros(1, dtype=np.int64), np.empty(0))
    return ChartLines(
        np.concatenate(vertices), np.asarray(parts, dtype=np.int64), np.asarray(values, dtype=float)
    )


def _linework(geom):
    import shapely

    kind = shapely.get_type_id(geom)
    if kind in (1, 2):  # LineString, LinearRing
        return [geom]
    if kind == 3:  # Polygon: its rings
        return [geom.exterior, *geom.interiors]
    if kind in (5, 6, 7):  # Multi*, collection
        return [ring for part in shapely.get_parts(geom) for ring in _linework(part)]
    return []
