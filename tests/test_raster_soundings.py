"""A BAG or GeoTIFF given as soundings: every valid cell is a sounding at its centre, its
own uncertainty is the raster's uncertainty band (a BAG's 1-sigma types scaled to 95 %),
the CRS is the horizontal part and the vertical datum the vertical part's name. Before,
``tin-refine build survey.bag`` failed (GDAL has no vector layer in a BAG)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

rasterio = pytest.importorskip("rasterio")
pytest.importorskip("pyogrio")
pytest.importorskip("pyproj")

from rasterio.transform import Affine

from tin_refine.cli import main
from tin_refine.errors import SurveyError
from tin_refine.io.raster_points import _is_std_dev
from tin_refine.io.read_tin import read_tin
from tin_refine.io.vector import read_points

ROOT = Path(__file__).resolve().parents[1]
F00788 = ROOT.parent / "shared" / "data" / "real" / "noaa-s100py-f00788-bluetopo"

NAVD88_COMPOUND = "EPSG:26918+5703"  # NAD83 / UTM 18N + NAVD88 height


def _geotiff(path: Path, descriptions: tuple[str, ...], crs: str = NAVD88_COMPOUND) -> tuple:
    elevation = -(3.0 + np.arange(20, dtype=np.float32).reshape(4, 5))
    elevation[1, 2] = -9999.0  # no-data cell
    elevation[3, 0] = np.nan  # no-data too
    uncertainty = np.full((4, 5), 0.25, np.float32)
    uncertainty[0, 4] = -9999.0  # an elevation without a stated uncertainty
    bands = [elevation, uncertainty][: len(descriptions)]
    with rasterio.open(path, "w", driver="GTiff", width=5, height=4, count=len(bands),
                       dtype="float32", nodata=-9999.0, crs=crs,
                       transform=Affine(10.0, 0.0, 370_000.0, 0.0, -10.0, 4_250_040.0)) as dst:  # fmt: skip
        for i, (band, name) in enumerate(zip(bands, descriptions), start=1):
            dst.write(band, i)
            dst.set_band_description(i, name)
    return elevation, uncertainty


def test_each_valid_cell_is_a_sounding_at_its_centre_with_its_uncertainty(tmp_path):
    path = tmp_path / "survey.tif"
    elevation, _ = _geotiff(path, ("elevation", "uncertainty"))
    points = read_points(path)
    assert len(points) == 18  # 20 cells, two no-data
    # cell (row 0, col 0) has its centre half a cell in from the corner
    np.testing.assert_allclose(points.xy[0], [370_005.0, 4_250_035.0])
    np.testing.assert_array_equal(points.z[:3], elevation[0, :3])  # positive up, as stated
    assert 7 not in points.fid.tolist() and 15 not in points.fid.tolist()  # the no-data cells
    assert points.crs == "EPSG:26918"
    assert points.vertical_datum is not None and "88" in points.vertical_datum
    u = points.uncertainty
    assert u is not None and np.isnan(u[points.fid == 4]).all()
    assert (u[points.fid != 4] == np.float32(0.25)).all()


def test_a_depth_band_is_negated_and_a_band_without_a_sign_is_refused(tmp_path):
    depth = tmp_path / "depth.tif"
    elevation, _ = _geotiff(depth, ("depth",))
    assert read_points(depth).z[0] == -elevation[0, 0]
    unknown = tmp_path / "unknown.tif"
    _geotiff(unknown, ("",))
    with pytest.raises(SurveyError, match=r"unknown\.tif: band 1 .*--z-positive"):
        read_points(unknown)
    assert read_points(unknown, z_positive="up").z[0] == elevation[0, 0]


def test_a_file_that_is_no_raster_is_one_line_naming_it(tmp_path):
    bad = tmp_path / "notes.tif"
    bad.write_text("not a raster\n")
    with pytest.raises(SurveyError, match=r"notes\.tif: cannot open as a raster") as caught:
        read_points(bad)
    assert "\n" not in str(caught.value)


def test_a_bag_standard_deviation_is_scaled_to_95_percent():
    code = ('<bag:verticalUncertaintyType><bag:BAG_VertUncertCode codeList="x#BAG_VertUncertCode"'
            ' codeListValue="rawStdDev">rawStdDev</bag:BAG_VertUncertCode></bag:verticalUncertaintyType>')  # fmt: skip
    assert _is_std_dev(code)
    assert _is_std_dev("<verticalUncertaintyType>Raw Std Dev</verticalUncertaintyType>")
    assert not _is_std_dev("<verticalUncertaintyType>Product Uncert</verticalUncertaintyType>")
    assert not _is_std_dev(code.replace("rawStdDev", "unknown"))


@pytest.mark.skipif(not F00788.exists(), reason="../shared/data/real is not beside the clone")
def test_a_real_bag_builds_a_tin_whose_vertices_carry_its_uncertainty(tmp_path):
    bag = F00788 / "F00788_SR_8m.bag"
    points = read_points(bag)
    assert len(points) == 6537  # the valid cells the data README counts
    assert points.crs == "EPSG:26910"
    assert points.uncertainty is not None
    assert 0.05 < np.nanmin(points.uncertainty) and np.nanmax(points.uncertainty) < 2.0
    tin_path = tmp_path / "t.gpkg"
    assert main(["build", str(bag), "-o", str(tin_path), "-q"]) == 0
    tin = read_tin(tin_path)
    at = {tuple(p): u for p, u in zip(points.xy.tolist(), points.uncertainty.tolist())}
    carried = np.array([at[tuple(v)] for v in tin.vertices.tolist()])
    np.testing.assert_array_equal(tin.uncertainty, carried)


@pytest.mark.skipif(not F00788.exists(), reason="../shared/data/real is not beside the clone")
def test_a_bluetopo_tile_keeps_its_vertical_datum():
    points = read_points(F00788 / "BlueTopo_BC25M26L_20221102b.tiff")
    assert points.crs == "EPSG:26915" and points.vertical_datum == "navd88"
    assert points.uncertainty is not None and np.isfinite(points.uncertainty).all()


def test_an_unnamed_crs_gets_its_epsg_code_only_when_it_is_that_crs():
    """A BAG's WKT names its UTM CRS "unnamed" (NAVO JD211): it was kept as WKT."""
    import pyproj

    from tin_refine.io.layers import crs_string

    unnamed = pyproj.CRS.from_epsg(32602).to_wkt().replace("WGS 84 / UTM zone 2N", "unnamed")
    assert crs_string(unnamed) == "EPSG:32602"
    shifted = unnamed.replace("-171", "-170")  # another central meridian: no EPSG code
    assert crs_string(shifted).startswith('PROJCRS["unnamed"')
