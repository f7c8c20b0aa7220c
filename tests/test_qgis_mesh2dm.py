"""The 2DM writer's output opens in the real QGIS as a mesh layer (MDAL).

Runs where ``qgis`` imports (the Debian-python leg of CI, with python3-qgis installed);
skipped elsewhere.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
qgis_core = pytest.importorskip("qgis.core")

from tin_refine.io.mesh2dm import write_2dm
from tin_refine.pipeline import build_tin
from tin_refine.survey import Lines, Points, Survey


@pytest.fixture(scope="module")
def qgs_app():
    from qgis.testing import start_app

    return start_app()


def _surface():
    rng = np.random.default_rng(11)
    xy = rng.uniform(0.0, 200.0, (400, 2)) + [370_000.0, 4_250_000.0]
    z = -(3.0 + 0.02 * (xy[:, 0] - 370_000.0))
    line = np.array([[370_010.0, 4_250_010.0], [370_190.0, 4_250_150.0]])
    survey = Survey(
        soundings=[Points(xy=xy, z=z, fid=np.arange(400), source="mem:soundings")],
        lines=[
            Lines(
                xy=line,
                z=np.array([-5.0, -6.0]),
                parts=np.array([0, 2]),
                fid=np.array([0]),
                kind="breakline",
                source="mem:lines",
            )
        ],
        crs="EPSG:32618",
    )
    return build_tin(survey)


def test_2dm_opens_as_a_qgis_mesh_layer(qgs_app, tmp_path):
    surface = _surface()
    path = tmp_path / "tin.2dm"
    write_2dm(surface, path)
    layer = qgis_core.QgsMeshLayer(str(path), "tin", "mdal")
    assert layer.isValid(), layer.error().summary()
    mesh = qgis_core.QgsMesh()
    layer.dataProvider().populateMesh(mesh)
    assert mesh.vertexCount() == surface.n_vertices
    assert mesh.faceCount() == surface.n_triangles
    v = mesh.vertex(5)
    assert (v.x(), v.y(), v.z()) == (
        surface.vertices[5, 0],
        surface.vertices[5, 1],
        surface.z[5],
    )
    face = mesh.face(0)
    assert list(face) == surface.triangles[0].tolist()


def test_qgis_opens_the_2dm_with_its_crs_from_the_layer_definition(qgs_app, tmp_path):
    """MDAL reads no CRS for a 2DM; the .qlr written beside it gives QGIS the mesh layer
    with its CRS set, from any working directory (the path inside is relative)."""
    surface = _surface()
    path = tmp_path / "tin.2dm"
    write_2dm(surface, path)
    bare = qgis_core.QgsMeshLayer(str(path), "tin", "mdal")
    assert bare.isValid() and not bare.crs().isValid()  # why the sidecar exists
    project = qgis_core.QgsProject()
    ok, message = qgis_core.QgsLayerDefinition.loadLayerDefinition(
        str(path.with_suffix(".qlr")), project, project.layerTreeRoot()
    )
    assert ok, message
    (layer,) = project.mapLayers().values()
    assert layer.type() == qgis_core.QgsMapLayerType.MeshLayer
    assert layer.isValid(), layer.error().summary()
    assert layer.crs().authid() == "EPSG:32618"
    assert os.path.samefile(layer.source(), path)
    assert layer.dataProvider().vertexCount() == surface.n_vertices
    assert layer.dataProvider().faceCount() == surface.n_triangles
