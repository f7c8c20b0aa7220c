"""Read a TIN GeoPackage written by :func:`tin_refine.io.gpkg.write_gpkg` back into a
:class:`~tin_refine.survey.SurfaceTin`.

Vertices come from the ``vertices`` layer (PointZ: X, Y and Z = elevation positive up;
field ``source`` and, where the writer put them, ``contributor`` and ``uncertainty``);
triangles from the ``triangles`` layer, each ring's first three points
matched to vertices by exact coordinates (the writer stores both from the same float64
values, so they match bit for bit); constraint edges, when the layer is there, likewise
from ``constraint_edges`` (field ``kind``). The CRS is the layers'; the vertical datum and
the sign come from the layer metadata the writer puts there (``z_positive`` must be
``up``). Needs pyogrio and shapely.

Speed (a million vertices, two million triangles). Only the fields used are read, through
GDAL's Arrow interface when pyarrow is installed; when every feature of a layer has the
one WKB layout the writer produces (little-endian PointZ, PolygonZ of one ring of four
points, LineStringZ of two), the coordinates are taken from the WKB bytes as one numpy
record array, and any other layer goes through shapely as before. Corners are matched to
vertices by the engine's exact nearest-point query at tolerance 0.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..attributes import codes_of
from ..errors import SurveyError
from ..products.vertical import horizontal_crs
from ..survey import LINE_KINDS, VERTEX_SOURCES, SurfaceTin

# The WKB records the writer produces (ISO type codes, and GDAL's 2.5D flag).
_POINT_Z = np.dtype([("order", "u1"), ("type", "<u4"), ("xyz", "<f8", (3,))])
_TRIANGLE_Z = np.dtype(
    [("order", "u1"), ("type", "<u4"), ("rings", "<u4"), ("points", "<u4"), ("xyz", "<f8", (4, 3))]
)
_SEGMENT_Z = np.dtype([("order", "u1"), ("type", "<u4"), ("points", "<u4"), ("xyz", "<f8", (2, 3))])


class _Geometry:
    """A layer's WKB: one buffer with offsets (Arrow), or one bytes object per feature."""

    def __init__(self, objects=None, arrow=None) -> None:
        self.objects, self.arrow = objects, arrow

    def __len__(self) -> int:
        return len(self.arrow) if self.arrow is not None else len(self.objects)

    def records(self, dtype: np.dtype) -> np.ndarray | None:
        """Every feature as one record of ``dtype``, or None unless all have its size."""
        n = len(self)
        if self.arrow is not None:
            g = self.arrow
            if g.null_count or n == 0:
                return None
            width = 8 if str(g.type) == "large_binary" else 4
            _, offsets, values = g.buffers()
            off = np.frombuffer(offsets, dtype=f"<i{width}")[g.offset : g.offset + n + 1]
            if not (np.diff(off) == dtype.itemsize).all():
                return None
            return np.frombuffer(values, dtype=dtype, count=n, offset=int(off[0]))
        try:
            sizes = np.fromiter(map(len, self.objects), dtype=np.int64, count=n)
        except TypeError:  # a missing geometry
            return None
        if n == 0 or not (sizes == dtype.itemsize).all():
            return None
        return np.frombuffer(b"".join(self.objects), dtype=dtype)

    def shapely(self):
        import shapely

        wkb = self.objects
        if wkb is None:
            wkb = np.asarray(self.arrow.to_numpy(zero_copy_only=False), dtype=object)
        return shapely.from_wkb(wkb)


def _use_arrow() -> bool:
    from . import vector

    return vector._use_arrow()


def _read(path: Path, layer: str, columns: list[str]):
    """``(meta, geometry, {field: values})`` of the fields asked for."""
    from pyogrio import raw

    if _use_arrow():
        meta, table = raw.read_arrow(str(path), layer=layer, columns=columns)
        names = table.schema.names
        geometry = table.column(meta.get("geometry_name") or "wkb_geometry").combine_chunks()
        fields = {c: table.column(c).to_numpy(zero_copy_only=False) for c in columns if c in names}
        return meta, _Geometry(arrow=geometry), fields
    meta, _, wkb, data = raw.read(str(path), layer=layer, columns=columns)
    return meta, _Geometry(objects=wkb), dict(zip(meta["fields"], data))


def _layout(records: np.ndarray | None, types: tuple[int, ...], **counts: int) -> bool:
    if records is None:
        return False
    ok = (records["order"] == 1).all() and np.isin(records["type"], types).all()
    return bool(ok and all((records[k] == v).all() for k, v in counts.items()))


def _match(keys_of: np.ndarray, queries: np.ndarray, what: str, path: Path) -> np.ndarray:
    """Index into ``keys_of`` (N, 2) of each query row (M, 2), matched by exact value (the
    engine's bucket grid, ``kernels.nearest_within`` at tolerance 0)."""
    from .. import kernels
    from ..errors import InputError

    try:
        index = kernels.nearest_within(keys_of, queries, 0.0)
    except InputError as exc:
        raise SurveyError(f"{path}: {what} coordinates: {exc}") from None
    missing = np.flatnonzero(index < 0)
    if len(missing):
        raise SurveyError(
            f"{path}: {what} point {queries[missing[0]].tolist()} is no vertex of the vertices "
            "layer"
        )
    return index


def _vertices(path: Path, geometry: _Geometry) -> np.ndarray:
    records = geometry.records(_POINT_Z)
    if _layout(records, (1001, 0x80000001)):
        return np.array(records["xyz"], dtype=np.float64)
    import shapely

    geoms = geometry.shapely()
    xyz = shapely.get_coordinates(geoms, include_z=True)
    if len(xyz) != len(geoms):
        raise SurveyError(f"{path}: the vertices layer has empty or multi-point geometries")
    return xyz


def _corners(path: Path, geometry: _Geometry) -> np.ndarray:
    """(T·3, 2): the first three points of each triangle's ring."""
    records = geometry.records(_TRIANGLE_Z)
    if _layout(records, (1003, 0x80000003), rings=1, points=4):
        return np.ascontiguousarray(records["xyz"][:, :3, :2]).reshape(-1, 2)
    import shapely

    geoms = geometry.shapely()
    rings = shapely.get_coordinates(shapely.get_exterior_ring(geoms))
    if len(rings) != 4 * len(geoms):
        raise SurveyError(f"{path}: the triangles layer holds polygons that are not triangles")
    return rings.reshape(len(geoms), 4, 2)[:, :3].reshape(-1, 2)


def _edge_ends(geometry: _Geometry) -> np.ndarray | None:
    """(E·2, 2) end points, or None unless every edge has two."""
    records = geometry.records(_SEGMENT_Z)
    if _layout(records, (1002, 0x80000002), points=2):
        return np.ascontiguousarray(records["xyz"][:, :, :2]).reshape(-1, 2)
    import shapely

    geoms = geometry.shapely()
    ends = shapely.get_coordinates(geoms)
    return ends if len(ends) == 2 * len(geoms) else None


def read_tin(path: str | os.PathLike[str]) -> SurfaceTin:
    """The :class:`SurfaceTin` stored in the TIN GeoPackage ``path``."""
    import pyogrio
    from pyogrio.errors import DataSourceError

    path = Path(path)
    if not path.exists():
        raise SurveyError(f"{path}: no such file")
    try:
        layers = {name for name, _ in pyogrio.list_layers(str(path))}
    except DataSourceError as exc:
        raise SurveyError(f"{path}: cannot open as a GeoPackage: {exc}") from None
    missing = {"vertices", "triangles"} - layers
    if missing:
        raise SurveyError(f"{path}: not a tin-refine TIN (no {', '.join(sorted(missing))} layer)")
    info = pyogrio.read_info(str(path), layer="vertices")
    layer_meta = info.get("layer_metadata") or {}
    if layer_meta.get("z_positive", "up") != "up":
        raise SurveyError(f"{path}: vertices Z is not elevation positive up")
    wanted = [f for f in ("source", "contributor", "uncertainty") if f in list(info["fields"])]
    _, vgeoms, vfields = _read(path, "vertices", wanted)
    xyz = _vertices(path, vgeoms)
    source = _codes(vfields.get("source"), VERTEX_SOURCES, len(xyz), "vertex source", path)
    _, tgeoms, _ = _read(path, "triangles", [])
    corners = _corners(path, tgeoms)
    triangles = _match(xyz[:, :2], corners, "triangle", path).reshape(-1, 3)
    edges = np.empty((0, 2), dtype=np.int64)
    kinds = np.empty(0, dtype=np.uint8)
    if "constraint_edges" in layers:
        has_kind = "kind" in list(pyogrio.read_info(str(path), layer="constraint_edges")["fields"])
        _, egeoms, efields = _read(path, "constraint_edges", ["kind"] if has_kind else [])
        ends = _edge_ends(egeoms)
        if ends is not None and len(egeoms):
            edges = _match(xyz[:, :2], ends, "constraint edge", path).reshape(-1, 2)
            kinds = _codes(efields.get("kind"), LINE_KINDS, len(egeoms), "edge kind", path)
    datum = layer_meta.get("vertical_datum")
    contributor, contributors = None, ()
    if vfields.get("contributor") is not None:
        contributor, contributors = codes_of(vfields["contributor"])
    stated = vfields.get("uncertainty")
    return SurfaceTin(
        vertices=np.ascontiguousarray(xyz[:, :2]),
        z=np.ascontiguousarray(xyz[:, 2]),
        source=source,
        triangles=triangles.astype(np.int64),
        constraint_edges=edges.astype(np.int64),
        constraint_kind=kinds,
        crs=horizontal_crs(info.get("crs")),  # the vertical part is vertical_datum
        vertical_datum=None if datum in (None, "", "unknown") else datum,
        contributor=contributor,
        contributors=contributors,
        uncertainty=None if stated is None else np.asarray(stated, dtype=np.float64),
    )


def _codes(names, table: tuple[str, ...], n: int, what: str, path: Path) -> np.ndarray:
    if names is None:
        return np.zeros(n, dtype=np.uint8)
    lookup = {name: code for code, name in enumerate(table)}
    values, inverse = np.unique(np.asarray(names).astype(str), return_inverse=True)
    try:
        codes = np.array([lookup[str(x)] for x in values], dtype=np.uint8)
    except KeyError as exc:
        raise SurveyError(f"{path}: unknown {what} {exc.args[0]!r}; one of {table}") from None
    return codes[inverse.reshape(-1)] if n else np.zeros(0, dtype=np.uint8)
