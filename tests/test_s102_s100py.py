"""Our S-102 against the reference layout: a file s100py (the IHO S-100 reference
library, 2.0.1) writes for the same grid must have the same groups, datasets and
attribute types, and s100py must read ours back. The few differences kept on purpose are
listed in ``tin_refine/products/rasters.py`` and allowed here by name, each with why.

s100py imports GDAL's Python binding at module level, which PyPI has only as a source
build: it runs in a Python that has both (this one, or Debian's python3 with python3-gdal
and s100py on ``TIN_REFINE_S100PY_PATH``, as CI installs it); skipped elsewhere.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

h5py = pytest.importorskip("h5py")
pytest.importorskip("pyproj")

from tin_refine.products.grid import FLAG_INTERPOLATED, FLAG_MEASURED, Grid
from tin_refine.products.metadata import ProductMetadata
from tin_refine.products.rasters import write_s102
from tin_refine.products.s100_metadata import discovery_path

SYS_PY = Path("/usr/bin/python3")

#: Differences kept on purpose (see the S-102 notes of tin_refine/products/rasters.py).
ALLOWED = {
    ("/", "issueTime"),  # optional; we state it
    ("QualityOfBathymetryCoverage/featureAttributeTable", None),  # S-102 3.0 requires it
}

REFERENCE = r"""
import json, sys
import numpy as np
from s100py.s102.v3_0 import api
spec = json.loads(sys.argv[1])
depth = np.array(spec["depth"], np.float32)
unc = np.array(spec["uncertainty"], np.float32)
quality = np.array(spec["quality"], np.uint32)
meta = {"origin": tuple(spec["origin"]), "res": (spec["cell"], spec["cell"]),
        "horizontalCRS": spec["epsg"], "verticalDatum": spec["datum"],
        "metadataFile": spec["metadata"], "geographicIdentifier": spec["place"]}
f = api.S102File.create_s102(spec["reference"])
f.load_arrays_with_metadata(depth, unc, meta, nodata_value=1000000.0, quality_grid=quality)
f.close()
ours = api.S102File(spec["ours"], "r")
values = ours.root.bathymetry_coverage.bathymetry_coverage[0].bathymetry_group[0].values
print(json.dumps({"depth": np.asarray(values.depth).tolist(),
                  "crs": int(ours.root.horizontal_crs)}))
"""


def _s100py_python() -> tuple[str, dict] | None:
    env = dict(os.environ)
    extra = os.environ.get("TIN_REFINE_S100PY_PATH")
    for py in [sys.executable] + ([str(SYS_PY)] if SYS_PY.exists() else []):
        if extra:
            env["PYTHONPATH"] = extra
        probe = [py, "-c", "import s100py.s102.v3_0.api"]
        if subprocess.run(probe, check=False, capture_output=True, env=env).returncode == 0:
            return py, env
    return None


def _grid() -> Grid:
    ny, nx = 6, 7
    elevation = -(5.0 + np.arange(ny * nx, dtype=np.float32).reshape(ny, nx) / 10)
    flag = np.full((ny, nx), FLAG_INTERPOLATED, np.uint8)
    flag[::2, ::3] = FLAG_MEASURED
    return Grid(elevation=elevation.astype(np.float32),
                uncertainty=np.full((ny, nx), 0.4, np.float32), flag=flag,
                x0=370_000.0, y_top=4_250_060.0, cell=10.0, crs="EPSG:32618",
                vertical_datum="MLLW")  # fmt: skip


def _structure(path: Path) -> dict[str, dict]:
    """Every object's kind (group, or dataset dtype) and its attributes' types."""

    def kind(value) -> str:
        dtype = getattr(value, "dtype", None)
        if dtype is None:
            return "str" if isinstance(value, str) else type(value).__name__
        if h5py.check_string_dtype(dtype) is not None:
            return "vlen str" if h5py.check_string_dtype(dtype).length is None else "fixed str"
        return str(dtype)

    out: dict[str, dict] = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            what = "group" if isinstance(obj, h5py.Group) else f"dataset {obj.dtype}"
            out[name] = {"kind": what, "attrs": {k: kind(v) for k, v in obj.attrs.items()}}
        out["/"] = {"kind": "group", "attrs": {k: kind(v) for k, v in f.attrs.items()}}
        f.visititems(visit)
    return out


def test_our_s102_has_the_layout_s100py_writes_and_s100py_reads_it(tmp_path):
    found = _s100py_python()
    if found is None:
        pytest.skip("no Python here imports s100py (it needs GDAL's Python binding)")
    py, env = found
    grid = _grid()
    ours = tmp_path / "102US00TEST.h5"
    write_s102(grid, ours, metadata=ProductMetadata(geographic_identifier="Test Cove"))
    valid = grid.assessed[::-1]
    spec = {
        "depth": np.where(valid, -grid.elevation[::-1], 1e6).tolist(),
        "uncertainty": np.where(valid, grid.uncertainty[::-1], 1e6).tolist(),
        "quality": grid.flag[::-1].astype(int).tolist(),
        "origin": [grid.x0 + grid.cell / 2, grid.y_top - grid.ny * grid.cell + grid.cell / 2],
        "cell": grid.cell, "epsg": 32618, "datum": 12, "metadata": "MD_102US00TEST.XML",
        "place": "Test Cove", "reference": str(tmp_path / "reference.h5"), "ours": str(ours),
    }  # fmt: skip
    run = subprocess.run([py, "-c", REFERENCE, json.dumps(spec)], check=False,
                         capture_output=True, text=True, env=env, timeout=300)  # fmt: skip
    assert run.returncode == 0, run.stderr[-2000:]
    read_back = json.loads(run.stdout.strip().splitlines()[-1])
    np.testing.assert_allclose(read_back["depth"], spec["depth"], rtol=1e-6)
    assert read_back["crs"] == 32618
    a, b = _structure(ours), _structure(tmp_path / "reference.h5")
    differences = []
    for name in sorted(set(a) | set(b)):
        if name not in a or name not in b:
            if (name, None) not in ALLOWED:
                differences.append((name, "only in ours" if name in a else "only in s100py's"))
            continue
        if a[name]["kind"] != b[name]["kind"]:
            differences.append((name, a[name]["kind"], b[name]["kind"]))
        for key in sorted(set(a[name]["attrs"]) | set(b[name]["attrs"])):
            x, y = a[name]["attrs"].get(key), b[name]["attrs"].get(key)
            if x != y and (name, key) not in ALLOWED:
                differences.append((name, key, x, y))
    assert differences == []
    # the same values where the two should agree
    with h5py.File(ours) as f, h5py.File(tmp_path / "reference.h5") as g:
        for name in ("Group_F/BathymetryCoverage", "Group_F/QualityOfBathymetryCoverage",
                     "BathymetryCoverage/axisNames", "BathymetryCoverage/BathymetryCoverage.01/extent"):  # fmt: skip
            assert f[name][()].tolist() == g[name][()].tolist(), name
        for key in ("westBoundLongitude", "eastBoundLongitude", "southBoundLatitude",
                    "northBoundLatitude", "gridOriginLongitude", "gridOriginLatitude"):  # fmt: skip
            inst = "BathymetryCoverage/BathymetryCoverage.01"
            assert f[inst].attrs[key] == g[inst].attrs[key], key
        assert f["BathymetryCoverage"].attrs["sequencingRule.scanDirection"] == \
            g["BathymetryCoverage"].attrs["sequencingRule.scanDirection"]  # fmt: skip


def test_the_discovery_metadata_is_beside_the_file_named_per_s100(tmp_path):
    ours = tmp_path / "102US00COVE.h5"
    meta = ProductMetadata(organisation="Example Office", licence="CC-BY-4.0",
                           survey_ids=("H13000",), geographic_identifier="Test Cove",
                           survey_start="2019-06-03", survey_end="2019-07-21")  # fmt: skip
    write_s102(_grid(), ours, metadata=meta)
    md = discovery_path(ours)
    assert md.name == "MD_102US00COVE.XML" and md.exists()
    with h5py.File(ours) as f:
        assert f.attrs["metadata"] == md.name and f.attrs["geographicIdentifier"] == "Test Cove"
    root = ET.parse(md).getroot()
    ns = {"mdb": "http://standards.iso.org/iso/19115/-3/mdb/2.0",
          "gco": "http://standards.iso.org/iso/19115/-3/gco/1.0",
          "gex": "http://standards.iso.org/iso/19115/-3/gex/1.0"}  # fmt: skip
    assert root.tag == f"{{{ns['mdb']}}}MD_Metadata"
    text = ET.tostring(root, encoding="unicode")
    for wanted in ("Example Office", "CC-BY-4.0", "H13000", "32618", "MLLW", "Test Cove",
                   "interpolation_uncertainty"):  # fmt: skip
        assert wanted in text, wanted
    west = float(root.find(".//gex:westBoundLongitude/gco:Decimal", ns).text)
    assert -76.6 < west < -76.4
    ns["gml"] = "http://www.opengis.net/gml/3.2"
    period = root.find(".//gex:EX_Extent/gex:temporalElement//gml:TimePeriod", ns)
    assert period is not None
    assert [e.text for e in period] == ["2019-06-03", "2019-07-21"]
