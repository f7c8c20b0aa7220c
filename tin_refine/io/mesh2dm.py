"""2DM mesh writer (the SMS / MDAL text mesh that QGIS opens as a mesh layer).

::

    MESH2D
    MESHNAME "name"
    ND 1 x y z
    ...
    E3T 1 n1 n2 n3 1
    ...

``ND id x y z``: node ``id = i + 1`` is vertex ``i``, ``z`` elevation **positive up**
(MDAL shows it as the "Bed Elevation" dataset). ``E3T id n1 n2 n3 material``: 1-based
node ids, counter-clockwise in plan as the mesh stores them; material 1. Numbers use the
shortest round-trip ``repr``.

CRS: 2DM has no place for one, and MDAL's 2DM driver reads none (its loader parses
``ND``/``E3T``/``E4Q`` cards only; checked with QGIS 3.22 on Debian 12: a ``.prj`` beside
the mesh in ESRI WKT, WKT2 or ``EPSG:n`` form, a ``.qmd`` metadata file and a ``.qml``
style all leave the layer's CRS unset). So two sidecars are written when the TIN has a
CRS: ``<stem>.qlr``, a QGIS layer definition naming the mesh (relative path) with its CRS,
which QGIS opens as the mesh layer with the CRS set (Layer > Add from Layer Definition
File, or dropped on the map); and ``<stem>.prj`` in ESRI WKT (pyproj; else the CRS text)
for SMS and other tools that read one.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from typing import TextIO

import numpy as np

from ..survey import SurfaceTin
from .atomic import atomic_path, check_output
from .landxml import check_finite, format_rows


def write_2dm_stream(out: TextIO, tin: SurfaceTin, *, name: str = "TIN") -> None:
    """Write the 2DM text of ``tin`` to an open text stream."""
    xy = np.asarray(tin.vertices, dtype=np.float64)
    tri = np.asarray(tin.triangles, dtype=np.int64).reshape(-1, 3)
    name = name.replace('"', "'").replace("\n", " ")
    out.write(f'MESH2D\nMESHNAME "{name}"\n')
    ids = np.arange(1, tin.n_vertices + 1, dtype=np.int64)
    format_rows(out, "ND %d %r %r %r\n", [ids, xy[:, 0], xy[:, 1], tin.z.astype(np.float64)])
    elements = np.arange(1, tin.n_triangles + 1, dtype=np.int64)
    format_rows(out, "E3T %d %d %d %d 1\n", [elements, tri[:, 0] + 1, tri[:, 1] + 1, tri[:, 2] + 1])


def _prj_text(crs: str) -> str:
    try:
        import pyproj
    except ImportError:
        return crs
    return str(pyproj.CRS.from_user_input(crs).to_wkt("WKT1_ESRI"))


def prj_path(path: str | os.PathLike[str]) -> Path:
    """The ``.prj`` sidecar of a 2DM file: ``mesh.2dm`` → ``mesh.prj``."""
    return Path(path).with_suffix(".prj")


def qlr_path(path: str | os.PathLike[str]) -> Path:
    """The QGIS layer definition of a 2DM file: ``mesh.2dm`` → ``mesh.qlr``."""
    return Path(path).with_suffix(".qlr")


def crs_sidecars(path: str | os.PathLike[str]) -> list[Path]:
    """The files beside a 2DM that carry its CRS (see the module notes)."""
    return [qlr_path(path), prj_path(path)]


def _qlr_text(mesh: Path, crs: str) -> str:
    from xml.sax.saxutils import escape, quoteattr

    wkt, authid = crs, ""
    try:
        import pyproj

        parsed = pyproj.CRS.from_user_input(crs)
        wkt = parsed.to_wkt("WKT2_2019")
        code = parsed.to_authority()
        authid = f"{code[0]}:{code[1]}" if code else ""
    except ImportError:
        pass
    layer_id = "tin_refine_" + "".join(c if c.isalnum() else "_" for c in mesh.stem)
    source = "./" + mesh.name
    name = mesh.stem
    auth = f"<authid>{escape(authid)}</authid>" if authid else ""
    return (
        "<!DOCTYPE qgis-layer-definition>\n<qlr>\n"
        '  <layer-tree-group expanded="1" name="" checked="Qt::Checked">\n'
        f'    <layer-tree-layer id={quoteattr(layer_id)} expanded="1" name={quoteattr(name)} '
        f'providerKey="mdal" source={quoteattr(source)} checked="Qt::Checked"/>\n'
        "  </layer-tree-group>\n  <maplayers>\n"
        '    <maplayer type="mesh">\n'
        f"      <id>{escape(layer_id)}</id>\n"
        f"      <datasource>{escape(source)}</datasource>\n"
        f"      <layername>{escape(name)}</layername>\n"
        f"      <srs><spatialrefsys><wkt>{escape(wkt)}</wkt>{auth}</spatialrefsys></srs>\n"
        "      <provider>mdal</provider>\n"
        "    </maplayer>\n  </maplayers>\n</qlr>\n"
    )


def read_sidecar_crs(path: str | os.PathLike[str]) -> str | None:
    """The CRS a 2DM's sidecars state (the ``.qlr``'s WKT, else the ``.prj``), or None."""
    import xml.etree.ElementTree as ET

    qlr, prj = qlr_path(path), prj_path(path)
    if qlr.exists():
        try:
            wkt = ET.parse(qlr).getroot().findtext(".//maplayer/srs/spatialrefsys/wkt")
        except ET.ParseError:
            wkt = None
        if wkt:
            return wkt
    if prj.exists():
        text = prj.read_text(encoding="utf-8", errors="replace").strip()
        return text or None
    return None


def write_2dm(
    tin: SurfaceTin,
    path: str | os.PathLike[str],
    *,
    overwrite: bool = False,
    inputs: Iterable[str | os.PathLike[str]] = (),
    sidecars: bool = True,
    name: str | None = None,
) -> None:
    """Write ``tin`` as a 2DM mesh (see the module docstring), plus its CRS sidecars
    ``<stem>.qlr`` and ``<stem>.prj`` when ``sidecars`` (default) and ``tin.crs`` is set.

    Under the output rule (:mod:`.atomic`): each file is written under a temporary name,
    read back and renamed once all are complete (a failure leaves none); every target is
    checked first (exists without ``overwrite``, or one of ``inputs``).
    """
    path = Path(path)
    inputs = [Path(p) for p in inputs]
    check_output(path, inputs, overwrite)
    extra = crs_sidecars(path) if sidecars and tin.crs else []
    for sidecar in extra:
        check_output(sidecar, inputs, overwrite)
    check_finite(tin, path)
    with atomic_path(path, overwrite=overwrite) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="\n") as out:
            write_2dm_stream(out, tin, name=name or path.stem)
        if extra:  # renamed before the mesh; a failure here leaves none
            qlr, prj = extra
            with atomic_path(qlr, overwrite=overwrite) as tmp_qlr:
                tmp_qlr.write_text(_qlr_text(path, str(tin.crs)), encoding="utf-8")
            with atomic_path(prj, overwrite=overwrite) as tmp_prj:
                tmp_prj.write_text(_prj_text(str(tin.crs)), encoding="utf-8")
