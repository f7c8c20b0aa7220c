"""The quality report of a :class:`~tin_refine.survey.SurfaceTin`: one self-contained HTML file.

The page holds the build's JSON figures as tables (counts, CRS, datum, sign convention,
quality, geodesic extent, per-stage timings) and three pictures embedded as base64 PNG
data URIs: a quick look of the surface over a depth colour ramp with the constraints and
Steiner points marked, histograms of triangle AAR and smallest angle, and the timings as a
bar chart. No external CSS, script or image: the file can be mailed or archived alone.

matplotlib is imported only when a report is made, and only its object-oriented API with the
Agg canvas is used (never ``pyplot``), so making a report does not change the caller's
matplotlib backend.

Speed on millions of triangles. The quick look is not drawn triangle by triangle: the
surface is sampled at the centre of every picture pixel by the engine's linear
interpolation (:func:`tin_refine.kernels.interpolate`, exact on the TIN, NaN off the water
domain) and shown as an image, so its cost depends on the picture size, not on the mesh.
Triangle edges are drawn only for small meshes (at 2 M triangles they would be a grey
smear), constraint edges and Steiner markers are thinned by a fixed stride past a limit,
and the page says so whenever that happens.

Sign convention: the TIN stores elevation positive up; everything this report draws or
tabulates as *depth* is ``-z``, positive down (the chart convention).
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from ..quality import triangle_aar, triangle_min_angles
from ..survey import LINE_KINDS, VERTEX_SOURCES, SurfaceTin

__all__ = ["check_report_output", "report_html", "write_report_html"]

#: Longest side, in pixels, of the depth image sampled from the TIN for the quick look.
QUICKLOOK_PIXELS = 1000
#: Triangle edges are drawn only when the TIN has at most this many triangles.
MESH_EDGE_LIMIT = 40_000
#: Past this many constraint edges, every k-th edge is drawn (k shown in the caption).
CONSTRAINT_EDGE_LIMIT = 200_000
#: Past this many Steiner points, every k-th is marked (k shown in the caption).
STEINER_MARKER_LIMIT = 50_000

# Colour, line width and line style of each constraint kind in the quick look.
_KIND_STYLE = {
    "breakline": ("#d62728", 0.9, "solid"),
    "contour": ("#ff7f0e", 0.6, "solid"),
    "coastline": ("#000000", 1.0, "solid"),
    "land": ("#5a3a1a", 1.0, "solid"),
    "boundary": ("#1f4e9c", 1.0, "dashed"),
}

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

    Returns
    -------
    Path
        ``path``.
    """
    from ..io.atomic import atomic_path

    path = Path(path)
    check_report_output(path, overwrite=overwrite)  # refuse before the drawing, not after
    text = report_html(tin, summary=summary)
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


def report_html(tin: SurfaceTin, *, summary: dict | None = None) -> str:
    """The report of :func:`write_report_html` as a string."""
    summary = dict(tin.report if summary is None else summary)
    aar, angles = _triangle_quality(tin)
    sections = [
        _section("Survey and TIN", _table(_count_rows(summary))),
        _section("Coordinates and heights", _table(_height_rows(tin, summary))),
        _section("Vertices and constraints", _sources_html(tin)),
        _section("Triangle quality", _table(_quality_rows(summary, aar, angles))),
        _geodesic_html(summary.get("geodesic")),
        _section("Quick look", _quicklook_html(tin, summary)),
        _section("Triangle shape", _histograms_html(aar, angles)),
        _timings_html(summary.get("timings")),
        _engine_stats_html(summary.get("engine_stats")),
        _inputs_html(summary),
        _other_html(summary),
        _section("JSON summary", _json_html(summary)),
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
        rows += [
            ("shoalest depth, m (positive down)", "", float(depth.min())),
            ("deepest depth, m (positive down)", "", float(depth.max())),
            ("elevation range, m (positive up)", "", f"{tin.z.min():.3f} … {tin.z.max():.3f}"),
        ]
        lo, hi = tin.vertices.min(axis=0), tin.vertices.max(axis=0)
        rows.append(("extent in the working CRS (x, y)", "", _extent_text(lo, hi)))
    return rows


def _extent_text(lo: np.ndarray, hi: np.ndarray) -> str:
    return (
        f"{lo[0]:.2f} … {hi[0]:.2f}, {lo[1]:.2f} … {hi[1]:.2f} "
        f"({hi[0] - lo[0]:.1f} × {hi[1] - lo[1]:.1f})"
    )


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
    rows = [(labels.get(k, k.replace("_", " ")), k, v) for k, v in geodesic.items()]
    note = "<p>Geodesic figures on the working CRS's ellipsoid (GeographicLib).</p>"
    return _section("Geodesic extent", note + _table(rows))


def _timings_html(timings: dict | None) -> str:
    if not timings:
        return ""
    flat = {k: float(v) for k, v in timings.items() if _is_number(v)}
    nested = {k: v for k, v in timings.items() if isinstance(v, dict)}
    total = flat.get("total_with_io", flat.get("total"))
    rows = [(stage, stage, _seconds(s, total)) for stage, s in flat.items()]
    parts = [_table(rows, head=("stage", "key", "seconds (share of the total)"))]
    for name, inner in nested.items():
        inner_rows = [(k, k, float(v)) for k, v in inner.items() if _is_number(v)]
        parts.append(f"<h3>{_esc(name)}</h3>" + _table(inner_rows, head=("stage", "key", "s")))
    stages = {k: v for k, v in flat.items() if not k.startswith("total")}
    chart = _figure_html(_timings_figure(stages, nested), "Seconds per stage.")
    return _section("Timings", "".join(parts) + chart)


def _seconds(seconds: float, total: float | None) -> str:
    if total and total > 0:
        return f"{seconds:.4f} ({100.0 * seconds / total:.1f} %)"
    return f"{seconds:.4f}"


def _engine_stats_html(stats: dict | None) -> str:
    if not stats:
        return ""
    rows = [(k.replace("_", " "), k, v) for k, v in stats.items()]
    return _section("Engine statistics", _table(rows))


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
    return f"<details><summary>show</summary><pre>{_esc(text)}</pre></details>"


# --- pictures ------------------------------------------------------------------------------


def _quicklook_html(tin: SurfaceTin, summary: dict) -> str:
    if tin.n_triangles == 0:
        return "<p>The TIN has no triangles: nothing to draw.</p>"
    fig, notes = _quicklook_figure(tin, summary)
    caption = (
        "Depth (positive down) sampled from the TIN at every pixel centre by linear "
        "interpolation; blank where there is no water triangle. " + " ".join(notes)
    )
    return _figure_html(fig, caption)


def _quicklook_figure(tin: SurfaceTin, summary: dict) -> tuple[Any, list[str]]:
    from matplotlib.figure import Figure

    depth, extent = _depth_image(tin)
    km = 1000.0
    fig = Figure(figsize=(9.0, 7.5), dpi=100)
    ax = fig.add_subplot()
    image = ax.imshow(
        depth,
        origin="lower",
        extent=tuple(e / km for e in extent),
        cmap="viridis_r",  # perceptual; shallow light, deep dark
        interpolation="nearest",
    )
    notes = _draw_mesh(ax, tin, km)
    notes += _draw_constraints(ax, tin, km)
    notes += _draw_steiner(ax, tin, km)
    crs = summary.get("crs", tin.crs)
    crs_name = crs if isinstance(crs, str) and len(crs) <= 40 else "working CRS"
    ax.set_xlabel(f"easting, km ({crs_name})")
    ax.set_ylabel("northing, km")
    ax.set_aspect("equal")
    ax.ticklabel_format(useOffset=False, style="plain")
    if ax.get_legend_handles_labels()[0]:
        # "best" tests every drawn vertex against each candidate box: only for small TINs.
        where = "best" if tin.n_triangles <= MESH_EDGE_LIMIT else "upper right"
        ax.legend(loc=where, fontsize=8, framealpha=0.85)
    datum = summary.get("vertical_datum", tin.vertical_datum) or "the vertical datum"
    bar = fig.colorbar(image, ax=ax, shrink=0.85)
    bar.set_label(f"depth below {datum}, m (positive down)")
    bar.ax.invert_yaxis()  # deeper lower down, as on a profile
    fig.tight_layout()
    return fig, notes


def _depth_image(tin: SurfaceTin) -> tuple[np.ndarray, tuple[float, float, float, float]]:
    """Depth at the pixel centres of a grid over the TIN's extent; NaN off the domain."""
    from .. import kernels

    lo, hi = tin.vertices.min(axis=0), tin.vertices.max(axis=0)
    span = np.maximum(hi - lo, 1e-9)
    scale = QUICKLOOK_PIXELS / float(span.max())
    nx, ny = (max(1, round(float(s) * scale)) for s in span)
    cx, cy = span[0] / nx, span[1] / ny
    xs = lo[0] + (np.arange(nx) + 0.5) * cx
    ys = lo[1] + (np.arange(ny) + 0.5) * cy
    gx, gy = np.meshgrid(xs, ys)
    queries = np.column_stack([gx.ravel(), gy.ravel()])
    z, _ = kernels.interpolate(tin.vertices, tin.triangles, tin.z, queries, outside="nan")
    return -z.reshape(ny, nx), (lo[0], hi[0], lo[1], hi[1])


def _draw_mesh(ax: Any, tin: SurfaceTin, km: float) -> list[str]:
    if tin.n_triangles > MESH_EDGE_LIMIT:
        return [f"Triangle edges not drawn ({tin.n_triangles:,} triangles)."]
    tri = tin.triangles
    edges = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    edges = np.unique(np.sort(edges, axis=1), axis=0)
    xy = _polyline(tin.vertices, edges, km)
    ax.plot(xy[:, 0], xy[:, 1], color="white", lw=0.1, alpha=0.3, scalex=False, scaley=False)
    return ["Triangle edges in white."]


def _draw_constraints(ax: Any, tin: SurfaceTin, km: float) -> list[str]:
    n = len(tin.constraint_edges)
    if n == 0:
        return []
    stride = max(1, math.ceil(n / CONSTRAINT_EDGE_LIMIT))
    kinds = np.asarray(tin.constraint_kind)
    for code in np.unique(kinds):
        name = LINE_KINDS[code] if code < len(LINE_KINDS) else f"kind {code}"
        mine = kinds == code
        xy = _polyline(tin.vertices, tin.constraint_edges[mine][::stride], km)
        colour, width, style = _KIND_STYLE.get(name, ("#7f7f7f", 0.8, "solid"))
        label = f"{name} ({int(mine.sum()):,} edges)"
        ax.plot(*xy.T, color=colour, lw=width, ls=style, label=label, scalex=False, scaley=False)
    if stride > 1:
        return [f"One constraint edge in {stride} drawn ({n:,} in all)."]
    return []


def _polyline(vertices: np.ndarray, edges: np.ndarray, km: float) -> np.ndarray:
    """Edges as one NaN-separated polyline: one matplotlib path instead of one per edge
    (a LineCollection of 10^5 edges spends seconds building Path objects)."""
    out = np.full((len(edges), 3, 2), np.nan)
    out[:, :2] = vertices[edges] / km
    return out.reshape(-1, 2)


def _draw_steiner(ax: Any, tin: SurfaceTin, km: float) -> list[str]:
    steiner = tin.vertices[tin.source == VERTEX_SOURCES.index("steiner")]
    n = len(steiner)
    if n == 0:
        return []
    stride = max(1, math.ceil(n / STEINER_MARKER_LIMIT))
    shown = steiner[::stride] / km
    size = 6.0 if n < 2000 else 2.0
    ax.scatter(
        shown[:, 0],
        shown[:, 1],
        s=size,
        c="#e00000",
        marker="o",
        linewidths=0,
        label=f"Steiner points ({n:,})",
        zorder=3,
        rasterized=True,
    )
    return [f"One Steiner point in {stride} marked."] if stride > 1 else []


def _histograms_html(aar: np.ndarray, angles: np.ndarray) -> str:
    if len(aar) == 0:
        return "<p>No triangles.</p>"
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10.0, 3.8), dpi=100)
    left, right = fig.subplots(1, 2)
    _histogram(left, aar, np.linspace(0.0, 0.5, 51), "AAR = inradius / circumradius")
    _histogram(right, angles, np.linspace(0.0, 60.0, 61), "smallest angle of the triangle, °")
    fig.tight_layout()
    caption = (
        "Histograms over all triangles (log count). AAR is 0.5 for an equilateral "
        "triangle; the smallest angle is at most 60°."
    )
    return _figure_html(fig, caption)


def _histogram(ax: Any, values: np.ndarray, bins: np.ndarray, label: str) -> None:
    counts, edges = np.histogram(np.clip(values, bins[0], bins[-1]), bins=bins)
    ax.stairs(counts, edges, fill=True, color="#3b6ea8")
    ax.axvline(float(np.median(values)), color="#d62728", lw=1.0, label="median")
    if counts.max() > 0:
        ax.set_yscale("log")
    ax.set_xlabel(label)
    ax.set_ylabel("triangles")
    ax.legend(fontsize=8)


def _timings_figure(stages: dict[str, float], nested: dict[str, dict]) -> Any:
    from matplotlib.figure import Figure

    groups = [("pipeline", stages)] + [
        (name, {k: float(v) for k, v in inner.items() if _is_number(v)})
        for name, inner in nested.items()
    ]
    groups = [(name, g) for name, g in groups if g]
    fig = Figure(figsize=(10.0, 0.6 + 0.35 * max(len(g) for _, g in groups)), dpi=100)
    for ax, (name, values) in zip(np.atleast_1d(fig.subplots(1, len(groups))), groups):
        names = list(values)[::-1]  # first stage on top
        ax.barh(names, [values[k] for k in names], color="#3b6ea8")
        ax.set_xlabel("seconds")
        ax.set_title(name, fontsize=10)
    fig.tight_layout()
    return fig


def _figure_html(fig: Any, caption: str) -> str:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    data = base64.b64encode(buffer.getvalue()).decode("ascii")
    return (
        f"<figure><img alt='{_esc(caption)}' src='data:image/png;base64,{data}'>"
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
