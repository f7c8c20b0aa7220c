"""Input specs (``FILE`` or ``FILE:LAYER``), layer lookup and ``tin-refine info``.

One place knows which files are text soundings, which are S-57 chart cells (and the open
options those need) and which field names mean "depth, positive down".
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SurveyError
from ..field_rules import DEPTH_PATTERNS, depth_fields, find_field, is_depth_name, pick_depth_field

#: What pyogrio raises for an unreadable file or layer (its errors are RuntimeErrors).
GDAL_ERRORS = (RuntimeError, OSError, ValueError)

#: Suffixes read by :mod:`tin_refine.io.xyz` rather than by GDAL.
TEXT_SUFFIXES = (".xyz", ".csv", ".txt", ".tsv", ".asc", ".pts", ".dat")

#: GDAL S57 open options: one feature per sounding, with its depth as a ``DEPTH`` field.
#: Updates (.001 …) beside the .000 are applied by GDAL (``UPDATES=APPLY``, the default).
S57_OPEN_OPTIONS = {"SPLIT_MULTIPOINT": "ON", "ADD_SOUNDG_DEPTH": "ON"}

# Which field names mean "depth, positive down" lives in tin_refine.field_rules (no
# GDAL), shared with the QGIS plugin.
_DEPTH_PATTERNS = DEPTH_PATTERNS
# The readers call these through this module.
__all__ = ["depth_fields", "find_field", "is_depth_name", "pick_depth_field"]


def parse_spec(spec: str | Path) -> tuple[Path, str | None]:
    """Split an input spec into ``(path, layer)``.

    ``"a.gpkg"`` → ``(a.gpkg, None)``; ``"a.gpkg:lines"`` → ``(a.gpkg, "lines")`` when
    ``a.gpkg`` is an existing file. A path that exists as given always wins, so a file
    whose name holds a colon still opens. A missing file is reported by the reader.
    """
    text = str(spec)
    path = Path(text)
    if path.exists() or ":" not in text:
        return path, None
    left, layer = text.rsplit(":", 1)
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
    return path.suffix == ".000"


def open_options(path: Path) -> dict[str, str]:
    """Dataset open options for ``pyogrio`` reads of ``path``."""
    return dict(S57_OPEN_OPTIONS) if is_s57(path) else {}


def check_exists(path: Path) -> None:
    """A one-line SurveyError for a missing input (a directory of shapefiles is fine),
    or a Shapefile missing one of the parts it cannot be read without."""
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
    path = Path(path)
    check_exists(path)
    if is_text(path):
        from . import xyz

        return [xyz.describe(path)]
    return [_describe_layer(path, name) for name in layer_names(path)]


def _describe_layer(path: Path, layer: str) -> dict[str, Any]:
    import pyogrio

    where = source_name(path, layer)
    try:
        info = pyogrio.read_info(
            str(path), layer=layer, force_feature_count=True, **open_options(path)
        )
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
    import pyogrio

    meta, _, _, data = pyogrio.raw.read(
        str(path), layer=layer, columns=names, read_geometry=False, **open_options(path)
    )
    order = [str(f) for f in meta["fields"]]
    out = []
    for name in names:
        try:
            out.append(np.asarray(data[order.index(name)], dtype=np.float64))
        except (TypeError, ValueError):
            out.append(np.empty(0))
    return out


def _geometry_z(path: Path, layer: str) -> np.ndarray:
    import pyogrio
    import shapely

    _, _, wkb, _ = pyogrio.raw.read(str(path), layer=layer, columns=[], **open_options(path))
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
