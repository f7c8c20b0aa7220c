"""``tin-refine tan``: terrain-aided navigation maps of a TIN GeoPackage.

Outputs by extension (``-o`` repeatable): ``.tif`` the per-cell TAN map (a GeoTIFF of named
bands), ``.gpkg`` the points along ``--track``; besides them ``--vehicle-map`` (the DEM a
vehicle loads, GMT netCDF or COG), ``--suitability`` (the class raster), ``--profile``
(PNG) and ``--report-html``. See ``docs/tan.md`` for the formulas.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path
from typing import Any

from .common import CliError, Log, add_output_flags
from .grid import S44_CHOICES, parse_cell

STAGES = ("read", "grid", "map", "track", "write")


def add_parser(sub: Any) -> None:
    from ..products.tan.sensors import SENSOR_KINDS

    p = sub.add_parser(
        "tan",
        help="terrain-aided navigation: terrain information, position bounds, suitability",
        description="How well a vehicle can fix its position by matching measured depths "
        "against this TIN: per cell of the DEM's grid (-o MAP.tif: depth gradient, slope, "
        "roughness, the Fisher information of a fix, its Cramer-Rao bound, worst axis and "
        "a suitability class) and along planned tracks (--track LINES -o POINTS.gpkg: the "
        "posterior bound as the vehicle runs the line, with drift between fixes).",
    )
    p.add_argument("tin", type=Path, help="TIN GeoPackage written by tin-refine build")
    p.add_argument(
        "-o",
        "--output",
        type=Path,
        action="append",
        required=True,
        help="MAP.tif (the per-cell map) or POINTS.gpkg (with --track); repeatable",
    )
    p.add_argument("--cell", help="cell size in metres (default: the sensor's resolution)")
    p.add_argument(
        "--bounds",
        nargs=4,
        metavar=("XMIN", "YMIN", "XMAX", "YMAX"),
        help="grid extent (default: the TIN's, snapped outward to multiples of the cell)",
    )
    p.add_argument(
        "--s44-order",
        choices=S44_CHOICES,
        default="1a",
        help="S-44 order of the DEM's uncertainty, whose band gives sigma_m (default: 1a)",
    )
    fix = p.add_argument_group("the fix")
    fix.add_argument(
        "--window",
        type=float,
        default=100.0,
        metavar="M",
        help="metres of track a fix uses, and the roughness square (default 100)",
    )
    fix.add_argument(
        "--heading",
        type=float,
        default=0.0,
        metavar="DEG",
        help="heading of the map's fixes, degrees clockwise from grid north "
        "(default 0; a track uses its own)",
    )
    fix.add_argument(
        "--classes",
        nargs=3,
        type=float,
        metavar=("GOOD", "FAIR", "POOR"),
        help="largest position bound, metres, of the classes good, fair and poor (default 2 5 15)",
    )
    fix.add_argument(
        "--min-relief",
        type=float,
        default=0.5,
        metavar="R",
        help="class none where the depths a fix reads vary (std) by less than R times their "
        "noise (default 0.5)",
    )
    s = p.add_argument_group("the sensor")
    s.add_argument(
        "--sensor",
        choices=SENSOR_KINDS,
        default="multibeam",
        help="multibeam swath, dvl (4 Janus beams) or single beam (default multibeam)",
    )
    s.add_argument(
        "--sensor-sigma",
        type=float,
        default=0.1,
        metavar="M",
        help="1-sigma depth noise of one beam, metres (default 0.1)",
    )
    s.add_argument(
        "--swath-width",
        type=float,
        default=100.0,
        metavar="M",
        help="multibeam swath width across track, metres (default 100)",
    )
    s.add_argument("--beams", type=int, default=128, help="multibeam beams (default 128)")
    s.add_argument(
        "--beam-angle",
        type=float,
        default=30.0,
        metavar="DEG",
        help="DVL beam angle from vertical (default 30)",
    )
    s.add_argument(
        "--altitude",
        type=float,
        default=30.0,
        metavar="M",
        help="altitude above the seabed, metres (DVL footprints; default 30)",
    )
    s.add_argument(
        "--beam-width",
        type=float,
        default=1.5,
        metavar="DEG",
        help="beam width, degrees (the footprint; default 1.5)",
    )
    s.add_argument(
        "--speed", type=float, default=1.5, metavar="M/S", help="vehicle speed, m/s (default 1.5)"
    )
    s.add_argument(
        "--ping-rate", type=float, default=1.0, metavar="HZ", help="pings per second (default 1)"
    )
    t = p.add_argument_group("planned tracks")
    t.add_argument("--track", metavar="F[:LAYER]", help="line layer of planned tracks")
    t.add_argument("--assume-crs", help="CRS of a track layer that states none")
    t.add_argument(
        "--spacing",
        type=float,
        default=100.0,
        metavar="N",
        help="a point every N metres along each track (default 100)",
    )
    t.add_argument(
        "--drift",
        type=float,
        default=1.0,
        metavar="M",
        help="dead-reckoning error, 1-sigma per axis after 1 km without fixes, "
        "metres (random walk; default 1)",
    )
    t.add_argument(
        "--initial-sigma",
        type=float,
        default=5.0,
        metavar="M",
        help="1-sigma position error per axis at a track's start (default 5)",
    )
    t.add_argument("--profile", type=Path, metavar="PNG", help="profile plot of the tracks")
    v = p.add_argument_group("for the vehicle")
    v.add_argument(
        "--vehicle-map",
        type=Path,
        metavar="OUT",
        help="the DEM to load, .nc (GMT grid + <stem>_std.nc) or .tif (COG)",
    )
    v.add_argument(
        "--suitability",
        type=Path,
        metavar="OUT",
        help="the suitability classes alone, .tif (COG) or .nc",
    )
    v.add_argument("--report-html", type=Path, metavar="OUT", help="an HTML report")
    add_output_flags(p)
    p.set_defaults(run=run, done=done)


def done(args: argparse.Namespace, summary: dict[str, Any]) -> str:
    parts = []
    if "map" in summary:
        m = summary["map"]
        counts = ", ".join(f"{n} {k}" for k, n in m["class_cells"].items())
        parts.append(f"{m['nx']} x {m['ny']} cells of {m['cell']:g} m ({counts})")
    for t in summary.get("tracks", []):
        parts.append(
            f"track {t['track']}: {t['length_m']:.0f} m, final bound {t['final_bound_m']:.2f} m"
        )
    return "; ".join(parts) + " -> " + ", ".join(summary["outputs"])


def _options(args: argparse.Namespace):
    from ..products.tan import Sensor, TanOptions, Thresholds
    from ..products.tan.track import TrackOptions

    sensor = Sensor(
        kind=args.sensor,
        sigma=args.sensor_sigma,
        swath_width=args.swath_width,
        beams=args.beams,
        beam_angle=args.beam_angle,
        altitude=args.altitude,
        beam_width=args.beam_width,
        speed=args.speed,
        ping_rate=args.ping_rate,
    )
    limits = args.classes or (Thresholds.good, Thresholds.fair, Thresholds.poor)
    thresholds = Thresholds(*limits, min_relief=args.min_relief)
    fix = TanOptions(window=args.window, heading=args.heading, sensor=sensor,
                     thresholds=thresholds)  # fmt: skip
    track = TrackOptions(
        spacing=args.spacing,
        drift=args.drift,
        initial_sigma=args.initial_sigma,
        window=args.window,
        sensor=sensor,
        thresholds=thresholds,
    )
    return fix, track


def _outputs(args: argparse.Namespace) -> tuple[list[Path], list[Path]]:
    maps, points = [], []
    for out in args.output:
        suffix = out.suffix.lower()
        if suffix in (".tif", ".tiff"):
            maps.append(out)
        elif suffix == ".gpkg":
            points.append(out)
        else:
            raise CliError(f"{out}: -o takes a .tif (the TAN map) or a .gpkg (track points)")
    if points and not args.track:
        raise CliError(f"{points[0]}: track points need --track LINES")
    if args.track and not points:
        raise CliError("--track needs an output .gpkg for its points (-o POINTS.gpkg)")
    if args.profile and not args.track:
        raise CliError("--profile needs --track")
    return maps, points


def _check_outputs(args: argparse.Namespace, maps: list[Path], points: list[Path]) -> list[Path]:
    from ..io.atomic import check_output
    from ..io.layers import parse_spec
    from ..products.rasters import output_paths
    from ..products.tan import writers

    inputs = [args.tin]
    if args.track:
        inputs.append(parse_spec(args.track)[0])
    targets = list(maps) + list(points)
    if args.vehicle_map:
        writers.check_suffix(args.vehicle_map, writers.VEHICLE_SUFFIXES, "--vehicle-map")
        fmt = "nc" if args.vehicle_map.suffix.lower() == ".nc" else "cog"
        targets += output_paths(args.vehicle_map, fmt)
    if args.suitability:
        writers.check_suffix(args.suitability, writers.VEHICLE_SUFFIXES, "--suitability")
        targets.append(args.suitability)
    if args.profile:
        targets.append(args.profile)
    if args.report_html:
        from ..products.tan.report import check_html_output

        check_html_output(args.report_html, inputs, args.overwrite)
        targets.append(args.report_html)
    seen: set[Path] = set()
    for target in targets:
        key = target.resolve()
        if key in seen:
            raise CliError(f"{target}: named as two outputs")
        seen.add(key)
        check_output(target, inputs, args.overwrite)
    return inputs


def _bounds(values: list[str] | None) -> tuple[float, ...] | None:
    if values is None:
        return None
    try:
        return tuple(float(v) for v in values)
    except ValueError:
        raise CliError(f"--bounds needs four numbers, got {' '.join(values)}") from None


def run(args: argparse.Namespace) -> dict[str, Any]:
    from ..io.read_tin import read_tin
    from ..products.grid import UncertaintyModel, grid_surface
    from ..products.tan import writers
    from ..products.tan.cellmap import map_of_terrain
    from ..products.tan.terrain import terrain_of
    from ..products.tan.track import track_bound
    from ..products.tan.track_lines import check_projected, read_track_lines

    started = time.perf_counter()
    log = Log(args.quiet, STAGES)
    fix_options, track_options = _options(args)
    maps, points = _outputs(args)
    if not args.tin.exists():
        raise CliError(f"{args.tin}: no such file")
    inputs = _check_outputs(args, maps, points)
    bounds = _bounds(args.bounds)
    cell = parse_cell(args.cell) if args.cell is not None else fix_options.sensor.resolution()
    timings: dict[str, float] = {}

    def stage(name: str, t0: float) -> None:
        timings[name] = time.perf_counter() - t0
        log.progress(name, 1.0)

    t0 = time.perf_counter()
    log.progress("read", 0.0)
    tin = read_tin(args.tin)
    check_projected(tin.crs, str(args.tin))
    tracks = []
    if args.track:
        tracks = read_track_lines(args.track, tin.crs, assume_crs=args.assume_crs)
    stage("read", t0)

    t0 = time.perf_counter()
    log.progress("grid", 0.0)
    model = UncertaintyModel(order=args.s44_order)
    grid = grid_surface(tin, cell, bounds=bounds, model=model, triangles=True)
    terrain = terrain_of(tin, grid)
    stage("grid", t0)

    tan = None
    if maps or args.vehicle_map or args.suitability or args.report_html:
        t0 = time.perf_counter()
        log.progress("map", 0.0)
        tan = map_of_terrain(terrain, fix_options)
        stage("map", t0)

    results = []
    if tracks:
        t0 = time.perf_counter()
        log.progress("track", 0.0)
        results = [track_bound(terrain, xy, track_options, track=fid) for fid, xy in tracks]
        stage("track", t0)

    t0 = time.perf_counter()
    log.progress("write", 0.0)
    written: list[Path] = []
    for out in maps:
        written.append(writers.write_tan_raster(tan, out, overwrite=args.overwrite))
    summary: dict[str, Any] = {
        "input": str(args.tin),
        "crs": tin.crs,
        "vertical_datum": tin.vertical_datum,
        "cell": grid.cell,
        "window_m": fix_options.window,
        "heading_deg": fix_options.heading,
        "sensor": fix_options.sensor.describe(),
        "sensor_resolution_m": fix_options.sensor.resolution(),
        "thresholds": fix_options.thresholds.describe(),
        "uncertainty_model": grid.describe_uncertainty(),
    }
    if results:
        summary.update(drift_m_per_km=track_options.drift,
                       initial_sigma_m=track_options.initial_sigma)  # fmt: skip
        meta = {
            "sensor": fix_options.sensor.describe(),
            "window_m": f"{track_options.window:g}",
            "drift": f"{track_options.drift:g} m per axis after 1 km (random walk)",
            "initial_sigma": f"{track_options.initial_sigma:g} m per axis",
            "classes": fix_options.thresholds.describe(),
            "vertical_datum": tin.vertical_datum or "unknown",
            "depth_positive": "down",
        }
        for out in points:
            written.append(writers.write_track_gpkg(
                results, out, tin.crs, overwrite=args.overwrite, inputs=inputs, metadata=meta
            ))  # fmt: skip
        if args.profile:
            from ..products.tan.report import write_profile_png

            written.append(write_profile_png(results, args.profile, datum=tin.vertical_datum,
                                             overwrite=args.overwrite))  # fmt: skip
    if args.vehicle_map:
        written += writers.write_vehicle_map(tan, args.vehicle_map, overwrite=args.overwrite,
                                             inputs=inputs)  # fmt: skip
    if args.suitability:
        written.append(writers.write_suitability(tan, args.suitability, overwrite=args.overwrite))
    if tan is not None:
        summary["map"] = tan.summary()
    if results:
        summary["tracks"] = [r.figures for r in results]
    if args.report_html:
        from ..products.tan.report import write_report_html

        written.append(write_report_html(args.report_html, summary, results, tan,
                                         overwrite=args.overwrite))  # fmt: skip
    stage("write", t0)
    timings["total_with_io"] = time.perf_counter() - started
    summary["outputs"] = [str(p) for p in written]
    summary["timings"] = timings
    return _finite(summary)


def _finite(value: Any) -> Any:
    """JSON has no infinity: an infinite bound becomes null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value
