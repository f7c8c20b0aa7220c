"""``tin-refine build``: survey files in, a conforming TIN with Z out."""

from __future__ import annotations

import argparse
import dataclasses
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from .. import api, s57_rules
from ..io.atomic import check_output
from ..pipeline import MERGE_RULES, STEINER_Z, BuildOptions, build_tin
from . import grid as grid_cli
from .common import CliError, Log, add_output_flags, need_module, reserve_outputs

STAGES = ("read", "merge", "snap", "engine", "check", "z", "domain", "write")

# Layers of an S-57 cell named without a layer: what each input role reads.
S57_DEFAULTS = dict(s57_rules.DEFAULT_LAYERS)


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
    p.add_argument(
        "soundings",
        nargs="+",
        metavar="SOUNDINGS[:LAYER][@PRIORITY]",
        help="sounding layers (points; XYZ/CSV text; S-57; a GDAL source such as PG:... or "
        "/vsizip/...; name a layer of a source with colons as SOURCE|layername=LAYER). "
        "@PRIORITY compiles several surveys: within the coverage of a higher priority, "
        "soundings of lower ones are dropped (higher numbers win)",
    )
    p.add_argument(
        "-o",
        "--output",
        type=output_target,
        action="append",
        required=True,
        help="output TIN, format by extension: .gpkg, .shp, .xml (LandXML), .2dm, or a "
        "PostGIS database, PG:CONNECTION|layername=[SCHEMA.]PREFIX (tables PREFIX_triangles, "
        "PREFIX_vertices, PREFIX_constraint_edges, PREFIX_metadata, in one transaction); "
        "repeatable",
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
        help="survey boundary polygon: triangles outside it are removed (a chart cell: "
        "its M_COVR coverage)",
    )
    p.add_argument(
        "--hazards",
        action="append",
        default=[],
        metavar="FILE[:LAYER]",
        help="charted hazards (S-57 UWTROC, WRECKS, OBSTRN with VALSOU; a cell without a "
        "layer reads all three) added as soundings that no merge makes deeper",
    )
    p.add_argument(
        "--coverage",
        action="append",
        default=[],
        metavar="FILE[:LAYER]@PRIORITY",
        help="where the surveys of PRIORITY were made (polygons); default: a chart cell's "
        "M_COVR, else the convex hull of their soundings",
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


def output_target(text: str) -> Path:
    """A file path, or a PostGIS target kept as the text GDAL would take."""
    from ..io.layers import DataSource, is_postgis

    return DataSource(text) if is_postgis(text) else Path(text)  # type: ignore[return-value]


def shown(out: Any) -> str:
    """An output as messages and the report name it (a database's password hidden)."""
    from ..io.layers import is_postgis

    if is_postgis(out):
        from ..io.postgis import _shown

        return _shown(str(out))
    return str(out)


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


def split_priority(spec: str) -> tuple[str, int | None]:
    """``"a.gpkg:soundings@2"`` → ``("a.gpkg:soundings", 2)``; no ``@N`` → priority None.
    A file whose own name ends in ``@N`` is named as it is (it exists)."""
    text, at, number = spec.rpartition("@")
    if not at or not number.lstrip("-").isdigit() or Path(spec).exists():
        return spec, None
    return text, int(number)


def _expand(specs: list[str], role: str) -> list[str]:
    """A chart cell named without a layer stands for its default layers of ``role``."""
    from ..io.layers import LAYER_SUFFIX, is_s57, parse_spec

    out = []
    for spec in specs:
        path, layer = parse_spec(spec)
        if layer is None and is_s57(path):
            names = set(_layers_or_none(path))
            out.extend(
                f"{path}{LAYER_SUFFIX}{name}" for name in S57_DEFAULTS[role] if name in names
            )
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
    from ..io.layers import parse_spec

    common = {"vertical_datum": args.vertical_datum, "assume_crs": args.assume_crs}
    soundings = []
    coverage_specs = []
    for given in args.soundings:
        spec, priority = split_priority(given)
        for one in _expand([spec], "soundings"):
            points = vector.read_points(
                one, z_field=args.z_field, z_positive=args.z_positive, **common
            )
            soundings.append(dataclasses.replace(points, priority=priority or 0))
        path, layer = parse_spec(spec)
        if priority is not None and layer is None and is_s57_path(path):
            coverage_specs += [(s, priority) for s in _expand([str(path)], "coverage")]
    notes = []
    for spec in _expand(args.hazards, "hazards"):
        hazards, without_depth = vector.read_hazards(spec, **common)
        soundings.append(hazards)
        if without_depth:
            notes.append(
                f"{hazards.source}: {without_depth} hazards without a depth (VALSOU) left out"
            )
    for given in args.coverage:
        spec, priority = split_priority(given)
        if priority is None:
            raise CliError(f"--coverage {given}: name the priority it is the coverage of, @N")
        coverage_specs += [(s, priority) for s in _expand([spec], "coverage")]
    lines = []
    for spec, priority in coverage_specs:
        ring = vector.read_lines(spec, "coverage", **common)
        lines.append(dataclasses.replace(ring, priority=priority))
    for spec in _expand(args.breaklines, "breaklines"):
        path, layer = parse_spec(spec)
        kind = s57_rules.line_kind(s57_rules.chart_class(str(path), layer), "breakline")
        lines.append(
            vector.read_lines(
                spec,
                "contour" if kind == "contour" else "breakline",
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
    survey.notes += notes
    if args.vertical_datum:
        survey.vertical_datum = args.vertical_datum
    return survey


def is_s57_path(path: Path) -> bool:
    from ..io.layers import is_s57

    return is_s57(path)


def _coast_kind(spec: str) -> str:
    """Polygons are land (their inside is land); lines are coastline."""
    from ..io.layers import choose_layer, parse_spec, read_info

    path, layer = parse_spec(spec)
    name = choose_layer(path, layer)
    entry = s57_rules.chart_class(str(path), name)
    if entry is not None:  # S-57: the class says (LNDARE has a mixed geometry type in GDAL)
        return s57_rules.line_kind(entry, "coastline")
    info = read_info(path, name)
    kind = str(info.get("geometry_type") or "")
    return "land" if "polygon" in kind.lower() else "coastline"


def input_paths(args: argparse.Namespace) -> list[Path]:
    from ..io.layers import parse_spec

    specs = [split_priority(s)[0] for s in [*args.soundings, *args.coverage]]
    specs += [*args.breaklines, *args.contours, *args.coastline, *args.boundary, *args.hazards]
    return [parse_spec(s)[0] for s in specs]


def check_outputs(args: argparse.Namespace, inputs: list[Path]) -> list[Path]:
    """Every output of ``args`` checked (format, directory, inputs, existing, modules)
    and reserved, before anything is read; returns every file the build may write."""
    from ..io import writers
    from ..io.layers import is_postgis

    targets: list[Path] = []
    for out in args.output:
        if is_postgis(out):
            need_module("psycopg", f"writing {shown(out)}")
            from ..io import postgis

            postgis.check_output(str(out), args.overwrite)
            continue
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
    files = [out for out in args.output if not is_postgis(out)]
    parts = [p for out in files for p in writers.output_files(out) if p not in targets]
    return reserve_outputs(args, inputs, targets) + parts


def run(args: argparse.Namespace) -> dict[str, Any]:
    from ..io.crs import geodesic_summary
    from ..io.layers import is_postgis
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
        for warning in surface.report.get("warnings", []):
            log.warning(warning)
        if surface.report["soundings_outside_domain"]:
            log.warning(surface.report["notes"][-1])
        # The last check that needs the TIN, before any of it is written.
        grid_cli.check_dem_grid(args, surface)

        log.progress("write", 0.0)
        write_started = time.perf_counter()
        for out in args.output:
            if is_postgis(out):
                from ..io import postgis

                postgis.write_tin(surface, str(out), overwrite=args.overwrite)
            else:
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
    summary["inputs"] = survey.input_summary()
    summary["outputs"] = [shown(o) for o in args.output]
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
