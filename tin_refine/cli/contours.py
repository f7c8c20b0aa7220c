"""``tin-refine contours``: a TIN GeoPackage in, depth contours and depth areas out.

The TIN is read back from the layers ``tin-refine build`` writes (``vertices``: PointZ,
Z = elevation positive up, feature ``i + 1`` is vertex ``i``; ``triangles``: PolygonZ
``v0 v1 v2 v0``), by a small private reader: triangle corners are matched to vertices by
their exact coordinates (the writer keeps them bit-identical).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

from .common import CliError, Log, add_output_flags

STAGES = ("read", "contours", "areas", "write")


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "contours",
        help="depth contours and depth areas from a TIN GeoPackage",
        description="Depth contours (VALDCO) and depth areas (DRVAL1/DRVAL2) computed exactly "
        "on the triangles of a TIN written by `tin-refine build`. Levels are depths in "
        "metres, positive down. A vertex exactly at a level counts as deeper than it; "
        "contours run with the deeper side on their right.",
    )
    p.add_argument("tin", type=Path, help="TIN GeoPackage (layers vertices and triangles)")
    p.add_argument("-o", "--output", type=Path, required=True, help="output GeoPackage")
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--levels", type=_levels, help="comma-separated depths, e.g. 2,5,10,20")
    which.add_argument("--interval", type=float, help="a level every INTERVAL metres of depth")
    p.add_argument(
        "--base",
        type=float,
        default=0.0,
        help="depth the --interval levels count from (default: 0)",
    )
    p.add_argument(
        "--safety-depth",
        type=float,
        help="flag the safety contour: the shallowest level deeper than or equal to this",
    )
    p.add_argument("--no-areas", action="store_true", help="write the contours layer only")
    add_output_flags(p)
    p.set_defaults(run=run, done=done)


def _levels(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.replace(" ", "").split(",") if v]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a list of depths: {text!r}") from None
    if not values:
        raise argparse.ArgumentTypeError("no levels given")
    return values


def done(args: argparse.Namespace, summary: dict[str, Any]) -> str:
    areas = "" if args.no_areas else f", {summary['depth_areas']} depth areas"
    safety = summary.get("safety_contour")
    flagged = f", safety contour {safety:g} m" if safety is not None else ""
    return (
        f"{summary['contour_lines']} contour lines at {len(summary['levels'])} levels"
        f"{areas}{flagged} -> {args.output}"
    )


# ------------------------------------------------------------------------------ reader

_POINT_Z = np.dtype([("order", "u1"), ("type", "<u4"), ("xyz", "<f8", (3,))])
_TRIANGLE_Z = np.dtype(
    [("order", "u1"), ("type", "<u4"), ("rings", "<u4"), ("points", "<u4"), ("xyz", "<f8", (4, 3))]
)
# ISO (1000 + code) and the old 2.5-D flag (0x80000000 | code) for Point / Polygon with Z.
_POINT_Z_CODES = (1001, 0x80000001)
_POLYGON_Z_CODES = (1003, 0x80000003)


def _records(wkb: np.ndarray, dtype: np.dtype, codes: tuple[int, ...], what: str) -> np.ndarray:
    if len(wkb) == 0:
        return np.empty(0, dtype=dtype)
    if any(len(g) != dtype.itemsize for g in wkb):
        raise CliError(
            f"{what}: not the layout tin-refine writes (one {dtype.itemsize}-byte WKB each)"
        )
    records = np.frombuffer(b"".join(wkb), dtype=dtype)
    if (records["order"] != 1).any() or not np.isin(records["type"], codes).all():
        raise CliError(f"{what}: unexpected WKB geometry type or byte order")
    return records


def read_tin(path: Path):
    """The :class:`~tin_refine.survey.SurfaceTin` of a GeoPackage written by ``build``."""
    import pyogrio
    from pyogrio import raw

    from ..survey import VERTEX_SOURCES, SurfaceTin

    names = {str(row[0]) for row in pyogrio.list_layers(str(path))}
    missing = {"vertices", "triangles"} - names
    if missing:
        raise CliError(f"{path}: no layer {', '.join(sorted(missing))} (not a tin-refine TIN?)")
    meta, fids, wkb, fields = raw.read(str(path), layer="vertices", return_fids=True)
    order = np.argsort(fids, kind="stable")
    points = _records(wkb[order], _POINT_Z, _POINT_Z_CODES, f"{path}:vertices")
    xyz = points["xyz"]
    vertices = np.ascontiguousarray(xyz[:, :2])
    source = np.zeros(len(vertices), dtype=np.uint8)
    if "source" in meta["fields"]:
        codes = {name: k for k, name in enumerate(VERTEX_SOURCES)}
        column = fields[list(meta["fields"]).index("source")][order]
        source = np.array([codes.get(str(s), 0) for s in column], dtype=np.uint8)
    _, _, twkb, _ = raw.read(str(path), layer="triangles", read_geometry=True, columns=[])
    corners = _records(twkb, _TRIANGLE_Z, _POLYGON_Z_CODES, f"{path}:triangles")["xyz"]
    triangles = _match_corners(vertices, corners[:, :3, :2], path)
    info = pyogrio.read_info(str(path), layer="vertices")
    datum = (info.get("layer_metadata") or {}).get("vertical_datum")
    return SurfaceTin(
        vertices=vertices,
        z=np.ascontiguousarray(xyz[:, 2]),
        source=source,
        triangles=triangles,
        constraint_edges=np.empty((0, 2), dtype=np.int64),
        constraint_kind=np.empty(0, dtype=np.uint8),
        crs=meta.get("crs"),
        vertical_datum=None if datum in (None, "unknown") else datum,
    )


def _match_corners(vertices: np.ndarray, corners: np.ndarray, path: Path) -> np.ndarray:
    """Vertex index of every triangle corner by exact coordinates; clockwise rings (a TIN
    from elsewhere) are turned round."""
    keys = np.ascontiguousarray(vertices).view("V16").ravel()
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    query = np.ascontiguousarray(corners.reshape(-1, 2)).view("V16").ravel()
    at = np.searchsorted(sorted_keys, query).clip(0, max(len(keys) - 1, 0))
    if len(keys) == 0 or (sorted_keys[at] != query).any():
        raise CliError(f"{path}: a triangle corner is not a vertex of the vertices layer")
    tri = order[at].reshape(-1, 3).astype(np.int64)
    a, b, c = (vertices[tri[:, k]] for k in range(3))
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    tri[cross < 0] = tri[cross < 0][:, ::-1]
    return np.ascontiguousarray(tri)


# --------------------------------------------------------------------------------- run


def run(args: argparse.Namespace) -> dict[str, Any]:
    from ..io.atomic import check_output
    from ..products import contours as products

    started = time.perf_counter()
    log = Log(args.quiet, STAGES)
    check_output(args.output, [args.tin], args.overwrite)
    timings: dict[str, float] = {}

    def stage(name: str, work):
        log.progress(name, 0.0)
        t0 = time.perf_counter()
        result = work()
        timings[name] = time.perf_counter() - t0
        log.progress(name, 1.0)
        return result

    tin = stage("read", lambda: read_tin(args.tin))
    levels = products.choose_levels(tin.depth, args.levels, args.interval, args.base)
    lines = stage(
        "contours", lambda: products.contours(tin, levels, safety_depth=args.safety_depth)
    )
    areas = None if args.no_areas else stage("areas", lambda: products.depth_areas(tin, levels))
    stage(
        "write",
        lambda: products.write_contours_gpkg(
            args.output, lines, areas, tin.crs, overwrite=args.overwrite, inputs=[args.tin]
        ),
    )
    summary = {"input": str(args.tin), "output": str(args.output)}
    summary.update(products.summary(lines, areas))
    summary["triangles"] = tin.n_triangles
    summary["timings"] = {**timings, "total": time.perf_counter() - started}
    if args.safety_depth is not None and lines.safety_level is None:
        log.info(f"no contour level is at or deeper than the safety depth {args.safety_depth:g} m")
    return summary
