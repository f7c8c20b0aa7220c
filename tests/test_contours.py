"""Contours and depth areas (issue 4, part 3): the kernel properties through Python on random
TINs, the depth sign and the S-57/S-52 conventions, and a real run on the harbour sample
(``tin-refine build`` then ``tin-refine contours``) read back with GDAL.

The kernel tests need numpy only; the GeoPackage and CLI tests skip without pyogrio.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import exact
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from tin_refine import api, kernels
from tin_refine.errors import InputError
from tin_refine.products.contours import (
    choose_levels,
    contours,
    depth_areas,
    safety_contour,
)
from tin_refine.survey import SurfaceTin

ROOT = Path(__file__).resolve().parents[1]
HARBOUR = ROOT / "sample_surveys" / "synthetic_harbour" / "harbour.gpkg"


def surface(vertices, triangles, depth, crs=None) -> SurfaceTin:
    vertices = np.asarray(vertices, dtype=np.float64)
    return SurfaceTin(
        vertices=vertices,
        z=-np.asarray(depth, dtype=np.float64),
        source=np.zeros(len(vertices), dtype=np.uint8),
        triangles=np.asarray(triangles, dtype=np.int64).reshape(-1, 3),
        constraint_edges=np.empty((0, 2), dtype=np.int64),
        constraint_kind=np.empty(0, dtype=np.uint8),
        crs=crs,
    )


def grid_tin(n: int, depth_of) -> SurfaceTin:
    xs, ys = np.meshgrid(np.arange(n + 1.0), np.arange(n + 1.0))
    vertices = np.column_stack([xs.ravel(), ys.ravel()])
    tris = []
    for j in range(n):
        for i in range(n):
            a, b = j * (n + 1) + i, j * (n + 1) + i + 1
            c, d = b + n + 1, a + n + 1
            tris += [[a, b, c], [a, c, d]]
    return surface(vertices, tris, depth_of(vertices))


# ------------------------------------------------------------------ property checks


def boundary_edges(triangles: np.ndarray) -> np.ndarray:
    sides = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    sides.sort(axis=1)
    edges, counts = np.unique(sides, axis=0, return_counts=True)
    return edges[counts == 1]


def distance_to_segments(p, a, b) -> np.ndarray:
    e = b - a
    t = np.clip(((p - a) * e).sum(axis=1) / (e * e).sum(axis=1), 0.0, 1.0)
    return np.hypot(*(a + t[:, None] * e - p).T), t


def check_lines(tin: SurfaceTin, lines) -> None:
    v, tri, depth = tin.vertices, tin.triangles, tin.depth
    sides = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    bnd = boundary_edges(tri)
    tol = 1e-9 * max(1.0, float(np.abs(v).max()))
    segments = []
    for k in range(lines.n_parts):
        part = lines.part(k)
        level = float(lines.valdco[k])
        assert len(part) >= 2 and not (part[1:] == part[:-1]).all(axis=1).any()
        if lines.closed[k]:
            assert len(part) >= 4 and (part[0] == part[-1]).all()
        else:
            for end in (part[0], part[-1]):
                d, _ = distance_to_segments(end, v[bnd[:, 0]], v[bnd[:, 1]])
                assert d.min() <= tol, f"open line {k} ends off the boundary"
        for p in part:
            d, t = distance_to_segments(p, v[sides[:, 0]], v[sides[:, 1]])
            f = depth[sides[:, 0]] + t * (depth[sides[:, 1]] - depth[sides[:, 0]])
            assert ((d <= tol) & (np.abs(f - level) <= 1e-9 * (1 + abs(level)))).any()
        segments += [(level, k, i, part[i], part[i + 1]) for i in range(len(part) - 1)]
    at_level = {(float(x), float(y), float(d)) for (x, y), d in zip(v, depth)}
    for x, (la, ka, ia, a, b) in enumerate(segments):
        for lb, kb, ib, c, d in segments[x + 1 :]:
            relation = exact.classify_segments(a, b, c, d)
            if relation == "disjoint":
                continue
            assert la == lb, f"levels {la} and {lb} meet ({relation})"
            n = lines.offsets[ka + 1] - lines.offsets[ka] - 1
            if ka == kb and (ib == ia + 1 or (lines.closed[ka] and ia == 0 and ib == n - 1)):
                continue
            # Same level: only at a vertex exactly at the level (a saddle), never crossing.
            assert relation in ("shared_endpoint", "overlap"), relation
            shared = [p for p in (a, b) if (p == c).all() or (p == d).all()]
            assert shared and all((p[0], p[1], la) in at_level for p in shared)


def in_polygon(rings: list[np.ndarray], p: np.ndarray) -> bool | None:
    """Even-odd test; None when p is on a ring (exact)."""
    inside = False
    for ring in rings:
        for a, b in zip(ring[:-1], ring[1:]):
            if exact.on_closed_segment(p, a, b):
                return None
            if (a[1] > p[1]) != (b[1] > p[1]):
                s = exact.orient2d(a, b, p)
                if (s > 0) == (b[1] > a[1]):
                    inside = not inside
    return inside


def signed_area(ring: np.ndarray) -> float:
    r = ring - ring[0]
    return 0.5 * float((r[:-1, 0] * r[1:, 1] - r[1:, 0] * r[:-1, 1]).sum())


def check_areas(tin: SurfaceTin, areas) -> None:
    v, tri, depth = tin.vertices, tin.triangles, tin.depth
    a, b, c = v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]]
    tin_area = 0.5 * ((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]).sum()
    polygons = [areas.rings(i) for i in range(areas.n_polygons)]
    total = sum(signed_area(r) for rings in polygons for r in rings)
    assert total == pytest.approx(tin_area, rel=1e-9, abs=1e-12)
    assert areas.band_area.sum() == pytest.approx(tin_area, rel=1e-9, abs=1e-12)
    for rings in polygons:
        assert signed_area(rings[0]) > 0 and all(signed_area(r) < 0 for r in rings[1:])
    # Equal only for a band flat at the deepest level (DRVAL2 = the max depth = that level).
    assert (areas.drval1 <= areas.drval2).all()
    weights = np.array([[1, 1, 1], [4, 1, 1], [1, 4, 1], [1, 1, 4]], dtype=np.float64)
    weights /= weights.sum(axis=1, keepdims=True)
    for t in tri:
        for w in weights:
            p = w @ v[t]
            f = float(w @ depth[t])
            if np.any(np.abs(areas.levels - f) <= 1e-9 * (1 + abs(f))):
                continue
            hits = [in_polygon(rings, p) for rings in polygons]
            if None in hits:
                continue
            inside = [i for i, h in enumerate(hits) if h]
            assert len(inside) == 1, f"{p} (depth {f}) in polygons {inside}"
            i = inside[0]
            assert areas.drval1[i] - 1e-12 <= f <= areas.drval2[i] + 1e-12


LEVELS = (-1.0, 0.0, 1.0, 1.5, 3.0)


@st.composite
def random_tins(draw):
    """A Delaunay TIN of random points with triangles removed (holes, pinches, a
    non-convex domain) and depths often exactly at a level or a hair (1e-9 m) off it.

    Coordinates and depths are survey-like (integers, 1/64 steps, micrometre decimals in
    0..10): crossing points are rounded constructions, so needles a few ulps wide (points
    1e-45 apart, which no survey has) can make rounded lines of two levels cross.
    """
    coordinate = st.one_of(
        st.integers(0, 10).map(float),
        st.integers(0, 640).map(lambda k: k / 64),
        st.floats(0, 10).map(lambda x: round(x, 6)),
    )
    points = draw(st.lists(st.tuples(coordinate, coordinate), min_size=4, max_size=30))
    try:
        tin = api.delaunay(np.array(points))
    except InputError:
        tin = None
    triangles = np.empty((0, 3), np.int64) if tin is None else tin.triangles
    vertices = np.array(points) if tin is None else tin.vertices
    n = len(triangles)
    keep = np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n)), dtype=bool)
    keep |= np.arange(len(triangles)) % 3 == 0  # keep at least a third
    depth_value = st.one_of(
        st.sampled_from(LEVELS),
        st.integers(-4, 8).map(lambda k: k / 2),
        st.tuples(st.sampled_from(LEVELS), st.sampled_from([-1e-9, 1e-9])).map(sum),
        st.floats(-2, 4).map(lambda x: round(x, 6)),
    )
    depth = draw(st.lists(depth_value, min_size=len(vertices), max_size=len(vertices)))
    levels = draw(st.lists(st.sampled_from(LEVELS), min_size=1, max_size=5, unique=True))
    return surface(vertices, triangles[keep] if len(triangles) else triangles, depth), levels


@given(random_tins())
def test_random_tins_have_the_properties(case):
    tin, levels = case
    if tin.n_triangles == 0:
        return
    lines = contours(tin, levels)
    check_lines(tin, lines)
    check_areas(tin, depth_areas(tin, levels))


@given(random_tins())
def test_same_input_same_bytes(case):
    tin, levels = case
    a, b = contours(tin, levels), contours(tin, levels)
    assert a.xy.tobytes() == b.xy.tobytes() and (a.offsets == b.offsets).all()


# -------------------------------------------------------------------- conventions


def test_levels_are_depths_and_deeper_is_on_the_right():
    tin = grid_tin(4, lambda v: v[:, 0])  # depth = x: deeper to the east
    lines = contours(tin, [1.5, 2.5])
    assert lines.valdco.tolist() == [1.5, 2.5]
    for k in range(lines.n_parts):
        part = lines.part(k)
        assert (part[:, 0] == lines.valdco[k]).all()
        assert (np.diff(part[:, 1]) > 0).all()  # northwards: east (deeper) on the right
    areas = depth_areas(tin, [1.5, 2.5])
    assert areas.drval1.tolist() == [0.0, 1.5, 2.5]  # data's min depth for the shallowest
    assert areas.drval2.tolist() == [1.5, 2.5, 4.0]  # data's max depth for the deepest
    assert areas.band_area.tolist() == pytest.approx([6.0, 4.0, 6.0])


def test_drying_band_has_a_negative_drval1():
    tin = grid_tin(2, lambda v: v[:, 0] - 1.0)  # -1 m (dries) to 1 m
    areas = depth_areas(tin, [0.0])
    assert areas.drval1.tolist() == [-1.0, 0.0] and areas.drval2.tolist() == [0.0, 1.0]


def test_vertex_exactly_at_a_level_counts_deeper():
    # A 3x3 grid, the centre exactly 5 m deep, all else 1 m: a pit touching the level.
    tin = grid_tin(2, lambda v: np.where((v == 1.0).all(axis=1), 5.0, 1.0))
    assert contours(tin, [5.0]).n_parts == 0  # zero-area deep region: no line
    areas = depth_areas(tin, [5.0])
    assert areas.n_polygons == 1 and areas.drval2.tolist() == [5.0]
    # 6 m at the centre: one ring around it, clockwise (deeper inside, on the right).
    tin = grid_tin(2, lambda v: np.where((v == 1.0).all(axis=1), 6.0, 1.0))
    lines = contours(tin, [5.0])
    assert lines.n_parts == 1 and lines.closed.tolist() == [True]
    assert signed_area(lines.part(0)) < 0


def test_interval_levels():
    depth = np.array([0.04, 1.26])
    assert choose_levels(depth, interval=0.1).tolist() == [
        0.1,
        0.2,
        0.3,
        0.4,
        0.5,
        0.6,
        0.7,
        0.8,
        0.9,
        1.0,
        1.1,
        1.2,
    ]
    assert choose_levels(depth, interval=0.5, base=0.25).tolist() == [0.25, 0.75, 1.25]
    assert choose_levels(depth, [5, 2, 2, 10]).tolist() == [2.0, 5.0, 10.0]
    with pytest.raises(InputError, match="either"):
        choose_levels(depth)
    with pytest.raises(InputError, match="either"):
        choose_levels(depth, [1.0], interval=1.0)
    with pytest.raises(InputError, match="positive"):
        choose_levels(depth, interval=0.0)
    with pytest.raises(InputError, match="levels"):
        choose_levels(depth, interval=1e-9)


def test_safety_contour_is_the_next_deeper_level():
    assert safety_contour([2, 5, 10, 20], 7.0) == 10.0
    assert safety_contour([2, 5, 10, 20], 10.0) == 10.0
    assert safety_contour([2, 5, 10, 20], 25.0) is None
    assert safety_contour([2, 5, 10, 20], None) is None
    tin = grid_tin(4, lambda v: v[:, 0] * 5.0)  # 0..20 m
    lines = contours(tin, [2, 5, 10, 30], safety_depth=6.0)
    assert lines.safety_level == 10.0
    assert (lines.safety == (lines.valdco == 10.0)).all() and lines.safety.any()
    # 30 m has no line in these data: a safety depth of 12 m finds no contour to flag.
    assert contours(tin, [2, 5, 10, 30], safety_depth=12.0).safety_level is None


def test_bad_input_is_refused():
    tin = grid_tin(1, lambda v: v[:, 0])
    cw = surface(tin.vertices, tin.triangles[:, ::-1], tin.depth)
    with pytest.raises(InputError, match="counter-clockwise"):
        contours(cw, [0.5])
    with pytest.raises(InputError, match="levels"):
        kernels.contour_lines(tin.vertices, tin.triangles, tin.depth, [2.0, 1.0])
    with pytest.raises(InputError, match="values"):
        kernels.depth_areas(tin.vertices, tin.triangles, tin.depth[:2], [1.0])


# --------------------------------------------------------------- GeoPackage and CLI


def harbour_build_args(out: Path) -> list[str]:
    h = str(HARBOUR)
    return [
        "build", f"{h}:soundings", "--breaklines", f"{h}:breaklines",
        "--breaklines-z-positive", "up", "--coastline", f"{h}:coastline",
        "--coastline", f"{h}:land", "--boundary", f"{h}:boundary", "-o", str(out), "-q",
    ]  # fmt: skip


@pytest.fixture(scope="module")
def harbour_tin(tmp_path_factory):
    pytest.importorskip("pyogrio")
    pytest.importorskip("pyproj")
    from tin_refine.cli import main

    out = tmp_path_factory.mktemp("contours") / "harbour_tin.gpkg"
    assert main(harbour_build_args(out)) == 0
    return out


def read_layer(path: Path, layer: str):
    from pyogrio import raw

    meta, _, wkb, fields = raw.read(str(path), layer=layer)
    return meta, wkb, dict(zip(meta["fields"], fields))


def test_harbour_contours_read_back(harbour_tin, tmp_path):
    from tin_refine.cli import main
    from tin_refine.cli.contours import read_tin

    out, report = tmp_path / "contours.gpkg", tmp_path / "report.json"
    args = ["contours", str(harbour_tin), "-o", str(out), "--levels", "2,5,10,20"]
    assert main([*args, "--safety-depth", "4", "--report", str(report), "-q"]) == 0
    summary = json.loads(report.read_text())
    tin_meta, _, _ = read_layer(harbour_tin, "triangles")

    meta, wkb, fields = read_layer(out, "contours")
    assert meta["crs"] == tin_meta["crs"] and meta["geometry_type"] == "LineString"
    assert len(wkb) == summary["contour_lines"] > 0
    valdco = fields["VALDCO"]
    assert set(valdco.tolist()) <= {2.0, 5.0, 10.0, 20.0}
    assert summary["safety_contour"] == 5.0
    assert (fields["safety"].astype(bool) == (valdco == 5.0)).all() and (valdco == 5.0).any()

    meta, wkb, fields = read_layer(out, "depth_areas")
    assert meta["crs"] == tin_meta["crs"] and meta["geometry_type"] == "Polygon"
    drval1, drval2 = fields["DRVAL1"], fields["DRVAL2"]
    assert (drval1 < drval2).all()
    tin = read_tin(harbour_tin)
    assert drval1.min() == tin.depth.min() and drval2.max() <= max(20.0, tin.depth.max())
    assert set(drval1.tolist()) <= {tin.depth.min(), 2.0, 5.0, 10.0, 20.0}

    shapely = pytest.importorskip("shapely")
    polygons = shapely.from_wkb(wkb)
    assert shapely.is_valid(polygons).all()
    triangles = shapely.from_wkb(read_layer(harbour_tin, "triangles")[1])
    assert shapely.area(polygons).sum() == pytest.approx(shapely.area(triangles).sum(), rel=1e-9)
    # Areas of different bands overlap in nothing but their boundaries.
    by_band = {d: shapely.union_all(polygons[drval1 == d]) for d in np.unique(drval1)}
    bands = list(by_band.values())
    for i, a in enumerate(bands):
        for b in bands[i + 1 :]:
            assert shapely.area(shapely.intersection(a, b)) <= 1e-6
    # Contours of different levels never meet.
    lines = shapely.from_wkb(read_layer(out, "contours")[1])
    merged = {d: shapely.union_all(lines[valdco == d]) for d in np.unique(valdco)}
    values = list(merged)
    for i, a in enumerate(values):
        for b in values[i + 1 :]:
            assert not shapely.intersects(merged[a], merged[b])


def test_harbour_interval_without_areas_by_subprocess(harbour_tin, tmp_path):
    out = tmp_path / "c.gpkg"
    cmd = [sys.executable, "-P", "-m", "tin_refine", "contours", str(harbour_tin), "-o", str(out)]
    run = subprocess.run([*cmd, "--interval", "5", "--no-areas", "--json", "-q"],
                         capture_output=True, text=True, check=False)  # fmt: skip
    assert run.returncode == 0, run.stderr
    summary = json.loads(run.stdout)
    assert summary["levels"] == [5.0, 10.0] and "depth_areas" not in summary
    import pyogrio

    assert [str(n) for n, _ in pyogrio.list_layers(str(out))] == ["contours"]
    # An existing output needs --overwrite; the input is never a target.
    again = subprocess.run(
        [*cmd, "--interval", "5", "-q"], capture_output=True, text=True, check=False
    )
    assert again.returncode == 1 and "exists" in again.stderr
    same = [sys.executable, "-P", "-m", "tin_refine", "contours", str(harbour_tin), "-o",
            str(harbour_tin), "--levels", "5", "--overwrite", "-q"]  # fmt: skip
    refused = subprocess.run(same, capture_output=True, text=True, check=False)
    assert refused.returncode == 1 and "input" in refused.stderr
    both = subprocess.run(
        [*cmd, "--interval", "5", "--levels", "5"], capture_output=True, check=False
    )
    assert both.returncode == 2


def test_writer_is_atomic_and_keeps_the_crs(tmp_path):
    pytest.importorskip("pyogrio")
    from tin_refine.errors import OutputError
    from tin_refine.products.contours import write_contours_gpkg

    tin = surface(grid_tin(3, lambda v: v[:, 0] + v[:, 1]).vertices,
                  grid_tin(3, lambda v: v[:, 0]).triangles,
                  np.arange(16) % 5, crs="EPSG:32618")  # fmt: skip
    out = tmp_path / "c.gpkg"
    lines, areas = contours(tin, [1, 2, 3], safety_depth=2), depth_areas(tin, [1, 2, 3])
    write_contours_gpkg(out, lines, areas, tin.crs)
    meta, wkb, _ = read_layer(out, "depth_areas")
    assert meta["crs"] == "EPSG:32618" and len(wkb) == areas.n_polygons
    with pytest.raises(OutputError, match="exists"):
        write_contours_gpkg(out, lines, areas, tin.crs)
    write_contours_gpkg(out, lines, None, tin.crs, overwrite=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.gpkg"]
