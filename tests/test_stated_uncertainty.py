"""Soundings' own uncertainty where the input states it (a field or column named
``uncertainty``, ``tpu`` or ``souacc``, any case): read, carried per vertex through the
build, stored in the GeoPackage TIN's vertex layer, read back, and used by the DEM in
place of the S-44 allowance (the metadata counts both). Before, every vertex took the
allowance whatever the input said."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pyogrio")
pytest.importorskip("rasterio")

from tin_refine.cli import main
from tin_refine.io.read_tin import read_tin
from tin_refine.io.vector import read_points
from tin_refine.products.grid import UncertaintyModel, grid_surface


def soundings_csv(path: Path, header: str, n: int = 400) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(7)
    xy = rng.uniform(0, 200, (n, 2)) + [370_000.0, 4_250_000.0]
    depth = 5.0 + 0.02 * (xy[:, 0] - 370_000.0) + 0.1 * np.sin(xy[:, 1] / 7.0)
    tpu = np.round(rng.uniform(0.05, 0.15, n), 4)
    tpu[::10] = np.nan  # not stated for every tenth
    with open(path, "w") as f:
        f.write(header + "\n")
        for (x, y), d, u in zip(xy, depth, tpu):
            stated = "" if np.isnan(u) else repr(float(u))
            f.write(f"{float(x)!r},{float(y)!r},{float(d)!r},{stated}\n")
    path.with_suffix(".prj").write_text("EPSG:32618")
    return xy, tpu


@pytest.mark.parametrize("name", ["TPU", "uncertainty", "SouAcc"])
def test_a_stated_uncertainty_column_is_read(tmp_path, name):
    csv = tmp_path / "s.csv"
    _, tpu = soundings_csv(csv, f"x,y,depth,{name}")
    points = read_points(csv)
    np.testing.assert_array_equal(points.uncertainty, tpu)


def test_a_negative_uncertainty_is_refused_naming_the_line(tmp_path):
    csv = tmp_path / "s.csv"
    csv.write_text("x,y,depth,tpu\n0,0,5,0.1\n1,0,5,-0.2\n0,1,5,0.1\n")
    with pytest.raises(Exception, match=r"line 3.*tpu"):
        read_points(csv)


def test_a_point_layer_field_is_read(tmp_path):
    import shapely
    from pyogrio import raw

    gpkg = tmp_path / "s.gpkg"
    xy = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]]) + 370_000.0
    wkb = shapely.to_wkb(shapely.points(xy), flavor="iso")
    raw.write(str(gpkg), np.array(wkb, dtype=object),
              [np.array([5.0, 6.0, 7.0]), np.array([0.1, np.nan, 0.3])], ["depth", "SOUACC"],
              layer="soundings", driver="GPKG", geometry_type="Point", crs="EPSG:32618")  # fmt: skip
    points = read_points(f"{gpkg}:soundings")
    np.testing.assert_array_equal(points.uncertainty, [0.1, np.nan, 0.3])


def test_stated_uncertainty_goes_through_the_tin_into_the_dem(tmp_path):
    csv = tmp_path / "s.csv"
    xy, tpu = soundings_csv(csv, "x,y,depth,tpu")
    tin_path = tmp_path / "t.gpkg"
    assert main(["build", str(csv), "-o", str(tin_path), "-q"]) == 0
    tin = read_tin(tin_path)
    assert tin.uncertainty is not None
    # each sounding vertex carries its own, found by its coordinates
    at = {tuple(p): u for p, u in zip(xy.tolist(), tpu.tolist())}
    got = np.array([at[tuple(v)] for v in tin.vertices.tolist()])
    np.testing.assert_array_equal(tin.uncertainty, got)
    stated = int(np.isfinite(tpu).sum())
    grid = grid_surface(tin, 1.0, model=UncertaintyModel(order="2"))
    assert (grid.stated_vertices, grid.allowance_vertices) == (stated, len(tpu) - stated)
    assert f"{stated} vertices with the uncertainty their input states" in grid.describe_uncertainty()
    # the data part is the stated 0.05..0.15 m, not Order 2's allowance of >= 1 m
    assert np.nanmedian(grid.uncertainty) < 1.0
    dem = tmp_path / "d.tif"
    capture = tmp_path / "summary.json"
    assert main(["grid", str(tin_path), "-o", str(dem), "--cell", "1", "--s44-order", "2",
                 "--report", str(capture), "-q"]) == 0  # fmt: skip
    summary = json.loads(capture.read_text())["grid"]
    assert summary["vertices_with_stated_uncertainty"] == stated
    assert summary["vertices_with_s44_allowance"] == len(tpu) - stated
