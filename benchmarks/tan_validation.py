"""Validation of the terrain-aided navigation bounds by simulation (issue 19; not run by
CI).

Run from anywhere (paths are relative to this file)::

    python benchmarks/tan_validation.py            # ~30 min on 2 cores
    python benchmarks/tan_validation.py --quick    # fewer cells and runs, a few minutes

**Terrains.** Four synthetic grids at 5 m (flat; a 20 m Gaussian ridge the same all
along, its axis 30° from north; an 80 m seamount; random mounds and hollows, 20–60 m
wide and 2–8 m high) and two real surveys from
``../shared/data/real/``: the NAVO JD211 BAG (Bering Strait, 2 m, a nearly flat seabed;
an 800 × 400-cell cut) and NOAA survey F00788 (Puget Sound, 8 m, slopes). Each grid
becomes a TIN (:mod:`tan_terrains`: every square split along its SW–NE diagonal), which
the products grid and read exactly as they would a built TIN (``grid_surface``, the
owner triangles' planes, the uncertainty band as ``σ_m``), on cells offset from the TIN's
nodes so that no cell centre lies on a triangle edge.

**Fixes** (the per-cell map). At cells drawn from each suitability class the product
gave, the sensor's footprints for that cell (a multibeam fix of 11 × 11 footprints one
cell apart; a single-beam fix of 41 pings one cell apart, heading north) are measured
from the TIN at the true position, offset from the nominal one by ``δ ~ N(0, σ₀² I)``,
with Gaussian noise of the variance the product assumes (``σ_s² + σ_m²``, independent
from footprint to footprint: each footprint is its own map cell). A point-mass filter
(:mod:`tan_pmf`) with that prior estimates ``δ``; ``σ₀`` is three times the product's
worst axis, between one and ten cells. Over ``--runs`` runs the empirical RMS radial
error is compared with:

* the Bayesian (Van Trees) bound ``sqrt(trace((I/σ₀² + E[J(δ)])⁻¹))``, ``E`` the mean
  over the runs of the exact information at the true positions. No estimator can beat
  it, so the empirical RMS must not fall below it beyond Monte-Carlo noise (here: more
  than 2.33 standard errors of the RMS, one-sided 1 %);
* the product's own bound at the nominal position with the same prior,
  ``sqrt(trace((I/σ₀² + J)⁻¹))`` (``J`` the map's Fisher bands), and without it
  (``position_bound_m``, what the map shows).

**Tracks.** Straight lines (at most 1 km) across every terrain but the flat one, a
multibeam ping (11 beams one cell apart) every cell: the true offset starts at
``N(0, σ₀² I)`` and walks with the product's drift model; a recursive point-mass filter
follows it. The empirical RMS at every step is compared with the product's cumulative
bound on the nominal track (``track_bound``) and with the posterior Cramér–Rao recursion
on the mean information along the true tracks.

Writes ``results/tan_validation.md`` (tables), ``results/tan_validation.json`` (every
number) and ``results/tan_validation.png``.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

# The filters multiply small matrices many times: OpenBLAS's threads cost more than they
# give on them (measured: 1.9 ms against 0.35 ms for one 1681 x 41 by 41 x 41 product).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from tan_pmf import fix_estimate, track_filter
from tan_terrains import GridTerrain, from_bag, synthetic

from tin_refine.products.grid import grid_surface
from tin_refine.products.tan import Sensor, TanOptions, Thresholds
from tin_refine.products.tan.cellmap import map_of_terrain
from tin_refine.products.tan.information import CLASSES, bounds
from tin_refine.products.tan.sensors import fix_footprints
from tin_refine.products.tan.terrain import terrain_of
from tin_refine.products.tan.track import TrackOptions, track_bound

REAL = HERE.parent.parent / "shared" / "data" / "real"
NAVO = REAL / "navo-jd211-bag" / "JD211_public_Release_1-4_UTM.bag"
F00788 = REAL / "noaa-s100py-f00788-bluetopo" / "F00788_SR_8m.bag"
MAX_TRACK_M = 1000.0
Z_LOW = 2.33  # one-sided 1 % normal quantile: "below the bound beyond Monte-Carlo noise"
SIGMA_S = 0.1

Json = dict[str, Any]


def terrains(args: argparse.Namespace) -> list[GridTerrain]:
    out = [synthetic(kind) for kind in ("flat", "ridge", "seamount", "hummocks")]
    if NAVO.exists():
        out.append(from_bag("NAVO JD211 (2 m)", NAVO, "EPSG:32602", (500, 400, 400, 800)))
    else:
        print(f"skipping NAVO: {NAVO} not found", file=sys.stderr)
    if F00788.exists():
        out.append(from_bag("NOAA F00788 (8 m)", F00788, "EPSG:26910"))
    else:
        print(f"skipping F00788: {F00788} not found", file=sys.stderr)
    return out


def sensors(d: float) -> dict[str, tuple[Sensor, float]]:
    """The validation's sensors, footprints one cell apart: (sensor, fix window)."""
    return {
        "multibeam 11x11": (Sensor("multibeam", SIGMA_S, swath_width=10 * d, beams=11,
                                   speed=d, ping_rate=1.0), 11 * d),
        "single beam 41": (Sensor("single", SIGMA_S, speed=d, ping_rate=1.0), 41 * d),
    }  # fmt: skip


def product_grid(terrain: GridTerrain):
    """The DEM of the terrain's TIN on cells whose centres sit at (1/4, 3/4) of the TIN's
    squares: strictly inside a triangle."""
    tin = terrain.surface_tin()
    ny, nx = terrain.z.shape
    d = terrain.d
    xmin, xmax = terrain.x0 - 0.25 * d, terrain.x0 + (nx - 1) * d
    ymin, ymax = terrain.y0 - 0.25 * d, terrain.y0 + (ny - 0.75) * d
    return tin, grid_surface(tin, d, bounds=(xmin, ymin, xmax, ymax))


def _valid_box(valid: np.ndarray, j: int, i: int, r: int) -> bool:
    j0, j1, i0, i1 = j - r, j + r + 1, i - r, i + r + 1
    if j0 < 0 or i0 < 0 or j1 > valid.shape[0] or i1 > valid.shape[1]:
        return False
    return bool(valid[j0:j1, i0:i1].all())


def fix_experiment(terrain: GridTerrain, args: argparse.Namespace, rng) -> list[Json]:
    tin, grid = product_grid(terrain)
    base = terrain_of(tin, grid)
    rows: list[Json] = []
    for sensor_name, (sensor, window) in sensors(terrain.d).items():
        tan = map_of_terrain(base, TanOptions(window=window, heading=0.0, sensor=sensor))
        offsets, _ = fix_footprints(sensor, window, 0.0, grid.cell)
        reach = float(np.abs(offsets).max())
        cls = tan.bands["suitability"]
        x_c, y_c = grid.cell_centres()
        for code, name in enumerate(CLASSES):
            cand = np.argwhere(cls == code)
            rng.shuffle(cand)
            picked = 0
            for j, i in cand:
                if picked >= args.cells:
                    break
                worst = float(tan.bands["worst_axis_m"][j, i])
                sigma0 = float(np.clip(3 * worst, grid.cell, 10 * grid.cell))
                if not _valid_box(
                    base.valid, j, i, math.ceil((reach + 5.5 * sigma0) / grid.cell) + 1
                ):
                    continue
                picked += 1
                centre = np.array([x_c[i], y_c[j]])
                row = _one_fix(terrain, base, tan, sensor_name, name, centre, offsets, sigma0,
                               (j, i), args.runs, rng)  # fmt: skip
                if row["below_bound"]:
                    # Many fixes are tested at the 1 % level, so some fall below by chance:
                    # a flagged fix is run again, five times as long, on its own seed.
                    again = _one_fix(terrain, base, tan, sensor_name, name, centre, offsets,
                                     sigma0, (j, i), 5 * args.runs,
                                     np.random.default_rng([args.seed, int(j), int(i)]))  # fmt: skip
                    row["confirmation"] = {k: again[k] for k in (
                        "runs", "rms_m", "rms_se_m", "van_trees_m", "below_bound")}  # fmt: skip
                rows.append(row)
    return rows


def class_table(terrain: GridTerrain) -> list[Json]:
    """The map's classes on the terrain for each sensor, and what the relief rule did:
    cells the bound alone puts in good or fair and the rule puts in none."""
    tin, grid = product_grid(terrain)
    base = terrain_of(tin, grid)
    out = []
    for sensor_name, (sensor, window) in sensors(terrain.d).items():
        loose = TanOptions(window=window, sensor=sensor, thresholds=Thresholds(min_relief=0.0))
        bands = map_of_terrain(base, loose).bands
        by_bound = bands["suitability"]
        ratio = bands["relief_m"] / bands["noise_sigma_m"]
        final = map_of_terrain(base, TanOptions(window=window, sensor=sensor)).bands["suitability"]
        has = ~np.isnan(final)
        informative = has & (by_bound >= CLASSES.index("fair"))
        out.append({
            "terrain": terrain.name, "sensor": sensor_name, "cells": int(has.sum()),
            **{name: int(np.sum(final == code)) for code, name in enumerate(CLASSES)},
            "relief_ratio_max": float(np.nanmax(ratio[has])) if has.any() else None,
            "good_or_fair_by_bound": int(informative.sum()),
            "demoted_by_relief": int(np.sum(informative & (final == 0))),
        })  # fmt: skip
    return out


def _one_fix(terrain, base, tan, sensor_name, class_name, centre, offsets, sigma0, ji, runs, rng):
    g = base.grid
    nominal = centre + offsets
    cols = np.floor((nominal[:, 0] - g.x0) / g.cell).astype(int)
    rws = np.floor((g.y_top - nominal[:, 1]) / g.cell).astype(int)
    var = SIGMA_S**2 + base.sigma_m[rws, cols] ** 2
    grad = np.column_stack([base.gradient_east[rws, cols], base.gradient_north[rws, cols]])
    j_nom = (grad / var[:, None]).T @ grad
    j, i = ji
    band = np.array([[tan.bands["fisher_ee"][j, i], tan.bands["fisher_en"][j, i]],
                     [tan.bands["fisher_en"][j, i], tan.bands["fisher_nn"][j, i]]])  # fmt: skip
    scale = max(float(np.abs(j_nom).max()), 1e-300)
    assert np.abs(band - j_nom).max() <= 1e-5 * scale + 1e-30, (band, j_nom)
    errors = np.empty((runs, 2))
    j_true = np.zeros((2, 2))
    started = time.perf_counter()
    for run in range(runs):
        delta = rng.normal(0.0, sigma0, 2)
        truth = nominal + delta
        z = terrain.depth(truth) + rng.normal(0.0, np.sqrt(var))
        gt = terrain.gradient(truth)
        j_true += (gt / var[:, None]).T @ gt
        errors[run] = fix_estimate(terrain, nominal, z, var, sigma0, j_nom) - delta
    j_true /= runs
    prior = np.eye(2) / sigma0**2
    e2 = np.sum(errors * errors, axis=1)
    rms = float(np.sqrt(e2.mean()))
    se = float(e2.std(ddof=1) / (2 * rms * np.sqrt(runs))) if rms > 0 else 0.0
    van_trees = _bound(prior + j_true)
    with_prior = _bound(prior + j_nom)
    data_only = float(tan.bands["position_bound_m"][j, i])
    return {
        "terrain": terrain.name,
        "sensor": sensor_name,
        "class": class_name,
        "cell": [int(j), int(i)],
        "footprints": len(nominal),
        "sigma0_m": sigma0,
        "runs": runs,
        "rms_m": rms,
        "rms_se_m": se,
        "van_trees_m": van_trees,
        "product_with_prior_m": with_prior,
        "product_bound_m": data_only if math.isfinite(data_only) else None,
        "worst_axis_m": _finite(float(tan.bands["worst_axis_m"][j, i])),
        "ratio_van_trees": rms / van_trees,
        "ratio_product": rms / with_prior,
        "below_bound": bool(rms + Z_LOW * se < van_trees),
        "seconds": time.perf_counter() - started,
    }


def _bound(info: np.ndarray) -> float:
    b = bounds(np.array([info[0, 0]]), np.array([info[0, 1]]), np.array([info[1, 1]]))
    return float(b.position[0])


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


# ------------------------------------------------------------------------------- tracks


def track_lines(terrain: GridTerrain, grid) -> np.ndarray | None:
    """A straight east-west line along a row of cell centres, across the longest run of
    valid cells in the middle half of the grid (at least 60 cells), at most
    :data:`MAX_TRACK_M` long."""
    valid = ~np.isnan(grid.elevation)
    x_c, y_c = grid.cell_centres()
    best = None
    rows = range(valid.shape[0] // 4, 3 * valid.shape[0] // 4)
    for j in rows:
        margin = 8  # the swath and the filter's reach stay on the map
        if valid[j - margin : j + margin + 1].shape[0] != 2 * margin + 1:
            continue
        ok = valid[j - margin : j + margin + 1].all(axis=0)
        run_start, run_len = _longest_run(ok)
        if run_len >= 60 and (best is None or run_len > best[2]):
            best = (j, run_start, run_len)
    if best is None:
        return None
    j, start, length = best
    i0, i1 = start + 8, start + length - 9
    most = int(MAX_TRACK_M / grid.cell)
    if i1 - i0 > most:  # the middle of the run: where the synthetic features are
        i0 = (i0 + i1 - most) // 2
        i1 = i0 + most
    return np.array([[x_c[i0], y_c[j]], [x_c[i1], y_c[j]]])


def _longest_run(ok: np.ndarray) -> tuple[int, int]:
    best, start, k = (0, 0), None, 0
    for k, flag in enumerate(np.append(ok, False)):
        if flag and start is None:
            start = k
        elif not flag and start is not None:
            if k - start > best[1]:
                best = (start, k - start)
            start = None
    return best


def track_experiment(terrain: GridTerrain, args: argparse.Namespace, rng) -> Json | None:
    tin, grid = product_grid(terrain)
    base = terrain_of(tin, grid)
    line = track_lines(terrain, grid)
    if line is None:
        return None
    d = grid.cell
    sensor, _ = sensors(d)["multibeam 11x11"]
    sensor = Sensor("multibeam", SIGMA_S, swath_width=10 * d, beams=11, speed=d, ping_rate=1.0)
    options = TrackOptions(spacing=5 * d, drift=args.drift, initial_sigma=args.initial_sigma,
                           window=11 * d, sensor=sensor)  # fmt: skip
    product = track_bound(base, line, options)
    n_steps = len(product.steps["distance_m"])
    length = float(np.hypot(*(line[1] - line[0])))
    s = np.arange(0.0, length * (1 + 1e-12), d)[:n_steps]
    heading = np.degrees(np.arctan2(*(line[1] - line[0])))
    beams = sensor.beam_offsets()
    from tin_refine.products.tan.sensors import to_east_north

    ping_offsets = to_east_north(beams, heading)
    unit = (line[1] - line[0]) / length
    nominal = [line[0] + unit * sk + ping_offsets for sk in s]
    var = []
    for foot in nominal:
        cols = np.floor((foot[:, 0] - grid.x0) / d).astype(int)
        rws = np.floor((grid.y_top - foot[:, 1]) / d).astype(int)
        var.append(SIGMA_S**2 + base.sigma_m[rws, cols] ** 2)
    q_step = options.q * d
    err2 = np.zeros((args.track_runs, n_steps))
    j_mean = np.zeros((n_steps, 2, 2))
    started = time.perf_counter()
    for run in range(args.track_runs):
        delta = rng.normal(0.0, args.initial_sigma, 2)
        truths, depths = [], []
        for k, foot in enumerate(nominal):
            if k:
                delta = delta + rng.normal(0.0, math.sqrt(q_step), 2)
            truths.append(delta.copy())
            t = foot + delta
            depths.append(terrain.depth(t) + rng.normal(0.0, np.sqrt(var[k])))
            g = terrain.gradient(t)
            j_mean[k] += (g / var[k][:, None]).T @ g
        est = track_filter(terrain, nominal, depths, var, args.initial_sigma, q_step)
        err2[run] = np.sum((est - np.array(truths)) ** 2, axis=1)
    runs = args.track_runs
    rms = np.sqrt(err2.mean(axis=0))
    se = err2.std(axis=0, ddof=1) / (2 * rms * math.sqrt(runs))
    j_mean /= runs
    pcrb = _recursion(j_mean, args.initial_sigma, q_step)
    product_bound = product.steps["bound_m"]
    ratio = rms / pcrb
    return {
        "terrain": terrain.name,
        "length_m": length,
        "steps": n_steps,
        "runs": runs,
        "drift_m_per_km": args.drift,
        "initial_sigma_m": args.initial_sigma,
        "distance_m": s.tolist(),
        "rms_m": rms.tolist(),
        "pcrb_m": pcrb.tolist(),
        "product_bound_m": product_bound.tolist(),
        "fix_class": [CLASSES[c] for c in product.steps["class_code"]],
        "min_ratio_pcrb": float(ratio.min()),
        "median_ratio_pcrb": float(np.median(ratio)),
        "max_ratio_product": float((rms / product_bound).max()),
        "median_ratio_product": float(np.median(rms / product_bound)),
        "rms_se_m": se.tolist(),
        "below_bound_steps": int(np.sum(rms + Z_LOW * se < pcrb)),
        "seconds": time.perf_counter() - started,
    }


def _recursion(j_steps: np.ndarray, sigma0: float, q_step: float) -> np.ndarray:
    """Tichavský's recursion for the random walk: J = (J⁻¹ + Q)⁻¹ + E[J_z]."""
    out = np.empty(len(j_steps))
    j = np.eye(2) / sigma0**2
    for k, jz in enumerate(j_steps):
        if k:
            j = np.linalg.inv(np.linalg.inv(j) + q_step * np.eye(2))
        j = j + jz
        out[k] = math.sqrt(np.trace(np.linalg.inv(j)))
    return out


# ------------------------------------------------------------------------------- report


def summarise(rows: list[Json]) -> list[Json]:
    out = []
    keys = sorted({(r["terrain"], r["sensor"], r["class"]) for r in rows},
                  key=lambda k: (k[0], k[1], CLASSES.index(k[2])))  # fmt: skip
    for terrain, sensor, cls in keys:
        sel = [r for r in rows if (r["terrain"], r["sensor"], r["class"]) == (terrain, sensor, cls)]
        rv = np.array([r["ratio_van_trees"] for r in sel])
        rp = np.array([r["ratio_product"] for r in sel])
        bounds_ = [r["product_bound_m"] for r in sel if r["product_bound_m"] is not None]
        out.append({
            "terrain": terrain, "sensor": sensor, "class": cls, "cells": len(sel),
            "median_product_bound_m": float(np.median(bounds_)) if bounds_ else None,
            "median_rms_m": float(np.median([r["rms_m"] for r in sel])),
            "min_ratio_van_trees": float(rv.min()), "median_ratio_van_trees": float(np.median(rv)),
            "median_ratio_product": float(np.median(rp)), "max_ratio_product": float(rp.max()),
            "below_bound": int(sum(r["below_bound"] for r in sel)),
        })  # fmt: skip
    return out


def _f(x: Any, digits: int = 3) -> str:
    if x is None:
        return "inf"
    if isinstance(x, float):
        return f"{x:.{digits}g}"
    return str(x)


def write_markdown(path: Path, rows: list[Json], summary: list[Json], tracks: list[Json],
                   classes: list[Json], info: Json, args: argparse.Namespace) -> None:  # fmt: skip
    lines = [
        "# TAN validation: point-mass filter against the Cramér–Rao bounds",
        "",
        (
            f"Run {info['date']} on {info['machine']} (python {info['python']}, numpy "
            f"{info['numpy']}): `python benchmarks/tan_validation.py"
            f"{' --quick' if args.quick else ''}`, {args.runs} runs per fix, "
            f"{args.track_runs} per track, seed {args.seed}; σ_s = {SIGMA_S} m, σ_m = the DEM's "
            "95 % band / 1.96 (S-44 order 1a model). See the script's docstring for the method."
        ),
        "",
        "## Fixes (the per-cell map)",
        "",
        (
            "Ratios are empirical RMS radial error over a bound: `RMS/VT` against the Van Trees "
            "bound (prior + mean information at the true positions: no estimator can go below "
            "1 beyond Monte-Carlo noise), `RMS/product` against the product's bound at the "
            "nominal position with the same prior. `below` counts fixes whose RMS lies below "
            "the Van Trees bound by more than 2.33 standard errors."
        ),
        "",
        (
            "| terrain | sensor | class | fixes | product bound (median) | RMS (median) | "
            "RMS/VT min | RMS/VT median | RMS/product median | RMS/product max | below |"
        ),
        "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for s in summary:
        lines.append(
            f"| {s['terrain']} | {s['sensor']} | {s['class']} | {s['cells']} | "
            f"{_f(s['median_product_bound_m'])} m | {_f(s['median_rms_m'])} m | "
            f"{_f(s['min_ratio_van_trees'])} | {_f(s['median_ratio_van_trees'])} | "
            f"{_f(s['median_ratio_product'])} | {_f(s['max_ratio_product'])} | "
            f"{s['below_bound']} |"
        )
    informative = [r for r in rows if r["class"] in ("good", "fair")]
    lines += ["", "## Every fix", "",
              "| terrain | sensor | class | σ₀ | product bound | with prior | Van Trees | RMS ± se |",
              "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: |"]  # fmt: skip
    for r in rows:
        lines.append(
            f"| {r['terrain']} | {r['sensor']} | {r['class']} | {_f(r['sigma0_m'])} | "
            f"{_f(r['product_bound_m'])} | {_f(r['product_with_prior_m'])} | "
            f"{_f(r['van_trees_m'])} | {_f(r['rms_m'])} ± {_f(r['rms_se_m'], 2)} |"
        )
    lines += ["", "## Tracks", "",
              ("| terrain | length | steps | runs | RMS/PCRB min | RMS/PCRB median | "
              "RMS/product median | RMS/product max | steps below |"),
              "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]  # fmt: skip
    for t in tracks:
        lines.append(
            f"| {t['terrain']} | {t['length_m']:.0f} m | {t['steps']} | {t['runs']} | "
            f"{_f(t['min_ratio_pcrb'])} | {_f(t['median_ratio_pcrb'])} | "
            f"{_f(t['median_ratio_product'])} | {_f(t['max_ratio_product'])} | "
            f"{t['below_bound_steps']} |"
        )
    lines += ["", "## The map's classes and the relief rule", "",
              ("Cells of each class on the whole map of each terrain (the fixes above are drawn "
              "from them); `by bound` counts the cells the bound alone puts in good or fair, "
              "`demoted` those of them the relief rule (relief below 0.5 × the noise) puts in "
              "none."), "",
              ("| terrain | sensor | cells | none | poor | fair | good | relief/noise max | "
              "by bound | demoted |"),
              "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]  # fmt: skip
    for c in classes:
        lines.append(
            f"| {c['terrain']} | {c['sensor']} | {c['cells']} | {c['none']} | {c['poor']} | "
            f"{c['fair']} | {c['good']} | {_f(c['relief_ratio_max'])} | "
            f"{c['good_or_fair_by_bound']} | {c['demoted_by_relief']} |"
        )
    flat = [r for r in rows if r["terrain"] == "flat"]
    flat_maps = [c for c in classes if c["terrain"] == "flat"]
    lines += ["", "## Checks", ""]
    flagged = [r for r in rows if r["below_bound"]]
    confirmed = [r for r in flagged if r["confirmation"]["below_bound"]]
    lines.append(
        f"- fixes below the Van Trees bound by more than 2.33 standard errors: {len(flagged)} "
        f"of {len(rows)} (at that one-sided 1 % level about {0.01 * len(rows):.1f} are "
        f"expected by chance); run again with 5 × the runs on a seed of their own, "
        f"{len(confirmed)} stay below"
    )
    for r in flagged:
        c = r["confirmation"]
        lines.append(
            f"  - {r['terrain']}, {r['sensor']}, class {r['class']}, cell {r['cell']}: RMS "
            f"{_f(r['rms_m'])} ± {_f(r['rms_se_m'], 2)} m against {_f(r['van_trees_m'])} m "
            f"in {r['runs']} runs; {_f(c['rms_m'])} ± {_f(c['rms_se_m'], 2)} m against "
            f"{_f(c['van_trees_m'])} m in {c['runs']}"
        )
    if informative:
        worst = max(r["ratio_product"] for r in informative)
        lines.append(
            f"- informative terrain (class good or fair): RMS / product bound (with prior) "
            f"at most {worst:.2f} over {len(informative)} fixes"
        )
    lines.append(
        f"- flat terrain: {sum(1 for r in flat if r['class'] == 'none')} of {len(flat)} "
        "sampled fixes are class none; of the flat maps' "
        f"{sum(c['cells'] for c in flat_maps)} cells with a class, "
        f"{sum(c['none'] for c in flat_maps)} are none"
    )
    for t in tracks:
        lines.append(
            f"- track over {t['terrain']}: {t['below_bound_steps']} of {t['steps']} steps "
            "below the PCRB beyond Monte-Carlo noise"
        )
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def draw(path: Path, rows: list[Json], tracks: list[Json]) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 4.5 + 3.0 * math.ceil(len(tracks) / 2)), dpi=100)
    grid = fig.add_gridspec(1 + math.ceil(len(tracks) / 2), 2)
    ax = fig.add_subplot(grid[0, 0])
    markers = {"good": "o", "fair": "s", "poor": "^", "none": "x"}
    terrains = sorted({r["terrain"] for r in rows})
    colours = dict(zip(terrains, ("C0", "C1", "C2", "C3", "C4", "C5")))
    for r in rows:
        ax.errorbar(r["van_trees_m"], r["rms_m"], yerr=2 * r["rms_se_m"], fmt=markers[r["class"]],
                    color=colours[r["terrain"]], ms=4, lw=0.6, alpha=0.8)  # fmt: skip
    lo = min(min(r["van_trees_m"] for r in rows), min(r["rms_m"] for r in rows)) * 0.7
    hi = max(max(r["van_trees_m"] for r in rows), max(r["rms_m"] for r in rows)) * 1.4
    ax.plot([lo, hi], [lo, hi], color="k", lw=0.8)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("Van Trees bound, m")
    ax.set_ylabel("empirical RMS (± 2 se), m")
    ax.set_title("fixes: every point must lie on or above the line", fontsize=10)
    for t, c in colours.items():
        ax.plot([], [], "o", color=c, label=t)
    for k, m in markers.items():
        ax.plot([], [], m, color="grey", label=k)
    ax.legend(fontsize=7, ncol=2)
    ax2 = fig.add_subplot(grid[0, 1])
    ratios = [r["ratio_product"] for r in rows]
    classes = [r["class"] for r in rows]
    for k, cls in enumerate(CLASSES[::-1]):
        vals = [x for x, c in zip(ratios, classes) if c == cls]
        if vals:
            ax2.scatter(np.full(len(vals), k) + np.linspace(-0.2, 0.2, len(vals)), vals, s=10)
    ax2.set_xticks(range(4), CLASSES[::-1])
    ax2.axhline(1.0, color="k", lw=0.8)
    ax2.set_yscale("log")
    ax2.set_ylabel("RMS / product bound (with prior)")
    ax2.set_title("fixes by the product's class", fontsize=10)
    for k, t in enumerate(tracks):
        a = fig.add_subplot(grid[1 + k // 2, k % 2])
        s = np.array(t["distance_m"]) / 1000
        a.plot(s, t["rms_m"], label="empirical RMS", color="C3")
        a.plot(s, t["pcrb_m"], label="PCRB (mean information)", color="k", lw=0.8)
        a.plot(s, t["product_bound_m"], label="product bound", color="C0", lw=0.8, ls="--")
        a.set_yscale("log")
        a.set_title(f"track over {t['terrain']}", fontsize=10)
        a.set_xlabel("distance, km")
        a.set_ylabel("2-D RMS, m")
        a.legend(fontsize=7)
    fig.tight_layout()
    FigureCanvasAgg(fig)
    fig.savefig(path)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=200, help="Monte-Carlo runs per fix (200)")
    p.add_argument("--cells", type=int, default=4, help="fixes per class and terrain (4)")
    p.add_argument("--track-runs", type=int, default=100, help="runs per track (100)")
    p.add_argument("--drift", type=float, default=1.0, help="drift, m per axis after 1 km (1)")
    p.add_argument("--initial-sigma", type=float, default=5.0, help="start σ per axis, m (5)")
    p.add_argument("--seed", type=int, default=19)
    p.add_argument("--quick", action="store_true", help="2 fixes per class, 40 runs")
    p.add_argument("--no-tracks", action="store_true")
    p.add_argument("--out", type=Path, default=HERE / "results")
    args = p.parse_args(argv)
    if args.quick:
        args.runs, args.cells, args.track_runs = 40, 2, 20
    rng = np.random.default_rng(args.seed)
    rows: list[Json] = []
    tracks: list[Json] = []
    classes: list[Json] = []
    started = time.perf_counter()
    for terrain in terrains(args):
        t0 = time.perf_counter()
        got = fix_experiment(terrain, args, rng)
        rows += got
        classes += class_table(terrain)
        print(f"{terrain.name}: {len(got)} fixes in {time.perf_counter() - t0:.0f} s",
              file=sys.stderr)  # fmt: skip
        if not args.no_tracks and terrain.name != "flat":
            t0 = time.perf_counter()
            tr = track_experiment(terrain, args, rng)
            if tr is not None:
                tracks.append(tr)
                print(f"{terrain.name}: track in {time.perf_counter() - t0:.0f} s",
                      file=sys.stderr)  # fmt: skip
    summary = summarise(rows)
    info = {
        "date": _dt.datetime.now().strftime("%Y-%m-%d"),
        "machine": f"{platform.machine()}, {platform.system()}",
        "python": platform.python_version(),
        "numpy": np.__version__,
        "seconds": time.perf_counter() - started,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "tan_validation.json").write_text(json.dumps(
        {"info": info, "summary": summary, "classes": classes, "fixes": rows, "tracks": tracks},
        indent=1))  # fmt: skip
    write_markdown(args.out / "tan_validation.md", rows, summary, tracks, classes, info, args)
    draw(args.out / "tan_validation.png", rows, tracks)
    print((args.out / "tan_validation.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
