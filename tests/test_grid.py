"""The gridding kernel (``tin_refine.kernels.grid_tin``) and ``products.grid.grid_surface``,
numpy only: exact vertex values, linearity inside triangles, nodata exactly outside the
domain (a land hole and outside the hull), one owner per cell, the flag and uncertainty;
the one-pass kernel bands against the former numpy evaluation (:func:`reference_bands`)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tin_refine import _core, kernels
from tin_refine.errors import InputError
from tin_refine.products.grid import (
    FLAG_EXTRAPOLATED,
    FLAG_INTERPOLATED,
    FLAG_MEASURED,
    FLAG_NODATA,
    S44_ORDERS,
    UncertaintyModel,
    grid_surface,
)
from tin_refine.products.uncertainty import InterpolationModel
from tin_refine.survey import VERTEX_SOURCES, SurfaceTin

ORIGIN = np.array([370_000.0, 4_250_000.0])  # UTM 18N magnitudes


def lattice(n: int, h: float, origin=ORIGIN, hole=None):
    """n×n squares of side h split along alternating diagonals (CCW); ``hole`` =
    (lo, hi) in lattice units drops the triangles whose centroid is inside that square."""
    i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1))
    vertices = origin + h * np.column_stack([i.ravel(), j.ravel()]).astype(np.float64)
    tris = []
    for jj in range(n):
        for ii in range(n):
            a, b = jj * (n + 1) + ii, jj * (n + 1) + ii + 1
            c, d = b + n + 1, a + n + 1
            tris += [[a, b, c], [a, c, d]] if (ii + jj) % 2 == 0 else [[a, b, d], [b, c, d]]
    tris = np.array(tris, dtype=np.int64)
    if hole is not None:
        centroid = (vertices[tris].mean(axis=1) - origin) / h
        lo, hi = hole
        inside = (centroid > lo).all(axis=1) & (centroid < hi).all(axis=1)
        tris = tris[~inside]
    return vertices, tris


def closed_owners(vertices, tris, q):
    """Triangles whose closed area holds q (float64 orientation; the test points are on a
    dyadic lattice, so these products are exact)."""
    a, b, c = (vertices[tris[:, k]] for k in range(3))

    def orient(p, r, s):
        return (r[:, 0] - p[:, 0]) * (s[1] - p[:, 1]) - (r[:, 1] - p[:, 1]) * (s[0] - p[:, 0])

    d = np.stack([orient(a, b, q), orient(b, c, q), orient(c, a, q)])
    return np.flatnonzero((d >= 0).all(axis=0))


def barycentric(corners, z, q):
    e1, e2, eq = corners[1] - corners[0], corners[2] - corners[0], q - corners[0]
    det = e1[0] * e2[1] - e1[1] * e2[0]
    wb = (eq[0] * e2[1] - eq[1] * e2[0]) / det
    wc = (e1[0] * eq[1] - e1[1] * eq[0]) / det
    return z[0] + wb * (z[1] - z[0]) + wc * (z[2] - z[0])


def centres(x0, y_top, cell, nx, ny):
    x = x0 + (np.arange(nx) + 0.5) * cell
    y = y_top - (np.arange(ny) + 0.5) * cell
    return np.meshgrid(x, y)


@pytest.mark.parametrize("seed", range(4))
def test_kernel_against_brute_force(seed):
    rng = np.random.default_rng(seed)
    h = 4.0
    vertices, tris = lattice(6, h, hole=(2, 4))
    vertices = vertices + rng.integers(-3, 4, vertices.shape) / 8.0  # still CCW, dyadic
    z = rng.uniform(-40, 0, len(vertices))
    cell = 0.5
    x0, y_top = ORIGIN[0] - 2.0, ORIGIN[1] + 6 * h + 2.0
    nx = ny = int((6 * h + 4) / cell)
    out = kernels.grid_tin(vertices, tris, z, np.ones(len(vertices), bool), x0, y_top, cell, nx, ny)
    assert out["values"].dtype == np.float32 and out["values"].shape == (ny, nx)
    assert out["triangle"].dtype == np.int32
    gx, gy = centres(x0, y_top, cell, nx, ny)
    for j in range(0, ny, 3):
        for i in range(nx):
            q = np.array([gx[j, i], gy[j, i]])
            owners = closed_owners(vertices, tris, q)
            t = out["triangle"][j, i]
            # nodata exactly outside the closed union of the triangles (hull and hole)
            assert (t == -1) == (owners.size == 0), q - ORIGIN
            assert np.isnan(out["values"][j, i]) == (owners.size == 0)
            if t < 0:
                continue
            assert t in owners
            want = barycentric(vertices[tris[t]], z[tris[t]], q)
            assert out["values"][j, i] == pytest.approx(want, rel=1e-6, abs=1e-5)


def test_vertex_values_are_exact_and_hole_is_nodata():
    vertices, tris = lattice(8, 2.0, hole=(3, 5))
    z = np.sin(np.arange(len(vertices)) * 0.37) * 40.0
    cell = 1.0  # centres fall on every vertex
    x0, y_top = ORIGIN[0] - 0.5, ORIGIN[1] + 16.5
    out = kernels.grid_tin(vertices, tris, z, np.ones(len(vertices), bool), x0, y_top, cell, 17, 17)
    col = np.rint((vertices[:, 0] - x0) / cell - 0.5).astype(int)
    row = np.rint((y_top - vertices[:, 1]) / cell - 0.5).astype(int)
    used = np.isin(np.arange(len(vertices)), tris)
    got = out["values"][row, col]
    np.testing.assert_array_equal(got[used], z[used].astype(np.float32))
    assert (out["measured_distance"][row[used], col[used]] == 0).all()
    # strictly inside the hole (lattice units 3..5 = 6..10 m): nodata; on its rim: data
    gx, gy = centres(x0, y_top, cell, 17, 17)
    lx, ly = (gx - ORIGIN[0]) / 2.0, (gy - ORIGIN[1]) / 2.0
    in_hole = (lx > 3) & (lx < 5) & (ly > 3) & (ly < 5)
    np.testing.assert_array_equal(np.isnan(out["values"]), in_hole)
    np.testing.assert_array_equal(out["triangle"] == -1, in_hole)


def test_planes_are_reproduced_and_cells_outside_hull_are_nan():
    vertices, tris = lattice(5, 10.0)
    plane = lambda x, y: -3.0 + 0.02 * (x - ORIGIN[0]) - 0.05 * (y - ORIGIN[1])
    z = plane(vertices[:, 0], vertices[:, 1])
    cell = 1.3
    x0, y_top, nx, ny = ORIGIN[0] - 7.0, ORIGIN[1] + 57.0, 50, 50
    out = kernels.grid_tin(
        vertices, tris, z, np.zeros(len(vertices), bool), x0, y_top, cell, nx, ny
    )
    gx, gy = centres(x0, y_top, cell, nx, ny)
    inside = (gx >= ORIGIN[0]) & (gx <= ORIGIN[0] + 50) & (gy >= ORIGIN[1]) & (gy <= ORIGIN[1] + 50)
    np.testing.assert_array_equal(~np.isnan(out["values"]), inside)
    np.testing.assert_allclose(out["values"][inside], plane(gx, gy)[inside], atol=2e-5)
    # no sounding anywhere: no distance
    assert np.isnan(out["measured_distance"]).all()


def test_shared_edges_and_vertices_have_exactly_one_owner():
    # Centres on every vertex, edge midpoint and diagonal of a unit lattice.
    vertices, tris = lattice(4, 1.0, origin=np.zeros(2))
    z = vertices[:, 0] * 2 - vertices[:, 1]
    out = kernels.grid_tin(vertices, tris, z, np.ones(len(vertices), bool), -0.25, 4.25, 0.5, 9, 9)
    assert (out["triangle"] >= 0).all()  # boundary centres are inside too
    gx, gy = centres(-0.25, 4.25, 0.5, 9, 9)
    np.testing.assert_allclose(out["values"], 2 * gx - gy, atol=1e-6)
    # Threads change nothing.
    one = kernels.grid_tin(
        vertices, tris, z, np.ones(len(vertices), bool), -0.25, 4.25, 0.5, 9, 9, threads=1
    )
    np.testing.assert_array_equal(one["triangle"], out["triangle"])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"cell": 0.0}, "cell must be > 0"),
        ({"cell": float("nan")}, "cell must be finite"),
        ({"nx": -1}, "nx must be an integer"),
        ({"z": np.zeros(2)}, "z must have shape"),
        ({"measured": np.zeros(5, bool)}, "measured must have shape"),
        ({"triangles": np.array([[0, 1, 7]])}, "out of range"),
    ],
)
def test_kernel_input_errors(kwargs, match):
    args = {
        "vertices": np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]),
        "triangles": np.array([[0, 1, 2]]),
        "z": np.zeros(3),
        "measured": np.ones(3, bool),
        "x0": 0.0,
        "y_top": 1.0,
        "cell": 0.1,
        "nx": 10,
        "ny": 10,
    }
    args.update(kwargs)
    with pytest.raises(InputError, match=match):
        kernels.grid_tin(**args)


def surface(hole=(2, 4), sounding_every=2) -> SurfaceTin:
    vertices, tris = lattice(6, 10.0, hole=hole)
    z = -5.0 - 0.1 * (vertices[:, 0] - ORIGIN[0]) - 0.05 * (vertices[:, 1] - ORIGIN[1])
    source = np.full(len(vertices), VERTEX_SOURCES.index("steiner"), dtype=np.uint8)
    source[::sounding_every] = VERTEX_SOURCES.index("sounding")
    return SurfaceTin(
        vertices=vertices,
        z=z,
        source=source,
        triangles=tris,
        constraint_edges=np.empty((0, 2), np.int64),
        constraint_kind=np.empty(0, np.uint8),
        crs="EPSG:32618",
        vertical_datum="MLLW",
    )


def test_grid_surface_geometry_flag_and_uncertainty():
    tin = surface()
    grid = grid_surface(tin, 2.0)
    assert grid.geotransform == (ORIGIN[0], 2.0, 0.0, ORIGIN[1] + 60.0, 0.0, -2.0)
    assert grid.shape == (30, 30)
    assert grid.elevation.dtype == np.float32 and grid.uncertainty.dtype == np.float32
    assert grid.flag.dtype == np.uint8
    valid = ~np.isnan(grid.elevation)
    np.testing.assert_array_equal(grid.flag == FLAG_NODATA, ~valid)
    np.testing.assert_array_equal(np.isnan(grid.uncertainty), ~valid)
    assert set(np.unique(grid.flag[valid])) == {FLAG_MEASURED, FLAG_INTERPOLATED}
    # The hole (20..40 m) is nodata.
    x, y = grid.cell_centres()
    hole = np.outer(
        (y > ORIGIN[1] + 20) & (y < ORIGIN[1] + 40), (x > ORIGIN[0] + 20) & (x < ORIGIN[0] + 40)
    )
    assert not valid[hole].any()
    # Cells holding a sounding are measured-adjacent; the total is at least its
    # interpolation part, and at least the smallest S-44 allowance of the vertices.
    a = S44_ORDERS["1a"][0]
    assert (grid.uncertainty[valid] >= grid.interpolation_uncertainty[valid] - 1e-6).all()
    assert (grid.uncertainty[valid] >= a - 1e-6).all()
    soundings = tin.vertices[tin.source == 0]
    col = np.floor((soundings[:, 0] - grid.x0) / grid.cell).astype(int)
    row = np.floor((grid.y_top - soundings[:, 1]) / grid.cell).astype(int)
    keep = (col < grid.nx) & (row < grid.ny) & valid[np.minimum(row, 29), np.minimum(col, 29)]
    assert (grid.flag[row[keep], col[keep]] == FLAG_MEASURED).all()
    # std is the 95 % figure over 1.96; depth is -elevation
    np.testing.assert_allclose(grid.std[valid], grid.uncertainty[valid] / 1.959964, rtol=1e-6)
    np.testing.assert_array_equal(grid.depth[valid], -grid.elevation[valid])


GIVEN = InterpolationModel(nugget=0.01, scale=0.002, exponent=1.3, coverage=2.0, max_distance=25.0)


def test_uncertainty_is_the_soundings_own_at_a_sounding_and_grows_away_from_it():
    tin = surface(hole=None, sounding_every=1_000_000)  # vertex 0 only is a sounding
    model = UncertaintyModel(order="special", interpolation=GIVEN)
    grid = grid_surface(tin, 1.0, model=model)
    a, b = S44_ORDERS["special"]
    # The cell whose centre is nearest vertex 0 (the grid's south-west corner): its
    # interpolation part is small, its total about the vertex's S-44 allowance.
    u, ui = grid.uncertainty[-1, 0], grid.interpolation_uncertainty[-1, 0]
    tvu = math.sqrt(a * a + (b * -tin.z[0]) ** 2)
    assert ui < 0.5 and u >= tvu - 0.05
    assert grid.flag[-1, 0] == FLAG_MEASURED
    # Farther than 25 m from the only sounding: extrapolated, no uncertainty.
    x, y = grid.cell_centres()
    far = np.hypot(x[None, :] - tin.vertices[0, 0], y[:, None] - tin.vertices[0, 1]) > 27.0
    assert (grid.flag[far] == FLAG_EXTRAPOLATED).all()
    assert np.isnan(grid.uncertainty[far]).all() and not np.isnan(grid.elevation[far]).any()
    near = grid.flag == FLAG_INTERPOLATED
    assert grid.interpolation_uncertainty[near].max() > ui


def test_a_cell_on_a_sounding_has_no_interpolation_uncertainty():
    tin = surface(hole=None, sounding_every=1)
    grid = grid_surface(tin, 10.0, bounds=(ORIGIN[0] - 5, ORIGIN[1] - 5, ORIGIN[0] + 65,
                                           ORIGIN[1] + 65), model=UncertaintyModel(interpolation=GIVEN))  # fmt: skip
    # Centres on the 10 m lattice vertices: every one is a sounding.
    assert (grid.interpolation_uncertainty[grid.valid] == 0).all()
    a, b = S44_ORDERS["1a"]
    depth = np.maximum(-grid.elevation[grid.valid].astype(np.float64), 0)
    np.testing.assert_allclose(grid.uncertainty[grid.valid], np.sqrt(a * a + (b * depth) ** 2),
                               rtol=1e-5)  # fmt: skip


def test_stated_uncertainty_replaces_the_allowance():
    tin = surface(hole=None, sounding_every=1)
    stated = np.full(tin.n_vertices, np.nan)
    stated[::3] = 0.05
    from dataclasses import replace

    tin = replace(tin, uncertainty=stated)
    grid = grid_surface(tin, 10.0, bounds=(ORIGIN[0] - 5, ORIGIN[1] - 5, ORIGIN[0] + 65,
                                           ORIGIN[1] + 65), model=UncertaintyModel(interpolation=GIVEN))  # fmt: skip
    assert (grid.stated_vertices, grid.allowance_vertices) == (17, 32)
    col = np.rint((tin.vertices[:, 0] - grid.x0) / 10 - 0.5).astype(int)
    row = np.rint((grid.y_top - tin.vertices[:, 1]) / 10 - 0.5).astype(int)
    np.testing.assert_allclose(grid.uncertainty[row[::3], col[::3]], 0.05, rtol=1e-6)
    assert (grid.uncertainty[row[1::3], col[1::3]] >= 0.5 - 1e-6).all()
    assert "17 vertices with the uncertainty their input states" in grid.describe_uncertainty()


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"cell": 0}, "finite and > 0"),
        ({"cell": "x"}, "must be a number"),
        ({"cell": None}, "cell size is needed"),
        ({"cell": 1e-6}, "too large"),
        ({"cell": 1.0, "bounds": (1, 1, 0, 0)}, "bounds must be"),
    ],
)
def test_grid_surface_refuses_bad_geometry(kwargs, match):
    with pytest.raises(InputError, match=match):
        grid_surface(surface(), **kwargs)


def test_bounds_give_the_exact_origin():
    grid = grid_surface(
        surface(), 3.0, bounds=(ORIGIN[0] + 1, ORIGIN[1] + 2, ORIGIN[0] + 31, ORIGIN[1] + 20)
    )
    assert grid.geotransform[0] == ORIGIN[0] + 1 and grid.geotransform[3] == ORIGIN[1] + 20
    assert grid.shape == (6, 10)


# ------------------------------------------- one-pass bands vs a separate numpy evaluation


def reference_bands(tin: SurfaceTin, grid, model: UncertaintyModel):
    """The uncertainty bands and flag of the module notes evaluated apart in numpy from the
    kernel's ``triangle`` band: distances to the nearest sounding cell by brute force,
    barycentric weights by the textbook formula."""
    measured = tin.source == VERTEX_SOURCES.index("sounding")
    raster = kernels.grid_tin(
        tin.vertices, tin.triangles, tin.z, measured, grid.x0, grid.y_top, grid.cell,
        grid.nx, grid.ny,
    )  # fmt: skip
    elevation, owner = raster["values"], raster["triangle"]
    m = grid.interpolation
    a, b = model.a, model.b
    own = np.where(
        np.isfinite(tin.uncertainty) if tin.uncertainty is not None else False,
        tin.uncertainty if tin.uncertainty is not None else 0.0,
        np.sqrt(a * a + (b * np.maximum(-tin.z, 0)) ** 2),
    )
    xy = tin.vertices[measured]
    fx = (xy[:, 0] - grid.x0) / grid.cell
    fy = (grid.y_top - xy[:, 1]) / grid.cell
    inside = (fx >= 0) & (fx <= grid.nx) & (fy >= 0) & (fy <= grid.ny)
    col = np.minimum(np.floor(fx), grid.nx - 1)  # the east and south edges are the grid's
    row = np.minimum(np.floor(fy), grid.ny - 1)
    sites = np.column_stack([col[inside], row[inside]])
    jj, ii = np.mgrid[0 : grid.ny, 0 : grid.nx]
    d2 = np.full(elevation.shape, np.inf)
    for c, r in sites:
        d2 = np.minimum(d2, (ii - c) ** 2 + (jj - r) ** 2)
    valid = owner >= 0
    extrapolated = valid & ~(d2 * grid.cell**2 <= m.max_distance**2)
    flag = np.where(valid, np.uint8(FLAG_INTERPOLATED), np.uint8(FLAG_NODATA))
    flag[extrapolated] = FLAG_EXTRAPOLATED
    flag[valid & (d2 <= 2)] = FLAG_MEASURED
    total = np.full(elevation.shape, np.nan)
    interp = np.full(elevation.shape, np.nan)
    x, y = grid.cell_centres()
    for j, i in zip(*np.nonzero(valid & ~extrapolated)):
        tri = tin.triangles[owner[j, i]]
        c = tin.vertices[tri]
        q = np.array([x[i], y[j]])
        lam1 = min(max(barycentric(c, np.array([0.0, 1, 0]), q), 0.0), 1.0)
        lam2 = min(max(barycentric(c, np.array([0.0, 0, 1]), q), 0.0), 1.0 - lam1)
        lam = np.array([1 - lam1 - lam2, lam1, lam2])
        var = 2 * (lam * m.gamma(np.hypot(*(c - q).T))).sum()
        for k, n in ((0, 1), (1, 2), (2, 0)):
            var -= 2 * lam[k] * lam[n] * m.gamma(np.hypot(*(c[k] - c[n])))
        interp[j, i] = m.coverage * math.sqrt(max(var, 0.0))
        total[j, i] = math.hypot((lam * own[tri]).sum(), interp[j, i])
    return elevation, total, interp, flag


def assert_matches_reference(tin: SurfaceTin, grid, model: UncertaintyModel) -> None:
    elevation, total, interp, flag = reference_bands(tin, grid, model)
    np.testing.assert_array_equal(grid.elevation, elevation)
    np.testing.assert_array_equal(grid.flag, flag)
    for got, want in ((grid.uncertainty, total), (grid.interpolation_uncertainty, interp)):
        np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
        ok = ~np.isnan(want)
        np.testing.assert_allclose(got[ok], want[ok], rtol=2e-5, atol=1e-6)


def random_tin(seed: int, n: int = 400) -> SurfaceTin:
    """The Delaunay TIN of random points at UTM magnitudes, some of them soundings, some
    drying (z > 0), a few duplicates of the grid's cell corners."""
    rng = np.random.default_rng(seed)
    pts = ORIGIN + rng.uniform(0, 200, (n, 2))
    pts[: n // 10] = ORIGIN + rng.integers(0, 50, (n // 10, 2)) * 4.0  # on cell corners
    out = _core.conforming_delaunay(np.unique(pts, axis=0), np.empty((0, 2), np.int64))
    v = out["vertices"]
    z = rng.uniform(-60, 3, len(v))
    source = np.where(
        rng.random(len(v)) < 0.6, VERTEX_SOURCES.index("sounding"), VERTEX_SOURCES.index("steiner")
    ).astype(np.uint8)
    return SurfaceTin(
        vertices=v,
        z=z,
        source=source,
        triangles=out["triangles"],
        constraint_edges=np.empty((0, 2), np.int64),
        constraint_kind=np.empty(0, np.uint8),
        crs="EPSG:32618",
    )


@pytest.mark.parametrize("seed", range(4))
def test_one_pass_bands_match_the_numpy_evaluation_on_random_tins(seed):
    tin = random_tin(seed, n=200)
    order = sorted(S44_ORDERS)[seed % len(S44_ORDERS)]
    given = InterpolationModel(0.01 * seed, 0.003, (0.7, 1.4, 2.5, 3.3)[seed], 1.9 + 0.1 * seed,
                               20.0 + 10 * seed)  # fmt: skip
    model = UncertaintyModel(order=order, interpolation=given)
    for cell, threads in ((4.0, 1), (2.7, 0)):
        grid = grid_surface(tin, cell, model=model, threads=threads)
        assert_matches_reference(tin, grid, model)
    # The fixtures above: a hole and soundings on every other vertex, and a single one.
    for t in (surface(), surface(hole=None, sounding_every=1_000_000)):
        assert_matches_reference(t, grid_surface(t, 3.0, model=model), model)


def test_kernel_bands_are_what_was_asked_for():
    vertices, tris = lattice(4, 2.0)
    z = -np.arange(len(vertices), dtype=np.float64)
    m = np.ones(len(vertices), bool)
    args = (vertices, tris, z, m, ORIGIN[0], ORIGIN[1] + 8.0, 0.5, 16, 16)
    own = np.full(len(vertices), 0.3)
    model = (0.01, 0.002, 1.2, 2.0, 10.0)
    out = kernels.grid_tin(
        *args, bands=("uncertainty", "flag"), model=model, vertex_uncertainty=own
    )
    assert set(out) == {"values", "uncertainty", "interpolation_uncertainty", "flag"}
    assert out["uncertainty"].dtype == np.float32 and out["flag"].dtype == np.uint8
    assert out["flag"].shape == (16, 16) and (out["flag"] != FLAG_NODATA).all()
    assert set(kernels.grid_tin(*args, bands=())) == {"values"}
    assert set(kernels.grid_tin(*args)) == {"values", "triangle", "measured_distance"}
    with pytest.raises(InputError, match="need model"):
        kernels.grid_tin(*args, bands=("uncertainty",))
    with pytest.raises(InputError, match="need vertex_uncertainty"):
        kernels.grid_tin(*args, bands=("uncertainty",), model=model)
    with pytest.raises(InputError, match="unknown band"):
        kernels.grid_tin(*args, bands=("depth",))
    with pytest.raises(InputError, match="finite numbers"):
        kernels.grid_tin(*args, bands=("uncertainty",), model=(0.5, -1, 0.5, 0.01, 1.0),
                         vertex_uncertainty=own)  # fmt: skip
    with pytest.raises(InputError, match="exponent"):
        kernels.grid_tin(*args, bands=("uncertainty",), model=(0.5, 1, 2.0, 2.0, 1.0),
                         vertex_uncertainty=own)  # fmt: skip
    bad = own.copy()
    bad[3] = np.nan
    with pytest.raises(InputError, match=r"vertex_uncertainty\[3\]"):
        kernels.grid_tin(*args, bands=("uncertainty",), model=model, vertex_uncertainty=bad)


def test_a_tin_without_known_soundings_takes_every_vertex_as_data():
    """A TIN whose vertex sources are unknown (read without its vertex layer, as the QGIS
    plugin may): the model is fitted on every vertex, distances are from every vertex,
    and no cell claims a sounding beside it. (It used to be refused: 0 soundings.)"""
    tin = surface(hole=None, sounding_every=1)
    unknown = SurfaceTin(
        vertices=tin.vertices, z=tin.z, triangles=tin.triangles,
        source=np.full(tin.n_vertices, VERTEX_SOURCES.index("steiner"), dtype=np.uint8),
        constraint_edges=tin.constraint_edges, constraint_kind=tin.constraint_kind,
        crs=tin.crs, vertical_datum=tin.vertical_datum,
    )  # fmt: skip
    known, bare = grid_surface(tin, 2.0), grid_surface(unknown, 2.0)
    np.testing.assert_array_equal(known.elevation, bare.elevation)
    assert FLAG_MEASURED in known.flag and FLAG_MEASURED not in bare.flag
    np.testing.assert_array_equal(
        bare.flag == FLAG_INTERPOLATED, np.isin(known.flag, [FLAG_MEASURED, FLAG_INTERPOLATED])
    )
    np.testing.assert_array_equal(known.uncertainty, bare.uncertainty)
    assert "no vertex is known as a sounding" in bare.interpolation.method
