"""Terrain-aided navigation products, numpy only (``tin_refine.products.tan``): gradients
from the TIN's planes, the window sums against brute force, the Fisher information and
its bounds against independent computations, classes on flat and ridged terrain, nodata,
and the track recursion against the per-cell map and dead reckoning."""

from __future__ import annotations

import math

import numpy as np
import pytest

import tin_refine
from tin_refine import kernels
from tin_refine.errors import InputError
from tin_refine.products.grid import Z95, grid_surface
from tin_refine.products.tan import BAND_NAMES, Sensor, TanOptions, Thresholds, map_sigma, tan_map
from tin_refine.products.tan.information import (
    CLASS_FAIR,
    CLASS_GOOD,
    CLASS_NONE,
    CLASS_POOR,
    bounds,
    classify,
)
from tin_refine.products.tan.roughness import relief, roughness
from tin_refine.products.tan.sensors import fix_footprints, nice_ceiling
from tin_refine.products.tan.terrain import terrain_of, triangle_gradients
from tin_refine.products.tan.track import TrackOptions, track_bound
from tin_refine.products.tan.windows import CellPattern, pattern_sum
from tin_refine.survey import VERTEX_SOURCES, SurfaceTin

ORIGIN = np.array([370_000.0, 4_250_000.0])


def surface(fn, n: int = 81, h: float = 10.0, holes=None) -> SurfaceTin:
    """The Delaunay TIN of an n × n lattice (spacing h, jittered) with depth ``fn(x, y)``
    (x, y relative to the origin); ``holes``: (x0, y0, x1, y1) boxes whose triangles are
    dropped."""
    rng = np.random.default_rng(7)
    i, j = np.meshgrid(np.arange(n), np.arange(n))
    local = h * np.column_stack([i.ravel(), j.ravel()]).astype(float)
    local[:, :] += rng.uniform(-0.2 * h, 0.2 * h, local.shape) * (local > 0) * (local < h * (n - 1))
    tri = tin_refine.delaunay(ORIGIN + local).triangles
    if holes:
        centroid = local[tri].mean(axis=1)
        for x0, y0, x1, y1 in holes:
            inside = (centroid[:, 0] > x0) & (centroid[:, 0] < x1)
            inside &= (centroid[:, 1] > y0) & (centroid[:, 1] < y1)
            tri = tri[~inside]
    depth = fn(local[:, 0], local[:, 1])
    return SurfaceTin(
        vertices=ORIGIN + local,
        z=-depth,
        source=np.full(len(local), VERTEX_SOURCES.index("sounding"), dtype=np.uint8),
        triangles=tri,
        constraint_edges=np.empty((0, 2), dtype=np.int64),
        constraint_kind=np.empty(0, dtype=np.uint8),
        crs="EPSG:32618",
    )


def hills(x, y):
    return 60.0 + 6.0 * np.sin(x / 70.0) * np.cos(y / 90.0) + 3.0 * np.cos((x + 2 * y) / 45.0)


MULTIBEAM = Sensor("multibeam", 0.1, swath_width=60.0, beams=31, speed=2.0, ping_rate=1.0)


# --- gradients and the map's uncertainty ---------------------------------------------------


def test_triangle_gradients_are_the_planes_of_depth():
    rng = np.random.default_rng(1)
    v = ORIGIN + rng.uniform(0, 100, (50, 2))
    tri = tin_refine.delaunay(v).triangles
    z = 3.0 + 0.02 * (v[:, 0] - ORIGIN[0]) - 0.05 * (v[:, 1] - ORIGIN[1])  # elevation plane
    g = triangle_gradients(v, tri, z)
    np.testing.assert_allclose(g, np.tile([-0.02, 0.05], (len(tri), 1)), atol=1e-12)
    # any triangle: the plane through its corners, solved independently
    z = rng.normal(size=len(v))
    for t in tri[:10]:
        a = np.column_stack([v[t] - v[t[0]], np.ones(3)])
        coef = np.linalg.solve(a, -z[t])
        np.testing.assert_allclose(triangle_gradients(v, t[None], z)[0], coef[:2], rtol=1e-9)
    flat = np.array([[0, 1, 2]])
    assert np.isnan(
        triangle_gradients(np.array([[0.0, 0], [1, 1], [2, 2]]), flat, np.zeros(3))
    ).all()


def test_cell_gradients_follow_the_owner_triangle():
    tin = surface(hills)
    grid = grid_surface(tin, 7.0)
    t = terrain_of(tin, grid)
    x, y = grid.cell_centres()
    qx, qy = np.meshgrid(x, y)
    q = np.column_stack([qx.ravel(), qy.ravel()])
    _, owner = kernels.interpolate(tin.vertices, tin.triangles, tin.z, q)
    planes = triangle_gradients(tin.vertices, tin.triangles, tin.z)
    inside = (owner >= 0).reshape(grid.shape) & grid.valid
    got = np.column_stack([t.gradient_east[inside], t.gradient_north[inside]])
    # the kernels agree on the owner except at centres on a shared edge; there both planes
    # are the TIN's and the difference is bounded by the relief
    same = np.isclose(got, planes[owner.reshape(grid.shape)[inside]]).all(axis=1)
    assert same.mean() > 0.99
    assert np.isnan(t.gradient_east[~grid.valid]).all()


def test_the_dems_own_owner_band_gives_the_same_terrain():
    tin = surface(hills)
    plain = grid_surface(tin, 7.0)
    kept = grid_surface(tin, 7.0, triangles=True)
    assert plain.triangle is None and kept.triangle.dtype == np.int32
    np.testing.assert_array_equal(kept.elevation, plain.elevation)
    second = kernels.grid_tin(tin.vertices, tin.triangles, tin.z, np.zeros(tin.n_vertices, bool),
                              plain.x0, plain.y_top, plain.cell, plain.nx, plain.ny,
                              bands=("triangle",))["triangle"]  # fmt: skip
    np.testing.assert_array_equal(kept.triangle, second)
    a, b = terrain_of(tin, plain), terrain_of(tin, kept)
    np.testing.assert_array_equal(a.gradient_east, b.gradient_east)
    np.testing.assert_array_equal(a.gradient_north, b.gradient_north)


def test_map_sigma_is_the_95_percent_band_over_1_96():
    tin = surface(hills, n=21)
    grid = grid_surface(tin, 10.0)
    np.testing.assert_allclose(map_sigma(grid), grid.uncertainty / Z95, rtol=1e-7)
    assert math.isclose(Z95, 1.959963984540054)


# --- window sums ------------------------------------------------------------------------------


def brute_sum(a, p):
    ny, nx = a.shape
    out = np.full(a.shape, np.nan)
    for j in range(ny):
        for i in range(nx):
            jj, ii = j + p.dj, i + p.di
            if (jj < 0).any() or (jj >= ny).any() or (ii < 0).any() or (ii >= nx).any():
                continue
            out[j, i] = a[jj, ii].sum()
    return out


@pytest.mark.parametrize(
    ("sensor", "heading", "cell"),
    [
        (MULTIBEAM, 0.0, 5.0),
        (MULTIBEAM, 33.0, 5.0),
        (Sensor("dvl", 0.1, altitude=8.0), 120.0, 2.0),
        (Sensor("single", 0.1), 77.0, 2.0),
        (Sensor("multibeam", 0.1, swath_width=20.0, beams=9), 270.0, 3.0),
    ],
)
def test_pattern_sum_equals_brute_force(sensor, heading, cell):
    rng = np.random.default_rng(3)
    a = rng.normal(size=(45, 52))
    offsets, steps = fix_footprints(sensor, 30.0, heading, cell)
    p = CellPattern.from_footprints(offsets, steps, cell)
    got, want = pattern_sum(a, p), brute_sum(a, p)
    assert np.array_equal(np.isnan(got), np.isnan(want))
    np.testing.assert_allclose(got[~np.isnan(got)], want[~np.isnan(want)], atol=1e-12)


def test_pattern_sum_of_zeros_is_exactly_zero_next_to_large_values():
    a = np.zeros((60, 60))
    a[:20] = 1234.5678
    a[45:, 50:] = 1e9 * np.random.default_rng(0).random((15, 10))
    out = pattern_sum(a, CellPattern.square(4))
    assert (out[25:40, 5:40] == 0.0).all()


def test_a_multibeam_fix_as_wide_as_its_window_reads_the_square():
    sensor = Sensor("multibeam", 0.1, swath_width=100.0, beams=128)
    offsets, steps = fix_footprints(sensor, 100.0, 0.0, 5.0)
    p = CellPattern.from_footprints(offsets, steps, 5.0)
    sq = CellPattern.square(10)
    assert sorted(zip(p.dj, p.di)) == sorted(zip(sq.dj, sq.di))
    assert p.footprints == 67 * 128


def test_a_cell_seen_by_the_fore_and_aft_dvl_beams_is_one_measurement():
    sensor = Sensor("dvl", 0.1, altitude=10.0, beam_angle=30.0, speed=1.0, ping_rate=1.0)
    offsets, steps = fix_footprints(sensor, 40.0, 0.0, 1.0)
    p = CellPattern.from_footprints(offsets, steps, 1.0)
    cells = {
        (int(a), int(b))
        for a, b in zip(np.floor(offsets[:, 1] + 0.5), np.floor(offsets[:, 0] + 0.5))
    }
    assert p.cells == len(cells) < len(offsets)  # each cell once, though hit twice
    assert p.count.min() >= 1 and p.count.max() <= 2  # footprints of one step only


def test_shared_map_error_gives_the_weight_of_one_measurement():
    """n depths of one cell, errors σ_s apart and σ_m in common, same gradient: their
    Fisher information gᵀΣ⁻¹g is g²/(σ_s²/n + σ_m²)."""
    from tin_refine.products.tan.information import measurement_weight

    for n, s_s, s_m in ((1, 0.1, 0.3), (7, 0.2, 0.05), (40, 0.1, 0.7)):
        cov = s_s**2 * np.eye(n) + s_m**2 * np.ones((n, n))
        exact = np.ones(n) @ np.linalg.solve(cov, np.ones(n))
        assert math.isclose(exact, float(measurement_weight(s_s, np.array(s_m), n)), rel_tol=1e-10)


# --- bounds and classes -----------------------------------------------------------------------


def test_bounds_against_eigen_decomposition():
    rng = np.random.default_rng(5)
    a = rng.normal(size=(500, 2, 2))
    j = a @ a.transpose(0, 2, 1) + 1e-3 * np.eye(2)
    b = bounds(j[:, 0, 0], j[:, 0, 1], j[:, 1, 1])
    lam, vec = np.linalg.eigh(j)
    np.testing.assert_allclose(b.position, np.sqrt(np.trace(np.linalg.inv(j), axis1=1, axis2=2)))
    np.testing.assert_allclose(b.worst, 1 / np.sqrt(lam[:, 0]))
    np.testing.assert_allclose(b.best, 1 / np.sqrt(lam[:, 1]))
    minor = vec[:, :, 0]  # (east, north) of the smallest eigenvalue
    azimuth = np.degrees(np.arctan2(minor[:, 0], minor[:, 1])) % 180
    diff = (b.azimuth - azimuth + 90) % 180 - 90
    assert np.abs(diff).max() < 1e-9
    assert ((b.azimuth >= 0) & (b.azimuth < 180)).all()


def test_bounds_of_no_and_one_axis_information():
    b = bounds(np.array([0.0, 4.0, 0.0, 2.0]), np.zeros(4), np.array([0.0, 0.0, 9.0, 2.0]))
    assert np.isinf(b.position[:3]).all() and np.isinf(b.worst[:3]).all()
    assert b.azimuth[1] == 0.0  # known east-west: the worst axis runs north
    assert b.azimuth[2] == 90.0
    assert np.isnan(b.azimuth[0]) and np.isnan(b.azimuth[3])  # no axis, or all alike
    assert math.isclose(b.position[3], 1.0) and math.isclose(b.best[1], 0.5)
    assert np.isinf(b.best[0])


def test_classify_by_bound_and_relief():
    t = Thresholds(good=1, fair=2, poor=3, min_relief=0.5)
    got = classify(np.array([0.5, 1.5, 2.5, 3.5, np.inf, np.nan, 0.5]), t,
                   np.array([1, 1, 1, 1, 1, 1, 0.4]))  # fmt: skip
    assert got[:5].tolist() == [CLASS_GOOD, CLASS_FAIR, CLASS_POOR, CLASS_NONE, CLASS_NONE]
    assert np.isnan(got[5]) and got[6] == CLASS_NONE
    with pytest.raises(InputError):
        Thresholds(good=3, fair=2, poor=1)


def test_fisher_bands_are_the_sum_over_the_fix(tmp_path):
    tin = surface(hills)
    options = TanOptions(window=40.0, heading=30.0, sensor=MULTIBEAM)
    m = tan_map(tin, 5.0, options=options)
    t = m.terrain
    offsets, steps = fix_footprints(MULTIBEAM, 40.0, 30.0, 5.0)
    p = CellPattern.from_footprints(offsets, steps, 5.0)
    for j, i in ((60, 70), (100, 40), (85, 100)):
        jj, ii = j + p.dj, i + p.di
        g = np.column_stack([t.gradient_east[jj, ii], t.gradient_north[jj, ii]])
        w = 1 / (0.1**2 / p.mean_count + t.sigma_m[jj, ii] ** 2)
        want = (g * w[:, None]).T @ g
        got = [m.bands[k][j, i] for k in ("fisher_ee", "fisher_en", "fisher_nn")]
        np.testing.assert_allclose(got, [want[0, 0], want[0, 1], want[1, 1]], rtol=1e-5)
        inv = np.linalg.inv(want)
        assert math.isclose(
            m.bands["position_bound_m"][j, i], math.sqrt(np.trace(inv)), rel_tol=1e-5
        )
        assert math.isclose(m.bands["worst_axis_m"][j, i], math.sqrt(np.linalg.eigvalsh(inv)[1]),
                            rel_tol=1e-5)  # fmt: skip
    assert list(m.bands) == list(BAND_NAMES)
    assert all(b.dtype == np.float32 and b.shape == m.grid.shape for b in m.bands.values())


def test_flat_seabed_has_no_information_and_class_none():
    m = tan_map(surface(lambda x, y: np.full_like(x, 40.0)), 5.0,
                options=TanOptions(window=50.0, sensor=MULTIBEAM))  # fmt: skip
    has = ~np.isnan(m.bands["fisher_ee"])
    assert has.sum() > 10_000
    for k in ("fisher_ee", "fisher_en", "fisher_nn", "roughness_m", "relief_m"):
        assert (m.bands[k][has] == 0).all(), k
    assert np.isposinf(m.bands["position_bound_m"][has]).all()
    assert (m.bands["suitability"][has] == CLASS_NONE).all()


def test_a_tilted_plane_fixes_one_axis_only():
    m = tan_map(surface(lambda x, y: 30.0 + 0.05 * x), 5.0,
                options=TanOptions(window=50.0, sensor=MULTIBEAM))  # fmt: skip
    has = ~np.isnan(m.bands["fisher_ee"])
    assert np.isposinf(m.bands["position_bound_m"][has]).all()
    assert (m.bands["suitability"][has] == CLASS_NONE).all()
    # information across the slope (east) only: the worst axis runs north
    assert np.allclose(m.bands["worst_axis_azimuth_deg"][has] % 180, 0.0, atol=1e-3)
    assert np.allclose(m.bands["fisher_en"][has], 0.0, atol=1e-6 * m.bands["fisher_ee"][has].max())


def test_a_ridge_gives_its_axis_as_the_worst_direction():
    axis = math.radians(30.0)  # of the ridge, from north

    def ridge(x, y):
        across = (x - 400) * math.cos(axis) - (y - 400) * math.sin(axis)
        return 50.0 - 15.0 * np.exp(-0.5 * (across / 60.0) ** 2)

    m = tan_map(surface(ridge), 5.0, options=TanOptions(window=60.0, sensor=MULTIBEAM))
    cls, worst = m.bands["suitability"], m.bands["worst_axis_m"]
    on_flank = ~np.isnan(worst) & (m.bands["slope_deg"] > 3)
    azimuth = m.bands["worst_axis_azimuth_deg"][on_flank]
    off = np.abs((azimuth - 30.0 + 90) % 180 - 90)
    assert np.median(off) < 5.0  # jittered soundings: the TIN's planes are not exactly it
    # the bound is far larger along the ridge than across it
    b = bounds(m.bands["fisher_ee"][on_flank], m.bands["fisher_en"][on_flank],
               m.bands["fisher_nn"][on_flank])  # fmt: skip
    assert np.median(b.worst / b.best) > 5
    assert np.isfinite(cls[on_flank]).all()


def test_nodata_where_the_dem_is_nodata_or_the_window_is_incomplete():
    tin = surface(hills, holes=[(300, 300, 420, 420)])
    m = tan_map(tin, 5.0, options=TanOptions(window=40.0, sensor=MULTIBEAM))
    g = m.grid
    for name in BAND_NAMES:
        assert np.isnan(m.bands[name][~g.valid]).all(), name
    # the fix reads 60 m across and 40 m along (heading 0): cells within its reach of the
    # hole have a gradient but no bound
    x, y = g.cell_centres()
    xx, yy = np.meshgrid(x - ORIGIN[0], y - ORIGIN[1])
    near = (xx > 300 - 25) & (xx < 420 + 25) & (yy > 300) & (yy < 420) & g.valid
    assert near.any()
    assert np.isnan(m.bands["position_bound_m"][near]).all()
    assert np.isfinite(m.bands["slope_deg"][near]).all()
    # and at the grid's edges
    assert (
        np.isnan(m.bands["fisher_ee"][:3]).all() and np.isnan(m.bands["roughness_m"][:, -3:]).all()
    )


def test_roughness_and_relief_against_least_squares():
    tin = surface(hills)
    grid = grid_surface(tin, 6.0)
    depth = grid.depth.astype(np.float64)
    r = roughness(depth, grid.valid, 3)
    sq = CellPattern.square(3)
    s = relief(depth, grid.valid, sq)
    u, v = np.meshgrid(np.arange(-3, 4), np.arange(-3, 4))
    a = np.column_stack([np.ones(49), u.ravel(), v.ravel()])
    for j, i in ((20, 20), (70, 90), (100, 33)):
        w = depth[j - 3 : j + 4, i - 3 : i + 4].ravel()
        _, res, _, _ = np.linalg.lstsq(a, w, rcond=None)
        assert math.isclose(r[j, i], math.sqrt(res[0] / 49), rel_tol=1e-6)
        assert math.isclose(s[j, i], w.std(), rel_tol=1e-9)


def test_relief_below_the_noise_is_class_none():
    """Wiggles of 2 cm on 40 m of water: the bound alone looks fair, the class is none."""
    rng = np.random.default_rng(11)
    wiggle = rng.normal(0, 0.02, 81 * 81)
    tin = surface(lambda x, y: 40.0 + wiggle[: len(x)])
    big = Sensor("multibeam", 0.01, swath_width=200.0, beams=101, speed=2.0, ping_rate=1.0)
    loose = TanOptions(window=200.0, sensor=big, thresholds=Thresholds(100, 200, 300, 0.0))
    strict = TanOptions(window=200.0, sensor=big, thresholds=Thresholds(100, 200, 300, 0.5))
    a = tan_map(tin, 10.0, options=loose).bands
    b = tan_map(tin, 10.0, options=strict).bands
    has = ~np.isnan(b["suitability"])
    assert has.any()
    assert (a["suitability"][has] == CLASS_GOOD).all()  # a bound of metres…
    assert (b["relief_m"][has] < 0.5 * b["noise_sigma_m"][has]).all()
    assert (b["suitability"][has] == CLASS_NONE).all()  # …but relief within the noise


# --- sensors ----------------------------------------------------------------------------------


def test_sensor_geometry_and_resolution():
    dvl = Sensor("dvl", altitude=20.0, beam_angle=30.0)
    r = np.hypot(*dvl.beam_offsets().T)
    np.testing.assert_allclose(r, 20.0 * math.tan(math.radians(30.0)))
    mb = Sensor("multibeam", swath_width=100.0, beams=101, speed=2.0, ping_rate=2.0)
    assert mb.beam_spacing() == 1.0 and mb.ping_spacing == 1.0
    assert mb.resolution() == nice_ceiling(max(1.0, mb.footprint())) == 1.0
    assert Sensor(speed=1.5).resolution() == 2.0
    assert [nice_ceiling(v) for v in (0.3, 1.0, 1.01, 2.2, 4.9, 7.0)] == [0.5, 1, 2, 2.5, 5, 10]
    offsets, _ = fix_footprints(Sensor("single", speed=1.0), 10.0, 90.0, 1.0)
    np.testing.assert_allclose(offsets[:, 1], 0.0, atol=1e-12)  # heading east: along x
    assert np.ptp(offsets[:, 0]) == pytest.approx(9.0)
    for bad in ({"kind": "sonar"}, {"sigma": 0.0}, {"beams": 0}, {"speed": float("nan")},
                {"beam_angle": 85.0}):  # fmt: skip
        with pytest.raises(InputError):
            Sensor(**bad)
    with pytest.raises(InputError):
        TanOptions(window=-1.0)


# --- tracks -----------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["multibeam", "dvl", "single"])
@pytest.mark.parametrize("heading", [0.0, 90.0, 37.0])
def test_track_fix_equals_the_map_at_the_same_cell(kind, heading):
    tin = surface(hills)
    sensor = Sensor(kind, 0.1, swath_width=60.0, beams=31, altitude=10.0, speed=1.5)
    m = tan_map(tin, 5.0, options=TanOptions(window=60.0, heading=heading, sensor=sensor))
    g = m.grid
    j, i = 80, 80
    x, y = g.cell_centres()
    centre = np.array([x[i], y[j]])
    u = np.array([math.sin(math.radians(heading)), math.cos(math.radians(heading))])
    # pings every 1.5 m from the start; the fix of the steps from 220 to 280 m reads those
    # from 220.5 to 279 m, centred on the cell as the map's are
    line = np.array([centre - 249.75 * u, centre + 80 * u])
    options = TrackOptions(spacing=5.0, window=60.0, sensor=sensor)
    r = track_bound(m.terrain, line, options)
    k = int(np.argmin(np.abs(r.points["distance_m"] - 275.0)))
    assert r.points["distance_m"][k] == pytest.approx(275.0)
    assert r.points["fix_bound_m"][k] == pytest.approx(m.bands["position_bound_m"][j, i], rel=0.01)
    assert r.points["class_code"][k] == m.bands["suitability"][j, i]


def test_track_without_information_is_dead_reckoning():
    tin = surface(lambda x, y: np.full_like(x, 40.0))
    grid = grid_surface(tin, 5.0)
    t = terrain_of(tin, grid)
    line = ORIGIN + np.array([[100.0, 100.0], [700.0, 100.0], [700.0, 600.0]])
    options = TrackOptions(spacing=50.0, drift=2.0, initial_sigma=3.0, sensor=MULTIBEAM)
    r = track_bound(t, line, options)
    p = r.points
    np.testing.assert_allclose(p["bound_m"], p["dead_reckoning_m"], rtol=1e-9)
    np.testing.assert_allclose(p["dead_reckoning_m"],
                               np.sqrt(2 * (9 + 4 / 1000 * p["distance_m"])))  # fmt: skip
    assert (p["class_code"] == CLASS_NONE).all()
    np.testing.assert_allclose(p["since_good_fix_m"], p["distance_m"])
    assert p["distance_m"][-1] == pytest.approx(1100.0, abs=MULTIBEAM.ping_spacing)
    assert np.diff(p["distance_m"])[:-1] == pytest.approx(50.0)
    # the turn: heading east, then north
    assert p["heading_deg"][0] == pytest.approx(90.0) and p["heading_deg"][-1] == pytest.approx(0.0)


def test_track_information_lowers_the_bound_and_resets_the_good_fix_distance():
    tin = surface(hills)
    t = terrain_of(tin, grid_surface(tin, 5.0))
    line = ORIGIN + np.array([[100.0, 400.0], [700.0, 400.0]])
    big = Sensor("multibeam", 0.05, swath_width=100.0, beams=51, speed=1.0)
    options = TrackOptions(spacing=20.0, drift=1.0, initial_sigma=5.0, window=100.0, sensor=big,
                           thresholds=Thresholds(5.0, 10.0, 20.0))  # fmt: skip
    r = track_bound(t, line, options)
    p = r.points
    assert (p["bound_m"] <= p["dead_reckoning_m"] + 1e-9).all()
    assert p["bound_m"][-1] < 0.5 * p["dead_reckoning_m"][-1]
    good = p["class_code"] == CLASS_GOOD
    assert good.any()
    assert (p["since_good_fix_m"][good] <= options.sensor.ping_spacing + 5.0).all()
    assert r.figures["footprints_off_map"] == 0


def test_track_off_the_map_counts_its_footprints():
    tin = surface(hills, n=41)
    t = terrain_of(tin, grid_surface(tin, 5.0))
    line = ORIGIN + np.array([[-300.0, 200.0], [300.0, 200.0]])
    r = track_bound(t, line, TrackOptions(spacing=50.0, sensor=MULTIBEAM))
    assert r.figures["footprints_off_map"] > 0
    assert r.points["footprints_off_map"][0] > 0 and np.isnan(r.points["depth_m"][0])
    with pytest.raises(InputError):
        track_bound(t, np.array([[0.0, 0.0]]), TrackOptions())
    with pytest.raises(InputError):
        track_bound(t, np.array([[1.0, 1.0], [1.0, 1.0]]), TrackOptions())
