"""``tin_refine.io.read_tin``: a TIN GeoPackage read back equals the TIN written, through
GDAL's Arrow interface and without it, on the fast WKB path and the shapely one; a corner
that is no vertex is named."""

from __future__ import annotations

import numpy as np
import pytest

pyogrio = pytest.importorskip("pyogrio")
shapely = pytest.importorskip("shapely")

import tin_refine
from tin_refine.errors import SurveyError
from tin_refine.io import read_tin as reader
from tin_refine.io import vector
from tin_refine.io.writers import write_tin
from tin_refine.survey import LINE_KINDS, VERTEX_SOURCES, SurfaceTin


def random_tin() -> SurfaceTin:
    rng = np.random.default_rng(4)
    xy = np.round(rng.uniform(0, 500, (400, 2)), 3) + [370_000.0, 4_250_000.0]
    tri = tin_refine.delaunay(xy).triangles
    edges = np.unique(np.sort(tri[:50, :2], axis=1), axis=0)
    return SurfaceTin(
        vertices=xy,
        z=-rng.uniform(2, 30, len(xy)),
        source=rng.integers(0, len(VERTEX_SOURCES), len(xy)).astype(np.uint8),
        triangles=tri,
        constraint_edges=edges,
        constraint_kind=rng.integers(0, len(LINE_KINDS), len(edges)).astype(np.uint8),
        crs="EPSG:32618",
        vertical_datum="MLLW",
    )


def assert_same(a: SurfaceTin, b: SurfaceTin) -> None:
    for name in ("vertices", "z", "source", "triangles", "constraint_edges", "constraint_kind"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.vertical_datum == b.vertical_datum


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    tin = random_tin()
    path = tmp_path_factory.mktemp("read_tin") / "tin.gpkg"
    write_tin(tin, path)
    return tin, path


@pytest.mark.parametrize("arrow", [True, False])
def test_round_trip_with_and_without_arrow(written, monkeypatch, arrow):
    tin, path = written
    if arrow:
        pytest.importorskip("pyarrow")
    monkeypatch.setattr(vector, "USE_ARROW", arrow)
    got = reader.read_tin(path)
    assert_same(got, tin)
    assert "32618" in got.crs


def test_the_shapely_path_reads_the_same(written, monkeypatch):
    tin, path = written
    monkeypatch.setattr(reader._Geometry, "records", lambda self, dtype: None)
    assert_same(reader.read_tin(path), tin)


def test_a_corner_that_is_no_vertex_is_named(tmp_path):
    tin = random_tin()
    path = tmp_path / "tin.gpkg"
    write_tin(tin, path)
    # the same TIN with one vertex moved: its triangles' corners no longer match it
    moved = tin.vertices.copy()
    moved[7] += 0.001
    bad = tmp_path / "bad.gpkg"
    write_tin(SurfaceTin(moved, tin.z, tin.source, tin.triangles, tin.constraint_edges,
                         tin.constraint_kind, tin.crs), bad)  # fmt: skip
    meta, _, wkb, fields = pyogrio.raw.read(str(path), layer="triangles")
    pyogrio.raw.write(str(bad), wkb, fields, meta["fields"], layer="triangles", driver="GPKG",
                      geometry_type="Polygon Z", crs=tin.crs, append=False)  # fmt: skip
    with pytest.raises(SurveyError, match="triangle point .* is no vertex of the vertices layer"):
        reader.read_tin(bad)
