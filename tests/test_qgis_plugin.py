"""The QGIS plugin (plugin/tin_refine_qgis) in real QGIS: Debian's 3.22, headless.

In process: QGIS started offscreen (``qgis.testing.start_app``), Processing initialised,
the provider registered, ``processing.run("tin_refine:buildtin", ...)`` on the synthetic
harbour; the outputs are read back with ``QgsVectorLayer`` and checked with the CLI tests'
invariants, and against the CLI's own TIN (``TIN_REFINE_CLI``: the CLI cannot run in
Debian's python, which has no pyogrio, so it runs as a subprocess). Out of process:
``qgis_process.bin run`` on the plugin as installed from the zip. Bad inputs give the CLI's
one-line message and leave no output behind.

Skips when ``qgis`` is not importable (the venv leg of CI). Run under Debian's python:

    QT_QPA_PLATFORM=offscreen PYTHONPATH=plugin:<tin_refine site> /usr/bin/python3 -P \
        -m pytest tests/test_qgis_plugin.py -q -p no:cacheprovider
"""

from __future__ import annotations

import configparser
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import surface_checks as sc

ROOT = Path(__file__).resolve().parents[1]
PLUGIN_ROOT = ROOT / "plugin"
HARBOUR = ROOT / "sample_surveys" / "synthetic_harbour" / "harbour.gpkg"
COVE = ROOT / "sample_surveys" / "noaa_us4md81m" / "cove_point.gpkg"
QGIS_PLUGINS = Path("/usr/share/qgis/python/plugins")  # Debian: where `processing` lives
QGIS_PROCESS = shutil.which("qgis_process.bin")
CLI = os.environ.get("TIN_REFINE_CLI")

HAS_QGIS = importlib.util.find_spec("qgis") is not None
needs_qgis = pytest.mark.skipif(not HAS_QGIS, reason="QGIS Python (python3-qgis) not importable")
needs_cli = pytest.mark.skipif(not CLI, reason="TIN_REFINE_CLI (the tin-refine executable) unset")
needs_qgis_process = pytest.mark.skipif(QGIS_PROCESS is None, reason="qgis_process.bin not found")

if str(PLUGIN_ROOT) not in sys.path:
    sys.path.insert(0, str(PLUGIN_ROOT))


def run_cli(args: list[str]) -> subprocess.CompletedProcess:
    """The CLI in its own environment: without this Python's PYTHONPATH, which points at
    the core unpacked for Debian's python (the CLI's venv has its own, with pyogrio)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return subprocess.run(
        [CLI, *args], capture_output=True, text=True, env=env, timeout=600, check=False
    )


def uri(layer: str, path: Path = HARBOUR) -> str:
    return f"{path}|layername={layer}"


def harbour_parameters(**outputs: str) -> dict:
    return {
        "SOUNDINGS": uri("soundings"),
        "BREAKLINES": [uri("breaklines")],
        "BREAKLINES_Z_POSITIVE": 1,  # up: the breaklines' geometry Z is elevation
        "COASTLINE": [uri("coastline"), uri("land")],
        "BOUNDARY": uri("boundary"),
        **outputs,
    }


def harbour_cli_args(out: Path) -> list[str]:
    h = str(HARBOUR)
    return [
        "build", f"{h}:soundings", "--breaklines", f"{h}:breaklines",
        "--breaklines-z-positive", "up", "--coastline", f"{h}:coastline",
        "--coastline", f"{h}:land", "--boundary", f"{h}:boundary", "-o", str(out), "-q",
    ]  # fmt: skip


# --- QGIS, started once -----------------------------------------------------------------


@pytest.fixture(scope="session")
def qgis_app():
    if not HAS_QGIS:
        pytest.skip("QGIS Python (python3-qgis) not importable")
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    if QGIS_PLUGINS.is_dir() and str(QGIS_PLUGINS) not in sys.path:
        sys.path.append(str(QGIS_PLUGINS))
    from qgis.testing import start_app

    app = start_app()
    from processing.core.Processing import Processing
    from qgis.core import QgsApplication

    Processing.initialize()
    from tin_refine_qgis.provider import TinRefineProvider

    registry = QgsApplication.processingRegistry()
    provider = registry.providerById("tin_refine")
    if provider is None:
        provider = TinRefineProvider()  # kept referenced: the registry does not own it
        assert registry.addProvider(provider)
    yield app, provider


@pytest.fixture
def run(qgis_app):
    import processing

    def _run(parameters: dict, feedback=None) -> dict:
        return processing.run("tin_refine:buildtin", parameters, feedback=feedback)

    return _run


def vector(path_or_uri, name: str = "layer"):
    from qgis.core import QgsVectorLayer

    layer = QgsVectorLayer(str(path_or_uri), name, "ogr")
    assert layer.isValid(), path_or_uri
    return layer


def read_points(layer) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(n, 3) coordinates and the attribute columns of a point layer."""
    xyz, rows = [], []
    names = [f.name() for f in layer.fields()]
    for feature in layer.getFeatures():
        p = feature.geometry().constGet()
        xyz.append((p.x(), p.y(), p.z()))
        rows.append(feature.attributes())
    columns = {name: np.array([r[i] for r in rows]) for i, name in enumerate(names)}
    return np.array(xyz, dtype=np.float64), columns


def read_triangles(layer) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(T, 3, 3) triangle corners (first three ring vertices) and the attribute columns."""
    corners, rows = [], []
    names = [f.name() for f in layer.fields()]
    for feature in layer.getFeatures():
        ring = feature.geometry().constGet().exteriorRing()
        assert ring.numPoints() == 4 and ring.startPoint() == ring.endPoint()
        corners.append([(ring.xAt(k), ring.yAt(k), ring.zAt(k)) for k in range(3)])
        rows.append(feature.attributes())
    columns = {name: np.array([r[i] for r in rows]) for i, name in enumerate(names)}
    return np.array(corners, dtype=np.float64), columns


def read_lines_xy(layer) -> list[np.ndarray]:
    """Every simple line or polygon ring of a layer as an (n, 2) array."""
    out = []
    for feature in layer.getFeatures():
        geometry = feature.geometry()
        if geometry.type() == 2:  # polygon
            for polygon in (
                geometry.asMultiPolygon() if geometry.isMultipart() else [geometry.asPolygon()]
            ):
                out.extend(np.array([(p.x(), p.y()) for p in ring]) for ring in polygon)
        else:
            for line in (
                geometry.asMultiPolyline() if geometry.isMultipart() else [geometry.asPolyline()]
            ):
                out.append(np.array([(p.x(), p.y()) for p in line]))
    return out


def surface(tri_layer, ver_layer):
    """Vertices (n, 3), their fields, triangles as vertex indices, triangle fields."""
    vxyz, vfields = read_points(ver_layer)
    corners, tfields = read_triangles(tri_layer)
    index = sc.vertex_index(vxyz[:, :2])
    tri = np.array([[index[(float(x), float(y))] for x, y, _ in c] for c in corners])
    return vxyz, vfields, tri, tfields


@pytest.fixture(scope="module")
def harbour(qgis_app, tmp_path_factory):
    import processing

    out = tmp_path_factory.mktemp("plugin_harbour")
    paths = {
        "OUTPUT_TRIANGLES": out / "triangles.gpkg",
        "OUTPUT_VERTICES": out / "vertices.gpkg",
        "OUTPUT_EDGES": out / "edges.gpkg",
    }
    results = processing.run(
        "tin_refine:buildtin", harbour_parameters(**{k: str(v) for k, v in paths.items()})
    )
    return results, paths, json.loads(results["REPORT"])


# --- the algorithm and its parameters -----------------------------------------------------


@needs_qgis
def test_provider_and_parameters(qgis_app):
    from qgis.core import QgsApplication
    from tin_refine_qgis import build_tin_algorithm as bta
    from tin_refine_qgis import reader

    from tin_refine import pipeline

    alg = QgsApplication.processingRegistry().algorithmById("tin_refine:buildtin")
    assert alg is not None and alg.displayName() == "Build conforming TIN"
    names = {p.name() for p in alg.parameterDefinitions()}
    assert {
        "SOUNDINGS", "Z_FIELD", "Z_POSITIVE", "BREAKLINES", "BREAKLINES_Z_POSITIVE", "COASTLINE",
        "BOUNDARY", "MERGE_TOLERANCE", "MERGE_RULE", "COAST_Z", "STEINER_Z", "MAX_EDGE", "CRS",
        "OUTPUT_TRIANGLES", "OUTPUT_VERTICES", "OUTPUT_EDGES",
    } <= names  # fmt: skip
    assert alg.canExecute()[0]
    # The plugin spells the pipeline's choices and the readers' depth names itself (so its
    # dialog builds without the core): they must stay the CLI's.
    assert bta.MERGE_RULES == pipeline.MERGE_RULES
    assert bta.STEINER_Z == pipeline.STEINER_Z
    from tin_refine import field_rules

    # the depth-name rule is the CLI's own module, not a copy
    assert reader.pick_depth_field is field_rules.pick_depth_field
    assert reader.find_field is field_rules.find_field


# --- the harbour, built in QGIS -------------------------------------------------------------


@needs_qgis
def test_harbour_results_and_report(harbour):
    results, paths, report = harbour
    assert results["SOUNDINGS_READ"] == 7164
    assert results["SOUNDINGS_MERGED"] == 12  # the 12 repeat soundings 2-5 mm off
    assert results["WORKING_CRS"] == "EPSG:32618"
    for key in ("soundings_read", "soundings_merged", "steiner_added", "crs", "timings", "quality"):
        assert key in report
    assert results["TRIANGLES"] == report["triangles"] > 0
    for name, path in paths.items():
        assert results[name] == str(path) and path.exists()


@needs_qgis
def test_a_run_hands_the_engines_kept_memory_back(run, tmp_path, monkeypatch):
    import tin_refine

    calls = []
    release = tin_refine.release_memory
    monkeypatch.setattr(tin_refine, "release_memory", lambda: calls.append(release()) or 0)
    run(harbour_parameters(OUTPUT_TRIANGLES=str(tmp_path / "t.gpkg")))
    assert len(calls) == 1
    # A run that fails inside the algorithm hands it back too.
    from qgis.core import QgsProcessingException

    copy = tmp_path / "h.gpkg"
    copy.write_bytes(HARBOUR.read_bytes())
    with pytest.raises(QgsProcessingException, match="refusing to overwrite"):
        run({"SOUNDINGS": uri("soundings", copy), "OUTPUT_TRIANGLES": str(copy)})
    assert len(calls) == 2


@needs_qgis
def test_harbour_layers_crs_fields_and_sign(harbour):
    _, paths, report = harbour
    tri_layer = vector(paths["OUTPUT_TRIANGLES"])
    ver_layer = vector(paths["OUTPUT_VERTICES"])
    edge_layer = vector(paths["OUTPUT_EDGES"])
    for layer in (tri_layer, ver_layer, edge_layer):
        assert layer.crs().authid() == "EPSG:32618"

    def fields(layer):
        return [f.name() for f in layer.fields() if f.name() != "fid"]

    assert fields(tri_layer) == ["depth_min", "depth_max", "depth_mean", "slope", "aar", "area"]
    assert fields(ver_layer) == ["z", "depth", "source", "contributor"]
    assert fields(edge_layer) == ["kind"]
    from qgis.core import QgsWkbTypes

    assert tri_layer.wkbType() in (QgsWkbTypes.PolygonZ, QgsWkbTypes.MultiPolygonZ)
    assert ver_layer.wkbType() == QgsWkbTypes.PointZ
    assert edge_layer.wkbType() in (QgsWkbTypes.LineStringZ, QgsWkbTypes.MultiLineStringZ)

    vxyz, vfields, tri, tfields = surface(tri_layer, ver_layer)
    np.testing.assert_array_equal(vfields["z"].astype(float), vxyz[:, 2])
    np.testing.assert_array_equal(vfields["depth"].astype(float), -vxyz[:, 2])  # positive down
    assert vxyz[:, 2].min() <= -12.0 + 1e-9  # the channel floor, 12 m deep: elevation -12
    assert set(vfields["source"]) <= {"sounding", "breakline", "coastline", "steiner", "boundary"}
    assert {"sounding", "breakline", "coastline", "steiner"} <= set(vfields["source"])
    # Every vertex names the input it came from: soundings the soundings layer, the rest a
    # line layer (a Steiner point the line it was added on).
    assert set(vfields["contributor"]) <= set(report["contributors"])
    is_sounding = vfields["source"] == "sounding"
    assert set(vfields["contributor"][is_sounding]) == {f"{HARBOUR}:soundings"}
    assert f"{HARBOUR}:soundings" not in set(vfields["contributor"][~is_sounding])
    depth_min, depth_max = tfields["depth_min"].astype(float), tfields["depth_max"].astype(float)
    depth_mean = tfields["depth_mean"].astype(float)  # (a + b + c) / 3 rounds: 1e-12 slack
    assert np.all(depth_min <= depth_mean + 1e-12) and np.all(depth_mean <= depth_max + 1e-12)
    corner_depth = -vxyz[tri, 2]
    np.testing.assert_array_equal(depth_min, corner_depth.min(axis=1))
    assert 0.0 < tfields["aar"].astype(float).max() <= 0.5 + 1e-12
    sc.assert_ccw(vxyz[:, :2], tri)
    assert sc.locally_delaunay_violations(vxyz[:, :2], tri) == 0
    assert len(tri) == report["triangles"] and len(vxyz) == report["vertices"]
    kinds = {f["kind"] for f in edge_layer.getFeatures()}
    assert kinds == {"breakline", "coastline", "land", "boundary"}


@needs_qgis
def test_harbour_every_sounding_is_a_vertex_or_merged(harbour):
    _, paths, report = harbour
    sxyz, sfields = read_points(vector(uri("soundings")))
    vxyz, vfields, _, _ = surface(
        vector(paths["OUTPUT_TRIANGLES"]), vector(paths["OUTPUT_VERTICES"])
    )
    index = sc.vertex_index(vxyz[:, :2])
    present = np.array([(float(x), float(y)) in index for x, y, _ in sxyz])
    assert (~present).sum() == report["soundings_merged"] + report["soundings_outside_domain"]
    kept = np.flatnonzero(present)
    ids = [index[(float(x), float(y))] for x, y, _ in sxyz[kept]]
    assert set(vfields["source"][ids]) == {"sounding"}
    # z = -depth; a kept sounding carries its own depth unless it absorbed a shoaler repeat
    diff = vfields["depth"][ids].astype(float) - sfields["depth"][kept].astype(float)
    assert (diff <= 0).all() and (diff != 0).sum() <= report["soundings_merged"]
    np.testing.assert_array_equal(vxyz[ids, 2], -vfields["depth"][ids].astype(float))


@needs_qgis
def test_harbour_lines_are_chains_and_land_is_gone(harbour):
    _, paths, _ = harbour
    vxyz, _, tri, _ = surface(vector(paths["OUTPUT_TRIANGLES"]), vector(paths["OUTPUT_VERTICES"]))
    v = vxyz[:, :2]
    edges = sc.edge_set(tri)
    inside_tin = set(np.unique(tri).tolist())
    checked = 0
    for name in ("breaklines", "coastline", "land", "boundary"):
        for xy in read_lines_xy(vector(uri(name))):
            for a, b in zip(xy[:-1], xy[1:]):
                ia, da = sc.nearest_vertex(v, a)
                _, db = sc.nearest_vertex(v, b)
                if da > 0.011 or db > 0.011:
                    # the piece lies on land or outside the boundary: no triangle uses it
                    mid = (a + b) / 2
                    assert sc.nearest_vertex(v, mid)[1] > 1e-6 or ia not in inside_tin
                    continue
                bad = sc.missing_chain_pieces(v, tri, a, b, 1e-6, edges, end_tol=0.011)
                assert bad == [], (name, a, b, bad)
                checked += 1
    assert checked > 100
    centroids = v[tri].mean(axis=1)
    island = read_lines_xy(vector(uri("land")))[0]
    assert not sc.points_in_polygon(centroids, island).any()  # no triangle on the island
    x0 = 370_000.0
    assert (centroids[:, 0] < x0 + 900.0).all()  # east of the quay face is land
    shore = 4_250_000.0 + 30.0 + 12.0 * np.sin((centroids[:, 0] - x0) / 110.0)
    assert (centroids[:, 1] > shore - 1.0).all()  # south of the shore line is land


@needs_qgis
def test_memory_outputs_progress_and_same_tin_as_file_outputs(harbour, run):
    from qgis.core import QgsProcessingFeedback

    class Recorder(QgsProcessingFeedback):
        def __init__(self) -> None:
            super().__init__()
            self.values: list[float] = []
            self.infos: list[str] = []

        def setProgress(self, value: float) -> None:
            self.values.append(value)
            super().setProgress(value)

        def pushInfo(self, info: str) -> None:
            self.infos.append(info)
            super().pushInfo(info)

    feedback = Recorder()
    results = run(
        harbour_parameters(
            OUTPUT_TRIANGLES="TEMPORARY_OUTPUT",
            OUTPUT_VERTICES="TEMPORARY_OUTPUT",
            OUTPUT_EDGES="TEMPORARY_OUTPUT",
        ),
        feedback,
    )
    values = feedback.values
    assert values == sorted(values) and values[-1] == pytest.approx(100.0)
    for stage in ("read", "merge", "snap", "engine", "z", "domain", "write"):
        assert f"{stage} …" in feedback.infos
    tri_layer, ver_layer = results["OUTPUT_TRIANGLES"], results["OUTPUT_VERTICES"]
    assert tri_layer.crs().authid() == "EPSG:32618"
    _, paths, _ = harbour
    memory = surface(tri_layer, ver_layer)
    on_disk = surface(vector(paths["OUTPUT_TRIANGLES"]), vector(paths["OUTPUT_VERTICES"]))
    np.testing.assert_array_equal(memory[0], on_disk[0])
    np.testing.assert_array_equal(memory[2], on_disk[2])
    assert results["OUTPUT_EDGES"].featureCount() == vector(paths["OUTPUT_EDGES"]).featureCount()


@needs_qgis
def test_cancel_between_stages_leaves_no_output(run, tmp_path):
    from qgis.core import QgsProcessingException, QgsProcessingFeedback

    class CancelAtEngine(QgsProcessingFeedback):
        def pushInfo(self, info: str) -> None:
            super().pushInfo(info)
            if info.startswith("engine"):
                self.cancel()

    out = tmp_path / "tin.gpkg"
    # the engine polls the cancel itself (issue 13); between stages it is caught before z
    with pytest.raises(QgsProcessingException, match="cancelled (during the engine|before stage z)"):
        run(harbour_parameters(OUTPUT_TRIANGLES=str(out)), CancelAtEngine())
    assert list(tmp_path.iterdir()) == []


@needs_qgis
def test_a_sink_failing_part_way_removes_the_files_it_made(run, tmp_path, monkeypatch):
    from qgis.core import QgsProcessingException
    from tin_refine_qgis import sinks

    real = sinks.write_layer

    def failing(sink, tin, layer, progress):
        if layer == "vertices":
            raise RuntimeError("could not write the vertices layer: disk full")
        return real(sink, tin, layer, progress)

    monkeypatch.setattr(sinks, "write_layer", failing)
    outputs = {
        "OUTPUT_TRIANGLES": str(tmp_path / "t.gpkg"),
        "OUTPUT_VERTICES": str(tmp_path / "v.gpkg"),
        "OUTPUT_EDGES": str(tmp_path / "e.gpkg"),
    }
    with pytest.raises(QgsProcessingException, match="^could not write the vertices layer"):
        run(harbour_parameters(**outputs))
    assert list(tmp_path.iterdir()) == []


# --- the plugin's TIN is the CLI's ----------------------------------------------------------


def corner_sets(tri_layer, ver_layer):
    vxyz, _ = read_points(ver_layer)
    corners, fields = read_triangles(tri_layer)
    vertices = set(map(tuple, vxyz.tolist()))
    triangles = {frozenset(map(tuple, c.tolist())): i for i, c in enumerate(corners)}
    return vertices, triangles, fields


@needs_qgis
@needs_cli
def test_plugin_tin_equals_cli_tin(harbour, tmp_path):
    _, paths, report = harbour
    out = tmp_path / "cli.gpkg"
    cli_report = tmp_path / "cli.json"
    proc = run_cli([*harbour_cli_args(out), "--report", str(cli_report)])
    assert proc.returncode == 0, proc.stderr
    cli = json.loads(cli_report.read_text())
    for key in ("soundings_read", "soundings_merged", "steiner_added", "vertices", "triangles"):
        assert report[key] == cli[key], key
    cli_vertices, cli_triangles, cli_fields = corner_sets(
        vector(f"{out}|layername=triangles"), vector(f"{out}|layername=vertices")
    )
    vertices, triangles, fields = corner_sets(
        vector(paths["OUTPUT_TRIANGLES"]), vector(paths["OUTPUT_VERTICES"])
    )
    assert vertices == cli_vertices  # (x, y, z) triples, bit for bit
    assert set(triangles) == set(cli_triangles)
    order = [cli_triangles[key] for key in triangles]  # CLI row of each plugin triangle
    for name in ("depth_min", "depth_max", "depth_mean", "aar", "area"):  # + - * / only
        np.testing.assert_array_equal(
            fields[name].astype(float), cli_fields[name][order].astype(float)
        )
    # slope goes through arctan2 and hypot, whose last bit differs between Debian's numpy
    # 1.24 and the CLI's numpy 2.x (SIMD kernels): equal to 1e-12 relative.
    np.testing.assert_allclose(
        fields["slope"].astype(float), cli_fields["slope"][order].astype(float), rtol=1e-12
    )
    cli_sources = {
        (f.geometry().constGet().x(), f.geometry().constGet().y()): f["source"]
        for f in vector(f"{out}|layername=vertices").getFeatures()
    }
    for feature in vector(paths["OUTPUT_VERTICES"]).getFeatures():
        p = feature.geometry().constGet()
        assert cli_sources[(p.x(), p.y())] == feature["source"]
    cli_edges = {
        (frozenset(map(tuple, f.geometry().asPolyline())), f["kind"])
        for f in vector(f"{out}|layername=constraint_edges").getFeatures()
    }
    edges = {
        (frozenset(map(tuple, f.geometry().asPolyline())), f["kind"])
        for f in vector(paths["OUTPUT_EDGES"]).getFeatures()
    }
    assert edges == cli_edges


@needs_qgis
@pytest.mark.skipif(not COVE.exists(), reason="Cove Point sample GeoPackage not made")
def test_geographic_chart_goes_to_utm_like_the_cli(run, tmp_path):
    """EPSG:4326 soundings are projected to the UTM zone pyproj picks for the CLI."""
    parameters = {
        "SOUNDINGS": uri("soundings", COVE),
        "COASTLINE": [uri("coastline", COVE), uri("land", COVE)],
        "OUTPUT_TRIANGLES": str(tmp_path / "t.gpkg"),
        "OUTPUT_VERTICES": str(tmp_path / "v.gpkg"),
    }
    results = run(parameters)
    assert results["WORKING_CRS"] == "EPSG:32618"
    assert vector(tmp_path / "t.gpkg").crs().authid() == "EPSG:32618"
    report = json.loads(results["REPORT"])
    assert any("UTM zone 18N" in note for note in report["notes"])
    assert report["vertical_datum"] == "MLLW"  # stated by the layers' GDAL metadata
    if CLI:
        out = tmp_path / "cli.gpkg"
        c = str(COVE)
        proc = run_cli(
            ["build", f"{c}:soundings", "--coastline", f"{c}:coastline", "--coastline",
             f"{c}:land", "-o", str(out), "-q", "--report", str(tmp_path / "cli.json")]
        )  # fmt: skip
        assert proc.returncode == 0, proc.stderr
        cli = json.loads((tmp_path / "cli.json").read_text())
        assert cli["crs"] == results["WORKING_CRS"]
        for key in ("soundings_read", "soundings_merged", "vertices", "triangles"):
            assert report[key] == cli[key], key
        # QGIS's PROJ and pyproj's may differ in the last bits: compare to a micrometre.
        ours, _ = read_points(vector(tmp_path / "v.gpkg"))
        theirs, _ = read_points(vector(f"{out}|layername=vertices"))

        def rounded(xyz):
            return sorted(map(tuple, np.round(xyz, 6).tolist()))

        assert rounded(ours) == rounded(theirs)


@needs_qgis
def test_utm_zone_rule_south_and_nad83(qgis_app):
    from qgis.core import QgsCoordinateReferenceSystem
    from tin_refine_qgis import working_crs

    assert working_crs.utm_crs((151.1, -33.9, 151.3, -33.8)).authid() == "EPSG:32756"
    assert working_crs.utm_crs((-76.56, 38.4, -76.36, 38.8)).authid() == "EPSG:32618"
    nad83 = QgsCoordinateReferenceSystem("EPSG:4269")
    assert working_crs.utm_crs((-76.56, 38.4, -76.36, 38.8), nad83).authid() == "EPSG:26918"
    assert working_crs.utm_zones((-78.5, 38.0, -76.0, 39.0)) == [17, 18]


# --- bad input: the CLI's one-line messages, no output left behind --------------------------


def memory_layer(spec: str, name: str, rows: list[tuple[str, list]] = (), fields: str = ""):
    """A memory layer from WKT rows (wkt, attributes); ``spec`` like "Point?crs=EPSG:32618"."""
    from qgis.core import QgsFeature, QgsGeometry, QgsVectorLayer

    layer = QgsVectorLayer(spec + fields, name, "memory")
    assert layer.isValid()
    features = []
    for wkt, attributes in rows:
        feature = QgsFeature(layer.fields())
        feature.setGeometry(QgsGeometry.fromWkt(wkt))
        feature.setAttributes(list(attributes))
        features.append(feature)
    assert layer.dataProvider().addFeatures(features)[0]
    return layer


def random_points(n: int = 50, seed: int = 3) -> list[tuple[str, list]]:
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, 100, (n, 2)) + [370_000, 4_250_000]
    depth = rng.uniform(1, 5, n)
    return [(f"Point ({x} {y})", [float(d)]) for (x, y), d in zip(xy, depth)]


def one_line_error(run, parameters: dict, tmp_path: Path, *expected: str) -> str:
    from qgis.core import QgsProcessingException

    out = tmp_path / "out.gpkg"
    with pytest.raises(QgsProcessingException) as caught:
        run(
            {
                **parameters,
                "OUTPUT_TRIANGLES": str(out),
                "OUTPUT_VERTICES": str(tmp_path / "v.gpkg"),
            }
        )
    message = str(caught.value)
    assert len(message.strip().splitlines()) == 1, message
    for text in expected:
        assert text in message, message
    assert "Traceback" not in message
    assert not out.exists() and not (tmp_path / "v.gpkg").exists()
    assert [p.name for p in tmp_path.iterdir()] == []
    return message


@needs_qgis
def test_bad_inputs_give_one_line_and_no_output(run, tmp_path):
    depth = "&field=depth:double"
    crs = "?crs=EPSG:32618"
    empty = memory_layer("Point" + crs, "empty", [], depth)
    assert one_line_error(run, {"SOUNDINGS": empty}, tmp_path) == "empty: layer is empty"

    from qgis.core import QgsCoordinateReferenceSystem

    nocrs = memory_layer("Point", "nocrs", random_points(), "?field=depth:double")
    nocrs.setCrs(QgsCoordinateReferenceSystem())  # a memory layer defaults to EPSG:4326
    message = one_line_error(run, {"SOUNDINGS": nocrs}, tmp_path, "nocrs", "no CRS")
    assert message.startswith("nocrs: no CRS")

    rows = random_points()
    rows[7] = (rows[7][0], [float("nan")])
    nan_z = memory_layer("Point" + crs, "nanz", rows, depth)
    one_line_error(run, {"SOUNDINGS": nan_z}, tmp_path, "nanz: feature 8: Z is NaN (1 values)")

    lines = memory_layer("LineString" + crs, "lines", [("LineString (0 0, 1 1)", [1.0])], depth)
    one_line_error(
        run, {"SOUNDINGS": lines}, tmp_path,
        "lines: feature 1: geometry is LineString; soundings need points",
    )  # fmt: skip

    soundings = memory_layer("Point" + crs, "soundings", random_points(), depth)
    short = memory_layer(
        "LineStringZ" + crs, "short",
        [("LineStringZ (370010 4250010 -1, 370020 4250020 -2)", []),
         ("LineStringZ (370030 4250030 -1)", [])],
    )  # fmt: skip
    one_line_error(
        run, {"SOUNDINGS": soundings, "BREAKLINES": [short], "BREAKLINES_Z_POSITIVE": 1},
        tmp_path, "short: feature 2: breakline has fewer than two vertices",
    )  # fmt: skip
    unsigned = memory_layer(
        "LineStringZ" + crs,
        "unsigned",
        [("LineStringZ (370010 4250010 -1, 370020 4250020 -2)", [])],
    )
    one_line_error(
        run, {"SOUNDINGS": soundings, "BREAKLINES": [unsigned]}, tmp_path,
        "unsigned: Z from the geometry has no stated sign; set BREAKLINES_Z_POSITIVE to up or down",
    )  # fmt: skip

    # exactly collinear (on y = const: a diagonal made with floats is not, to exact predicates)
    line = [(f"Point ({370000 + t} 4250000)", [1.0]) for t in np.linspace(0, 10, 20)]
    collinear = memory_layer("Point" + crs, "collinear", line, depth)
    one_line_error(run, {"SOUNDINGS": collinear}, tmp_path, "collinear")

    open_land = memory_layer(
        "LineString" + crs, "open", [("LineString (370010 4250010, 370020 4250020)", [])]
    )
    coast_points = memory_layer("Point" + crs, "pts", random_points(3, 5), depth)
    one_line_error(
        run, {"SOUNDINGS": soundings, "COASTLINE": [coast_points]}, tmp_path,
        "pts: feature 1: geometry is Point; coastline needs lines or polygons",
    )  # fmt: skip
    one_line_error(
        run, {"SOUNDINGS": soundings, "BOUNDARY": open_land}, tmp_path,
        "open: feature 1: boundary needs polygons or closed lines; this line is open",
    )  # fmt: skip


@needs_qgis
def test_file_inputs_give_the_cli_messages(run, tmp_path):
    """On the same file, the plugin's message is the CLI's, word for word."""
    message = one_line_error(run, {"SOUNDINGS": uri("breaklines")}, tmp_path)
    assert (
        message == f"{HARBOUR}:breaklines: feature 1: geometry is LineString; soundings need points"
    )
    if CLI:
        proc = run_cli(["build", f"{HARBOUR}:breaklines", "-o", str(tmp_path / "cli.gpkg")])
        assert proc.returncode == 1
        assert proc.stderr.strip() == f"tin-refine: error: {message}"
    # an engine failure after reading (Steiner budget 0) leaves no output either
    one_line_error(run, {**harbour_parameters(), "MAX_STEINER": 0}, tmp_path, "Steiner budget")


@needs_qgis
def test_geopackage_without_crs_is_refused_like_the_cli(run, tmp_path):
    """GDAL reports no CRS for a GeoPackage layer stored without one; QGIS's provider calls
    it "Undefined geographic SRS", which must not pass for WGS 84."""
    from osgeo import ogr  # QGIS's own GDAL (python3-gdal)

    inputs = tmp_path / "in"
    inputs.mkdir()
    path = inputs / "nocrs.gpkg"
    ds = ogr.GetDriverByName("GPKG").CreateDataSource(str(path))
    layer = ds.CreateLayer("nocrs", None, ogr.wkbPoint)
    layer.CreateField(ogr.FieldDefn("depth", ogr.OFTReal))
    for wkt, (depth,) in random_points():
        feature = ogr.Feature(layer.GetLayerDefn())
        feature.SetField("depth", depth)
        feature.SetGeometry(ogr.CreateGeometryFromWkt(wkt))
        layer.CreateFeature(feature)
    ds = layer = None
    out = tmp_path / "out"
    out.mkdir()
    message = one_line_error(run, {"SOUNDINGS": uri("nocrs", path)}, out)
    assert message == f"{path}:nocrs: no CRS; set the layer's CRS"
    # (No CLI comparison here: pyogrio's newer GDAL reports srs_id 0 as a geographic
    # "Undefined geographic SRS", so the CLI goes on to fail choosing a UTM zone.)


@needs_qgis
def test_input_is_never_overwritten(run, tmp_path):
    copy = tmp_path / "h.gpkg"
    copy.write_bytes(HARBOUR.read_bytes())
    before = copy.read_bytes()
    from qgis.core import QgsProcessingException

    with pytest.raises(QgsProcessingException, match="is an input; refusing to overwrite it"):
        run({"SOUNDINGS": uri("soundings", copy), "OUTPUT_TRIANGLES": str(copy)})
    assert copy.read_bytes() == before


# --- without the core, the plugin still loads and says how to install it --------------------


@needs_qgis
def test_plugin_loads_without_the_core_and_says_how_to_install_it(tmp_path):
    fake = tmp_path / "fake" / "tin_refine"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ImportError('No module named tin_refine._core')\n")
    script = tmp_path / "probe.py"
    script.write_text(
        f"""
import json, sys
sys.path.append({str(QGIS_PLUGINS)!r})
from qgis.testing import start_app
start_app()
from qgis.core import QgsApplication, QgsProcessingException
import tin_refine_qgis
plugin = tin_refine_qgis.classFactory(None)
plugin.initGui()
alg = QgsApplication.processingRegistry().algorithmById("tin_refine:buildtin")
from processing.core.Processing import Processing
Processing.initialize()
import processing
try:
    processing.run("tin_refine:buildtin", {{"SOUNDINGS": {uri("soundings")!r},
                                            "OUTPUT_TRIANGLES": "TEMPORARY_OUTPUT"}})
    error = None
except QgsProcessingException as exc:
    error = str(exc)
print(json.dumps({{"alg": alg is not None, "can": list(alg.canExecute()),
                  "help": alg.shortHelpString(), "error": error,
                  "provider": alg.provider().longName()}}))
plugin.unload()
"""
    )
    env = dict(os.environ, PYTHONPATH=f"{fake.parent}{os.pathsep}{PLUGIN_ROOT}")
    env["QT_QPA_PLATFORM"] = "offscreen"
    proc = subprocess.run(
        [sys.executable, "-P", str(script)], capture_output=True, text=True, env=env,
        timeout=300, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    found = json.loads(proc.stdout.strip().splitlines()[-1])
    assert found["alg"] and found["can"][0] is False
    install = "/usr/bin/python3 -m pip install --user --no-deps tin_refine-"
    assert install in found["can"][1] and "-cp39-abi3-" in found["can"][1]
    assert install in found["help"] and "numpy comes from QGIS" in found["help"]
    assert found["error"] is not None and install in found["error"]
    assert len(found["error"].splitlines()) == 1
    assert "core not installed" in found["provider"]


# --- the zip, installed, run by qgis_process -----------------------------------------------


def build_zip(out: Path) -> Path:
    target = out / "tin_refine_qgis.zip"
    subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "plugin_zip.py"), "--output", str(target)],
        check=True, capture_output=True,
    )  # fmt: skip
    return target


def test_plugin_zip_layout(tmp_path):
    target = build_zip(tmp_path)
    with zipfile.ZipFile(target) as archive:
        names = archive.namelist()
        # QGIS's "Install from ZIP" names the plugin after the folder of the shortest
        # metadata.txt path (pyplugin_installer.installer.installFromZipFile).
        metadata = sorted(n for n in names if n.endswith("metadata.txt"))
        assert os.path.split(metadata[0])[0] == "tin_refine_qgis"
        assert {n.split("/")[0] for n in names} == {"tin_refine_qgis"}
        assert "tin_refine_qgis/__init__.py" in names
        assert not [n for n in names if "__pycache__" in n or n.endswith(".pyc")]
        meta = configparser.ConfigParser()
        meta.read_string(archive.read(metadata[0]).decode("utf-8"))
    general = meta["general"]
    assert general["hasProcessingProvider"] == "yes"
    assert general["qgisMinimumVersion"] == "3.22"
    assert build_zip(tmp_path / "again").read_bytes() == target.read_bytes()  # deterministic


def qgis_process(args: list[str], env: dict, timeout: int = 600) -> subprocess.CompletedProcess:
    return subprocess.run(
        [QGIS_PROCESS, *args], capture_output=True, text=True, env=env, timeout=timeout,
        check=False,
    )  # fmt: skip


@needs_qgis
@needs_qgis_process
def test_qgis_process_runs_the_installed_zip(tmp_path):
    """Install the zip the way QGIS does (its own unzip), enable it, run it headless."""
    if str(QGIS_PLUGINS.parent) not in sys.path:
        sys.path.append(str(QGIS_PLUGINS.parent))
    from pyplugin_installer.unzip import unzip

    plugins = tmp_path / "plugins"
    plugins.mkdir()
    unzip(str(build_zip(tmp_path)), str(plugins))
    home = tmp_path / "home"  # a fresh QGIS profile: enabling the plugin writes settings
    home.mkdir()
    env = dict(
        os.environ, HOME=str(home), QGIS_PLUGINPATH=str(plugins), QT_QPA_PLATFORM="offscreen"
    )
    # qgis_process's Python must find the same tin_refine core as this one
    core_site = Path(importlib.util.find_spec("tin_refine").origin).parents[1]
    env["PYTHONPATH"] = os.pathsep.join([str(core_site), os.environ.get("PYTHONPATH", "")])
    enabled = qgis_process(["plugins", "enable", "tin_refine_qgis"], env)
    assert enabled.returncode == 0, enabled.stdout + enabled.stderr
    listed = qgis_process(["plugins"], env)
    assert "* tin_refine_qgis" in listed.stdout

    out = tmp_path / "tin.gpkg"
    args = ["--json", "run", "tin_refine:buildtin", "--"]
    for name, value in harbour_parameters(OUTPUT_TRIANGLES=str(out)).items():
        for item in value if isinstance(value, list) else [value]:
            args.append(f"{name}={item}")
    proc = qgis_process(args, env)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    answer = json.loads(proc.stdout)
    assert answer["algorithm_details"]["id"] == "tin_refine:buildtin"
    results = answer["results"]
    assert results["SOUNDINGS_READ"] == 7164 and results["SOUNDINGS_MERGED"] == 12
    assert results["WORKING_CRS"] == "EPSG:32618"
    assert results["OUTPUT_TRIANGLES"] == str(out) and out.exists()
    assert vector(out).featureCount() == results["TRIANGLES"] > 0

    # bad input out of process: non-zero exit, the one-line message, no output
    bad = tmp_path / "bad.gpkg"
    proc = qgis_process(
        [
            "run",
            "tin_refine:buildtin",
            "--",
            f"SOUNDINGS={uri('breaklines')}",
            f"OUTPUT_TRIANGLES={bad}",
        ],
        env,
    )
    assert proc.returncode != 0
    assert "feature 1: geometry is LineString; soundings need points" in proc.stdout + proc.stderr
    assert not bad.exists()


# --- shared with the CLI's writer -----------------------------------------------------------


def test_triangle_attributes_are_the_gpkg_writers():
    """The plugin's per-triangle figures and the CLI's GeoPackage writer's are one function
    (tin_refine.attributes), so they cannot drift apart (needs pyogrio: the venv leg)."""
    attributes = pytest.importorskip("tin_refine.attributes")
    pytest.importorskip("pyogrio")
    gpkg = pytest.importorskip("tin_refine.io.gpkg")
    assert gpkg.triangle_attributes is attributes.triangle_attributes
    assert gpkg.triangle_corners is attributes.triangle_corners


# --- TIN to DEM and Contours / depth areas, on the TIN the plugin built ----------------------

GRID_CELL = 5.0
DEM_BANDS = ("elevation", "uncertainty", "flag", "interpolation_uncertainty", "contributor")


def gpkg_table(path: Path, table: str) -> str:
    """A Processing destination that adds ``table`` to the GeoPackage ``path``."""
    return f"ogr:dbname='{path}' table=\"{table}\" (geom)"


@pytest.fixture(scope="module")
def harbour_tin(qgis_app, tmp_path_factory):
    """The harbour built by the plugin into one GeoPackage (layers ``triangles`` and
    ``vertices``, as ``tin-refine build`` writes, so the CLI can read it too), with the
    build's own DEM at GRID_CELL."""
    import processing

    out = tmp_path_factory.mktemp("plugin_products")
    tin = out / "tin.gpkg"
    results = processing.run(
        "tin_refine:buildtin",
        harbour_parameters(
            OUTPUT_TRIANGLES=gpkg_table(tin, "triangles"),
            OUTPUT_VERTICES=gpkg_table(tin, "vertices"),
            OUTPUT_DEM=str(out / "build_dem.tif"),
            CELL_SIZE=GRID_CELL,
        ),
    )
    return tin, out, results


def tin_inputs(tin: Path, vertices: bool = True) -> dict:
    parameters = {"INPUT": uri("triangles", tin)}
    if vertices:
        parameters["VERTICES"] = uri("vertices", tin)
    return parameters


def read_dem(path: Path) -> dict:
    """Everything the checks compare, read back with QGIS's GDAL."""
    from osgeo import gdal

    ds = gdal.Open(str(path))
    assert ds is not None, path
    bands = [ds.GetRasterBand(k) for k in range(1, ds.RasterCount + 1)]
    return {
        "count": ds.RasterCount,
        "size": (ds.RasterXSize, ds.RasterYSize),
        "geotransform": ds.GetGeoTransform(),
        "epsg": ds.GetSpatialRef().GetAuthorityCode(None) if ds.GetSpatialRef() else None,
        "wkt": ds.GetSpatialRef().ExportToWkt(["FORMAT=WKT2_2019"]) if ds.GetSpatialRef() else None,
        "layout": ds.GetMetadataItem("LAYOUT", "IMAGE_STRUCTURE"),
        "overviews": [b.GetOverviewCount() for b in bands],
        "metadata": ds.GetMetadata(),
        "structure": ds.GetMetadata("IMAGE_STRUCTURE"),
        "nodata": [b.GetNoDataValue() for b in bands],
        "types": [gdal.GetDataTypeName(b.DataType) for b in bands],
        "blocks": [b.GetBlockSize() for b in bands],
        "names": [b.GetDescription() for b in bands],
        "units": [b.GetUnitType() for b in bands],
        "arrays": [b.ReadAsArray() for b in bands],
        "tables": [_table_rows(b.GetDefaultRAT()) for b in bands],
    }


def _table_rows(rat) -> list[tuple] | None:
    """A band's raster attribute table as rows of its values, None without one."""
    if rat is None:
        return None
    columns = range(rat.GetColumnCount())
    return [tuple(rat.GetValueAsString(r, c) for c in columns) for r in range(rat.GetRowCount())]


def assert_same_cells(ours: dict, theirs: dict) -> None:
    assert len(ours["arrays"]) == len(theirs["arrays"])
    for a, b in zip(ours["arrays"], theirs["arrays"]):
        assert a.dtype == b.dtype == np.float32
        np.testing.assert_array_equal(a.view(np.uint32), b.view(np.uint32))  # bit for bit


@needs_qgis
def test_product_algorithms_and_parameters(qgis_app):
    from qgis.core import QgsApplication
    from tin_refine_qgis import tin_to_dem_algorithm as tda

    from tin_refine.products import grid

    registry = QgsApplication.processingRegistry()
    dem = registry.algorithmById("tin_refine:tintodem")
    contours = registry.algorithmById("tin_refine:contours")
    assert dem.displayName() == "TIN to DEM" and contours.displayName() == "Contours / depth areas"
    assert {p.name() for p in dem.parameterDefinitions()} >= {
        "INPUT", "VERTICES", "CELL_SIZE", "EXTENT", "TEMPLATE", "S44_ORDER", "OUTPUT_DEM",
    }  # fmt: skip
    assert {p.name() for p in contours.parameterDefinitions()} >= {
        "INPUT", "LEVELS", "INTERVAL", "BASE", "SAFETY_DEPTH", "OUTPUT_CONTOURS",
        "OUTPUT_DEPTH_AREAS",
    }  # fmt: skip
    build = registry.algorithmById("tin_refine:buildtin")
    assert {"OUTPUT_DEM", "CELL_SIZE"} <= {p.name() for p in build.parameterDefinitions()}
    assert tda.S44_ORDERS == tuple(grid.S44_ORDERS)
    assert tda.S44_ORDERS[tda.DEFAULT_ORDER] == grid.UncertaintyModel().order
    assert dem.canExecute()[0] and contours.canExecute()[0]


@needs_qgis
def test_tin_to_dem_geotiff(harbour_tin):
    import processing

    tin, out, build = harbour_tin
    path = out / "dem.tif"
    results = processing.run(
        "tin_refine:tintodem", {**tin_inputs(tin), "CELL_SIZE": GRID_CELL, "OUTPUT_DEM": str(path)}
    )
    assert results["OUTPUT_DEM"] == str(path)
    dem = read_dem(path)
    # the build's vertices layer names each vertex's input: a contributor band
    assert dem["count"] == 5 and dem["types"] == ["Float32"] * 5
    assert dem["epsg"] == "32618"
    x0, cell, _, y_top, _, neg = dem["geotransform"]
    assert (cell, neg) == (GRID_CELL, -GRID_CELL)
    assert x0 % GRID_CELL == 0 and y_top % GRID_CELL == 0  # the TIN's extent, snapped
    assert dem["size"] == (results["NX"], results["NY"])
    assert all(np.isnan(v) for v in dem["nodata"])
    assert dem["names"] == list(DEM_BANDS)
    assert dem["units"] == ["metre", "metre", "", "metre", ""]
    assert dem["blocks"] == [[512, 512]] * 5 and dem["layout"] == "COG"
    assert dem["structure"]["COMPRESSION"] == "DEFLATE"
    meta = dem["metadata"]
    assert meta["Z_POSITIVE"] == "up" and meta["VERTICAL_UNITS"] == "metre"
    assert meta["AREA_OR_POINT"] == "Area" and "VERTICAL_DATUM" in meta
    assert "S-44 order 1a" in meta["UNCERTAINTY"]
    elevation, uncertainty, flag, interpolation, contributor = dem["arrays"]
    valid = ~np.isnan(elevation)
    assert valid.sum() == results["VALID_CELLS"] > 0
    assessed = valid & (flag != 3)
    assert (np.isnan(uncertainty) == ~assessed).all() and (np.isnan(flag) == ~valid).all()
    assert (np.isnan(interpolation) == ~assessed).all()
    names = json.loads(meta["CONTRIBUTORS"])
    assert names == json.loads(build["REPORT"])["contributors"]
    assert (np.isnan(contributor) == ~valid).all()
    assert names[int(np.bincount(contributor[valid].astype(int)).argmax())].endswith(":soundings")
    assert dem["tables"][4] == [(str(k), name) for k, name in enumerate(names)]
    assert set(np.unique(flag[valid])) <= {1.0, 2.0, 3.0}
    assert (flag == 1).sum() == results["MEASURED_ADJACENT_CELLS"]
    assert -12.5 < np.nanmin(elevation) and np.nanmax(elevation) <= 0.0  # the harbour's water
    # the build's own DEM (OUTPUT_DEM + CELL_SIZE of tin_refine:buildtin) is this one
    assert build["OUTPUT_DEM"] == str(out / "build_dem.tif")
    built = read_dem(out / "build_dem.tif")
    assert built["geotransform"] == dem["geotransform"] and built["metadata"] == meta
    assert_same_cells(built, dem)
    assert [p.name for p in out.iterdir() if p.name.startswith(".")] == []  # no temporaries


@needs_qgis
@needs_cli
def test_tin_to_dem_equals_cli_grid(harbour_tin, tmp_path):
    import processing

    tin, _, _ = harbour_tin
    mine = tmp_path / "plugin.tif"
    processing.run(
        "tin_refine:tintodem",
        {**tin_inputs(tin), "CELL_SIZE": GRID_CELL, "S44_ORDER": 0, "OUTPUT_DEM": str(mine)},
    )
    theirs = tmp_path / "cli.tif"
    proc = run_cli(
        ["grid", str(tin), "--cell", str(GRID_CELL), "--s44-order", "exclusive",
         "-o", str(theirs), "-q"]
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    ours, cli = read_dem(mine), read_dem(theirs)
    assert ours["layout"] == "COG"
    for key in ("count", "size", "geotransform", "epsg", "wkt", "metadata", "nodata", "types",
                "blocks", "names", "units", "overviews", "tables"):  # fmt: skip
        if key == "nodata":
            assert all(np.isnan(ours[key])) and all(np.isnan(cli[key]))
        else:
            assert ours[key] == cli[key], key
    assert ours["structure"] == cli["structure"]
    assert_same_cells(ours, cli)
    # the build's vertices name their input: both write its contributor band and table
    assert ours["names"][4] == "contributor" and ours["tables"][4], ours["tables"]
    contributors = json.loads(ours["metadata"]["CONTRIBUTORS"])
    assert [row[1] for row in ours["tables"][4]] == contributors
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


@needs_qgis
def test_a_dem_replaced_without_contributors_loses_the_old_table(harbour_tin, tmp_path):
    """The contributor table is a side file: a DEM written again over one that had it
    must not keep the old table (GDAL would show it as this DEM's)."""
    import processing

    tin, _, _ = harbour_tin
    path = tmp_path / "dem.tif"
    table = tmp_path / "dem.tif.aux.xml"
    run = {"CELL_SIZE": GRID_CELL, "OUTPUT_DEM": str(path)}
    first = processing.run("tin_refine:tintodem", {**tin_inputs(tin), **run})
    assert table.exists() and read_dem(path)["count"] == 5
    assert json.loads(first["GRID"])["outputs"] == [str(path), str(table)]
    again = processing.run("tin_refine:tintodem", {**tin_inputs(tin, vertices=False), **run})
    assert not table.exists() and read_dem(path)["count"] == 4
    assert json.loads(again["GRID"])["outputs"] == [str(path)]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dem.tif"]


@needs_qgis
def test_tin_to_dem_without_vertices_extent_and_template(harbour_tin, tmp_path):
    import processing
    from qgis.core import QgsProcessingFeedback

    tin, out, _ = harbour_tin
    full = read_dem(out / "build_dem.tif")

    class Infos(QgsProcessingFeedback):
        def __init__(self) -> None:
            super().__init__()
            self.infos: list[str] = []

        def pushInfo(self, info: str) -> None:
            self.infos.append(info)
            super().pushInfo(info)

    feedback = Infos()
    bare = tmp_path / "bare.tif"
    processing.run(
        "tin_refine:tintodem",
        {**tin_inputs(tin, vertices=False), "CELL_SIZE": GRID_CELL, "OUTPUT_DEM": str(bare)},
        feedback=feedback,
    )
    assert any("no vertex is known as a sounding" in i for i in feedback.infos)
    dem = read_dem(bare)
    # the surface is the same; without sources no cell is measured-adjacent, and every
    # vertex stands for a sounding: uncertainty wherever the flag is 2, none where 3
    np.testing.assert_array_equal(dem["arrays"][0], full["arrays"][0])
    flag = dem["arrays"][2]
    assert 2.0 in set(np.unique(flag[~np.isnan(flag)])) <= {2.0, 3.0}
    assert np.isfinite(dem["arrays"][1][flag == 2]).all()
    assert np.isnan(dem["arrays"][1][flag == 3]).all()
    assert np.array_equal(np.isnan(dem["arrays"][0]), np.isnan(flag))

    # an extent: the grid starts at its corner, the cells are the full grid's
    x0, _, _, y_top, _, _ = full["geotransform"]
    extent = f"{x0 + 100},{x0 + 400},{y_top - 300},{y_top - 50} [EPSG:32618]"
    part = tmp_path / "part.tif"
    processing.run(
        "tin_refine:tintodem",
        {**tin_inputs(tin), "CELL_SIZE": GRID_CELL, "EXTENT": extent, "OUTPUT_DEM": str(part)},
    )
    sub = read_dem(part)
    assert sub["geotransform"] == (x0 + 100, GRID_CELL, 0.0, y_top - 50, 0.0, -GRID_CELL)
    assert sub["size"] == (60, 50)
    for a, b in zip(sub["arrays"], full["arrays"]):
        np.testing.assert_array_equal(a, b[10:60, 20:80])

    # a template: its geometry, the same cells
    again = tmp_path / "again.tif"
    processing.run(
        "tin_refine:tintodem",
        {**tin_inputs(tin), "TEMPLATE": str(part), "OUTPUT_DEM": str(again)},
    )
    templated = read_dem(again)
    assert templated["geotransform"] == sub["geotransform"] and templated["size"] == sub["size"]
    assert_same_cells(templated, sub)


def geometry_area_sum(layer) -> float:
    return float(sum(f.geometry().area() for f in layer.getFeatures()))


@needs_qgis
def test_contours_and_depth_areas(harbour_tin, tmp_path):
    import processing

    tin, _, _ = harbour_tin
    lines_path, areas_path = tmp_path / "contours.gpkg", tmp_path / "areas.gpkg"
    results = processing.run(
        "tin_refine:contours",
        {
            **tin_inputs(tin, vertices=False),
            "LEVELS": "2, 5,10",
            "SAFETY_DEPTH": 4.0,
            "OUTPUT_CONTOURS": str(lines_path),
            "OUTPUT_DEPTH_AREAS": str(areas_path),
        },
    )
    lines, areas = vector(lines_path), vector(areas_path)
    from qgis.core import QgsWkbTypes

    assert lines.crs().authid() == areas.crs().authid() == "EPSG:32618"
    assert QgsWkbTypes.flatType(lines.wkbType()) == QgsWkbTypes.LineString
    assert QgsWkbTypes.flatType(areas.wkbType()) == QgsWkbTypes.Polygon

    def names(layer):
        return [f.name() for f in layer.fields() if f.name() != "fid"]

    assert names(lines) == ["VALDCO", "safety", "closed"]
    assert names(areas) == ["DRVAL1", "DRVAL2"]
    valdco = [f["VALDCO"] for f in lines.getFeatures()]
    assert set(valdco) == {2.0, 5.0, 10.0} and len(valdco) == results["CONTOUR_LINES"]
    assert results["SAFETY_CONTOUR"] == 5.0
    assert {f["VALDCO"] for f in lines.getFeatures() if f["safety"]} == {5.0}
    for f in lines.getFeatures():
        line = f.geometry().asPolyline()
        assert (line[0] == line[-1]) == bool(f["closed"])
    assert areas.featureCount() == results["DEPTH_AREAS"] > 0
    bands = {(f["DRVAL1"], f["DRVAL2"]) for f in areas.getFeatures()}
    assert {(2.0, 5.0), (5.0, 10.0)} <= bands
    assert all(a < b for a, b in bands)
    # the depth areas tile the TIN
    tin_area = geometry_area_sum(vector(uri("triangles", tin)))
    assert geometry_area_sum(areas) == pytest.approx(tin_area, rel=1e-9)


@needs_qgis
@needs_cli
def test_contours_equal_cli(harbour_tin, tmp_path):
    import processing

    tin, _, _ = harbour_tin
    lines_path, areas_path = tmp_path / "contours.gpkg", tmp_path / "areas.gpkg"
    results = processing.run(
        "tin_refine:contours",
        {
            **tin_inputs(tin, vertices=False),
            "INTERVAL": 2.0,
            "BASE": 1.0,
            "SAFETY_DEPTH": 6.0,
            "OUTPUT_CONTOURS": str(lines_path),
            "OUTPUT_DEPTH_AREAS": str(areas_path),
        },
    )
    cli = tmp_path / "cli.gpkg"
    proc = run_cli(
        ["contours", str(tin), "--interval", "2", "--base", "1", "--safety-depth", "6",
         "-o", str(cli), "-q"]
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr

    def rows(layer, *fields):
        return sorted(tuple(f[name] for name in fields) for f in layer.getFeatures())

    ours, theirs = vector(lines_path), vector(f"{cli}|layername=contours")
    assert ours.featureCount() == theirs.featureCount() == results["CONTOUR_LINES"] > 0
    assert rows(ours, "VALDCO", "safety", "closed") == rows(theirs, "VALDCO", "safety", "closed")
    ours_a, theirs_a = vector(areas_path), vector(f"{cli}|layername=depth_areas")
    assert ours_a.featureCount() == theirs_a.featureCount()
    assert rows(ours_a, "DRVAL1", "DRVAL2") == rows(theirs_a, "DRVAL1", "DRVAL2")
    tin_area = geometry_area_sum(vector(uri("triangles", tin)))
    assert geometry_area_sum(ours_a) == pytest.approx(tin_area, rel=1e-9)
    assert geometry_area_sum(ours_a) == pytest.approx(geometry_area_sum(theirs_a), rel=1e-12)


@needs_qgis
def test_products_import_nothing_that_bundles_gdal(harbour_tin, tmp_path, monkeypatch):
    """Gridding, the GeoTIFF and the contours use numpy, the core and QGIS's own GDAL: no
    rasterio, pyogrio, shapely, pyproj, h5py or fiona is even tried."""
    import importlib.abc

    import processing

    banned = ("rasterio", "pyogrio", "shapely", "pyproj", "h5py", "fiona")
    tried: list[str] = []

    class Refuse(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in banned:
                tried.append(name)
                raise ImportError(f"{name} must not be imported inside QGIS")

    for name in [m for m in sys.modules if m.split(".")[0] in banned]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setattr(sys, "meta_path", [Refuse(), *sys.meta_path])
    tin, _, _ = harbour_tin
    processing.run(
        "tin_refine:tintodem",
        {**tin_inputs(tin), "CELL_SIZE": 20.0, "OUTPUT_DEM": str(tmp_path / "d.tif")},
    )
    processing.run(
        "tin_refine:contours",
        {
            **tin_inputs(tin, vertices=False),
            "LEVELS": "5",
            "OUTPUT_CONTOURS": "TEMPORARY_OUTPUT",
            "OUTPUT_DEPTH_AREAS": "TEMPORARY_OUTPUT",
        },
    )
    assert tried == []


def product_error(algorithm: str, parameters: dict, tmp_path: Path, *expected: str) -> str:
    """The algorithm fails with one line containing ``expected`` and leaves ``tmp_path``
    empty."""
    import processing
    from qgis.core import QgsProcessingException

    with pytest.raises(QgsProcessingException) as caught:
        processing.run(f"tin_refine:{algorithm}", parameters)
    message = str(caught.value)
    assert len(message.strip().splitlines()) == 1, message
    assert "Traceback" not in message
    for text in expected:
        assert text in message, message
    assert [p.name for p in tmp_path.iterdir()] == []
    return message


@needs_qgis
def test_products_bad_input_one_line_and_no_output(harbour_tin, tmp_path):
    from qgis.core import QgsCoordinateReferenceSystem

    tin, _, _ = harbour_tin
    out = tmp_path / "out"
    out.mkdir()
    dem_out = {"OUTPUT_DEM": str(out / "dem.tif")}
    contour_out = {
        "OUTPUT_CONTOURS": str(out / "c.gpkg"),
        "OUTPUT_DEPTH_AREAS": str(out / "a.gpkg"),
        "LEVELS": "5",
    }
    crs = "?crs=EPSG:32618"
    triangle = (
        "PolygonZ ((370000 4250000 -1, 370010 4250000 -2, 370000 4250010 -3, 370000 4250000 -1))"
    )
    empty = memory_layer("PolygonZ" + crs, "empty")
    nocrs = memory_layer("PolygonZ", "nocrs", [(triangle, [])])
    nocrs.setCrs(QgsCoordinateReferenceSystem())
    lines = memory_layer("LineStringZ" + crs, "lines", [("LineStringZ (0 0 1, 1 1 2)", [])])
    square = memory_layer(
        "PolygonZ" + crs,
        "square",
        [(triangle, []),
         ("PolygonZ ((0 0 -1, 10 0 -1, 10 10 -1, 0 10 -1, 0 0 -1))", [])],
    )  # fmt: skip
    flat = memory_layer("Polygon" + crs, "flat", [("Polygon ((0 0, 10 0, 0 10, 0 0))", [])])
    good = {"CELL_SIZE": GRID_CELL, **dem_out}
    for algorithm, extra in (("tintodem", good), ("contours", contour_out)):
        product_error(algorithm, {"INPUT": empty, **extra}, out, "empty: layer is empty")
        assert product_error(algorithm, {"INPUT": nocrs, **extra}, out).startswith("nocrs: no CRS")
        product_error(
            algorithm, {"INPUT": lines, **extra}, out,
            "lines: geometry is LineString", "not a TIN layer",
        )  # fmt: skip
        product_error(
            algorithm, {"INPUT": square, **extra}, out,
            "square: feature 2: a polygon of 4 corners is not a triangle; not a TIN layer",
        )  # fmt: skip
        product_error(
            algorithm,
            {"INPUT": flat, **extra},
            out,
            "flat: feature 1: polygon without Z; not a TIN layer",
        )
    tri = tin_inputs(tin)
    for cell in (0.0, -5.0):
        product_error(
            "tintodem", {**tri, "CELL_SIZE": cell, **dem_out}, out,
            f"CELL_SIZE must be a positive number, got {cell!r}",
        )  # fmt: skip
    product_error("tintodem", {**tri, **dem_out}, out, "CELL_SIZE is needed")
    product_error(
        "tintodem", {**tri, "CELL_SIZE": 1e-4, **dem_out}, out, "too large", "use a larger cell"
    )
    product_error(
        "tintodem", {**tri, "CELL_SIZE": 5.0, "OUTPUT_DEM": str(out / "dem.png")}, out,
        "written as GeoTIFF",
    )  # fmt: skip
    product_error(
        "tintodem", {**tri, "CELL_SIZE": 5.0, "OUTPUT_DEM": str(tin)}, out,
        "is an input; refusing to overwrite it",
    )  # fmt: skip
    product_error(
        "tintodem", {**tri, "VERTICES": uri("soundings"), **good}, out,
        "harbour.gpkg:soundings: no field 'source'",
    )  # fmt: skip
    stray = memory_layer(
        "PointZ" + crs, "stray", [("PointZ (370000 4250000 -1)", ["sounding"])],
        "&field=source:string",
    )  # fmt: skip
    product_error(
        "tintodem", {**tri, "VERTICES": stray, **good}, out,
        "triangle corner", "is no vertex of stray",
    )  # fmt: skip
    both = {**contour_out, "INTERVAL": 2.0}
    product_error("contours", {**tri, **both}, out, "give either LEVELS or INTERVAL")
    product_error(
        "contours", {**tri, **contour_out, "LEVELS": "5,x"}, out, "LEVELS: not a list of depths"
    )
    # buildtin's DEM: cell size and DEM go together, checked before the build
    build_out = tmp_path / "build"
    build_out.mkdir()
    for extra, text in (
        ({"OUTPUT_DEM": str(build_out / "d.tif")}, "OUTPUT_DEM needs CELL_SIZE"),
        ({"CELL_SIZE": 5.0}, "CELL_SIZE needs OUTPUT_DEM"),
        ({"OUTPUT_DEM": str(build_out / "d.tif"), "CELL_SIZE": 0.0}, "CELL_SIZE must be"),
    ):
        product_error(
            "buildtin",
            {**harbour_parameters(OUTPUT_TRIANGLES=str(build_out / "t.gpkg")), **extra},
            build_out,
            text,
        )


@needs_qgis
def test_products_cancel_and_failing_writes_leave_nothing(harbour_tin, tmp_path, monkeypatch):
    import processing
    from qgis.core import QgsProcessingException, QgsProcessingFeedback
    from tin_refine_qgis import dem, sinks

    tin, _, _ = harbour_tin

    class CancelAt(QgsProcessingFeedback):
        def __init__(self, stage: str) -> None:
            super().__init__()
            self.stage = stage

        def pushInfo(self, info: str) -> None:
            super().pushInfo(info)
            if info.startswith(self.stage):
                self.cancel()

    params = {**tin_inputs(tin), "CELL_SIZE": GRID_CELL, "OUTPUT_DEM": str(tmp_path / "d.tif")}
    with pytest.raises(QgsProcessingException, match="cancelled before stage write"):
        processing.run("tin_refine:tintodem", params, feedback=CancelAt("grid"))
    contour_params = {
        **tin_inputs(tin, vertices=False),
        "LEVELS": "5",
        "OUTPUT_CONTOURS": str(tmp_path / "c.gpkg"),
        "OUTPUT_DEPTH_AREAS": str(tmp_path / "a.gpkg"),
    }
    with pytest.raises(QgsProcessingException, match="cancelled before stage areas"):
        processing.run("tin_refine:contours", contour_params, feedback=CancelAt("contours"))
    assert list(tmp_path.iterdir()) == []

    real_write = dem._write

    def half_written(grid, path, tags, crs_wkt):
        real_write(grid, path, tags, crs_wkt)  # the temporary file exists, then the disk fills
        raise OSError(f"{path}: disk full")

    monkeypatch.setattr(dem, "_write", half_written)
    with pytest.raises(QgsProcessingException, match="disk full"):
        processing.run("tin_refine:tintodem", params)
    assert list(tmp_path.iterdir()) == []
    # buildtin: the DEM fails after the vector layers were written: they go too
    with pytest.raises(QgsProcessingException, match="disk full"):
        processing.run(
            "tin_refine:buildtin",
            harbour_parameters(
                OUTPUT_TRIANGLES=str(tmp_path / "t.gpkg"),
                OUTPUT_VERTICES=str(tmp_path / "v.gpkg"),
                OUTPUT_DEM=str(tmp_path / "d.tif"),
                CELL_SIZE=GRID_CELL,
            ),
        )
    assert list(tmp_path.iterdir()) == []
    monkeypatch.undo()

    real = sinks.write_wkb_features

    def failing(sink, wkbs, rows, fields, what, progress):
        if what == "depth areas":
            raise RuntimeError("could not write the depth areas layer: disk full")
        return real(sink, wkbs, rows, fields, what, progress)

    monkeypatch.setattr(sinks, "write_wkb_features", failing)
    with pytest.raises(QgsProcessingException, match="^could not write the depth areas"):
        processing.run("tin_refine:contours", contour_params)
    assert list(tmp_path.iterdir()) == []


@needs_qgis
@needs_qgis_process
def test_qgis_process_runs_tin_to_dem(harbour_tin, tmp_path):
    """``qgis_process.bin run tin_refine:tintodem --json`` on the plugin's source folder."""
    home = tmp_path / "home"
    home.mkdir()
    env = dict(
        os.environ, HOME=str(home), QGIS_PLUGINPATH=str(PLUGIN_ROOT), QT_QPA_PLATFORM="offscreen"
    )
    # a profile of its own (start_app points QGIS_CUSTOM_CONFIG_PATH at the session's)
    env["QGIS_CUSTOM_CONFIG_PATH"] = str(home / "profile")
    core_site = Path(importlib.util.find_spec("tin_refine").origin).parents[1]
    env["PYTHONPATH"] = os.pathsep.join([str(core_site), os.environ.get("PYTHONPATH", "")])
    enabled = qgis_process(["plugins", "enable", "tin_refine_qgis"], env)
    assert enabled.returncode == 0, enabled.stdout + enabled.stderr
    tin, out, _ = harbour_tin
    target = tmp_path / "dem.tif"
    proc = qgis_process(
        [
            "--json", "run", "tin_refine:tintodem", "--",
            f"INPUT={uri('triangles', tin)}", f"VERTICES={uri('vertices', tin)}",
            f"CELL_SIZE={GRID_CELL}", f"OUTPUT_DEM={target}",
        ],
        env,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    answer = json.loads(proc.stdout)
    assert answer["algorithm_details"]["id"] == "tin_refine:tintodem"
    results = answer["results"]
    assert results["OUTPUT_DEM"] == str(target)
    dem = read_dem(target)
    assert dem["size"] == (results["NX"], results["NY"])
    assert json.loads(results["GRID"])["geotransform"] == list(dem["geotransform"])
    assert_same_cells(dem, read_dem(out / "build_dem.tif"))
    # bad input out of process: non-zero exit, the one-line message, no file
    bad = tmp_path / "bad.tif"
    proc = qgis_process(
        ["run", "tin_refine:tintodem", "--", f"INPUT={uri('boundary')}", "CELL_SIZE=5",
         f"OUTPUT_DEM={bad}"],
        env,
    )  # fmt: skip
    assert proc.returncode != 0
    assert "harbour.gpkg:boundary: feature 1: polygon without Z; not a TIN layer" in proc.stderr
    assert not bad.exists()
