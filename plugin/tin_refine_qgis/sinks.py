"""A :class:`SurfaceTin` as QGIS features: the layers the command line's GeoPackage writer
(``tin_refine/io/gpkg.py``) writes, with the same fields and values.

``triangles``
    PolygonZ ``v0 v1 v2 v0`` counter-clockwise; ``depth_min``, ``depth_max``,
    ``depth_mean`` (positive down), ``slope`` (degrees), ``aar``, ``area``
    (:func:`tin_refine.attributes.triangle_attributes`, shared with the writer).
``vertices``
    PointZ, Z = elevation **positive up**; ``z`` (the same), ``depth`` (``-z``), ``source``,
    ``contributor`` (:func:`tin_refine.attributes.vertex_attributes`, shared with the writer).
``constraint_edges``
    LineStringZ of two vertices; ``kind``.

Geometries are ISO WKB built by numpy for a whole layer at once; each feature takes its
slice of the buffer (no Python-level geometry construction per vertex).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
from qgis.core import QgsFeature, QgsFeatureSink, QgsField, QgsFields, QgsGeometry, QgsWkbTypes
from qgis.PyQt.QtCore import QVariant

from tin_refine.attributes import TRIANGLE_FIELDS, triangle_attributes, vertex_attributes
from tin_refine.survey import LINE_KINDS, SurfaceTin

# ISO WKB geometry type codes with Z (1000 + the 2-D code).
_WKB_POINT_Z, _WKB_LINESTRING_Z, _WKB_POLYGON_Z = 1001, 1002, 1003
_BATCH = 20_000

#: (field name, QVariant type) of each layer, in the writer's order.
LAYER_FIELDS = {
    "triangles": [(name, QVariant.Double) for name in TRIANGLE_FIELDS],
    "vertices": [
        ("z", QVariant.Double),
        ("depth", QVariant.Double),
        ("source", QVariant.String),
        ("contributor", QVariant.String),
    ],
    "constraint_edges": [("kind", QVariant.String)],
}
GEOMETRY_TYPES = {
    "triangles": QgsWkbTypes.PolygonZ,
    "vertices": QgsWkbTypes.PointZ,
    "constraint_edges": QgsWkbTypes.LineStringZ,
}


def fields_of(layer: str, tin: SurfaceTin | None = None) -> QgsFields:
    """The fields of ``layer``; a TIN that does not know its contributors has no
    ``contributor`` field."""
    fields = QgsFields()
    for name, kind in LAYER_FIELDS[layer]:
        if name == "contributor" and tin is not None and tin.contributor is None:
            continue
        fields.append(QgsField(name, kind))
    return fields


def layer_rows(tin: SurfaceTin, layer: str) -> tuple[bytes, int, list[list]]:
    """The WKB buffer, the bytes per record and the attribute rows of one layer."""
    if layer == "triangles":
        tri = np.asarray(tin.triangles, dtype=np.int64).reshape(-1, 3)
        wkb, size = _wkb(tin, tri[:, [0, 1, 2, 0]], _WKB_POLYGON_Z, [1, 4])
        figures = triangle_attributes(tin)
        columns = [figures[name].tolist() for name in TRIANGLE_FIELDS]
    elif layer == "vertices":
        index = np.arange(tin.n_vertices)[:, None]
        wkb, size = _wkb(tin, index, _WKB_POINT_Z, [])
        columns = [values.tolist() for values in vertex_attributes(tin).values()]
    else:
        edges = np.asarray(tin.constraint_edges, dtype=np.int64).reshape(-1, 2)
        wkb, size = _wkb(tin, edges, _WKB_LINESTRING_Z, [2])
        columns = [_names(tin.constraint_kind, LINE_KINDS)]
    return wkb, size, [list(row) for row in zip(*columns)]


def write_layer(
    sink: QgsFeatureSink, tin: SurfaceTin, layer: str, progress: Callable[[float], None]
) -> int:
    """Writes every feature of ``layer`` to ``sink``; returns the count. Raises
    ``RuntimeError`` with the sink's own message when it refuses features."""
    wkb, size, rows = layer_rows(tin, layer)
    fields = fields_of(layer, tin)
    total = len(rows)
    for start, batch in _batches(wkb, size, rows, fields):
        if not sink.addFeatures(batch, QgsFeatureSink.FastInsert):
            error = sink.lastError() if hasattr(sink, "lastError") else ""
            raise RuntimeError(f"could not write the {layer} layer: {error or 'sink refused'}")
        progress(min(1.0, (start + len(batch)) / max(total, 1)))
    return total


def _batches(
    wkb: bytes, size: int, rows: list[list], fields: QgsFields
) -> Iterator[tuple[int, list[QgsFeature]]]:
    for start in range(0, len(rows), _BATCH):
        batch = []
        for i in range(start, min(start + _BATCH, len(rows))):
            geometry = QgsGeometry()
            geometry.fromWkb(wkb[i * size : (i + 1) * size])
            feature = QgsFeature(fields)
            feature.setGeometry(geometry)
            feature.setAttributes(rows[i])
            batch.append(feature)
        yield start, batch


def _wkb(tin: SurfaceTin, index: np.ndarray, wkb_type: int, counts: list[int]):
    """One little-endian ISO WKB record per row of ``index`` (vertex indices of its
    points), as one buffer; ``counts`` are the header's ring/point counts."""
    header = [(f"count{k}", "<u4") for k in range(len(counts))]
    n_points = index.shape[1]
    dtype = np.dtype([("order", "u1"), ("type", "<u4"), *header, ("xyz", "<f8", (n_points, 3))])
    records = np.empty(len(index), dtype=dtype)
    records["order"] = 1
    records["type"] = wkb_type
    for k, count in enumerate(counts):
        records[f"count{k}"] = count
    records["xyz"][..., :2] = np.asarray(tin.vertices, dtype=np.float64)[index]
    records["xyz"][..., 2] = np.asarray(tin.z, dtype=np.float64)[index]
    return records.tobytes(), dtype.itemsize


def _names(codes: np.ndarray, names: tuple[str, ...]) -> list[str]:
    return [names[int(c)] for c in np.asarray(codes)]


# --- contours and depth areas (tin-refine contours' layers) ---------------------------------

#: (field name, QVariant type) of the contour product layers, as ``tin-refine contours``
#: writes them (``tin_refine.products.contours.write_contours_gpkg``).
PRODUCT_FIELDS = {
    "contours": [("VALDCO", QVariant.Double), ("safety", QVariant.Bool), ("closed", QVariant.Bool)],
    "depth_areas": [("DRVAL1", QVariant.Double), ("DRVAL2", QVariant.Double)],
}
PRODUCT_GEOMETRY_TYPES = {
    "contours": QgsWkbTypes.LineString,
    "depth_areas": QgsWkbTypes.Polygon,
}


def product_fields(layer: str) -> QgsFields:
    fields = QgsFields()
    for name, kind in PRODUCT_FIELDS[layer]:
        fields.append(QgsField(name, kind))
    return fields


def write_wkb_features(
    sink: QgsFeatureSink,
    wkbs,
    rows: list[list],
    fields: QgsFields,
    what: str,
    progress: Callable[[float], None],
) -> int:
    """Writes one feature per WKB blob (geometries of different sizes) with its row."""
    total = len(rows)
    for start in range(0, total, _BATCH):
        batch = []
        for i in range(start, min(start + _BATCH, total)):
            geometry = QgsGeometry()
            geometry.fromWkb(wkbs[i])
            feature = QgsFeature(fields)
            feature.setGeometry(geometry)
            feature.setAttributes(rows[i])
            batch.append(feature)
        if not sink.addFeatures(batch, QgsFeatureSink.FastInsert):
            error = sink.lastError() if hasattr(sink, "lastError") else ""
            raise RuntimeError(f"could not write the {what} layer: {error or 'sink refused'}")
        progress(min(1.0, (start + len(batch)) / max(total, 1)))
    return total
