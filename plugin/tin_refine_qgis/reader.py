"""Soundings and lines from QGIS vector layers into the survey model (``Points``/``Lines``).

The QGIS twin of ``tin_refine.io.vector`` (the command line's pyogrio reader): the same
rules and the same one-line messages, read through the QGIS API so that any provider QGIS
opens works (GeoPackage, Shapefile, PostGIS, memory layers, ...). It does not import
``tin_refine.io``, which would pull pyogrio/pyproj/shapely into QGIS.

Sign rule (as the command line's): ``Points.z``/``Lines.z`` are elevations, positive up.
Z from a field named like depth (``depth``, ``VALSOU``, ``dpt`` ...) is positive down unless
the caller says otherwise; Z from the geometry or any other field has no conventional sign,
so it must be stated (``Z_POSITIVE``; a layer may state it as GDAL layer metadata
``z_positive``). A 2-D breakline, coastline or ring has Z = NaN and needs no sign.

A layer of an S-57 cell means what :mod:`tin_refine.s57_rules` says its object class means
(SOUNDG's geometry Z is a depth, DEPCNT's VALDCO, M_COVR counts only CATCOV = 1 ...), and
its datum is the cell's (DSID's DSPM_SDAT, read through QGIS): the command line's rules.

Coordinates stay in the layer's CRS here; :mod:`.working_crs` transforms them.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
from qgis.core import (
    QgsAbstractGeometry,
    QgsCoordinateReferenceSystem,
    QgsCurve,
    QgsCurvePolygon,
    QgsFeature,
    QgsFeatureRequest,
    QgsGeometryCollection,
    QgsPoint,
    QgsProcessingFeatureSource,
    QgsProviderRegistry,
    QgsVectorLayer,
    QgsWkbTypes,
)

from tin_refine import s57_rules
from tin_refine.errors import SurveyError
from tin_refine.field_rules import (
    apply_sign,
    check_finite_z,
    find_field,
    hazard_vertices,
    line_z,
    listing,
    pick_depth_field,
)
from tin_refine.survey import LINE_KINDS, Lines, Points


@dataclass
class LayerInput:
    """One input as the readers need it: where it comes from, its CRS, fields, features."""

    where: str  # "FILE:LAYER" (as the command line names it) or the layer's name
    crs: QgsCoordinateReferenceSystem | None  # None: the layer states no CRS
    fields: list[str]
    numeric: set[str]
    source: QgsProcessingFeatureSource | QgsVectorLayer
    stated: dict[str, str] = field(default_factory=dict)  # z_positive / vertical_datum
    chart: s57_rules.ChartClass | None = None  # the S-57 object class of a cell's layer

    def features(self, *attributes: str | None) -> Iterator[QgsFeature]:
        """The features with ``attributes`` only (or none), geometry validity unchecked:
        our own checks name the feature (a one-vertex breakline is "invalid" to GEOS and
        would otherwise stop the run with Processing's generic message). Features the
        layer's S-57 class does not count (M_COVR with CATCOV 2) are left out."""
        request = QgsFeatureRequest()
        wanted = [a for a in attributes if a is not None]
        only = [name for name, _ in self.chart.only] if self.chart is not None else []
        wanted += [name for name in only if name in self.fields and name not in wanted]
        if not wanted:
            request.setNoAttributes()
        else:
            request.setSubsetOfAttributes(wanted, self.source.fields())
        return (f for f in self._features(request) if self._counts(f, only))

    def _counts(self, feature: QgsFeature, only: list[str]) -> bool:
        if not only:
            return True
        values = {name: _plain(feature.attribute(name)) for name in only if name in self.fields}
        return s57_rules.keeps(self.chart, values)

    def _features(self, request: QgsFeatureRequest) -> Iterator[QgsFeature]:
        if isinstance(self.source, QgsProcessingFeatureSource):
            flag = QgsProcessingFeatureSource.FlagSkipGeometryValidityChecks
            return iter(self.source.getFeatures(request, flag))
        request.setInvalidGeometryCheck(QgsFeatureRequest.GeometryNoCheck)
        return iter(self.source.getFeatures(request))


# --- where an input comes from --------------------------------------------------------------


def source_name(layer: QgsVectorLayer | None, fallback: str = "layer") -> str:
    """``"FILE:LAYER"`` for a file-based layer, as the command line spells its inputs; the
    layer's own name for the others (memory, PostGIS ...)."""
    if layer is None:
        return fallback
    parts = QgsProviderRegistry.instance().decodeUri(layer.providerType(), layer.source())
    path = parts.get("path") or ""
    name = parts.get("layerName") or ""
    if path:
        return f"{path}:{name}" if name else path
    return layer.name() or fallback


def file_path(layer: QgsVectorLayer | None) -> str | None:
    """The file a layer reads, if any (to refuse an output that would overwrite it)."""
    if layer is None:
        return None
    parts = QgsProviderRegistry.instance().decodeUri(layer.providerType(), layer.source())
    return parts.get("path") or None


def chart_class(layer: QgsVectorLayer | None) -> s57_rules.ChartClass | None:
    """The S-57 object class of a layer of a chart cell (``CELL.000|layername=SOUNDG``)."""
    if layer is None or layer.providerType() != "ogr":
        return None
    parts = QgsProviderRegistry.instance().decodeUri("ogr", layer.source())
    return s57_rules.chart_class(parts.get("path") or "", parts.get("layerName") or None)


def chart_datum(layer: QgsVectorLayer) -> str | None:
    """The datum of a cell's depths, from its DSID record read through QGIS
    (:func:`tin_refine.s57_rules.chart_datum`: SDAT, else VDAT)."""
    parts = QgsProviderRegistry.instance().decodeUri("ogr", layer.source())
    dsid = QgsVectorLayer(f"{parts.get('path')}|layername=DSID", "DSID", "ogr")
    if not dsid.isValid():
        return None
    names = [f.name() for f in dsid.fields()]
    for feature in dsid.getFeatures():
        values = {n: _plain(feature.attribute(n)) for n in ("DSPM_SDAT", "DSPM_VDAT") if n in names}
        return s57_rules.chart_datum(values.get("DSPM_SDAT"), values.get("DSPM_VDAT"))
    return None


def stated_metadata(layer: QgsVectorLayer | None, where: str) -> dict[str, str]:
    """What an OGR layer states about its heights as GDAL layer metadata
    (``vertical_datum``, ``z_positive``), as the command line's reader honours it."""
    if layer is None or layer.providerType() != "ogr":
        return {}
    parts = QgsProviderRegistry.instance().decodeUri("ogr", layer.source())
    path, name = parts.get("path"), parts.get("layerName")
    if not path:
        return {}
    try:  # QGIS's own GDAL bindings (python3-gdal), not a pip wheel
        from osgeo import gdal, ogr

        gdal.PushErrorHandler("CPLQuietErrorHandler")
        try:
            ds = ogr.Open(path, 0)
            ogr_layer = None
            if ds is not None:
                ogr_layer = ds.GetLayerByName(name) if name else ds.GetLayer(0)
            metadata = (ogr_layer.GetMetadata() or {}) if ogr_layer is not None else {}
        finally:
            gdal.PopErrorHandler()
    except Exception:  # noqa: BLE001 - metadata is optional
        return {}
    lowered = {str(k).lower(): str(v) for k, v in metadata.items()}
    stated = {k: lowered[k] for k in ("vertical_datum", "z_positive") if lowered.get(k)}
    if stated.get("z_positive") not in (None, "up", "down"):
        raise SurveyError(f"{where}: layer metadata z_positive={stated['z_positive']!r}")
    return stated


def layer_input(
    layer: QgsVectorLayer | None,
    source: QgsProcessingFeatureSource | QgsVectorLayer,
) -> LayerInput:
    """A :class:`LayerInput` over ``source`` (a Processing feature source, which honours
    "selected features only", or a layer); ``layer`` names it and gives its metadata."""
    if isinstance(source, QgsProcessingFeatureSource):
        fallback, crs = source.sourceName(), source.sourceCrs()
    else:
        fallback, crs = source.name(), source.crs()
    where = source_name(layer, fallback)
    fields = source.fields()
    chart = chart_class(layer)
    stated = stated_metadata(layer, where)
    if chart is not None:
        datum = chart_datum(layer)
        if datum and "vertical_datum" not in stated:
            stated["vertical_datum"] = datum
    return LayerInput(
        where=where,
        crs=usable_crs(crs),
        fields=[f.name() for f in fields],
        numeric={f.name() for f in fields if f.isNumeric()},
        source=source,
        stated=stated,
        chart=chart,
    )


# --- readers --------------------------------------------------------------------------------


def read_points(
    inp: LayerInput,
    *,
    z_field: str | None = None,
    z_positive: str | None = None,
    vertical_datum: str | None = None,
    sign_option: str = "Z_POSITIVE",
    field_option: str = "Z_FIELD",
) -> Points:
    """Soundings of a point layer: Z from ``z_field`` when named, else from the layer's
    depth-like field (positive down by default), else from the geometry (sign required).
    MultiPoints are split, every sounding keeping its feature id."""
    _check_sign(z_positive)
    where = inp.where
    z_positive = z_positive or inp.stated.get("z_positive") or _chart_sign(inp, z_field)
    z_from = find_field(inp.fields, z_field, where) if z_field else pick_depth_field(inp.fields)
    if z_from is not None and z_from not in inp.numeric:
        raise SurveyError(f"{where}: field {z_from!r} is not numeric")
    xs, ys, zs, fids, values = [], [], [], [], []
    wrong = empty = None
    n_features = 0
    for feature in inp.features(z_from):
        n_features += 1
        fid = int(feature.id())
        geom = feature.geometry()
        points = _point_parts(geom)
        if points is None:
            if wrong is None:
                wrong = (fid, _type_name(geom))
            continue
        if not points:
            if empty is None:
                empty = fid
            continue
        value = _number(feature.attribute(z_from)) if z_from else np.nan
        for p in points:
            xs.append(p.x())
            ys.append(p.y())
            zs.append(p.z())
            fids.append(fid)
            values.append(value)
    if n_features == 0:
        raise SurveyError(f"{where}: layer is empty")
    if wrong is not None:
        raise SurveyError(
            f"{where}: feature {wrong[0]}: geometry is {wrong[1]}; soundings need points"
        )
    if empty is not None:
        raise SurveyError(f"{where}: feature {empty}: empty geometry")
    fid = np.asarray(fids, dtype=np.int64)
    if z_from is None:
        z = np.asarray(zs, dtype=np.float64)
        if np.isnan(z).all():
            raise SurveyError(
                f"{where}: points have no Z; name a field with {field_option} "
                f"(fields: {listing(inp.fields)})"
            )
    else:
        z = np.asarray(values, dtype=np.float64)
    z = apply_sign(z, z_from, z_positive, where, f"set {sign_option} to up or down")
    check_finite_z(z, fid, where)
    return Points(
        xy=np.ascontiguousarray(np.column_stack([xs, ys]), dtype=np.float64),
        z=np.ascontiguousarray(z),
        fid=fid,
        source=where,
        crs=crs_label(inp.crs),
        vertical_datum=vertical_datum or inp.stated.get("vertical_datum"),
    )


def read_lines(
    inp: LayerInput,
    kind: str,
    *,
    z_positive: str | None = None,
    vertical_datum: str | None = None,
    sign_option: str = "BREAKLINES_Z_POSITIVE",
) -> Lines:
    """Polylines of a layer as :class:`Lines` of ``kind``: LineStrings and multi-lines, 2-D
    or 3-D; polygons give their rings (exterior, then holes); curves are segmentised.
    ``land`` and ``boundary`` need areas or closed lines. Z comes from the geometry; a
    contour takes its depth-like field (``VALDCO``, ``depth`` …) when it has one. A chart
    cell's layer skips features of other primitives (a LNDARE point), as the command line
    does."""
    _check_sign(z_positive)
    if kind not in LINE_KINDS:
        raise SurveyError(
            f"{inp.where}: unknown line kind {kind!r} (kinds: {', '.join(LINE_KINDS)})"
        )
    where = inp.where
    z_positive = z_positive or inp.stated.get("z_positive")
    z_from = pick_depth_field(inp.fields) if kind == "contour" else None
    if z_from is not None and z_from not in inp.numeric:
        raise SurveyError(f"{where}: field {z_from!r} is not numeric")
    pieces: list[np.ndarray] = []
    piece_fid: list[int] = []
    piece_value: list[float] = []
    wrong = open_line = None
    n_features = 0
    for feature in inp.features(z_from):
        fid = int(feature.id())
        geom = feature.geometry()
        found = _linework(geom)
        if found is None and inp.chart is not None:
            continue  # another primitive of the object class
        n_features += 1
        if found is None:
            if wrong is None:
                wrong = (fid, _type_name(geom))
            continue
        lines, rings = found
        closed_only = kind in ("land", "boundary")
        if closed_only and open_line is None and any(map(_is_open, lines)):
            open_line = fid
        value = _number(feature.attribute(z_from)) if z_from else np.nan
        for piece in (*lines, *rings):
            pieces.append(piece)
            piece_fid.append(fid)
            piece_value.append(value)
    if n_features == 0:
        if inp.chart is not None:
            raise SurveyError(
                f"{where}: layer has no features of the needed type ({kind} needs lines or "
                "polygons)"
            )
        raise SurveyError(f"{where}: layer is empty")
    if wrong is not None:
        raise SurveyError(
            f"{where}: feature {wrong[0]}: geometry is {wrong[1]}; {kind} needs lines or polygons"
        )
    if open_line is not None:
        raise SurveyError(
            f"{where}: feature {open_line}: {kind} needs polygons or closed lines; "
            "this line is open"
        )
    counts = np.array([len(p) for p in pieces], dtype=np.int64)
    fid_per_part = np.asarray(piece_fid, dtype=np.int64)
    short = np.flatnonzero(counts < 2)
    if len(short):
        raise SurveyError(
            f"{where}: feature {fid_per_part[short[0]]}: {kind} has fewer than two vertices"
        )
    parts = np.zeros(len(pieces) + 1, dtype=np.int64)
    np.cumsum(counts, out=parts[1:])
    coords = np.concatenate(pieces) if pieces else np.empty((0, 3))
    z = coords[:, 2].copy() if z_from is None else np.repeat(piece_value, counts)
    hint = f"set {sign_option} to up or down"
    z = line_z(z, z_from, z_positive, where, hint, np.repeat(fid_per_part, counts))
    return Lines(
        xy=np.ascontiguousarray(coords[:, :2]),
        z=np.ascontiguousarray(z),
        parts=parts,
        fid=np.ascontiguousarray(fid_per_part),
        kind=kind,
        source=where,
        crs=crs_label(inp.crs),
        vertical_datum=vertical_datum or inp.stated.get("vertical_datum"),
    )


def read_hazards(inp: LayerInput, *, vertical_datum: str | None = None) -> tuple[Points, int]:
    """Charted hazards of a layer (S-57 UWTROC, WRECKS, OBSTRN, or a layer with a depth
    field such as VALSOU) as :class:`Points` with ``hazard`` set, and how many features
    had no depth (left out): the command line's ``--hazards``."""
    where = inp.where
    wanted = inp.chart.z_field if inp.chart is not None and inp.chart.role == "hazard" else None
    z_from = find_field(inp.fields, wanted, where) if wanted else pick_depth_field(inp.fields)
    if z_from is None:
        raise SurveyError(
            f"{where}: hazards need a depth field such as VALSOU (fields: {listing(inp.fields)})"
        )
    coords, feature_ids, values = [], [], []
    n_features = 0
    for feature in inp.features(z_from):
        n_features += 1
        geom = feature.geometry()
        if geom is None or geom.isNull():
            continue
        xyz = _vertices(geom)
        coords.append(xyz)
        feature_ids.append(np.full(len(xyz), int(feature.id()), dtype=np.int64))
        values.append(np.full(len(xyz), _number(feature.attribute(z_from))))
    if n_features == 0:
        raise SurveyError(f"{where}: layer is empty")
    xyz = np.concatenate(coords) if coords else np.empty((0, 3))
    fid = np.concatenate(feature_ids) if feature_ids else np.empty(0, np.int64)
    value = np.concatenate(values) if values else np.empty(0)
    xyz, fid, value, without_depth = hazard_vertices(xyz, fid, value)
    if len(xyz) == 0:
        raise SurveyError(f"{where}: no hazard has a depth ({z_from})")
    sign = inp.chart.z_positive if inp.chart is not None else None
    z = apply_sign(value, z_from, sign, where, "set its sign")
    return (
        Points(
            xy=np.ascontiguousarray(xyz[:, :2]),
            z=np.ascontiguousarray(z),
            fid=fid,
            source=where,
            crs=crs_label(inp.crs),
            vertical_datum=vertical_datum or inp.stated.get("vertical_datum"),
            hazard=True,
        ),
        without_depth,
    )


def _vertices(geom) -> np.ndarray:
    """(n, 3) every vertex of a geometry in order (points, lines, rings)."""
    shape = geom.constGet()
    points = [[v.x(), v.y(), v.z()] for v in shape.vertices()]
    return np.array(points, dtype=np.float64).reshape(-1, 3)


def coast_kind(layer: QgsVectorLayer) -> str:
    """Polygons are land (their inside is land); lines are coastline (the command line's
    rule for ``--coastline``); a cell's class says (LNDARE is land)."""
    chart = chart_class(layer)
    if chart is not None:
        return s57_rules.line_kind(chart, "coastline")
    is_area = layer.geometryType() == QgsWkbTypes.PolygonGeometry
    return "land" if is_area else "coastline"


#: What QGIS's OGR provider reports for a GeoPackage layer stored without a CRS (srs_id 0
#: or -1), where GDAL itself (and so the command line) reports none.
_UNDEFINED_CRS = ("Undefined geographic SRS", "Undefined Cartesian SRS")


def usable_crs(crs: QgsCoordinateReferenceSystem | None) -> QgsCoordinateReferenceSystem | None:
    """The layer's CRS, or None when it has none (invalid, or GeoPackage's "undefined")."""
    if crs is None or not crs.isValid():
        return None
    if not crs.authid() and crs.description() in _UNDEFINED_CRS:
        return None
    return crs


def crs_label(crs: QgsCoordinateReferenceSystem) -> str | None:
    """An authority code (``"EPSG:32618"``) when the CRS has one, else its WKT; None when
    the layer has no CRS."""
    if crs is None or not crs.isValid():
        return None
    return crs.authid() or crs.toWkt(QgsCoordinateReferenceSystem.WKT_PREFERRED)


# --- geometry parts -------------------------------------------------------------------------


def _point_parts(geom) -> list[QgsPoint] | None:
    """The points of a Point/MultiPoint geometry ([] when empty); None for another type."""
    if geom is None or geom.isNull():
        return None
    flat = QgsWkbTypes.flatType(geom.wkbType())
    shape = geom.constGet()
    if flat == QgsWkbTypes.Point:
        return [] if shape.isEmpty() else [shape]
    if flat == QgsWkbTypes.MultiPoint:
        return [shape.geometryN(i) for i in range(shape.numGeometries())]
    return None


def _linework(geom) -> tuple[list[np.ndarray], list[np.ndarray]] | None:
    """Simple lines and polygon rings of a line/polygon geometry, each an (n, 3) array
    (Z NaN when 2-D); None for a geometry of another type."""
    if geom is None or geom.isNull():
        return None
    if QgsWkbTypes.geometryType(geom.wkbType()) not in (
        QgsWkbTypes.LineGeometry,
        QgsWkbTypes.PolygonGeometry,
    ):
        return None
    lines: list[np.ndarray] = []
    rings: list[np.ndarray] = []
    for part in _singles(geom.constGet()):
        if isinstance(part, QgsCurvePolygon):
            if part.exteriorRing() is None or part.isEmpty():
                continue
            rings.append(_curve_xyz(part.exteriorRing()))
            rings.extend(_curve_xyz(part.interiorRing(i)) for i in range(part.numInteriorRings()))
        elif isinstance(part, QgsCurve):
            lines.append(_curve_xyz(part))
    return lines, rings


def _singles(shape: QgsAbstractGeometry) -> Iterator[QgsAbstractGeometry]:
    if isinstance(shape, QgsGeometryCollection):
        for i in range(shape.numGeometries()):
            yield from _singles(shape.geometryN(i))
    else:
        yield shape


def _curve_xyz(curve: QgsCurve) -> np.ndarray:
    """(n, 3) vertices of a curve (arcs segmentised), Z NaN when 2-D: read from the
    curve's ISO WKB with numpy rather than point by point."""
    line = curve if QgsWkbTypes.flatType(curve.wkbType()) == QgsWkbTypes.LineString else None
    if line is None:
        line = curve.curveToLine()
    return wkb_xyz(bytes(line.asWkb()))


def wkb_xyz(blob: bytes) -> np.ndarray:
    """(n, 3) coordinates of one ISO WKB LineString (Z NaN when it has none)."""
    order = "<" if blob[:1] == b"\x01" else ">"
    wkb_type, count = struct.unpack(f"{order}II", blob[1:9])
    has_z = QgsWkbTypes.hasZ(wkb_type)
    dims = 2 + int(has_z) + int(QgsWkbTypes.hasM(wkb_type))
    data = np.frombuffer(blob, dtype=f"{order}f8", count=count * dims, offset=9)
    data = data.reshape(count, dims)
    out = np.full((count, 3), np.nan)
    out[:, :2] = data[:, :2]
    if has_z:
        out[:, 2] = data[:, 2]
    return out


def _is_open(line: np.ndarray) -> bool:
    return len(line) > 0 and not np.array_equal(line[0], line[-1], equal_nan=True)


def _type_name(geom) -> str:
    """The geometry type as the command line names it (shapely's names)."""
    if geom is None or geom.isNull():
        return "no geometry"
    return QgsWkbTypes.displayString(QgsWkbTypes.flatType(geom.wkbType()))


# --- Z and sign -----------------------------------------------------------------------------


def _number(value) -> float:
    """A field value as float; NULL (QVariant) and None as NaN."""
    if value is None:
        return np.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        return np.nan  # a NULL QVariant


def _chart_sign(inp: LayerInput, z_field: str | None) -> str | None:
    """The sign the S-57 catalogue states for the class's own Z (None for another field)."""
    if inp.chart is None or z_field is not None:
        return None
    return inp.chart.z_positive


def _plain(value):
    """A QVariant NULL as None, anything else as it is."""
    if value is None:
        return None
    is_null = getattr(value, "isNull", None)
    if callable(is_null) and is_null():
        return None
    return value


def _check_sign(z_positive: str | None) -> None:
    if z_positive not in (None, "up", "down"):
        raise SurveyError(f"z_positive must be 'up' or 'down', not {z_positive!r}")
