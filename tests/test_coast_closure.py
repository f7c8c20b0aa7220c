"""Coastlines clipped to an extent (issue 15): an open coastline whose end lies on or near
the data's extent is closed against it, so land stays land; an end well inside is reported.

A real shoreline (a cut of NOAA ENC US4MD81M's COALNE, ``tests/data/noaa_coalne_cut``)
clipped to a longitude/latitude box that cuts it 20 times, soundings on a grid in water
only, built in UTM: no triangle's centroid may lie on the cell's land (LNDARE). A synthetic
fjord whose coastline leaves through all four sides, an island wholly inside, and an end
left well inside the data.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tin_refine.pipeline import BuildOptions, build_tin
from tin_refine.survey import Lines, Points, Survey

CUT = Path(__file__).resolve().parent / "data" / "noaa_coalne_cut" / "coast_cut.gpkg"
UTM = "EPSG:32618"


def lines_of(parts: list[np.ndarray], kind: str = "coastline", crs: str = UTM) -> Lines:
    xy = np.concatenate(parts)
    offsets = np.cumsum([0] + [len(p) for p in parts])
    return Lines(xy, np.full(len(xy), np.nan), offsets, np.arange(len(parts)), kind, kind, crs)


def soundings(xy: np.ndarray, crs: str = UTM) -> Points:
    depth = 2.0 + 0.01 * (xy[:, 0] - xy[:, 0].min())
    return Points(np.ascontiguousarray(xy), -depth, np.arange(len(xy)), "soundings", crs)


def centroids(tin) -> np.ndarray:
    return tin.vertices[tin.triangles].mean(axis=1)


# --- a real shoreline clipped to a box -----------------------------------------------------


def test_real_noaa_shoreline_clipped_to_a_box_leaves_no_land():
    pytest.importorskip("pyogrio")
    shapely = pytest.importorskip("shapely")
    pyproj = pytest.importorskip("pyproj")
    from tin_refine.io import crs as crs_io
    from tin_refine.io import vector

    coast = vector.read_lines(f"{CUT}:coastline", "coastline")
    import pyogrio.raw

    land_area = shapely.union_all(shapely.from_wkb(pyogrio.raw.read(str(CUT), layer="land")[2]))
    # "gridded topobathy cells in water only": a lon/lat grid over the box, edges included
    west, east = coast.xy[:, 0].min(), coast.xy[:, 0].max()
    lon, lat = np.meshgrid(np.linspace(-76.50, -76.47, 121), np.linspace(38.90, 38.93, 121))
    grid = np.column_stack([lon.ravel(), lat.ravel()])
    wet = ~shapely.intersects_xy(shapely.buffer(land_area, 2e-5), grid[:, 0], grid[:, 1])
    points = Points(grid[wet], -np.full(wet.sum(), 3.0), np.arange(wet.sum()), "grid",
                    "EPSG:4326")  # fmt: skip
    assert coast.n_parts >= 10 and len(coast.xy) > 300
    assert west <= -76.4999 and east >= -76.4701  # the coastline reaches the box's edges

    survey = crs_io.to_working_crs([points], [coast], crs=UTM)
    tin = build_tin(survey)
    to_lonlat = pyproj.Transformer.from_crs(UTM, "EPSG:4326", always_xy=True)
    c = centroids(tin)
    clon, clat = to_lonlat.transform(c[:, 0], c[:, 1])
    on_land = shapely.intersects_xy(shapely.buffer(land_area, -1e-6), clon, clat)
    assert int(on_land.sum()) == 0, f"{int(on_land.sum())} triangles on land"
    assert tin.report["coastline_ends_closed"] == 20
    assert tin.report["coastline_open_ends"] == []
    # every sounding of the water grid survives: the closures cut off no water
    assert tin.report["soundings_outside_domain"] == 0


# --- synthetic: a fjord leaving through all four sides, an island -----------------------------


def _fjord(inset: float, island: bool = True):
    """Land: a cross of four arms, each reaching one side of a 1 km square, with wiggly
    shores; water in the four corners (soundings every 10 m, the square's edges included);
    the four shorelines each run from one side to the next, clipped ``inset`` m inside the
    square; an island (a closed coastline ring) in the south-west water."""
    g = np.arange(0.0, 1001.0, 10.0)
    x, y = (a.ravel() for a in np.meshgrid(g, g))
    dx, dy = np.abs(x - 500), np.abs(y - 500)
    wet = (dx > 120) & (dy > 120)
    if island:
        wet &= np.hypot(x - 200, y - 200) > 50
    t = np.linspace(0.0, 1.0, 41)
    parts = []
    for sx, sy in ((1, 1), (-1, 1), (1, -1), (-1, -1)):
        a = np.column_stack([t * 400, 400 + 15 * np.sin(t * 9)])
        b = np.column_stack([400 + 15 * np.sin(t * 7), 400 - t * 400])
        xy = np.vstack([a, b[1:]])
        xy = np.column_stack([500 + sx * (xy[:, 0] - 500), 500 + sy * (xy[:, 1] - 500)])
        inside = ((xy >= inset) & (xy <= 1000 - inset)).all(axis=1)
        parts.append(xy[inside])
    if island:
        angle = np.linspace(0.0, 2 * np.pi, 60)
        ring = np.column_stack([200 + 40 * np.cos(angle), 200 + 40 * np.sin(angle)])
        ring[-1] = ring[0]
        parts.append(ring)
    return soundings(np.column_stack([x[wet], y[wet]])), lines_of(parts)


def _on_land(c: np.ndarray) -> np.ndarray:
    dx, dy = np.abs(c[:, 0] - 500), np.abs(c[:, 1] - 500)
    cross = (dx < 100 - 16) | (dy < 100 - 16)  # inside every wiggle of the shore
    return cross | (np.hypot(c[:, 0] - 200, c[:, 1] - 200) < 39)


@pytest.mark.parametrize("inset", [0.0, 0.5, 2.0, 12.0])
def test_fjord_through_all_four_sides_keeps_no_land(inset: float):
    points, coast = _fjord(inset)
    tin = build_tin(Survey([points], [coast], crs=UTM))
    assert int(_on_land(centroids(tin)).sum()) == 0
    assert tin.report["coastline_ends_closed"] == 8  # two ends on each of four shorelines
    assert tin.report["coastline_open_ends"] == []
    assert tin.report["soundings_outside_domain"] == 0
    # the water corners are all there: the TIN reaches each corner of the square
    for corner in ((0, 0), (1000, 0), (0, 1000), (1000, 1000)):
        assert np.min(np.hypot(*(tin.vertices - corner).T)) < 1e-9


def test_fjord_inside_a_boundary_is_closed_along_the_boundary():
    points, coast = _fjord(2.0)
    limit = np.array([[-5.0, -5.0], [1005.0, -5.0], [1005.0, 1005.0], [-5.0, 1005.0], [-5.0, -5.0]])
    boundary = lines_of([limit], "boundary")
    tin = build_tin(Survey([points], [coast, boundary], crs=UTM))
    assert int(_on_land(centroids(tin)).sum()) == 0
    assert tin.report["coastline_ends_closed"] == 8
    assert "(boundary) closed along it" in " ".join(tin.report["notes"])


def test_island_wholly_inside_is_land_and_its_water_stays():
    points, coast = _fjord(0.0)
    tin = build_tin(Survey([points], [coast], crs=UTM))
    c = centroids(tin)
    assert not (np.hypot(c[:, 0] - 200, c[:, 1] - 200) < 39).any()
    ring_water = (np.hypot(c[:, 0] - 200, c[:, 1] - 200) > 42) & (
        np.hypot(c[:, 0] - 200, c[:, 1] - 200) < 60
    )
    assert ring_water.sum() > 20  # water all round the island is kept


def test_land_polygons_keep_meaning_land_when_clipped():
    """Land given as polygons clipped to the square (closed rings along the cut): the
    closure leaves them alone; their inside is land."""
    points, _ = _fjord(0.0, island=False)
    arm = np.array([[400, 0], [600, 0], [600, 1000], [400, 1000], [400, 0]], dtype=float)
    arm2 = np.array([[0, 400], [1000, 400], [1000, 600], [0, 600], [0, 400]], dtype=float)
    tin = build_tin(Survey([points], [lines_of([arm, arm2], "land")], crs=UTM))
    c = centroids(tin)
    assert not ((np.abs(c[:, 0] - 500) < 99) | (np.abs(c[:, 1] - 500) < 99)).any()
    assert tin.report["coastline_ends_closed"] == 0


def test_an_end_well_inside_is_warned_once_with_its_place_and_area():
    """A shoreline that stops in the middle of the water: no extent to close it against.
    The build keeps the region as water and says where, once, with the area."""
    points, coast = _fjord(0.0, island=False)
    # cut the south-west shoreline short, 150 m before it reaches the south side
    parts = [coast.part(p) for p in range(coast.n_parts)]
    parts[0] = parts[0][parts[0][:, 1] > 150.0]
    tin = build_tin(Survey([points], [lines_of(parts)], crs=UTM))
    ends = tin.report["coastline_open_ends"]
    assert len(ends) == 1
    end = ends[0]
    assert end["distance_to_extent"] > 100.0
    assert 380 < end["x"] < 420 and 150 < end["y"] < 165
    assert end["ambiguous_area"] > 0.0
    warnings = tin.report["warnings"]
    assert len(warnings) == 1 and f"({end['x']:.2f}, {end['y']:.2f})" in warnings[0]
    assert "m² around it is taken as water" in warnings[0]
    assert tin.report["coastline_ends_closed"] == 7


def test_closure_is_deterministic_and_adds_coastline_vertices():
    points, coast = _fjord(2.0)
    a = build_tin(Survey([points], [coast], crs=UTM), BuildOptions(coast_z=0.5))
    b = build_tin(Survey([points], [coast], crs=UTM), BuildOptions(coast_z=0.5))
    np.testing.assert_array_equal(a.vertices, b.vertices)
    np.testing.assert_array_equal(a.triangles, b.triangles)
    outside = (a.vertices < 0).any(axis=1) | (a.vertices > 1000).any(axis=1)
    # the closing vertices just past the square's edge are coastline at the coast's Z
    assert outside.sum() >= 1
    assert set(a.source[outside]) == {2}  # coastline
    np.testing.assert_array_equal(a.z[outside], 0.5)
