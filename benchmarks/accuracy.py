"""Accuracy of the TIN surface on real surveys (not run by CI).

Run from anywhere (paths are relative to this file)::

    python benchmarks/accuracy.py               # both parts, a few minutes on 2 cores
    python benchmarks/accuracy.py --skip-qgis   # without QGIS (it is the slowest peer)

**(a) Withheld cells of real BAG grids.** From each grid (read with GDAL's BAG driver
through ``gdal_translate``) a random ``--keep`` fraction of the valid cells (fixed seed) is
kept as soundings at the cell centres; the surface is rebuilt from them and evaluated at
the centres of all the other valid cells, whose surveyed value is known. Peers on the same
soundings:

* **tin-refine**: :func:`tin_refine.pipeline.build_tin` on a ``Survey`` of the soundings,
  then :func:`tin_refine.kernels.interpolate` at the withheld centres;
* **QGIS**: ``qgis:tininterpolation`` (linear) through ``qgis_process.bin`` (QGIS 3.22,
  offscreen), gridded at the grid's own cells, sampled at the withheld centres;
* **GMT**: ``gmt triangulate -G`` pixel-registered on the grid's own cells;
* **SciPy** (when installed): ``LinearNDInterpolator`` (Qhull Delaunay), as a reference.

All four are linear interpolation on a Delaunay triangulation of the same points, so the
figures should agree closely; where they differ it is the hull (what lies outside it), the
tie-breaking of cocircular grid points, and time. The error at the *kept* soundings is
shown as a check that every grid lines up with the cell centres (it must be ~0).

**(b) Depth contours as breaklines on a chart cell.** NOAA ENC US4MD81M: the SOUNDG
soundings are split into five folds (fixed seed); each fold (20 %) is withheld in turn,
the TIN is built from the other 80 % with the coastline (COALNE) and land (LNDARE) as
barriers, with and without the DEPCNT depth contours as contour breaklines (Z = VALDCO),
and the depth is interpolated at the withheld soundings. Every sounding is withheld once.

Errors are in depth, positive down: ``error = depth interpolated - depth surveyed``
(positive = the surface is too deep, the unsafe side). Statistics are over the withheld
points that every method of a table covers (inside every surface's domain).

Writes ``results/accuracy.md`` (tables, machine, versions), ``results/accuracy.json`` (all
numbers) and ``results/accuracy.png``; work files go to ``_work/accuracy/`` (git-ignored).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import importlib.metadata
import json
import os
import platform
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
REAL = ROOT.parent / "shared" / "data" / "real"
WORK = HERE / "_work" / "accuracy"
RESULTS = HERE / "results"

GRIDS = {
    "JD211": REAL / "navo-jd211-bag" / "JD211_public_Release_1-4_UTM.bag",
    "F00788": REAL / "noaa-s100py-f00788-bluetopo" / "F00788_SR_8m.bag",
}
CELL = REAL / "noaa-enc-us4md81m" / "US4MD81M.000"
# A 600 x 600 block (1.2 km square) in the middle of JD211, every cell valid: 36 000 kept
# soundings. The whole grid (1.16 M valid cells, 116 000 kept) takes GMT's O(n^2) Watson
# triangulation over 6 minutes per run; this block keeps the benchmark to a few minutes.
JD211_WINDOW = "400:600,400:600"
JITTER = 1e-6  # metres: the GMT-in-general-position row
QGIS_PROCESS = "qgis_process.bin"  # Debian's qgis_process wrapper script is broken
GMT = "gmt"

Json = dict[str, Any]


# --- rasters through the GDAL command-line tools -------------------------------------------


@dataclass
class Raster:
    """Band 1 of a raster: ``values`` (rows, cols) float64 with NaN for no data, and the
    GDAL geotransform ``gt`` (x0, dx, 0, y0, 0, dy) of the cell *edges*."""

    values: np.ndarray
    gt: tuple[float, ...]
    wkt: str

    def centres(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        x0, dx, _, y0, _, dy = self.gt
        return np.column_stack([x0 + (cols + 0.5) * dx, y0 + (rows + 0.5) * dy])

    def sample(self, xy: np.ndarray) -> np.ndarray:
        """Value of the cell containing each point (NaN outside the raster)."""
        x0, dx, _, y0, _, dy = self.gt
        cols = np.floor((xy[:, 0] - x0) / dx).astype(np.int64)
        rows = np.floor((xy[:, 1] - y0) / dy).astype(np.int64)
        h, w = self.values.shape
        inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
        out = np.full(len(xy), np.nan)
        out[inside] = self.values[rows[inside], cols[inside]]
        return out


def read_raster(path: Path, work: Path) -> Raster:
    """Band 1 of any GDAL raster (BAG, GeoTIFF, netCDF), via ``gdal_translate`` to raw
    float64 (ENVI), so the benchmark needs no Python GDAL binding."""
    info = json.loads(_run(["gdalinfo", "-json", str(path)])[1])
    cols, rows = info["size"]
    band = info["bands"][0]
    out = work / f"{path.stem}.{path.suffix.lstrip('.')}.f64"
    _run(["gdal_translate", "-q", "-of", "ENVI", "-ot", "Float64", "-b", "1", str(path), str(out)])
    values = np.fromfile(out, dtype="<f8").reshape(rows, cols)
    nodata = band.get("noDataValue")
    if nodata is not None:
        values[values == float(nodata)] = np.nan
    values[~np.isfinite(values)] = np.nan
    wkt = (info.get("coordinateSystem") or {}).get("wkt", "")
    return Raster(values, tuple(float(g) for g in info["geoTransform"]), wkt)


TIMEOUT = 600.0  # seconds allowed to one peer command (--timeout)


def _run(cmd: list[str], env: dict | None = None, cwd: Path | None = None):
    """Runs a tool (in ``cwd``: GMT leaves a ``gmt.history`` file there); its seconds and
    stdout."""
    start = time.perf_counter()
    done = subprocess.run(
        cmd, check=False, capture_output=True, text=True, env=env, cwd=cwd, timeout=TIMEOUT
    )
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"{cmd[0]} failed ({done.returncode}): {done.stderr.strip()[-800:]}")
    return seconds, done.stdout


# --- the methods --------------------------------------------------------------------------
#
# Each takes the soundings (xy, elevation z), the evaluation points and a grid description
# (the raster whose cells the gridding peers must reproduce) and returns the interpolated
# elevation at the evaluation points (NaN where it has none) and a dict of seconds.


def by_tin_refine(xy: np.ndarray, z: np.ndarray, queries: np.ndarray, crs: str, **_: Any):
    from tin_refine import kernels
    from tin_refine.pipeline import build_tin
    from tin_refine.survey import Points, Survey

    points = Points(xy=xy, z=z, fid=np.arange(len(z)), source="withheld-cells", crs=crs)
    start = time.perf_counter()
    tin = build_tin(Survey(soundings=[points], crs=crs))
    built = time.perf_counter()
    values, _ = kernels.interpolate(tin.vertices, tin.triangles, tin.z, queries)
    done = time.perf_counter()
    seconds = {"build": built - start, "evaluate": done - built, "total": done - start}
    return values, seconds


def by_scipy(xy: np.ndarray, z: np.ndarray, queries: np.ndarray, **_: Any):
    from scipy.interpolate import LinearNDInterpolator

    start = time.perf_counter()
    interp = LinearNDInterpolator(xy, z)  # Qhull Delaunay
    built = time.perf_counter()
    values = interp(queries)
    done = time.perf_counter()
    return values, {"build": built - start, "evaluate": done - built, "total": done - start}


def by_qgis(xy, z, queries, grid: Raster, work: Path, crs: str, **_: Any):
    """``qgis:tininterpolation`` (linear) on a GeoPackage of 3-D points, gridded on the
    grid's own cells (extent = the grid's edges, pixel size = its cell size)."""
    gpkg = work / "soundings.gpkg"
    _write_points_gpkg(gpkg, xy, z, crs)
    out = work / "qgis_tin.tif"
    out.unlink(missing_ok=True)
    x0, dx, _, y0, _, dy = grid.gt
    h, w = grid.values.shape
    extent = f"{x0},{x0 + w * dx},{y0 + h * dy},{y0}"
    # INTERPOLATION_DATA: source ::~:: use geometry Z (1) ::~:: field index ::~:: points (0)
    data = f"{gpkg}|layername=soundings::~::1::~::0::~::0"
    cmd = [
        QGIS_PROCESS,
        "run",
        "qgis:tininterpolation",
        f"--INTERPOLATION_DATA={data}",
        "--METHOD=0",
        f"--EXTENT={extent}",
        f"--PIXEL_SIZE={dx}",
        f"--OUTPUT={out}",
    ]
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen"}
    seconds, _ = _run(cmd, env=env, cwd=work)
    raster = read_raster(out, work)
    _check_same_cells(raster, grid, "QGIS")
    return raster.sample(queries), {"total": seconds}


def by_gmt(xy, z, queries, grid: Raster, work: Path, jitter: float = 0.0, **_: Any):
    """``gmt triangulate`` gridding pixel-registered on the grid's own cells; the
    soundings go in as binary doubles so GMT sees exactly the same numbers.

    Debian's GMT triangulates with Watson's 1982 algorithm (Shewchuk's Triangle is not
    DFSG-free), whose floating-point circle tests break on exactly cocircular points, which
    cell centres of a grid are: it returns overlapping triangles. ``jitter`` > 0 moves every
    point by up to that many metres (fixed seed) to show what GMT does in general position.
    """
    data = work / "soundings.xyz.bin"
    if jitter > 0:
        xy = xy + np.random.default_rng(1).uniform(-jitter, jitter, xy.shape)
    np.column_stack([xy, z]).astype("<f8").tofile(data)
    out = work / "gmt_tin.nc"
    out.unlink(missing_ok=True)
    x0, dx, _, y0, _, dy = grid.gt
    h, w = grid.values.shape
    region = f"-R{x0!r}/{x0 + w * dx!r}/{y0 + h * dy!r}/{y0!r}"
    cmd = [GMT, "triangulate", str(data), "-bi3d", region, f"-I{dx!r}", "-r", f"-G{out}"]
    seconds, _ = _run(cmd, cwd=work)
    raster = read_raster(out, work)
    _check_same_cells(raster, grid, "GMT")
    return raster.sample(queries), {"total": seconds}


def _check_same_cells(raster: Raster, grid: Raster, who: str) -> None:
    """Warn when a peer's grid is not the BAG's. QGIS writes its GeoTIFF origin rounded to
    the centimetre (its values are computed at the true centres: it reproduces the kept
    soundings exactly), so offsets under 1 % of a cell are expected and harmless."""
    tolerance = 0.01 * abs(grid.gt[1])
    if raster.values.shape != grid.values.shape or not np.allclose(
        raster.gt, grid.gt, rtol=0, atol=tolerance
    ):
        print(
            f"  note: {who} grid {raster.values.shape} {raster.gt} differs from the BAG's "
            f"{grid.values.shape} {grid.gt}; sampled by position"
        )


def _write_points_gpkg(path: Path, xy: np.ndarray, z: np.ndarray, crs: str) -> None:
    import pyogrio.raw
    import shapely

    path.unlink(missing_ok=True)
    geoms = shapely.to_wkb(shapely.points(xy[:, 0], xy[:, 1], z))
    pyogrio.raw.write(
        str(path),
        geometry=geoms,
        field_data=[],
        fields=[],
        layer="soundings",
        driver="GPKG",
        geometry_type="Point Z",
        crs=crs,
    )


# --- part (a): withheld BAG cells ---------------------------------------------------------


def parse_window(text: str | None) -> tuple[int, int, int, int] | None:
    """``ROW0:ROWS,COL0:COLS`` (cells of the BAG as GDAL reads it, row 0 north)."""
    if not text or text == "all":
        return None
    rows, cols = text.split(",")
    r0, nr = (int(v) for v in rows.split(":"))
    c0, nc = (int(v) for v in cols.split(":"))
    return r0, nr, c0, nc


def cut_window(raster: Raster, window: tuple[int, int, int, int] | None) -> Raster:
    if window is None:
        return raster
    r0, nr, c0, nc = window
    x0, dx, a, y0, b, dy = raster.gt
    values = raster.values[r0 : r0 + nr, c0 : c0 + nc].copy()
    return Raster(values, (x0 + c0 * dx, dx, a, y0 + r0 * dy, b, dy), raster.wkt)


def withheld_cells(name: str, path: Path, args: argparse.Namespace) -> Json:
    work = WORK / name
    work.mkdir(parents=True, exist_ok=True)
    window = parse_window(getattr(args, f"window_{name.lower()}"))
    grid = cut_window(read_raster(path, work), window)
    rows, cols = np.nonzero(np.isfinite(grid.values))
    rng = np.random.default_rng(args.seed)
    keep = rng.random(len(rows)) < args.keep
    centres = grid.centres(rows, cols)
    truth = grid.values[rows, cols]
    xy, z = centres[keep], truth[keep]
    queries = centres[~keep]
    print(
        f"{name}: {grid.values.shape} window, {len(rows):,} valid cells, "
        f"{keep.sum():,} kept as soundings, {(~keep).sum():,} withheld"
    )
    methods = _grid_methods(args)
    results: dict[str, Json] = {}
    for label, fn in methods.items():
        both = np.concatenate([queries, xy])  # withheld, then the kept ones as a check
        try:
            values, seconds = fn(xy, z, both, grid=grid, work=work, crs=grid.wkt)
        except (RuntimeError, OSError, subprocess.TimeoutExpired) as exc:
            print(f"  {label}: failed: {exc}")
            results[label] = {"failed": str(exc)}
            continue
        results[label] = {
            "values": values[: len(queries)],
            "at_kept": values[len(queries) :],
            "seconds": seconds,
        }
        print(f"  {label}: {seconds['total']:.2f} s")
    table = error_table(results, truth[~keep], z)
    return {
        "grid": name,
        "file": str(path.relative_to(REAL)),
        "window": window,
        "shape": list(grid.values.shape),
        "cell_size": grid.gt[1],
        "valid_cells": len(rows),
        "kept": int(keep.sum()),
        "withheld": int((~keep).sum()),
        "elevation_range": [float(np.nanmin(grid.values)), float(np.nanmax(grid.values))],
        "table": table,
        "_errors": _errors_for_plot(results, truth[~keep]),
        "_map": _error_map(grid, rows[~keep], cols[~keep], results, truth[~keep]),
    }


def _grid_methods(args: argparse.Namespace) -> dict[str, Any]:
    methods: dict[str, Any] = {"tin-refine": by_tin_refine}
    if not args.skip_qgis and shutil.which(QGIS_PROCESS):
        methods["QGIS tininterpolation"] = by_qgis
    if not args.skip_gmt and shutil.which(GMT):
        methods["GMT triangulate"] = by_gmt
        methods[f"GMT triangulate, input jittered ±{JITTER * 1e6:g} µm"] = partial(
            by_gmt, jitter=JITTER
        )
    try:
        import scipy.interpolate  # noqa: F401

        methods["SciPy LinearND"] = by_scipy
    except ImportError:
        pass
    return methods


def error_table(results: dict[str, Json], truth: np.ndarray, kept_truth: np.ndarray) -> list[Json]:
    """One row per method over the points every method covers."""
    ok = {k: r for k, r in results.items() if "values" in r}
    common = np.ones(len(truth), dtype=bool)
    for r in ok.values():
        common &= np.isfinite(r["values"])
    rows = []
    for label, r in ok.items():
        row = {"method": label, **error_stats(r["values"][common], truth[common])}
        row["covered"] = int(np.isfinite(r["values"]).sum())
        if "at_kept" in r:
            at = r["at_kept"]
            row["max_abs_at_kept"] = float(np.nanmax(np.abs(at - kept_truth)))
        row["seconds"] = r["seconds"]
        rows.append(row)
    rows += [{"method": k, "failed": r["failed"]} for k, r in results.items() if "failed" in r]
    return rows


def error_stats(z_pred: np.ndarray, z_true: np.ndarray) -> Json:
    """Errors in depth, positive down: depth_pred - depth_true = z_true - z_pred."""
    err = z_true - z_pred
    if len(err) == 0:
        return {"n": 0}
    absolute = np.abs(err)
    return {
        "n": len(err),
        "rmse": float(np.sqrt(np.mean(err * err))),
        "mean": float(np.mean(err)),
        "p95_abs": float(np.percentile(absolute, 95)),
        "max_abs": float(absolute.max()),
    }


def _errors_for_plot(results: dict[str, Json], truth: np.ndarray) -> dict[str, np.ndarray]:
    return {k: truth - r["values"] for k, r in results.items() if "values" in r}


def _error_map(grid, rows, cols, results, truth) -> np.ndarray | None:
    if "values" not in results.get("tin-refine", {}):
        return None
    out = np.full(grid.values.shape, np.nan)
    out[rows, cols] = truth - results["tin-refine"]["values"]
    return out


# --- part (b): contours as breaklines on the chart cell ------------------------------------


def chart_contours(args: argparse.Namespace) -> Json:
    from tin_refine.io import crs as crs_io
    from tin_refine.io import vector

    spec = str(CELL)
    soundings = vector.read_points(f"{spec}:SOUNDG")
    barriers = [
        vector.read_lines(f"{spec}:COALNE", "coastline"),
        vector.read_lines(f"{spec}:LNDARE", "land"),
    ]
    contours = vector.read_lines(f"{spec}:DEPCNT", "contour")
    full = crs_io.to_working_crs([soundings], [*barriers, contours])
    snd = full.soundings[0]
    coast, land, depcnt = full.lines  # in the working CRS, in the order given
    configs = {
        "soundings only": [],
        "soundings + coastline/land": [coast, land],
        "soundings + coastline/land + DEPCNT contours": [coast, land, depcnt],
    }
    n = len(snd)
    folds = np.random.default_rng(args.seed).permutation(n) % args.folds
    print(
        f"US4MD81M: {n:,} soundings in {args.folds} folds; contours {contours.n_parts} parts, "
        f"{len(contours.xy):,} vertices; working CRS {full.crs}"
    )
    predicted = {name: np.full(n, np.nan) for name in configs}
    seconds = {name: 0.0 for name in configs}
    steiner = {name: [] for name in configs}
    for fold in range(args.folds):
        held = folds == fold
        for name, extra in configs.items():
            values, secs, n_steiner = _chart_fold(full, snd, held, extra)
            predicted[name][held] = values
            seconds[name] += secs
            steiner[name].append(n_steiner)
        print(f"  fold {fold + 1}/{args.folds} done")
    truth = snd.z
    results = {k: {"values": v, "seconds": {"total": seconds[k]}} for k, v in predicted.items()}
    table = error_table(results, truth, truth)
    for row in table:
        row["steiner_per_build"] = float(np.mean(steiner[row["method"]]))
    return {
        "cell": str(CELL.relative_to(REAL)),
        "crs": full.crs,
        "vertical_datum": snd.vertical_datum,
        "soundings": n,
        "folds": args.folds,
        "contour_vertices": len(contours.xy),
        "table": table,
        "_errors": _errors_for_plot(results, truth),
        "_depth": -truth,
    }


def _chart_fold(full, snd, held: np.ndarray, lines: list) -> tuple[np.ndarray, float, int]:
    from tin_refine import kernels
    from tin_refine.pipeline import build_tin
    from tin_refine.survey import Points, Survey

    keep = ~held
    points = Points(
        xy=snd.xy[keep],
        z=snd.z[keep],
        fid=snd.fid[keep],
        source=snd.source,
        crs=snd.crs,
        vertical_datum=snd.vertical_datum,
    )
    survey = Survey(
        soundings=[points], lines=list(lines), crs=full.crs, vertical_datum=full.vertical_datum
    )
    start = time.perf_counter()
    tin = build_tin(survey)
    values, _ = kernels.interpolate(tin.vertices, tin.triangles, tin.z, snd.xy[held])
    return values, time.perf_counter() - start, int(tin.report["steiner_added"])


# --- output ---------------------------------------------------------------------------------


def machine_info() -> Json:
    cpu = next(
        (
            ln.split(":", 1)[1].strip()
            for ln in Path("/proc/cpuinfo").read_text().splitlines()
            if ln.startswith("model name")
        ),
        platform.processor(),
    )

    def version(cmd: list[str]) -> str:
        try:
            env = {**os.environ, "QT_QPA_PLATFORM": "offscreen"}
            out = subprocess.run(
                cmd, check=False, capture_output=True, text=True, env=env, timeout=60, cwd=WORK
            )
            lines = [ln for ln in (out.stdout + out.stderr).splitlines() if ln.strip()]
            return next((ln for ln in lines if "QGIS" in ln or "GDAL" in ln), lines[0]).strip()
        except (OSError, IndexError, subprocess.TimeoutExpired):
            return "not available"

    def package(name: str) -> str:
        try:
            return importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            return "not installed"

    git = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
        check=False,
        capture_output=True,
        text=True,
    ).stdout.strip()
    return {
        "date": _dt.datetime.now().isoformat(timespec="seconds"),
        "cpu": cpu,
        "cores": os.cpu_count(),
        "os": platform.platform(),
        "python": platform.python_version(),
        "numpy": package("numpy"),
        "scipy": package("scipy"),
        "tin-refine": package("tin-refine"),
        "git": git or None,
        "gdal": version(["gdalinfo", "--version"]),
        "gmt": version([GMT, "--version"]),
        "qgis": version([QGIS_PROCESS, "--version"]),
    }


def _f(x: Any, digits: int = 4) -> str:
    return "—" if x is None else f"{x:.{digits}f}"


def markdown_table(rows: list[Json], kept_check: bool = True) -> list[str]:
    head = "| method | n | RMSE | mean | P95 abs | max abs | covered |"
    rule = "|---|---:|---:|---:|---:|---:|---:|"
    if kept_check:
        head += " max abs at kept |"
        rule += "---:|"
    head += " seconds |"
    rule += "---:|"
    out = [head, rule]
    for r in rows:
        if "failed" in r:
            out.append(f"| {r['method']} | failed: {r['failed'][:80]} |")
            continue
        s = r["seconds"]
        secs = f"{s['total']:.2f}"
        if "build" in s:
            secs += f" ({s['build']:.2f} + {s['evaluate']:.2f})"
        line = (
            f"| {r['method']} | {r['n']:,} | {_f(r['rmse'])} | {_f(r['mean'])} | "
            f"{_f(r['p95_abs'])} | {_f(r['max_abs'])} | {r['covered']:,} |"
        )
        if kept_check:
            line += f" {r['max_abs_at_kept']:.1e} |"
        out.append(line + f" {secs} |")
    return out


_INTRO = (
    "Written by `benchmarks/accuracy.py` (not run by CI). Errors in metres of depth, "
    "positive down: error = interpolated - surveyed (positive = too deep). RMSE, mean "
    "error, 95th percentile and maximum of the absolute error over the withheld points "
    "that every method in the table covers (`n`); `covered` = withheld points inside "
    "that method's surface."
)
_GRID_SECONDS = (
    "seconds: tin-refine and SciPy `total (build + evaluate)` in process; QGIS and GMT "
    "the wall time of the command (process start-up, reading, triangulating, gridding "
    "every cell of the window and writing the raster)."
)


def write_markdown(path: Path, grids: list[Json], chart: Json | None, info: Json, args) -> None:
    lines = ["# Accuracy on real surveys", "", _INTRO, ""]
    for g in grids:
        lines += _grid_section(g, args)
    if chart:
        lines += _chart_section(chart)
    lines += ["## Machine", ""] + [f"- {k}: {v}" for k, v in info.items()] + [""]
    lines += [f"Arguments: `{' '.join(sys.argv[1:]) or '(defaults)'}`", ""]
    path.write_text("\n".join(lines))


def _grid_section(g: Json, args) -> list[str]:
    if g["window"] is None:
        where = "whole grid"
    else:
        where = "window rows {}:+{}, columns {}:+{}".format(*g["window"])
    lo, hi = g["elevation_range"]
    text = (
        f"{where} ({g['shape'][0]} x {g['shape'][1]} cells of {g['cell_size']:g} m), "
        f"{g['valid_cells']:,} valid cells, elevation {lo:.2f} ... {hi:.2f} m; "
        f"kept {g['kept']:,} ({100 * args.keep:g} %, seed {args.seed}) as soundings at the "
        f"cell centres, withheld {g['withheld']:,}."
    )
    head = f"## (a) {g['grid']}: `{g['file']}`"
    out = [head, "", text, "", *markdown_table(g["table"]), "", _GRID_SECONDS, ""]
    broken = [r["method"] for r in g["table"] if r.get("max_abs_at_kept", 0.0) > 1e-3]
    if broken:
        out += [
            (
                f"**{', '.join(broken)}** does not reproduce the kept soundings at their own "
                "cells: its triangulation of these exactly cocircular cell centres is not valid "
                "(Debian's GMT uses Watson's 1982 algorithm; measured by hand on F00788 with "
                "these 672 soundings, it returns 1 200 triangles covering 3.4 times the hull's "
                "area, overlapping, where the Delaunay triangulation has 1 325). Moving every point by up to 1 µm (the jittered row) "
                "puts the points in general position and GMT then agrees with the others."
            ),
            "",
        ]
    return out


def _chart_section(c: Json) -> list[str]:
    text = (
        f"{c['soundings']:,} SOUNDG soundings (depth below {c['vertical_datum']}), "
        f"{c['folds']}-fold: each fold withheld in turn and interpolated from a TIN "
        f"of the other soundings, so every sounding is withheld once. Working CRS {c['crs']}. "
        "Coastline Z = 0 at the chart datum (the pipeline's default); DEPCNT "
        f"({c['contour_vertices']:,} vertices) as contour breaklines with Z = VALDCO."
    )
    steiner = ", ".join(
        f"{r['method']} {r['steiner_per_build']:.0f}"
        for r in c["table"]
        if "steiner_per_build" in r
    )
    seconds = (
        "seconds: all folds' builds and interpolation together; Steiner points per build: "
        f"{steiner}."
    )
    head = f"## (b) contours as breaklines: `{c['cell']}`"
    return [head, "", text, "", *markdown_table(c["table"], kept_check=False), "", seconds, ""]


def draw(path: Path, grids: list[Json], chart: Json | None) -> None:
    """Top row: tin-refine's error map of each grid, and the chart's RMSE per input set;
    bottom row: the distribution of |error| of every method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = max(1, len(grids) + (1 if chart else 0))
    fig, axes = plt.subplots(2, n, figsize=(5.2 * n, 9.0), squeeze=False)
    for k, g in enumerate(grids):
        _error_map_panel(fig, axes[0, k], g)
        _abs_cdf(axes[1, k], g["_errors"], f"{g['grid']}: |error| at withheld cells")
    if chart:
        _rmse_bars(axes[0, -1], chart)
        _abs_cdf(axes[1, -1], chart["_errors"], "US4MD81M: |error| at withheld soundings")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _error_map_panel(fig, ax, g: Json) -> None:
    err = g["_map"]
    if err is None:
        ax.set_axis_off()
        return
    lim = float(np.nanpercentile(np.abs(err), 99)) or 1e-3
    im = ax.imshow(err, cmap="RdBu_r", vmin=-lim, vmax=lim, interpolation="nearest")
    ax.set_title(f"{g['grid']}: tin-refine error at withheld cells", fontsize=9)
    ax.set_xlabel("column")
    ax.set_ylabel("row")
    fig.colorbar(im, ax=ax, shrink=0.8, label="m of depth (positive = too deep)")


def _rmse_bars(ax, chart: Json) -> None:
    rows = [r for r in chart["table"] if "rmse" in r]
    names = [
        r["method"].replace("soundings + ", "+ ").replace(" + DEPCNT", "\n+ DEPCNT") for r in rows
    ]
    ax.bar(range(len(rows)), [r["rmse"] for r in rows], color="#3b6ea8", label="RMSE")
    ax.plot(
        range(len(rows)),
        [r["p95_abs"] for r in rows],
        "o",
        color="#d62728",
        label="95th percentile |error|",
    )
    ax.set_xticks(range(len(rows)), names, fontsize=7)
    ax.set_ylabel("m")
    ax.set_title("US4MD81M: error at withheld soundings (5-fold)", fontsize=9)
    ax.legend(fontsize=7)


def _abs_cdf(ax, errors: dict[str, np.ndarray], title: str) -> None:
    for label, err in errors.items():
        a = np.sort(np.abs(err[np.isfinite(err)]))
        if len(a):
            ax.plot(np.maximum(a, 1e-5), np.arange(1, len(a) + 1) / len(a), label=label, lw=1.2)
    ax.set_xscale("log")
    ax.set_xlim(1e-4, None)
    ax.set_xlabel("|error|, m (below 1e-4 drawn at the left edge)")
    ax.set_ylabel("fraction of points")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)


def _public(d: Json) -> Json:
    return {k: v for k, v in d.items() if not k.startswith("_")}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--keep", type=float, default=0.10, help="fraction of cells kept (0.10)")
    p.add_argument("--seed", type=int, default=2009, help="random seed (2009)")
    p.add_argument("--folds", type=int, default=5, help="folds on the chart cell (5 = 20 %%)")
    p.add_argument(
        "--window-jd211",
        default=JD211_WINDOW,
        metavar="ROW0:ROWS,COL0:COLS",
        help=f"cells of JD211 to use (default: {JD211_WINDOW}; 'all' for all)",
    )
    p.add_argument("--window-f00788", default=None, metavar="ROW0:ROWS,COL0:COLS")
    p.add_argument("--grids", default=",".join(GRIDS), help="grids of part (a), comma-separated")
    p.add_argument("--skip-qgis", action="store_true")
    p.add_argument("--skip-gmt", action="store_true")
    p.add_argument("--skip-chart", action="store_true")
    p.add_argument("--timeout", type=float, default=TIMEOUT, help="seconds per peer command")
    p.add_argument("--out", type=Path, default=RESULTS)
    args = p.parse_args(argv)
    globals()["TIMEOUT"] = args.timeout
    args.out.mkdir(parents=True, exist_ok=True)
    WORK.mkdir(parents=True, exist_ok=True)
    info = machine_info()
    names = [n for n in args.grids.split(",") if n]
    grids = [withheld_cells(n, GRIDS[n], args) for n in names if GRIDS[n].exists()]
    chart = None if args.skip_chart or not CELL.exists() else chart_contours(args)
    for g in grids:
        print("\n".join(["", g["grid"], *markdown_table(g["table"])]))
    if chart:
        print("\n".join(["", "US4MD81M", *markdown_table(chart["table"], kept_check=False)]))
    record = {
        "machine": info,
        "args": vars(args) | {"out": str(args.out)},
        "grids": [_public(g) for g in grids],
        "chart": chart and _public(chart),
    }
    (args.out / "accuracy.json").write_text(json.dumps(record, indent=2, default=str) + "\n")
    write_markdown(args.out / "accuracy.md", grids, chart, info, args)
    draw(args.out / "accuracy.png", grids, chart)
    print(f"\nwrote {args.out / 'accuracy.md'}, accuracy.json, accuracy.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
