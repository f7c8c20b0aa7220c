"""``tin-refine build`` end to end on the synthetic harbour and the real NOAA sample:
files in, GeoPackage/LandXML/2DM out, read back with GDAL (pyogrio)."""

from __future__ import annotations

import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

pyogrio = pytest.importorskip("pyogrio")
shapely = pytest.importorskip("shapely")
pytest.importorskip("pyproj")

import surface_checks as sc

from tin_refine.cli import main

ROOT = Path(__file__).resolve().parents[1]
HARBOUR = ROOT / "sample_surveys" / "synthetic_harbour" / "harbour.gpkg"
COVE = ROOT / "sample_surveys" / "noaa_us4md81m" / "cove_point.gpkg"


def harbour_args(out: Path, *extra: str) -> list[str]:
    h = str(HARBOUR)
    return [
        "build",
        f"{h}:soundings",
        "--breaklines",
        f"{h}:breaklines",
        "--breaklines-z-positive",
        "up",
        "--coastline",
        f"{h}:coastline",
        "--coastline",
        f"{h}:land",
        "--boundary",
        f"{h}:boundary",
        "-o",
        str(out),
        "-q",
        *extra,
    ]


def read_layer(path: Path, layer: str):
    meta, _, wkb, fields = pyogrio.raw.read(str(path), layer=layer)
    geoms = shapely.from_wkb(wkb)
    return meta, geoms, dict(zip(meta["fields"], fields))


def surface_from_gpkg(path: Path):
    """Vertices, z and triangles rebuilt from the GeoPackage's layers."""
    _, vgeoms, vfields = read_layer(path, "vertices")
    vxyz = shapely.get_coordinates(vgeoms, include_z=True)
    _, tgeoms, tfields = read_layer(path, "triangles")
    rings = shapely.get_coordinates(shapely.get_exterior_ring(tgeoms), include_z=True)
    rings = rings.reshape(len(tgeoms), 4, 3)
    index = sc.vertex_index(vxyz[:, :2])
    tri = np.array([[index[(float(x), float(y))] for x, y, _ in r[:3]] for r in rings])
    return vxyz, vfields, tri, tfields


@pytest.fixture(scope="module")
def harbour(tmp_path_factory):
    out = tmp_path_factory.mktemp("harbour")
    gpkg = out / "harbour_tin.gpkg"
    report = out / "report.json"
    code = main(
        harbour_args(
            gpkg, "--report", str(report), "-o", str(out / "t.xml"), "-o", str(out / "t.2dm")
        )
    )
    assert code == 0
    return gpkg, json.loads(report.read_text()), out


def test_harbour_report_keys_and_counts(harbour):
    _, report, _ = harbour
    for key in ("soundings_read", "soundings_merged", "steiner_added", "crs", "timings", "quality"):
        assert key in report
    assert report["soundings_read"] == 7164
    assert report["soundings_merged"] == 12  # the 12 repeat soundings 2-5 mm off
    assert report["crs"] in ("EPSG:32618",) or "32618" in report["crs"]
    assert report["timings"]["engine"] > 0
    assert 0.0 < report["quality"]["aar_mean"] <= 0.5


def test_harbour_gpkg_reads_back_with_crs_and_sign(harbour):
    gpkg, report, _ = harbour
    layers = {name for name, _ in pyogrio.list_layers(str(gpkg))}
    assert {"triangles", "vertices", "constraint_edges"} <= layers
    for layer in ("triangles", "vertices", "constraint_edges"):
        info = pyogrio.read_info(str(gpkg), layer=layer)
        assert info["crs"] == "EPSG:32618"
    vxyz, vfields, tri, tfields = surface_from_gpkg(gpkg)
    np.testing.assert_array_equal(vfields["depth"], -vxyz[:, 2])  # depth positive down
    np.testing.assert_array_equal(vfields["z"], vxyz[:, 2])
    # the channel floor is 12 m deep: elevation -12 in the geometry
    assert vxyz[:, 2].min() <= -12.0 + 1e-9
    assert np.all(tfields["depth_min"] <= tfields["depth_max"])
    sc.assert_ccw(vxyz[:, :2], tri)
    assert sc.locally_delaunay_violations(vxyz[:, :2], tri) == 0
    assert len(tri) == report["triangles"]


def test_harbour_every_sounding_is_a_vertex_or_merged(harbour):
    gpkg, report, _ = harbour
    _, geoms, fields = read_layer(HARBOUR, "soundings")
    xy = shapely.get_coordinates(geoms)
    vxyz, vfields, _, _ = surface_from_gpkg(gpkg)
    index = sc.vertex_index(vxyz[:, :2])
    present = np.array([(float(x), float(y)) in index for x, y in xy])
    assert (~present).sum() == report["soundings_merged"] + report["soundings_outside_domain"]
    kept = np.flatnonzero(present)
    ids = [index[(float(x), float(y))] for x, y in xy[kept]]
    assert set(vfields["source"][ids]) == {"sounding"}
    # a kept sounding carries its own depth, unless it absorbed a shoaler repeat
    diff = vfields["depth"][ids] - fields["depth"][kept]
    assert (diff <= 0).all() and (diff != 0).sum() <= report["soundings_merged"]


def test_harbour_lines_are_chains_and_land_is_gone(harbour):
    gpkg, _, _ = harbour
    vxyz, _, tri, _ = surface_from_gpkg(gpkg)
    v = vxyz[:, :2]
    edges = sc.edge_set(tri)
    inside_tin = set(np.unique(tri).tolist())
    for layer in ("breaklines", "coastline", "land", "boundary"):
        _, geoms, _ = read_layer(HARBOUR, layer)
        rings = shapely.get_exterior_ring(geoms) if "Polygon" in str(geoms[0].geom_type) else geoms
        for line in rings:
            xy = shapely.get_coordinates(line)
            for a, b in zip(xy[:-1], xy[1:]):
                ia, da = sc.nearest_vertex(v, a)
                _ib, db = sc.nearest_vertex(v, b)
                if da > 0.011 or db > 0.011:
                    # the piece lies on land or outside the boundary: no triangle uses it
                    mid = (a + b) / 2
                    assert sc.nearest_vertex(v, mid)[1] > 1e-6 or ia not in inside_tin
                    continue
                bad = sc.missing_chain_pieces(v, tri, a, b, 1e-6, edges, end_tol=0.011)
                assert bad == [], (layer, a, b, bad)
    cen = sc.centroids(type("S", (), {"vertices": v, "triangles": tri})())
    _, island, _ = read_layer(HARBOUR, "land")
    ring = shapely.get_coordinates(island[0].exterior)
    assert not sc.points_in_polygon(cen, ring).any()
    x0 = 370_000.0
    assert (cen[:, 0] < x0 + 900.0).all()  # east of the quay face is land
    shore = 4_250_000.0 + 30.0 + 12.0 * np.sin((cen[:, 0] - x0) / 110.0)
    assert (cen[:, 1] > shore - 1.0).all()  # south of the shore line is land (chord slack)


def test_harbour_landxml_and_2dm(harbour):
    _gpkg, report, out = harbour
    root = ET.parse(out / "t.xml").getroot()
    ns = {"l": "http://www.landxml.org/schema/LandXML-1.2"}
    pnts = root.findall(".//l:Surface/l:Definition/l:Pnts/l:P", ns)
    faces = root.findall(".//l:Surface/l:Definition/l:Faces/l:F", ns)
    assert len(pnts) == report["vertices"] and len(faces) == report["triangles"]
    ids = {int(p.get("id")) for p in pnts}
    for f in faces[:200]:
        assert {int(i) for i in f.text.split()} <= ids
    lines = (out / "t.2dm").read_text().splitlines()
    assert lines[0].startswith("MESH2D")
    assert sum(ln.startswith("ND ") for ln in lines) == report["vertices"]
    assert sum(ln.startswith("E3T ") for ln in lines) == report["triangles"]


def test_same_tin_twice_and_existing_output_refused(harbour, tmp_path, capsys):
    gpkg, _, _ = harbour
    again = tmp_path / "again.gpkg"
    assert main(harbour_args(again)) == 0
    a, b = surface_from_gpkg(gpkg), surface_from_gpkg(again)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[2], b[2])
    capsys.readouterr()
    assert main(harbour_args(again)) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "exists" in err[0] and "--overwrite" in err[0]
    assert main(harbour_args(again, "--overwrite")) == 0


def test_input_is_never_overwritten(tmp_path, capsys):
    copy = tmp_path / "h.gpkg"
    copy.write_bytes(HARBOUR.read_bytes())
    before = copy.read_bytes()
    code = main(["build", f"{copy}:soundings", "-o", str(copy), "--overwrite", "-q"])
    assert code == 1
    assert "is an input" in capsys.readouterr().err
    assert copy.read_bytes() == before


def _one_line_error(capsys, argv: list[str], *expected: str) -> str:
    capsys.readouterr()
    code = main(argv)
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 1
    # progress lines may come first; the failure is one line, the last
    err = [ln for ln in lines if "error" in ln]
    assert len(err) == 1 and lines[-1] == err[0], lines
    for text in expected:
        assert text in err[0], err[0]
    assert "Traceback" not in err[0]
    return err[0]


def _write_points(path: Path, xy, z=None, crs="EPSG:32618", layer="soundings", geometry="Point"):
    fields = {} if z is None else {"depth": np.asarray(z, dtype=float)}
    pyogrio.raw.write(
        str(path),
        shapely.to_wkb(shapely.points(np.asarray(xy, dtype=float))),
        field_data=list(fields.values()),
        fields=list(fields),
        layer=layer,
        driver="GPKG",
        geometry_type=geometry,
        crs=crs,
    )


def test_bad_inputs_give_one_line_and_no_output(tmp_path, capsys):
    out = tmp_path / "out.gpkg"
    h = str(HARBOUR)
    rng = np.random.default_rng(3)
    xy = rng.uniform(0, 100, (50, 2)) + [370_000, 4_250_000]

    _one_line_error(
        capsys, ["build", str(tmp_path / "missing.gpkg"), "-o", str(out)], "missing.gpkg"
    )
    _one_line_error(capsys, ["build", f"{h}:nosuchlayer", "-o", str(out)], "nosuchlayer")
    _one_line_error(capsys, ["build", f"{h}:breaklines", "-o", str(out)], "breaklines")

    nocrs = tmp_path / "nocrs.gpkg"
    _write_points(nocrs, xy, rng.uniform(1, 5, 50), crs=None)
    _one_line_error(capsys, ["build", str(nocrs), "-o", str(out)], "nocrs.gpkg", "CRS")
    # the GeoPackage spec's "undefined geographic SRS" (srs_id 0) is no CRS either
    import sqlite3

    with sqlite3.connect(nocrs) as con:
        con.execute("UPDATE gpkg_geometry_columns SET srs_id = 0")
        con.execute("UPDATE gpkg_contents SET srs_id = 0")
    _one_line_error(capsys, ["build", str(nocrs), "-o", str(out)], "nocrs.gpkg", "no CRS")

    nanz = tmp_path / "nanz.gpkg"
    z = rng.uniform(1, 5, 50)
    z[7] = np.nan
    _write_points(nanz, xy, z)
    _one_line_error(capsys, ["build", str(nanz), "-o", str(out)], "nanz.gpkg")

    collinear = tmp_path / "collinear.gpkg"
    line = np.stack([np.linspace(0, 10, 20), np.zeros(20)], axis=1) + [370_000, 4_250_000]
    _write_points(collinear, line, np.ones(20))
    _one_line_error(capsys, ["build", str(collinear), "-o", str(out)], "collinear.gpkg")

    empty = tmp_path / "empty.gpkg"
    _write_points(empty, np.empty((0, 2)), np.empty(0))
    _one_line_error(capsys, ["build", str(empty), "-o", str(out)], "empty.gpkg", "empty")

    import struct

    short = tmp_path / "short.gpkg"
    one_vertex = struct.pack("<BII2d", 1, 2, 1, 370_050.0, 4_250_050.0)
    two_vertices = shapely.to_wkb(
        shapely.linestrings([[370_010.0, 4_250_010.0], [370_090.0, 4_250_090.0]])
    )
    pyogrio.raw.write(
        str(short), np.array([two_vertices, one_vertex], dtype=object), field_data=[], fields=[],
        layer="lines", driver="GPKG", geometry_type="LineString", crs="EPSG:32618",
    )  # fmt: skip
    soundings = tmp_path / "s.gpkg"
    _write_points(soundings, xy, rng.uniform(1, 5, 50))
    _one_line_error(
        capsys, ["build", str(soundings), "--breaklines", str(short), "-o", str(out)],
        "short.gpkg:lines", "feature 2", "fewer than two",
    )  # fmt: skip

    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".out")] == []


def test_failure_after_reading_leaves_no_output(tmp_path, capsys):
    out = tmp_path / "out.gpkg"
    h = str(HARBOUR)
    # a Steiner budget of 0 fails inside the engine, after the inputs were read
    argv = harbour_args(out)
    argv.remove("-q")
    _one_line_error(capsys, [*argv, "--max-steiner", "0"], "Steiner budget")
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []
    assert h  # the input is untouched (checked by test_input_is_never_overwritten)


def test_info_lists_layers(capsys):
    assert main(["info", str(HARBOUR), "--json"]) == 0
    listing = json.loads(capsys.readouterr().out)
    by_name = {layer["name"]: layer for layer in listing["layers"]}
    assert set(by_name) == {"soundings", "breaklines", "coastline", "land", "boundary"}
    assert by_name["soundings"]["features"] == 7164
    assert "32618" in str(by_name["soundings"]["crs"])
    assert main(["info", str(HARBOUR)]) == 0
    text = capsys.readouterr().out
    assert "soundings" in text and "7164" in text


def test_batch_runs_surveys_and_goes_past_a_failure(tmp_path, capsys):
    job = tmp_path / "job.toml"
    job.write_text(
        f"""
jobs = 2
[defaults]
breaklines_z_positive = "up"

[[survey]]
name = "harbour"
soundings = "{HARBOUR}:soundings"
breaklines = ["{HARBOUR}:breaklines"]
coastline = ["{HARBOUR}:coastline", "{HARBOUR}:land"]
output = "out/harbour.gpkg"

[[survey]]
name = "broken"
soundings = "does-not-exist.gpkg"
output = "out/broken.gpkg"
"""
    )
    (tmp_path / "out").mkdir()
    report = tmp_path / "batch.json"
    code = main(["batch", str(job), "--report", str(report)])
    assert code == 1
    summary = json.loads(report.read_text())
    by_name = {r["name"]: r for r in summary["surveys"]}
    assert by_name["harbour"]["ok"] and by_name["harbour"]["soundings_read"] == 7164
    assert not by_name["broken"]["ok"] and "does-not-exist.gpkg" in by_name["broken"]["error"]
    assert (tmp_path / "out" / "harbour.gpkg").exists()
    assert not (tmp_path / "out" / "broken.gpkg").exists()


def test_console_entry_point_runs(tmp_path):
    out = tmp_path / "h.gpkg"
    proc = subprocess.run(
        [sys.executable, "-P", "-m", "tin_refine", *harbour_args(out)[:-1], "--json"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["soundings_read"] == 7164


@pytest.mark.skipif(not COVE.exists(), reason="sample GeoPackage not made")
def test_cove_point_real_sample(tmp_path):
    out = tmp_path / "cove.gpkg"
    report = tmp_path / "cove.json"
    c = str(COVE)
    code = main(
        [
            "build",
            f"{c}:soundings",
            "--contours",
            f"{c}:contours",
            "--breaklines",
            f"{c}:channels",
            "--coastline",
            f"{c}:coastline",
            "--coastline",
            f"{c}:land",
            "-o",
            str(out),
            "--report",
            str(report),
            "-q",
        ]
    )
    assert code == 0
    rep = json.loads(report.read_text())
    assert "32618" in str(rep["crs"])  # geographic input projected to UTM 18N
    vxyz, vfields, tri, _ = surface_from_gpkg(out)
    assert rep["steiner_added"] > 0
    sc.assert_ccw(vxyz[:, :2], tri)
    assert sc.locally_delaunay_violations(vxyz[:, :2], tri) == 0
    # Steiner points on a depth contour carry the contour's depth
    _, _, cfields = read_layer(COVE, "contours")
    levels = set(np.asarray(cfields["valdco"], dtype=float).tolist())
    _, egeoms, efields = read_layer(out, "constraint_edges")
    ends = shapely.get_coordinates(egeoms[np.asarray(efields["kind"]) == "contour"])
    index = sc.vertex_index(vxyz[:, :2])
    on_contours = {index[(float(x), float(y))] for x, y in ends}
    steiner = [i for i in on_contours if vfields["source"][i] == "steiner"]
    assert steiner
    assert {float(vfields["depth"][i]) for i in steiner} <= levels
    # and the soundings of the chart are all there (none merged at 1 cm on a chart)
    _, sgeoms, _ = read_layer(COVE, "soundings")
    assert rep["soundings_read"] == len(sgeoms)
    kinds = set(np.asarray(efields["kind"]).tolist())
    assert {"contour", "coastline", "breakline"} <= kinds
