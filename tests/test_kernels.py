"""tin_refine.kernels against brute force in numpy / exact rationals, edge cases and the
input errors."""

from __future__ import annotations

from collections import Counter
from typing import Any

import exact
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import tin_refine
from tin_refine import InputError, kernels

# --- brute forces (the definitions, written out) ---------------------------------------------


def within(d2: np.ndarray, same: np.ndarray, tol: float) -> np.ndarray:
    return same if tol == 0 else d2 <= tol * tol


def pair_d2(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Squared distances (len(a), len(b)) by the documented formula, and exact equality."""
    dx = a[:, None, 0] - b[None, :, 0]
    dy = a[:, None, 1] - b[None, :, 1]
    return dx * dx + dy * dy, (dx == 0) & (dy == 0)


def brute_merge(xy: np.ndarray, tol: float) -> np.ndarray:
    leaders: list[int] = []
    out = np.empty(len(xy), dtype=np.int64)
    for i in range(len(xy)):
        if leaders:
            d2, same = pair_d2(xy[i : i + 1], xy[leaders])
            hit = np.flatnonzero(within(d2[0], same[0], tol))
            if hit.size:
                out[i] = leaders[hit[0]]
                continue
        leaders.append(i)
        out[i] = i
    return out


def brute_nearest(ref: np.ndarray, q: np.ndarray, tol: float) -> np.ndarray:
    if len(ref) == 0 or len(q) == 0:
        return np.full(len(q), -1, dtype=np.int64)
    d2, same = pair_d2(q, ref)
    d2 = np.where(within(d2, same, tol), d2, np.inf)
    best = np.argmin(d2, axis=1)  # first of equal minima: the lowest index
    return np.where(np.isfinite(d2.min(axis=1)), best, -1)


def brute_regions(tris: np.ndarray, barriers: np.ndarray) -> np.ndarray:
    parent = list(range(len(tris)))

    def find(x: int) -> int:
        while parent[x] != x:
            x = parent[x]
        return x

    blocked = {frozenset(map(int, e)) for e in barriers}
    first_on_edge: dict[frozenset[int], int] = {}
    for t, tri in enumerate(tris):
        for k in range(3):
            e = frozenset((int(tri[k]), int(tri[(k + 1) % 3])))
            if e in blocked:
                continue
            if e in first_on_edge:
                a, b = find(first_on_edge[e]), find(t)
                parent[max(a, b)] = min(a, b)
            else:
                first_on_edge[e] = t
    labels: dict[int, int] = {}
    return np.array([labels.setdefault(find(t), len(labels)) for t in range(len(tris))])


def brute_locate(verts: np.ndarray, tris: np.ndarray, p: np.ndarray) -> int:
    """First triangle containing p (boundary included), by exact rational orientation."""
    for t, (a, b, c) in enumerate(verts[tris]):
        s = exact.orient2d(a, b, c)
        if s == 0:
            continue
        d = [exact.orient2d(a, b, p), exact.orient2d(b, c, p), exact.orient2d(c, a, p)]
        if all(x * s >= 0 for x in d):
            return t
    return -1


def barycentric_value(verts: np.ndarray, tri: np.ndarray, z: np.ndarray, p: np.ndarray) -> float:
    a, b, c = verts[tri]
    m = np.array([[b[0] - a[0], c[0] - a[0]], [b[1] - a[1], c[1] - a[1]]])
    wb, wc = np.linalg.solve(m, p - a)
    za, zb, zc = z[tri]
    return float(za + wb * (zb - za) + wc * (zc - za))


def boundary_edges(tris: np.ndarray) -> list[tuple[int, int]]:
    edges = [tuple(sorted((int(t[k]), int(t[(k + 1) % 3])))) for t in tris for k in range(3)]
    count = Counter(edges)
    return [e for e in edges if count[e] == 1]


def brute_nearest_boundary(
    verts: np.ndarray, tris: np.ndarray, z: np.ndarray, p: np.ndarray
) -> tuple[float, float]:
    """(distance, value) at the closest point of the boundary edges."""
    best = (np.inf, np.nan)
    for u, v in boundary_edges(tris):
        a, b = verts[u], verts[v]
        e = b - a
        t = float(np.clip(np.dot(p - a, e) / np.dot(e, e), 0.0, 1.0))
        d = float(np.hypot(*(p - (a + t * e))))
        if d < best[0]:
            best = (d, float(z[u] + t * (z[v] - z[u])))
    return best


def grid_mesh(n: int, origin: tuple[float, float] = (0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """n x n unit squares, two triangles each."""
    i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1))
    verts = np.column_stack([i.ravel() + origin[0], j.ravel() + origin[1]]).astype(float)
    tris = []
    for y in range(n):
        for x in range(n):
            a, b, c, d = (
                y * (n + 1) + x,
                y * (n + 1) + x + 1,
                (y + 1) * (n + 1) + x + 1,
                (y + 1) * (n + 1) + x,
            )
            tris += [[a, b, c], [a, c, d]]
    return verts, np.array(tris, dtype=np.int64)


# --- strategies ------------------------------------------------------------------------------

# Few distinct values: duplicates and distances exactly equal to tol are common.
lattice = st.integers(-6, 6).map(lambda v: v * 0.25)
coords = st.one_of(lattice, st.floats(-3, 3, allow_nan=False))
point_arrays = st.lists(st.tuples(coords, coords), max_size=60).map(
    lambda p: np.array(p, dtype=np.float64).reshape(-1, 2)
)
tolerances = st.one_of(
    st.just(0.0), st.just(0.25), st.just(0.5), st.floats(kernels.TOLERANCE_MIN, 2)
)


# --- merge_close -----------------------------------------------------------------------------


@given(point_arrays, tolerances)
def test_merge_close_is_the_definition(xy: np.ndarray, tol: float) -> None:
    leader = kernels.merge_close(xy, tol)
    assert leader.dtype == np.int64 and leader.shape == (len(xy),)
    np.testing.assert_array_equal(leader, brute_merge(xy, tol))
    if len(xy):
        d2, same = pair_d2(xy, xy)
        assert within(d2[np.arange(len(xy)), leader], same[np.arange(len(xy)), leader], tol).all()
        lead = np.flatnonzero(leader == np.arange(len(xy)))
        close = within(d2[np.ix_(lead, lead)], same[np.ix_(lead, lead)], tol)
        assert not (close & ~np.eye(len(lead), dtype=bool)).any()


def test_merge_close_random_utm_against_brute_force() -> None:
    rng = np.random.default_rng(7)
    xy = np.round(rng.uniform(0, 2, (1500, 2)), 2) + [512_345.0, 5_012_345.0]
    for tol in (0.0, 0.01, 0.015, 0.05):
        np.testing.assert_array_equal(kernels.merge_close(xy, tol), brute_merge(xy, tol))


def test_a_tolerance_whose_square_underflows_is_refused() -> None:
    # Found by hypothesis: tol 1.4e-163 and points 1.1e-162 apart; squared, both are 0.
    xy = np.array([[0.0, 0.0], [1.1e-162, 0.0]])
    for call in (kernels.merge_close, kernels.crowded):
        with pytest.raises(InputError, match="tol must be 0 or at least"):
            call(xy, 1.4e-163)
    with pytest.raises(InputError, match="tol must be 0 or at least"):
        kernels.nearest_within(xy, xy, 1.4e-163)
    assert kernels.merge_close(xy, kernels.TOLERANCE_MIN).tolist() == [0, 0]
    apart = np.array([[0.0, 0.0], [4 * kernels.TOLERANCE_MIN, 0.0]])
    assert kernels.merge_close(apart, kernels.TOLERANCE_MIN).tolist() == [0, 1]


def test_merge_close_edge_cases() -> None:
    assert kernels.merge_close(np.empty((0, 2)), 1.0).shape == (0,)
    assert kernels.merge_close([], 0.0).dtype == np.int64
    xy = np.array([[0.0, 0.0], [0.0, 0.0], [-0.0, 0.0], [1e-300, 0.0], [3.0, 4.0]])
    assert kernels.merge_close(xy, 0.0).tolist() == [0, 0, 0, 3, 4]
    assert kernels.merge_close(xy, 5.0).tolist() == [0, 0, 0, 0, 0]
    assert kernels.merge_close(xy, 4.999).tolist() == [0, 0, 0, 0, 4]
    # Clustering follows input order and is not transitive.
    chain = np.array([[0.0, 0.0], [0.9, 0.0], [1.8, 0.0], [0.95, 0.1]])
    assert kernels.merge_close(chain, 1.0).tolist() == [0, 0, 2, 0]


def test_merge_close_accepts_fortran_order_and_integers() -> None:
    xy = np.asfortranarray(np.array([[0, 0], [10, 0], [0, 1], [10, 1]]))
    assert kernels.merge_close(xy, 1).tolist() == [0, 1, 0, 1]


@given(point_arrays, tolerances)
def test_crowded_is_the_definition_and_merges_alike(xy: np.ndarray, tol: float) -> None:
    mask = kernels.crowded(xy, tol)
    assert mask.dtype == bool and mask.shape == (len(xy),)
    if len(xy):
        d2, same = pair_d2(xy, xy)
        close = within(d2, same, tol) & ~np.eye(len(xy), dtype=bool)
        np.testing.assert_array_equal(mask, close.any(axis=1))
    # merge_close of the crowded points alone, spread back, is merge_close of all.
    picked = np.flatnonzero(mask)
    spread = np.arange(len(xy))
    spread[picked] = picked[kernels.merge_close(xy[picked], tol)]
    np.testing.assert_array_equal(spread, kernels.merge_close(xy, tol))


# --- nearest_within --------------------------------------------------------------------------


@given(point_arrays, point_arrays, tolerances)
def test_nearest_within_is_brute_force(ref: np.ndarray, q: np.ndarray, tol: float) -> None:
    got = kernels.nearest_within(ref, q, tol)
    assert got.dtype == np.int64 and got.shape == (len(q),)
    np.testing.assert_array_equal(got, brute_nearest(ref, q, tol))


def test_nearest_within_edge_cases() -> None:
    ref = np.array([[2.0, 0.0], [0.0, 0.0], [1.0, 1.0], [0.0, 0.0]])
    q = np.array([[1.0, 0.0], [0.0, 0.0], [10.0, 10.0], [0.0, 1e-9]])
    assert kernels.nearest_within(ref, q, 1.0).tolist() == [0, 1, -1, 1]
    assert kernels.nearest_within(ref, q, 0.0).tolist() == [-1, 1, -1, -1]
    assert kernels.nearest_within(np.empty((0, 2)), q, 1.0).tolist() == [-1] * 4
    assert kernels.nearest_within(ref, np.empty((0, 2)), 1.0).shape == (0,)


# --- triangle_regions ------------------------------------------------------------------------


@st.composite
def soups(draw: Any) -> tuple[np.ndarray, np.ndarray]:
    n = draw(st.integers(3, 10))
    tris = draw(
        st.lists(st.lists(st.integers(0, n - 1), min_size=3, max_size=3, unique=True), max_size=25)
    )
    barriers = draw(st.lists(st.lists(st.integers(0, n + 2), min_size=2, max_size=2), max_size=10))
    return (
        np.array(tris, dtype=np.int64).reshape(-1, 3),
        np.array(barriers, dtype=np.int64).reshape(-1, 2),
    )


@given(soups())
def test_triangle_regions_is_union_find(case: tuple[np.ndarray, np.ndarray]) -> None:
    tris, barriers = case
    got = kernels.triangle_regions(tris, barriers)
    assert got.dtype == np.int64 and got.shape == (len(tris),)
    np.testing.assert_array_equal(got, brute_regions(tris, barriers))


def test_triangle_regions_coastline_splits_grid() -> None:
    verts, tris = grid_mesh(6)
    # A "coastline" along y = 3, given as edges in both directions.
    line = [[3 * 7 + x, 3 * 7 + x + 1] for x in range(6)]
    line[2] = line[2][::-1]
    labels = kernels.triangle_regions(tris, np.array(line))
    centroid_y = verts[tris].mean(axis=1)[:, 1]
    np.testing.assert_array_equal(labels, (centroid_y > 3).astype(np.int64))
    assert kernels.triangle_regions(tris, []).tolist() == [0] * len(tris)
    assert kernels.triangle_regions(np.empty((0, 3), dtype=np.int64), []).shape == (0,)


def test_triangle_regions_labels_by_lowest_triangle() -> None:
    tris = np.array([[10, 11, 12], [0, 1, 2], [11, 12, 13], [1, 2, 3], [0, 5, 6]])
    assert kernels.triangle_regions(tris, np.empty((0, 2), dtype=np.int64)).tolist() == [
        0,
        1,
        0,
        1,
        2,
    ]


# --- interpolate -----------------------------------------------------------------------------


@st.composite
def meshes(draw: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    n = draw(st.integers(3, 10))
    verts = np.array(
        draw(st.lists(st.tuples(st.integers(0, 5), st.integers(0, 5)), min_size=n, max_size=n)),
        dtype=np.float64,
    )
    tris = draw(
        st.lists(st.lists(st.integers(0, n - 1), min_size=3, max_size=3, unique=True), max_size=10)
    )
    z = np.array(draw(st.lists(st.floats(-50, 50), min_size=n, max_size=n)))
    half = st.integers(-2, 13).map(lambda v: v * 0.5)
    q = draw(
        st.lists(
            st.tuples(st.one_of(half, st.floats(-1, 7)), st.one_of(half, st.floats(-1, 7))),
            min_size=1,
            max_size=25,
        )
    )
    return verts, np.array(tris, dtype=np.int64).reshape(-1, 3), z, np.array(q)


@given(meshes())
def test_interpolate_is_brute_force(case: tuple[np.ndarray, ...]) -> None:
    verts, tris, z, q = case
    values, found = kernels.interpolate(verts, tris, z, q)
    assert values.dtype == np.float64 and found.dtype == np.int64
    for k, p in enumerate(q):
        t = brute_locate(verts, tris, p)
        assert found[k] == t, k
        if t < 0:
            assert np.isnan(values[k])
            continue
        corner = [v for v in tris[t] if (verts[v] == p).all()]
        if corner:
            assert values[k] == z[corner[0]]  # exactly
        else:
            want = barycentric_value(verts, tris[t], z, p)
            assert abs(values[k] - want) <= 1e-9 * (1 + abs(want)), (k, values[k], want)


@given(meshes())
def test_interpolate_nearest_is_brute_force(case: tuple[np.ndarray, ...]) -> None:
    verts, tris, z, q = case
    values, found = kernels.interpolate(verts, tris, z, q, outside="nearest")
    areas = [exact.orient2d(*verts[t]) for t in tris]
    proper = tris[[a != 0 for a in areas]].reshape(-1, 3)
    for k in np.flatnonzero(found < 0):
        d, want = brute_nearest_boundary(verts, proper, z, q[k])
        if np.isfinite(d):
            assert abs(values[k] - want) <= 1e-9 * (1 + abs(want)), (k, values[k], want)
        else:
            assert np.isnan(values[k])


def test_interpolate_vertices_edges_outside() -> None:
    verts = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    tris = np.array([[0, 1, 2], [1, 2, 3]])  # the second one clockwise
    z = np.array([0.1, 0.7, 0.3, 10.0])
    q = np.array([[0, 0], [1, 0], [1, 1], [0.5, 0.5], [0.5, 0], [0.25, 0.25], [2, 2], [1, -1]])
    values, found = kernels.interpolate(verts, tris, z, q)
    assert values[:3].tolist() == [0.1, 0.7, 10.0]
    assert found.tolist() == [0, 0, 1, 0, 0, 0, -1, -1]
    np.testing.assert_allclose(values[3:6], [0.5, 0.4, 0.1 + 0.25 * 0.6 + 0.25 * 0.2])
    assert np.isnan(values[6:]).all()
    values, found = kernels.interpolate(verts, tris, z, q, outside="nearest")
    assert found[6:].tolist() == [-1, -1]
    assert values[6] == 10.0 and values[7] == 0.7


def test_interpolate_reproduces_planes_and_vertices_near_utm() -> None:
    origin = (512_345.125, 5_012_345.375)
    verts, tris = grid_mesh(8, origin)

    def plane(p: np.ndarray) -> np.ndarray:
        return 3.0 + 0.5 * (p[:, 0] - origin[0]) - 0.25 * (p[:, 1] - origin[1])

    z = plane(verts)
    rng = np.random.default_rng(3)
    q = rng.uniform(-1, 9, (2000, 2)) + origin
    values, found = kernels.interpolate(verts, tris, z, q, outside="nearest")
    local = q - origin
    inside = ((local >= 0) & (local <= 8)).all(axis=1)
    np.testing.assert_array_equal(found >= 0, inside)
    np.testing.assert_allclose(values, plane(np.clip(local, 0, 8) + origin), rtol=0, atol=1e-9)
    rough = rng.normal(size=len(verts))
    at_vertices, on = kernels.interpolate(verts, tris, rough, verts)
    assert (on >= 0).all()
    np.testing.assert_array_equal(at_vertices, rough)


def test_interpolate_hole_nearest() -> None:
    verts, tris = grid_mesh(4)
    centroid = verts[tris].mean(axis=1)
    tris = tris[~((centroid > 1) & (centroid < 3)).all(axis=1)]  # land from (1,1) to (3,3)
    z = 3.0 + 2.0 * verts[:, 0] - verts[:, 1]
    q = np.array([[2.0, 1.5], [2.9, 2.0], [2.0, 2.0]])
    values, found = kernels.interpolate(verts, tris, z, q, outside="nearest")
    assert found.tolist() == [-1, -1, -1]
    np.testing.assert_allclose(values[:2], [3 + 4 - 1, 3 + 6 - 2])
    assert np.isfinite(values[2])
    values, _ = kernels.interpolate(verts, tris, z, q)
    assert np.isnan(values).all()


def test_interpolate_empty_and_nan_z() -> None:
    values, found = kernels.interpolate(np.empty((0, 2)), [], [], [[0.0, 0.0]], outside="nearest")
    assert np.isnan(values[0]) and found[0] == -1
    values, found = kernels.interpolate([[0.0, 0.0]], [], [1.0], np.empty((0, 2)))
    assert values.shape == found.shape == (0,)
    verts = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    values, _ = kernels.interpolate(verts, [[0, 1, 2]], [np.nan, 1, 2], [[0.0, 1.0], [0.2, 0.2]])
    assert values[0] == 2.0 and np.isnan(values[1])


# --- input errors ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: kernels.merge_close(np.zeros((3, 3)), 1.0), r"xy must have shape \(N, 2\)"),
        (lambda: kernels.merge_close([[0, 0], [np.nan, 1]], 1.0), r"xy\[1\] is not finite"),
        (lambda: kernels.merge_close([[0, 0]], -1.0), r"tol must be finite and >= 0"),
        (lambda: kernels.merge_close([[0, 0]], np.inf), r"tol must be finite"),
        (lambda: kernels.merge_close([[0, 0]], "x"), r"tol must be a number"),
        (lambda: kernels.merge_close([["a", "b"]], 1.0), r"xy must be numeric"),
        (lambda: kernels.nearest_within([[0, 0]], [[0, np.inf]], 1.0), r"query_xy\[0\]"),
        (lambda: kernels.nearest_within([[0]], [[0, 0]], 1.0), r"ref_xy must have shape"),
        (
            lambda: kernels.triangle_regions([[0, 1, 2]], [[0, 1], [2, 3], [4, 5], [-1, 2]]),
            r"barrier_edges\[3\] refers to vertex -1, out of range",
        ),
        (lambda: kernels.triangle_regions([[0, 1, 2], [0, 1, 1]], []), r"triangles\[1\] repeats"),
        (lambda: kernels.triangle_regions([[0.0, 1.0, 2.0]], []), r"triangles must hold integer"),
        (
            lambda: kernels.triangle_regions(np.array([[0, 1, 2**63]], dtype=np.uint64), []),
            r"triangles\[0\] refers to vertex 9223372036854775808, out of range",
        ),
        (
            lambda: kernels.interpolate(
                [[0, 0], [1, 0], [0, 1]], [[0, 1, 2], [0, 1, 99]], [0, 0, 0], [[0, 0]]
            ),
            r"triangles\[1\] refers to vertex 99, out of range of 3",
        ),
        (
            lambda: kernels.interpolate([[0, 0], [1, 0], [0, 1]], [[0, 1, 2]], [0, 0], [[0, 0]]),
            r"z must have shape \(3,\)",
        ),
        (
            lambda: kernels.interpolate(
                [[0, 0], [1, 0], [0, 1]], [[0, 1, 2]], [0, 0, 0], [[0, 0]], outside="zero"
            ),
            r"outside must be 'nan' or 'nearest'",
        ),
    ],
)
def test_input_errors_name_the_problem(call: Any, message: str) -> None:
    with pytest.raises(InputError, match=message):
        call()


def test_input_error_is_a_value_error() -> None:
    with pytest.raises(ValueError):
        kernels.merge_close([[0, 0]], -1)


def test_surface_values_are_delaunay_then_interpolate() -> None:
    # Lattice points (cocircular, with duplicates) and queries on vertices, on edges,
    # inside and beyond the hull, at UTM-sized coordinates.
    rng = np.random.default_rng(3)
    pts = rng.integers(0, 15, (300, 2)).astype(float) + [500_000.0, 4_000_000.0]
    z = rng.normal(-10.0, 3.0, len(pts))
    queries = rng.integers(-8, 46, (400, 2)).astype(float) * 0.5 + [500_000.0, 4_000_000.0]
    tin = tin_refine.delaunay(pts)
    expected, _ = kernels.interpolate(tin.vertices, tin.triangles, z, queries, outside="nearest")
    got = kernels.surface_values(pts, z, queries)
    assert np.isfinite(got).all()
    np.testing.assert_array_equal(got.view(np.int64), expected.view(np.int64))
    with pytest.raises(InputError, match="z must have shape"):
        kernels.surface_values(pts, z[:-1], queries)
