"""``tin-refine contours``: a TIN GeoPackage in, depth contours and depth areas out.

The TIN is read back from the layers ``tin-refine build`` writes by
:func:`tin_refine.io.read_tin.read_tin` (the same reader as ``tin-refine grid``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from ..io.read_tin import read_tin
from .common import CliError, Log, add_output_flags, need_module, reserve_outputs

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


# The TIN GeoPackage is read back by the same reader as `tin-refine grid`'s.


def run(args: argparse.Namespace) -> dict[str, Any]:
    from ..products import contours as products

    started = time.perf_counter()
    log = Log(args.quiet, STAGES)
    if args.output.suffix.lower() != ".gpkg":
        raise CliError(f"{args.output}: contours are written as a GeoPackage: give it a .gpkg name")
    need_module("pyogrio", f"writing {args.output}")
    reserve_outputs(args, [args.tin], [args.output])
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
