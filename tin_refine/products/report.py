"""The quality report of a :class:`~tin_refine.survey.SurfaceTin`: one self-contained HTML file.

Three modules make it: :mod:`.report_data` computes the figures (thin triangles and how
many lie on constraints, extents to the metre, the quick-look grid of depth, uncertainty
and flag), :mod:`.report_figures` draws the pictures (matplotlib, Agg canvas, never
``pyplot``), and this one writes the page: the build's figures as tables, quick-look maps
of depth, uncertainty and flag (each with a scale bar, its legend beside it), a histogram
of the uncertainty, histograms of triangle shape with the thin triangles explained, and,
folded under one ``<details>`` element, the timings, the engine's internals and the JSON
summary. Pictures are embedded as base64 PNG data URIs: no external CSS, script or image,
so the file can be mailed or archived alone. matplotlib is imported only when a report is
made.

Sign convention: the TIN stores elevation positive up; everything this report draws or
tabulates as *depth* is ``-z``, positive down (the chart convention). No figure prints a
negative zero.
"""

from __future__ import annotations

import html
import json
import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from ..quality import triangle_aar, triangle_min_angles
from ..survey import LINE_KINDS, VERTEX_SOURCES, SurfaceTin
from . import report_data as data
from .grid import UncertaintyModel

__all__ = ["check_report_output", "report_html", "write_report_html"]

# The headline counts, in the order shown: (summary key, label).
_COUNTS = (
    ("soundings_read", "soundings read"),
    ("soundings_merged", "soundings merged into a neighbour (merge rule below)"),
    ("soundings_outside_domain", "soundings outside the water domain"),
    ("constraint_segments", "constraint segments"),
    ("line_vertices_snapped", "line vertices snapped to a sounding"),
    ("zero_length_segments_dropped", "zero-length segments dropped"),
    ("crossing_vertices", "vertices added where lines cross"),
    ("steiner_added", "Steiner points added (in the TIN)"),
    ("steiner_outside_domain", "Steiner points removed with the land"),
    ("vertices", "vertices in the TIN"),
    ("triangles", "triangles in the TIN"),
    ("regions", "regions found by the flood fill"),
    ("triangles_removed_land", "triangles removed as land"),
    ("triangles_removed_outside_boundary", "triangles removed outside the boundary"),
    ("triangles_removed_max_edge", "triangles trimmed by the max-edge rule"),
    ("merge_tolerance", "merge tolerance, m"),
    ("merge_rule", "merge rule"),
    ("method", "refinement method"),
    ("valid", "validated with exact predicates"),
)
_SHOWN_ELSEWHERE = {
    "crs",
    "vertical_datum",
    "z_convention",
    "quality",
    "timings",
    "geodesic",
    "engine_stats",
    "inputs",
    "outputs",
    "notes",
}


def write_report_html(
    tin: SurfaceTin,
    path: str | Path,
    *,
    summary: dict | None = None,
    overwrite: bool = False,
    model: UncertaintyModel | None = None,
) -> Path:
    """Write the quality report of ``tin`` to ``path`` as one self-contained HTML file.

    Parameters
    ----------
    tin : SurfaceTin
        The surface to report on.
    path : str or Path
        The HTML file to write. It is written beside itself under a temporary name and
        renamed into place, so a failure leaves nothing behind.
    summary : dict, optional
        The JSON figures to tabulate (default: ``tin.report``). ``tin-refine build`` passes
        its summary, which adds read/write timings, inputs, outputs and the geodesic extent.
    overwrite : bool
        Replace an existing file (default: False: an existing ``path`` is an
        :class:`~tin_refine.errors.OutputError`, raised before any work is done).
    model : UncertaintyModel, optional
        The uncertainty model of the quick-look maps (default: the build DEM's when the
        summary has one, else S-44 Order 1a and the model fitted on the soundings).

    Returns
    -------
    Path
        ``path``.
    """
    from ..io.atomic import atomic_path

    path = Path(path)
    check_report_output(path, overwrite=overwrite)  # refuse before the drawing, not after
    text = report_html(tin, summary=summary, model=model)
    with atomic_path(path, overwrite=overwrite) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return path


def check_report_output(path: str | Path, inputs: Iterable[Path] = (), overwrite: bool = False):
    """Refuse a report target before a long build: matplotlib missing, ``path`` an input,
    existing without ``overwrite``, or in a missing directory
    (:class:`~tin_refine.errors.OutputError`)."""
    from ..errors import OutputError
    from ..io.atomic import check_output

    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise OutputError(
            f"{path}: the HTML report needs matplotlib (pip install matplotlib)"
        ) from None
    check_output(Path(path), inputs, overwrite)


def report_html(
    tin: SurfaceTin, *, summary: dict | None = None, model: UncertaintyModel | None = None
) -> str:
    """The report of :func:`write_report_html` as a string."""
    summary = dict(tin.report if summary is None else summary)
    aar, angles = _triangle_quality(tin)
    thin = data.thin_triangles(tin, angles) if len(angles) else None
    grid, why_not = data.quicklook_grid(tin, summary, model)
    sections = [
        _section("Survey and TIN", _table(_count_rows(summary))),
        _section("Coordinates and heights", _table(_height_rows(tin, summary))),
        _geodesic_html(summary.get("geodesic")),
        _maps_html(tin, grid, summary, why_not),
        _uncertainty_html(grid),
        _section("Vertices and constraints", _sources_html(tin)),
        _section("Triangle quality", _table(_quality_rows(summary, aar, angles))),
        _section("Triangle shape", _histograms_html(aar, angles, thin)),
        _inputs_html(summary),
        _other_html(summary),
        _internals_html(summary),
    ]
    return _page("tin-refine quality report", [s for s in sections if s])


# --- figures from the arrays ------------------------------------------------------------


def _triangle_quality(tin: SurfaceTin) -> tuple[np.ndarray, np.ndarray]:
    if tin.n_triangles == 0:
        return np.empty(0), np.empty(0)
    return (
        triangle_aar(tin.vertices, tin.triangles),
        triangle_min_angles(tin.vertices, tin.triangles),
    )


def _code_counts(codes: np.ndarray, names: tuple[str, ...]) -> list[tuple[str, int]]:
    counts = np.bincount(np.asarray(codes, dtype=np.int64), minlength=len(names))
    return [(names[k] if k < len(names) else f"code {k}", int(c)) for k, c in enumerate(counts)]


# --- tables --------------------------------------------------------------------------------


def _count_rows(summary: dict) -> list[tuple[str, str, Any]]:
    return [(label, key, summary[key]) for key, label in _COUNTS if key in summary]


def _height_rows(tin: SurfaceTin, summary: dict) -> list[tuple[str, str, Any]]:
    datum = summary.get("vertical_datum", tin.vertical_datum)
    rows: list[tuple[str, str, Any]] = [
        ("working CRS", "crs", summary.get("crs", tin.crs)),
        ("vertical datum", "vertical_datum", datum if datum else "not stated"),
        (
            "sign convention",
            "z_convention",
            summary.get("z_convention", "elevation positive up; depth = -z"),
        ),
    ]
    if tin.n_vertices:
        depth = tin.depth
        z_lo, z_hi = data.plain(float(tin.z.min())), data.plain(float(tin.z.max()))
        rows += [
            ("shoalest depth, m (positive down)", "", data.plain(float(depth.min()))),
            ("deepest depth, m (positive down)", "", data.plain(float(depth.max()))),
            ("elevation range, m (positive up)", "", f"{z_lo:.3f} … {z_hi:.3f}"),
        ]
        lo, hi = tin.vertices.min(axis=0), tin.vertices.max(axis=0)
        rows.append(("extent in the working CRS (x, y), to the metre", "",
                     data.extent_text(lo, hi)))  # fmt: skip
    return rows


def _quality_rows(summary: dict, aar: np.ndarray, angles: np.ndarray) -> list[tuple]:
    rows = [(key.replace("_", " "), key, v) for key, v in (summary.get("quality") or {}).items()]
    if len(aar):
        rows += [
            ("AAR, 5th percentile", "", float(np.percentile(aar, 5))),
            ("AAR, median (0.5 = equilateral)", "", float(np.median(aar))),
            ("smallest angle, 5th percentile, °", "", float(np.percentile(angles, 5))),
            ("smallest angle, median, °", "", float(np.median(angles))),
            ("triangles with an angle under 5°", "", int((angles < 5.0).sum())),
            ("triangles with an angle under 1°", "", int((angles < 1.0).sum())),
        ]
    return rows


def _sources_html(tin: SurfaceTin) -> str:
    sources = [(name, "", n) for name, n in _code_counts(tin.source, VERTEX_SOURCES)]
    kinds = [(name, "", n) for name, n in _code_counts(tin.constraint_kind, LINE_KINDS)]
    return (
        "<div class='pair'><div><h3>Vertices by source</h3>"
        + _table(sources, head=("source", "", "vertices"))
        + "</div><div><h3>Constraint edges by kind</h3>"
        + _table(kinds, head=("kind", "", "TIN edges"))
        + "</div></div>"
    )


def _geodesic_html(geodesic: dict | None) -> str:
    if not geodesic:
        return ""
    labels = {
        "west": "west, ° longitude",
        "east": "east, ° longitude",
        "south": "south, ° latitude",
        "north": "north, ° latitude",
        "area_m2": "area, m²",
        "perimeter_m": "perimeter, m",
    }
    rows: list[tuple[str, str, Any]] = []
    for k, v in geodesic.items():
        if k in ("west", "east", "south", "north") and _is_number(v):
            v = data.degrees_text(v)  # 6 decimals: 0.11 m of latitude
        rows.append((labels.get(k, k.replace("_", " ")), k, v))
    note = (
        "<p>Geographic extent of the soundings to the metre (degrees to 6 decimals, "
        "0.11 m of latitude); geodesic figures on the working CRS's ellipsoid "
        "(GeographicLib).</p>"
    )
    return _section("Geographic extent", note + _table(rows))


def _internals_html(summary: dict) -> str:
    """Timings, engine statistics and the JSON summary, folded away: what a developer
    reads, not what the surface is."""
    parts = [_timings_html(summary.get("timings")), _engine_stats_html(summary.get("engine_stats"))]
    parts.append("<h3>JSON summary</h3>" + _json_html(summary))
    body = "".join(p for p in parts if p)
    return _section(
        "Engine internals and timings",
        "<details><summary>show the timings, the engine's statistics and the JSON "
        f"summary</summary>{body}</details>",
    )


def _timings_html(timings: dict | None) -> str:
    if not timings:
        return ""
    from .report_figures import timings_figure

    flat = {k: float(v) for k, v in timings.items() if _is_number(v)}
    nested = {k: v for k, v in timings.items() if isinstance(v, dict)}
    total = flat.get("total_with_io", flat.get("total"))
    rows = [(stage, stage, _seconds(s, total)) for stage, s in flat.items()]
    parts = [_table(rows, head=("stage", "key", "seconds (share of the total)"))]
    for name, inner in nested.items():
        inner_rows = [(k, k, float(v)) for k, v in inner.items() if _is_number(v)]
        parts.append(f"<h4>{_esc(name)}</h4>" + _table(inner_rows, head=("stage", "key", "s")))
    stages = {k: v for k, v in flat.items() if not k.startswith("total")}
    chart = ""
    if stages or nested:
        chart = _figure_html(timings_figure(stages, nested), "Seconds per stage.")
    return "<h3>Timings</h3>" + "".join(parts) + chart


def _seconds(seconds: float, total: float | None) -> str:
    if total and total > 0:
        return f"{seconds:.4f} ({100.0 * seconds / total:.1f} %)"
    return f"{seconds:.4f}"


def _engine_stats_html(stats: dict | None) -> str:
    if not stats:
        return ""
    rows = [(k.replace("_", " "), k, v) for k, v in stats.items()]
    return "<h3>Engine statistics</h3>" + _table(rows)


def _inputs_html(summary: dict) -> str:
    parts = []
    inputs = summary.get("inputs") or {}
    rows = [("soundings", "", s) for s in inputs.get("soundings", [])]
    for line in inputs.get("lines", []):
        rows.append((line.get("kind", ""), "", f"{line.get('source')} ({line.get('parts')} parts)"))
    if rows:
        parts.append("<h3>Inputs</h3>" + _table(rows, head=("role", "", "layer")))
    outputs = summary.get("outputs") or []
    if outputs:
        parts.append("<h3>Outputs</h3>" + _list(str(o) for o in outputs))
    notes = summary.get("notes") or []
    if notes:
        parts.append("<h3>Notes</h3>" + _list(str(n) for n in notes))
    return _section("Inputs, outputs and notes", "".join(parts)) if parts else ""


def _other_html(summary: dict) -> str:
    """Every other top-level figure, so nothing in the summary goes unshown."""
    shown = {key for key, _ in _COUNTS} | _SHOWN_ELSEWHERE
    rows = [(k.replace("_", " "), k, v) for k, v in summary.items() if k not in shown]
    return _section("Other figures", _table(rows)) if rows else ""


def _json_html(summary: dict) -> str:
    text = json.dumps(summary, indent=2, default=_json_default, allow_nan=True)
    return f"<pre>{_esc(text)}</pre>"


# --- pictures ------------------------------------------------------------------------------


def _maps_html(tin: SurfaceTin, grid: Any, summary: dict, why_not: str) -> str:
    if grid is None:
        return _section("Quick look", f"<p>{_esc(why_not)}</p>")
    from .report_figures import depth_map, flag_map, uncertainty_map

    fig, notes = depth_map(tin, grid, summary)
    depth = _figure_html(
        fig,
        f"Depth (positive down) of the TIN's linear interpolant on a {grid.nx} × {grid.ny} "
        f"grid of {grid.cell:.3g} cells; blank where there is no water triangle. "
        + " ".join(notes),
        alt="depth map",
    )
    uncertainty = _figure_html(
        uncertainty_map(tin, grid, summary),
        "95 % vertical uncertainty of the same grid (the DEM's uncertainty band at this "
        "cell size): the soundings' own, or the S-44 allowance where none is stated, with "
        "the interpolation part; colour scale from the 1st to the 99th percentile.",
        alt="uncertainty map",
    )
    flag = _figure_html(
        flag_map(tin, grid, summary),
        "How each cell's value was obtained (the DEM's flag band at this cell size).",
        alt="flag map",
    )
    return _section("Quick look", depth + uncertainty + flag)


def _uncertainty_html(grid: Any) -> str:
    if grid is None or not grid.assessed.any():
        return ""
    from .report_figures import uncertainty_histogram

    figures = data.uncertainty_figures(grid)
    rows = [
        ("cells with an uncertainty", "", figures["assessed_cells"]),
        ("median, m", "", figures["median"]),
        ("95th percentile, m", "", figures["p95"]),
        ("largest, m", "", figures["max"]),
        ("model", "", grid.describe_uncertainty()),
    ]
    picture = _figure_html(
        uncertainty_histogram(grid),
        "Histogram of the 95 % vertical uncertainty over the quick-look cells that have "
        "one (log count).",
        alt="uncertainty histogram",
    )
    return _section("Uncertainty", _table(rows) + picture)


def _histograms_html(aar: np.ndarray, angles: np.ndarray, thin: Any = None) -> str:
    if len(aar) == 0:
        return "<p>No triangles.</p>"
    from .report_figures import shape_histograms

    caption = (
        "Histograms over all triangles (log count). AAR is 0.5 for an equilateral "
        "triangle; the smallest angle is at most 60°."
    )
    sentence = f"<p class='thin'>{_esc(thin.sentence())}</p>" if thin is not None else ""
    return sentence + _figure_html(shape_histograms(aar, angles), caption, alt="triangle shape")


def _figure_html(fig: Any, caption: str, alt: str | None = None) -> str:
    from .report_figures import png_base64

    data64 = png_base64(fig)
    return (
        f"<figure><img alt='{_esc(alt or caption)}' src='data:image/png;base64,{data64}'>"
        f"<figcaption>{_esc(caption)}</figcaption></figure>"
    )


# --- HTML ------------------------------------------------------------------------------------

_CSS = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 72em; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; border-bottom: 1px solid #ccc; }
h3 { font-size: 1em; margin-bottom: 0.3em; }
table { border-collapse: collapse; margin: 0.5em 0 1em; }
td, th { border: 1px solid #ddd; padding: 0.2em 0.6em; text-align: left; vertical-align: top; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
th { background: #f2f2f2; } code { color: #555; font-size: 0.9em; }
.pair { display: flex; gap: 3em; flex-wrap: wrap; }
img { max-width: 100%; } figcaption { font-size: 0.9em; color: #555; }
pre { background: #f7f7f7; padding: 1em; overflow-x: auto; font-size: 0.85em; }
"""


def _page(title: str, sections: list[str]) -> str:
    from .. import __version__

    return (
        "<!DOCTYPE html>\n<html lang='en'>\n<head>\n<meta charset='utf-8'>\n"
        f"<title>{_esc(title)}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n"
        f"<h1>{_esc(title)}</h1>\n<p>tin-refine {_esc(str(__version__))}. Heights: "
        "elevation positive up in the TIN; depth = −z, positive down, in every figure "
        "labelled depth. Not for navigation unless the survey says otherwise.</p>\n"
        + "\n".join(sections)
        + "\n</body>\n</html>\n"
    )


def _section(title: str, body: str) -> str:
    return f"<section>\n<h2>{_esc(title)}</h2>\n{body}\n</section>"


def _table(rows: Iterable[tuple], head: tuple[str, str, str] = ("figure", "key", "value")) -> str:
    out = [
        f"<table><tr><th>{_esc(head[0])}</th><th>{_esc(head[1])}</th><th>{_esc(head[2])}</th></tr>"
    ]
    for label, key, value in rows:
        cls = " class='num'" if _is_number(value) else ""
        code = f"<code>{_esc(key)}</code>" if key else ""
        out.append(
            f"<tr><td>{_esc(label)}</td><td>{code}</td><td{cls}>{_value_html(value)}</td></tr>"
        )
    out.append("</table>")
    return "".join(out)


def _list(items: Iterable[str]) -> str:
    return "<ul>" + "".join(f"<li>{_esc(i)}</li>" for i in items) + "</ul>"


def _value_html(value: Any) -> str:
    """Numbers formatted for reading; long text (a WKT CRS) folded away."""
    if value is None:
        return "—"
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return f"{int(value):,}"
    if isinstance(value, (float, np.floating)):
        return _esc(_float_text(float(value)))
    if isinstance(value, (list, tuple)):
        return _esc(", ".join(str(v) for v in value))
    if isinstance(value, dict):
        return _esc(json.dumps(value, default=_json_default))
    text = str(value)
    if len(text) > 120:
        first = text.splitlines()[0][:80]
        return f"<details><summary>{_esc(first)} …</summary><pre>{_esc(text)}</pre></details>"
    return _esc(text)


def _float_text(value: float) -> str:
    if not math.isfinite(value):
        return str(value)
    value = data.plain(value)
    if value != 0 and (abs(value) >= 1e7 or abs(value) < 1e-3):
        return f"{value:.4g}"
    if abs(value) >= 1000:
        return f"{value:,.1f}"
    return f"{value:.4f}".rstrip("0").rstrip(".") if "." in f"{value:.4f}" else f"{value}"


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )


def _esc(text: str) -> str:
    return html.escape(str(text), quote=True)


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)
