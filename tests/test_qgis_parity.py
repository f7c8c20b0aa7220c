"""One survey, three front ends, one TIN: the CLI (``tin-refine build``), the plugin in
process (``processing.run`` in QGIS started offscreen) and the plugin out of process
(``qgis_process.bin run``) give the same vertex coordinates, Z, sources, contributors,
triangles and report keys (timings aside), on the bundled samples (the synthetic harbour,
NOAA's Cove Point cut) and on a real S-57 chart cell (NOAA US4MD81M from ``../shared``:
SOUNDG soundings, M_COVR coverage as the boundary, UWTROC/WRECKS/OBSTRN hazards), on a
small S-57 cell the tests write with GDAL's S-57 writer (runs without ``../shared``), and
on two overlapping surveys compiled by priority.

In QGIS a chart cell's SOUNDG builds with no sign parameter and reports the cell's
vertical datum (its sounding datum MLLW), as the CLI does: the rules are one module
(``tin_refine.s57_rules``) that both read.

Runs under Debian's python with QGIS (the CLI as ``TIN_REFINE_CLI``, a subprocess).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from test_qgis_plugin import (  # noqa: F401 - qgis_app is a fixture
    HARBOUR,
    PLUGIN_ROOT,
    QGIS_PROCESS,
    harbour_cli_args,
    harbour_parameters,
    needs_cli,
    needs_qgis,
    qgis_app,
    qgis_process,
    run_cli,
    vector,
)

ROOT = Path(__file__).resolve().parents[1]
COVE = ROOT / "sample_surveys" / "noaa_us4md81m" / "cove_point.gpkg"
CELL = ROOT.parent / "shared" / "data" / "real" / "noaa-enc-us4md81m" / "US4MD81M.000"
# The session's QGIS (test_qgis_plugin's fixture, imported above) for every test here.
pytestmark = pytest.mark.usefixtures("qgis_app")
needs_cell = pytest.mark.skipif(not CELL.exists(), reason=f"{CELL} not present (../shared)")

# Keys whose values are measured or name the run's own files, not the TIN.
_RUN_KEYS = {"timings", "outputs"}


def tin_of(path: Path) -> dict:
    """What a TIN GeoPackage holds, independent of feature order: each vertex's (x, y) with
    its (z, source, contributor), every triangle as a set of corner (x, y, z), every
    constraint edge as a set of ends with its kind."""
    vertices = {}
    for f in vector(f"{path}|layername=vertices").getFeatures():
        p = f.geometry().constGet()
        vertices[(p.x(), p.y())] = (p.z(), f["source"], f["contributor"])
    triangles = set()
    for f in vector(f"{path}|layername=triangles").getFeatures():
        ring = f.geometry().constGet().exteriorRing()
        triangles.add(frozenset((ring.xAt(k), ring.yAt(k), ring.zAt(k)) for k in range(3)))
    edges = {
        (frozenset(map(tuple, f.geometry().asPolyline())), f["kind"])
        for f in vector(f"{path}|layername=constraint_edges").getFeatures()
    }
    return {"vertices": vertices, "triangles": triangles, "edges": edges}


def assert_same(a: dict, b: dict, report_a: dict, report_b: dict) -> None:
    assert a["vertices"] == b["vertices"]  # coordinates, Z, source, contributor: bit for bit
    assert a["triangles"] == b["triangles"]
    assert a["edges"] == b["edges"]
    assert set(report_a) - _RUN_KEYS == set(report_b) - _RUN_KEYS
    for key in (
        "soundings_read", "soundings_merged", "hazards_read", "hazards", "vertices",
        "triangles", "steiner_added", "vertical_datum", "crs", "contributors", "inputs",
        "coastline_ends_closed", "soundings_outside_domain",
    ):  # fmt: skip
        assert report_a[key] == report_b[key], key
    assert set(report_a["geodesic"]) == set(report_b["geodesic"])


def cli_build(args: list[str], out: Path) -> dict:
    report = out.with_suffix(".json")
    proc = run_cli([*args, "--report", str(report)])
    assert proc.returncode == 0, proc.stderr
    return json.loads(report.read_text())


def plugin_build(parameters: dict, out: Path) -> dict:
    import processing

    outputs = {
        "OUTPUT_TRIANGLES": f"ogr:dbname='{out}' table=\"triangles\" (geom)",
        "OUTPUT_VERTICES": f"ogr:dbname='{out}' table=\"vertices\" (geom)",
        "OUTPUT_EDGES": f"ogr:dbname='{out}' table=\"constraint_edges\" (geom)",
    }
    results = processing.run("tin_refine:buildtin", {**parameters, **outputs})
    return json.loads(results["REPORT"])


def qgis_process_build(parameters: dict, out: Path, home: Path) -> dict:
    home.mkdir()
    env = dict(
        os.environ, HOME=str(home), QGIS_PLUGINPATH=str(PLUGIN_ROOT), QT_QPA_PLATFORM="offscreen"
    )
    env["QGIS_CUSTOM_CONFIG_PATH"] = str(home / "profile")
    import importlib.util

    core_site = Path(importlib.util.find_spec("tin_refine").origin).parents[1]
    env["PYTHONPATH"] = os.pathsep.join([str(core_site), os.environ.get("PYTHONPATH", "")])
    enabled = qgis_process(["plugins", "enable", "tin_refine_qgis"], env)
    assert enabled.returncode == 0, enabled.stdout + enabled.stderr
    args = ["--json", "run", "tin_refine:buildtin", "--"]
    outputs = {
        "OUTPUT_TRIANGLES": f"ogr:dbname='{out}' table=\"triangles\" (geom)",
        "OUTPUT_VERTICES": f"ogr:dbname='{out}' table=\"vertices\" (geom)",
        "OUTPUT_EDGES": f"ogr:dbname='{out}' table=\"constraint_edges\" (geom)",
    }
    for name, value in {**parameters, **outputs}.items():
        for item in value if isinstance(value, list) else [value]:
            args.append(f"{name}={item}")
    proc = qgis_process(args, env)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    return json.loads(json.loads(proc.stdout)["results"]["REPORT"])


def three_ways(cli_args, parameters, tmp_path) -> list[tuple[dict, dict]]:
    built = []
    cli_out = tmp_path / "cli.gpkg"
    report = cli_build([*cli_args, "-o", str(cli_out)], cli_out)
    built.append((tin_of(cli_out), report))
    plugin_out = tmp_path / "plugin.gpkg"
    report = plugin_build(parameters, plugin_out)
    built.append((tin_of(plugin_out), report))
    if QGIS_PROCESS is not None:  # the out-of-process leg, where Debian has it
        process_out = tmp_path / "process.gpkg"
        report = qgis_process_build(parameters, process_out, tmp_path / "home")
        built.append((tin_of(process_out), report))
    return built


@needs_qgis
@needs_cli
def test_harbour_sample_same_tin_in_cli_plugin_and_qgis_process(tmp_path):
    cli_args = harbour_cli_args(tmp_path / "unused.gpkg")
    at = cli_args.index("-o")
    del cli_args[at : at + 2]
    built = three_ways(cli_args, harbour_parameters(), tmp_path)
    (cli, cli_report), *others = built
    assert cli_report["triangles"] > 10_000 and cli["vertices"]
    for tin, report in others:
        assert_same(cli, tin, cli_report, report)
    assert len(built) == 3 or QGIS_PROCESS is None


@needs_qgis
@needs_cli
def test_cove_point_sample_same_tin_in_cli_plugin_and_qgis_process(tmp_path):
    """The bundled NOAA sample: lon/lat layers (both front ends pick UTM 18N), contours
    whose Z is their VALDCO depth, coastline lines and land polygons, the datum and the
    sign from the layers' GeoPackage metadata."""
    cove = str(COVE)
    cli_args = [
        "build", f"{cove}:soundings", "--breaklines", f"{cove}:contours",
        "--coastline", f"{cove}:coastline", "--coastline", f"{cove}:land", "-q",
    ]  # fmt: skip
    parameters = {
        "SOUNDINGS": f"{cove}|layername=soundings",
        "BREAKLINES": [f"{cove}|layername=contours"],
        "COASTLINE": [f"{cove}|layername=coastline", f"{cove}|layername=land"],
    }
    built = three_ways(cli_args, parameters, tmp_path)
    (cli, cli_report), *others = built
    assert cli_report["crs"] == "EPSG:32618" and cli_report["vertical_datum"] == "MLLW"
    assert cli_report["soundings_read"] == 610
    sources = {source for _, source, _ in cli["vertices"].values()}
    assert {"sounding", "breakline", "coastline"} <= sources
    for tin, report in others:
        assert_same(cli, tin, cli_report, report)
    assert len(built) == 3 or QGIS_PROCESS is None


def write_surveys(path: Path) -> dict:
    """Two overlapping surveys in one GeoPackage, written with QGIS's GDAL (no pyogrio in
    Debian's python): ``old`` (10 m deep, 20 m spacing) over the whole square, ``new``
    (6 m, 10 m spacing) over its east half with its coverage polygon ``new_coverage``."""
    from osgeo import ogr, osr

    srs = osr.SpatialReference()
    srs.ImportFromEPSG(32618)
    ds = ogr.GetDriverByName("GPKG").CreateDataSource(str(path))
    counts = {}
    for name, x0, step, depth, offset in (("old", 370000, 20, 10.0, 0.0),
                                           ("new", 370200, 10, 6.0, 1.0)):  # fmt: skip
        layer = ds.CreateLayer(name, srs, ogr.wkbPoint)
        layer.CreateField(ogr.FieldDefn("depth", ogr.OFTReal))
        n = 0
        for x in range(x0, 370401, step):
            for y in range(4250000, 4250401, step):
                feature = ogr.Feature(layer.GetLayerDefn())
                feature.SetField("depth", depth + 0.001 * ((x * 7 + y * 3) % 11))
                feature.SetGeometry(ogr.CreateGeometryFromWkt(f"POINT ({x + offset} {y + offset})"))
                layer.CreateFeature(feature)
                n += 1
        counts[name] = n
    layer = ds.CreateLayer("new_coverage", srs, ogr.wkbPolygon)
    feature = ogr.Feature(layer.GetLayerDefn())
    feature.SetGeometry(ogr.CreateGeometryFromWkt(
        "POLYGON ((370195 4249995, 370405 4249995, 370405 4250405, 370195 4250405, "
        "370195 4249995))"
    ))  # fmt: skip
    layer.CreateFeature(feature)
    ds = None
    return counts


@needs_qgis
@needs_cli
def test_two_surveys_by_priority_alike_everywhere(tmp_path):
    """A compilation: within the higher-priority survey's coverage the older soundings are
    dropped and counted, each vertex names its survey, in the CLI (SOUNDINGS@PRIORITY,
    --coverage FILE@PRIORITY) and in QGIS (SOUNDINGS_PRIORITY, SURVEYS with
    SURVEY_PRIORITIES, COVERAGE with COVERAGE_PRIORITIES)."""
    surveys = tmp_path / "surveys.gpkg"
    counts = write_surveys(surveys)
    s = str(surveys)
    cli_args = ["build", f"{s}:old@1", f"{s}:new@2", "--coverage", f"{s}:new_coverage@2", "-q"]
    parameters = {
        "SOUNDINGS": f"{s}|layername=old",
        "SOUNDINGS_PRIORITY": 1,
        "SURVEYS": [f"{s}|layername=new"],
        "SURVEY_PRIORITIES": "2",
        "COVERAGE": [f"{s}|layername=new_coverage"],
        "COVERAGE_PRIORITIES": "2",
    }
    built = three_ways(cli_args, parameters, tmp_path)
    (cli, cli_report), *others = built
    # old points with 370195 < x < 370405: columns 370200 ... 370400 of the 20 m grid
    assert cli_report["soundings_superseded"] == 11 * 21 > 0
    assert cli_report["soundings_read"] == counts["old"] + counts["new"]
    assert cli_report["contributors"] == [f"{s}:old", f"{s}:new"]
    by_contributor = {}
    for (x, _), (_, _, contributor) in cli["vertices"].items():
        by_contributor.setdefault(contributor, []).append(x)
    assert min(by_contributor[f"{s}:new"]) > 370195 and max(by_contributor[f"{s}:old"]) < 370195
    for tin, report in others:
        assert_same(cli, tin, cli_report, report)
        assert report["soundings_superseded"] == cli_report["soundings_superseded"]
        assert report["superseded_by_input"] == cli_report["superseded_by_input"]
    assert len(built) == 3 or QGIS_PROCESS is None


def assert_same_figures(ours, theirs, where: str = "dem") -> None:
    """Equal report figures, floats to 1e-12 relative (a fit's last bits may differ
    between numpy versions), everything else exactly."""
    if isinstance(ours, dict) and isinstance(theirs, dict):
        assert set(ours) == set(theirs), where
        for key in ours:
            assert_same_figures(ours[key], theirs[key], f"{where}.{key}")
    elif isinstance(ours, list) and isinstance(theirs, list):
        assert len(ours) == len(theirs), where
        for k, (a, b) in enumerate(zip(ours, theirs)):
            assert_same_figures(a, b, f"{where}[{k}]")
    elif isinstance(ours, float) and isinstance(theirs, float):
        assert ours == pytest.approx(theirs, rel=1e-12, abs=0.0), where
    else:
        assert ours == theirs, where


@needs_qgis
@needs_cli
def test_build_dem_of_a_compilation_alike_in_cli_and_plugin(tmp_path):
    """``--dem`` / OUTPUT_DEM of two surveys by priority: the same bands (with the
    contributor band), tags, attribute table and cells, and the same ``dem`` entry."""
    import processing
    from test_qgis_plugin import assert_same_cells, read_dem

    surveys = tmp_path / "surveys.gpkg"
    write_surveys(surveys)
    s = str(surveys)
    cli_dem, plugin_dem = tmp_path / "cli.tif", tmp_path / "plugin.tif"
    cli_report = cli_build(
        ["build", f"{s}:old@1", f"{s}:new@2", "--coverage", f"{s}:new_coverage@2", "-q",
         "-o", str(tmp_path / "cli.gpkg"), "--dem", str(cli_dem), "--cell", "10"],
        tmp_path / "cli.gpkg",
    )  # fmt: skip
    results = processing.run(
        "tin_refine:buildtin",
        {
            "SOUNDINGS": f"{s}|layername=old",
            "SOUNDINGS_PRIORITY": 1,
            "SURVEYS": [f"{s}|layername=new"],
            "SURVEY_PRIORITIES": "2",
            "COVERAGE": [f"{s}|layername=new_coverage"],
            "COVERAGE_PRIORITIES": "2",
            "OUTPUT_TRIANGLES": str(tmp_path / "plugin.gpkg"),
            "OUTPUT_DEM": str(plugin_dem),
            "CELL_SIZE": 10,
        },
    )
    plugin_report = json.loads(results["REPORT"])
    assert set(plugin_report) - _RUN_KEYS == set(cli_report) - _RUN_KEYS
    ours, theirs = plugin_report["dem"], cli_report["dem"]
    assert set(ours) == set(theirs)
    timing = ("outputs", "seconds", "write_seconds")
    # The interpolation model is a least-squares fit: numpy 1.24 (QGIS) and the venv's
    # numpy may sum in another order, a last-bit difference in its figures.
    assert_same_figures(
        {k: v for k, v in ours.items() if k not in timing},
        {k: v for k, v in theirs.items() if k not in timing},
    )
    assert ours["outputs"] == [str(plugin_dem), f"{plugin_dem}.aux.xml"]
    assert theirs["outputs"] == [str(cli_dem), f"{cli_dem}.aux.xml"]
    a, b = read_dem(plugin_dem), read_dem(cli_dem)
    for key in ("count", "size", "geotransform", "metadata", "names", "units", "tables"):
        assert a[key] == b[key], key
    assert a["count"] == 5 and [row[1] for row in a["tables"][4]] == [f"{s}:old", f"{s}:new"]
    assert_same_cells(a, b)


@needs_qgis
@needs_cli
def test_real_shoreline_clipped_to_a_box_closed_alike_everywhere(tmp_path):
    """Issue 15's open coastline in both front ends: the committed cut of the NOAA cell's
    COALNE (20 ends on a lon/lat box), water soundings on a grid over the box written
    with QGIS's GDAL; every end is closed along the extent, no triangle's centroid lies on
    the cell's land, the same TIN in the CLI, the plugin and qgis_process."""
    from osgeo import ogr, osr

    cut = ROOT / "tests" / "data" / "noaa_coalne_cut" / "coast_cut.gpkg"
    source = ogr.Open(str(cut))
    land = ogr.Geometry(ogr.wkbMultiPolygon)
    for feature in source.GetLayerByName("land"):
        land = land.Union(feature.GetGeometryRef())
    wet_of = land.Buffer(2e-5)
    grid = tmp_path / "water.gpkg"
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(4326)
    ds = ogr.GetDriverByName("GPKG").CreateDataSource(str(grid))
    layer = ds.CreateLayer("soundings", srs, ogr.wkbPoint)
    layer.CreateField(ogr.FieldDefn("depth", ogr.OFTReal))
    layer.StartTransaction()
    for i in range(121):
        for j in range(121):
            point = ogr.CreateGeometryFromWkt(
                f"POINT ({-76.50 + 0.03 * j / 120!r} {38.90 + 0.03 * i / 120!r})"
            )
            if wet_of.Intersects(point):
                continue
            feature = ogr.Feature(layer.GetLayerDefn())
            feature.SetField("depth", 3.0 + 0.01 * j)
            feature.SetGeometry(point)
            layer.CreateFeature(feature)
    layer.CommitTransaction()
    ds = None
    cli_args = ["build", f"{grid}:soundings", "--coastline", f"{cut}:coastline", "-q"]
    parameters = {
        "SOUNDINGS": f"{grid}|layername=soundings",
        "COASTLINE": [f"{cut}|layername=coastline"],
    }
    built = three_ways(cli_args, parameters, tmp_path)
    (cli, cli_report), *others = built
    assert cli_report["coastline_ends_closed"] == 20 and cli_report["coastline_open_ends"] == []
    assert cli_report["soundings_outside_domain"] == 0
    for tin, report in others:
        assert_same(cli, tin, cli_report, report)
    # no triangle of the TIN (in lon/lat again) has its centroid on the cell's land
    utm, lonlat = osr.SpatialReference(), osr.SpatialReference()
    utm.ImportFromEPSG(32618)
    lonlat.ImportFromEPSG(4326)
    lonlat.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    to_lonlat = osr.CoordinateTransformation(utm, lonlat)
    inland = land.Buffer(-1e-6)
    on_land = 0
    for triangle in cli["triangles"]:
        x, y = (sum(corner[k] for corner in triangle) / 3 for k in (0, 1))
        lon, lat, _ = to_lonlat.TransformPoint(x, y)
        on_land += inland.Intersects(ogr.CreateGeometryFromWkt(f"POINT ({lon!r} {lat!r})"))
    assert len(cli["triangles"]) > 10_000 and on_land == 0
    assert len(built) == 3 or QGIS_PROCESS is None


@needs_qgis
def test_priority_lists_must_match_their_layers(tmp_path):
    import processing
    from qgis.core import QgsProcessingException

    surveys = tmp_path / "surveys.gpkg"
    write_surveys(surveys)
    s = str(surveys)
    base = {"SOUNDINGS": f"{s}|layername=old", "OUTPUT_TRIANGLES": str(tmp_path / "t.gpkg")}
    for extra, message in (
        ({"SURVEYS": [f"{s}|layername=new"], "SURVEY_PRIORITIES": "2,1"}, "2 priorities for 1"),
        ({"SURVEYS": [f"{s}|layername=new"], "SURVEY_PRIORITIES": "high"}, "whole numbers"),
        ({"COVERAGE": [f"{s}|layername=new_coverage"]}, "COVERAGE_PRIORITIES: give the"),
    ):
        with pytest.raises(QgsProcessingException, match=message):
            processing.run("tin_refine:buildtin", {**base, **extra})
    assert not (tmp_path / "t.gpkg").exists()


def write_s57_cell(path: Path) -> None:
    """A small S-57 cell written with GDAL's S-57 writer: DSID (sounding datum SDAT 12,
    MLLW; vertical datum VDAT 16, MHW), one SOUNDG of 100 soundings (geometry Z a depth)
    on its isolated node (decimetres, SOMF 10, as charts store them), and a rock (UWTROC,
    VALSOU 1.5 m) on a node of its own."""
    from osgeo import gdal, ogr

    before = gdal.GetConfigOption("OGR_S57_OPTIONS")
    # the writer takes features with their primitives and links, as the reader gives them
    gdal.SetConfigOption("OGR_S57_OPTIONS", "RETURN_PRIMITIVES=ON,RETURN_LINKAGES=ON,LNAM_REFS=ON")
    try:
        ds = ogr.GetDriverByName("S57").CreateDataSource(str(path), options=[
            "S57_EXPP=1", "S57_INTU=5", "S57_EDTN=1", "S57_UPDN=0", "S57_UADT=20250101",
            "S57_ISDT=20250101", "S57_STED=03.1", "S57_AGEN=550", "S57_COMT=tin-refine test",
            "S57_NOMR=0", "S57_NOGR=0", "S57_NOLR=0", "S57_NOIN=2", "S57_NOCN=0",
            "S57_NOED=0", "S57_HDAT=2", "S57_VDAT=16", "S57_SDAT=12", "S57_CSCL=20000",
            "S57_COMF=10000000", "S57_SOMF=10",
        ])  # fmt: skip
        soundings = ogr.Geometry(ogr.wkbMultiPoint25D)
        for k in range(100):
            point = ogr.Geometry(ogr.wkbPoint25D)
            point.AddPoint(-76.40 + 0.0011 * (k % 10), 38.40 + 0.0009 * (k // 10),
                           2.0 + 0.3 * (k % 10) + 0.2 * (k // 10))  # fmt: skip
            soundings.AddGeometry(point)
        rock = ogr.CreateGeometryFromWkt("POINT (-76.39505 38.40405)")
        assert ds is not None, gdal.GetLastErrorMsg()
        nodes = ds.GetLayerByName("IsolatedNode")
        for rcid, geometry in ((1, soundings), (2, rock)):
            node = ogr.Feature(nodes.GetLayerDefn())
            node.SetField("RCNM", 110)
            node.SetField("RCID", rcid)
            node.SetGeometry(geometry)
            assert nodes.CreateFeature(node) == 0, gdal.GetLastErrorMsg()
        for rcid, (name, objl, node_id, geometry, fields) in enumerate(
            (("SOUNDG", 129, 1, soundings, {}), ("UWTROC", 153, 2, rock, {"VALSOU": 1.5})),
            start=1,
        ):
            layer = ds.GetLayerByName(name)
            feature = ogr.Feature(layer.GetLayerDefn())
            for key, value in dict(RCID=rcid, PRIM=1, GRUP=2, OBJL=objl, RVER=1, AGEN=550,
                                   FIDN=rcid, FIDS=1, **fields).items():  # fmt: skip
                feature.SetField(key, value)
            for key, value in (("NAME_RCNM", 110), ("NAME_RCID", node_id), ("ORNT", 255),
                               ("USAG", 255), ("MASK", 255)):  # fmt: skip
                feature.SetFieldIntegerList(feature.GetFieldIndex(key), [value])
            feature.SetGeometry(geometry)
            assert layer.CreateFeature(feature) == 0, gdal.GetLastErrorMsg()
        ds = None
    finally:
        gdal.SetConfigOption("OGR_S57_OPTIONS", before)


@needs_qgis
@needs_cli
def test_s57_cell_written_by_the_test_alike_everywhere(tmp_path):
    """A cell this test writes (no ../shared needed): SOUNDG with no sign given builds
    with depths positive down and the cell's sounding datum, its rock is a hazard, in the
    CLI, the plugin and qgis_process alike."""
    cell = tmp_path / "TEST0001.000"
    write_s57_cell(cell)
    c = str(cell)
    cli_args = ["build", f"{c}:SOUNDG", "--hazards", c, "-q"]
    parameters = {"SOUNDINGS": f"{c}|layername=SOUNDG", "HAZARDS": [f"{c}|layername=UWTROC"]}
    built = three_ways(cli_args, parameters, tmp_path)
    (cli, cli_report), *others = built
    assert cli_report["vertical_datum"] == "MLLW" and cli_report["crs"] == "EPSG:32618"
    assert cli_report["soundings_read"] == 101 and cli_report["hazards"] == 1
    z_of = {source: z for z, source, _ in cli["vertices"].values() if source == "hazard"}
    assert z_of == {"hazard": -1.5}  # a depth of 1.5 m, elevation positive up
    depths = [-z for z, source, _ in cli["vertices"].values() if source == "sounding"]
    assert min(depths) == pytest.approx(2.0) and max(depths) == pytest.approx(6.5)
    for tin, report in others:
        assert report["vertical_datum"] == "MLLW"
        assert_same(cli, tin, cli_report, report)
    assert len(built) == 3 or QGIS_PROCESS is None


@needs_qgis
@needs_cli
@needs_cell
def test_chart_cell_soundings_coverage_and_hazards_alike_everywhere(tmp_path):
    """The issue's cell: SOUNDG with M_COVR as the boundary and the hazards: no sign given
    anywhere, the vertical datum from the cell (SDAT 12: MLLW)."""
    cell = str(CELL)
    cli_args = [
        "build", f"{cell}:SOUNDG", "--boundary", f"{cell}:M_COVR", "--hazards", cell, "-q",
    ]  # fmt: skip
    parameters = {
        "SOUNDINGS": f"{cell}|layername=SOUNDG",
        "BOUNDARY": f"{cell}|layername=M_COVR",
        "HAZARDS": [f"{cell}|layername={name}" for name in ("UWTROC", "WRECKS", "OBSTRN")],
    }
    built = three_ways(cli_args, parameters, tmp_path)
    (cli, cli_report), *others = built
    assert cli_report["vertical_datum"] == "MLLW"
    assert cli_report["soundings_read"] == 3326 + cli_report["hazards_read"]
    assert cli_report["hazards"] > 0
    sources = {source for _, source, _ in cli["vertices"].values()}
    assert {"sounding", "hazard", "boundary"} <= sources
    for tin, report in others:
        assert report["vertical_datum"] == "MLLW"
        assert_same(cli, tin, cli_report, report)


@needs_qgis
@needs_cell
def test_soundg_needs_no_sign_in_qgis_and_datum_is_the_cells(tmp_path):
    import processing

    out = tmp_path / "t.gpkg"
    results = processing.run(
        "tin_refine:buildtin",
        {"SOUNDINGS": f"{CELL}|layername=SOUNDG", "OUTPUT_TRIANGLES": str(out)},
    )
    report = json.loads(results["REPORT"])
    assert report["vertical_datum"] == "MLLW"
    assert report["soundings_read"] == 3326
    depths = [f["depth_max"] for f in vector(out).getFeatures()]
    assert min(depths) >= -2.0 and max(depths) > 20.0  # depths positive down, as charted


@needs_qgis
def test_rarely_used_parameters_are_advanced():
    from qgis.core import QgsApplication, QgsProcessingParameterDefinition

    algorithm = QgsApplication.processingRegistry().algorithmById("tin_refine:buildtin")
    advanced = {
        p.name()
        for p in algorithm.parameterDefinitions()
        if p.flags() & QgsProcessingParameterDefinition.FlagAdvanced
    }
    assert {"MERGE_RULE", "COAST_Z", "STEINER_Z", "MAX_STEINER"} <= advanced
    assert "SOUNDINGS" not in advanced and "HAZARDS" not in advanced
    assert HARBOUR.exists()
