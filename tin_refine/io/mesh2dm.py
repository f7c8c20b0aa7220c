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

CRS: 2DM has no place for one, and QGIS's MDAL does not read a ``.prj`` beside a 2DM
(checked with QGIS 3.22 on Debian 12: the layer's CRS stays unset with a ``.prj`` in
ESRI WKT, WKT2 or ``EPSG:n`` form), so none is written by default. ``prj=True`` writes
one for other tools (SMS reads ``<stem>.prj``): ESRI WKT when pyproj is installed, else
the CRS text as given.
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


def write_2dm(
    tin: SurfaceTin,
    path: str | os.PathLike[str],
    *,
    overwrite: bool = False,
    inputs: Iterable[str | os.PathLike[str]] = (),
    prj: bool = False,
    name: str | None = None,
) -> None:
    """Write ``tin`` as a 2DM mesh (see the module docstring), plus ``<stem>.prj`` with
    the CRS when ``prj`` (default: False) and ``tin.crs`` is set.

    Atomic: each file is written under a temporary name and renamed once both are
    complete (a failure leaves neither); both targets are checked first (exists without
    ``overwrite``, or one of ``inputs``).
    """
    path = Path(path)
    inputs = [Path(p) for p in inputs]
    check_output(path, inputs, overwrite)
    sidecar = prj_path(path) if prj and tin.crs else None
    if sidecar is not None:
        check_output(sidecar, inputs, overwrite)
    check_finite(tin, path)
    with atomic_path(path, overwrite=overwrite) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="\n") as out:
            write_2dm_stream(out, tin, name=name or path.stem)
        if sidecar is not None:  # renamed before the mesh; a failure here leaves neither
            with atomic_path(sidecar, overwrite=overwrite) as tmp_prj:
                tmp_prj.write_text(_prj_text(str(tin.crs)), encoding="utf-8")
