"""GeoPackage writer: the bulk path (GDAL schema + Rust/SQLite rows) against GDAL's own
feature-by-feature path, on a TIN of ``--n`` random soundings (default 1e6, i.e. ~2e6
triangles + 1e6 vertices), with and without the spatial index. Not run by CI.

Run from anywhere::

    python benchmarks/gpkg_write_benchmark.py              # ~1-2 minutes on 2 cores
    python benchmarks/gpkg_write_benchmark.py --n 200000 --repeat 1

Prints a Markdown table (rows = triangles + vertices + constraint edges written, seconds
of the whole ``write_gpkg`` call, rows/s and soundings/s) and writes it with the machine
and versions to ``results/gpkg_write_benchmark.md``; work files go to
``_work/gpkg_write/`` (git-ignored). Each figure is the best of ``--repeat`` runs: the
development machine is shared, and the best run is the least disturbed one.
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pyogrio

import tin_refine
from tin_refine import _core
from tin_refine.io import gpkg
from tin_refine.survey import SurfaceTin

HERE = Path(__file__).resolve().parent
WORK = HERE / "_work" / "gpkg_write"
RESULTS = HERE / "results" / "gpkg_write_benchmark.md"


def random_surface(n: int, seed: int = 1) -> SurfaceTin:
    """Delaunay TIN of ``n`` random points over a 10 km UTM square, random Z, and 1000
    polylines' worth of constraint edges (mesh edges, as a breakline build leaves)."""
    rng = np.random.default_rng(seed)
    points = rng.random((n, 2)) * 10_000.0 + [400_000.0, 4_300_000.0]
    tin = tin_refine.delaunay(points)
    vertices = np.asarray(tin.vertices, dtype=np.float64)
    triangles = np.asarray(tin.triangles, dtype=np.int64)
    edges = np.sort(triangles[rng.choice(len(triangles), 20_000, replace=False), :2], axis=1)
    return SurfaceTin(
        vertices=vertices,
        z=-rng.random(len(vertices)) * 30.0,
        source=rng.integers(0, 4, len(vertices)).astype(np.uint8),
        triangles=triangles,
        constraint_edges=edges,
        constraint_kind=np.zeros(len(edges), dtype=np.uint8),
        crs="EPSG:32618",
        vertical_datum="MLLW",
        report={"soundings_read": n},
    )


def best_time(tin: SurfaceTin, engine: str, index: bool, repeat: int) -> float:
    out = WORK / f"{engine}-{'index' if index else 'noindex'}.gpkg"
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        gpkg.write_gpkg(tin, out, overwrite=True, spatial_index=index, engine=engine)
        best = min(best, time.perf_counter() - t0)
    info = pyogrio.read_info(out, layer="triangles")
    assert info["features"] == tin.n_triangles, info
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=1_000_000, help="soundings (1e6)")
    parser.add_argument("--repeat", type=int, default=2, help="runs per figure, best kept")
    parser.add_argument("--no-save", action="store_true", help="do not write results/")
    args = parser.parse_args()
    WORK.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    tin = random_surface(args.n)
    print(
        f"TIN of {args.n} soundings: {tin.n_triangles} triangles, {tin.n_vertices} vertices,"
        f" {len(tin.constraint_edges)} constraint edges ({time.perf_counter() - t0:.1f} s)"
    )
    rows = tin.n_triangles + tin.n_vertices + len(tin.constraint_edges)
    lines = [
        "| path | spatial index | rows | seconds | rows/s | soundings/s |",
        "|---|---|---:|---:|---:|---:|",
    ]
    results = {}
    for index in (True, False):
        for engine in gpkg.GPKG_ENGINES:
            seconds = best_time(tin, engine, index, args.repeat)
            results[engine, index] = seconds
            lines.append(
                f"| {engine} | {'yes' if index else 'no'} | {rows:,} | {seconds:.2f} |"
                f" {rows / seconds:,.0f} | {args.n / seconds:,.0f} |"
            )
            print(lines[-1], flush=True)
    # The parts of the bulk path, on one more run with the index: GDAL's empty schema (a TIN
    # of no rows) and what _core.gpkg_fill reports; and numpy's triangle figures alone (the
    # GDAL path's and the plugin's: the bulk path computes them in Rust as it encodes).
    t = time.perf_counter()
    gpkg.triangle_attributes(tin)
    t_attr = time.perf_counter() - t
    empty = replace(
        tin,
        vertices=tin.vertices[:0],
        z=tin.z[:0],
        source=tin.source[:0],
        triangles=tin.triangles[:0],
        constraint_edges=tin.constraint_edges[:0],
        constraint_kind=tin.constraint_kind[:0],
    )
    t = time.perf_counter()
    gpkg.write_gpkg(empty, WORK / "schema.gpkg", overwrite=True)
    t_schema = time.perf_counter() - t
    fills = []
    real_fill = _core.gpkg_fill

    def recording_fill(path, vertices, z, layers):
        t = time.perf_counter()
        out = real_fill(path, vertices, z, layers)
        fills.append(([layer[0] for layer in layers], out, time.perf_counter() - t))
        return out

    _core.gpkg_fill = recording_fill
    try:
        gpkg.write_gpkg(tin, WORK / "parts.gpkg", overwrite=True)
    finally:
        _core.gpkg_fill = real_fill
    parts = [
        "| layer | rows | rows: seconds | R-tree: seconds |",
        "|---|---:|---:|---:|",
    ]
    for names, out, _ in fills:
        for name, (n, rows_s, index_s) in zip(names, out):
            parts.append(f"| {name} | {n:,} | {rows_s:.2f} | {index_s:.2f} |")
    t_fill = sum(seconds for *_, seconds in fills)
    speedups = {i: results["gdal", i] / results["bulk", i] for i in (True, False)}
    text = "\n".join(
        [
            "# GeoPackage writer: bulk (Rust/SQLite) vs GDAL path",
            "",
            (
                f"`python benchmarks/gpkg_write_benchmark.py --n {args.n} --repeat {args.repeat}`"
                f" — {tin.n_triangles:,} triangles, {tin.n_vertices:,} vertices,"
                f" {len(tin.constraint_edges):,} constraint edges; whole `write_gpkg` call, best"
                f" of {args.repeat}."
            ),
            "",
            *lines,
            "",
            (
                f"Bulk path speed-up: {speedups[True]:.1f}x with the spatial index,"
                f" {speedups[False]:.1f}x without. The bulk path's parts (one more run, with"
                f" the index): GDAL's empty schema and metadata table {t_schema:.2f} s;"
                f" `_core.gpkg_fill` {t_fill:.2f} s in all (the triangle figures computed"
                f" there as the rows are encoded, on a second thread; numpy takes"
                f" {t_attr:.2f} s for them alone, on the GDAL path). Each R-tree is packed on"
                f" a thread of its own beside the next layer's rows; its seconds below are"
                f" the store (and any wait):"
            ),
            "",
            *parts,
            "",
            (
                f"Machine: {platform.machine()}, {os.cpu_count()} cores (shared), Python"
                f" {platform.python_version()}, GDAL {pyogrio.__gdal_version_string__},"
                f" pyogrio {pyogrio.__version__}, tin-refine {tin_refine.__version__}."
            ),
            "",
        ]
    )
    print(text)
    if not args.no_save:
        RESULTS.write_text(text)
    shutil.rmtree(WORK, ignore_errors=True)


if __name__ == "__main__":
    main()
