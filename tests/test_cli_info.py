"""``tin-refine info`` on the files tin-refine writes: rasters (bands with their
descriptions, CRS with its vertical part, nodata, statistics) and TIN/mesh files (counts
by source and kind, Z range, CRS). It used to refuse every one of them but the
GeoPackage."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tin_refine.cli import main

pytest.importorskip("rasterio")
pytest.importorskip("pyproj")

ROOT = Path(__file__).resolve().parents[1]
SOUNDINGS = f"{ROOT / 'sample_surveys' / 'synthetic_harbour' / 'harbour.gpkg'}:soundings"


@pytest.fixture(scope="module")
def products(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("info")
    tin = out / "t.gpkg"
    assert main(["build", SOUNDINGS, "-o", str(tin), "-o", str(out / "t.xml"), "-o",
                 str(out / "t.2dm"), "--vertical-datum", "MLLW", "-q"]) == 0  # fmt: skip
    files = {"gpkg": tin, "xml": out / "t.xml", "2dm": out / "t.2dm"}
    for name in ("g.tif", "g.bag", "102US00INFO.h5", "g.nc"):
        assert main(["grid", str(tin), "-o", str(out / name), "--cell", "4", "-q"]) == 0
        files[name.rsplit(".", 1)[1]] = out / name
    return files


def info(path: Path, capsys) -> dict:
    capsys.readouterr()
    assert main(["info", str(path), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_info_describes_the_geotiff_bands_crs_and_statistics(products, capsys):
    import rasterio

    got = info(products["tif"], capsys)
    assert got["kind"] == "raster" and got["driver"] == "GTiff"
    names = [b["description"] for b in got["bands"]]
    # the built TIN knows its vertices' inputs: the contributor band follows the four
    assert names == ["elevation", "uncertainty", "flag", "interpolation_uncertainty",
                     "contributor"]  # fmt: skip
    assert got["crs"]["horizontal"]["epsg"] == 32618
    vertical = got["crs"]["vertical"]
    assert vertical["datum"] == "Mean Lower Low Water" and vertical["axis"].endswith("up")
    with rasterio.open(products["tif"]) as src:
        elevation = src.read(1)
    valid = elevation[np.isfinite(elevation)]
    band = got["bands"][0]
    assert band["valid"] == valid.size and np.isnan(band["nodata"])
    assert band["min"] == pytest.approx(float(valid.min())) and band["unit"] == "metre"
    capsys.readouterr()
    assert main(["info", str(products["tif"])]) == 0
    text = capsys.readouterr().out
    assert "band 4 interpolation_uncertainty" in text and "band 5 contributor" in text
    assert "vertical MLLW height" in text


@pytest.mark.parametrize(("key", "driver", "first"), [("bag", "BAG", "elevation"),
                                                       ("h5", "S102", "depth")])  # fmt: skip
def test_info_describes_bag_and_s102(products, capsys, key, driver, first):
    got = info(products[key], capsys)
    assert got["driver"] == driver and got["bands"][0]["description"] == first
    assert got["bands"][0]["valid"] > 0 and got["crs"]["horizontal"]["epsg"] == 32618
    if key == "bag":  # GDAL reads the BAG's vertical CRS, axis up
        assert got["crs"]["vertical"]["axis"].endswith("up")


def test_info_describes_each_netcdf_variable(products, capsys):
    got = info(products["nc"], capsys)
    assert set(got["variables"]) == {"z", "uncertainty", "interpolation_uncertainty", "flag"}
    assert got["variables"]["z"]["bands"][0]["valid"] > 0


def test_info_counts_the_tin_and_meshes(products, capsys):
    gpkg = info(products["gpkg"], capsys)
    tin = gpkg["tin"]
    vertices = next(layer for layer in gpkg["layers"] if layer["name"] == "vertices")
    assert tin["vertices"] == vertices["features"] == sum(tin["vertices_by_source"].values())
    assert tin["vertices_by_source"]["sounding"] > 0
    xml = info(products["xml"], capsys)
    (surface,) = xml["surfaces"]
    assert (surface["points"], surface["faces"]) == (tin["vertices"], tin["triangles"])
    assert xml["crs"]["horizontal"]["epsg"] == 32618 and xml["vertical_datum"] == "MLLW"
    mesh = info(products["2dm"], capsys)
    assert (mesh["nodes"], mesh["triangles"]) == (tin["vertices"], tin["triangles"])
    assert mesh["crs"]["horizontal"]["epsg"] == 32618  # from the sidecars
    assert mesh["z_range"]["max"] == pytest.approx(surface["z_range"]["max"])


def test_info_names_a_file_that_is_no_raster(tmp_path, capsys):
    bad = tmp_path / "x.tif"
    bad.write_text("not a raster")
    assert main(["info", str(bad)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"tin-refine: error: {bad}:") and len(err.splitlines()) == 1
