"""Terrain information accumulated along a planned track: the posterior Cramér–Rao bound
of the vehicle's position as it runs the line (``tin-refine tan --track``).

The vehicle pings every ``sensor.ping_spacing`` metres from the line's start; a step is
one map cell of travel. Between steps its dead-reckoned position error grows as a random
walk, ``Q = q · Δs · I`` with ``q = drift² / 1000 m`` (``drift``: the 1-σ error per axis
after 1 km without fixes); at each step the depths it measured add their information.
The bound follows the recursion of Tichavský, Muravchik & Nehorai (1998) for this linear
motion model, as Meduna & Rock use it for terrain-relative navigation::

    J₀ = I / σ₀²,    Jₖ = (Jₖ₋₁⁻¹ + Q)⁻¹ + Σ  g gᵀ / (σ_s²/n + σ_m²)

summed over the map cells the step's footprints read, each evaluated on the nominal
track. A map cell is one measurement when a footprint first lands in it, averaging the
``n`` footprints of that step in it; later footprints in it count again only after a gap
of more than ``window`` metres of travel (the map error of a cell is one error: the
fore and aft beams of a DVL crossing one cell do not see two).

Each output point carries the cumulative bound ``sqrt(trace(Jₖ⁻¹))``, its worst axis,
the bound of a fix from the last ``window`` metres alone (no prior, no drift: the quantity
of the per-cell map) with its class, and the distance since the last point of the track
whose fix was good (the start, where the vehicle had its surface fix, counts as one).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ...errors import InputError
from . import information as info
from .sensors import Sensor, heading_axes
from .terrain import Terrain


@dataclass(frozen=True)
class TrackOptions:
    """The run of a track: output points every ``spacing`` metres, dead-reckoning
    ``drift`` (m per axis after 1 km, random walk), ``initial_sigma`` (m per axis at the
    start), fixes over ``window`` metres, the ``sensor`` and class ``thresholds``."""

    spacing: float = 100.0
    drift: float = 1.0
    initial_sigma: float = 5.0
    window: float = 100.0
    sensor: Sensor = field(default_factory=Sensor)
    thresholds: info.Thresholds = field(default_factory=info.Thresholds)

    def __post_init__(self) -> None:
        for name in ("spacing", "window", "initial_sigma"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"track {name} must be finite and > 0, got {value!r}")
        if not (math.isfinite(self.drift) and self.drift >= 0):
            raise InputError(f"track drift must be finite and >= 0, got {self.drift!r}")

    @property
    def q(self) -> float:
        """Random-walk variance growth per axis, m² per metre travelled."""
        return self.drift * self.drift / 1000.0


@dataclass(frozen=True)
class TrackResult:
    """One track: ``points`` (output every ``spacing`` metres and at the end) and
    ``steps`` (every map cell of travel, for the profile), each a dict of equal-length
    arrays; ``figures`` for the summary."""

    track: int
    points: dict[str, np.ndarray]
    steps: dict[str, np.ndarray]
    figures: dict


def _point_at(line: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions ``(K, 2)`` and headings ``(K,)`` (degrees clockwise from north) at
    distances ``s`` along ``line``."""
    seg = np.diff(line, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    keep = lengths > 0
    seg, lengths, starts = seg[keep], lengths[keep], line[:-1][keep]
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(lengths) - 1)
    xy = starts[k] + seg[k] * ((s - cum[k]) / lengths[k])[:, None]
    heading = np.mod(np.degrees(np.arctan2(seg[k, 0], seg[k, 1])), 360.0)
    return xy, heading


def _length(line: np.ndarray) -> float:
    seg = np.diff(line, axis=0)
    return float(np.hypot(seg[:, 0], seg[:, 1]).sum())


def _cells(terrain: Terrain, xy: np.ndarray) -> np.ndarray:
    """Flat cell index of each point, -1 off the grid or on nodata."""
    g = terrain.grid
    i = np.floor((xy[:, 0] - g.x0) / g.cell).astype(np.int64)
    j = np.floor((g.y_top - xy[:, 1]) / g.cell).astype(np.int64)
    inside = (i >= 0) & (i < g.nx) & (j >= 0) & (j < g.ny)
    flat = np.where(inside, j * g.nx + i, -1)
    ok = flat >= 0
    ok[ok] = terrain.valid.ravel()[flat[ok]]
    return np.where(ok, flat, -1)


def _reads(cell: np.ndarray, s: np.ndarray, step: np.ndarray, window: float):
    """The measurements among footprints (see the module notes): for each, its cell,
    step and footprint count."""
    order = np.lexsort((s, cell))
    c, d, k = cell[order], s[order], step[order]
    new = np.ones(len(c), dtype=bool)
    new[1:] = (c[1:] != c[:-1]) | (d[1:] - d[:-1] > window)
    read = np.cumsum(new) - 1
    first = np.flatnonzero(new)
    in_first_step = k == k[first][read]
    count = np.bincount(read, weights=in_first_step, minlength=len(first))
    return c[first], k[first], count


def _window_information(
    cell: np.ndarray,
    step: np.ndarray,
    width: int,
    n_steps: int,
    terrain: Terrain,
    sigma: float,
) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """The information of a fix from the last ``width`` steps alone, at every step, and
    the relief of its depths over their noise: each cell hit in those steps counts once,
    with the footprints of the first of its steps there. A cell hit at steps ``h`` adds
    to the fixes ending at ``h … h + width − 1``; the spans of one cell's hits are
    merged, so it adds at most once to each."""
    keys, hits = np.unique(np.column_stack([cell, step]), axis=0, return_counts=True)
    c, h = keys[:, 0], keys[:, 1]
    # a new span starts at a cell's first hit or after a gap of more than width steps
    new = np.ones(len(c), dtype=bool)
    new[1:] = (c[1:] != c[:-1]) | (h[1:] - h[:-1] > width)
    span = np.cumsum(new) - 1
    start = h[new]
    end = np.zeros(len(start), dtype=np.int64)
    np.maximum.at(end, span, h + width)  # one past the last fix a hit reaches
    end = np.minimum(end, n_steps)
    cells = c[new]
    var = sigma * sigma / hits[new] + np.square(terrain.sigma_m.ravel()[cells])
    w = 1.0 / var
    ge, gn = terrain.gradient_east.ravel()[cells], terrain.gradient_north.ravel()[cells]
    depth = terrain.grid.depth.ravel()[cells].astype(np.float64)
    depth -= depth.mean() if len(depth) else 0.0

    def windowed(term: np.ndarray) -> np.ndarray:
        delta = np.bincount(start, weights=term, minlength=n_steps + 1)
        delta -= np.bincount(end, weights=term, minlength=n_steps + 1)
        return np.cumsum(delta)[:n_steps]

    fisher = (windowed(w * ge * ge), windowed(w * ge * gn), windowed(w * gn * gn))
    count = windowed(np.ones(len(cells)))
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = windowed(depth) / count
        spread = np.sqrt(np.maximum(windowed(depth * depth) / count - mean * mean, 0.0))
        noise = np.sqrt(windowed(var) / count)
        ratio = spread / noise
    ratio[count < 0.5] = 0.0  # no depth in the window: no relief
    return fisher, ratio


def _inverse(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[float, float, float]:
    det = a * c - b * b
    return c / det, -b / det, a / det


def track_bound(
    terrain: Terrain, line: np.ndarray, options: TrackOptions, track: int = 0
) -> TrackResult:
    """Run ``options.sensor`` along ``line`` (``(K, 2)`` vertices in the map's CRS) over
    ``terrain`` (see the module notes)."""
    line = np.asarray(line, dtype=np.float64)
    if line.ndim != 2 or line.shape[1] != 2 or len(line) < 2 or not np.isfinite(line).all():
        raise InputError(f"track {track}: needs two or more finite (x, y) vertices")
    length = _length(line)
    if not length > 0:
        raise InputError(f"track {track}: has no length")
    sensor, cell = options.sensor, terrain.grid.cell
    ping_s = np.arange(0.0, length * (1 + 1e-12), sensor.ping_spacing)
    ping_xy, ping_heading = _point_at(line, ping_s)
    forward, starboard = heading_axes(ping_heading)
    beams = sensor.beam_offsets()
    foot = (
        ping_xy[:, None, :]
        + beams[None, :, 0:1] * starboard[:, None, :]
        + beams[None, :, 1:2] * forward[:, None, :]
    ).reshape(-1, 2)
    foot_s = np.repeat(ping_s, len(beams))
    n_steps = math.floor(ping_s[-1] / cell) + 1
    foot_step = np.minimum(np.floor(foot_s / cell + 1e-9).astype(np.int64), n_steps - 1)
    foot_cell = _cells(terrain, foot)
    on_map = foot_cell >= 0
    off_map = np.bincount(foot_step[~on_map], minlength=n_steps)
    c, k, n = _reads(foot_cell[on_map], foot_s[on_map], foot_step[on_map], options.window)
    sigma_m = terrain.sigma_m.ravel()[c]
    ge, gn = terrain.gradient_east.ravel()[c], terrain.gradient_north.ravel()[c]
    w = info.measurement_weight(sensor.sigma, sigma_m, n)
    jee = np.bincount(k, weights=w * ge * ge, minlength=n_steps)
    jen = np.bincount(k, weights=w * ge * gn, minlength=n_steps)
    jnn = np.bincount(k, weights=w * gn * gn, minlength=n_steps)

    # The recursion (one 2 × 2 step per map cell of travel).
    cov = np.empty((n_steps, 3))
    a, b, d = 1.0 / options.initial_sigma**2, 0.0, 1.0 / options.initial_sigma**2
    grow = options.q * cell
    for step in range(n_steps):
        if step:
            pa, pb, pd = _inverse(a, b, d)
            a, b, d = _inverse(pa + grow, pb, pd + grow)
        a, b, d = a + jee[step], b + jen[step], d + jnn[step]
        cov[step] = (a, b, d)
    cumulative = info.bounds(cov[:, 0], cov[:, 1], cov[:, 2])

    # Fixes from the last window of travel alone.
    width = max(1, math.floor(options.window / cell + 0.5))
    fix_terms, relief_ratio = _window_information(
        foot_cell[on_map], foot_step[on_map], width, n_steps, terrain, sensor.sigma
    )
    fix = info.bounds(*fix_terms)
    lo = np.maximum(np.arange(n_steps) + 1 - width, 0)
    fix_class = info.classify(fix.position, options.thresholds, relief_ratio)
    fix_class = np.nan_to_num(fix_class, nan=info.CLASS_NONE).astype(np.int64)
    step_s = np.minimum((np.arange(n_steps) + 1) * cell, ping_s[-1])
    good = fix_class == info.CLASS_GOOD
    last_good = np.maximum.accumulate(np.where(good, step_s, 0.0))
    since_good = step_s - last_good
    off_window = np.concatenate([[0], np.cumsum(off_map)])

    out_s = np.arange(0.0, ping_s[-1], options.spacing)
    if len(out_s) == 0 or ping_s[-1] - out_s[-1] > 1e-9:
        out_s = np.append(out_s, ping_s[-1])
    out_xy, out_heading = _point_at(line, out_s)
    at = np.minimum(np.floor(out_s / cell + 1e-9).astype(np.int64), n_steps - 1)
    depth = _depth_at(terrain, out_xy)
    dead = np.sqrt(2.0 * (options.initial_sigma**2 + options.q * out_s))
    points = {
        "x": out_xy[:, 0],
        "y": out_xy[:, 1],
        "distance_m": out_s,
        "heading_deg": out_heading,
        "depth_m": depth,
        "bound_m": cumulative.position[at],
        "worst_axis_m": cumulative.worst[at],
        "worst_axis_azimuth_deg": cumulative.azimuth[at],
        "fix_bound_m": fix.position[at],
        "class_code": fix_class[at],
        "since_good_fix_m": np.maximum(out_s - last_good[at], 0.0),
        "dead_reckoning_m": dead,
        "footprints_off_map": off_window[at + 1] - off_window[lo[at]],
    }
    step_xy, _ = _point_at(line, step_s)
    steps = {
        "distance_m": step_s,
        "depth_m": _depth_at(terrain, step_xy),
        "bound_m": cumulative.position,
        "fix_bound_m": fix.position,
        "class_code": fix_class,
        "dead_reckoning_m": np.sqrt(2.0 * (options.initial_sigma**2 + options.q * step_s)),
    }
    figures = {
        "track": track,
        "length_m": float(ping_s[-1]),
        "pings": len(ping_s),
        "footprints": len(foot),
        "footprints_off_map": int((~on_map).sum()),
        "measurements": len(c),
        "final_bound_m": float(cumulative.position[-1]),
        "largest_bound_m": float(np.nanmax(cumulative.position)),
        "dead_reckoning_final_m": float(dead[-1]),
        "longest_without_good_fix_m": float(since_good.max()),
        "fraction_with_good_fix": float(good.mean()),
    }
    return TrackResult(track=track, points=points, steps=steps, figures=figures)


def _depth_at(terrain: Terrain, xy: np.ndarray) -> np.ndarray:
    cells = _cells(terrain, xy)
    out = np.full(len(xy), np.nan)
    ok = cells >= 0
    out[ok] = terrain.grid.depth.ravel()[cells[ok]]
    return out
