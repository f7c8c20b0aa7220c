"""Calibration of the DEM's interpolation uncertainty on real surveys (not run by CI).

    python benchmarks/uncertainty_calibration.py     # about a minute on 2 cores

For each real BAG in ``../shared/data/real/`` (read with rasterio): a random 10 % of the
valid cells (fixed seed) are kept as soundings at their cell centres, the other 90 % are
withheld. The TIN is built from the kept soundings by :func:`tin_refine.pipeline.build_tin`
and gridded by :func:`tin_refine.products.grid.grid_surface` on the BAG's own cells (so
every withheld cell has a gridded value at its centre); the interpolation model is fitted
by the product code on the kept soundings alone. At every withheld cell:

* ``error = gridded elevation − surveyed elevation``;
* covered when ``|error| ≤ interpolation_uncertainty`` (the 95 % band).

The table gives the covered fraction (target 93–97 %), the share of withheld cells flagged
extrapolated (no uncertainty; left out of the fraction), the RMSE of the TIN and of a
plain linear interpolation of the same soundings (SciPy's ``LinearNDInterpolator`` on
Qhull's Delaunay triangulation; the two must agree within 1 %), and the fitted model. The
reliability plot shows, per nominal level ``α``, the fraction of withheld errors inside
the band scaled by the normal quantile ratio ``z_α / z_0.95``, and the RMS error against
the predicted standard deviation in bins of the latter.

Writes ``results/uncertainty_calibration.md``, ``.json`` and ``.png``.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import platform
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
REAL = ROOT.parent / "shared" / "data" / "real"
RESULTS = HERE / "results"

SURVEYS = {
    "JD211": REAL / "navo-jd211-bag" / "JD211_public_Release_1-4_UTM.bag",
    "F00788": REAL / "noaa-s100py-f00788-bluetopo" / "F00788_SR_8m.bag",
}
KEEP = 0.10
SEED = 2009
LEVELS = (0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99)


def read_bag(path: Path) -> tuple[np.ndarray, np.ndarray, float, Any]:
    """Centres (N, 2), elevations (N,) of the valid cells, the cell size and the CRS."""
    import rasterio

    with rasterio.open(path) as src:
        elevation = src.read(1).astype(np.float64)
        nodata = src.nodatavals[0]
        t = src.transform
        crs = src.crs
    valid = np.isfinite(elevation) & (elevation != nodata)
    rows, cols = np.nonzero(valid)
    xy = np.column_stack([t.c + (cols + 0.5) * t.a, t.f + (rows + 0.5) * t.e])
    return xy, elevation[valid], float(t.a), crs


def horizontal_epsg(crs: Any) -> str:
    import pyproj

    parsed = pyproj.CRS.from_wkt(crs.to_wkt())
    if parsed.is_compound:
        parsed = parsed.sub_crs_list[0]
    code = parsed.to_epsg()
    return f"EPSG:{code}" if code else parsed.to_wkt()


def run_survey(name: str, path: Path) -> dict[str, Any]:
    from tin_refine.pipeline import build_tin
    from tin_refine.products.grid import FLAG_EXTRAPOLATED, grid_surface
    from tin_refine.survey import Points, Survey

    xy, z, cell, crs = read_bag(path)
    rng = np.random.default_rng(SEED)
    keep = rng.random(len(z)) < KEEP
    survey = Survey(
        soundings=[
            Points(
                xy=xy[keep],
                z=z[keep],
                fid=np.flatnonzero(keep),
                source=f"{path.name} kept cells",
                crs=horizontal_epsg(crs),
            )
        ],
        crs=horizontal_epsg(crs),
    )
    started = time.perf_counter()
    tin = build_tin(survey)
    built = time.perf_counter()
    grid = grid_surface(tin, cell, bounds=_bounds(xy, cell))
    gridded = time.perf_counter()
    held = ~keep
    col = np.floor((xy[held, 0] - grid.x0) / grid.cell).astype(np.int64)
    row = np.floor((grid.y_top - xy[held, 1]) / grid.cell).astype(np.int64)
    value = grid.elevation[row, col].astype(np.float64)
    band = grid.interpolation_uncertainty[row, col].astype(np.float64)
    flag = grid.flag[row, col]
    error = value - z[held]
    has_value = np.isfinite(value)
    assessed = has_value & (flag != FLAG_EXTRAPOLATED)
    e, u = error[assessed], band[assessed]
    covered = float(np.mean(np.abs(e) <= u))
    linear = plain_linear(xy[keep], z[keep], xy[held])
    both = has_value & np.isfinite(linear)
    rmse_tin = float(np.sqrt(np.mean(error[both] ** 2)))
    rmse_linear = float(np.sqrt(np.mean((linear[both] - z[held][both]) ** 2)))
    m = grid.interpolation
    return {
        "survey": name,
        "path": str(path.relative_to(REAL.parent.parent)),
        "cell": cell,
        "valid_cells": len(z),
        "kept": int(keep.sum()),
        "withheld": int(held.sum()),
        "withheld_with_value": int(has_value.sum()),
        "withheld_extrapolated": int((has_value & (flag == FLAG_EXTRAPOLATED)).sum()),
        "assessed": int(assessed.sum()),
        "covered_95": covered,
        "rmse_tin": rmse_tin,
        "rmse_linear": rmse_linear,
        "rmse_ratio": rmse_tin / rmse_linear,
        "rmse_cells": int(both.sum()),
        "median_band": float(np.median(u)),
        "model": {
            "nugget": m.nugget,
            "scale": m.scale,
            "exponent": m.exponent,
            "coverage": m.coverage,
            "max_distance": m.max_distance,
            "residuals": m.residuals,
            "method": m.method,
        },
        "reliability": reliability(e, u),
        "seconds": {"build": built - started, "grid_with_fit": gridded - built},
        "errors": e,
        "band": u,
    }


def _bounds(xy: np.ndarray, cell: float) -> tuple[float, float, float, float]:
    lo, hi = xy.min(axis=0) - 0.5 * cell, xy.max(axis=0) + 0.5 * cell
    return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))


def plain_linear(xy: np.ndarray, z: np.ndarray, queries: np.ndarray) -> np.ndarray:
    from scipy.interpolate import LinearNDInterpolator

    return LinearNDInterpolator(xy, z)(queries)


def reliability(e: np.ndarray, u95: np.ndarray) -> dict[str, Any]:
    from statistics import NormalDist

    z95 = NormalDist().inv_cdf(0.975)
    levels = []
    for level in LEVELS:
        scale = NormalDist().inv_cdf(0.5 + level / 2) / z95
        levels.append([level, float(np.mean(np.abs(e) <= scale * u95))])
    sigma = u95 / z95
    edges = np.quantile(sigma, np.linspace(0, 1, 11))
    bins = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        mine = (sigma >= lo) & (sigma <= hi)
        if mine.any():
            bins.append(
                [float(np.sqrt(np.mean(sigma[mine] ** 2))), float(np.sqrt(np.mean(e[mine] ** 2)))]
            )
    return {"levels": levels, "sigma_bins": bins}


def plot(results: list[dict[str, Any]], out: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10.0, 4.2), dpi=110)
    FigureCanvasAgg(fig)
    left, right = fig.subplots(1, 2)
    left.plot([0.4, 1.0], [0.4, 1.0], color="#888", lw=0.8, ls="--", label="ideal")
    left.axhspan(0.93, 0.97, xmin=0.0, xmax=1.0, color="#d9ead3", alpha=0.6)
    for r in results:
        lv = np.array(r["reliability"]["levels"])
        left.plot(lv[:, 0], lv[:, 1], marker="o", label=r["survey"])
        s = np.array(r["reliability"]["sigma_bins"])
        right.plot(s[:, 0], s[:, 1], marker="o", label=r["survey"])
    left.set_xlabel("nominal level (band scaled by the normal quantile)")
    left.set_ylabel("withheld cells inside the band")
    left.set_title("coverage (shaded: 93–97 % at 95 %)", fontsize=10)
    left.legend(fontsize=8)
    top = max(max(b[0] for b in r["reliability"]["sigma_bins"]) for r in results)
    right.plot([0, top], [0, top], color="#888", lw=0.8, ls="--", label="ideal")
    right.set_xscale("log")
    right.set_yscale("log")
    right.set_xlabel("predicted σ (95 % band / 1.96), m, per decile bin")
    right.set_ylabel("RMS error of the withheld cells, m")
    right.set_title("error against predicted σ", fontsize=10)
    right.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out)


def machine() -> dict[str, str]:
    import numpy
    import scipy

    import tin_refine

    try:
        rev = subprocess.run(
            ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            check=False,
        ).stdout.strip()
    except OSError:
        rev = "?"
    return {
        "date": _dt.datetime.now().isoformat(timespec="seconds"),
        "cpu": platform.processor() or platform.machine(),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "tin-refine": tin_refine.__version__,
        "git": rev,
    }


def markdown(results: list[dict[str, Any]], info: dict[str, str]) -> str:
    lines = [
        "# Calibration of the interpolation uncertainty",
        "",
        (
            "Written by `benchmarks/uncertainty_calibration.py` (not run by CI). Per real "
            f"BAG: {KEEP:.0%} of the valid cells kept as soundings (seed {SEED}), the rest "
            "withheld; TIN built and gridded on the BAG's own cells by the product code, "
            "whose interpolation model is fitted on the kept soundings alone. `covered` = "
            "withheld cells whose |error| lies within the 95 % `interpolation_uncertainty` "
            "(target 93–97 %), over the cells not flagged extrapolated; RMSE of the TIN and "
            "of SciPy's LinearNDInterpolator on the same soundings, over the withheld cells "
            "both cover."
        ),
        "",
        (
            "| survey | kept | withheld | extrapolated | covered (95 %) | median band, m | "
            "RMSE TIN, m | RMSE linear, m | ratio | model |"
        ),
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in results:
        m = r["model"]
        sign = "+" if m["exponent"] < 2 else "−"
        model = (
            f"γ(h) = {m['nugget']:.3g} {sign} {m['scale']:.3g}·h^{m['exponent']:g}, "
            f"k = {m['coverage']:.3f}, max distance {m['max_distance']:.1f} m, "
            f"{m['residuals']:,} CV errors"
        )
        lines.append(
            f"| {r['survey']} | {r['kept']:,} | {r['withheld']:,} | "
            f"{r['withheld_extrapolated']:,} | {100 * r['covered_95']:.2f} % | "
            f"{r['median_band']:.4f} | {r['rmse_tin']:.4f} | {r['rmse_linear']:.4f} | "
            f"{r['rmse_ratio']:.4f} | {model} |"
        )
    lines += [
        "",
        "Coverage at other nominal levels (band scaled by the normal quantile ratio):",
        "",
    ]
    lines.append("| survey | " + " | ".join(f"{lv:.0%}" for lv in LEVELS) + " |")
    lines.append("|---|" + "---:|" * len(LEVELS))
    for r in results:
        cells = " | ".join(f"{100 * c:.1f} %" for _, c in r["reliability"]["levels"])
        lines.append(f"| {r['survey']} | {cells} |")
    lines += [
        "",
        "Seconds: "
        + "; ".join(
            f"{r['survey']} build {r['seconds']['build']:.2f}, grid with the fit "
            f"{r['seconds']['grid_with_fit']:.2f}"
            for r in results
        ),
        "",
        "![reliability](uncertainty_calibration.png)",
        "",
        "## Machine",
        "",
    ]
    lines += [f"- {k}: {v}" for k, v in info.items()]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.parse_args()
    missing = [str(p) for p in SURVEYS.values() if not p.exists()]
    if missing:
        raise SystemExit(f"missing real data: {', '.join(missing)}")
    results = [run_survey(name, path) for name, path in SURVEYS.items()]
    RESULTS.mkdir(exist_ok=True)
    info = machine()
    plot(results, RESULTS / "uncertainty_calibration.png")
    for r in results:
        r.pop("errors")
        r.pop("band")
    (RESULTS / "uncertainty_calibration.json").write_text(
        json.dumps({"results": results, "machine": info}, indent=2) + "\n"
    )
    text = markdown(results, info)
    (RESULTS / "uncertainty_calibration.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
