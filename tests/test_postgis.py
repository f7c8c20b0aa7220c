"""Any GDAL data source in, a database out (issue 15): soundings read from PostgreSQL +
PostGIS, a connection string whose layer survives colons, a zipped GeoPackage through
``/vsizip/``, and the TIN written to PostGIS in one transaction, refused without
``--overwrite`` when its tables exist, nothing left when the command fails.

The server is Debian's PostgreSQL 15 with PostGIS 3, started by the tests on 127.0.0.1
(``tests/pg.py``) and stopped afterwards.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

pyogrio = pytest.importorskip("pyogrio")
shapely = pytest.importorskip("shapely")
pytest.importorskip("pyproj")

from pg import postgis_server

from tin_refine.cli import main

ROOT = Path(__file__).resolve().parents[1]
HARBOUR = ROOT / "sample_surveys" / "synthetic_harbour" / "harbour.gpkg"


@pytest.fixture(scope="module")
def database():
    psycopg = pytest.importorskip("psycopg")
    with postgis_server() as dsn:
        meta, fid, wkb, fields = pyogrio.raw.read(str(HARBOUR), layer="soundings",
                                                  return_fids=True)  # fmt: skip
        depth = dict(zip(meta["fields"], fields))["depth"]
        with psycopg.connect(dsn) as conn:
            conn.execute(
                "CREATE TABLE soundings (id integer PRIMARY KEY, depth double precision, "
                "geom geometry(Point, 32618))"
            )
            with conn.cursor().copy("COPY soundings (id, depth, geom) FROM STDIN") as copy:
                for i, d, w in zip(fid, depth, wkb):
                    copy.write_row((int(i), float(d), "SRID=32618;" + shapely.from_wkb(w).wkt))
        yield dsn, psycopg


def tables(psycopg, dsn: str, schema: str) -> list[str]:
    with psycopg.connect(dsn) as conn:
        rows = conn.execute(
            "SELECT tablename FROM pg_tables WHERE schemaname = %s ORDER BY tablename", (schema,)
        ).fetchall()
    return [r[0] for r in rows]


def gpkg_tin(path: Path) -> tuple[np.ndarray, int]:
    _, _, wkb, _ = pyogrio.raw.read(str(path), layer="vertices")
    xyz = shapely.get_coordinates(shapely.from_wkb(wkb), include_z=True)
    return xyz[np.lexsort(xyz.T[::-1])], pyogrio.read_info(str(path), layer="triangles")["features"]


def test_soundings_from_postgis_build_the_same_tin_as_from_the_file(database, tmp_path, capsys):
    dsn, _ = database
    from_db, from_file = tmp_path / "db.gpkg", tmp_path / "file.gpkg"
    assert main(["build", f"PG:{dsn}:soundings", "-o", str(from_db), "-q"]) == 0
    assert main(["build", f"{HARBOUR}:soundings", "-o", str(from_file), "-q"]) == 0
    a, b = gpkg_tin(from_db), gpkg_tin(from_file)
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1] == b[1] > 10_000
    # the layer named the QGIS way survives a connection string with colons in it
    odd = f"PG:{dsn} application_name=a:b|layername=soundings"
    assert main(["build", odd, "-o", str(tmp_path / "odd.gpkg"), "-q"]) == 0
    np.testing.assert_array_equal(gpkg_tin(tmp_path / "odd.gpkg")[0], b[0])
    capsys.readouterr()
    assert main(["info", f"PG:{dsn}"]) == 0
    listed = capsys.readouterr().out
    assert "soundings" in listed and "Point" in listed and "EPSG:32618" in listed


def test_a_missing_table_or_server_is_one_line(database, tmp_path, capsys):
    dsn, _ = database
    assert main(["build", f"PG:{dsn}:nothing", "-o", str(tmp_path / "o.gpkg"), "-q"]) == 1
    err = capsys.readouterr().err.strip()
    assert "no layer 'nothing'" in err and len(err.splitlines()) == 1
    bad = "PG:host=127.0.0.1 port=1 dbname=survey user=tin password=secret"
    assert main(["build", f"{bad}:soundings", "-o", str(tmp_path / "o.gpkg"), "-q"]) == 1
    err = capsys.readouterr().err.strip()
    assert "cannot connect" in err and "secret" not in err and len(err.splitlines()) == 1
    assert not (tmp_path / "o.gpkg").exists()


def test_a_zipped_geopackage_through_vsizip(tmp_path):
    archive = tmp_path / "survey.zip"
    with zipfile.ZipFile(archive, "w") as z:
        z.write(HARBOUR, "harbour.gpkg")
    out = tmp_path / "t.gpkg"
    assert main(["build", f"/vsizip/{archive}/harbour.gpkg:soundings", "-o", str(out), "-q"]) == 0
    assert main(["build", f"{HARBOUR}:soundings", "-o", str(tmp_path / "f.gpkg"), "-q"]) == 0
    np.testing.assert_array_equal(gpkg_tin(out)[0], gpkg_tin(tmp_path / "f.gpkg")[0])


def test_the_tin_goes_to_postgis_in_one_transaction(database, tmp_path, capsys):
    dsn, psycopg = database
    target = f"PG:{dsn}|layername=hydro.harbour"
    report = tmp_path / "r.json"
    argv = ["build", f"{HARBOUR}:soundings", "-o", target, "-o", str(tmp_path / "t.gpkg"),
            "--report", str(report), "-q"]  # fmt: skip
    assert main(argv) == 0
    names = ["harbour_constraint_edges", "harbour_metadata", "harbour_triangles",
             "harbour_vertices"]  # fmt: skip
    assert tables(psycopg, dsn, "hydro") == names
    rep = json.loads(report.read_text())
    with psycopg.connect(dsn) as conn:
        n_tri = conn.execute("SELECT count(*) FROM hydro.harbour_triangles").fetchone()[0]
        srid = conn.execute("SELECT Find_SRID('hydro', 'harbour_vertices', 'geom')").fetchone()[0]
        kind = conn.execute(
            "SELECT type, coord_dimension FROM geometry_columns WHERE f_table_name = %s",
            ("harbour_triangles",),
        ).fetchone()
        z = conn.execute("SELECT ST_Z(geom), z, depth, source, contributor FROM "
                         "hydro.harbour_vertices ORDER BY fid LIMIT 1").fetchone()  # fmt: skip
        meta = dict(conn.execute("SELECT key, value FROM hydro.harbour_metadata").fetchall())
        index = conn.execute(
            "SELECT count(*) FROM pg_indexes WHERE schemaname = 'hydro' AND indexdef LIKE '%gist%'"
        ).fetchone()[0]
    assert n_tri == rep["triangles"] and srid == 32618 and kind == ("POLYGON", 3)
    assert z[0] == z[1] == -z[2] and z[3] == "sounding" and z[4] == f"{HARBOUR}:soundings"
    assert meta["vertical_datum"] == (rep["vertical_datum"] or "unknown")
    assert json.loads(meta["report"])["triangles"] == n_tri
    assert index == 3
    assert "password" not in json.dumps(rep["outputs"]) and rep["outputs"][0].startswith("PG:")
    # the TIN read back from the database builds the same grid as from the GeoPackage
    # (the tables are a source like any other)
    assert main(["build", f"PG:{dsn}:hydro.harbour_vertices", "-o", str(tmp_path / "again.gpkg"),
                 "--z-field", "depth", "-q"]) == 0  # fmt: skip

    # existing tables: refused before any work, without --overwrite; the tables unchanged
    capsys.readouterr()
    again = ["build", f"{HARBOUR}:soundings", "-o", target, "-q"]
    assert main(again) == 1
    err = capsys.readouterr().err
    assert "hydro.harbour_" in err and "exists (use --overwrite" in err
    with psycopg.connect(dsn) as conn:
        assert conn.execute("SELECT count(*) FROM hydro.harbour_triangles").fetchone()[0] == n_tri
    # --overwrite replaces them, in the same one transaction
    h = str(HARBOUR)
    second = tmp_path / "r2.json"
    assert main([*again, "--boundary", f"{h}:boundary", "--overwrite", "--report",
                 str(second)]) == 0  # fmt: skip
    with psycopg.connect(dsn) as conn:
        replaced = conn.execute("SELECT count(*) FROM hydro.harbour_triangles").fetchone()[0]
    assert replaced == json.loads(second.read_text())["triangles"] != n_tri
    assert tables(psycopg, dsn, "hydro") == names


def test_a_failing_command_leaves_no_table(database, tmp_path, monkeypatch):
    """The database's transaction is committed only when every output of the command is
    written: a later writer failing (here the GeoPackage's) rolls it back."""
    dsn, psycopg = database
    from tin_refine.io import writers

    def broken(*args, **kwargs):
        raise OSError("the disk is full")

    monkeypatch.setattr(writers, "write_tin", broken)
    target = f"PG:{dsn}|layername=hydro.failed"
    argv = ["build", f"{HARBOUR}:soundings", "-o", target, "-o", str(tmp_path / "t.gpkg"), "-q"]
    assert main(argv) == 1
    assert not [t for t in tables(psycopg, dsn, "hydro") if t.startswith("failed_")]
    assert not (tmp_path / "t.gpkg").exists()
    with psycopg.connect(dsn) as conn:  # no transaction left open on the server
        open_ = conn.execute(
            "SELECT count(*) FROM pg_stat_activity WHERE state LIKE 'idle in transaction%'"
        ).fetchone()[0]
    assert open_ == 0


def test_a_target_without_postgis_or_with_a_bad_name_is_refused_before_work(database, tmp_path,
                                                                              capsys):  # fmt: skip
    dsn, _ = database
    argv = ["build", f"{HARBOUR}:soundings", "-o", f"PG:{dsn}|layername=no_schema.t", "-q"]
    assert main(argv) == 1
    assert "no schema 'no_schema'" in capsys.readouterr().err
    argv = ["build", f"{HARBOUR}:soundings", "-o", f"PG:{dsn}|layername=bad-name", "-q"]
    assert main(argv) == 1
    assert "no plain table name" in capsys.readouterr().err
