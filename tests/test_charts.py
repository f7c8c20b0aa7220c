"""Chart compilation (issue 15): hazards that no merge makes deeper, several surveys compiled
by priority within their coverage with a contributor for every vertex, the S-57 catalogue
shared by both front ends, and library warnings as one line each.

The pipeline tests are numpy only (both CI legs); the command-line tests need the I/O extras
and read their outputs back with GDAL (pyogrio).
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from tin_refine import s57_rules
from tin_refine.pipeline import BuildOptions, build_tin
from tin_refine.survey import VERTEX_SOURCES, Lines, Points, Survey

ROOT = Path(__file__).resolve().parents[1]
CELL = ROOT.parent / "shared" / "data" / "real" / "noaa-enc-us4md81m" / "US4MD81M.000"
needs_cell = pytest.mark.skipif(not CELL.exists(), reason=f"{CELL} not present (../shared)")
UTM = "EPSG:32618"
HAZARD = VERTEX_SOURCES.index("hazard")


def grid_points(x0, x1, y0, y1, step, depth, source, priority=0, offset=0.0) -> Points:
    g = np.arange(x0, x1 + 1e-9, step) + offset
    h = np.arange(y0, y1 + 1e-9, step) + offset
    x, y = (a.ravel() for a in np.meshgrid(g, h))
    xy = np.column_stack([x, y])
    return Points(xy, np.full(len(xy), -depth), np.arange(len(xy)), source, UTM,
                  priority=priority)  # fmt: skip


def hazard(xy, depth, source="rocks") -> Points:
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    return Points(xy, -np.asarray(depth, dtype=float).reshape(-1), np.arange(len(xy)), source,
                  UTM, hazard=True)  # fmt: skip


def vertex_at(tin, xy) -> int:
    d = np.hypot(*(tin.vertices - np.asarray(xy)).T)
    assert d.min() < 0.02
    return int(np.argmin(d))


# --- hazards ---------------------------------------------------------------------------------


@pytest.mark.parametrize("rule", ["shoal", "deep", "mean", "first"])
def test_a_merge_never_makes_a_hazard_deeper(rule):
    survey = grid_points(0, 100, 0, 100, 10, 8.0, "survey")
    rock = hazard([[50.004, 50.0]], [3.0])  # 4 mm from the sounding at (50, 50), 8 m deep
    tin = build_tin(Survey([survey, rock], crs=UTM), BuildOptions(merge_rule=rule))
    k = vertex_at(tin, (50.0, 50.0))
    assert tin.z[k] == -3.0  # the rock's least depth, whatever the rule
    assert tin.source[k] == HAZARD
    assert tin.report["hazards_read"] == 1 and tin.report["hazards"] == 1
    assert tin.report["soundings_merged"] == 1


def test_a_shoaler_sounding_still_wins_over_a_hazard_but_the_place_stays_a_hazard():
    survey = grid_points(0, 100, 0, 100, 10, 8.0, "survey")
    shoal = Points(np.array([[50.003, 50.0]]), np.array([-1.5]), np.array([7]), "shoal", UTM)
    rock = hazard([[50.0, 50.004]], [3.0])
    tin = build_tin(Survey([survey, shoal, rock], crs=UTM), BuildOptions(merge_rule="shoal"))
    k = vertex_at(tin, (50.0, 50.004))
    assert tin.z[k] == -1.5 and tin.source[k] == HAZARD


def test_hazards_merged_with_each_other_keep_the_shoalest():
    survey = grid_points(0, 100, 0, 100, 10, 8.0, "survey")
    rocks = hazard([[33.0, 33.0], [33.004, 33.0]], [4.0, 2.5])
    tin = build_tin(Survey([survey, rocks], crs=UTM), BuildOptions(merge_rule="deep"))
    k = vertex_at(tin, (33.004, 33.0))
    assert tin.z[k] == -2.5 and tin.source[k] == HAZARD
    assert tin.report["hazards"] == 1 and tin.report["hazards_read"] == 2


# --- several surveys by priority ---------------------------------------------------------------


def coverage_ring(ring, priority) -> Lines:
    ring = np.asarray(ring, dtype=float)
    return Lines(ring, np.full(len(ring), np.nan), np.array([0, len(ring)]), np.zeros(1, np.int64),
                 "coverage", f"coverage {priority}", UTM, priority=priority)  # fmt: skip


def test_within_a_higher_priority_coverage_lower_soundings_are_dropped_and_counted():
    old = grid_points(0, 400, 0, 400, 20, 10.0, "old", priority=1)
    new = grid_points(200, 400, 0, 400, 10, 6.0, "new", priority=2, offset=1.0)
    cover = coverage_ring([[195, -5], [405, -5], [405, 405], [195, 405], [195, -5]], 2)
    tin = build_tin(Survey([old, new], [cover], crs=UTM))
    inside = (old.xy[:, 0] > 195) & (old.xy[:, 0] < 405)
    assert tin.report["soundings_superseded"] == int(inside.sum())
    assert tin.report["superseded_by_input"] == {"old": int(inside.sum())}
    names = tin.report["contributors"]
    assert names == ["old", "new"]
    contributor = np.asarray(tin.contributor)
    in_cover = tin.vertices[:, 0] > 196
    assert set(contributor[in_cover]) == {names.index("new")}
    assert set(tin.z[in_cover]) == {-6.0}
    west = tin.vertices[:, 0] < 190
    assert set(contributor[west]) == {names.index("old")} and set(tin.z[west]) == {-10.0}
    assert any("superseded" in n for n in tin.report["notes"])


def test_without_a_coverage_the_higher_surveys_hull_is_taken_and_said():
    old = grid_points(0, 400, 0, 400, 20, 10.0, "old", priority=1)
    new = grid_points(200, 400, 0, 400, 10, 6.0, "new", priority=2, offset=1.0)
    tin = build_tin(Survey([old, new], crs=UTM))
    hull_x = (201.0, 401.0)
    inside = ((old.xy[:, 0] >= hull_x[0]) & (old.xy[:, 0] <= hull_x[1])
              & (old.xy[:, 1] >= 1.0) & (old.xy[:, 1] <= 401.0))  # fmt: skip
    assert tin.report["soundings_superseded"] == int(inside.sum())
    assert any("convex hull of its soundings" in n for n in tin.report["notes"])


def test_equal_priorities_merge_as_before_and_hazards_are_never_superseded():
    old = grid_points(0, 200, 0, 200, 20, 10.0, "old", priority=1)
    new = grid_points(0, 200, 0, 200, 20, 6.0, "new", priority=2, offset=5.0)
    rock = hazard([[100.0, 100.0]], [9.0])  # a charted rock, listed as lower by nothing
    tin = build_tin(Survey([old, new, rock], crs=UTM))
    k = vertex_at(tin, (100.0, 100.0))
    assert tin.source[k] == HAZARD and tin.z[k] == -9.0
    same = build_tin(
        Survey(
            [
                grid_points(0, 200, 0, 200, 20, 10.0, "a"),
                grid_points(0, 200, 0, 200, 20, 6.0, "b", offset=5.0),
            ],
            crs=UTM,
        )
    )
    assert same.report["soundings_superseded"] == 0  # fmt: skip


def test_every_vertex_has_a_contributor_lines_and_steiner_points_included():
    survey = grid_points(0, 100, 0, 100, 10, 8.0, "survey")
    line = np.array([[5.0, 5.0], [95.0, 93.0]])
    breakline = Lines(line, np.full(2, np.nan), np.array([0, 2]), np.zeros(1, np.int64),
                      "breakline", "channel edge", UTM)  # fmt: skip
    tin = build_tin(Survey([survey], [breakline], crs=UTM))
    names = tin.report["contributors"]
    assert names == ["survey", "channel edge"]
    contributor = np.asarray(tin.contributor)
    assert len(contributor) == tin.n_vertices
    is_sounding = tin.source == VERTEX_SOURCES.index("sounding")
    assert set(contributor[is_sounding]) == {0}
    assert set(contributor[~is_sounding]) == {1}
    assert (~is_sounding).sum() >= 2


# --- the S-57 catalogue -----------------------------------------------------------------------


def test_catalogue_states_roles_signs_and_datums():
    assert s57_rules.chart_class("a.000", "soundg").z_positive == "down"
    assert s57_rules.chart_class("a.000", "DEPCNT").z_field == "VALDCO"
    assert s57_rules.chart_class("a.000", "M_COVR").only == (("CATCOV", 1),)
    assert {s57_rules.chart_class("a.000", n).role for n in ("UWTROC", "WRECKS", "OBSTRN")} == {
        "hazard"
    }
    assert s57_rules.chart_class("a.gpkg", "SOUNDG") is None  # only a cell's layers
    assert s57_rules.chart_datum(12, 16) == "MLLW"  # SDAT first: the datum of depths
    assert s57_rules.chart_datum(None, 16) == "MHW"
    assert s57_rules.chart_datum(99, None) == "S-57 datum 99"
    assert not s57_rules.keeps(s57_rules.CATALOGUE["M_COVR"], {"CATCOV": 2})


# --- the command line -------------------------------------------------------------------------


def _pyogrio():
    pytest.importorskip("shapely")
    pytest.importorskip("pyproj")
    return pytest.importorskip("pyogrio")


def write_points(path: Path, xy: np.ndarray, depth: np.ndarray, layer: str) -> None:
    import shapely

    pyogrio = _pyogrio()
    pyogrio.raw.write(str(path), shapely.to_wkb(shapely.points(xy)), [depth], ["depth"],
                      layer=layer, driver="GPKG", geometry_type="Point", crs=UTM,
                      append=path.exists())  # fmt: skip


def write_polygon(path: Path, ring, layer: str) -> None:
    import shapely

    pyogrio = _pyogrio()
    pyogrio.raw.write(str(path), shapely.to_wkb(np.array([shapely.Polygon(ring)])), [], [],
                      layer=layer, driver="GPKG", geometry_type="Polygon", crs=UTM,
                      append=path.exists())  # fmt: skip


def test_cli_compiles_two_overlapping_surveys_by_priority(tmp_path):
    pyogrio = _pyogrio()
    from tin_refine.cli import main

    surveys = tmp_path / "surveys.gpkg"
    old = grid_points(370000, 370400, 4250000, 4250400, 20, 10.0, "old")
    new = grid_points(370200, 370400, 4250000, 4250400, 10, 6.0, "new", offset=1.0)
    write_points(surveys, old.xy, -old.z, "old")
    write_points(surveys, new.xy, -new.z, "new")
    write_polygon(surveys, [(370195, 4249995), (370405, 4249995), (370405, 4250405),
                            (370195, 4250405)], "new_coverage")  # fmt: skip
    out, report, dem = tmp_path / "t.gpkg", tmp_path / "r.json", tmp_path / "d.tif"
    argv = ["build", f"{surveys}:old@1", f"{surveys}:new@2",
            "--coverage", f"{surveys}:new_coverage@2", "-o", str(out), "--report", str(report),
            "--dem", str(dem), "--cell", "10", "-q"]  # fmt: skip
    assert main(argv) == 0
    rep = json.loads(report.read_text())
    inside = (old.xy[:, 0] > 370195) & (old.xy[:, 0] < 370405)
    assert rep["soundings_superseded"] == int(inside.sum())
    assert rep["contributors"] == [f"{surveys}:old", f"{surveys}:new"]
    assert [i["priority"] for i in rep["inputs"]["sounding_inputs"]] == [1, 2]
    meta, _, wkb, fields = pyogrio.raw.read(str(out), layer="vertices")
    import shapely

    xy = shapely.get_coordinates(shapely.from_wkb(wkb))
    contributor = dict(zip(meta["fields"], fields))["contributor"]
    assert set(contributor[xy[:, 0] > 370196]) == {f"{surveys}:new"}
    assert set(contributor[xy[:, 0] < 370190]) == {f"{surveys}:old"}
    # the DEM's contributor band (band 5, after the CLI's four) and its table (GDAL's .aux.xml: a GeoTIFF RAT)
    rasterio = pytest.importorskip("rasterio")
    with rasterio.open(dem) as src:
        assert src.count == 5 and src.descriptions[4] == "contributor"
        band = src.read(5)
        x0 = src.transform.c
        cols = x0 + (np.arange(src.width) + 0.5) * 10
        assert json.loads(src.tags()["CONTRIBUTORS"]) == rep["contributors"]
    east = band[:, cols > 370205]
    assert np.nanmax(east) == 1.0 and np.nanmin(east) == 1.0  # "new" everywhere it covers
    west = band[:, cols < 370185]
    assert np.nanmax(west) == 0.0  # "old" where only it surveyed
    import xml.etree.ElementTree as ET

    table = ET.parse(str(dem) + ".aux.xml").getroot()
    rows = table.findall("./PAMRasterBand[@band='5']/GDALRasterAttributeTable/Row")
    assert [[f.text for f in row] for row in rows] == [
        ["0", f"{surveys}:old"], ["1", f"{surveys}:new"]
    ]  # fmt: skip
    assert str(dem) + ".aux.xml" in rep["dem"]["outputs"]
    if shutil.which("gdalinfo"):  # GDAL itself reads it as the band's attribute table
        info = json.loads(subprocess.run(["gdalinfo", "-json", str(dem)], capture_output=True,
                                         text=True, check=True).stdout)  # fmt: skip
        rat = info["rat"] if "rat" in info else info["bands"][4]["rat"]
        assert [r["f"] for r in rat["row"]] == [[0, f"{surveys}:old"], [1, f"{surveys}:new"]]
    # a file named without a priority is priority 0, and "@" in a real file's name is kept
    odd = tmp_path / "odd@2.gpkg"
    shutil.copy(surveys, odd)
    assert main(["build", f"{odd}:old", "-o", str(tmp_path / "odd.gpkg"), "-q"]) == 0


def test_cli_coverage_needs_its_priority(tmp_path, capsys):
    _pyogrio()
    from tin_refine.cli import main

    surveys = tmp_path / "s.gpkg"
    pts = grid_points(370000, 370100, 4250000, 4250100, 10, 5.0, "s")
    write_points(surveys, pts.xy, -pts.z, "s")
    write_polygon(surveys, [(370000, 4250000), (370100, 4250000), (370100, 4250100)], "c")
    argv = ["build", f"{surveys}:s@2", "--coverage", f"{surveys}:c", "-o",
            str(tmp_path / "o.gpkg"), "-q"]  # fmt: skip
    assert main(argv) == 1
    assert "name the priority it is the coverage of, @N" in capsys.readouterr().err
    assert not (tmp_path / "o.gpkg").exists()


@needs_cell
def test_cli_hazards_from_a_chart_cell(tmp_path):
    pyogrio = _pyogrio()
    import shapely

    from tin_refine.cli import main

    out, report = tmp_path / "t.gpkg", tmp_path / "r.json"
    argv = ["build", f"{CELL}:SOUNDG", "--hazards", str(CELL), "--boundary", f"{CELL}:M_COVR",
            "-o", str(out), "--report", str(report), "-q"]  # fmt: skip
    assert main(argv) == 0
    rep = json.loads(report.read_text())
    assert rep["hazards_read"] > 0 and 0 < rep["hazards"] <= rep["hazards_read"]
    assert rep["vertical_datum"] == "MLLW"
    roles = {i["source"].rsplit(":", 1)[1]: i["role"] for i in rep["inputs"]["sounding_inputs"]}
    assert roles == {"SOUNDG": "soundings", "UWTROC": "hazard", "WRECKS": "hazard",
                     "OBSTRN": "hazard"}  # fmt: skip
    assert any("hazards without a depth (VALSOU) left out" in n for n in rep["notes"])
    meta, _, wkb, fields = pyogrio.raw.read(str(out), layer="vertices")
    values = dict(zip(meta["fields"], fields))
    is_hazard = values["source"] == "hazard"
    assert is_hazard.sum() == rep["hazards"]
    # every hazard vertex is at a charted VALSOU of one of the three classes (or shoaler)
    charted = set()
    for name in ("UWTROC", "WRECKS", "OBSTRN"):
        _, _, _, f = pyogrio.raw.read(str(CELL), layer=name, columns=["VALSOU"])
        charted |= {float(v) for v in f[0] if np.isfinite(v)}
    depth = values["depth"][is_hazard]
    assert all(d in charted or d < max(charted) for d in depth)
    assert shapely.from_wkb(wkb).shape[0] == rep["vertices"]


@needs_cell
@pytest.mark.skipif(shutil.which("ogr2ogr") is None, reason="ogr2ogr (gdal-bin) not found")
def test_library_warnings_are_one_line_each_in_the_report_and_with_v(tmp_path):
    """A cell cut with ogr2ogr's spatial filter keeps features whose edges fell outside:
    GDAL warns about each (through pyogrio, as Python warnings)."""
    _pyogrio()
    cut = tmp_path / "cut.000"
    env = {"OGR_S57_OPTIONS": "RETURN_PRIMITIVES=ON,RETURN_LINKAGES=ON,LNAM_REFS=ON",
           "PATH": "/usr/bin:/bin"}  # fmt: skip
    subprocess.run(["ogr2ogr", "-skipfailures", "-f", "S57", str(cut), str(CELL), "IsolatedNode",
                    "ConnectedNode", "Edge", "SOUNDG", "COALNE", "-spat", "-76.45", "38.38",
                    "-76.38", "38.42"], env=env, capture_output=True, check=True, timeout=300)  # fmt: skip
    import sys

    def run(*extra):
        return subprocess.run(
            [sys.executable, "-P", "-m", "tin_refine", "build", f"{cut}:SOUNDG", "--coastline",
             f"{cut}:COALNE", "-o", str(tmp_path / "t.gpkg"), "--report", str(tmp_path / "r.json"),
             "--overwrite", *extra],
            capture_output=True, text=True, timeout=300, check=False,
        )  # fmt: skip

    proc = run()
    assert proc.returncode == 0, proc.stderr
    report = json.loads((tmp_path / "r.json").read_text())
    lines = report["library_warnings"]
    assert lines and all("\n" not in line for line in lines)
    assert any("corrupt or missing geometry" in line for line in lines)
    assert "Warning" not in proc.stderr and ".py:" not in proc.stderr  # no raw Python text
    said = [ln for ln in proc.stderr.splitlines() if "warnings from the libraries" in ln]
    assert len(said) == 1
    verbose = run("-v")
    shown = [ln for ln in verbose.stderr.splitlines() if "corrupt or missing geometry" in ln]
    assert len(shown) == sum("corrupt or missing geometry" in line for line in lines)
    assert all(ln.startswith("tin-refine: warning: ") for ln in shown)
    assert ".py:" not in verbose.stderr


@pytest.mark.parametrize(
    "path",
    [
        ROOT / "sample_surveys" / "synthetic_harbour" / "harbour.gpkg",
        ROOT / "sample_surveys" / "noaa_us4md81m" / "cove_point.gpkg",
        ROOT / "tests" / "data" / "noaa_coalne_cut" / "coast_cut.gpkg",
    ],
)
def test_bundled_geopackages_are_version_1_3(path):
    """QGIS 3.22's GDAL 3.6 warns on GeoPackage 1.4 that it "may only be partially
    supported"; the samples are written as 1.3 (SQLite user_version 10300)."""
    import sqlite3

    with sqlite3.connect(f"file:{path}?mode=ro", uri=True) as db:
        assert db.execute("PRAGMA user_version").fetchone()[0] == 10300
        assert db.execute("PRAGMA application_id").fetchone()[0] == 0x47504B47  # "GPKG"


def test_a_job_file_lists_surveys_by_priority(tmp_path):
    from tin_refine.cli.batch import survey_argv

    entry = {
        "soundings": [{"source": "a.gpkg:s", "priority": 1}, "b.gpkg:s@2"],
        "coverage": ["b.gpkg:cover@2"],
        "hazards": ["cell.000"],
        "output": ["out/t.gpkg", "PG:dbname=x|layername=hydro.t"],
    }
    argv = survey_argv(entry, {}, tmp_path, "job.toml [[survey]] 1")
    assert argv[:3] == ["build", f"{tmp_path}/a.gpkg:s@1", f"{tmp_path}/b.gpkg:s@2"]
    assert argv[argv.index("--coverage") + 1] == f"{tmp_path}/b.gpkg:cover@2"
    assert argv[argv.index("--hazards") + 1] == f"{tmp_path}/cell.000"
    assert "PG:dbname=x|layername=hydro.t" in argv  # a database is no file beside the job
    from tin_refine.cli.common import CliError

    with pytest.raises(CliError, match="needs 'source'"):
        survey_argv({"soundings": [{"priority": 2}], "output": "t.gpkg"}, {}, tmp_path, "job")
