"""GeoPackage and Shapefile writers, read back with GDAL through pyogrio.

Skipped as a whole where pyogrio is missing (one CI leg runs without it); the LandXML
and 2DM writers are tested in tests/test_io_text_writers.py.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pyproj = pytest.importorskip("pyproj")

pyogrio = pytest.importorskip("pyogrio")
shapely = pytest.importorskip("shapely")

from pyogrio import raw
from test_io_text_writers import bits, grid_tin, random_tin

from tin_refine.errors import OutputError
from tin_refine.io import gpkg
from tin_refine.io.writers import write_tin
from tin_refine.survey import LINE_KINDS, VERTEX_SOURCES, SurfaceTin


@pytest.fixture(params=["grid", "random"])
def tin(request: pytest.FixtureRequest) -> SurfaceTin:
    return grid_tin() if request.param == "grid" else random_tin()


def read(path: Path, layer: str | None = None) -> tuple[dict, np.ndarray, dict[str, np.ndarray]]:
    meta, _, wkb, values = raw.read(path, layer=layer)
    return meta, shapely.from_wkb(wkb), dict(zip(meta["fields"], values))


def reference_attributes(tin: SurfaceTin) -> dict[str, np.ndarray]:
    """The triangle figures the slow, obvious way (one triangle at a time)."""
    rows = []
    for i, j, k in tin.triangles:
        p = [np.array([*tin.vertices[v], tin.z[v]]) for v in (i, j, k)]
        normal = np.cross(p[1] - p[0], p[2] - p[0])
        area = 0.5 * abs(normal[2])
        a, b, c = (np.linalg.norm((p[m] - p[n])[:2]) for m, n in ((1, 2), (2, 0), (0, 1)))
        inradius = 2 * area / (a + b + c)
        circumradius = a * b * c / (4 * area)
        depths = [-tin.z[v] for v in (i, j, k)]
        slope = np.degrees(np.arccos(abs(normal[2]) / np.linalg.norm(normal)))
        rows.append(
            [min(depths), max(depths), sum(depths) / 3, slope, inradius / circumradius, area]
        )
    names = ["depth_min", "depth_max", "depth_mean", "slope", "aar", "area"]
    return dict(zip(names, np.array(rows).T))


def corners(tin: SurfaceTin) -> np.ndarray:
    return np.column_stack([tin.vertices, tin.z])[tin.triangles]  # (T, 3, 3)


# ----------------------------------------------------------------------------- GeoPackage


def test_gpkg_layers_crs_and_counts(tin: SurfaceTin, tmp_path: Path) -> None:
    out = tmp_path / "tin.gpkg"
    gpkg.write_gpkg(tin, out)
    layers = dict(pyogrio.list_layers(out))
    assert layers == {
        "triangles": "Polygon Z",
        "vertices": "Point Z",
        "constraint_edges": "LineString Z",
        "tin_refine_metadata": None,
    }
    counts = {"triangles": tin.n_triangles, "vertices": tin.n_vertices}
    counts["constraint_edges"] = len(tin.constraint_edges)
    for layer, count in counts.items():
        info = pyogrio.read_info(out, layer=layer)
        # the TIN's CRS compounded with the height CRS of its datum, axis up (issue 16)
        crs = pyproj.CRS.from_wkt(info["crs"])
        horizontal, vertical = crs.sub_crs_list
        assert horizontal.to_epsg() == 32618
        assert vertical.name == f"{tin.vertical_datum} height"
        assert vertical.axis_info[0].direction == "up"
        assert info["features"] == count
        assert info["layer_metadata"]["z_positive"] == "up"
        assert info["layer_metadata"]["depth_positive"] == "down"
        assert info["layer_metadata"]["vertical_datum"] == tin.vertical_datum
        assert info["dataset_metadata"] is None
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tin.gpkg"]


def test_gpkg_triangles_geometry_and_attributes(tin: SurfaceTin, tmp_path: Path) -> None:
    out = tmp_path / "tin.gpkg"
    gpkg.write_gpkg(tin, out)
    meta, geoms, fields = read(out, "triangles")
    assert list(meta["fields"]) == ["depth_min", "depth_max", "depth_mean", "slope", "aar", "area"]
    rings = shapely.get_coordinates(geoms, include_z=True).reshape(tin.n_triangles, 4, 3)
    expected = corners(tin)
    # Every coordinate bit-identical, Z = elevation positive up, ring closed and CCW.
    assert np.array_equal(bits(rings[:, :3]), bits(expected))
    assert np.array_equal(rings[:, 3], rings[:, 0])
    assert shapely.is_ccw(shapely.get_exterior_ring(geoms)).all()
    reference = reference_attributes(tin)
    for name, values in reference.items():
        np.testing.assert_allclose(fields[name], values, rtol=1e-9, atol=1e-12, err_msg=name)
    assert np.array_equal(fields["depth_min"], -expected[:, :, 2].max(axis=1))
    assert np.array_equal(fields["depth_max"], -expected[:, :, 2].min(axis=1))
    assert (fields["aar"] > 0).all() and (fields["aar"] <= 0.5 + 1e-12).all()


def test_gpkg_vertices_and_edges(tin: SurfaceTin, tmp_path: Path) -> None:
    out = tmp_path / "tin.gpkg"
    gpkg.write_gpkg(tin, out)
    _, points, fields = read(out, "vertices")
    xyz = shapely.get_coordinates(points, include_z=True)
    assert np.array_equal(bits(xyz[:, :2]), bits(tin.vertices))
    assert np.array_equal(bits(xyz[:, 2]), bits(tin.z))  # geometry Z is elevation, up
    assert np.array_equal(bits(fields["z"]), bits(tin.z))
    assert np.array_equal(fields["depth"], -tin.z)
    assert list(fields["source"]) == [VERTEX_SOURCES[s] for s in tin.source]

    _, lines, fields = read(out, "constraint_edges")
    ends = shapely.get_coordinates(lines, include_z=True).reshape(-1, 2, 3)
    assert np.array_equal(ends, np.column_stack([tin.vertices, tin.z])[tin.constraint_edges])
    assert list(fields["kind"]) == [LINE_KINDS[k] for k in tin.constraint_kind]


def test_gpkg_sign_of_a_known_sounding(tmp_path: Path) -> None:
    tin = grid_tin()  # vertex 8 is a sounding 12.5 m deep: z = -12.5
    gpkg.write_gpkg(tin, tmp_path / "t.gpkg")
    _, points, fields = read(tmp_path / "t.gpkg", "vertices")
    assert shapely.get_z(points[8]) == -12.5
    assert fields["depth"][8] == 12.5
    _, _, tri = read(tmp_path / "t.gpkg", "triangles")
    assert tri["depth_max"].max() == 12.5 and tri["depth_min"].min() == 0.0


def test_gpkg_metadata_table(tmp_path: Path) -> None:
    gpkg.write_gpkg(grid_tin(), tmp_path / "t.gpkg")
    _, _, fields = read(tmp_path / "t.gpkg", gpkg.METADATA_TABLE)
    rows = dict(zip(fields["key"], fields["value"]))
    assert rows["z_positive"] == "up" and rows["depth_positive"] == "down"
    assert rows["vertical_datum"] == "MLLW"
    assert rows["crs"] == "EPSG:32618"
    assert json.loads(rows["report"])["soundings_read"] == 9


def test_gpkg_without_spatial_index(tmp_path: Path) -> None:
    gpkg.write_gpkg(random_tin(), tmp_path / "t.gpkg", spatial_index=False)
    info = pyogrio.read_info(tmp_path / "t.gpkg", layer="triangles")
    assert info["features"] == random_tin().n_triangles


def test_gpkg_failing_write_leaves_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real = gpkg._write_layer

    def fail_on_vertices(path, layer, *args, **kwargs):
        if layer.name == "vertices":
            raise RuntimeError("disk full")
        real(path, layer, *args, **kwargs)

    monkeypatch.setattr(gpkg, "_write_layer", fail_on_vertices)
    # A writer's failure is one OutputError naming the target, not the temporary file.
    with pytest.raises(OutputError, match=r"out\.gpkg: cannot write: disk full"):
        write_tin(grid_tin(), tmp_path / "out.gpkg")
    assert list(tmp_path.iterdir()) == []


def test_gpkg_overwrite_rules(tmp_path: Path) -> None:
    out = tmp_path / "out.gpkg"
    gpkg.write_gpkg(grid_tin(), out)
    with pytest.raises(OutputError, match="exists"):
        gpkg.write_gpkg(random_tin(), out)
    assert pyogrio.read_info(out, layer="triangles")["features"] == 8
    gpkg.write_gpkg(random_tin(), out, overwrite=True)
    assert pyogrio.read_info(out, layer="triangles")["features"] == random_tin().n_triangles
    with pytest.raises(OutputError, match="is an input"):
        write_tin(grid_tin(), out, overwrite=True, inputs=[out])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.gpkg"]


def test_bad_source_code_is_refused(tmp_path: Path) -> None:
    from dataclasses import replace

    t = grid_tin()
    source = t.source.copy()
    source[3] = 9
    with pytest.raises(OutputError, match="vertex 3: code 9"):
        gpkg.write_gpkg(replace(t, source=source), tmp_path / "t.gpkg")
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------------------ Shapefile


def test_shapefile_set(tin: SurfaceTin, tmp_path: Path) -> None:
    paths = write_tin(tin, tmp_path / "survey.shp")
    assert paths == [tmp_path / "survey_triangles.shp", tmp_path / "survey_vertices.shp"]
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted(
        f"survey_{layer}{ext}"
        for layer in ("triangles", "vertices")
        for ext in gpkg.SHAPEFILE_PARTS
    )
    meta, geoms, fields = read(paths[0])
    assert meta["crs"] == "EPSG:32618" and meta["geometry_type"] == "Polygon Z"
    assert len(geoms) == tin.n_triangles
    assert list(meta["fields"]) == ["depth_min", "depth_max", "depth_mean", "slope", "aar", "area"]
    # Shapefile rings are clockwise: compare each triangle's corners as a set.
    rings = shapely.get_coordinates(geoms, include_z=True).reshape(tin.n_triangles, 4, 3)
    order = np.lexsort(rings[:, :3].transpose(2, 0, 1)[::-1], axis=-1)
    got = np.take_along_axis(rings[:, :3], order[..., None], axis=1)
    expected = corners(tin)
    order = np.lexsort(expected.transpose(2, 0, 1)[::-1], axis=-1)
    assert np.array_equal(got, np.take_along_axis(expected, order[..., None], axis=1))
    for name, values in reference_attributes(tin).items():  # DBF keeps 15 decimals
        np.testing.assert_allclose(fields[name], values, rtol=1e-12, atol=1e-12, err_msg=name)

    meta, points, fields = read(paths[1])
    assert meta["geometry_type"] == "Point Z"
    assert np.array_equal(shapely.get_z(points), tin.z)
    np.testing.assert_allclose(fields["depth"], -tin.z, atol=1e-12)
    assert list(fields["source"]) == [VERTEX_SOURCES[s] for s in tin.source]


def test_shapefile_refuses_any_existing_part(tmp_path: Path) -> None:
    (tmp_path / "s_vertices.dbf").write_text("old")
    with pytest.raises(OutputError, match="s_vertices.dbf: exists"):
        gpkg.write_shapefile(grid_tin(), tmp_path / "s.shp")
    assert [p.name for p in tmp_path.iterdir()] == ["s_vertices.dbf"]


def test_shapefile_overwrite_removes_stale_index(tmp_path: Path) -> None:
    gpkg.write_shapefile(grid_tin(), tmp_path / "s.shp")
    (tmp_path / "s_triangles.qix").write_bytes(b"stale")
    gpkg.write_shapefile(random_tin(), tmp_path / "s.shp", overwrite=True)
    assert not (tmp_path / "s_triangles.qix").exists()
    assert pyogrio.read_info(tmp_path / "s_triangles.shp")["features"] == random_tin().n_triangles


def test_shapefile_failing_write_leaves_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = gpkg._write_layer

    def fail_on_vertices(path, layer, *args, **kwargs):
        if layer.name == "vertices":
            raise RuntimeError("disk full")
        real(path, layer, *args, **kwargs)

    monkeypatch.setattr(gpkg, "_write_layer", fail_on_vertices)
    with pytest.raises(OutputError, match="cannot write: disk full"):
        gpkg.write_shapefile(grid_tin(), tmp_path / "s.shp")
    assert list(tmp_path.iterdir()) == []


def test_shapefile_input_refused(tmp_path: Path) -> None:
    survey = tmp_path / "s_vertices.shp"
    survey.write_bytes(b"input")
    with pytest.raises(OutputError, match="is an input"):
        gpkg.write_shapefile(grid_tin(), tmp_path / "s.shp", overwrite=True, inputs=[survey])
    assert survey.read_bytes() == b"input"


def test_gpkg_without_constraint_edges(tmp_path: Path) -> None:
    from dataclasses import replace

    t = replace(
        grid_tin(),
        constraint_edges=np.empty((0, 2), dtype=np.int64),
        constraint_kind=np.empty(0, dtype=np.uint8),
    )
    gpkg.write_gpkg(t, tmp_path / "t.gpkg")
    info = pyogrio.read_info(tmp_path / "t.gpkg", layer="constraint_edges")
    assert info["features"] == 0 and info["geometry_type"] == "LineString Z"
    from tin_refine.products.vertical import horizontal_crs

    assert horizontal_crs(info["crs"]) == "EPSG:32618"


# ------------------------------------------------------------- GeoPackage: bulk vs GDAL path


def sqlite_rows(path: Path, sql: str, params: tuple = ()) -> list[tuple]:
    """Rows of ``sql`` on the file, read with Python's own SQLite (no GDAL)."""
    import sqlite3
    from contextlib import closing

    with closing(sqlite3.connect(path)) as conn:
        return conn.execute(sql, params).fetchall()


@pytest.fixture(params=[True, False], ids=["index", "no-index"])
def both_paths(request: pytest.FixtureRequest, tin: SurfaceTin, tmp_path: Path):
    """The same TIN written by the bulk (default) and the GDAL path."""
    bulk, slow = tmp_path / "bulk.gpkg", tmp_path / "gdal.gpkg"
    gpkg.write_gpkg(tin, bulk, spatial_index=request.param)
    gpkg.write_gpkg(tin, slow, spatial_index=request.param, engine="gdal")
    return bulk, slow, request.param


def test_gpkg_bulk_and_gdal_paths_read_alike(both_paths) -> None:
    bulk, slow, _ = both_paths
    assert pyogrio.list_layers(bulk).tolist() == pyogrio.list_layers(slow).tolist()
    for layer in [*gpkg.LAYERS, gpkg.METADATA_TABLE]:
        a, b = (pyogrio.read_info(p, layer=layer) for p in (bulk, slow))
        for key in ("features", "crs", "geometry_type", "fields", "dtypes", "layer_metadata"):
            assert np.array_equal(a[key], b[key]), (layer, key)
        assert str(a["total_bounds"]) == str(b["total_bounds"]), layer  # None or equal
        meta_a, fids_a, wkb_a, values_a = raw.read(bulk, layer=layer, return_fids=True)
        _, fids_b, wkb_b, values_b = raw.read(slow, layer=layer, return_fids=True)
        assert np.array_equal(fids_a, fids_b)
        if wkb_a is not None:  # every geometry's WKB, as GDAL reads it back, byte for byte
            assert list(wkb_a) == list(wkb_b), layer
        for name, x, y in zip(meta_a["fields"], values_a, values_b):
            if (layer, name) == ("triangles", "slope"):
                # The bulk path's slope is the C library's atan2, the GDAL path's numpy's,
                # whose SIMD kernel may differ in the last bit.
                np.testing.assert_allclose(x, y, rtol=1e-12, atol=0)
            elif x.dtype.kind == "f":
                assert np.array_equal(bits(x), bits(y)), (layer, name)
            else:
                assert list(x) == list(y), (layer, name)


def test_gpkg_bulk_path_writes_gdal_bytes(both_paths) -> None:
    """Below GDAL: the same blobs, extents, counts, schema and triggers in SQLite."""
    bulk, slow, _ = both_paths
    for layer in gpkg.LAYERS:
        sql = f"SELECT fid, geom FROM {layer} ORDER BY fid"
        assert sqlite_rows(bulk, sql) == sqlite_rows(slow, sql), layer
    sql = "SELECT table_name, data_type, identifier, min_x, min_y, max_x, max_y, srs_id "
    assert sqlite_rows(bulk, sql + "FROM gpkg_contents") == sqlite_rows(
        slow, sql + "FROM gpkg_contents"
    )
    for sql in (
        "SELECT * FROM gpkg_ogr_contents ORDER BY table_name",
        "SELECT * FROM gpkg_geometry_columns ORDER BY table_name",
        "SELECT * FROM gpkg_extensions ORDER BY table_name, extension_name",
        "SELECT srs_id, organization, organization_coordsys_id FROM gpkg_spatial_ref_sys",
        "SELECT type, name, tbl_name, sql FROM sqlite_master ORDER BY name",
        "SELECT * FROM sqlite_sequence ORDER BY name",
        "PRAGMA application_id",
        "PRAGMA user_version",
        "PRAGMA journal_mode",
    ):
        assert sqlite_rows(bulk, sql) == sqlite_rows(slow, sql), sql
    changed = sqlite_rows(bulk, "SELECT last_change FROM gpkg_contents")
    assert all(len(c) == 24 and c.endswith("Z") for (c,) in changed)  # 2026-01-02T03:04:05.678Z


def test_gpkg_bulk_spatial_index(both_paths) -> None:
    bulk, slow, indexed = both_paths
    for layer in gpkg.LAYERS:
        rtree = f"rtree_{layer}_geom"
        tables = sqlite_rows(bulk, f"SELECT name FROM sqlite_master WHERE name = '{rtree}'")
        assert bool(tables) == indexed
        if not indexed:
            continue
        assert sqlite_rows(bulk, f"SELECT rtreecheck('{rtree}')") == [("ok",)]
        # The same boxes (SQLite's outward rounding to float32) for the same features.
        sql = f"SELECT * FROM {rtree} ORDER BY id"
        assert sqlite_rows(bulk, sql) == sqlite_rows(slow, sql), layer


def test_gpkg_bbox_query_through_the_index(tmp_path: Path) -> None:
    tin = random_tin(3000, seed=3)
    out = tmp_path / "t.gpkg"
    gpkg.write_gpkg(tin, out)
    box = (631200.0, 4245300.0, 631450.0, 4245520.0)
    lo, hi = np.array(box[:2]), np.array(box[2:])

    _, fids, _, _ = raw.read(out, layer="vertices", bbox=box, return_fids=True)
    inside = np.flatnonzero(((tin.vertices >= lo) & (tin.vertices <= hi)).all(axis=1))
    assert 50 < len(inside) < tin.n_vertices / 2
    assert np.array_equal(np.sort(fids), inside + 1)

    _, fids, _, _ = raw.read(out, layer="triangles", bbox=box, return_fids=True)
    xy = tin.vertices[tin.triangles]  # (T, 3, 2)
    touching = (xy.max(axis=1) >= lo).all(axis=1) & (xy.min(axis=1) <= hi).all(axis=1)
    candidates = np.flatnonzero(touching)
    # GDAL keeps the envelope hits whose geometry meets the box.
    polygons = shapely.polygons(xy[candidates])
    hits = candidates[shapely.intersects(polygons, shapely.box(*box))]
    assert np.array_equal(np.sort(fids), hits + 1)
    # And the R-tree itself answers the window with every envelope hit (float32 boxes are
    # rounded outwards: a few more, never fewer).
    q = (
        "SELECT id FROM rtree_triangles_geom WHERE maxx >= ? AND minx <= ? "
        "AND maxy >= ? AND miny <= ?"
    )
    ids = {i for (i,) in sqlite_rows(out, q, (box[0], box[2], box[1], box[3]))}
    assert set(candidates + 1) <= ids and len(ids) <= len(candidates) + 50


def test_gpkg_bulk_and_gdal_paths_agree_on_an_empty_layer(tmp_path: Path) -> None:
    from dataclasses import replace

    t = replace(
        grid_tin(),
        constraint_edges=np.empty((0, 2), dtype=np.int64),
        constraint_kind=np.empty(0, dtype=np.uint8),
    )
    gpkg.write_gpkg(t, tmp_path / "a.gpkg")
    gpkg.write_gpkg(t, tmp_path / "b.gpkg", engine="gdal")
    sql = (
        "SELECT min_x, min_y, max_x, max_y FROM gpkg_contents WHERE table_name = 'constraint_edges'"
    )
    assert sqlite_rows(tmp_path / "a.gpkg", sql) == sqlite_rows(tmp_path / "b.gpkg", sql)
    sql = "SELECT feature_count FROM gpkg_ogr_contents WHERE table_name = 'constraint_edges'"
    assert sqlite_rows(tmp_path / "a.gpkg", sql) == [(0,)]


def test_gpkg_engine_is_checked(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="engine"):
        gpkg.write_gpkg(grid_tin(), tmp_path / "t.gpkg", engine="fast")
    assert list(tmp_path.iterdir()) == []


def test_gpkg_failing_bulk_fill_leaves_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def fail(path, tin):
        raise RuntimeError("disk full")

    monkeypatch.setattr(gpkg, "_fill_rows", fail)
    with pytest.raises(OutputError, match="out.gpkg: writing the rows: disk full"):
        gpkg.write_gpkg(grid_tin(), tmp_path / "out.gpkg")
    assert list(tmp_path.iterdir()) == []


def test_gpkg_fill_refuses_a_table_with_rows(tmp_path: Path) -> None:
    from tin_refine import _core

    out = tmp_path / "t.gpkg"
    t = grid_tin()
    gpkg.write_gpkg(t, out)
    z = np.ascontiguousarray(t.z)
    layers = [("vertices", "points", None, [("z", z, None)])]
    with pytest.raises(RuntimeError, match="vertices: has 9 rows already"):
        _core.gpkg_fill(str(out), t.vertices, z, layers)


QGIS_CHECK = """
import os, sys
os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
from qgis.core import QgsApplication, QgsFeatureRequest, QgsRectangle, QgsVectorLayer
app = QgsApplication([], False)
app.initQgis()
path, box = sys.argv[1], [float(v) for v in sys.argv[2:6]]
for name in ("triangles", "vertices", "constraint_edges"):
    layer = QgsVectorLayer(f"{path}|layername={name}", name, "ogr")
    assert layer.isValid(), name
    ids = layer.getFeatures(QgsFeatureRequest().setFilterRect(QgsRectangle(*box)))
    crs = layer.crs()
    vertical = "up" if 'AXIS["Gravity-related height",UP]' in crs.toWkt() else "none"
    print(name, layer.featureCount(), crs.description().replace(" ", "_") + ":" + vertical,
          int(layer.hasSpatialIndex()),
          sum(1 for _ in ids))
"""


def test_gpkg_bulk_output_opens_in_qgis(tmp_path: Path) -> None:
    """QGIS (Debian's python3 with python3-qgis, where present) reads the bulk file."""
    import os
    import subprocess

    python = os.environ.get("TIN_REFINE_QGIS_PYTHON", "/usr/bin/python3")
    probe = [python, "-c", "import qgis.core"]
    if (
        not Path(python).exists()
        or subprocess.run(probe, check=False, capture_output=True).returncode
    ):
        pytest.skip(f"no QGIS in {python}")
    tin = random_tin(2000, seed=5)
    box = (631200.0, 4245300.0, 631450.0, 4245520.0)
    outputs = {}
    for engine in gpkg.GPKG_ENGINES:
        out = tmp_path / f"{engine}.gpkg"
        gpkg.write_gpkg(tin, out, engine=engine)
        args = [python, "-c", QGIS_CHECK, str(out), *map(str, box)]
        run = subprocess.run(args, check=False, capture_output=True, text=True, timeout=300)
        assert run.returncode == 0, run.stderr
        outputs[engine] = run.stdout.split("\n")
    assert outputs["bulk"] == outputs["gdal"]
    lines = [line.split() for line in outputs["bulk"] if line]
    counts = {name: int(n) for name, n, *_ in lines}
    assert counts == {
        "triangles": tin.n_triangles,
        "vertices": tin.n_vertices,
        "constraint_edges": len(tin.constraint_edges),
    }
    # QgsFeatureSource.SpatialIndexPresence: 2 = SpatialIndexPresent.
    # the compound CRS: UTM 18N + the datum's height CRS, axis up (issue 16)
    compound = f"WGS_84_/_UTM_zone_18N_+_{tin.vertical_datum.replace(' ', '_')}_height:up"
    assert all(crs == compound and index == "2" for _, _, crs, index, _ in lines), lines
    assert all(int(hits) > 0 for *_, hits in lines[:2])
