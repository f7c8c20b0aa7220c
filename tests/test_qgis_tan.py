"""``tin_refine:tanmap`` in the real QGIS (Debian's 3.22, headless): the terrain-aided
navigation map of a TIN layer, read back with QGIS's GDAL and compared with the core's
map of the same TIN and, when ``TIN_REFINE_CLI`` is set, bit for bit with ``tin-refine
tan``'s file; bad input gives one line and no file; ``qgis_process.bin`` runs it.

Skips when ``qgis`` is not importable (the venv leg of CI); see tests/test_qgis_plugin.py
for how to run it under Debian's python.
"""

# ruff: noqa: F811 - the fixtures imported from test_qgis_plugin are the tests' parameters

from __future__ import annotations

import importlib.util
import json
import os
from pathlib import Path

import numpy as np
import pytest

# The QGIS session, the harbour built by the plugin and the helpers are those of the
# plugin's own tests (imported fixtures are this module's too).
from test_qgis_plugin import (  # noqa: F401 - qgis_app and harbour_tin are fixtures
    PLUGIN_ROOT,
    harbour_tin,
    needs_cli,
    needs_qgis,
    needs_qgis_process,
    product_error,
    qgis_app,
    qgis_process,
    read_dem,
    run_cli,
    tin_inputs,
    uri,
)

PARAMS = {"CELL_SIZE": 5.0, "WINDOW": 60.0, "SWATH_WIDTH": 60.0, "BEAMS": 61, "SPEED": 2.0}
CLI_ARGS = ["--cell", "5", "--window", "60", "--swath-width", "60", "--beams", "61",
            "--speed", "2"]  # fmt: skip


@needs_qgis
def test_tanmap_is_registered_with_the_cores_choices_and_defaults(qgis_app):
    from qgis.core import QgsApplication
    from tin_refine_qgis import tan_map_algorithm as tma

    from tin_refine.products import tan

    alg = QgsApplication.processingRegistry().algorithmById("tin_refine:tanmap")
    assert alg is not None and alg.displayName() == "Terrain-aided navigation map"
    names = {p.name() for p in alg.parameterDefinitions()}
    assert {"INPUT", "VERTICES", "CELL_SIZE", "EXTENT", "SENSOR", "OUTPUT"} <= names
    assert {n for n, *_ in tma.NUMBERS} <= names
    assert tma.SENSORS == tan.SENSOR_KINDS and tma.CLASSES == tan.CLASSES
    sensor, options, limits = tan.Sensor(), tan.TanOptions(), tan.Thresholds()
    defaults = {n: d for n, _, _, d, _, _ in tma.NUMBERS}
    assert defaults == {
        "WINDOW": options.window, "HEADING": options.heading, "SENSOR_SIGMA": sensor.sigma,
        "SWATH_WIDTH": sensor.swath_width, "BEAMS": sensor.beams,
        "BEAM_ANGLE": sensor.beam_angle, "ALTITUDE": sensor.altitude,
        "BEAM_WIDTH": sensor.beam_width, "SPEED": sensor.speed, "PING_RATE": sensor.ping_rate,
        "CLASS_GOOD": limits.good, "CLASS_FAIR": limits.fair, "CLASS_POOR": limits.poor,
        "MIN_RELIEF": limits.min_relief,
    }  # fmt: skip
    assert alg.canExecute()[0]


@pytest.fixture(scope="module")
def tanmap(harbour_tin):
    import processing

    tin, out, _ = harbour_tin
    path = out / "tan.tif"
    results = processing.run("tin_refine:tanmap",
                             {**tin_inputs(tin), **PARAMS, "OUTPUT": str(path)})  # fmt: skip
    return results, path


@needs_qgis
def test_tanmap_bands_are_the_cores_map(harbour_tin, tanmap):
    from qgis.core import QgsVectorLayer
    from tin_refine_qgis import tin_layer

    from tin_refine.products.tan import BAND_NAMES, Sensor, TanOptions, tan_map

    tin, out, _ = harbour_tin
    results, path = tanmap
    got = read_dem(path)
    assert got["names"] == list(BAND_NAMES) and got["count"] == len(BAND_NAMES)
    assert got["units"][BAND_NAMES.index("position_bound_m")] == "metre"
    assert all(np.isnan(v) for v in got["nodata"])
    meta = got["metadata"]
    assert meta["TAN_WINDOW_M"] == "65" and "multibeam, 61 beams" in meta["TAN_SENSOR"]
    assert "sigma_m = U95 / 1.96" in meta["TAN_MAP_UNCERTAINTY"]
    assert got["size"] == (results["NX"], results["NY"])
    # the core's map of the TIN as the plugin reads it
    tri = QgsVectorLayer(uri("triangles", tin), "t", "ogr")
    ver = QgsVectorLayer(uri("vertices", tin), "v", "ogr")
    read = tin_layer.read_tin(tri, tri, ver, ver)
    sensor = Sensor("multibeam", 0.1, swath_width=60.0, beams=61, speed=2.0)
    want = tan_map(read.tin, 5.0, options=TanOptions(window=60.0, sensor=sensor))
    assert got["geotransform"] == want.grid.geotransform
    for name, array in zip(BAND_NAMES, got["arrays"]):
        np.testing.assert_array_equal(array, want.bands[name], err_msg=name)
    classes = got["arrays"][BAND_NAMES.index("suitability")]
    for code, name in enumerate(("NONE", "POOR", "FAIR", "GOOD")):
        assert results[f"CELLS_{name}"] == int((classes == code).sum())
    assert sum(results[f"CELLS_{n}"] for n in ("NONE", "POOR", "FAIR", "GOOD")) > 0
    assert json.loads(results["SUMMARY"])["window_cells"] == 13
    assert [p.name for p in out.iterdir() if p.name.startswith(".")] == []


@needs_qgis
@needs_cli
def test_tanmap_equals_the_command_line(harbour_tin, tanmap, tmp_path):
    tin, _, _ = harbour_tin
    _, path = tanmap
    theirs = tmp_path / "cli.tif"
    proc = run_cli(["tan", str(tin), "-o", str(theirs), "-q", *CLI_ARGS])
    assert proc.returncode == 0, proc.stderr
    ours, cli = read_dem(path), read_dem(theirs)
    for key in ("count", "size", "geotransform", "epsg", "names", "units", "types"):
        assert ours[key] == cli[key], key
    assert ours["metadata"] == {k: v for k, v in cli["metadata"].items() if k in ours["metadata"]}
    for a, b in zip(ours["arrays"], cli["arrays"]):
        np.testing.assert_array_equal(a.view(np.uint32), b.view(np.uint32))  # bit for bit
    # the stored band statistics (finite values only) too
    from osgeo import gdal

    mine, theirs = gdal.Open(str(path)), gdal.Open(str(theirs))
    for k in range(1, mine.RasterCount + 1):
        a, b = mine.GetRasterBand(k).GetMetadata(), theirs.GetRasterBand(k).GetMetadata()
        assert a.keys() == b.keys() and a["meaning"] == b["meaning"], k
        for key in ("STATISTICS_MINIMUM", "STATISTICS_MAXIMUM", "STATISTICS_VALID_PERCENT"):
            assert a[key] == b[key], (k, key)
        for key in ("STATISTICS_MEAN", "STATISTICS_STDDEV"):  # numpy 1.24 and 2.x sum apart
            assert float(a[key]) == pytest.approx(float(b[key]), rel=1e-12), (k, key)
        assert np.isfinite(float(a["STATISTICS_MAXIMUM"])), k


@needs_qgis
def test_tanmap_bad_input_is_one_line_and_no_file(harbour_tin, tmp_path):
    tin, _, _ = harbour_tin
    out = {"OUTPUT": str(tmp_path / "tan.tif")}
    good = {**tin_inputs(tin), **PARAMS}
    product_error("tanmap", {**good, "WINDOW": 0.0, **out}, tmp_path, "window must be")
    product_error("tanmap", {**good, "SENSOR_SIGMA": 0.0, **out}, tmp_path, "sigma must be")
    product_error("tanmap", {**good, "CLASS_GOOD": 9.0, **out}, tmp_path, "good <= fair")
    product_error("tanmap", {**good, "OUTPUT": str(tmp_path / "tan.png")}, tmp_path, ".tif")
    product_error("tanmap", {**good, "INPUT": uri("boundary"), **out}, tmp_path,
                  "polygon without Z")  # fmt: skip


@needs_qgis
@needs_qgis_process
def test_qgis_process_runs_tanmap(harbour_tin, tanmap, tmp_path):
    home = tmp_path / "home"
    home.mkdir()
    env = dict(
        os.environ, HOME=str(home), QGIS_PLUGINPATH=str(PLUGIN_ROOT), QT_QPA_PLATFORM="offscreen"
    )
    env["QGIS_CUSTOM_CONFIG_PATH"] = str(home / "profile")
    core_site = Path(importlib.util.find_spec("tin_refine").origin).parents[1]
    env["PYTHONPATH"] = os.pathsep.join([str(core_site), os.environ.get("PYTHONPATH", "")])
    enabled = qgis_process(["plugins", "enable", "tin_refine_qgis"], env)
    assert enabled.returncode == 0, enabled.stdout + enabled.stderr
    tin, _, _ = harbour_tin
    target = tmp_path / "tan.tif"
    args = [f"{k}={v}" for k, v in PARAMS.items()]
    proc = qgis_process(["--json", "run", "tin_refine:tanmap", "--",
                         f"INPUT={uri('triangles', tin)}", f"VERTICES={uri('vertices', tin)}",
                         *args, f"OUTPUT={target}"], env)  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    answer = json.loads(proc.stdout)
    assert answer["results"]["OUTPUT"] == str(target)
    ours, theirs = read_dem(tanmap[1]), read_dem(target)
    for a, b in zip(ours["arrays"], theirs["arrays"]):
        np.testing.assert_array_equal(a.view(np.uint32), b.view(np.uint32))
