"""Pictures and the HTML page of the TAN products: the profile of a planned track (depth,
bounds and the class of the fix along it) and a quick look at the suitability map.

matplotlib's object-oriented API with the Agg canvas only (as :mod:`..report`), whose page
layout and figure embedding this module reuses.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ...io.atomic import atomic_path
from .. import report as base
from .cellmap import TanMap
from .information import CLASSES
from .track import TrackResult

#: Class colours (none, poor, fair, good) as matplotlib colours.
CLASS_COLOURS = ("#aaaaaa", "#d73027", "#fdae61", "#1a9850")
#: At most this many tracks are drawn in one profile picture.
MAX_PROFILES = 6
QUICKLOOK_PIXELS = 900


def profile_figure(results: Sequence[TrackResult], datum: str | None = None) -> Any:
    """Depth and bounds along each track (the first :data:`MAX_PROFILES`)."""
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure

    shown = list(results)[:MAX_PROFILES]
    fig = Figure(figsize=(10.0, 4.2 * len(shown)), dpi=100)
    rows = fig.add_gridspec(3 * len(shown), 1, height_ratios=[3, 3, 0.45] * len(shown))
    cmap = ListedColormap(CLASS_COLOURS)
    for t, r in enumerate(shown):
        s = r.steps["distance_m"] / 1000.0
        top = fig.add_subplot(rows[3 * t])
        top.plot(s, r.steps["depth_m"], color="#1f4e9c", lw=1.0)
        top.invert_yaxis()
        top.set_ylabel(f"depth below {datum or 'datum'}, m")
        top.set_title(f"track {r.track}: {r.figures['length_m'] / 1000:.2f} km", fontsize=10)
        mid = fig.add_subplot(rows[3 * t + 1], sharex=top)
        mid.plot(s, r.steps["dead_reckoning_m"], color="#777777", lw=1.0, ls="--",
                 label="dead reckoning alone")  # fmt: skip
        fix = np.where(np.isfinite(r.steps["fix_bound_m"]), r.steps["fix_bound_m"], np.nan)
        mid.plot(s, fix, color="#ff7f0e", lw=0.8, label="fix from the last window alone")
        mid.plot(s, r.steps["bound_m"], color="#d62728", lw=1.4, label="position bound")
        mid.set_yscale("log")
        mid.set_ylabel("2-D RMS bound, m")
        mid.legend(fontsize=8, loc="upper left", framealpha=0.85)
        strip = fig.add_subplot(rows[3 * t + 2], sharex=top)
        codes = r.steps["class_code"].astype(float)[None, :]
        strip.imshow(codes, aspect="auto", cmap=cmap, vmin=-0.5, vmax=3.5,
                     extent=(0.0, float(s[-1]) if len(s) else 1.0, 0.0, 1.0),
                     interpolation="nearest")  # fmt: skip
        strip.set_yticks([])
        strip.set_ylabel("fix", rotation=0, ha="right", va="center")
        strip.set_xlabel("distance along the track, km")
    fig.tight_layout()
    return fig


def write_profile_png(
    results: Sequence[TrackResult],
    path: str | os.PathLike[str],
    *,
    datum: str | None = None,
    overwrite: bool = False,
) -> Path:
    """The profile picture as PNG, atomically."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    path = Path(path)
    fig = profile_figure(results, datum)
    FigureCanvasAgg(fig)
    with atomic_path(path, overwrite=overwrite) as tmp:
        fig.savefig(tmp, format="png")
    return path


def suitability_figure(tan: TanMap) -> Any:
    """The class map, thinned to at most :data:`QUICKLOOK_PIXELS` per side."""
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    classes = tan.bands["suitability"]
    stride = max(1, int(np.ceil(max(classes.shape) / QUICKLOOK_PIXELS)))
    xmin, ymin, xmax, ymax = (b / 1000.0 for b in tan.grid.bounds)
    fig = Figure(figsize=(9.0, 7.0), dpi=100)
    ax = fig.add_subplot()
    ax.imshow(classes[::stride, ::stride], cmap=ListedColormap(CLASS_COLOURS), vmin=-0.5,
              vmax=3.5, extent=(xmin, xmax, ymin, ymax), interpolation="nearest")  # fmt: skip
    ax.set_xlabel("easting, km")
    ax.set_ylabel("northing, km")
    ax.set_aspect("equal")
    ax.ticklabel_format(useOffset=False, style="plain")
    handles = [Patch(color=c, label=n) for n, c in zip(CLASSES, CLASS_COLOURS)]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=9,
              title="fix", frameon=False)  # fmt: skip
    fig.tight_layout()
    return fig


def check_html_output(path: Path, inputs: Sequence[Path], overwrite: bool) -> None:
    """Refuse a report target before the work (matplotlib missing, exists, an input)."""
    base.check_report_output(path, inputs, overwrite)


def report_html(
    summary: dict, results: Sequence[TrackResult] = (), tan: TanMap | None = None
) -> str:
    """The TAN report: settings, the map's classes, each track's figures and profile."""
    sections = [base._section("Settings", base._table(_setting_rows(summary)))]
    if tan is not None:
        rows = [(f"cells of class {name}", "", n) for name, n in
                tan.summary()["class_cells"].items()]  # fmt: skip
        caption = (
            f"Suitability of a fix over {tan.options.window:g} m of track at heading "
            f"{tan.options.heading:g}°: {tan.options.thresholds.describe()}."
        )
        body = base._table(rows) + base._figure_html(suitability_figure(tan), caption)
        sections.append(base._section("Suitability map", body))
    if results:
        rows = []
        for r in results:
            for key, value in r.figures.items():
                rows.append((f"track {r.track}: {key.replace('_', ' ')}", key, value))
        caption = (
            "Depth along each track; the position bound (posterior Cramér–Rao bound, 2-D "
            "RMS), the bound of a fix from the last window alone and the dead-reckoning "
            "error without terrain aiding; the strip gives the class of that fix (grey "
            "none, red poor, orange fair, green good)."
        )
        datum = summary.get("vertical_datum")
        body = base._table(rows) + base._figure_html(profile_figure(results, datum), caption)
        sections.append(base._section("Planned tracks", body))
    sections.append(base._section("JSON summary", base._json_html(summary)))
    return base._page("tin-refine terrain-aided navigation report", sections)


def _setting_rows(summary: dict) -> list[tuple[str, str, Any]]:
    keys = ("input", "crs", "vertical_datum", "cell", "window_m", "heading_deg", "sensor",
            "thresholds", "drift_m_per_km", "initial_sigma_m", "uncertainty_model")  # fmt: skip
    return [(k.replace("_", " "), k, summary[k]) for k in keys if k in summary]


def write_report_html(
    path: str | os.PathLike[str],
    summary: dict,
    results: Sequence[TrackResult] = (),
    tan: TanMap | None = None,
    *,
    overwrite: bool = False,
) -> Path:
    """The TAN report as one self-contained HTML file, atomically."""
    path = Path(path)
    text = report_html(summary, results, tan)
    with atomic_path(path, overwrite=overwrite) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return path
