"""LandXML and 2DM writers, and the write_tin dispatch for them: no pyogrio needed.

Also home of the small SurfaceTin builders that tests/test_io_writers.py reuses.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import tin_refine
from tin_refine.errors import OutputError
from tin_refine.io import landxml, mesh2dm
from tin_refine.io.writers import format_for, output_paths, write_tin
from tin_refine.survey import SurfaceTin

NS = {"lx": "http://www.landxml.org/schema/LandXML-1.2"}


# ------------------------------------------------------------------------------ builders


def grid_tin() -> SurfaceTin:
    """3 x 3 vertices at UTM-size coordinates with unround fractions, 8 CCW triangles,
    three constraint edges; z is elevation (negative = under the datum)."""
    xs, ys = np.meshgrid(np.arange(3) * 10.1, np.arange(3) * 9.7)
    vertices = np.column_stack([xs.ravel(), ys.ravel()]) + [500123.456789, 4300987.654321]
    z = np.array([0.0, -1.25, -2.5, -1.0, -3.3, -4.0, -2.0, -5.125, -12.5])
    triangles = []
    for row in range(2):
        for col in range(2):
            a = row * 3 + col
            b, c, d = a + 1, a + 3, a + 4
            triangles += [[a, b, d], [a, d, c]]
    return SurfaceTin(
        vertices=vertices,
        z=z,
        source=np.array([0, 0, 1, 0, 3, 0, 2, 2, 2], dtype=np.uint8),
        triangles=np.array(triangles, dtype=np.int64),
        constraint_edges=np.array([[0, 1], [1, 2], [6, 7]], dtype=np.int64),
        constraint_kind=np.array([0, 1, 2], dtype=np.uint8),
        crs="EPSG:32618",
        vertical_datum="MLLW",
        report={"soundings_read": 9, "soundings_merged": 0},
    )


def random_tin(n: int = 500, seed: int = 7) -> SurfaceTin:
    """A Delaunay TIN of random points (tin_refine.delaunay) with a smooth surface."""
    rng = np.random.default_rng(seed)
    points = rng.random((n, 2)) * 1000.0 + [631000.0, 4245000.0]
    tin = tin_refine.delaunay(points)
    vertices = np.asarray(tin.vertices)
    z = -20.0 + 5.0 * np.sin(vertices[:, 0] / 97.0) * np.cos(vertices[:, 1] / 131.0)
    triangles = np.asarray(tin.triangles, dtype=np.int64)
    edges = np.sort(triangles[:10, :2], axis=1)
    return SurfaceTin(
        vertices=vertices,
        z=z,
        source=np.zeros(len(vertices), dtype=np.uint8),
        triangles=triangles,
        constraint_edges=edges,
        constraint_kind=np.zeros(len(edges), dtype=np.uint8),
        crs="EPSG:32618",
        vertical_datum="chart datum",
    )


def signed_areas(xy: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    p0, p1, p2 = (xy[triangles[:, k]] for k in range(3))
    return (p1[:, 0] - p0[:, 0]) * (p2[:, 1] - p0[:, 1]) - (p1[:, 1] - p0[:, 1]) * (
        p2[:, 0] - p0[:, 0]
    )


def bits(values: np.ndarray) -> np.ndarray:
    """The float64 bit patterns: equal only when bit-identical (-0.0 != 0.0)."""
    return np.ascontiguousarray(values, dtype=np.float64).view(np.int64)


@pytest.fixture(params=["grid", "random"])
def tin(request: pytest.FixtureRequest) -> SurfaceTin:
    return grid_tin() if request.param == "grid" else random_tin()


def test_fixtures_are_ccw() -> None:
    for t in (grid_tin(), random_tin()):
        assert (signed_areas(t.vertices, t.triangles) > 0).all()
        assert np.array_equal(np.unique(t.triangles), np.arange(t.n_vertices))


# ------------------------------------------------------------------------------ LandXML


def read_landxml(path: Path) -> ET.Element:
    root = ET.parse(path).getroot()
    assert root.tag == f"{{{NS['lx']}}}LandXML"
    return root


def test_landxml_structure_and_exact_coordinates(tin: SurfaceTin, tmp_path: Path) -> None:
    out = tmp_path / "surface.xml"
    landxml.write_landxml(tin, out)
    root = read_landxml(out)
    assert root.get("version") == "1.2"
    metric = root.find("lx:Units/lx:Metric", NS)
    assert metric is not None and metric.get("linearUnit") == "meter"
    crs = root.find("lx:CoordinateSystem", NS)
    assert crs is not None and crs.get("epsgCode") == "32618"
    assert crs.get("verticalDatum") == tin.vertical_datum
    definition = root.find("lx:Surfaces/lx:Surface/lx:Definition", NS)
    assert definition is not None and definition.get("surfType") == "TIN"
    assert float(definition.get("elevMax")) == tin.z.max()
    assert float(definition.get("elevMin")) == tin.z.min()

    points = definition.findall("lx:Pnts/lx:P", NS)
    assert [int(p.get("id")) for p in points] == list(range(1, tin.n_vertices + 1))
    neh = np.array([[float(v) for v in p.text.split()] for p in points])
    # Northing, easting, elevation positive up, every double bit-identical.
    assert np.array_equal(bits(neh[:, 0]), bits(tin.vertices[:, 1]))
    assert np.array_equal(bits(neh[:, 1]), bits(tin.vertices[:, 0]))
    assert np.array_equal(bits(neh[:, 2]), bits(tin.z))

    faces = np.array(
        [[int(v) for v in f.text.split()] for f in definition.findall("lx:Faces/lx:F", NS)]
    )
    assert faces.shape == (tin.n_triangles, 3)
    assert faces.min() >= 1 and faces.max() <= tin.n_vertices
    assert np.array_equal(faces - 1, tin.triangles)
    # CCW seen from above in the (easting, northing) plane.
    assert (signed_areas(neh[:, [1, 0]], faces - 1) > 0).all()

    props = {
        p.get("label"): p.get("value")
        for p in root.findall("lx:Surfaces/lx:Surface/lx:Feature/lx:Property", NS)
    }
    assert props["pointCount"] == str(tin.n_vertices)
    assert props["faceCount"] == str(tin.n_triangles)
    assert props["elevationPositive"] == "up"


def test_landxml_areas(tmp_path: Path) -> None:
    tin = grid_tin()
    landxml.write_landxml(tin, tmp_path / "g.xml")
    definition = read_landxml(tmp_path / "g.xml").find("lx:Surfaces/lx:Surface/lx:Definition", NS)
    v = tin.vertices  # a rectangle, up to the rounding of its UTM-size corners
    width, height = v[8, 0] - v[0, 0], v[8, 1] - v[0, 1]
    assert float(definition.get("area2DSurf")) == pytest.approx(width * height, rel=1e-12)
    assert float(definition.get("area3DSurf")) > float(definition.get("area2DSurf"))


def test_landxml_crs_from_wkt() -> None:
    wkt = (
        'PROJCRS["WGS 84 / UTM zone 18N",BASEGEOGCRS["WGS 84",ID["EPSG",4326]],'
        'CONVERSION["UTM zone 18N",ID["EPSG",16018]],ID["EPSG",32618]]'
    )
    attributes = landxml.crs_attributes(wkt)
    assert attributes["epsgCode"] == "32618"
    assert attributes["name"] == "WGS 84 / UTM zone 18N"
    assert attributes["ogcWktCode"] == wkt
    assert landxml.crs_attributes("epsg:4326") == {"epsgCode": "4326"}
    assert landxml.crs_attributes(None) == {}


def test_landxml_escapes_wkt_attribute(tmp_path: Path) -> None:
    from dataclasses import replace

    wkt = 'LOCAL_CS["a <b> & \\"c\\""]'
    landxml.write_landxml(replace(grid_tin(), crs=wkt), tmp_path / "w.xml")
    crs = read_landxml(tmp_path / "w.xml").find("lx:CoordinateSystem", NS)
    assert crs.get("ogcWktCode") == wkt


def test_landxml_refuses_nan(tmp_path: Path) -> None:
    from dataclasses import replace

    t = grid_tin()
    z = t.z.copy()
    z[4] = np.nan
    with pytest.raises(OutputError, match="z of vertex 4 is not finite"):
        landxml.write_landxml(replace(t, z=z), tmp_path / "nan.xml")
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------------- 2DM


def read_2dm(path: Path) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
    header, nodes, elements = [], [], []
    for line in path.read_text().splitlines():
        card, *rest = line.split()
        if card == "ND":
            nodes.append(rest)
        elif card == "E3T":
            elements.append(rest)
        else:
            header.append(line)
    ids = np.array([int(r[0]) for r in nodes])
    xyz = np.array([[float(v) for v in r[1:]] for r in nodes])
    e3t = np.array([[int(v) for v in r] for r in elements])
    return header, ids, xyz, e3t


def test_2dm_round_trip(tin: SurfaceTin, tmp_path: Path) -> None:
    out = tmp_path / "mesh.2dm"
    mesh2dm.write_2dm(tin, out)
    header, ids, xyz, e3t = read_2dm(out)
    assert header[0] == "MESH2D"
    assert np.array_equal(ids, np.arange(1, tin.n_vertices + 1))
    assert np.array_equal(bits(xyz[:, 0]), bits(tin.vertices[:, 0]))
    assert np.array_equal(bits(xyz[:, 1]), bits(tin.vertices[:, 1]))
    assert np.array_equal(bits(xyz[:, 2]), bits(tin.z))  # elevation, positive up
    assert np.array_equal(e3t[:, 0], np.arange(1, tin.n_triangles + 1))
    assert np.array_equal(e3t[:, 1:4] - 1, tin.triangles)
    assert (e3t[:, 4] == 1).all()


def test_2dm_carries_its_crs_in_sidecars(tmp_path: Path) -> None:
    """The CRS goes beside the mesh (2DM has no place for one): a QGIS layer definition
    and an ESRI .prj; without a CRS, neither. (It used to be no sidecar by default.)"""
    import xml.etree.ElementTree as ET

    mesh2dm.write_2dm(grid_tin(), tmp_path / "m.2dm")
    text = (tmp_path / "m.prj").read_text()
    assert "UTM_Zone_18N" in text or text == "EPSG:32618"  # ESRI WKT with pyproj
    qlr = ET.parse(tmp_path / "m.qlr").getroot()
    layer = qlr.find("maplayers/maplayer")
    assert layer.get("type") == "mesh" and layer.findtext("provider") == "mdal"
    assert layer.findtext("datasource") == "./m.2dm"
    assert "UTM zone 18N" in layer.findtext("srs/spatialrefsys/wkt")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.2dm", "m.prj", "m.qlr"]
    assert "UTM zone 18N" in mesh2dm.read_sidecar_crs(tmp_path / "m.2dm")
    bare = tmp_path / "bare"
    bare.mkdir()
    mesh2dm.write_2dm(grid_tin(), bare / "m.2dm", sidecars=False)
    assert sorted(p.name for p in bare.iterdir()) == ["m.2dm"]


# --------------------------------------------------------------------- atomic, dispatch


@pytest.mark.parametrize(("module", "suffix"), [(landxml, ".xml"), (mesh2dm, ".2dm")])
def test_failing_write_leaves_nothing(
    module: object, suffix: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = landxml.format_rows

    def fail_after_some(out, template, columns, block=4):
        real(out, template, [c[:2] for c in columns], block)
        raise RuntimeError("disk full")

    monkeypatch.setattr(module, "format_rows", fail_after_some)
    with pytest.raises(OutputError, match=rf"out\{suffix}: cannot write: disk full"):
        write_tin(grid_tin(), tmp_path / f"out{suffix}")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", ["out.xml", "out.landxml", "out.2dm"])
def test_existing_output_needs_overwrite(name: str, tmp_path: Path) -> None:
    out = tmp_path / name
    out.write_text("old")
    with pytest.raises(OutputError, match="exists"):
        write_tin(grid_tin(), out)
    assert out.read_text() == "old"
    assert write_tin(grid_tin(), out, overwrite=True) == [out]
    assert out.read_text() != "old"
    sidecars = ["out.prj", "out.qlr"] if name.endswith(".2dm") else []  # the 2DM's CRS
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([name, *sidecars])


def test_input_is_never_overwritten(tmp_path: Path) -> None:
    survey = tmp_path / "survey.xml"
    survey.write_text("soundings")
    with pytest.raises(OutputError, match="is an input"):
        write_tin(grid_tin(), survey, overwrite=True, inputs=[tmp_path / "." / "survey.xml"])
    assert survey.read_text() == "soundings"


def test_missing_directory(tmp_path: Path) -> None:
    with pytest.raises(OutputError, match="does not exist"):
        write_tin(grid_tin(), tmp_path / "nope" / "out.2dm")


def test_format_dispatch(tmp_path: Path) -> None:
    assert format_for("a.GPKG") == "gpkg"
    assert format_for("a.shp") == "shp"
    assert format_for("a.xml") == format_for("a.landxml") == "landxml"
    assert format_for("a.2dm") == "2dm"
    assert format_for("a.txt", "LandXML") == "landxml"
    assert format_for("a", "GeoPackage") == "gpkg"
    assert output_paths("d/out.2dm") == [Path("d/out.2dm")]
    with pytest.raises(OutputError, match="cannot tell the output format"):
        format_for("a.txt")
    with pytest.raises(OutputError, match="unknown output format"):
        format_for("a.xml", "dxf")
    out = tmp_path / "surface.dat"
    write_tin(grid_tin(), out, format="2dm")
    assert out.read_text().startswith("MESH2D\n")


def test_empty_tin(tmp_path: Path) -> None:
    empty = SurfaceTin(
        vertices=np.empty((0, 2)),
        z=np.empty(0),
        source=np.empty(0, dtype=np.uint8),
        triangles=np.empty((0, 3), dtype=np.int64),
        constraint_edges=np.empty((0, 2), dtype=np.int64),
        constraint_kind=np.empty(0, dtype=np.uint8),
        crs="EPSG:32618",
    )
    write_tin(empty, tmp_path / "e.xml")
    write_tin(empty, tmp_path / "e.2dm")
    definition = read_landxml(tmp_path / "e.xml").find("lx:Surfaces/lx:Surface/lx:Definition", NS)
    assert definition.findall("lx:Pnts/lx:P", NS) == []
    assert read_2dm(tmp_path / "e.2dm")[0][0] == "MESH2D"
