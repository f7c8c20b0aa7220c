"""A TIN back from QGIS layers: the triangles layer (PolygonZ) that ``tin-refine build`` and
``tin_refine:buildtin`` write, and optionally their vertices layer (PointZ with ``source``).

The QGIS twin of the command line's TIN readers (``tin_refine/io/read_tin.py``,
``tin_refine/cli/contours.py``), read through the QGIS API so any provider works. Rules:

- Every feature of the triangles layer must be one triangle: a Polygon (or a MultiPolygon
  of one part) with Z, one closed ring of four points, no holes. Anything else is "not a
  TIN layer", naming the feature.
- Vertices are the distinct (x, y) of the rings' corners, matched by exact coordinates
  (the writers store every corner from the same float64 values); Z comes from the
  geometry, elevation positive up, and one (x, y) must have one Z.
- Triangles keep their layer order and their ring's corner order; a clockwise ring (a TIN
  from another tool) is turned round, as the command line's contour reader does.
- With a vertices layer (same CRS), each corner must be one of its points; the vertices
  take that layer's feature order and its ``source`` (``sounding``, ``breakline``, ...),
  so the TIN is the command line's vertex for vertex; its ``contributor`` field, where it
  has one, names each vertex's input (the DEM's contributor band). **Without it no vertex
  is known as a sounding**: they are stored as ``steiner``, and a DEM then takes every
  vertex as data (``tin_refine.products.grid.data_vertices``): the uncertainty model is
  fitted on them and distances are measured from them; no cell is flagged 1
  (measured-adjacent).
- A layer that states its heights as GDAL layer metadata (``z_positive``, as the command
  line's GeoPackage does) must say ``up``; its ``vertical_datum`` is carried along.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from qgis.core import (
    QgsCoordinateReferenceSystem,
    QgsMultiPolygon,
    QgsPolygon,
    QgsProcessingFeatureSource,
    QgsVectorLayer,
    QgsWkbTypes,
)

from tin_refine.attributes import codes_of
from tin_refine.errors import SurveyError
from tin_refine.survey import VERTEX_SOURCES, SurfaceTin

from . import reader

# One triangle as QGIS writes it: ISO WKB PolygonZ, little-endian, one ring of 4 points.
_TRIANGLE_Z = np.dtype(
    [("order", "u1"), ("type", "<u4"), ("rings", "<u4"), ("points", "<u4"), ("xyz", "<f8", (4, 3))]
)
_POLYGON_Z_CODES = (1003, 0x80000003)  # ISO and the old 2.5-D flag
_UNMEASURED = VERTEX_SOURCES.index("steiner")


@dataclass
class TinLayer:
    """The TIN read back, where it came from and what the reader noticed."""

    tin: SurfaceTin
    crs: QgsCoordinateReferenceSystem
    where: str
    has_sources: bool
    notes: list[str]


def read_tin(
    layer: QgsVectorLayer | None,
    source: QgsProcessingFeatureSource | QgsVectorLayer,
    vertices_layer: QgsVectorLayer | None = None,
    vertices_source: QgsProcessingFeatureSource | QgsVectorLayer | None = None,
    *,
    vertical_datum: str | None = None,
    cancel: Callable[[], bool] = lambda: False,
    sources_wanted: bool = True,
) -> TinLayer:
    """The :class:`SurfaceTin` of a triangles layer (see the module notes)."""
    inp = reader.layer_input(layer, source)
    where = inp.where
    if inp.crs is None:
        raise SurveyError(f"{where}: no CRS; set the layer's CRS")
    _check_polygon_layer(source, where)
    corners, fids = _triangle_corners(inp, where, cancel)
    xy = np.ascontiguousarray(corners[:, :, :2].reshape(-1, 2)) + 0.0  # -0.0 -> 0.0
    z_all = np.ascontiguousarray(corners[:, :, 2].reshape(-1))
    finite = np.isfinite(xy).all(axis=1) & np.isfinite(z_all)
    if not finite.all():
        bad = fids[int(np.flatnonzero(~finite)[0]) // 3]
        raise SurveyError(f"{where}: feature {bad}: a corner is not finite (Z is NaN?)")
    keys = xy.view("V16").ravel()
    unique, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    z = z_all[first]
    clash = np.flatnonzero(z_all != z[inverse])
    if len(clash):
        k = int(clash[0])
        raise SurveyError(
            f"{where}: feature {fids[k // 3]}: vertex ({xy[k, 0]!r}, {xy[k, 1]!r}) has two "
            f"Z values ({z[inverse[k]]!r} and {z_all[k]!r}); not a TIN layer"
        )
    notes: list[str] = []
    stated = dict(inp.stated)
    if vertices_source is not None:
        # vertex order: the vertices layer's feature order (the command line's numbering)
        sort_key, source_codes, contributor, vstated = _vertex_table(
            vertices_layer, vertices_source, inp.crs, unique, xy[first], where
        )
        stated = {**vstated, **stated}
    else:
        sort_key, source_codes = first, None  # vertex order: first appearance in the rings
        contributor = None
        if sources_wanted:
            notes.append(
                "no vertices layer: no vertex is known as a sounding (a DEM takes every "
                "vertex as data for its uncertainty model; no cell is flagged 1)"
            )
    if stated.get("z_positive", "up") != "up":
        raise SurveyError(f"{where}: Z is not elevation positive up (z_positive=down)")
    order = np.argsort(sort_key, kind="stable")  # new vertex k is distinct corner order[k]
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order))
    vertices = np.ascontiguousarray(xy[first][order])
    triangles = rank[inverse].reshape(-1, 3)
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    clockwise = cross < 0
    if clockwise.any():
        triangles[clockwise] = triangles[clockwise][:, ::-1]
        notes.append(f"{int(clockwise.sum())} clockwise triangles turned round")
    if source_codes is None:
        codes = np.full(len(vertices), _UNMEASURED, dtype=np.uint8)
    else:
        codes = np.ascontiguousarray(source_codes[order])
    datum = vertical_datum or stated.get("vertical_datum")
    tin = SurfaceTin(
        vertices=vertices,
        z=np.ascontiguousarray(z[order]),
        source=codes,
        triangles=np.ascontiguousarray(triangles),
        constraint_edges=np.empty((0, 2), dtype=np.int64),
        constraint_kind=np.empty(0, dtype=np.uint8),
        crs=reader.crs_label(inp.crs),
        vertical_datum=None if datum in (None, "", "unknown") else datum,
        contributor=None if contributor is None else np.ascontiguousarray(contributor[0][order]),
        contributors=() if contributor is None else contributor[1],
    )
    return TinLayer(tin, inp.crs, where, source_codes is not None, notes)


# --- the triangles ------------------------------------------------------------------------


def _check_polygon_layer(source, where: str) -> None:
    wkb_type = source.wkbType()
    if QgsWkbTypes.geometryType(wkb_type) != QgsWkbTypes.PolygonGeometry:
        raise SurveyError(
            f"{where}: geometry is {QgsWkbTypes.displayString(QgsWkbTypes.flatType(wkb_type))}; "
            "not a TIN layer (a TIN layer holds triangles, PolygonZ)"
        )


def _triangle_corners(inp: reader.LayerInput, where: str, cancel):
    """(T, 3, 3) corners (x, y, z) of every feature, in layer order, and their ids."""
    blobs: list[bytes] = []
    fids: list[int] = []
    for n, feature in enumerate(inp.features()):
        if n % 50_000 == 0 and cancel():
            raise _cancelled("read")
        geometry = feature.geometry()
        fids.append(int(feature.id()))
        blobs.append(b"" if geometry.isNull() else bytes(geometry.asWkb()))
    if not blobs:
        raise SurveyError(f"{where}: layer is empty")
    size = _TRIANGLE_Z.itemsize
    if all(len(b) == size for b in blobs):
        records = np.frombuffer(b"".join(blobs), dtype=_TRIANGLE_Z)
        good = (
            (records["order"] == 1)
            & np.isin(records["type"], _POLYGON_Z_CODES)
            & (records["rings"] == 1)
            & (records["points"] == 4)
            & (records["xyz"][:, 0] == records["xyz"][:, 3]).all(axis=1)
        )
        if good.all():
            return np.ascontiguousarray(records["xyz"][:, :3]), fids
    corners = np.array([_one_triangle(blob, fid, where) for blob, fid in zip(blobs, fids)])
    return corners.reshape(-1, 3, 3), fids


def _one_triangle(blob: bytes, fid: int, where: str) -> np.ndarray:
    """(3, 3) corners of one feature, or the reason it is not a triangle."""
    from qgis.core import QgsGeometry

    if not blob:
        raise SurveyError(f"{where}: feature {fid}: no geometry; not a TIN layer")
    geometry = QgsGeometry()
    geometry.fromWkb(blob)
    shape = geometry.constGet()
    if isinstance(shape, QgsMultiPolygon):
        if shape.numGeometries() != 1:
            raise SurveyError(
                f"{where}: feature {fid}: a multi-polygon of {shape.numGeometries()} parts "
                "is not a triangle; not a TIN layer"
            )
        shape = shape.geometryN(0)
    if not isinstance(shape, QgsPolygon) or shape.exteriorRing() is None:
        raise SurveyError(
            f"{where}: feature {fid}: geometry is {reader._type_name(geometry)}; not a TIN layer"
        )
    if not QgsWkbTypes.hasZ(shape.wkbType()):
        raise SurveyError(
            f"{where}: feature {fid}: polygon without Z; not a TIN layer (triangles are PolygonZ)"
        )
    if shape.numInteriorRings():
        raise SurveyError(f"{where}: feature {fid}: a polygon with holes is not a triangle")
    ring = reader.wkb_xyz(bytes(shape.exteriorRing().asWkb()))
    if len(ring) != 4 or not np.array_equal(ring[0], ring[-1], equal_nan=True):
        corners = len(ring) - 1 if len(ring) and np.array_equal(ring[0], ring[-1]) else len(ring)
        raise SurveyError(
            f"{where}: feature {fid}: a polygon of {corners} corners is not a triangle; "
            "not a TIN layer"
        )
    return ring[:3]


# --- the vertices layer -------------------------------------------------------------------


def _vertex_table(layer, source, crs, unique_keys, unique_xy, where):
    """Rank (feature order in the vertices layer) and source code of every distinct
    corner; the vertices layer's stated metadata."""
    vinp = reader.layer_input(layer, source)
    vwhere = vinp.where
    if vinp.crs is None:
        raise SurveyError(f"{vwhere}: no CRS; set the layer's CRS")
    if vinp.crs != crs:
        raise SurveyError(
            f"{vwhere}: CRS {reader.crs_label(vinp.crs)} is not the TIN layer's "
            f"({reader.crs_label(crs)})"
        )
    if QgsWkbTypes.geometryType(source.wkbType()) != QgsWkbTypes.PointGeometry:
        raise SurveyError(
            f"{vwhere}: geometry is "
            f"{QgsWkbTypes.displayString(QgsWkbTypes.flatType(source.wkbType()))}; "
            "the vertices layer needs points"
        )
    name = reader.find_field(vinp.fields, "source", vwhere)
    # a build's vertices layer names each vertex's input; read_tin.py's rule, exact name
    by = "contributor" if "contributor" in vinp.fields else None
    fids, xs, ys, names, contributor_names = [], [], [], [], []
    for feature in vinp.features(name, by):
        points = reader._point_parts(feature.geometry())
        if not points or len(points) != 1:
            raise SurveyError(f"{vwhere}: feature {feature.id()}: not one point")
        p = points[0]
        fids.append(int(feature.id()))
        xs.append(p.x())
        ys.append(p.y())
        names.append(feature.attribute(name))
        if by is not None:
            contributor_names.append(reader._plain(feature.attribute(by)))
    if not fids:
        raise SurveyError(f"{vwhere}: layer is empty")
    lookup = {s: k for k, s in enumerate(VERTEX_SOURCES)}
    try:
        codes = np.array([lookup[str(s)] for s in names], dtype=np.uint8)
    except KeyError as exc:
        raise SurveyError(
            f"{vwhere}: unknown vertex source {exc.args[0]!r}; one of {', '.join(VERTEX_SOURCES)}"
        ) from None
    by_fid = np.argsort(np.asarray(fids, dtype=np.int64), kind="stable")
    vxy = np.ascontiguousarray(np.column_stack([xs, ys])[by_fid], dtype=np.float64) + 0.0
    codes = codes[by_fid]
    contributor = None
    if by is not None:
        # numbered in file (fid) order, as the command line's reader numbers them
        contributor = codes_of(np.array(contributor_names, dtype=object)[by_fid])
    vkeys = vxy.view("V16").ravel()
    order = np.argsort(vkeys, kind="stable")
    at = np.searchsorted(vkeys[order], unique_keys).clip(0, len(vkeys) - 1)
    missing = np.flatnonzero(vkeys[order][at] != unique_keys)
    if len(missing):
        x, y = unique_xy[missing[0]]
        raise SurveyError(
            f"{where}: triangle corner ({x!r}, {y!r}) is no vertex of {vwhere} "
            f"({len(missing)} corners missing)"
        )
    position = order[at]  # row of each distinct corner in the vertices layer (fid order)
    if contributor is not None:
        contributor = (contributor[0][position], contributor[1])
    return position, codes[position], contributor, vinp.stated


def _cancelled(stage: str) -> Exception:
    from tin_refine.pipeline import Cancelled

    return Cancelled(f"cancelled before stage {stage}")
