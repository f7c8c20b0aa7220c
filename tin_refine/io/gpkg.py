"""GeoPackage and Shapefile writers for a :class:`~tin_refine.survey.SurfaceTin`.

Layers (the Shapefile set has the first two, one file set each):

``triangles``
    PolygonZ, ring ``v0 v1 v2 v0`` counter-clockwise in plan view; fields ``depth_min``,
    ``depth_max``, ``depth_mean`` (metres, positive down), ``slope`` (degrees, of the
    triangle's plane), ``aar`` (inradius / circumradius in plan, 0.5 for an equilateral
    triangle, 0 for a degenerate one) and ``area`` (plan area, CRS units squared).
``vertices``
    PointZ with Z = elevation **positive up**; fields ``z`` (the same elevation), ``depth``
    (``-z``, positive down) and ``source`` (``sounding``, ``breakline``, ``coastline``,
    ``steiner``). Feature ``fid`` ``i + 1`` is vertex ``i`` in a GeoPackage (GDAL numbers
    Shapefile features from 0).
``constraint_edges``
    LineStringZ of two vertices; field ``kind`` (``breakline``, ``contour``, ...).

Sign and datum are written twice in a GeoPackage. Every layer carries GDAL layer metadata
(the ``gpkg_metadata`` extension; ``pyogrio.read_info(...)["layer_metadata"]``):
``z_positive=up``, ``depth_positive=down``, ``vertical_datum``, ``vertical_units``. And an
attribute table ``tin_refine_metadata`` (``key``, ``value`` text rows, no geometry) holds
the same plus ``crs``, ``generator`` and the build ``report`` as JSON, for tools that read
SQLite but not GDAL metadata. (Not GDAL *dataset* metadata: GDAL copies that into a
``.gpkg.aux.xml`` beside the file whenever the GeoPackage is read read-only.) A
Shapefile has no place for any of it beyond its field names.

Speed. A GeoPackage is written in two steps (``engine="bulk"``, the default): GDAL
(pyogrio) makes the file with every table, CRS, metadata and spatial index but no rows,
then the Rust crate ``crates/gpkg`` (``_core.gpkg_fill``, SQLite compiled in) inserts the
rows in one transaction with geometry blobs byte for byte as GDAL writes them, packs the
R-trees, and sets the layer extents and feature counts as GDAL would. GDAL reads the
result exactly as its own. ``engine="gdal"`` writes through GDAL feature by feature
instead: every geometry is WKB built by numpy as one structured array (no Python loop per
feature) and handed to ``pyogrio.raw.write``, and what is left is GDAL's own cost per
feature, several times the bulk path's (benchmarks/gpkg_write_benchmark.py and its
results). The Shapefile writer has only the GDAL path.
"""

from __future__ import annotations

import contextlib
import json
import os
import sqlite3
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pyogrio import raw

from ..attributes import (
    TRIANGLE_FIELDS,
    names_of,
    triangle_attributes,
    triangle_corners,
    vertex_attributes,
)
from ..errors import OutputError
from ..survey import LINE_KINDS, VERTEX_SOURCES, SurfaceTin
from .atomic import atomic_files, atomic_path, check_output

# ISO WKB geometry type codes with Z (OGC 06-103r4 §8.2.3: 1000 + the 2-D code).
_WKB_POINT_Z = 1001
_WKB_LINESTRING_Z = 1002
_WKB_POLYGON_Z = 1003

#: Companion files of one Shapefile; an output set is refused if any of them exists.
SHAPEFILE_PARTS = (".shp", ".shx", ".dbf", ".prj", ".cpg")
# Left over from another writer, they would describe the old geometry: removed on overwrite.
_STALE_SHAPEFILE_PARTS = (".qix", ".sbn", ".sbx", ".shp.xml", ".cpg", ".prj")

#: Layer names in a GeoPackage, and suffixes of the Shapefile set.
LAYERS = ("triangles", "vertices", "constraint_edges")
SHAPEFILE_LAYERS = ("triangles", "vertices")
#: Attribute table (no geometry) of ``key``/``value`` rows about the whole TIN.
METADATA_TABLE = "tin_refine_metadata"


@dataclass(frozen=True)
class VectorLayer:
    """One layer ready for OGR: WKB geometries and named field columns."""

    name: str
    geometry_type: str
    wkb: np.ndarray  # (n,) object array of bytes
    fields: dict[str, np.ndarray]


# --------------------------------------------------------------------------- attributes


# The figures live in tin_refine.attributes (numpy only) so the QGIS plugin shares them.


# --------------------------------------------------------------------------------- WKB


def _wkb_records(header: list[tuple[str, str]], n_coords: int, count: int) -> np.ndarray:
    """An unaligned structured array: little-endian WKB fields, ``n_coords`` XYZ points,
    then one pad byte (see :func:`_as_bytes`)."""
    dtype = np.dtype(
        [
            ("byte_order", "u1"),
            ("type", "<u4"),
            *header,
            ("xyz", "<f8", (n_coords, 3)),
            ("pad", "u1"),
        ]
    )
    records = np.empty(count, dtype=dtype)
    records["byte_order"] = 1  # little endian (NDR)
    records["pad"] = 0xFF
    return records


def _as_bytes(records: np.ndarray) -> np.ndarray:
    """One ``bytes`` object per record, built in C.

    numpy's fixed-width bytes type (``S``) drops trailing NUL bytes when it hands out an
    element, and a WKB often ends in NULs (Z = 0 at the coastline). The non-zero pad byte
    keeps every element whole; GDAL reads a WKB's own length from its header and ignores
    the byte after it (``OGR_G_CreateFromWkb`` takes the number of bytes *available*).
    """
    return records.view(f"S{records.dtype.itemsize}").ravel().astype(object)


def _xyz(tin: SurfaceTin, index: np.ndarray) -> np.ndarray:
    """XYZ of vertex indices ``index`` (any shape) as ``index.shape + (3,)``."""
    out = np.empty(index.shape + (3,), dtype=np.float64)
    out[..., :2] = tin.vertices[index]
    out[..., 2] = tin.z[index]
    return out


def polygon_wkb(tin: SurfaceTin, corners: np.ndarray | None = None) -> np.ndarray:
    """PolygonZ WKB ``v0 v1 v2 v0`` for every triangle (object array of bytes)."""
    if corners is None:
        corners = triangle_corners(tin)
    records = _wkb_records([("rings", "<u4"), ("points", "<u4")], 4, len(corners))
    records["type"] = _WKB_POLYGON_Z
    records["rings"] = 1
    records["points"] = 4
    ring = records["xyz"]  # a view into the records
    ring[:, :3] = corners
    ring[:, 3] = corners[:, 0]
    return _as_bytes(records)


def point_wkb(tin: SurfaceTin) -> np.ndarray:
    """PointZ WKB for every vertex, Z = elevation positive up."""
    records = _wkb_records([], 1, tin.n_vertices)
    records["type"] = _WKB_POINT_Z
    records["xyz"] = _xyz(tin, np.arange(tin.n_vertices)[:, None])
    return _as_bytes(records)


def linestring_wkb(tin: SurfaceTin) -> np.ndarray:
    """LineStringZ WKB of two points for every constraint edge."""
    edges = np.asarray(tin.constraint_edges, dtype=np.int64).reshape(-1, 2)
    records = _wkb_records([("points", "<u4")], 2, len(edges))
    records["type"] = _WKB_LINESTRING_Z
    records["points"] = 2
    records["xyz"] = _xyz(tin, edges)
    return _as_bytes(records)


# ------------------------------------------------------------------------------ layers


def _names(codes: np.ndarray, names: tuple[str, ...], what: str) -> np.ndarray:
    try:
        return names_of(codes, names, what)
    except ValueError as exc:
        raise OutputError(str(exc)) from None


def vector_layers(tin: SurfaceTin) -> list[VectorLayer]:
    """The three layers of :data:`LAYERS`, geometry and fields built with numpy."""
    corners = triangle_corners(tin)
    try:
        vertex_fields = vertex_attributes(tin)
    except ValueError as exc:
        raise OutputError(str(exc)) from None
    return [
        VectorLayer(
            "triangles",
            "Polygon Z",
            polygon_wkb(tin, corners),
            triangle_attributes(tin, corners),
        ),
        VectorLayer(
            "vertices",
            "Point Z",
            point_wkb(tin),
            {**vertex_fields, **_uncertainty_field(tin)},
        ),
        VectorLayer(
            "constraint_edges",
            "LineString Z",
            linestring_wkb(tin),
            {"kind": _names(tin.constraint_kind, LINE_KINDS, "constraint edge")},
        ),
    ]


def sign_metadata(tin: SurfaceTin) -> dict[str, str]:
    """What every layer says about heights (GDAL metadata: string keys and values)."""
    return {
        "z_positive": "up",
        "z_meaning": "elevation above the vertical datum: geometry Z and field z",
        "depth_positive": "down",
        "depth_meaning": "depth below the vertical datum: fields depth* (= -z)",
        "vertical_datum": tin.vertical_datum or "unknown",
        "vertical_units": "metre",
    }


def dataset_metadata(tin: SurfaceTin) -> dict[str, str]:
    """The rows of the ``tin_refine_metadata`` table: :func:`sign_metadata` plus the CRS,
    the generator and the build report as JSON."""
    from .. import __version__

    meta = sign_metadata(tin)
    meta["crs"] = tin.crs or "unknown"
    meta["generator"] = f"tin-refine {__version__}"
    if tin.report:
        meta["report"] = json.dumps(tin.report, sort_keys=True, default=str)
    return meta


def _write_metadata_table(path: Path, tin: SurfaceTin) -> None:
    meta = dataset_metadata(tin)
    keys = np.array(list(meta), dtype=object)
    values = np.array(list(meta.values()), dtype=object)
    raw.write(
        str(path), None, [keys, values], ["key", "value"], layer=METADATA_TABLE, driver="GPKG"
    )


# ---------------------------------------------------------------------------- writers


def layer_crs(tin: SurfaceTin, driver: str) -> str | None:
    """The CRS a layer is written with: in a GeoPackage, the TIN's CRS compounded with
    the height CRS of its vertical datum (axis up; GDAL stores it as ``COMPD_CS`` in
    ``gpkg_spatial_ref_sys``), so Z's datum and sign come with the CRS; the horizontal CRS
    alone without a datum or pyproj, and in a Shapefile's ``.prj`` (ESRI WKT has no
    compound CRS)."""
    if driver != "GPKG" or not tin.crs:
        return tin.crs
    from ..products.vertical import compound_wkt

    return compound_wkt(tin.crs, tin.vertical_datum) or tin.crs


def _write_layer(path: Path, layer: VectorLayer, tin: SurfaceTin, driver: str, **kw) -> None:
    raw.write(
        str(path),
        layer.wkb,
        list(layer.fields.values()),
        list(layer.fields),
        layer=layer.name,
        driver=driver,
        geometry_type=layer.geometry_type,
        crs=layer_crs(tin, driver),
        promote_to_multi=False,
        nan_as_null=False,
        **kw,
    )


#: Values of ``write_gpkg(engine=...)``.
GPKG_ENGINES = ("bulk", "gdal")


def _check_codes(codes: np.ndarray, names: tuple[str, ...], what: str) -> np.ndarray:
    """``codes`` as uint8, refused (as :func:`_names` does) unless each names an entry."""
    codes = np.asarray(codes)
    if codes.size and (codes.min() < 0 or codes.max() >= len(names)):
        _names(codes, names, what)  # raises, naming the first bad one
    return np.ascontiguousarray(codes, dtype=np.uint8)


def _empty_layers(tin: SurfaceTin) -> list[VectorLayer]:
    """The layers of :func:`vector_layers` with their field types but no rows."""
    geometry = np.empty(0, dtype=object)
    real, text = np.empty(0, dtype=np.float64), np.empty(0, dtype=object)
    fields = dict.fromkeys(TRIANGLE_FIELDS, real)
    vertex_fields = {"z": real, "depth": real, "source": text}
    if tin.contributor is not None:
        vertex_fields["contributor"] = text
    return [
        VectorLayer("triangles", "Polygon Z", geometry, fields),
        VectorLayer("vertices", "Point Z", geometry, vertex_fields),
        VectorLayer("constraint_edges", "LineString Z", geometry, {"kind": text}),
    ]


def _fill_rows(path: Path, tin: SurfaceTin) -> None:
    """Rows of all three layers into the empty tables GDAL made (``_core.gpkg_fill``), in
    one transaction. The triangle figures (:data:`TRIANGLE_FIELDS`) are computed by the
    filler as it encodes each row, with :func:`triangle_attributes`' formulas."""
    from .. import _core

    source = _check_codes(tin.source, VERTEX_SOURCES, "vertex")
    kind = _check_codes(tin.constraint_kind, LINE_KINDS, "constraint edge")
    vertices = np.ascontiguousarray(tin.vertices, dtype=np.float64)
    z = np.ascontiguousarray(tin.z, dtype=np.float64)
    triangles = np.ascontiguousarray(tin.triangles, dtype=np.int64).reshape(-1, 3)
    edges = np.ascontiguousarray(tin.constraint_edges, dtype=np.int64).reshape(-1, 2)
    vertex_fields = [("z", z, None), ("depth", -z, None)]
    vertex_fields.append(("source", source, list(VERTEX_SOURCES)))
    if tin.contributor is not None:
        names = tuple(tin.contributors)
        contributor = _check_codes(tin.contributor, names, "vertex")
        vertex_fields.append(("contributor", contributor, list(names)))
    # Triangles first: their R-tree, the largest, is then packed beside the other rows.
    layers = [
        ("triangles", "triangles", triangles, [(name, None, None) for name in TRIANGLE_FIELDS]),
        ("vertices", "points", None, vertex_fields),
        ("constraint_edges", "segments", edges, [("kind", kind, list(LINE_KINDS))]),
    ]
    _core.gpkg_fill(str(path), vertices, z, layers)


def write_gpkg(
    tin: SurfaceTin,
    path: str | os.PathLike[str],
    *,
    overwrite: bool = False,
    inputs: Iterable[str | os.PathLike[str]] = (),
    spatial_index: bool = True,
    engine: str = "bulk",
) -> None:
    """Write ``tin`` as one GeoPackage with the layers ``triangles``, ``vertices`` and
    ``constraint_edges`` (see the module docstring), the CRS on every layer.

    Atomic: written under a temporary name beside ``path`` and renamed into place; an
    existing ``path`` is replaced only with ``overwrite``; ``path`` may not be one of
    ``inputs``. ``spatial_index`` (default: True) builds each layer's R-tree, which QGIS
    wants for millions of triangles. ``engine`` is ``"bulk"`` (GDAL makes the schema, Rust
    and SQLite the rows: the default, several times faster) or ``"gdal"`` (every feature
    through GDAL); both write the same features, fields, extents and metadata.
    """
    if engine not in GPKG_ENGINES:
        raise ValueError(f"engine must be one of {GPKG_ENGINES}, got {engine!r}")
    path = Path(path)
    check_output(path, [Path(p) for p in inputs], overwrite)
    # The bulk filler takes text columns as one-byte codes: past 256 contributors, GDAL.
    bulk = engine == "bulk" and len(tin.contributors) <= 256
    if bulk:  # refused before anything is written, as vector_layers refuses them
        _check_codes(tin.source, VERTEX_SOURCES, "vertex")
        _check_codes(tin.constraint_kind, LINE_KINDS, "constraint edge")
        if tin.contributor is not None:
            _check_codes(tin.contributor, tuple(tin.contributors), "vertex")
    layers = _empty_layers(tin) if bulk else vector_layers(tin)
    options = {"SPATIAL_INDEX": "YES" if spatial_index else "NO"}
    with atomic_path(path, overwrite=overwrite) as tmp:
        for i, layer in enumerate(layers):
            _write_layer(
                tmp,
                layer,
                tin,
                "GPKG",
                layer_options=options,
                layer_metadata=sign_metadata(tin),
                # GeoPackage 1.3, not GDAL's default 1.4: QGIS 3.22's GDAL 3.6 (Debian 12)
                # warns that 1.4 "may only be partially supported".
                dataset_options={"VERSION": "1.3"} if i == 0 else None,
            )
        _write_metadata_table(tmp, tin)
        if bulk:
            try:
                _fill_rows(tmp, tin)
                _fill_uncertainty(tmp, tin)
            except (RuntimeError, sqlite3.Error) as exc:  # from SQLite: disk full, ...
                raise OutputError(f"{path}: writing the rows: {exc}") from exc


def _uncertainty_field(tin: SurfaceTin) -> dict[str, np.ndarray]:
    """The vertex layer's ``uncertainty`` field (the 95 % uncertainty the input stated
    for the sounding, metres; null where none was stated), when the TIN has one."""
    if tin.uncertainty is None:
        return {}
    return {"uncertainty": np.asarray(tin.uncertainty, dtype=np.float64)}


def _fill_uncertainty(path: Path, tin: SurfaceTin) -> None:
    """The bulk path's ``uncertainty`` column: the engine writes the fixed fields, this
    adds the stated uncertainties by vertex (fid = index + 1), null where none."""
    if tin.uncertainty is None:
        return
    u = np.asarray(tin.uncertainty, dtype=np.float64)
    rows = [(None if not np.isfinite(v) else float(v), i + 1) for i, v in enumerate(u.tolist())]
    with contextlib.closing(sqlite3.connect(path)) as db, db:
        db.execute('ALTER TABLE "vertices" ADD COLUMN "uncertainty" REAL')
        # The R-tree's update triggers call SpatiaLite functions this connection lacks;
        # no geometry changes here, so they are set aside for the update and put back.
        triggers = db.execute(
            "SELECT name, sql FROM sqlite_master WHERE type = 'trigger' AND "
            "tbl_name = 'vertices' AND sql LIKE '%UPDATE%'"
        ).fetchall()
        for name, _ in triggers:
            db.execute(f'DROP TRIGGER "{name}"')
        db.executemany('UPDATE "vertices" SET "uncertainty" = ? WHERE fid = ?', rows)
        for _, sql in triggers:
            db.execute(sql)


def shapefile_paths(path: str | os.PathLike[str]) -> dict[str, Path]:
    """``{layer: <stem>_<layer>.shp}`` beside ``path`` (``out.shp`` → ``out_triangles.shp``,
    ``out_vertices.shp``)."""
    path = Path(path)
    stem = path.stem if path.suffix.lower() == ".shp" else path.name
    return {name: path.parent / f"{stem}_{name}.shp" for name in SHAPEFILE_LAYERS}


def _parts(shp: Path, suffixes: Iterable[str]) -> list[Path]:
    return [shp.with_name(shp.stem + suffix) for suffix in suffixes]


def write_shapefile(
    tin: SurfaceTin,
    path: str | os.PathLike[str],
    *,
    overwrite: bool = False,
    inputs: Iterable[str | os.PathLike[str]] = (),
) -> None:
    """Write the ``triangles`` and ``vertices`` layers as two Shapefiles
    (:func:`shapefile_paths`), each with its .shx, .dbf, .prj and .cpg.

    Atomic as a set (:func:`~tin_refine.io.atomic.atomic_files`): both are written into a
    temporary directory beside the target, read back, and renamed, companions first and
    each ``.shp`` last, so a reader never finds a ``.shp`` without its parts. Refused if
    any file of the set exists, unless ``overwrite``; then stale companions (an old
    ``.qix`` index, ...) are removed too. DBF text keeps 15 decimals of the fields; the
    geometry's Z is binary and exact.
    """
    targets = shapefile_paths(path)
    inputs = [Path(p) for p in inputs]
    parts = [part for shp in targets.values() for part in _parts(shp, SHAPEFILE_PARTS)]
    for part in parts:
        check_output(part, inputs, overwrite)
    layers = {layer.name: layer for layer in vector_layers(tin)}
    fields = layers["vertices"].fields
    if "contributor" in fields:  # DBF field names have ten characters at most
        fields["contrib"] = fields.pop("contributor")
    # .shp last: the file a reader opens first appears only when its parts are in place.
    ordered = sorted(parts, key=lambda p: p.suffix.lower() == ".shp")
    stale = [p for shp in targets.values() for p in _parts(shp, _STALE_SHAPEFILE_PARTS)]
    main = list(targets.values())
    with atomic_files(ordered, overwrite, remove_on_install=stale, locked=main) as tmpdir:
        for name, shp in targets.items():
            _write_layer(tmpdir / shp.name, layers[name], tin, "ESRI Shapefile", encoding="UTF-8")
