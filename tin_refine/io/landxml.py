"""LandXML 1.2 TIN surface writer (no third-party imports).

Layout::

    <LandXML xmlns="http://www.landxml.org/schema/LandXML-1.2" version="1.2" ...>
      <Units><Metric linearUnit="meter" .../></Units>
      <CoordinateSystem epsgCode="32618" verticalDatum="MLLW" .../>
      <Application name="tin-refine" .../>
      <Surfaces><Surface name="...">
        <Definition surfType="TIN" area2DSurf=".." area3DSurf=".." elevMax=".." elevMin="..">
          <Pnts><P id="1">northing easting elevation</P>...</Pnts>
          <Faces><F>1 2 3</F>...</Faces>
        </Definition>
        <Feature code="tin-refine"><Property label="pointCount" value=".."/>...</Feature>
      </Surface></Surfaces>
    </LandXML>

Conventions. ``P`` holds *northing easting elevation* (LandXML's axis order: Y before
X), elevation **positive up**; ids run 1..K in vertex order, so ``P id = i + 1`` is vertex
``i``. ``F`` lists three ``P`` ids, 1-based. The schema (LandXML-1.2.xsd, element ``F``)
states no winding; we keep the mesh's counter-clockwise order seen from above in the
(easting, northing) plane, i.e. each face's normal points up (the same as the GeoPackage
rings and the 2DM elements). The schema has no count attributes on ``Pnts``/``Faces``, so
the counts, the sign and the datum go in a ``Feature`` of ``Property`` label/value pairs,
which the schema allows inside ``Surface``.

Numbers are written with Python's shortest round-trip ``repr``, so ``float(text)`` gives
back the very same double. Text is formatted in blocks of rows by one ``%`` operation
(C speed, no per-point ElementTree objects).
"""

from __future__ import annotations

import datetime as _dt
import os
import re
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TextIO
from xml.sax.saxutils import quoteattr

import numpy as np

from ..errors import OutputError
from ..survey import SurfaceTin
from .atomic import atomic_path, check_output

NAMESPACE = "http://www.landxml.org/schema/LandXML-1.2"
SCHEMA_LOCATION = f"{NAMESPACE} {NAMESPACE}/LandXML-1.2.xsd"

_BLOCK = 65536  # rows formatted per `%` operation: bounds the temporary strings


def format_rows(
    out: TextIO, template: str, columns: Sequence[np.ndarray], block: int = _BLOCK
) -> None:
    """Write ``template % row`` for every row of ``columns`` (equal-length 1-D arrays).

    Use ``%d`` for integer columns and ``%r`` for float64 ones (shortest round-trip
    repr). Rows are interleaved into an object array, which turns numpy scalars into
    Python ``int``/``float``, and formatted a block at a time by one ``%``.
    """
    n = len(columns[0]) if columns else 0
    for start in range(0, n, block):
        stop = min(n, start + block)
        rows = np.empty((stop - start, len(columns)), dtype=object)
        for j, column in enumerate(columns):
            rows[:, j] = column[start:stop]
        out.write((template * (stop - start)) % tuple(rows.ravel()))


def check_finite(tin: SurfaceTin, path: Path) -> None:
    """Refuse NaN or infinite coordinates: they have no LandXML/2DM spelling."""
    for name, values in (("vertex", tin.vertices), ("z of vertex", tin.z)):
        bad = ~np.isfinite(np.asarray(values, dtype=np.float64))
        if bad.any():
            index = int(np.flatnonzero(bad.reshape(len(bad), -1).any(axis=1))[0])
            raise OutputError(f"{path}: {name} {index} is not finite")


def crs_attributes(crs: str | None) -> dict[str, str]:
    """``CoordinateSystem`` attributes for ``crs``: ``epsgCode`` from ``"EPSG:n"`` or from
    the top-level ``ID``/``AUTHORITY`` of a WKT (its last one), and the WKT as
    ``ogcWktCode``. No pyproj needed."""
    if not crs:
        return {}
    text = crs.strip()
    match = re.fullmatch(r"(?i)epsg:(\d+)", text)
    if match:
        return {"epsgCode": match.group(1)}
    attributes = {"ogcWktCode": text}
    codes = re.findall(r'(?:ID|AUTHORITY)\[\s*"EPSG"\s*,\s*"?(\d+)"?\s*\]', text)
    if codes:
        attributes["epsgCode"] = codes[-1]
    name = re.match(r'\s*\w+\[\s*"([^"]*)"', text)
    if name:
        attributes["name"] = name.group(1)
    return attributes


def _element(tag: str, attributes: dict[str, str], close: bool = True) -> str:
    attrs = "".join(f" {key}={quoteattr(str(value))}" for key, value in attributes.items())
    return f"<{tag}{attrs}{'/' if close else ''}>"


def _surface_figures(tin: SurfaceTin) -> dict[str, str]:
    tri = np.asarray(tin.triangles, dtype=np.int64).reshape(-1, 3)
    xyz = np.column_stack([tin.vertices, tin.z])[tri]  # (T, 3, 3)
    e1, e2 = xyz[:, 1] - xyz[:, 0], xyz[:, 2] - xyz[:, 0]
    normal = np.cross(e1, e2)
    figures = {
        "area2DSurf": repr(float(0.5 * np.abs(normal[:, 2]).sum())),
        "area3DSurf": repr(float(0.5 * np.linalg.norm(normal, axis=1).sum())),
    }
    if tin.n_vertices:
        figures["elevMax"] = repr(float(np.max(tin.z)))
        figures["elevMin"] = repr(float(np.min(tin.z)))
    return figures


def _header(tin: SurfaceTin, name: str) -> str:
    from .. import __version__

    now = _dt.datetime.now(_dt.timezone.utc)
    root = {
        "xmlns": NAMESPACE,
        "xmlns:xsi": "http://www.w3.org/2001/XMLSchema-instance",
        "xsi:schemaLocation": SCHEMA_LOCATION,
        "version": "1.2",
        "date": now.strftime("%Y-%m-%d"),
        "time": now.strftime("%H:%M:%S"),
    }
    units = {
        "areaUnit": "squareMeter",
        "linearUnit": "meter",
        "volumeUnit": "cubicMeter",
        "temperatureUnit": "celsius",
        "pressureUnit": "HPA",
        "angularUnit": "decimal degrees",
        "directionUnit": "decimal degrees",
    }
    crs = crs_attributes(tin.crs)
    if tin.vertical_datum:
        crs["verticalDatum"] = tin.vertical_datum
    definition = {"surfType": "TIN", **_surface_figures(tin)}
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        _element("LandXML", root, close=False),
        f"  <Units>{_element('Metric', units)}</Units>",
        "  " + _element("CoordinateSystem", crs),
        "  " + _element("Application", {"name": "tin-refine", "version": __version__}),
        "  <Surfaces>",
        "    " + _element("Surface", {"name": name}, close=False),
        "      " + _element("Definition", definition, close=False),
        "        <Pnts>",
    ]
    return "\n".join(lines) + "\n"


def _footer(tin: SurfaceTin) -> str:
    properties = {
        "pointCount": str(tin.n_vertices),
        "faceCount": str(tin.n_triangles),
        "elevationPositive": "up",
        "verticalDatum": tin.vertical_datum or "unknown",
        "pointIds": "1-based, P id = vertex index + 1",
        "faceWinding": "counter-clockwise in plan (easting, northing)",
    }
    lines = ["      </Definition>", "      " + _element("Feature", {"code": "tin-refine"}, False)]
    lines += [
        "        " + _element("Property", {"label": key, "value": value})
        for key, value in properties.items()
    ]
    lines += ["      </Feature>", "    </Surface>", "  </Surfaces>", "</LandXML>"]
    return "\n".join(lines) + "\n"


def write_landxml_stream(out: TextIO, tin: SurfaceTin, *, name: str = "TIN") -> None:
    """Write the LandXML document of ``tin`` to an open text stream."""
    xy = np.asarray(tin.vertices, dtype=np.float64)
    tri = np.asarray(tin.triangles, dtype=np.int64).reshape(-1, 3)
    out.write(_header(tin, name))
    ids = np.arange(1, tin.n_vertices + 1, dtype=np.int64)
    # LandXML's point text is northing (Y) easting (X) elevation.
    columns = [ids, xy[:, 1], xy[:, 0], np.asarray(tin.z, dtype=np.float64)]
    format_rows(out, '          <P id="%d">%r %r %r</P>\n', columns)
    out.write("        </Pnts>\n        <Faces>\n")
    format_rows(out, "          <F>%d %d %d</F>\n", [tri[:, 0] + 1, tri[:, 1] + 1, tri[:, 2] + 1])
    out.write("        </Faces>\n")
    out.write(_footer(tin))


def write_landxml(
    tin: SurfaceTin,
    path: str | os.PathLike[str],
    *,
    overwrite: bool = False,
    inputs: Iterable[str | os.PathLike[str]] = (),
    name: str | None = None,
) -> None:
    """Write ``tin`` as a LandXML 1.2 TIN surface (see the module docstring).

    Atomic (temporary file beside ``path``, renamed on success); an existing ``path`` is
    replaced only with ``overwrite``; ``path`` may not be one of ``inputs``. ``name`` is
    the ``Surface`` name (default: the file's stem).
    """
    path = Path(path)
    check_output(path, [Path(p) for p in inputs], overwrite)
    check_finite(tin, path)
    with (
        atomic_path(path, overwrite=overwrite) as tmp,
        open(tmp, "w", encoding="utf-8", newline="\n") as out,
    ):
        write_landxml_stream(out, tin, name=name or path.stem)
