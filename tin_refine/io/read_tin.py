"""Read a TIN GeoPackage written by :func:`tin_refine.io.gpkg.write_gpkg` back into a
:class:`~tin_refine.survey.SurfaceTin`.

Vertices come from the ``vertices`` layer (PointZ: X, Y and Z = elevation positive up;
field ``source``); triangles from the ``triangles`` layer, each ring's first three points
matched to vertices by exact coordinates (the writer stores both from the same float64
values, so they match bit for bit); constraint edges, when the layer is there, likewise
from ``constraint_edges`` (field ``kind``). The CRS is the layers'; the vertical datum and
the sign come from the layer metadata the writer puts there (``z_positive`` must be
``up``). Needs pyogrio and shapely.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import SurveyError
from ..products.vertical import horizontal_crs
from ..survey import LINE_KINDS, VERTEX_SOURCES, SurfaceTin


def _read(path: Path, layer: str):
    import shapely
    from pyogrio import raw

    meta, _, wkb, fields = raw.read(str(path), layer=layer)
    geoms = shapely.from_wkb(wkb)
    return meta, geoms, dict(zip(meta["fields"], fields))


def _match(keys_of: np.ndarray, queries: np.ndarray, what: str, path: Path) -> np.ndarray:
    """Index into ``keys_of`` (N, 2) of each query row (M, 2), matched by exact value."""
    as_key = np.dtype((np.void, 16))
    keys = np.ascontiguousarray(keys_of, dtype=np.float64).view(as_key).ravel()
    wanted = np.ascontiguousarray(queries, dtype=np.float64).view(as_key).ravel()
    order = np.argsort(keys, kind="stable")
    found = np.searchsorted(keys[order], wanted)
    found = np.minimum(found, len(keys) - 1) if len(keys) else found
    ok = len(keys) > 0 and np.all(keys[order][found] == wanted)
    if not ok:
        bad = 0 if not len(keys) else int(np.argmax(keys[order][found] != wanted))
        raise SurveyError(
            f"{path}: {what} point {queries[bad].tolist()} is no vertex of the vertices layer"
        )
    return order[found]


def read_tin(path: str | os.PathLike[str]) -> SurfaceTin:
    """The :class:`SurfaceTin` stored in the TIN GeoPackage ``path``."""
    import pyogrio
    import shapely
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
    _, vgeoms, vfields = _read(path, "vertices")
    xyz = shapely.get_coordinates(vgeoms, include_z=True)
    if len(xyz) != len(vgeoms):
        raise SurveyError(f"{path}: the vertices layer has empty or multi-point geometries")
    source = _codes(vfields.get("source"), VERTEX_SOURCES, len(xyz), "vertex source", path)
    _, tgeoms, _ = _read(path, "triangles")
    rings = shapely.get_coordinates(shapely.get_exterior_ring(tgeoms))
    if len(rings) != 4 * len(tgeoms):
        raise SurveyError(f"{path}: the triangles layer holds polygons that are not triangles")
    corners = rings.reshape(len(tgeoms), 4, 2)[:, :3].reshape(-1, 2)
    triangles = _match(xyz[:, :2], corners, "triangle", path).reshape(-1, 3)
    edges = np.empty((0, 2), dtype=np.int64)
    kinds = np.empty(0, dtype=np.uint8)
    if "constraint_edges" in layers:
        _, egeoms, efields = _read(path, "constraint_edges")
        ends = shapely.get_coordinates(egeoms)
        if len(ends) == 2 * len(egeoms) and len(egeoms):
            edges = _match(xyz[:, :2], ends, "constraint edge", path).reshape(-1, 2)
            kinds = _codes(efields.get("kind"), LINE_KINDS, len(egeoms), "edge kind", path)
    datum = layer_meta.get("vertical_datum")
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
        uncertainty=None if stated is None else np.asarray(stated, dtype=np.float64),
    )


def _codes(names, table: tuple[str, ...], n: int, what: str, path: Path) -> np.ndarray:
    if names is None:
        return np.zeros(n, dtype=np.uint8)
    lookup = {name: code for code, name in enumerate(table)}
    try:
        return np.array([lookup[str(x)] for x in names], dtype=np.uint8)
    except KeyError as exc:
        raise SurveyError(f"{path}: unknown {what} {exc.args[0]!r}; one of {table}") from None
