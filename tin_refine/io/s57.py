"""Reading soundings and lines from S-57 chart cells (GDAL's S57 driver via pyogrio).

:func:`read_chart` gives a cell's survey inputs as :class:`~tin_refine.survey.Points` /
:class:`~tin_refine.survey.Lines` (elevation positive up, so a charted depth d is z = -d);
:func:`read_soundings` and :func:`read_lines` are the raw lon/lat/depth arrays. The
horizontal CRS of S-57 is always WGS 84 (EPSG:4326).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import s57_rules
from ..s57_rules import VERTICAL_DATUMS  # noqa: F401 - re-exported
from ..survey import Lines, Points

#: What :func:`read_chart` reads: S-57 object class → (line kind or "soundings", Z field),
#: from the shared catalogue (:mod:`tin_refine.s57_rules`). Soundings and contours carry
#: depths (z = -depth); the coastline, land and dredged-area outlines are 2-D (Z NaN: the
#: pipeline gives the coast its Z, the channel edge takes Z from the surface).
CHART_LAYERS = {
    name: ("soundings" if name == "SOUNDG" else s57_rules.CATALOGUE[name].role,
           "DEPTH" if name == "SOUNDG" else s57_rules.CATALOGUE[name].z_field)
    for name in ("SOUNDG", "DEPCNT", "COALNE", "LNDARE", "DRGARE")
}  # fmt: skip

S57_OPTIONS = ",".join(f"{k}={v}" for k, v in s57_rules.OPEN_OPTIONS.items())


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


def chart_datums(path: str | Path) -> dict[str, str | None]:
    """The cell's datums from its DSPM record: ``sounding_datum`` (SDAT, the datum of
    depths: soundings, contours, dredged depths) and ``vertical_datum`` (VDAT, the datum of
    heights such as coastline elevations), as short names (``"MLLW"``), None if absent."""
    resolved = Path(path).resolve()
    return dict(_chart_datums(str(resolved), resolved.stat().st_mtime_ns))


@functools.lru_cache(maxsize=16)
def _chart_datums(path: str, _mtime: int) -> tuple[tuple[str, str | None], ...]:
    import pyogrio

    try:
        meta, _, _, data = pyogrio.raw.read(path, layer="DSID", read_geometry=False)
    except (RuntimeError, OSError, ValueError):  # no DSID: no datum; readers report the rest
        return (("sounding_datum", None), ("vertical_datum", None))
    fields = [str(f) for f in meta["fields"]]

    def code(name: str) -> str | None:
        if name not in fields or len(data[fields.index(name)]) == 0:
            return None
        return s57_rules.datum_name(data[fields.index(name)][0])

    return (("sounding_datum", code("DSPM_SDAT")), ("vertical_datum", code("DSPM_VDAT")))


def vertical_datum(path: str | Path) -> str | None:
    """The datum the cell's depths refer to (DSPM SDAT; 12 → ``"MLLW"``), for the readers.

    Depths in S-57 are reduced to the sounding datum; VDAT is the datum of heights
    (US4MD81M: SDAT 12 = MLLW, VDAT 16 = MHW). Only depths become Z here, so SDAT is the
    datum of every Z read from a cell; VDAT is the fallback when SDAT is absent.
    """
    datums = chart_datums(path)
    return s57_rules.chart_datum(datums["sounding_datum"], datums["vertical_datum"])


def read_chart(
    path: str | Path, layers: tuple[str, ...] | None = None
) -> dict[str, Points | Lines]:
    """The survey inputs of a chart cell, by S-57 object class (see :data:`CHART_LAYERS`):
    ``SOUNDG`` soundings (z = -depth), ``DEPCNT`` contours (kind ``contour``, z = -VALDCO),
    ``COALNE`` coastline (kind ``coastline``, Z NaN), ``LNDARE`` land rings (kind ``land``)
    and ``DRGARE`` dredged-area outlines (kind ``breakline``, 2-D). Classes the cell lacks
    are left out. Vertical datum: :func:`vertical_datum`; CRS EPSG:4326."""
    from . import layers as layer_io
    from .vector import read_lines as vector_lines
    from .vector import read_points as vector_points

    names = set(layer_io.layer_names(Path(path)))
    out: dict[str, Points | Lines] = {}
    for name in layers or tuple(CHART_LAYERS):
        kind, z_field = CHART_LAYERS[name]
        if name not in names:
            continue
        spec = f"{path}:{name}"
        if kind == "soundings":
            out[name] = vector_points(spec, z_field=z_field, z_positive="down")
        else:
            out[name] = vector_lines(spec, kind, z_field=z_field, z_positive="down")
    return out
