"""``tin-refine build``: survey files in, a conforming TIN with Z out."""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from .. import api
from ..io.atomic import check_output
from ..pipeline import MERGE_RULES, STEINER_Z, BuildOptions, build_tin
from . import grid as grid_cli
from .common import CliError, Log, add_output_flags, need_module, reserve_outputs

STAGES = ("read", "merge", "snap", "engine", "check", "z", "domain", "write")

# Layers of an S-57 cell named without a layer: what each input role reads.
S57_DEFAULTS = {
    "soundings": ("SOUNDG",),
    "breaklines": ("DEPCNT", "DRGARE"),
    "contours": ("DEPCNT",),
    "coastline": ("COALNE", "LNDARE"),
    "boundary": (),
}


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "build",
        help="build a conforming TIN with Z from survey files",
        description="Soundings plus breaklines, coastlines and a survey boundary in; a "
        "conforming Delaunay TIN with Z for every vertex, land removed, out. A file "
        "argument may name its layer as FILE:LAYER; a chart cell's layers are picked by "
        "their S-57 names (a cell given without a layer reads SOUNDG as soundings, DEPCNT "
        "as breaklines, COALNE and LNDARE as coastline).",
    )
    p.add_argument("soundings", nargs="+", help="sounding layers (points; XYZ/CSV text; S-57)")
    p.add_argument(
        "-o",
        "--output",
        type=Path,
        action="append",
        required=True,
        help="output TIN, format by extension: .gpkg, .shp, .xml (LandXML), .2dm; repeatable",
    )
    p.add_argument(
        "--breaklines",
        action="append",
        default=[],
        metavar="FILE[:LAYER]",
        help="breakline layer (2-D: Z from the surface; 3-D: Z from the line); repeatable",
    )
    p.add_argument(
        "--contours",
        action="append",
        default=[],
        metavar="FILE[:LAYER]",
        help="depth contours: breaklines whose Z is their depth field (VALDCO, depth, ...)",
    )
    p.add_argument(
        "--coastline",
        action="append",
        default=[],
        metavar="FILE[:LAYER]",
        help="coastline lines or land polygons; repeatable",
    )
    p.add_argument(
        "--boundary",
        action="append",
        default=[],
        metavar="FILE[:LAYER]",
        help="survey boundary polygon: triangles outside it are removed",
    )
    z = p.add_argument_group("heights")
    z.add_argument(
        "--z-field", help="sounding field holding Z (default: geometry Z or a depth-named field)"
    )
    z.add_argument(
        "--z-positive",
        choices=("down", "up"),
        help="sign of the soundings' Z (default: down for depth-named fields, else required)",
    )
    z.add_argument("--breaklines-z-field", help="breakline field holding Z (default: geometry Z)")
    z.add_argument(
        "--breaklines-z-positive",
        choices=("down", "up"),
        help="sign of the breaklines' Z (same default rule)",
    )
    z.add_argument(
        "--vertical-datum", help="vertical datum name carried to the outputs (e.g. MLLW)"
    )
    z.add_argument(
        "--coast-z",
        type=float,
        default=0.0,
        help="elevation of coastline vertices without Z (default: 0 at the datum)",
    )
    z.add_argument(
        "--steiner-z",
        choices=STEINER_Z,
        default="linear",
        help="Z of added points: linear along their line, or from the surface",
    )
    c = p.add_argument_group("coordinates")
    c.add_argument(
        "--crs",
        help="working CRS (default: the inputs' projected CRS, or UTM for geographic input)",
    )
    c.add_argument("--assume-crs", help="CRS for inputs that have none (e.g. EPSG:32618)")
    r = p.add_argument_group("rules")
    r.add_argument(
        "--merge-tolerance",
        type=float,
        default=0.01,
        help="soundings closer than this (metres) are merged (default: 0.01)",
    )
    r.add_argument(
        "--merge-rule",
        choices=MERGE_RULES,
        default="shoal",
        help="which depth a merged group keeps (default: shoal)",
    )
    r.add_argument(
        "--max-edge",
        type=float,
        help="trim triangles on the outer hull with an open edge longer than this",
    )
    r.add_argument("--method", choices=api.METHODS, default="etcm", help="refinement method")
    r.add_argument("--max-steiner", type=int, help="Steiner budget")
    r.add_argument(
        "--check", action="store_true", help="validate the TIN with exact predicates before writing"
    )
    p.add_argument(
        "--report-html",
        type=Path,
        metavar="OUT.html",
        help="write a self-contained HTML quality report (needs matplotlib)",
    )
    grid_cli.add_dem_options(p)
    add_output_flags(p)
    p.set_defaults(run=run, done=done)


def done(args: argparse.Namespace, summary: dict[str, Any]) -> str:
    written = [str(o) for o in summary.get("outputs", args.output)]
    if getattr(args, "report_html", None):
        written.append(str(args.report_html))
    outs = ", ".join(written)
    return (
        f"{summary['soundings_read']} soundings ({summary['soundings_merged']} merged), "
        f"{summary['steiner_added']} Steiner points -> {summary['triangles']} triangles "
        f"in {summary['timings']['total_with_io']:.2f} s -> {outs}"
    )


def _expand(specs: list[str], role: str) -> list[str]:
    """A chart cell named without a layer stands for its default layers of ``role``."""
    from ..io.layers import is_s57, parse_spec

    out = []
    for spec in specs:
        path, layer = parse_spec(spec)
        if layer is None and is_s57(path):
            names = set(_layers_or_none(path))
            out.extend(f"{path}:{name}" for name in S57_DEFAULTS[role] if name in names)
        else:
            out.append(spec)
    return out


def _layers_or_none(path: Path) -> list[str]:
    from ..io.layers import layer_names

    return layer_names(path)


def read_survey(args: argparse.Namespace):
    """All inputs of ``args`` read and transformed into one working CRS."""
    from ..io import crs as crs_io
    from ..io import vector

    common = {"vertical_datum": args.vertical_datum, "assume_crs": args.assume_crs}
    soundings = [
        vector.read_points(spec, z_field=args.z_field, z_positive=args.z_positive, **common)
        for spec in _expand(args.soundings, "soundings")
    ]
    lines = []
    for spec in _expand(args.breaklines, "breaklines"):
        lines.append(
            vector.read_lines(
                spec,
                "contour" if spec.upper().endswith(":DEPCNT") else "breakline",
                z_field=args.breaklines_z_field,
                z_positive=args.breaklines_z_positive,
                **common,
            )
        )
    for spec in _expand(args.contours, "contours"):
        lines.append(vector.read_lines(spec, "contour", **common))
    for spec in _expand(args.coastline, "coastline"):
        lines.append(vector.read_lines(spec, _coast_kind(spec), **common))
    for spec in _expand(args.boundary, "boundary"):
        lines.append(vector.read_lines(spec, "boundary", **common))
    survey = crs_io.to_working_crs(soundings, lines, crs=args.crs)
    if args.vertical_datum:
        survey.vertical_datum = args.vertical_datum
    return survey


def _coast_kind(spec: str) -> str:
    """Polygons are land (their inside is land); lines are coastline."""
    import pyogrio

    from ..io.layers import choose_layer, open_options, parse_spec

    path, layer = parse_spec(spec)
    name = choose_layer(path, layer)
    if name.upper() == "LNDARE":  # S-57 land areas: mixed geometry type in GDAL
        return "land"
    info = pyogrio.read_info(str(path), layer=name, **open_options(path))
    kind = str(info.get("geometry_type") or "")
    return "land" if "polygon" in kind.lower() else "coastline"


def input_paths(args: argparse.Namespace) -> list[Path]:
    from ..io.layers import parse_spec

    specs = [*args.soundings, *args.breaklines, *args.contours, *args.coastline, *args.boundary]
    return [parse_spec(s)[0] for s in specs]


def check_outputs(args: argparse.Namespace, inputs: list[Path]) -> list[Path]:
    """Every output of ``args`` checked (format, directory, inputs, existing, modules)
    and reserved, before anything is read; returns every file the build may write."""
    from ..io import writers

    targets: list[Path] = []
    for out in args.output:
        fmt = writers.format_for(out)
        for module in writers.MODULES[fmt]:
            need_module(module, f"writing {out}")
        files = writers.output_files(out, fmt)
        main = writers.output_paths(out, fmt)
        for part in files:
            if part not in main:
                check_output(part, inputs, args.overwrite)
        targets += main
    targets += grid_cli.dem_outputs(args)
    if args.report_html:
        from ..products.report import check_report_output

        if args.report_html.suffix.lower() not in (".html", ".htm"):
            raise CliError(f"{args.report_html}: --report-html writes HTML: give it a .html name")
        check_report_output(args.report_html, inputs, args.overwrite)
        targets.append(args.report_html)
    parts = [p for out in args.output for p in writers.output_files(out) if p not in targets]
    return reserve_outputs(args, inputs, targets) + parts


def run(args: argparse.Namespace) -> dict[str, Any]:
    from ..io.crs import geodesic_summary
    from ..io.writers import write_tin

    started = time.perf_counter()
    stages = STAGES if args.check else tuple(s for s in STAGES if s != "check")
    log = Log(args.quiet, stages)
    inputs = input_paths(args)
    # Refuse bad outputs before the work, not after.
    grid_cli.check_dem(args, inputs)
    check_outputs(args, inputs)

    log.progress("read", 0.0)
    survey = read_survey(args)
    log.progress("read", 1.0)
    grid_cli.check_dem_survey(args, survey.crs, survey.vertical_datum)
    options = BuildOptions(
        merge_tolerance=args.merge_tolerance,
        merge_rule=args.merge_rule,
        coast_z=args.coast_z,
        steiner_z=args.steiner_z,
        max_edge=args.max_edge,
        method=args.method,
        max_steiner=args.max_steiner,
        check=args.check,
    )
    read_seconds = time.perf_counter() - started
    # The report's geodesic figures transform every input vertex to longitude and
    # latitude; they need only the survey, so they run on the second core meanwhile.
    with ThreadPoolExecutor(max_workers=1) as pool:
        geodesic = pool.submit(geodesic_summary, survey)
        try:
            surface = build_tin(survey, options, progress=log.progress)
        except BaseException:
            geodesic.cancel()
            raise
        if surface.report["soundings_outside_domain"]:
            log.warning(surface.report["notes"][-1])
        # The last check that needs the TIN, before any of it is written.
        grid_cli.check_dem_grid(args, surface)

        log.progress("write", 0.0)
        write_started = time.perf_counter()
        for out in args.output:
            write_tin(surface, out, overwrite=args.overwrite, inputs=inputs)
        log.progress("write", 1.0)
        write_seconds = time.perf_counter() - write_started
        geodesic_figures = geodesic.result()

    summary = dict(surface.report)
    summary["timings"] = {
        "read": read_seconds,
        **summary["timings"],
        "write": write_seconds,
        "total_with_io": time.perf_counter() - started,
    }
    summary["inputs"] = {
        "soundings": [p.source for p in survey.soundings],
        "lines": [
            {"source": ln.source, "kind": ln.kind, "parts": ln.n_parts} for ln in survey.lines
        ],
    }
    summary["outputs"] = [str(o) for o in args.output]
    if args.dem is not None:
        summary["dem"] = grid_cli.write_dem(surface, args, inputs)
        summary["outputs"] += summary["dem"]["outputs"]
        for note in summary["dem"]["notes"]:
            log.warning(note)
    summary["geodesic"] = geodesic_figures
    if args.report_html:
        from ..products.grid import UncertaintyModel
        from ..products.report import write_report_html

        model = UncertaintyModel(
            order=args.s44_order, max_distance=grid_cli.parse_distance(args.max_distance)
        )
        write_report_html(
            surface, args.report_html, summary=summary, overwrite=args.overwrite, model=model
        )
    return summary
