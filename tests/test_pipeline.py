"""The survey pipeline on in-memory surveys: merge rules, snapping, Z rules, land removal.

Needs only numpy and the core (runs in both CI legs, also where pyogrio is absent).
"""

from __future__ import annotations

import numpy as np
import pytest
import surface_checks as sc

from tin_refine.errors import InputError, SurveyError
from tin_refine.pipeline import BuildOptions, Cancelled, build_tin
from tin_refine.survey import LINE_KINDS, VERTEX_SOURCES, Lines, Points, Survey


def _points(xy, z, source="test:soundings") -> Points:
    xy = np.asarray(xy, dtype=float)
    return Points(xy=xy, z=np.asarray(z, dtype=float), fid=np.arange(len(xy)), source=source)


def _lines(parts, kind, z=None, fid=None, source="test:lines") -> Lines:
    xy = np.concatenate([np.asarray(p, dtype=float) for p in parts])
    offsets = np.cumsum([0] + [len(p) for p in parts])
    zz = (
        np.full(len(xy), np.nan) if z is None else np.concatenate([np.asarray(v, float) for v in z])
    )
    fid = np.arange(len(parts)) if fid is None else np.asarray(fid)
    return Lines(xy=xy, z=zz, parts=offsets, fid=fid, kind=kind, source=source)


def _grid_soundings(n=21, size=100.0, seed=1):
    rng = np.random.default_rng(seed)
    g = np.linspace(0.0, size, n)
    xy = np.array([(x, y) for x in g for y in g]) + rng.uniform(-0.4, 0.4, (n * n, 2))
    z = -(5.0 + 0.05 * xy[:, 0] + 0.02 * xy[:, 1])
    return xy, z


def _survey(lines=(), xy_z=None) -> Survey:
    xy, z = _grid_soundings() if xy_z is None else xy_z
    return Survey(soundings=[_points(xy, z)], lines=list(lines), crs="EPSG:32618")


def _surface_edges(s):
    return sc.edge_set(s.triangles)


def test_every_sounding_is_a_vertex_with_its_z():
    xy, z = _grid_soundings()
    s = build_tin(_survey(xy_z=(xy, z)))
    index = sc.vertex_index(s.vertices)
    for p, zp in zip(xy, z):
        i = index[(float(p[0]), float(p[1]))]
        assert s.z[i] == zp
        assert VERTEX_SOURCES[s.source[i]] == "sounding"
    assert s.report["soundings_read"] == len(xy)
    assert s.report["soundings_merged"] == 0
    sc.assert_ccw(s.vertices, s.triangles)
    assert sc.locally_delaunay_violations(s.vertices, s.triangles) == 0


@pytest.mark.parametrize(
    ("rule", "expected"), [("shoal", -1.0), ("deep", -3.0), ("mean", -2.0), ("first", -3.0)]
)
def test_merge_rules(rule, expected):
    xy, z = _grid_soundings()
    extra_xy = np.array([[50.3, 50.3], [50.305, 50.3], [50.3, 50.306]])
    xy = np.concatenate([xy, extra_xy])
    z = np.concatenate([z, [-3.0, -1.0, -2.0]])
    s = build_tin(_survey(xy_z=(xy, z)), BuildOptions(merge_rule=rule))
    assert s.report["soundings_merged"] == 2
    assert s.report["soundings_read"] == len(xy)
    near = np.flatnonzero(np.hypot(*(s.vertices - [50.3, 50.3]).T) < 0.02)
    assert len(near) == 1
    assert s.z[near[0]] == pytest.approx(expected)
    if rule in ("shoal", "deep"):  # the surviving sounding keeps its own position
        kept = extra_xy[[-3.0, -1.0, -2.0].index(expected)]
        assert tuple(s.vertices[near[0]]) == tuple(kept)


@pytest.mark.parametrize("rule", ["shoal", "deep", "mean", "first"])
def test_merge_of_crowded_soundings_is_the_merge_of_all(rule):
    # Survey-like soundings with repeats within the tolerance: the pipeline clusters only
    # the crowded ones; the reference clusters every sounding in the rule's order.
    from tin_refine import kernels
    from tin_refine.pipeline import _merge_soundings

    rng = np.random.default_rng(4)
    xy = rng.uniform(0.0, 50.0, (3000, 2))
    repeat = rng.choice(len(xy), 400)
    xy = np.vstack([xy, xy[repeat] + rng.uniform(-0.006, 0.006, (400, 2))]) + [4e5, 4.2e6]
    z = np.round(rng.uniform(-30.0, -5.0, len(xy)), 2)
    snd = _merge_soundings(_survey(xy_z=(xy, z)), BuildOptions(merge_rule=rule))
    key = {"shoal": -z, "deep": z}.get(rule, np.zeros_like(z))
    order = np.argsort(key, kind="stable")
    cluster_of = np.empty(len(z), dtype=np.int64)
    cluster_of[order] = order[kernels.merge_close(xy[order], 0.01)]
    leaders = np.flatnonzero(cluster_of == np.arange(len(z)))
    assert snd.n_merged == len(z) - len(leaders) > 300
    np.testing.assert_array_equal(snd.xy, xy[leaders])
    if rule == "mean":
        sums = np.bincount(np.searchsorted(leaders, cluster_of), weights=z)
        counts = np.bincount(np.searchsorted(leaders, cluster_of))
        np.testing.assert_array_equal(snd.z, sums / counts)
    else:
        np.testing.assert_array_equal(snd.z, z[leaders])


def test_zero_tolerance_merges_only_exact_duplicates():
    xy, z = _grid_soundings()
    xy = np.concatenate([xy, xy[:3], xy[3:4] + 1e-6])
    z = np.concatenate([z, z[:3] + 1.0, z[3:4]])
    s = build_tin(_survey(xy_z=(xy, z)), BuildOptions(merge_tolerance=0.0))
    assert s.report["soundings_merged"] == 3
    assert s.n_vertices == len(xy) - 3
    index = sc.vertex_index(s.vertices)
    for k in range(3):  # shoal: the duplicate 1 m shallower wins
        assert s.z[index[(float(xy[k, 0]), float(xy[k, 1]))]] == z[k] + 1.0


def test_breakline_3d_and_steiner_z_linear_and_chain():
    line = [[3.0, 7.0], [97.0, 61.0]]
    s = build_tin(_survey([_lines([line], "breakline", z=[[-4.0, -9.0]])]))
    a, b = np.array(line)
    assert sc.missing_chain_pieces(s.vertices, s.triangles, a, b, 1e-9) == []
    on = _on_segment(s.vertices, a, b)
    assert len(on) >= 2
    t = ((s.vertices[on] - a) @ (b - a)) / ((b - a) @ (b - a))
    np.testing.assert_allclose(s.z[on], -4.0 + t * (-9.0 + 4.0), rtol=0, atol=1e-9)
    steiner = on[s.source[on] == VERTEX_SOURCES.index("steiner")]
    assert len(steiner) == s.report["steiner_added"] > 0
    edge_kinds = {LINE_KINDS[k] for k in s.constraint_kind}
    assert edge_kinds == {"breakline"}


def test_contour_steiner_points_carry_the_contour_depth_exactly():
    ring = [[20.0, 20.0], [80.0, 22.0], [78.0, 81.0], [23.0, 76.0], [20.0, 20.0]]
    s = build_tin(_survey([_lines([ring], "contour", z=[[-7.3] * 5])]))
    steiner = s.source == VERTEX_SOURCES.index("steiner")
    assert steiner.any()
    assert (s.z[steiner] == -7.3).all()


def test_2d_breakline_vertices_take_z_from_the_soundings_surface():
    xy, z = _grid_soundings()
    line = [[12.5, 12.5], [62.5, 37.5]]
    s = build_tin(_survey([_lines([line], "breakline")], (xy, z)))
    i, d = sc.nearest_vertex(s.vertices, np.array(line[0]))
    assert d == 0.0
    assert VERTEX_SOURCES[s.source[i]] == "breakline"
    # the soundings lie on a plane, so linear interpolation gives the plane's value
    assert s.z[i] == pytest.approx(-(5.0 + 0.05 * 12.5 + 0.02 * 12.5), abs=1e-9)


def test_line_vertex_within_tolerance_snaps_to_the_sounding():
    xy, z = _grid_soundings()
    target = xy[50]
    line = [target + [0.004, -0.003], [80.0, 80.0]]
    s = build_tin(_survey([_lines([line], "breakline", z=[[-100.0, -100.0]])], (xy, z)))
    assert s.report["line_vertices_snapped"] == 1
    assert sc.nearest_vertex(s.vertices, line[0])[1] > 0.0  # the line vertex is gone
    i, d = sc.nearest_vertex(s.vertices, target)
    assert d == 0.0 and s.z[i] == z[50]  # the measured depth wins
    assert sc.missing_chain_pieces(s.vertices, s.triangles, target, np.array(line[1]), 1e-9) == []


def test_land_polygon_is_removed_and_soundings_on_land_are_counted():
    island = np.array([[40.0, 40.0], [60.0, 41.0], [59.0, 62.0], [41.0, 60.0], [40.0, 40.0]])
    s = build_tin(_survey([_lines([island], "land")]))
    inside = sc.points_in_polygon(sc.centroids(s), island)
    assert not inside.any()
    xy, _ = _grid_soundings()
    on_land = int(sc.points_in_polygon(xy, island).sum())
    assert on_land > 0
    assert s.report["soundings_outside_domain"] == on_land
    assert s.report["triangles_removed_land"] > 0
    # the water around is still there: the hull corners are vertices
    assert sc.nearest_vertex(s.vertices, xy[0])[1] == 0.0


def test_open_coastline_removes_the_side_without_soundings():
    xy, z = _grid_soundings()
    keep = xy[:, 1] > 30.0  # water north of the shore
    # A headland: the line's ends are on the hull, the land between it and the hull
    # holds no sounding.
    shore = [[-5.0, 0.0], [50.0, 25.0], [105.0, 0.0]]
    s = build_tin(_survey([_lines([shore], "coastline")], (xy[keep], z[keep])))
    cen = sc.centroids(s)
    below = cen[:, 1] < 25.0 - np.abs(cen[:, 0] - 50.0) * 25.0 / 55.0
    assert not below.any()
    assert s.report["triangles_removed_land"] > 0
    coast = s.source == VERTEX_SOURCES.index("coastline")
    assert coast.sum() >= 3 and (s.z[coast] == 0.0).all()


def test_boundary_clips_outside_triangles():
    boundary = np.array([[10.0, 10.0], [90.0, 10.0], [90.0, 90.0], [10.0, 90.0], [10.0, 10.0]])
    s = build_tin(_survey([_lines([boundary], "boundary")]))
    cen = sc.centroids(s)
    assert sc.points_in_polygon(cen, boundary).all()
    assert s.report["triangles_removed_outside_boundary"] > 0
    edges = _surface_edges(s)
    for a, b in zip(boundary[:-1], boundary[1:]):
        assert sc.missing_chain_pieces(s.vertices, s.triangles, a, b, 1e-9, edges) == []


def test_max_edge_trims_long_hull_triangles():
    xy, z = _grid_soundings()
    xy2 = np.concatenate([xy, [[300.0, 50.0]]])
    z2 = np.concatenate([z, [-1.0]])
    untrimmed = build_tin(_survey(xy_z=(xy2, z2)))
    trimmed = build_tin(_survey(xy_z=(xy2, z2)), BuildOptions(max_edge=20.0))
    assert trimmed.n_triangles < untrimmed.n_triangles
    assert trimmed.report["triangles_removed_max_edge"] > 0
    assert sc.nearest_vertex(trimmed.vertices, np.array([300.0, 50.0]))[1] > 0.0


def test_steiner_z_surface_option():
    line = [[3.0, 7.0], [97.0, 61.0]]
    s = build_tin(
        _survey([_lines([line], "breakline", z=[[-4.0, -9.0]])]), BuildOptions(steiner_z="surface")
    )
    steiner = s.source == VERTEX_SOURCES.index("steiner")
    assert steiner.any() and np.isfinite(s.z[steiner]).all()


def test_progress_and_cancel():
    seen = []
    build_tin(_survey(), progress=lambda stage, f: seen.append((stage, f)))
    assert ("engine", 0.0) in seen and ("engine", 1.0) in seen and ("domain", 1.0) in seen
    with pytest.raises(Cancelled):
        build_tin(_survey(), cancel=lambda: True)


def test_crossing_lines_are_noded():
    a = [[5.0, 5.0], [95.0, 95.0]]
    b = [[5.0, 95.0], [95.0, 5.0]]
    s = build_tin(_survey([_lines([a, b], "breakline", z=[[-1.0, -1.0], [-2.0, -2.0]])]))
    assert s.report["crossing_vertices"] == 1
    for line in (a, b):
        p, q = np.array(line)
        assert sc.missing_chain_pieces(s.vertices, s.triangles, p, q, 1e-9) == []


def test_check_option_validates():
    s = build_tin(
        _survey([_lines([[[3.0, 7.0], [97.0, 61.0]]], "breakline")]), BuildOptions(check=True)
    )
    assert s.report["valid"] is True


@pytest.mark.parametrize(
    "bad",
    [
        {"merge_tolerance": -1.0},
        {"merge_rule": "loudest"},
        {"steiner_z": "magic"},
        {"max_edge": 0.0},
        {"coast_z": float("nan")},
    ],
)
def test_bad_options(bad):
    with pytest.raises(InputError):
        BuildOptions(**bad)


def test_too_few_soundings_name_the_input():
    survey = Survey(soundings=[_points([[0.0, 0.0], [1.0, 1.0]], [0.0, 0.0], "x.csv")])
    with pytest.raises(SurveyError, match="x.csv"):
        build_tin(survey)
    collinear = Survey(soundings=[_points([[0, 0], [1, 1], [2, 2], [3, 3]], [0] * 4, "c.gpkg:s")])
    with pytest.raises(SurveyError, match="c.gpkg:s"):
        build_tin(collinear)


def _on_segment(vertices, a, b, tol=1e-9):
    d = b - a
    rel = vertices - a
    t = rel @ d / (d @ d)
    perp = np.abs(rel[:, 0] * d[1] - rel[:, 1] * d[0]) / np.hypot(*d)
    return np.flatnonzero((perp <= tol) & (t >= -1e-12) & (t <= 1 + 1e-12))


def test_the_engines_kept_memory_is_handed_back_before_the_numpy_stages(monkeypatch):
    from tin_refine import api

    calls = []
    release = api.release_memory
    monkeypatch.setattr(api, "release_memory", lambda: calls.append(release()) or 0)
    xy = np.random.default_rng(3).uniform(0.0, 1000.0, (40_000, 2))
    s = build_tin(_survey(xy_z=(xy, -xy[:, 0] / 100.0)))
    assert calls and len(calls) == 1
    # 40 000 soundings: the mesh's own arrays (about 1 MB each) were freed and kept.
    if __import__("sys").platform.startswith("linux"):
        assert calls[0] >= 1 << 20
    assert s.n_vertices == len(xy) - s.report["soundings_merged"]
