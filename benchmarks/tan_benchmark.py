"""Speed of the terrain-aided navigation map (issue 19: a 10 km × 10 km TIN at 5 m cells
in under 10 s on the development machine; not run by CI).

    python benchmarks/tan_benchmark.py [--points 1000000] [--cell 5] [--repeats 3]
        [--out benchmarks/results/tan_benchmark.md]

The TIN: ``--points`` uniform random soundings over 10 km × 10 km (UTM-sized
coordinates) with a relief of long swells and random mounds, built by the project's
pipeline (``build_tin``) and written as a TIN GeoPackage (``write_tin``), not timed. Then,
``--repeats`` times each:

* the Python API from the TIN in memory: ``grid_surface`` (the DEM, keeping the owner
  triangles), ``terrain_of`` (their planes and ``σ_m``) and ``map_of_terrain`` (every
  band);
* the command line end to end, ``tin-refine tan TIN.gpkg -o TAN.tif --cell 5`` in a fresh
  process (reading the GeoPackage, the map, writing the COG), its stage timings from
  ``--json``;
* a 10 km track (``--track``) across it with the points GeoPackage.

Default sensor (multibeam, 128 beams over 100 m, a ping every 1.5 m) and window (100 m).
Wall clock and this process's CPU seconds are both printed: the machine is shared.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

import numpy as np

from tin_refine.io.writers import write_tin
from tin_refine.pipeline import BuildOptions, build_tin
from tin_refine.products.grid import grid_surface
from tin_refine.products.tan import TanOptions
from tin_refine.products.tan.cellmap import map_of_terrain
from tin_refine.products.tan.terrain import terrain_of
from tin_refine.survey import Points, Survey

HERE = Path(__file__).resolve().parent
SIDE = 10_000.0
ORIGIN = np.array([500_000.0, 5_000_000.0])
CRS = "EPSG:32618"


def soundings(n: int) -> Points:
    rng = np.random.default_rng(19)
    local = rng.uniform(0.0, SIDE, (n, 2))
    x, y = local[:, 0], local[:, 1]
    depth = 80.0 + 15.0 * np.sin(x / 900.0) * np.cos(y / 1300.0) + 4.0 * np.sin((x + y) / 210.0)
    for cx, cy, w, h in rng.uniform([0, 0, 30, -6], [SIDE, SIDE, 120, 6], (400, 4)):
        depth -= h * np.exp(-0.5 * ((x - cx) ** 2 + (y - cy) ** 2) / w**2)
    return Points(xy=ORIGIN + local, z=-depth, fid=np.arange(n), source="synthetic", crs=CRS)


def timed(f):
    wall, cpu = time.perf_counter(), time.process_time()
    out = f()
    return out, time.perf_counter() - wall, time.process_time() - cpu


def write_track(path: Path) -> None:
    import pyogrio
    import shapely

    line = shapely.LineString([ORIGIN + [200.0, 500.0], ORIGIN + [9_800.0, 9_500.0]])
    pyogrio.raw.write(str(path), np.array([shapely.to_wkb(line)], dtype=object),
                      [np.array([1])], ["id"], layer="route", driver="GPKG",
                      geometry_type="LineString", crs=CRS)  # fmt: skip


def cli(args: list[str]) -> tuple[dict, float]:
    exe = Path(sys.executable).with_name("tin-refine")
    started = time.perf_counter()
    run = subprocess.run([str(exe), *args, "--json", "-q"], capture_output=True, text=True,
                         check=True)  # fmt: skip
    return json.loads(run.stdout), time.perf_counter() - started


def verdict(seconds: float, target: float = 10.0) -> str:
    return f"{seconds:.2f} s, {'met' if seconds < target else 'not met'}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--cell", type=float, default=5.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=Path, default=HERE / "results" / "tan_benchmark.md")
    args = ap.parse_args()
    # The TIN, three maps and the track points take about a gigabyte: removed at the end.
    with tempfile.TemporaryDirectory(prefix="tan_bench_") as tmp:
        return measure(args, Path(tmp))


def measure(args: argparse.Namespace, work: Path) -> int:
    load0 = os.getloadavg()[0]
    survey = Survey(soundings=[soundings(args.points)], crs=CRS)
    tin, build_s, _ = timed(partial(build_tin, survey, BuildOptions()))
    gpkg = work / "tin.gpkg"
    write_tin(tin, gpkg)
    track = work / "track.gpkg"
    write_track(track)
    rows = []
    for r in range(args.repeats):
        grid, g_wall, g_cpu = timed(partial(grid_surface, tin, args.cell, triangles=True))
        terrain, t_wall, t_cpu = timed(partial(terrain_of, tin, grid))
        tan, m_wall, m_cpu = timed(partial(map_of_terrain, terrain, TanOptions()))
        api = g_wall + t_wall + m_wall
        out = work / f"tan_{r}.tif"
        summary, cli_wall = cli(["tan", str(gpkg), "-o", str(out), "--cell", str(args.cell)])
        points = work / f"points_{r}.gpkg"
        tsum, track_wall = cli(["tan", str(gpkg), "--track", str(track), "-o", str(points),
                                "--cell", str(args.cell)])  # fmt: skip
        rows.append({
            "grid": (g_wall, g_cpu), "terrain": (t_wall, t_cpu), "map": (m_wall, m_cpu),
            "api": api, "cli": cli_wall, "cli_stages": summary["timings"],
            "track_cli": track_wall, "track_stages": tsum["timings"],
            "track_km": tsum["tracks"][0]["length_m"] / 1000.0,
        })  # fmt: skip
        print(f"repeat {r}: API {api:.2f} s, CLI {cli_wall:.2f} s, track CLI "
              f"{track_wall:.2f} s", file=sys.stderr)  # fmt: skip
        del grid, terrain, tan
    cells = summary["map"]["nx"] * summary["map"]["ny"]
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024  # bytes (Linux)
    best = min(rows, key=lambda r: r["api"])
    lines = [
        (
            f"# TAN map speed ({platform.machine()}, {os.cpu_count()} cores, load average "
            f"{load0:.1f} at start, {os.getloadavg()[0]:.1f} at the end)"
        ),
        "",
        (
            f"`python benchmarks/tan_benchmark.py --points {args.points} --cell {args.cell:g} "
            f"--repeats {args.repeats}`. TIN: {tin.n_vertices:,} vertices, "
            f"{tin.n_triangles:,} triangles over 10 km × 10 km (built in {build_s:.1f} s, not "
            f"timed below); grid {summary['map']['nx']} × {summary['map']['ny']} = {cells:,} "
            f"cells of {args.cell:g} m; default sensor and window ({summary['sensor']}; "
            f"window {summary['window_m']:g} m, {summary['map']['fix_cells']} cells per fix)."
        ),
        "",
        (
            "| repeat | grid_surface s (cpu) | terrain_of s (cpu) | map_of_terrain s (cpu) | "
            "API total s | CLI end to end s | CLI read / grid / map / write s | 10 km track "
            "CLI s |"
        ),
        "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for k, r in enumerate(rows):
        st = r["cli_stages"]
        lines.append(
            f"| {k} | {r['grid'][0]:.2f} ({r['grid'][1]:.2f}) | {r['terrain'][0]:.2f} "
            f"({r['terrain'][1]:.2f}) | {r['map'][0]:.2f} ({r['map'][1]:.2f}) | "
            f"{r['api']:.2f} | {r['cli']:.2f} | {st['read']:.2f} / {st['grid']:.2f} / "
            f"{st['map']:.2f} / {st['write']:.2f} | {r['track_cli']:.2f} |"
        )
    lines += [
        "",
        (
            f"Best API total {best['api']:.2f} s; CLI end to end best "
            f"{min(r['cli'] for r in rows):.2f} s, median "
            f"{float(np.median([r['cli'] for r in rows])):.2f} s (a fresh process: Python start "
            "and imports included)."
        ),
        "",
        (
            f"Target (issue 19): under 10 s. From the TIN in memory to every band (the API "
            f"total): {verdict(best['api'])}. From the TIN GeoPackage to the written map "
            f"(the CLI's best): {verdict(min(r['cli'] for r in rows))}."
        ),
        "",
        (
            f"Peak resident memory of the largest CLI run: {peak / 1e6:.0f} MB "
            f"({peak / cells:.0f} bytes per cell)."
        ),
    ]
    text = "\n".join(lines) + "\n"
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
