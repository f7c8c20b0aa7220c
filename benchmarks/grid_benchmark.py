"""Gridding speed: the Delaunay TIN of ~1e6 uniform random points (UTM-sized coordinates)
rasterised onto grids of 1e6 to 1e8 cells by the engine's ``grid_tin`` kernel (the
``values``, ``triangle`` and ``measured_distance`` bands) and by the whole ``grid_surface``
(elevation, uncertainty and flag, all three from one pass of the kernel).

    python benchmarks/grid_benchmark.py [--points 1000000] [--cells 1e6 1e7 1e8]
        [--threads 0] [--no-numpy-baseline] [--out benchmarks/results/grid_benchmark.md]

At the largest size it also times the former implementation (kernel, then the uncertainty
and flag in numpy: ``reference_bands`` of ``tests/test_grid.py``) and checks that both give
the same bands. Prints a Markdown table (cells, seconds, cells/s) and writes it to
``--out``. Timings are wall clock on whatever else the machine is doing; the CPU seconds of
the process are printed beside them, since a shared machine inflates wall time.
"""

from __future__ import annotations

import argparse
import gc
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from tin_refine import _core, kernels
from tin_refine.products.grid import grid_surface
from tin_refine.survey import SurfaceTin

SIDE = 10_000.0  # metres


def make_tin(n: int) -> SurfaceTin:
    rng = np.random.default_rng(7)
    pts = rng.uniform(0.0, SIDE, (n, 2)) + [500_000.0, 5_000_000.0]
    out = _core.conforming_delaunay(pts, np.empty((0, 2), np.int64))
    v = out["vertices"]
    z = -20.0 - 10.0 * np.sin(v[:, 0] / 700.0) * np.cos(v[:, 1] / 900.0)
    return SurfaceTin(
        vertices=v,
        z=z,
        source=np.zeros(len(v), np.uint8),
        triangles=out["triangles"],
        constraint_edges=np.empty((0, 2), np.int64),
        constraint_kind=np.empty(0, np.uint8),
        crs="EPSG:32618",
    )


def timed(f):
    wall, cpu = time.perf_counter(), time.process_time()
    result = f()
    return result, time.perf_counter() - wall, time.process_time() - cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--cells", type=float, nargs="+", default=[1e6, 1e7, 1e8])
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument(
        "--no-numpy-baseline",
        dest="baseline",
        action="store_false",
        help="skip timing the former numpy uncertainty/flag at the largest size",
    )
    ap.add_argument(
        "--out", type=Path, default=Path(__file__).parent / "results" / "grid_benchmark.md"
    )
    args = ap.parse_args()

    tin, dt_wall, _ = timed(lambda: make_tin(args.points))
    measured = tin.source == 0
    lines = [
        (
            f"# Gridding benchmark ({platform.machine()}, {os.cpu_count()} cores, "
            f"load average {os.getloadavg()[0]:.1f} at start)"
        ),
        "",
        (
            f"TIN: {tin.n_vertices} vertices, {tin.n_triangles} triangles (Delaunay "
            f"{dt_wall:.2f} s), square of {SIDE:.0f} m; threads = {args.threads or 'auto'}."
        ),
        "",
        "| what | cells | cells with data | wall s | CPU s | cells/s (wall) |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    print("\n".join(lines))

    def row(what: str, cells: int, inside: int, wall: float, cpu: float) -> None:
        line = f"| {what} | {cells:,} | {inside:,} | {wall:.2f} | {cpu:.2f} | {cells / wall:,.0f} |"
        lines.append(line)
        print(line, flush=True)

    for target in args.cells:
        side = round(np.sqrt(target))
        cell = SIDE / side

        def kernel(cell: float = cell, side: int = side) -> dict:
            return kernels.grid_tin(
                tin.vertices, tin.triangles, tin.z, measured, 500_000.0, 5_000_000.0 + SIDE,
                cell, side, side, threads=args.threads,
            )  # fmt: skip

        out, wall, cpu = timed(kernel)
        row("kernel grid_tin", side * side, int((out["triangle"] >= 0).sum()), wall, cpu)
        del out
    for target in args.cells:
        side = round(np.sqrt(target))
        grid, wall, cpu = timed(
            lambda side=side: grid_surface(tin, SIDE / side, threads=args.threads)
        )
        row(
            "grid_surface (one pass: elevation + uncertainty + flag)",
            grid.nx * grid.ny,
            int(grid.valid.sum()),
            wall,
            cpu,
        )
        if target != max(args.cells):
            del grid
            gc.collect()
    if args.baseline:
        sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
        from test_grid import reference_bands

        (_, uncertainty, flag), wall, cpu = timed(lambda: reference_bands(tin, grid, grid.model))
        row(
            "former: kernel, then uncertainty + flag in numpy",
            grid.nx * grid.ny,
            int((flag != 0).sum()),
            wall,
            cpu,
        )
        valid = ~np.isnan(uncertainty)
        same_flag = bool(np.array_equal(flag, grid.flag))
        same_nan = bool(np.array_equal(valid, ~np.isnan(grid.uncertainty)))
        worst = float(
            (np.abs(grid.uncertainty[valid] - uncertainty[valid]) / uncertainty[valid]).max()
        )
        lines.append("")
        lines.append(
            f"One pass vs former at {grid.nx * grid.ny:,} cells: flag identical: {same_flag}; "
            f"uncertainty nodata identical: {same_nan}; largest relative difference of the "
            f"uncertainty: {worst:.3g}."
        )
        print(lines[-1])
    lines.append("")
    lines.append(f"Load average at the end: {os.getloadavg()[0]:.1f}.")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n")
    print(f"written to {args.out}")


if __name__ == "__main__":
    main()
