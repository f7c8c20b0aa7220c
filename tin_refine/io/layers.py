"""Input specs (``FILE``, ``FILE:LAYER``, ``SOURCE|layername=LAYER``), layer lookup and
``tin-refine info``.

One place knows which files are text soundings, which are S-57 chart cells (and the open
options those need), which inputs are GDAL data sources rather than files (``PG:…``
connection strings, ``/vsizip/…`` virtual paths) and which field names mean "depth,
positive down".
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

from .. import s57_rules
from ..errors import SurveyError
from ..field_rules import DEPTH_PATTERNS, depth_fields, find_field, is_depth_name, pick_depth_field

#: What pyogrio raises for an unreadable file or layer (its errors are RuntimeErrors).
GDAL_ERRORS = (RuntimeError, OSError, ValueError)

#: Suffixes read by :mod:`tin_refine.io.xyz` rather than by GDAL.
TEXT_SUFFIXES = (".xyz", ".csv", ".txt", ".tsv", ".asc", ".pts", ".dat")

#: GDAL S57 open options (:data:`tin_refine.s57_rules.OPEN_OPTIONS`).
S57_OPEN_OPTIONS = s57_rules.OPEN_OPTIONS

#: How QGIS (and so the plugin's users) name a layer of a data source; a colon cannot
#: stand for that where the source itself has colons (``PG:host=… password=a:b``).
LAYER_SUFFIX = "|layername="
# A GDAL connection string ("PG:", "MSSQL:", "GPKG:" …: two letters or more, so that a
# Windows drive is no prefix) or a virtual file system path.
_GDAL_PREFIX = re.compile(r"(?:[A-Za-z][A-Za-z0-9_]+:|/vsi[a-z0-9_]+/)")
# What a layer name after the last colon of a data source may look like (no "=", no space,
# no slash: those belong to the connection string or the path).
_LAYER_NAME = re.compile(r"[A-Za-z_][\w.\-]*")


class DataSource(str):
    """A GDAL data source that is no plain file (``PG:…``, ``/vsizip/…``): kept as the text
    GDAL wants (a ``Path`` would fold ``//``), with the few ``Path`` features the readers
    use. Whether it opens is for GDAL (or PostGIS) to say."""

    @property
    def suffix(self) -> str:
        return Path(self.split("/")[-1]).suffix if self.startswith("/vsi") else ""

    @property
    def name(self) -> str:
        return self.split("/")[-1] if self.startswith("/vsi") else str(self)

    def exists(self) -> bool:
        return True

    def is_file(self) -> bool:
        return False

    def resolve(self) -> DataSource:
        return self

    def __fspath__(self) -> str:
        return str(self)


def is_gdal_source(text: str | Path) -> bool:
    """A connection string or virtual path (see :class:`DataSource`)."""
    return isinstance(text, DataSource) or bool(_GDAL_PREFIX.match(str(text)))


def is_postgis(path: str | Path) -> bool:
    """A PostgreSQL/PostGIS connection string (``PG:…``), read and written through psycopg:
    the GDAL in pyogrio's wheels has no PostgreSQL driver."""
    return str(path)[:3].upper() == "PG:"


def _source(text: str) -> Path | DataSource:
    return DataSource(text) if is_gdal_source(text) else Path(text)


# Which field names mean "depth, positive down" lives in tin_refine.field_rules (no
# GDAL), shared with the QGIS plugin.
_DEPTH_PATTERNS = DEPTH_PATTERNS
# The readers call these through this module.
__all__ = ["depth_fields", "find_field", "is_depth_name", "pick_depth_field"]


def parse_spec(spec: str | Path) -> tuple[Path, str | None]:
    """Split an input spec into ``(path, layer)``.

    ``"a.gpkg"`` → ``(a.gpkg, None)``; ``"a.gpkg:lines"`` → ``(a.gpkg, "lines")`` when
    ``a.gpkg`` is an existing file; ``"SOURCE|layername=lines"`` (QGIS's spelling) names the
    layer of any source, colons and all. A path that exists as given always wins, so a file
    whose name holds a colon still opens. A GDAL data source (``PG:dbname=survey``,
    ``/vsizip/a.zip/b.gpkg``) comes back as a :class:`DataSource`, its layer after the last
    colon when that is a plain name (``PG:dbname=survey:soundings``). A missing file is
    reported by the reader.
    """
    if isinstance(spec, DataSource):
        return spec, None
    text = str(spec)
    if LAYER_SUFFIX in text:
        source, layer = text.split(LAYER_SUFFIX, 1)
        return _source(source), layer.split("|", 1)[0] or None
    path = Path(text)
    if path.exists() or ":" not in text:
        return (DataSource(text) if is_gdal_source(text) else path), None
    left, layer = text.rsplit(":", 1)
    if is_gdal_source(text):
        if is_gdal_source(left) and _LAYER_NAME.fullmatch(layer) and left[-1:] != ":":
            return DataSource(left), layer
        return DataSource(text), None
    if layer and Path(left).is_file():
        return Path(left), layer
    return path, None


def source_name(path: Path, layer: str | None) -> str:
    """``"FILE:LAYER"`` as messages and ``Points.source`` spell it."""
    return f"{path}:{layer}" if layer else str(path)


def is_text(path: Path) -> bool:
    return path.suffix.lower() in TEXT_SUFFIXES


def is_s57(path: Path) -> bool:
    """An S-57 base cell (``.000``); its updates ``.001`` … are applied by GDAL."""
    return s57_rules.is_cell(str(path))


def open_options(path: Path) -> dict[str, str]:
    """Dataset open options for ``pyogrio`` reads of ``path``."""
    return dict(S57_OPEN_OPTIONS) if is_s57(path) else {}


def check_exists(path: Path) -> None:
    """A one-line SurveyError for a missing input (a directory of shapefiles is fine),
    or a Shapefile missing one of the parts it cannot be read without."""
    if isinstance(path, DataSource):
        return
    if not path.exists():
        raise SurveyError(f"{path}: no such file")
    if path.suffix.lower() == ".shp":
        for suffix, what in ((".shx", "index"), (".dbf", "attribute table")):
            if not any(path.with_suffix(s).exists() for s in (suffix, suffix.upper())):
                part = path.with_suffix(suffix)
                raise SurveyError(f"{path}: the Shapefile's {what} {part} is missing")


def layer_names(path: Path) -> list[str]:
    """Names of the vector layers of ``path`` (GDAL), or a one-line SurveyError."""
    import pyogrio

    check_exists(path)
    if is_postgis(path):
        from . import postgis

        return postgis.layer_names(str(path))
    try:
        layers = pyogrio.list_layers(str(path))
    except GDAL_ERRORS as exc:
        raise SurveyError(f"{path}: cannot open as a vector file: {_one_line(exc)}") from None
    return [str(name) for name in layers[:, 0]]


def choose_layer(path: Path, layer: str | None, default: str | None = None) -> str:
    """The layer to read: the named one, ``default`` when the file has it, or the only one."""
    names = layer_names(path)
    if layer is not None:
        if layer in names:
            return layer
        folded = [n for n in names if n.lower() == layer.lower()]
        if len(folded) == 1:
            return folded[0]
        raise SurveyError(f"{path}: no layer {layer!r} (layers: {_listing(names)})")
    if default is not None and default in names:
        return default
    if len(names) == 1:
        return names[0]
    if not names:
        raise SurveyError(f"{path}: has no layers")
    raise SurveyError(
        f"{path}: has {len(names)} layers ({_listing(names)}); name one as FILE:LAYER"
    )


def crs_string(crs: Any) -> str | None:
    """An authority code (``"EPSG:32618"``) when the CRS has one, else its WKT."""
    if crs is None:
        return None
    import pyproj

    parsed = pyproj.CRS.from_user_input(crs)
    # A GeoPackage written without a CRS points at the spec's "undefined" systems (srs_id
    # -1 / 0), which GDAL hands back as a real-looking CRS: that is no CRS.
    if parsed.name.lower().startswith("undefined"):
        return None
    authority = parsed.to_authority(min_confidence=90)
    if authority is not None:
        return f"{authority[0]}:{authority[1]}"
    # A CRS named "unnamed" (a BAG's WKT, say) matches its EPSG code at a lower
    # confidence; the code is taken only when the two are the same CRS but for names.
    authority = parsed.to_authority(min_confidence=50)
    if authority is not None:
        candidate = pyproj.CRS.from_authority(*authority)
        if candidate.equals(parsed, ignore_axis_order=False):
            return f"{authority[0]}:{authority[1]}"
    return parsed.to_wkt()


def describe(path: str | Path) -> list[dict[str, Any]]:
    """Per layer of ``path``: ``name``, ``geometry_type``, ``crs`` (authority code or
    name), ``features``, ``fields`` and ``z_range`` (``{"source", "min", "max",
    "z_positive"}`` from the first depth-like field, else from geometry Z, else ``None``;
    ``z_positive`` is ``"down"`` for a depth field and ``None`` (unstated) for geometry Z).
    ``z_ranges`` lists every such range. Text soundings give one layer.
    """
    path = path if isinstance(path, DataSource) else _source(str(path))
    check_exists(path)
    if is_text(path):
        from . import xyz

        return [xyz.describe(path)]
    return [_describe_layer(path, name) for name in layer_names(path)]


def read_info(path: Path, layer: str, **kwargs: Any) -> dict[str, Any]:
    """``pyogrio.read_info`` of a layer (PostGIS: :func:`tin_refine.io.postgis.read_info`),
    with the cell's open options."""
    if is_postgis(path):
        from . import postgis

        return postgis.read_info(str(path), layer)
    import pyogrio

    return pyogrio.read_info(str(path), layer=layer, **kwargs, **open_options(path))


def read_raw(path: Path, layer: str, **kwargs: Any) -> tuple:
    """``pyogrio.raw.read`` of a layer (PostGIS: :func:`tin_refine.io.postgis.read_raw`)."""
    if is_postgis(path):
        from . import postgis

        return postgis.read_raw(str(path), layer, **kwargs)
    import pyogrio.raw

    return pyogrio.raw.read(str(path), layer=layer, **kwargs, **open_options(path))


def _describe_layer(path: Path, layer: str) -> dict[str, Any]:
    where = source_name(path, layer)
    try:
        info = read_info(path, layer, force_feature_count=True)
    except GDAL_ERRORS as exc:
        raise SurveyError(f"{where}: unreadable layer: {_one_line(exc)}") from None
    fields = [str(f) for f in info["fields"]]
    geometry_type = info["geometry_type"]
    ranges = []
    depths = depth_fields(fields)
    if depths and info["features"]:
        for name, values in zip(depths, _read_fields(path, layer, depths)):
            ranges.append(_range(name, values, "down"))
    if geometry_type and ("Z" in geometry_type or geometry_type == "Unknown"):
        z = _geometry_z(path, layer) if info["features"] else np.empty(0)
        if np.isfinite(z).any():
            ranges.append(_range("geometry", z, None))
    ranges = [r for r in ranges if r is not None]
    return {
        "name": layer,
        "geometry_type": geometry_type,
        "crs": _crs_label(info["crs"]),
        "features": int(info["features"]),
        "fields": fields,
        "z_range": ranges[0] if ranges else None,
        "z_ranges": ranges,
        "driver": info.get("driver"),
    }


def _read_fields(path: Path, layer: str, names: list[str]) -> list[np.ndarray]:
    meta, _, _, data = read_raw(path, layer, columns=names, read_geometry=False)
    order = [str(f) for f in meta["fields"]]
    out = []
    for name in names:
        try:
            out.append(np.asarray(data[order.index(name)], dtype=np.float64))
        except (TypeError, ValueError):
            out.append(np.empty(0))
    return out


def _geometry_z(path: Path, layer: str) -> np.ndarray:
    import shapely

    _, _, wkb, _ = read_raw(path, layer, columns=[])
    geoms = shapely.from_wkb(wkb, on_invalid="ignore")
    return shapely.get_coordinates(geoms, include_z=True)[:, 2]


def _range(source: str, values: np.ndarray, positive: str | None) -> dict[str, Any] | None:
    finite = values[np.isfinite(values)]
    if len(finite) == 0:
        return None
    return {
        "source": source,
        "min": float(finite.min()),
        "max": float(finite.max()),
        "z_positive": positive,
    }


def _crs_label(crs: str | None) -> str | None:
    if crs is None:
        return None
    if re.fullmatch(r"[A-Za-z]+:\w+", crs):
        return crs
    import pyproj

    parsed = pyproj.CRS.from_user_input(crs)
    authority = parsed.to_authority(min_confidence=70)
    return f"{authority[0]}:{authority[1]}" if authority else parsed.name


def _listing(names: list[str], limit: int = 20) -> str:
    shown = ", ".join(names[:limit])
    return shown + (f", … {len(names) - limit} more" if len(names) > limit else "")


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__
