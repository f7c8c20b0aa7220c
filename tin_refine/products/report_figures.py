"""The pictures of the quality report, drawn with matplotlib's object-oriented API on the
Agg canvas (never ``pyplot``: making a report does not change the caller's backend).

Maps (depth, uncertainty, flag) are the quick-look grid of :mod:`.report_data` shown as
images, so their cost depends on the picture, not on the mesh. Each map has a scale bar
in its lower left corner and its colour bar and legend in a column beside it, never over
the data. Triangle edges are drawn only for small meshes; constraint edges and Steiner
markers are thinned by a fixed stride past a limit, and the caption says so.
"""

from __future__ import annotations

import base64
import io
import math
from typing import Any

import numpy as np

from ..survey import LINE_KINDS, VERTEX_SOURCES, SurfaceTin
from .grid import FLAG_EXTRAPOLATED, FLAG_INTERPOLATED, FLAG_MEASURED, Grid
from .report_data import length_text, metres_per_unit, nice_length

#: Triangle edges are drawn only when the TIN has at most this many triangles.
MESH_EDGE_LIMIT = 40_000
#: Past this many constraint edges, every k-th edge is drawn (k shown in the caption).
CONSTRAINT_EDGE_LIMIT = 200_000
#: Past this many Steiner points, every k-th is marked (k shown in the caption).
STEINER_MARKER_LIMIT = 50_000

# Colour, line width and line style of each constraint kind on the depth map.
_KIND_STYLE = {
    "breakline": ("#d62728", 0.9, "solid"),
    "contour": ("#ff7f0e", 0.6, "solid"),
    "coastline": ("#000000", 1.0, "solid"),
    "land": ("#5a3a1a", 1.0, "solid"),
    "boundary": ("#1f4e9c", 1.0, "dashed"),
}

#: Flag values, their colours and their names on the flag map.
FLAG_CLASSES = (
    (FLAG_MEASURED, "#1a9850", "1 measured-adjacent"),
    (FLAG_INTERPOLATED, "#fee08b", "2 interpolated"),
    (FLAG_EXTRAPOLATED, "#d73027", "3 extrapolated\n(no uncertainty)"),
)

SCALE_BAR_ID = "scale-bar"
KM = 1000.0


def png_base64(fig: Any) -> str:
    """``fig`` as a base64 PNG."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    return base64.b64encode(buffer.getvalue()).decode("ascii")


# --- maps ----------------------------------------------------------------------------------


def _map_axes(fig: Any) -> tuple[Any, Any, Any]:
    """The map, and beside it the colour-bar and legend axes (a column of their own)."""
    grid = fig.add_gridspec(2, 3, width_ratios=(5.0, 0.25, 1.9), height_ratios=(1.0, 1.0),
                            wspace=0.12, hspace=0.15, left=0.08, right=0.98)  # fmt: skip
    ax = fig.add_subplot(grid[:, 0])
    bar = fig.add_subplot(grid[0, 1])
    legend = fig.add_subplot(grid[1, 1:])
    legend.set_axis_off()
    return ax, bar, legend


def _unit(grid: Grid, metres: float | None) -> float:
    """Axes in km for maps of 5 km and more in a metric CRS, else in the CRS's units."""
    xmin, _, xmax, _ = grid.bounds
    return KM if metres == 1.0 and xmax - xmin >= 5 * KM else 1.0


def _image(ax: Any, data: np.ndarray, grid: Grid, unit: float, **style: Any) -> Any:
    xmin, ymin, xmax, ymax = grid.bounds
    extent = (xmin / unit, xmax / unit, ymin / unit, ymax / unit)
    return ax.imshow(data, origin="upper", extent=extent, interpolation="nearest", **style)


def _axes_labels(ax: Any, crs: Any, unit: float, metres: float | None = 1.0) -> None:
    name = crs if isinstance(crs, str) and len(crs) <= 40 else "working CRS"
    what = "km" if unit == KM else ("m" if metres == 1.0 else "CRS units")
    ax.set_xlabel(f"easting, {what} ({name})")
    ax.set_ylabel(f"northing, {what}")
    ax.set_aspect("equal")
    ax.ticklabel_format(useOffset=False, style="plain")


def scale_bar(ax: Any, grid: Grid, unit: float, metres: float | None) -> str:
    """A black-and-white scale bar in the map's lower left corner; returns its label
    ("" with no metric axes, a geographic CRS)."""
    if metres is None:
        return ""
    xmin, ymin, xmax, ymax = grid.bounds
    length = nice_length((xmax - xmin) * metres)  # metres
    x0 = (xmin + 0.05 * (xmax - xmin)) / unit
    y0 = (ymin + 0.05 * (ymax - ymin)) / unit
    x1 = x0 + length / metres / unit
    label = length_text(length)
    (halo,) = ax.plot([x0, x1], [y0, y0], color="white", lw=6, solid_capstyle="butt",
                      scalex=False, scaley=False, zorder=5)  # fmt: skip
    (bar,) = ax.plot([x0, x1], [y0, y0], color="black", lw=3, solid_capstyle="butt",
                     scalex=False, scaley=False, zorder=6)  # fmt: skip
    bar.set_gid(SCALE_BAR_ID)
    halo.set_gid(SCALE_BAR_ID + "-halo")
    text = ax.text((x0 + x1) / 2, y0 + 0.015 * (ymax - ymin) / unit, label, ha="center",
                   va="bottom", fontsize=9, zorder=6,
                   bbox={"facecolor": "white", "alpha": 0.8, "lw": 0, "pad": 1})  # fmt: skip
    text.set_gid(SCALE_BAR_ID + "-label")
    return label


def _side_legend(ax: Any, legend_ax: Any, extra: list[Any] | None = None) -> None:
    handles, labels = ax.get_legend_handles_labels()
    for patch in extra or []:
        handles.append(patch)
        labels.append(patch.get_label())
    if handles:
        legend_ax.legend(handles, labels, loc="upper left", fontsize=8, frameon=False,
                         borderaxespad=0.0)  # fmt: skip


def depth_map(tin: SurfaceTin, grid: Grid, summary: dict) -> tuple[Any, list[str]]:
    """Depth (positive down) with the constraints and Steiner points; notes for the caption."""
    from matplotlib.figure import Figure

    crs = summary.get("crs", tin.crs)
    metres = metres_per_unit(tin.crs)
    unit = _unit(grid, metres)
    fig = Figure(figsize=(10.0, 7.0), dpi=100)
    ax, bar_ax, legend_ax = _map_axes(fig)
    image = _image(ax, grid.depth, grid, unit, cmap="viridis_r")  # shallow light, deep dark
    notes = _draw_mesh(ax, tin, unit)
    notes += _draw_constraints(ax, tin, unit)
    notes += _draw_steiner(ax, tin, unit)
    _axes_labels(ax, crs, unit, metres)
    scale_bar(ax, grid, unit, metres)
    datum = summary.get("vertical_datum", tin.vertical_datum) or "the vertical datum"
    bar = fig.colorbar(image, cax=bar_ax)
    bar.set_label(f"depth below {datum}, m (positive down)")
    bar.ax.invert_yaxis()  # deeper lower down, as on a profile
    _side_legend(ax, legend_ax)
    return fig, notes


def uncertainty_map(tin: SurfaceTin, grid: Grid, summary: dict) -> Any:
    from matplotlib.figure import Figure

    metres = metres_per_unit(tin.crs)
    unit = _unit(grid, metres)
    fig = Figure(figsize=(10.0, 7.0), dpi=100)
    ax, bar_ax, legend_ax = _map_axes(fig)
    data = np.where(grid.assessed, grid.uncertainty, np.nan)
    finite = data[np.isfinite(data)]
    # 1st to 99th percentile: a survey whose uncertainty varies by centimetres shows it.
    low, top = (float(v) for v in np.percentile(finite, [1, 99])) if finite.size else (0, 1)
    image = _image(ax, data, grid, unit, cmap="magma_r", vmin=low, vmax=max(top, low + 1e-6))
    _axes_labels(ax, summary.get("crs", tin.crs), unit, metres)
    scale_bar(ax, grid, unit, metres)
    bar = fig.colorbar(image, cax=bar_ax, extend="both")
    bar.set_label("95 % vertical uncertainty, m")
    legend_ax.text(0.0, 1.0, "blank: nodata or\nextrapolated (flag 3)", va="top", fontsize=8,
                   transform=legend_ax.transAxes)  # fmt: skip
    return fig


def flag_map(tin: SurfaceTin, grid: Grid, summary: dict) -> Any:
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    metres = metres_per_unit(tin.crs)
    unit = _unit(grid, metres)
    fig = Figure(figsize=(10.0, 7.0), dpi=100)
    ax, bar_ax, legend_ax = _map_axes(fig)
    bar_ax.set_axis_off()
    data = np.where(grid.valid, grid.flag, np.nan).astype(np.float32)
    colours = ListedColormap([c for _, c, _ in FLAG_CLASSES])
    _image(ax, data, grid, unit, cmap=colours, vmin=0.5, vmax=len(FLAG_CLASSES) + 0.5)
    _axes_labels(ax, summary.get("crs", tin.crs), unit, metres)
    scale_bar(ax, grid, unit, metres)
    patches = [
        Patch(facecolor=c, edgecolor="#555", label=f"{name}\n({int((grid.flag == v).sum()):,} cells)")
        for v, c, name in FLAG_CLASSES
    ]
    _side_legend(ax, legend_ax, patches)
    return fig


def _draw_mesh(ax: Any, tin: SurfaceTin, unit: float) -> list[str]:
    if tin.n_triangles > MESH_EDGE_LIMIT:
        return [f"Triangle edges not drawn ({tin.n_triangles:,} triangles)."]
    tri = tin.triangles
    edges = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    edges = np.unique(np.sort(edges, axis=1), axis=0)
    xy = _polyline(tin.vertices, edges, unit)
    ax.plot(xy[:, 0], xy[:, 1], color="white", lw=0.1, alpha=0.3, scalex=False, scaley=False)
    return ["Triangle edges in white."]


def _draw_constraints(ax: Any, tin: SurfaceTin, unit: float) -> list[str]:
    n = len(tin.constraint_edges)
    if n == 0:
        return []
    stride = max(1, math.ceil(n / CONSTRAINT_EDGE_LIMIT))
    kinds = np.asarray(tin.constraint_kind)
    for code in np.unique(kinds):
        name = LINE_KINDS[code] if code < len(LINE_KINDS) else f"kind {code}"
        mine = kinds == code
        xy = _polyline(tin.vertices, tin.constraint_edges[mine][::stride], unit)
        colour, width, style = _KIND_STYLE.get(name, ("#7f7f7f", 0.8, "solid"))
        label = f"{name}\n({int(mine.sum()):,} edges)"
        ax.plot(*xy.T, color=colour, lw=width, ls=style, label=label, scalex=False, scaley=False)
    if stride > 1:
        return [f"One constraint edge in {stride} drawn ({n:,} in all)."]
    return []


def _polyline(vertices: np.ndarray, edges: np.ndarray, unit: float) -> np.ndarray:
    """Edges as one NaN-separated polyline: one matplotlib path instead of one per edge
    (a LineCollection of 10^5 edges spends seconds building Path objects)."""
    out = np.full((len(edges), 3, 2), np.nan)
    out[:, :2] = vertices[edges] / unit
    return out.reshape(-1, 2)


def _draw_steiner(ax: Any, tin: SurfaceTin, unit: float) -> list[str]:
    steiner = tin.vertices[tin.source == VERTEX_SOURCES.index("steiner")]
    n = len(steiner)
    if n == 0:
        return []
    stride = max(1, math.ceil(n / STEINER_MARKER_LIMIT))
    shown = steiner[::stride] / unit
    size = 6.0 if n < 2000 else 2.0
    ax.scatter(shown[:, 0], shown[:, 1], s=size, c="#e00000", marker="o", linewidths=0,
               label=f"Steiner points\n({n:,})", zorder=3, rasterized=True)  # fmt: skip
    return [f"One Steiner point in {stride} marked."] if stride > 1 else []


# --- histograms and bars --------------------------------------------------------------------


def uncertainty_histogram(grid: Grid) -> Any:
    from matplotlib.figure import Figure

    total = grid.uncertainty[grid.assessed].astype(np.float64)
    fig = Figure(figsize=(10.0, 3.8), dpi=100)
    ax = fig.add_subplot()
    top = max(float(np.percentile(total, 99.9)), 1e-6)
    bins = np.linspace(0.0, top, 61)
    counts, edges = np.histogram(np.clip(total, 0.0, top), bins=bins)
    ax.stairs(counts, edges, fill=True, color="#3b6ea8", label="total (data and interpolation)")
    if grid.interpolation_uncertainty is not None:
        part = grid.interpolation_uncertainty[grid.assessed].astype(np.float64)
        c2, _ = np.histogram(np.clip(part, 0.0, top), bins=bins)
        ax.stairs(c2, edges, color="#d62728", lw=1.2, label="interpolation part")
    ax.axvline(float(np.median(total)), color="black", lw=1.0, ls="--", label="median of the total")
    if counts.max() > 0:
        ax.set_yscale("log")
    ax.set_xlabel("95 % vertical uncertainty, m (values above the 99.9th percentile in the last bin)")
    ax.set_ylabel("cells")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    fig.tight_layout()
    return fig


def shape_histograms(aar: np.ndarray, angles: np.ndarray) -> Any:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10.0, 3.8), dpi=100)
    left, right = fig.subplots(1, 2)
    _histogram(left, aar, np.linspace(0.0, 0.5, 51), "AAR = inradius / circumradius")
    _histogram(right, angles, np.linspace(0.0, 60.0, 61), "smallest angle of the triangle, °")
    fig.tight_layout()
    return fig


def _histogram(ax: Any, values: np.ndarray, bins: np.ndarray, label: str) -> None:
    counts, edges = np.histogram(np.clip(values, bins[0], bins[-1]), bins=bins)
    ax.stairs(counts, edges, fill=True, color="#3b6ea8")
    ax.axvline(float(np.median(values)), color="#d62728", lw=1.0, label="median")
    if counts.max() > 0:
        ax.set_yscale("log")
    ax.set_xlabel(label)
    ax.set_ylabel("triangles")
    ax.legend(fontsize=8)


def timings_figure(stages: dict[str, float], nested: dict[str, dict]) -> Any:
    from matplotlib.figure import Figure

    groups = [("pipeline", stages)] + [
        (name, {k: float(v) for k, v in inner.items() if isinstance(v, (int, float))})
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
