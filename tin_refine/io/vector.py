"""Soundings and lines from OGR vector layers (pyogrio → numpy, shapely 2 for the parts).

No Python loop runs over features: geometries come as one WKB array, shapely splits
multi-parts and polygon rings with ``return_index`` so every vertex keeps its feature id,
and Z comes from the geometry or from one field column.

Sign rule (``z_positive``): ``Points.z`` / ``Lines.z`` are elevations, positive up. Z from
a field named like depth (``depth``, ``DEPTH``, ``dpt``, ``VALSOU``, ``VALDCO``, ``DRVAL1``,
``sounding`` …) is taken as positive down unless ``z_positive`` says otherwise; Z from the
geometry or from any other field has no conventional sign, so ``z_positive`` must be given.
A 2-D breakline, coastline or ring has Z = NaN and needs no sign.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import s57_rules
from ..errors import SurveyError
from ..field_rules import apply_sign, check_finite_z, hazard_vertices, line_z, listing
from ..survey import LINE_KINDS, Lines, Points
from . import layers

# How the command line states a sign (the QGIS plugin names its parameter instead).
_SIGN_OPTION = "pass --z-positive up or down"

# shapely.get_type_id codes.
_POINT, _LINESTRING, _LINEARRING, _POLYGON = 0, 1, 2, 3
_MULTIPOINT, _MULTILINESTRING, _MULTIPOLYGON = 4, 5, 6
_TYPE_NAMES = {
    0: "Point",
    1: "LineString",
    2: "LinearRing",
    3: "Polygon",
    4: "MultiPoint",
    5: "MultiLineString",
    6: "MultiPolygon",
    7: "GeometryCollection",
}
_POINT_TYPES = (_POINT, _MULTIPOINT)
_LINE_TYPES = (_LINESTRING, _LINEARRING, _MULTILINESTRING)
_AREA_TYPES = (_POLYGON, _MULTIPOLYGON)

#: The S-57 object class read when a chart cell is given without a layer.
S57_DEFAULT_LAYERS = {
    "soundings": "SOUNDG",
    "contour": "DEPCNT",
    "coastline": "COALNE",
    "land": "LNDARE",
    "breakline": "DRGARE",
    "boundary": "M_COVR",
    "coverage": "M_COVR",
    "hazard": "UWTROC",
}


@dataclass
class _Layer:
    """One layer read: geometries, feature ids and the one field asked for."""

    path: Path
    name: str
    source: str
    fields: list[str]
    geoms: np.ndarray | None  # None when ``coords`` came straight from the WKB
    fid: np.ndarray
    values: np.ndarray | None
    crs: str | None
    s57: bool
    coords: np.ndarray | None = None  # (N, 3) x, y, z (NaN for 2-D) of single points


def read_points(
    spec: str | Path,
    *,
    z_field: str | None = None,
    z_positive: str | None = None,
    vertical_datum: str | None = None,
    assume_crs: str | None = None,
) -> Points:
    """Soundings of a point layer (``"FILE"`` or ``"FILE:LAYER"``) as :class:`Points`.

    Z comes from ``z_field`` when named; else from the layer's depth-like field when it has
    one (positive down by default); else from the geometry (``z_positive`` required).
    MultiPoints are split, every sounding keeping its feature id. Text files (``.xyz``,
    ``.csv`` …) go to :func:`tin_refine.io.xyz.read_xyz`, gridded surveys (``.bag``,
    ``.tif``) to :func:`tin_refine.io.raster_points.read_raster_points`; S-57 cells
    default to ``SOUNDG``.
    ``assume_crs`` is used when the file states no CRS (the file's own CRS wins).
    """
    _check_sign(z_positive)
    path, layer_name = layers.parse_spec(spec)
    from .raster_points import is_raster, read_raster_points

    if is_raster(path):
        return read_raster_points(path, z_field=z_field, z_positive=z_positive,
                                  vertical_datum=vertical_datum, assume_crs=assume_crs)  # fmt: skip
    if layers.is_text(path):
        from . import xyz

        return xyz.read_xyz(
            path,
            z_field=z_field,
            z_positive=z_positive,
            vertical_datum=vertical_datum,
            assume_crs=assume_crs,
        )
    fields, name, stated = _layer_fields(path, layer_name, S57_DEFAULT_LAYERS["soundings"])
    entry = s57_rules.chart_class(str(path), name)
    z_positive = z_positive or stated.get("z_positive") or _chart_sign(entry, z_field)
    where = layers.source_name(path, name)
    z_from = _points_z_source(fields, z_field, where)
    layer = _read(path, name, z_from, assume_crs, points=True)
    if layer.coords is not None:
        coords, index = layer.coords, np.arange(len(layer.coords))
        _check_not_empty(coords, layer)
    else:
        _check_geometries(layer, _POINT_TYPES, "soundings need points")
        coords, index = _coordinates(layer.geoms)
    if z_from is None:
        z = coords[:, 2]
        if np.isnan(z).all():
            raise SurveyError(
                f"{where}: points have no Z; name a field with --z-field (fields: {listing(fields)})"
            )
    else:
        z = layer.values[index]
    fid = layer.fid[index]
    z = apply_sign(z, z_from, z_positive, where, _SIGN_OPTION)
    check_finite_z(z, fid, where)
    return Points(
        xy=np.ascontiguousarray(coords[:, :2]),
        z=np.ascontiguousarray(z),
        fid=fid,
        source=where,
        crs=layer.crs,
        vertical_datum=vertical_datum or stated.get("vertical_datum") or _chart_datum(layer),
        uncertainty=_stated_uncertainty(path, name, fields, layer.fid, index, where),
    )


def _stated_uncertainty(
    path: Path, name: str, fields: list[str], fid: np.ndarray, index: np.ndarray, where: str
) -> np.ndarray | None:
    """Each sounding's own 95 % uncertainty from the layer's ``uncertainty``/``tpu``/
    ``souacc`` field (:data:`~tin_refine.field_rules.UNCERTAINTY_NAMES`), or None."""
    from ..field_rules import check_uncertainty, uncertainty_field

    field = uncertainty_field(fields)
    if field is None:
        return None
    import pyogrio

    _, _, _, data = pyogrio.raw.read(
        str(path), layer=name, columns=[field], read_geometry=False, **layers.open_options(path)
    )
    values = np.asarray(data[0], dtype=np.float64)
    return check_uncertainty(values[index], fid[index], field, where)


def read_lines(
    spec: str | Path,
    kind: str,
    *,
    z_field: str | None = None,
    z_positive: str | None = None,
    vertical_datum: str | None = None,
    assume_crs: str | None = None,
) -> Lines:
    """Polylines of a layer as :class:`Lines` of ``kind`` (one of ``LINE_KINDS``).

    LineStrings and MultiLineStrings, 2-D or 3-D; Polygons give their rings (exterior and
    holes). ``land`` and ``boundary`` need areas (or closed lines). Z: ``z_field`` when
    named; a contour takes its depth-like field (``VALDCO``, ``depth`` …) or else its
    geometry Z; other kinds take geometry Z when the geometry has it and are 2-D (Z NaN)
    otherwise. S-57 cells default to the layer of the kind (``DEPCNT``, ``COALNE``,
    ``LNDARE``, ``DRGARE``) and skip features of other primitives (a LNDARE point).
    """
    _check_sign(z_positive)
    if kind not in LINE_KINDS:
        raise SurveyError(f"{spec}: unknown line kind {kind!r} (kinds: {', '.join(LINE_KINDS)})")
    path, layer_name = layers.parse_spec(spec)
    if layers.is_text(path):
        raise SurveyError(f"{path}: a text file holds soundings, not {kind} lines")
    fields, name, stated = _layer_fields(path, layer_name, S57_DEFAULT_LAYERS.get(kind))
    entry = s57_rules.chart_class(str(path), name)
    z_positive = z_positive or stated.get("z_positive") or _chart_sign(entry, z_field)
    where = layers.source_name(path, name)
    z_from = _lines_z_source(fields, z_field, kind, where)
    if z_from is None and entry is not None and kind == "contour" and entry.z_field in fields:
        z_from = entry.z_field
    layer = _read(path, name, z_from, assume_crs, kind, only=entry.only if entry else ())
    allowed = _LINE_TYPES + _AREA_TYPES
    _check_geometries(layer, allowed, f"{kind} needs lines or polygons")
    pieces, piece_feature = _linework(layer, kind, where)
    coords, index = _coordinates(pieces)
    counts = np.bincount(index, minlength=len(pieces))
    _check_vertex_counts(counts, layer.fid[piece_feature], kind, where)
    parts = np.zeros(len(pieces) + 1, dtype=np.int64)
    np.cumsum(counts, out=parts[1:])
    fid_per_part = layer.fid[piece_feature]
    vertex_fid = fid_per_part[index]
    if z_from is None:
        z = coords[:, 2]  # NaN for 2-D geometries
        if kind == "contour" and np.isnan(z).all():
            raise SurveyError(
                f"{where}: contour has no Z; name its depth field with --z-field "
                f"(fields: {listing(fields)})"
            )
    else:
        z = layer.values[piece_feature][index]
    z = line_z(z, z_from, z_positive, where, _SIGN_OPTION, vertex_fid)
    return Lines(
        xy=np.ascontiguousarray(coords[:, :2]),
        z=np.ascontiguousarray(z),
        parts=parts,
        fid=np.ascontiguousarray(fid_per_part),
        kind=kind,
        source=where,
        crs=layer.crs,
        vertical_datum=vertical_datum or stated.get("vertical_datum") or _chart_datum(layer),
    )


def read_hazards(
    spec: str | Path,
    *,
    z_field: str | None = None,
    vertical_datum: str | None = None,
    assume_crs: str | None = None,
) -> tuple[Points, int]:
    """Charted hazards of a layer (S-57 ``UWTROC``, ``WRECKS``, ``OBSTRN``, or any layer
    with a depth-like field such as ``VALSOU``) as :class:`Points` with ``hazard`` set,
    and how many features were left out for having no depth.

    Every vertex of a feature is a hazard at the feature's least depth: a rock or a wreck
    drawn as a point, an obstruction's outline. ``VALSOU`` is positive down. A feature
    without a value (a wreck of unknown depth) gives no Z and is left out, counted.
    """
    path, layer_name = layers.parse_spec(spec)
    if layers.is_text(path):
        raise SurveyError(f"{path}: hazards are read from vector layers (S-57 UWTROC ...)")
    fields, name, stated = _layer_fields(path, layer_name, S57_DEFAULT_LAYERS["hazard"])
    where = layers.source_name(path, name)
    entry = s57_rules.chart_class(str(path), name)
    wanted = z_field or (entry.z_field if entry is not None and entry.role == "hazard" else None)
    z_from = layers.find_field(fields, wanted, where) if wanted else layers.pick_depth_field(fields)
    if z_from is None:
        raise SurveyError(
            f"{where}: hazards need a depth field such as VALSOU (fields: {listing(fields)})"
        )
    layer = _read(path, name, z_from, assume_crs, "hazard")
    geoms = layer.geoms
    if geoms is None:  # single points read straight from the WKB
        coords, index = layer.coords, np.arange(len(layer.coords))
    else:
        coords, index = _coordinates(geoms)
    coords, index, value, without_depth = hazard_vertices(coords, index, layer.values[index])
    if len(coords) == 0:
        raise SurveyError(f"{where}: no hazard has a depth ({z_from})")
    fid = layer.fid[index]
    z = apply_sign(value, z_from, entry.z_positive if entry else None, where, _SIGN_OPTION)
    return (
        Points(
            xy=np.ascontiguousarray(coords[:, :2]),
            z=np.ascontiguousarray(z),
            fid=fid,
            source=where,
            crs=layer.crs,
            vertical_datum=vertical_datum or stated.get("vertical_datum") or _chart_datum(layer),
            hazard=True,
        ),
        without_depth,
    )


# --- layer access -------------------------------------------------------------------------


def _layer_fields(
    path: Path, layer: str | None, s57_default: str | None
) -> tuple[list[str], str, dict[str, str]]:
    """Field names and name of the layer to read, and what its metadata states about Z.

    A layer may state its own ``vertical_datum`` and ``z_positive`` (``up``/``down``) as
    layer metadata (GeoPackage metadata, as the bundled samples do); an argument given by
    the caller wins over them.
    """
    default = s57_default if layers.is_s57(path) else None
    name = layers.choose_layer(path, layer, default)
    where = layers.source_name(path, name)
    try:
        info = layers.read_info(path, name)
    except layers.GDAL_ERRORS as exc:
        raise SurveyError(f"{where}: unreadable layer: {layers._one_line(exc)}") from None
    if info["geometry_type"] is None:
        raise SurveyError(f"{where}: layer has no geometry")
    metadata = {str(k).lower(): str(v) for k, v in (info.get("layer_metadata") or {}).items()}
    stated = {k: metadata[k] for k in ("vertical_datum", "z_positive") if metadata.get(k)}
    if stated.get("z_positive") not in (None, "up", "down"):
        raise SurveyError(f"{where}: layer metadata z_positive={stated['z_positive']!r}")
    return [str(f) for f in info["fields"]], name, stated


def _read(
    path: Path,
    name: str,
    z_field: str | None,
    assume_crs: str | None,
    what: str = "line",
    *,
    points: bool = False,
    only: tuple[tuple[str, int], ...] = (),
) -> _Layer:
    import shapely

    where = layers.source_name(path, name)
    columns = [z_field] if z_field else []
    columns += [field for field, _ in only if field not in columns]
    try:
        if _use_arrow() and not layers.is_postgis(path):
            meta, fid, wkb, data, coords = _read_arrow(path, name, columns, points)
        else:
            meta, fid, wkb, data = layers.read_raw(path, name, columns=columns, return_fids=True)
            coords = _single_points(wkb) if points else None
    except layers.GDAL_ERRORS as exc:
        raise SurveyError(f"{where}: unreadable layer: {layers._one_line(exc)}") from None
    if only:
        # Features a chart class does not count (M_COVR with CATCOV 2: "no coverage").
        keep = np.ones(len(fid), dtype=bool)
        for field, wanted in only:
            values = np.asarray(data[columns.index(field)], dtype=np.float64)
            keep &= values == wanted
        fid = np.asarray(fid)[keep]
        wkb = None if wkb is None else np.asarray(wkb, dtype=object)[keep]
        coords = None if coords is None else coords[keep]
        data = [np.asarray(d)[keep] for d in data]
    if len(fid) == 0:
        raise SurveyError(f"{where}: layer is empty")
    fid = np.asarray(fid, dtype=np.int64)
    geoms = None
    if coords is None:
        try:
            geoms = shapely.from_wkb(wkb)
        except shapely.errors.GEOSException:
            _report_bad_wkb(wkb, fid, where, what)
            raise
    values = None
    if z_field:
        try:
            values = np.asarray(data[0], dtype=np.float64)
        except (TypeError, ValueError):
            raise SurveyError(f"{where}: field {z_field!r} is not numeric") from None
    crs = layers.crs_string(meta["crs"]) if meta["crs"] else assume_crs
    return _Layer(
        path,
        name,
        where,
        [str(f) for f in meta["fields"]],
        geoms,
        fid,
        values,
        crs,
        layers.is_s57(path),
        coords,
    )


#: Read through GDAL's columnar (Arrow) interface when pyarrow is installed: for a
#: GeoPackage of a million soundings it takes a tenth of the time of feature-by-feature
#: reading, which also builds a Python bytes object per feature. Tests switch it off to
#: check that both paths read the same.
USE_ARROW: bool | None = None


def _use_arrow() -> bool:
    global USE_ARROW
    if USE_ARROW is None:
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            USE_ARROW = False
        else:
            USE_ARROW = True
    return USE_ARROW


def _read_arrow(path: Path, name: str, columns: list[str], points: bool):
    """Like ``pyogrio.raw.read(..., return_fids=True)`` through Arrow: ``(meta, fid, wkb,
    data, coords)``. For a points layer whose features are all single little-endian points
    the coordinates come straight from the WKB buffer (``coords``; ``wkb`` None, no object
    per feature); otherwise ``coords`` is None and ``wkb`` the WKB objects."""
    import pyogrio.raw

    meta, table = pyogrio.raw.read_arrow(
        str(path), layer=name, columns=columns, return_fids=True, **layers.open_options(path)
    )
    names = table.schema.names
    fid_name = meta.get("fid_column") or "OGC_FID"
    fid = table.column(fid_name).to_numpy() if fid_name in names else np.arange(table.num_rows)
    data = [
        table.column(c).to_numpy(zero_copy_only=False) if c in names else np.array([])
        for c in columns
    ]
    geometry = table.column(meta.get("geometry_name") or "wkb_geometry").combine_chunks()
    coords = _arrow_single_points(geometry) if points else None
    wkb = _wkb_objects(geometry) if coords is None else None
    return meta, fid, wkb, data, coords


def _arrow_single_points(geometry) -> np.ndarray | None:
    """:func:`_single_points` on an Arrow binary column, without per-feature objects."""
    if geometry.null_count or len(geometry) == 0:
        return None
    width = 8 if str(geometry.type) == "large_binary" else 4
    _, offsets, values = geometry.buffers()
    start = geometry.offset
    off = np.frombuffer(offsets, dtype=f"<i{width}")[start : start + len(geometry) + 1]
    sizes = np.diff(off)
    for size, dtype, types in ((21, _WKB_POINT, (1,)), (29, _WKB_POINT_Z, (1001, 0x80000001))):
        if not (sizes == size).all():
            continue
        records = np.frombuffer(values, dtype=dtype, count=len(sizes), offset=int(off[0]))
        return _point_records(records, size, types)
    return None


def _wkb_objects(geometry) -> np.ndarray:
    """An Arrow binary column as the object array of bytes (None where null) pyogrio's
    feature reader returns."""
    return np.asarray(geometry.to_numpy(zero_copy_only=False), dtype=object)


# WKB of one point: byte order 1 (little-endian), type, coordinates. 2-D points are type 1;
# 3-D ones ISO type 1001 or GDAL's 2.5D flag 0x80000001.
_WKB_POINT = np.dtype([("order", "u1"), ("type", "<u4"), ("xy", "<f8", (2,))])
_WKB_POINT_Z = np.dtype([("order", "u1"), ("type", "<u4"), ("xyz", "<f8", (3,))])


def _single_points(wkb: np.ndarray) -> np.ndarray | None:
    """(N, 3) coordinates read straight from the WKB when every feature is one
    little-endian Point, all 2-D or all 3-D; None otherwise (shapely then parses them).

    The common case (soundings) skips building a million GEOS points: from_wkb costs more
    than the GDAL read itself there.
    """
    try:
        lengths = np.fromiter(map(len, wkb), dtype=np.int64, count=len(wkb))
    except TypeError:  # a missing geometry (None)
        return None
    for size, dtype, types in ((21, _WKB_POINT, (1,)), (29, _WKB_POINT_Z, (1001, 0x80000001))):
        if not (lengths == size).all():
            continue
        return _point_records(np.frombuffer(b"".join(wkb), dtype=dtype), size, types)
    return None


def _point_records(records: np.ndarray, size: int, types: tuple[int, ...]) -> np.ndarray | None:
    """(N, 3) coordinates of WKB point records, None unless all are little-endian points of
    one of ``types``."""
    if not ((records["order"] == 1).all() and np.isin(records["type"], types).all()):
        return None
    if size == 21:
        return np.column_stack([records["xy"], np.full(len(records), np.nan)])
    return np.array(records["xyz"], dtype=np.float64)


def _check_not_empty(coords: np.ndarray, layer: _Layer) -> None:
    """An empty point is POINT (NaN NaN) in WKB."""
    empty = np.isnan(coords[:, 0]) | np.isnan(coords[:, 1])
    if empty.any():
        first = int(np.flatnonzero(empty)[0])
        raise SurveyError(f"{layer.source}: feature {layer.fid[first]}: empty geometry")


def _report_bad_wkb(wkb: np.ndarray, fid: np.ndarray, where: str, what: str) -> None:
    """Name the first feature GEOS could not read; a one-vertex line is the usual one."""
    import shapely

    parsed = shapely.from_wkb(wkb, on_invalid="ignore")
    given = np.array([w is not None for w in wkb], dtype=bool)  # error path only
    bad = np.flatnonzero(given & shapely.is_missing(parsed))
    if len(bad) == 0:
        return
    first = int(bad[0])
    blob = bytes(wkb[first])
    order = "<" if blob[:1] == b"\x01" else ">"
    geometry_type = int(np.frombuffer(blob[1:5], dtype=f"{order}u4")[0]) % 1000
    if geometry_type in (2, 5):
        raise SurveyError(f"{where}: feature {fid[first]}: {what} has fewer than two vertices")
    raise SurveyError(f"{where}: feature {fid[first]}: unreadable geometry")


def _check_geometries(layer: _Layer, allowed: tuple[int, ...], need: str) -> None:
    """Null/empty or wrong-type geometries are refused, naming the first feature; an S-57
    layer instead drops features of other primitives (an object class may be point, line
    or area, e.g. a LNDARE islet drawn as a point)."""
    import shapely

    types = shapely.get_type_id(layer.geoms)  # -1 for None
    wrong = ~np.isin(types, allowed)
    if layer.s57 and wrong.any():
        keep = ~wrong
        layer.geoms, layer.fid = layer.geoms[keep], layer.fid[keep]
        if layer.values is not None:
            layer.values = layer.values[keep]
        if len(layer.geoms) == 0:
            raise SurveyError(f"{layer.source}: layer has no features of the needed type ({need})")
        types = types[keep]
        wrong = wrong[keep]
    if wrong.any():
        first = int(np.flatnonzero(wrong)[0])
        kind = _TYPE_NAMES.get(int(types[first]), "no geometry")
        raise SurveyError(f"{layer.source}: feature {layer.fid[first]}: geometry is {kind}; {need}")
    empty = shapely.is_empty(layer.geoms)
    if empty.any() and allowed == _POINT_TYPES:
        first = int(np.flatnonzero(empty)[0])
        raise SurveyError(f"{layer.source}: feature {layer.fid[first]}: empty geometry")


def _linework(layer: _Layer, kind: str, where: str) -> tuple[np.ndarray, np.ndarray]:
    """Simple lines and rings of every feature, and the feature index of each."""
    import shapely

    singles, feature = shapely.get_parts(layer.geoms, return_index=True)
    types = shapely.get_type_id(singles)
    is_area = types == _POLYGON
    lines, line_feature = singles[~is_area], feature[~is_area]
    if kind in ("land", "boundary") and len(lines):
        start = shapely.get_point(lines, 0)
        end = shapely.get_point(lines, -1)
        open_ = ~shapely.equals_exact(start, end, tolerance=0.0) & ~shapely.is_empty(lines)
        if open_.any():
            first = layer.fid[line_feature[np.flatnonzero(open_)[0]]]
            raise SurveyError(
                f"{where}: feature {first}: {kind} needs polygons or closed lines; "
                "this line is open"
            )
    rings, ring_of = shapely.get_rings(singles[is_area], return_index=True)
    ring_feature = feature[is_area][ring_of]
    # Keep each feature's pieces together and in order: lines first, then rings, by feature.
    pieces = np.concatenate([lines, rings])
    piece_feature = np.concatenate([line_feature, ring_feature])
    order = np.argsort(piece_feature, kind="stable")
    return pieces[order], piece_feature[order]


def _coordinates(geoms: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    import shapely

    coords, index = shapely.get_coordinates(geoms, include_z=True, return_index=True)
    return np.asarray(coords, dtype=np.float64), np.asarray(index, dtype=np.int64)


# --- Z and sign ---------------------------------------------------------------------------


def _points_z_source(fields: list[str], z_field: str | None, where: str) -> str | None:
    """The field Z comes from (None: the geometry)."""
    if z_field is not None:
        return layers.find_field(fields, z_field, where)
    return layers.pick_depth_field(fields)


def _lines_z_source(fields: list[str], z_field: str | None, kind: str, where: str) -> str | None:
    if z_field is not None:
        return layers.find_field(fields, z_field, where)
    if kind == "contour":
        return layers.pick_depth_field(fields)
    return None


def _chart_sign(entry: s57_rules.ChartClass | None, z_field: str | None) -> str | None:
    """The sign the S-57 catalogue states for a class's own Z (None for another field)."""
    if entry is None or z_field is not None:
        return None
    return entry.z_positive


def _check_sign(z_positive: str | None) -> None:
    if z_positive not in (None, "up", "down"):
        raise SurveyError(f"z_positive must be 'up' or 'down', not {z_positive!r}")


def _check_vertex_counts(counts: np.ndarray, fid: np.ndarray, kind: str, where: str) -> None:
    short = counts < 2
    if short.any():
        first = int(np.flatnonzero(short)[0])
        raise SurveyError(f"{where}: feature {fid[first]}: {kind} has fewer than two vertices")


def _chart_datum(layer: _Layer) -> str | None:
    if not layer.s57:
        return None
    from . import s57

    return s57.vertical_datum(str(layer.path))
