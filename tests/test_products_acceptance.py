"""What a chart office's acceptance checker runs on the products of the bundled sample
(issue 16): one count of Steiner points everywhere, a bounded uncertainty, the real
validators (IOOS compliance-checker CF-1.8, hyo2.bag, GDAL's COG and GeoPackage validators
from Debian's python3-gdal), the vertical axis of the BAG, its metadata, the calibration on a real BAG."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pyogrio")
rasterio = pytest.importorskip("rasterio")

from tin_refine.cli import main
from tin_refine.products.grid import FLAG_EXTRAPOLATED, FLAG_LEGEND

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_surveys" / "noaa_us4md81m" / "cove_point.gpkg"
REAL = ROOT.parent / "shared" / "data" / "real"
SYS_PY = Path("/usr/bin/python3")


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    out = tmp_path_factory.mktemp("sample")
    s = str(SAMPLE)
    args = [
        "build", f"{s}:soundings", "--contours", f"{s}:contours", "--breaklines",
        f"{s}:channels", "--coastline", f"{s}:coastline", "--coastline", f"{s}:land",
        "-o", str(out / "tin.gpkg"), "--report", str(out / "tin.json"),
        "--report-html", str(out / "tin.html"), "-q",
    ]  # fmt: skip
    assert main(args) == 0
    return out


def test_one_count_of_steiner_points(sample):
    import json

    import pyogrio

    summary = json.loads((sample / "tin.json").read_text())
    _, _, _, fields = pyogrio.raw.read(
        str(sample / "tin.gpkg"), layer="vertices", read_geometry=False, columns=["source"]
    )
    in_layer = int((np.asarray(fields[0]) == "steiner").sum())
    # The engine adds 132 on this sample; one lies on a coastline wholly on land.
    assert summary["steiner_added"] == in_layer == 131
    assert summary["steiner_outside_domain"] == 1
    html = (sample / "tin.html").read_text()
    assert re.search(r"Steiner points added \(in the TIN\)</td><td>.*?>131<", html)
    # The README's caption is the one scripts/plot_sample.py writes from such a run.
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        from plot_sample import caption
    finally:
        sys.path.pop(0)
    assert caption(summary) in (ROOT / "README.md").read_text()


def test_readme_states_the_flag_legend_the_products_write():
    assert FLAG_LEGEND in " ".join((ROOT / "README.md").read_text().split())


def grid_sample(sample: Path, name: str, *extra: str) -> Path:
    out = sample / name
    code = main(["grid", str(sample / "tin.gpkg"), "-o", str(out), "--cell", "25", "-q",
                 "--overwrite", *extra])  # fmt: skip
    assert code == 0
    return out


def test_uncertainty_is_bounded_in_shallow_water(sample):
    out = grid_sample(sample, "dem.tif")
    with rasterio.open(out) as src:
        elevation, uncertainty, flag, interpolation = src.read()[:4]  # 5: contributor
    assessed = np.isfinite(uncertainty)
    assert assessed.sum() > 100_000
    # Was 344.7 m at 0.1-2.6 m depth, 7.9 % of the cells over 10 m.
    assert np.nanmax(uncertainty) < 50.0
    assert (uncertainty[assessed] > 10.0).mean() < 0.01
    shallow = assessed & (-elevation < 3.0)
    assert np.nanmax(uncertainty[shallow]) < 50.0
    # The total is never below its interpolation part; extrapolated cells have none.
    assert (uncertainty[assessed] >= interpolation[assessed] - 1e-5).all()
    assert not np.isfinite(uncertainty[flag == FLAG_EXTRAPOLATED]).any()


def test_geotiff_is_a_valid_cog_with_a_vertical_crs(sample):
    pyproj = pytest.importorskip("pyproj")
    out = grid_sample(sample, "cog.tif")
    with rasterio.open(out) as src:
        assert src.tags(ns="IMAGE_STRUCTURE").get("LAYOUT") == "COG"
        assert src.overviews(1)
        crs = pyproj.CRS.from_wkt(src.crs.to_wkt())
    assert crs.is_compound
    vertical = crs.sub_crs_list[1]
    assert vertical.axis_info[0].direction == "up" and "MLLW" in vertical.name
    validator = "osgeo_utils.samples.validate_cloud_optimized_geotiff"
    if (
        not SYS_PY.exists()
        or subprocess.run(
            [str(SYS_PY), "-c", f"import {validator}"], check=False, capture_output=True
        ).returncode
    ):
        pytest.skip("GDAL's COG validator (Debian's python3-gdal) is not installed")
    r = subprocess.run(
        [str(SYS_PY), "-m", validator, str(out)], check=False, capture_output=True, text=True
    )
    assert r.returncode == 0, r.stdout + r.stderr


def _debian_validator(module: str) -> None:
    """Skips unless Debian's python3-gdal has GDAL's validator ``module``."""
    if (
        not SYS_PY.exists()
        or subprocess.run([str(SYS_PY), "-c", f"import {module}"], check=False,
                          capture_output=True).returncode
    ):  # fmt: skip
        pytest.skip(f"GDAL's {module} (Debian's python3-gdal) is not installed")


def test_tin_and_contour_geopackages_pass_gdals_validator(sample):
    """The TIN's compound CRS (COMPD_CS in gpkg_spatial_ref_sys) and the contours, with
    GDAL's extra checks and its warnings taken as errors."""
    contours = sample / "contours.gpkg"
    assert main(["contours", str(sample / "tin.gpkg"), "-o", str(contours), "--interval", "5",
                 "-q", "--overwrite"]) == 0  # fmt: skip
    validator = "osgeo_utils.samples.validate_gpkg"
    _debian_validator(validator)
    for path in (sample / "tin.gpkg", contours):
        r = subprocess.run(
            [str(SYS_PY), "-m", validator, "--extra", "--warning-as-error", str(path)],
            check=False, capture_output=True, text=True,
        )  # fmt: skip
        assert r.returncode == 0, f"{path.name}: {r.stdout}{r.stderr}"


def test_netcdf_passes_the_cf_checker(sample):
    pytest.importorskip("compliance_checker")
    out = grid_sample(sample, "dem.nc")
    checker = shutil.which("compliance-checker") or str(
        Path(sys.executable).with_name("compliance-checker")
    )
    for path in (out, out.with_name("dem_std.nc")):
        r = subprocess.run(
            [checker, "--test", "cf:1.8", "--criteria", "strict", str(path)],
            check=False,
            capture_output=True,
            text=True,
        )
        assert r.returncode == 0 and "All tests passed!" in r.stdout, r.stdout[-3000:]


def test_gdal_reads_the_netcdf_vertical_crs_with_its_axis(sample):
    pyproj = pytest.importorskip("pyproj")
    out = grid_sample(sample, "dem.nc")
    # GDAL took the horizontal-only spatial_ref before crs_wkt: no vertical CRS.
    with rasterio.open(f'NETCDF:"{out}":z') as src:
        crs = pyproj.CRS.from_wkt(src.crs.to_wkt())
    assert crs.is_compound
    vertical = crs.sub_crs_list[1]
    assert vertical.axis_info[0].direction == "up" and "MLLW" in vertical.name


METADATA = """
title = "Cove Point test grid"
organisation = "Test Hydrographic Office"
individual = "A. Surveyor"
position = "Hydrographer"
licence = "CC-BY-4.0"
survey_ids = ["H12345", "US4MD81M"]
survey_start = 2019-06-03
survey_end = "2019-07-21"
"""


def hyo2_python() -> tuple[str, dict] | None:
    """A Python that imports hyo2.bag: this one, or Debian's with TIN_REFINE_HYO2_PATH
    (hyo2.bag needs GDAL's Python binding, which Debian has and PyPI builds from source)."""
    env = dict(os.environ)
    extra = os.environ.get("TIN_REFINE_HYO2_PATH")
    candidates = [sys.executable] + ([str(SYS_PY)] if SYS_PY.exists() else [])
    for py in candidates:
        if extra:
            env["PYTHONPATH"] = extra
        r = subprocess.run(
            [py, "-c", "import hyo2.bag.bag"], check=False, capture_output=True, env=env
        )
        if r.returncode == 0:
            return py, env
    return None


def test_bag_has_a_height_axis_metadata_and_passes_hyo2_bag(sample):
    pyproj = pytest.importorskip("pyproj")
    meta = sample / "meta.toml"
    meta.write_text(METADATA)
    out = grid_sample(sample, "dem.bag", "--metadata", str(meta))
    with rasterio.open(out) as src:
        crs = pyproj.CRS.from_wkt(src.crs.to_wkt())
        xml = src.tags(ns="xml:BAG")["xml:BAG"]
    # GDAL read the old axis-less VERT_CS as "MLLW depth", axis down.
    vertical = crs.sub_crs_list[1]
    assert vertical.axis_info[0].direction == "up", vertical
    for text in ("Test Hydrographic Office", "A. Surveyor", "CC-BY-4.0", "H12345",
                 "Cove Point test grid"):  # fmt: skip
        assert text in xml
    assert ">unknown<" not in xml
    assert "<gml:beginPosition>2019-06-03</gml:beginPosition>" in xml  # GDAL's template has none
    found = hyo2_python()
    if found is None:
        pytest.skip("hyo2.bag is not installed (see .ci/run)")
    py, env = found
    script = (
        "import sys; from hyo2.bag.bag import BAGFile; b = BAGFile(sys.argv[1]); "
        "ok = b.validate_metadata(); print(b.validation_info()); b.populate_metadata(); "
        "print('survey', b.meta.survey_start_date, b.meta.survey_end_date); "
        "ok = ok and not b.depth_has_uncertainty() and not b.uncertainty_has_depth(); "
        "ok = ok and b.has_tracking_list() and not b.uncertainty_greater_than(100.0); "
        "sys.exit(0 if ok else 1)"
    )
    r = subprocess.run(
        [py, "-c", script, str(out)], check=False, capture_output=True, text=True, env=env
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert "survey 2019-06-03T00:00:00Z 2019-07-21T00:00:00Z" in r.stdout, r.stdout


def test_geotiff_with_metadata_says_who_on_what_terms_and_when(sample):
    meta = sample / "meta_tif.toml"
    meta.write_text(METADATA)
    out = grid_sample(sample, "dem_meta.tif", "--metadata", str(meta))
    with rasterio.open(out) as src:
        tags = src.tags()
        assert src.tags(ns="IMAGE_STRUCTURE").get("LAYOUT") == "COG"
    # Before: --metadata went to BAG and S-102 only.
    assert tags["TIFFTAG_IMAGEDESCRIPTION"] == "Cove Point test grid"
    assert tags["TIFFTAG_ARTIST"] == "A. Surveyor, Test Hydrographic Office"
    assert tags["TIFFTAG_COPYRIGHT"] == "CC-BY-4.0"
    assert (tags["SURVEY_IDS"], tags["SURVEY_START"], tags["SURVEY_END"]) == (
        "H12345, US4MD81M", "2019-06-03", "2019-07-21")  # fmt: skip


def test_netcdf_with_metadata_passes_the_cf_checker_and_says_who_and_when(sample):
    pytest.importorskip("compliance_checker")
    meta = sample / "meta_nc.toml"
    meta.write_text(METADATA)
    out = grid_sample(sample, "dem_meta.nc", "--metadata", str(meta))
    with rasterio.open(f'NETCDF:"{out}":z') as src:
        tags = src.tags()
    # Before: institution "not given" whatever --metadata said; no licence, no dates.
    assert tags["NC_GLOBAL#institution"] == "Test Hydrographic Office"
    assert tags["NC_GLOBAL#license"] == "CC-BY-4.0"
    assert tags["NC_GLOBAL#creator_name"] == "A. Surveyor"
    assert (tags["NC_GLOBAL#time_coverage_start"], tags["NC_GLOBAL#time_coverage_end"]) == (
        "2019-06-03", "2019-07-21")  # fmt: skip
    assert tags["NC_GLOBAL#source_surveys"] == "H12345, US4MD81M"
    checker = shutil.which("compliance-checker") or str(
        Path(sys.executable).with_name("compliance-checker")
    )
    r = subprocess.run([checker, "--test", "cf:1.8", "--criteria", "strict", str(out)],
                       check=False, capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 0 and "All tests passed!" in r.stdout, r.stdout[-3000:]


def test_s102_layout(sample):
    h5py = pytest.importorskip("h5py")
    out = grid_sample(sample, "102US00COVEPT.h5", "--max-distance", "5000")
    with h5py.File(out, "r") as f:
        assert f.attrs["verticalDatum"].dtype == np.uint16
        names = f["BathymetryCoverage/axisNames"][...]
        assert [n.decode() if isinstance(n, bytes) else n for n in names] == [
            "Easting", "Northing"
        ]  # fmt: skip
        table = f["QualityOfBathymetryCoverage/featureAttributeTable"][...]
    assessment = dict(zip(table["id"], table["dataAssessment"]))
    assert assessment == {1: 1, 2: 3}  # interpolated cells are not surveyed


@pytest.mark.skipif(not REAL.exists(), reason="../shared/data/real is not beside the clone")
def test_interpolation_uncertainty_covers_95_percent_of_withheld_cells():
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        from uncertainty_calibration import SURVEYS, run_survey
    finally:
        sys.path.pop(0)
    pytest.importorskip("scipy")
    result = run_survey("F00788", SURVEYS["F00788"])
    assert 0.93 <= result["covered_95"] <= 0.97
    assert abs(result["rmse_ratio"] - 1.0) < 0.01
