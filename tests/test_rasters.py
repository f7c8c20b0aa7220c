"""Raster products read back: GeoTIFF/COG, BAG and GMT netCDF through GDAL (rasterio),
S-102 through h5py and GDAL's S102 driver; ``gmt grdinfo`` on the netCDF when GMT is
installed; ``tin-refine grid`` and ``build --dem`` end to end on the synthetic harbour."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

rasterio = pytest.importorskip("rasterio")
h5py = pytest.importorskip("h5py")

from test_grid import ORIGIN, surface

from tin_refine.errors import OutputError
from tin_refine.products.grid import FLAG_MEASURED, grid_surface
from tin_refine.products.rasters import std_path, write_grid

ROOT = Path(__file__).resolve().parents[1]
HARBOUR = ROOT / "sample_surveys" / "synthetic_harbour" / "harbour.gpkg"


@pytest.fixture(scope="module")
def grid():
    return grid_surface(surface(), 2.0)


def epsg_of(crs) -> int | None:
    """The horizontal EPSG code (BAG reports a compound CRS)."""
    pyproj = pytest.importorskip("pyproj")
    c = pyproj.CRS.from_user_input(crs.to_wkt())
    if c.is_compound:
        c = c.sub_crs_list[0]
    return c.to_epsg()


@pytest.mark.parametrize("fmt, name", [("tif", "g.tif"), ("cog", "g_cog.tif")])
def test_geotiff_reads_back(grid, tmp_path, fmt, name):
    out = tmp_path / name
    assert write_grid(grid, out, format=fmt) == [out]
    with rasterio.open(out) as src:
        assert src.count == 4 and src.dtypes == ("float32",) * 4
        assert epsg_of(src.crs) == 32618
        assert tuple(src.transform)[:6] == (2.0, 0.0, ORIGIN[0], 0.0, -2.0, ORIGIN[1] + 60.0)
        assert np.isnan(src.nodata)
        tags = src.tags()
        assert tags["AREA_OR_POINT"] == "Area"
        assert tags["Z_POSITIVE"] == "up" and tags["VERTICAL_DATUM"] == "MLLW"
        assert src.descriptions == (
            "elevation", "uncertainty", "flag", "interpolation_uncertainty"
        )  # fmt: skip
        layout = src.tags(ns="IMAGE_STRUCTURE").get("LAYOUT")
        assert (layout == "COG") == (fmt == "cog")
        elevation, uncertainty, flag, interpolation = src.read()
    np.testing.assert_array_equal(interpolation, grid.interpolation_uncertainty)
    np.testing.assert_array_equal(elevation, grid.elevation)  # positive up, bit for bit
    assert np.nanmax(elevation) < 0  # all under water in this surface
    np.testing.assert_array_equal(uncertainty, grid.uncertainty)
    np.testing.assert_array_equal(np.nan_to_num(flag, nan=0).astype(np.uint8), grid.flag)


def test_bag_reads_back(grid, tmp_path):
    out = tmp_path / "g.bag"
    write_grid(grid, out)
    with rasterio.open(out) as src:
        assert src.driver == "BAG" and src.count == 2
        assert epsg_of(src.crs) == 32618
        assert tuple(src.transform)[:6] == grid.geotransform[1:2] + (0.0,) + grid.geotransform[
            0:1
        ] + (0.0, -2.0, grid.y_top)
        assert src.nodata == 1_000_000.0
        assert src.descriptions == ("elevation", "uncertainty")
        elevation, uncertainty = src.read()
        xml = src.tags(ns="xml:BAG")["xml:BAG"]
    valid = grid.assessed
    np.testing.assert_array_equal(elevation[valid], grid.elevation[valid])  # positive up
    assert (elevation[~valid] == 1_000_000.0).all()
    np.testing.assert_array_equal(uncertainty[valid], grid.uncertainty[valid])
    assert "productUncert" in xml and "MLLW" in xml


def test_s102_reads_back(grid, tmp_path):
    out = tmp_path / "g.h5"
    write_grid(grid, out)
    with h5py.File(out, "r") as f:
        assert f.attrs["productSpecification"] == "INT.IHO.S-102.3.0.0"  # variable-length, as s100py
        assert f.attrs["horizontalCRS"] == 32618
        assert f.attrs["verticalDatum"] == 12  # MLLW
        assert f.attrs["verticalCS"] == 6498  # depth, positive down
        inst = f["BathymetryCoverage/BathymetryCoverage.01"]
        assert inst.attrs["gridOriginLongitude"] == grid.x0 + 1.0  # SW cell centre
        assert inst.attrs["gridOriginLatitude"] == grid.y_top - 60.0 + 1.0
        assert inst.attrs["gridSpacingLongitudinal"] == 2.0
        assert (inst.attrs["numPointsLongitudinal"], inst.attrs["numPointsLatitudinal"]) == (30, 30)
        values = inst["Group_001/values"][...]
        assert values.dtype.names == ("depth", "uncertainty")
        quality = f["QualityOfBathymetryCoverage/QualityOfBathymetryCoverage.01/Group_001/values"][
            ...
        ]
        table = f["QualityOfBathymetryCoverage/featureAttributeTable"][...]
    north_up = values[::-1]
    valid = grid.assessed
    np.testing.assert_array_equal(north_up["depth"][valid], -grid.elevation[valid])
    assert (north_up["depth"][valid] > 0).all()  # depth positive down
    assert (north_up["depth"][~valid] == 1_000_000.0).all()
    assert (north_up["uncertainty"][~valid] == 1_000_000.0).all()
    np.testing.assert_array_equal(quality[::-1], np.where(valid, grid.flag, 0))
    assert set(table["id"]) == {1, 2}
    # GDAL's own S-102 reader agrees on CRS, geotransform, fill value and sign.
    with rasterio.open(out) as src:
        assert src.driver == "S102"
        assert src.crs.to_epsg() == 32618
        assert tuple(src.transform)[:6] == (2.0, 0.0, grid.x0, 0.0, -2.0, grid.y_top)
        assert src.nodata == 1_000_000.0
        depth = src.read(1)
    np.testing.assert_array_equal(depth[valid], -grid.elevation[valid])


def test_s102_refuses_a_non_utm_crs_and_unknown_datum(grid, tmp_path):
    from dataclasses import replace

    with pytest.raises(OutputError, match="WGS 84 / UTM"):
        write_grid(replace(grid, crs="EPSG:26918"), tmp_path / "a.h5")
    with pytest.raises(OutputError, match="vertical datum"):
        write_grid(replace(grid, vertical_datum=None), tmp_path / "b.h5")
    assert not list(tmp_path.iterdir())


def test_netcdf_reads_back_with_std(grid, tmp_path):
    out = tmp_path / "g.nc"
    assert write_grid(grid, out) == [out, std_path(out)]
    for path, want in ((f"NETCDF:{out}:z", grid.elevation), (std_path(out), grid.std)):
        with rasterio.open(path) as src:
            assert epsg_of(src.crs) == 32618
            assert tuple(src.transform)[:6] == (2.0, 0.0, grid.x0, 0.0, -2.0, grid.y_top)
            z = src.read(1)
        np.testing.assert_array_equal(np.isnan(z), ~grid.valid)
        np.testing.assert_array_equal(z[grid.valid], want[grid.valid])


@pytest.mark.skipif(shutil.which("gmt") is None, reason="GMT not installed")
def test_gmt_grdinfo_reads_the_netcdf(grid, tmp_path):
    out = tmp_path / "g.nc"
    write_grid(grid, out)
    for path in (out, std_path(out)):
        text = subprocess.run(
            ["gmt", "grdinfo", "-C", str(path)],
            capture_output=True,
            text=True,
            check=True,
            cwd=tmp_path,
        ).stdout.split()
        # -C: file w e s n z0 z1 dx dy n_columns n_rows [reg] ...
        w, e, s, n = map(float, text[1:5])
        assert (w, e, s, n) == grid.bounds[0:1] + grid.bounds[2:3] + grid.bounds[1:2] + grid.bounds[
            3:4
        ]
        assert (int(float(text[9])), int(float(text[10]))) == (30, 30)
    info = subprocess.run(
        ["gmt", "grdinfo", str(out)], check=True, capture_output=True, text=True, cwd=tmp_path
    ).stdout
    assert "Pixel node registration" in info
    zmin = float(info.split("v_min:")[1].split()[0])
    assert zmin == pytest.approx(float(np.nanmin(grid.elevation)), abs=1e-4)  # positive up


def test_writers_are_atomic_and_refuse_to_overwrite(grid, tmp_path):
    out = tmp_path / "g.tif"
    write_grid(grid, out)
    with pytest.raises(OutputError, match="exists"):
        write_grid(grid, out)
    write_grid(grid, out, overwrite=True)
    with pytest.raises(OutputError, match="is an input"):
        write_grid(grid, out, overwrite=True, inputs=[out])
    with pytest.raises(OutputError, match="cannot tell the raster format"):
        write_grid(grid, tmp_path / "g.xyz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.tif"]


def test_template_gives_the_geometry(grid, tmp_path):
    template = tmp_path / "t.tif"
    write_grid(grid, template)
    again = grid_surface(surface(), template=template)
    assert again.geotransform == grid.geotransform and again.shape == grid.shape
    np.testing.assert_array_equal(again.elevation, grid.elevation)


# ----------------------------------------------------------------------------- the CLI


def harbour_build(out: Path, *extra: str) -> list[str]:
    h = str(HARBOUR)
    return [
        "build", f"{h}:soundings", "--breaklines", f"{h}:breaklines",
        "--breaklines-z-positive", "up", "--coastline", f"{h}:coastline",
        "--coastline", f"{h}:land", "--boundary", f"{h}:boundary",
        "--vertical-datum", "MLLW", "-o", str(out), "-q", *extra,
    ]  # fmt: skip


@pytest.fixture(scope="module")
def harbour_tin(tmp_path_factory):
    pytest.importorskip("pyogrio")
    pytest.importorskip("shapely")
    pytest.importorskip("pyproj")
    from tin_refine.cli import main

    out = tmp_path_factory.mktemp("harbour")
    tin = out / "tin.gpkg"
    assert main(harbour_build(tin, "--dem", str(out / "dem.tif"), "--cell", "5")) == 0
    return tin, out


def test_harbour_grid_matches_the_numpy_evaluation(harbour_tin):
    """The one-pass kernel's uncertainty and flag against the former numpy code."""
    from test_grid import assert_matches_reference

    from tin_refine.io.read_tin import read_tin
    from tin_refine.products.grid import UncertaintyModel

    tin = read_tin(harbour_tin[0])
    assert (tin.source == 0).any()
    for cell, model in ((25.0, UncertaintyModel()), (40.0, UncertaintyModel("special"))):
        assert_matches_reference(tin, grid_surface(tin, cell, model=model), model)


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-P", "-m", "tin_refine", *args],
        check=False,
        capture_output=True,
        text=True,
        cwd=ROOT,
    )


def test_build_dem_writes_the_grid(harbour_tin):
    _, out = harbour_tin
    with rasterio.open(out / "dem.tif") as src:
        assert epsg_of(src.crs) == 32618 and src.res == (5.0, 5.0)
        elevation = src.read(1, masked=True)
        flag = src.read(3, masked=True)
    assert -12.2 < elevation.min() < -11.9  # the 12 m channel, positive up
    assert elevation.max() <= 0.5
    assert (flag == FLAG_MEASURED).sum() > 0 and elevation.count() > 20_000


@pytest.mark.parametrize("name", ["g.tif", "g.bag", "g.h5", "g.nc"])
def test_cli_grid_each_format(harbour_tin, name):
    tin, out = harbour_tin
    target = out / name
    r = cli("grid", str(tin), "-o", str(target), "--cell", "5", "--json", "-q")
    assert r.returncode == 0, r.stderr
    assert target.exists()
    if name.endswith(".nc"):
        target = f"NETCDF:{target}:z"
    with rasterio.open(target) as src:
        assert epsg_of(src.crs) == 32618
        assert src.res == (5.0, 5.0)
    # same geometry and values as build --dem (same TIN, same cell)
    with rasterio.open(out / "dem.tif") as dem, rasterio.open(target) as src:
        assert dem.transform == src.transform
        a = dem.read(1)
        flag = dem.read(3)
        b = src.read(1, masked=True).filled(np.nan)
    sign = -1.0 if name.endswith(".h5") else 1.0  # S-102 holds depth
    # BAG and S-102 hold only cells with an uncertainty: not the extrapolated ones.
    dropped = name.endswith((".bag", ".h5")) & (flag == 3)
    np.testing.assert_array_equal(np.isnan(a) | dropped, np.isnan(b))
    np.testing.assert_array_equal(a[~np.isnan(b)], sign * b[~np.isnan(b)])


@pytest.mark.parametrize(
    "args, message",
    [
        (["missing.gpkg", "--cell", "5"], "missing.gpkg: no such file"),
        (["TIN", "--cell", "0"], "--cell must be a positive number"),
        (["TIN", "--cell", "abc"], "--cell must be a number"),
        (["TIN"], "--cell must be a number"),
    ],
)
def test_cli_grid_errors_are_one_line_and_write_nothing(harbour_tin, tmp_path, args, message):
    tin, _ = harbour_tin
    args = [
        str(tin) if a == "TIN" else str(tmp_path / a) if a.endswith(".gpkg") else a for a in args
    ]
    r = cli("grid", args[0], "-o", str(tmp_path / "out.tif"), *args[1:])
    assert r.returncode == 1
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("tin-refine: error:") and message in lines[0]
    assert not list(tmp_path.iterdir())


def test_cli_build_dem_needs_a_cell(tmp_path):
    pytest.importorskip("pyogrio")
    r = cli(*harbour_build(tmp_path / "t.gpkg", "--dem", str(tmp_path / "d.tif"), "--cell", "-1"))
    assert r.returncode == 1 and len(r.stderr.strip().splitlines()) == 1
    assert "--cell must be a positive number" in r.stderr
    assert not list(tmp_path.iterdir())


def test_s102_depth_at_the_datum_is_zero_not_minus_zero(grid, tmp_path):
    import dataclasses

    elevation = grid.elevation.copy()
    elevation[np.isfinite(elevation)] = 0.0  # a drying line at the datum
    out = tmp_path / "g.h5"
    write_grid(dataclasses.replace(grid, elevation=elevation), out)
    with h5py.File(out, "r") as f:
        depth = f["BathymetryCoverage/BathymetryCoverage.01/Group_001/values"][...]["depth"]
    at_datum = depth[depth != 1_000_000.0]
    assert at_datum.size and (at_datum == 0).all() and not np.signbit(at_datum).any()


def test_cli_grid_says_what_a_chart_office_will_ask_for(harbour_tin, tmp_path):
    """The S-102 name rule and the missing --metadata keys were in the JSON summary only."""
    tin, _ = harbour_tin
    r = cli("grid", str(tin), "-o", str(tmp_path / "g.h5"), "--cell", "5")
    assert r.returncode == 0, r.stderr
    warnings = [ln for ln in r.stderr.splitlines() if ln.startswith("tin-refine: warning:")]
    assert any("S-102 file names are 102" in w for w in warnings), r.stderr
    assert any("organisation" in w and "--metadata" in w for w in warnings), r.stderr
    r = cli("grid", str(tin), "-o", str(tmp_path / "102US00HARB.h5"), "--cell", "5", "-q")
    assert r.returncode == 0 and r.stderr == "", r.stderr
