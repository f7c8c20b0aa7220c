"""PostgreSQL/PostGIS as a source of soundings and lines, and as a home for the TIN
(psycopg 3; the GDAL in pyogrio's wheels has no PostgreSQL driver).

A source is GDAL's spelling, ``PG:<libpq connection string>``, its layers the tables of
``geometry_columns`` (``table`` in the ``public`` schema, else ``schema.table``, as GDAL
names them). The readers get the shapes ``pyogrio.read_info`` and ``pyogrio.raw.read``
give, so the rest of :mod:`tin_refine.io.vector` is the same for a database and a file.

The TIN goes to ``PG:<connection>|layername=[schema.]prefix`` (or ``PG:<connection>:prefix``):
tables ``<prefix>_triangles``, ``<prefix>_vertices``, ``<prefix>_constraint_edges`` (the
GeoPackage's layers and fields, typed geometry with the CRS's EPSG code, a GiST index each)
and ``<prefix>_metadata`` (key, value: the GeoPackage's ``tin_refine_metadata``). All of
them in one transaction, committed only when the command's every output is written
(:meth:`tin_refine.io.atomic.OutputRun.defer_transaction`): an error or a signal leaves
none of them, and existing tables are refused without ``overwrite`` before any work.
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np

from ..errors import OutputError, SurveyError

#: The tables of one TIN, by layer.
TABLES = ("triangles", "vertices", "constraint_edges", "metadata")
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_GEOMETRY_TYPES = {
    "POINT": "Point",
    "LINESTRING": "LineString",
    "POLYGON": "Polygon",
    "MULTIPOINT": "MultiPoint",
    "MULTILINESTRING": "MultiLineString",
    "MULTIPOLYGON": "MultiPolygon",
    "GEOMETRY": "Unknown",
}


def conninfo(source: str) -> str:
    """The libpq connection string of ``PG:…``."""
    return str(source)[3:].strip()


def connect(source: str) -> Any:
    """A psycopg connection, or a one-line SurveyError naming the source (password hidden)."""
    try:
        import psycopg
    except ImportError:
        raise SurveyError(
            f"{_shown(source)}: reading or writing PostGIS needs the Python package "
            "'psycopg': pip install \"tin-refine[io]\""
        ) from None
    try:
        return psycopg.connect(conninfo(source), connect_timeout=20)
    except psycopg.Error as exc:
        raise SurveyError(f"{_shown(source)}: cannot connect: {_one_line(exc)}") from None


def _shown(source: str) -> str:
    """The source for a message, its password replaced."""
    return re.sub(r"(password\s*=\s*)(\S+)", r"\1***", str(source))


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


# --- reading ------------------------------------------------------------------------------


def layer_names(source: str) -> list[str]:
    with connect(source) as conn:
        rows = conn.execute(
            "SELECT f_table_schema, f_table_name FROM geometry_columns "
            "ORDER BY f_table_schema, f_table_name"
        ).fetchall()
    return [name if schema == "public" else f"{schema}.{name}" for schema, name in rows]


def _table(layer: str) -> tuple[str, str]:
    schema, _, name = layer.rpartition(".")
    return schema or "public", name


def _describe(conn: Any, source: str, layer: str) -> dict[str, Any]:
    schema, name = _table(layer)
    found = conn.execute(
        "SELECT f_geometry_column, srid, type, coord_dimension FROM geometry_columns "
        "WHERE f_table_schema = %s AND f_table_name = %s",
        (schema, name),
    ).fetchone()
    if found is None:
        raise SurveyError(f"{_shown(source)}: no layer {layer!r} (layers: "
                          f"{', '.join(layer_names(source)) or 'none'})")  # fmt: skip
    geometry, srid, kind, dims = found
    columns = conn.execute(
        "SELECT a.attname, format_type(a.atttypid, a.atttypmod), "
        "  coalesce((SELECT true FROM pg_index i WHERE i.indrelid = a.attrelid AND "
        "    i.indisprimary AND a.attnum = ANY(i.indkey)), false) "
        "FROM pg_attribute a JOIN pg_class c ON c.oid = a.attrelid "
        "JOIN pg_namespace n ON n.oid = c.relnamespace "
        "WHERE n.nspname = %s AND c.relname = %s AND a.attnum > 0 AND NOT a.attisdropped "
        "ORDER BY a.attnum",
        (schema, name),
    ).fetchall()
    fid = next((c for c, t, pk in columns if pk and t in ("integer", "bigint")), None)
    fields = [c for c, _, _ in columns if c not in (geometry, fid)]
    base = _GEOMETRY_TYPES.get(str(kind).upper().rstrip("ZM"), "Unknown")
    return {
        "schema": schema,
        "table": name,
        "geometry_column": geometry,
        "fid_column": fid,
        "fields": fields,
        "crs": f"EPSG:{srid}" if srid and srid > 0 else None,
        "geometry_type": f"{base} Z" if dims == 3 and base != "Unknown" else base,
    }


def read_info(source: str, layer: str) -> dict[str, Any]:
    """``pyogrio.read_info``'s keys for a PostGIS table."""
    with connect(source) as conn:
        info = _describe(conn, source, layer)
        schema, name = info["schema"], info["table"]
        count = conn.execute(f'SELECT count(*) FROM "{schema}"."{name}"').fetchone()[0]
    return {
        "fields": np.array(info["fields"], dtype=object),
        "crs": info["crs"],
        "geometry_type": info["geometry_type"],
        "features": int(count),
        "layer_metadata": None,
        "driver": "PostgreSQL",
        "fid_column": info["fid_column"] or "",
        "geometry_name": info["geometry_column"],
    }


def read_raw(
    source: str,
    layer: str,
    *,
    columns: list[str] | None = None,
    return_fids: bool = False,
    read_geometry: bool = True,
) -> tuple:
    """``pyogrio.raw.read``'s ``(meta, fids, wkb, field data)`` for a PostGIS table, in
    the order of its primary key (else the table's). Fids are the primary key, or the
    1-based row number."""
    with connect(source) as conn:
        info = _describe(conn, source, layer)
        wanted = info["fields"] if columns is None else [c for c in columns if c in info["fields"]]
        select = [f'"{info["fid_column"]}"' if info["fid_column"] else "row_number() OVER ()"]
        if read_geometry:
            select.append(f'ST_AsBinary("{info["geometry_column"]}")')
        select += [f'"{c}"' for c in wanted]
        order = f' ORDER BY "{info["fid_column"]}"' if info["fid_column"] else ""
        rows = conn.execute(
            f'SELECT {", ".join(select)} FROM "{info["schema"]}"."{info["table"]}"{order}'
        ).fetchall()
    fid = np.array([r[0] for r in rows], dtype=np.int64)
    wkb = None
    first_field = 1
    if read_geometry:
        wkb = np.array([None if r[1] is None else bytes(r[1]) for r in rows], dtype=object)
        first_field = 2
    data = [_column([r[first_field + k] for r in rows]) for k in range(len(wanted))]
    meta = {
        "fields": np.array(wanted, dtype=object),
        "crs": info["crs"],
        "geometry_type": info["geometry_type"],
        "fid_column": info["fid_column"],
    }
    return meta, (fid if return_fids else None), wkb, data


def _column(values: list) -> np.ndarray:
    try:
        return np.array([np.nan if v is None else float(v) for v in values], dtype=np.float64)
    except (TypeError, ValueError):
        return np.array(values, dtype=object)


# --- writing ------------------------------------------------------------------------------


def target(spec: str) -> tuple[str, str, str]:
    """``(source, schema, prefix)`` of ``PG:…|layername=[schema.]prefix`` or
    ``PG:…:[schema.]prefix`` (default: ``public``, ``tin``)."""
    from .layers import parse_spec

    source, layer = parse_spec(spec)
    schema, _, prefix = (layer or "tin").rpartition(".")
    schema = schema or "public"
    for part in (schema, prefix):
        if not _IDENTIFIER.fullmatch(part):
            raise OutputError(
                f"{_shown(spec)}: {part!r} is no plain table name (letters, digits, _)"
            )
    return str(source), schema, prefix


def table_names(schema: str, prefix: str) -> list[str]:
    return [f"{schema}.{prefix}_{t}" for t in TABLES]


def check_output(spec: str, overwrite: bool) -> None:
    """Refuses, before any work, a database that cannot be reached, lacks PostGIS, or
    already has the TIN's tables (without ``overwrite``)."""
    source, schema, prefix = target(spec)
    try:
        with connect(source) as conn:
            if (
                conn.execute("SELECT 1 FROM pg_extension WHERE extname = 'postgis'").fetchone()
                is None
            ):
                raise OutputError(f"{_shown(source)}: the database has no PostGIS extension")
            if (
                conn.execute("SELECT 1 FROM pg_namespace WHERE nspname = %s", (schema,)).fetchone()
                is None
            ):
                raise OutputError(f"{_shown(source)}: no schema {schema!r}")
            existing = _existing(conn, schema, prefix)
    except SurveyError as exc:
        raise OutputError(str(exc)) from None
    if existing and not overwrite:
        raise OutputError(
            f"{_shown(source)}: table {existing[0]} exists (use --overwrite to replace "
            f"the TIN's tables {', '.join(table_names(schema, prefix))})"
        )


def _existing(conn: Any, schema: str, prefix: str) -> list[str]:
    names = [f"{prefix}_{t}" for t in TABLES]
    rows = conn.execute(
        "SELECT tablename FROM pg_tables WHERE schemaname = %s AND tablename = ANY(%s)",
        (schema, names),
    ).fetchall()
    return [f"{schema}.{r[0]}" for r in rows]


class _Transaction:
    """An open psycopg transaction: ``commit()`` or ``rollback()``, then closed."""

    def __init__(self, conn: Any) -> None:
        self.conn = conn

    def commit(self) -> None:
        try:
            self.conn.commit()
        finally:
            self.conn.close()

    def rollback(self) -> None:
        try:
            self.conn.rollback()
        finally:
            self.conn.close()


def write_tin(tin: Any, spec: str, *, overwrite: bool = False) -> list[str]:
    """The TIN's tables in one transaction (see the module docstring); returns their
    names. Inside a CLI run the commit waits for the run's other outputs."""
    from ..attributes import names_of, triangle_attributes, vertex_attributes
    from ..survey import LINE_KINDS
    from .atomic import current_run
    from .gpkg import dataset_metadata, linestring_wkb, point_wkb, polygon_wkb

    source, schema, prefix = target(spec)
    srid = _srid(tin.crs, spec)
    conn = connect(source)
    transaction = _Transaction(conn)
    try:
        existing = _existing(conn, schema, prefix)
        if existing and not overwrite:
            raise OutputError(f"{_shown(source)}: table {existing[0]} exists (use --overwrite)")
        for name in existing:
            conn.execute(f'DROP TABLE "{schema}"."{name.split(".", 1)[1]}"')
        layers = [
            ("triangles", "PolygonZ", polygon_wkb(tin), triangle_attributes(tin)),
            ("vertices", "PointZ", point_wkb(tin), vertex_attributes(tin)),
            (
                "constraint_edges",
                "LineStringZ",
                linestring_wkb(tin),
                {"kind": names_of(tin.constraint_kind, LINE_KINDS, "constraint edge")},
            ),
        ]
        for layer, kind, wkb, fields in layers:
            _write_layer(conn, schema, f"{prefix}_{layer}", kind, srid, wkb, fields)
        table = f'"{schema}"."{prefix}_metadata"'
        conn.execute(f"CREATE TABLE {table} (key text PRIMARY KEY, value text)")
        with conn.cursor().copy(f"COPY {table} (key, value) FROM STDIN") as copy:
            for key, value in dataset_metadata(tin).items():
                copy.write_row((key, value))
    except BaseException as exc:
        transaction.rollback()
        if isinstance(exc, Exception) and type(exc).__module__.startswith("psycopg"):
            raise OutputError(f"{_shown(source)}: writing the TIN: {_one_line(exc)}") from None
        raise
    run = current_run()
    if run is not None:
        run.defer_transaction(transaction)
    else:
        transaction.commit()
    return table_names(schema, prefix)


def _srid(crs: str | None, spec: str) -> int:
    if crs and re.fullmatch(r"EPSG:\d+", crs):
        return int(crs.split(":")[1])
    raise OutputError(f"{_shown(spec)}: PostGIS output needs a CRS with an EPSG code, not {crs!r}")


def _write_layer(conn, schema, name, kind, srid, wkb, fields) -> None:
    """One table: ``fid`` serial key, the fields, typed geometry, a GiST index."""
    table = f'"{schema}"."{name}"'
    columns = []
    for field, values in fields.items():
        sql_type = "text" if np.asarray(values).dtype == object else "double precision"
        columns.append(f'"{field}" {sql_type}')
    conn.execute(
        f"CREATE TABLE {table} (fid bigserial PRIMARY KEY, {', '.join(columns)}, geom geometry)"
    )
    names = ", ".join(f'"{f}"' for f in fields)
    rows = zip(*[np.asarray(v).tolist() for v in fields.values()], (bytes(w).hex() for w in wkb))
    with conn.cursor().copy(f"COPY {table} ({names}, geom) FROM STDIN") as copy:
        for row in rows:
            copy.write_row(row)
    # The geometry typed with its CRS after the rows: COPY then reads plain (ISO) WKB.
    conn.execute(
        f"ALTER TABLE {table} ALTER COLUMN geom TYPE geometry({kind}, {srid}) "
        f"USING ST_SetSRID(geom, {srid})"
    )
    conn.execute(f'CREATE INDEX "{name}_geom" ON {table} USING gist (geom)')
