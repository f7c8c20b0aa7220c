"""``tin-refine tan`` end to end on the synthetic harbour: a TIN GeoPackage and a planned
track in; the TAN map, track points, the vehicle's DEM, the class raster, the profile and
the report out, read back with GDAL (rasterio, pyogrio) and checked against the Python
API and ``tin-refine grid``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pyogrio = pytest.importorskip("pyogrio")
shapely = pytest.importorskip("shapely")
rasterio = pytest.importorskip("rasterio")
pytest.importorskip("pyproj")
pytest.importorskip("matplotlib")

from tin_refine.cli import main
from tin_refine.io.read_tin import read_tin
from tin_refine.products.tan import BAND_NAMES, CLASSES, Sensor, TanOptions, tan_map
from tin_refine.products.tan.track import TrackOptions, track_bound

ROOT = Path(__file__).resolve().parents[1]
HARBOUR = ROOT / "sample_surveys" / "synthetic_harbour" / "harbour.gpkg"
ROUTE = [(370090.0, 4250150.0), (370810.0, 4250230.0), (370720.0, 4250650.0)]


def write_track(path: Path, lines, crs: str = "EPSG:32618") -> None:
    wkb = np.array([shapely.to_wkb(shapely.LineString(line)) for line in lines], dtype=object)
    pyogrio.raw.write(str(path), wkb, [np.arange(len(lines))], ["id"], layer="route",
                      driver="GPKG", geometry_type="LineString", crs=crs)  # fmt: skip


@pytest.fixture(scope="module")
def harbour(tmp_path_factory):
    out = tmp_path_factory.mktemp("tan")
    tin = out / "harbour_tin.gpkg"
    h = str(HARBOUR)
    code = main([
        "build", f"{h}:soundings", "--breaklines", f"{h}:breaklines", "--breaklines-z-positive",
        "up", "--coastline", f"{h}:coastline", "--coastline", f"{h}:land", "--boundary",
        f"{h}:boundary", "-o", str(tin), "-q",
    ])  # fmt: skip
    assert code == 0
    track = out / "route.gpkg"
    write_track(track, [ROUTE])
    return tin, track, out


SENSOR_ARGS = ["--sensor", "multibeam", "--swath-width", "60", "--beams", "61", "--speed", "2"]


@pytest.fixture(scope="module")
def tan_run(harbour):
    tin, track, out = harbour
    report = out / "tan.json"
    args = [
        "tan", str(tin), "-o", str(out / "tan.tif"), "-o", str(out / "points.gpkg"),
        "--track", str(track), "--cell", "5", "--window", "60", *SENSOR_ARGS,
        "--spacing", "25", "--profile", str(out / "profile.png"),
        "--vehicle-map", str(out / "vehicle.nc"), "--suitability", str(out / "classes.tif"),
        "--report-html", str(out / "tan.html"), "--report", str(report), "-q",
    ]  # fmt: skip
    assert main(args) == 0
    return out, json.loads(report.read_text())


def options() -> TanOptions:
    return TanOptions(window=60.0, sensor=Sensor("multibeam", 0.1, swath_width=60.0, beams=61,
                                                 speed=2.0))  # fmt: skip


def test_tan_map_bands_are_named_and_equal_to_the_api(harbour, tan_run):
    tin, _, _ = harbour
    out, summary = tan_run
    want = tan_map(read_tin(tin), 5.0, options=options())
    with rasterio.open(out / "tan.tif") as src:
        assert src.descriptions == BAND_NAMES
        assert src.count == len(BAND_NAMES)
        assert src.units[BAND_NAMES.index("position_bound_m")] == "metre"
        assert np.isnan(src.nodata)
        assert tuple(src.transform)[:6] == (5.0, 0.0, want.grid.x0, 0.0, -5.0, want.grid.y_top)
        assert src.tags()["TAN_WINDOW_M"] == "65"
        assert "sigma_m = U95 / 1.96" in src.tags()["TAN_MAP_UNCERTAINTY"]
        assert src.tags(ns="IMAGE_STRUCTURE")["COMPRESSION"] == "ZSTD"
        assert src.block_shapes[0] == (512, 512) or src.height < 512
        for k, name in enumerate(BAND_NAMES, start=1):
            np.testing.assert_array_equal(src.read(k), want.bands[name], err_msg=name)
    counts = summary["map"]["class_cells"]
    assert set(counts) == set(CLASSES)
    assert sum(counts.values()) == summary["map"]["cells_with_bound"] > 0


def test_tan_map_lies_on_the_grid_of_tin_refine_grid(harbour, tan_run):
    tin, _, out = harbour
    dem = out / "dem.tif"
    assert main(["grid", str(tin), "-o", str(dem), "--cell", "5", "-q"]) == 0
    with rasterio.open(dem) as a, rasterio.open(out / "tan.tif") as b:
        assert a.transform == b.transform and a.shape == b.shape and a.crs == b.crs
        elevation = a.read(1)
        slope = b.read(BAND_NAMES.index("slope_deg") + 1)
        sigma = b.read(BAND_NAMES.index("map_sigma_m") + 1)
        np.testing.assert_array_equal(np.isnan(elevation), np.isnan(slope))
        np.testing.assert_allclose(sigma, a.read(2) / 1.959963984540054, rtol=1e-6)


def test_track_points_and_profile(harbour, tan_run):
    tin, _, _ = harbour
    out, summary = tan_run
    meta, _, wkb, fields = pyogrio.raw.read(str(out / "points.gpkg"), layer="tan_track")
    cols = dict(zip(meta["fields"], fields))
    xy = shapely.get_coordinates(shapely.from_wkb(wkb))
    assert {"bound_m", "since_good_fix_m", "class", "fix_bound_m", "distance_m"} <= set(cols)
    assert set(cols["class"]) <= set(CLASSES)
    d = cols["distance_m"]
    assert d[0] == 0 and np.all(np.diff(d)[:-1] == 25.0)
    length = sum(np.hypot(*np.subtract(b, a)) for a, b in zip(ROUTE, ROUTE[1:]))
    assert length - 2.0 < d[-1] <= length  # the last ping, 2 m apart
    np.testing.assert_allclose(xy[0], ROUTE[0])
    assert np.all(cols["bound_m"] <= cols["dead_reckoning_m"] + 1e-9)
    want = track_bound(tan_map(read_tin(tin), 5.0, options=options()).terrain, np.array(ROUTE),
                       TrackOptions(spacing=25.0, window=60.0, sensor=options().sensor))  # fmt: skip
    np.testing.assert_allclose(cols["bound_m"], want.points["bound_m"])
    assert summary["tracks"][0]["final_bound_m"] == pytest.approx(want.figures["final_bound_m"])
    png = (out / "profile.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    page = (out / "tan.html").read_text()
    assert page.count("data:image/png;base64,") == 2  # the class map and the profile
    assert "Planned tracks" in page and "final bound m" in page


def test_vehicle_map_and_class_raster(harbour, tan_run):
    out, _ = tan_run
    grid_out = out / "vehicle_cli.nc"
    tin, _, _ = harbour
    assert main(["grid", str(tin), "-o", str(grid_out), "--cell", "5", "-q"]) == 0
    # the grid writer's file: several variables, the elevation is z
    with rasterio.open(f"NETCDF:{out / 'vehicle.nc'}:z") as a, \
            rasterio.open(f"NETCDF:{grid_out}:z") as b:  # fmt: skip
        np.testing.assert_array_equal(a.read(1), b.read(1))
    assert (out / "vehicle_std.nc").exists()
    with rasterio.open(out / "classes.tif") as src, rasterio.open(out / "tan.tif") as tan:
        codes = src.read(1)
        band = tan.read(BAND_NAMES.index("suitability") + 1)
        assert src.dtypes[0] == "uint8" and src.nodata == 255
        np.testing.assert_array_equal(codes, np.where(np.isnan(band), 255, band).astype(np.uint8))
        assert src.colormap(1)[3][:3] == (26, 152, 80)
        assert src.tags(1)["CLASS_3"] == "good"


def test_the_vehicles_std_grid_is_the_sigma_m_the_bound_used(tan_run):
    """The filter on board loads the 1-sigma grid the map's bound was computed with."""
    out, _ = tan_run
    with rasterio.open(out / "vehicle_std.nc") as std, rasterio.open(out / "tan.tif") as tan:
        assert std.transform == tan.transform and std.shape == tan.shape
        sigma = tan.read(BAND_NAMES.index("map_sigma_m") + 1)
        loaded = std.read(1, masked=True).filled(np.nan)
        np.testing.assert_array_equal(np.isnan(loaded), np.isnan(sigma))
        np.testing.assert_allclose(loaded, sigma, rtol=1e-6)


def test_vehicle_map_as_cog_carries_elevation_and_uncertainty(harbour, tmp_path):
    tin, _, _ = harbour
    out = tmp_path / "vehicle.tif"
    assert main(["tan", str(tin), "-o", str(tmp_path / "m.tif"), "--vehicle-map", str(out),
                 "--cell", "10", "-q"]) == 0  # fmt: skip
    want = tan_map(read_tin(tin), 10.0)
    with rasterio.open(out) as src, rasterio.open(tmp_path / "m.tif") as tan:
        assert src.descriptions[:2] == ("elevation", "uncertainty")
        assert src.tags(ns="IMAGE_STRUCTURE")["LAYOUT"] == "COG"
        assert src.transform == tan.transform and src.shape == tan.shape
        elevation = src.read(1, masked=True).filled(np.nan)
        u95 = src.read(2, masked=True).filled(np.nan)
        sigma = tan.read(BAND_NAMES.index("map_sigma_m") + 1)
    np.testing.assert_allclose(elevation, want.grid.elevation, rtol=1e-6)
    np.testing.assert_allclose(u95 / 1.959963984540054, sigma, rtol=1e-6)


def test_suitability_as_netcdf_holds_the_classes(harbour, tmp_path):
    tin, _, _ = harbour
    classes = tmp_path / "classes.nc"
    assert main(["tan", str(tin), "-o", str(tmp_path / "m.tif"), "--suitability",
                 str(classes), "--cell", "10", "-q"]) == 0  # fmt: skip
    with rasterio.open(classes) as src, rasterio.open(tmp_path / "m.tif") as tan:
        assert src.transform == tan.transform and src.shape == tan.shape
        codes = src.read(1, masked=True).filled(np.nan)
        band = tan.read(BAND_NAMES.index("suitability") + 1)
    np.testing.assert_array_equal(np.isnan(codes), np.isnan(band))
    np.testing.assert_array_equal(codes[~np.isnan(band)], band[~np.isnan(band)])
    assert set(np.unique(band[~np.isnan(band)])) <= {0.0, 1.0, 2.0, 3.0}


def test_default_cell_is_the_sensors_resolution(harbour, tmp_path):
    tin, _, _ = harbour
    report = tmp_path / "r.json"
    assert main(["tan", str(tin), "-o", str(tmp_path / "m.tif"), "--speed", "5",
                 "--report", str(report), "-q"]) == 0  # fmt: skip
    summary = json.loads(report.read_text())
    assert summary["cell"] == summary["sensor_resolution_m"] == 5.0


def test_errors_are_one_line_and_leave_nothing(harbour, tmp_path, capsys):
    tin, track, _ = harbour
    target = tmp_path / "m.tif"
    cases = [
        (["-o", str(tmp_path / "p.gpkg")], "need --track"),
        (["-o", str(target), "--track", str(track)], "needs an output .gpkg"),
        (["-o", str(tmp_path / "m.png")], "takes a .tif"),
        (["-o", str(target), "--sensor-sigma", "0"], "sigma must be"),
        (["-o", str(target), "--classes", "5", "2", "1"], "good <= fair <= poor"),
        (["-o", str(target), "--vehicle-map", str(tmp_path / "v.bag")], "--vehicle-map"),
        (["-o", str(target), "-o", str(target)], "two outputs"),
        (["-o", str(tin), "--track", str(track)], "is an input"),
        (["-o", str(target), "--profile", str(tmp_path / "p.png")], "--profile needs --track"),
    ]
    for extra, message in cases:
        assert main(["tan", str(tin), "--cell", "10", "-q", *extra]) == 1, extra
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1, (extra, err)
    assert list(tmp_path.iterdir()) == []
    target.write_bytes(b"keep")
    assert main(["tan", str(tin), "--cell", "10", "-q", "-o", str(target)]) == 1
    assert "exists" in capsys.readouterr().err and target.read_bytes() == b"keep"


def test_a_track_in_another_crs_is_reprojected(harbour, tmp_path):
    import pyproj

    tin, _, _ = harbour
    to_geo = pyproj.Transformer.from_crs(32618, 4326, always_xy=True)
    lonlat = [to_geo.transform(x, y) for x, y in ROUTE]
    track = tmp_path / "route_wgs84.gpkg"
    write_track(track, [lonlat], crs="EPSG:4326")
    points = tmp_path / "p.gpkg"
    assert main(["tan", str(tin), "--track", str(track), "-o", str(points), "--cell", "5",
                 "-q"]) == 0  # fmt: skip
    _, _, wkb, _ = pyogrio.raw.read(str(points), layer="tan_track")
    xy = shapely.get_coordinates(shapely.from_wkb(wkb))
    np.testing.assert_allclose(xy[0], ROUTE[0], atol=1e-6)


def test_a_geographic_tin_is_refused(tmp_path, capsys):
    from tin_refine.io.writers import write_tin

    tin = read_tin_like_geographic()
    path = tmp_path / "geo.gpkg"
    write_tin(tin, path)
    assert main(["tan", str(path), "-o", str(tmp_path / "m.tif"), "--cell", "1", "-q"]) == 1
    assert "projected CRS" in capsys.readouterr().err


def read_tin_like_geographic():
    import tin_refine
    from tin_refine.survey import SurfaceTin

    xy = np.array([[-76.0, 38.0], [-75.99, 38.0], [-75.99, 38.01], [-76.0, 38.01]])
    tri = tin_refine.delaunay(xy).triangles
    return SurfaceTin(xy, -np.full(4, 10.0), np.zeros(4, dtype=np.uint8), tri,
                      np.empty((0, 2), dtype=np.int64), np.empty(0, dtype=np.uint8),
                      "EPSG:4326")  # fmt: skip


def test_infinite_bounds_leave_the_stored_statistics_finite(tmp_path):
    """A flat half has no fix (+inf bounds); the band statistics GDAL and QGIS stretch by
    are those of the finite values."""
    import tin_refine
    from tin_refine.io.writers import write_tin
    from tin_refine.survey import SurfaceTin

    x = np.arange(61) * 10.0
    xx, yy = np.meshgrid(x, x)
    xy = np.column_stack([xx.ravel(), yy.ravel()]) + [370_000.0, 4_250_000.0]
    depth = 40.0 + np.where(
        xx.ravel() < 300, 0.0, 3.0 * np.sin(xx.ravel() / 25) * np.cos(yy.ravel() / 30)
    )
    tin = SurfaceTin(xy, -depth, np.zeros(len(xy), dtype=np.uint8), tin_refine.delaunay(xy).triangles,
                     np.empty((0, 2), dtype=np.int64), np.empty(0, dtype=np.uint8), "EPSG:32618")  # fmt: skip
    write_tin(tin, tmp_path / "tin.gpkg")
    out = tmp_path / "tan.tif"
    assert main(["tan", str(tmp_path / "tin.gpkg"), "-o", str(out), "--cell", "5", "--window",
                 "50", "-q"]) == 0  # fmt: skip
    k = BAND_NAMES.index("position_bound_m") + 1
    with rasterio.open(out) as src:
        bound = src.read(k)
        tags = src.tags(k)
    assert np.isposinf(bound).sum() > 1000 and np.isfinite(bound).sum() > 1000
    assert float(tags["STATISTICS_MAXIMUM"]) == np.max(bound[np.isfinite(bound)])
    assert float(tags["STATISTICS_MINIMUM"]) == np.min(bound[np.isfinite(bound)])
