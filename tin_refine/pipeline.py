"""From a :class:`Survey` to a :class:`SurfaceTin`: the hydrographic rules around the engine.

Stages, each timed and reported:

1. **merge** soundings closer than the merge tolerance by the merge rule (default: the
   shoalest survives, for safety of navigation), and snap line vertices to a sounding
   within the tolerance (the measured depth wins over a digitised line);
2. **engine**: the conforming Delaunay triangulation of soundings and line vertices with
   the lines as constraints (noding of crossing lines happens there);
3. **z**: every vertex gets an elevation: soundings as measured, line vertices from their
   own Z, coastline vertices ``coast_z``, 2-D line vertices from the soundings' surface,
   Steiner points linear along their constraint (or from the surface);
4. **domain**: land removed by flood fill over edges that are not coastline, land or
   boundary constraints; the outside of a survey boundary removed; long triangles on the
   outer hull trimmed when ``max_edge`` is given.

Only numpy and the compiled core are used here, so the QGIS plugin can run the same
pipeline inside QGIS's Python.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from . import api, coast_closure, kernels
from .errors import Cancelled, InputError, SurveyError
from .quality import quality
from .survey import LINE_KINDS, VERTEX_SOURCES, Lines, SurfaceTin, Survey
from .validation import validate

MERGE_RULES = ("shoal", "deep", "mean", "first")
STEINER_Z = ("linear", "surface")

_KIND = {name: code for code, name in enumerate(LINE_KINDS)}
_SOURCE = {name: code for code, name in enumerate(VERTEX_SOURCES)}
# Lines whose edges separate water from land (the flood fill does not cross them).
_BARRIER_KINDS = ("coastline", "land", "boundary")
# Lines that are no constraints: a survey's coverage only decides which soundings it beats.
_NOT_CONSTRAINTS = ("coverage",)
# Which vertex source a line kind gives its vertices.
_SOURCE_OF_KIND = {
    "breakline": "breakline",
    "contour": "breakline",
    "coastline": "coastline",
    "land": "coastline",
    "boundary": "boundary",
}

Progress = Callable[[str, float], None]


@dataclass(frozen=True)
class BuildOptions:
    """Options of :func:`build_tin` (the CLI's flags of the same names)."""

    merge_tolerance: float = 0.01
    merge_rule: str = "shoal"
    coast_z: float = 0.0
    steiner_z: str = "linear"
    max_edge: float | None = None
    method: str = "etcm"
    max_steiner: int | None = None
    check: bool = False  # validate the engine's TIN with exact predicates (slow on millions)

    def __post_init__(self) -> None:
        if not (self.merge_tolerance >= 0 and np.isfinite(self.merge_tolerance)):
            raise InputError(f"merge tolerance must be >= 0, got {self.merge_tolerance}")
        if self.merge_rule not in MERGE_RULES:
            raise InputError(f"merge rule must be one of {MERGE_RULES}, got {self.merge_rule!r}")
        if self.steiner_z not in STEINER_Z:
            raise InputError(f"steiner z must be one of {STEINER_Z}, got {self.steiner_z!r}")
        if self.max_edge is not None and not self.max_edge > 0:
            raise InputError(f"max edge must be > 0, got {self.max_edge}")
        if not np.isfinite(self.coast_z):
            raise InputError(f"coast z must be finite, got {self.coast_z}")


def _in_background(fn: Callable[..., Any], *args: Any) -> Future:
    """``fn(*args)`` on a daemon thread: a build stopped by a signal or an error exits at
    once instead of waiting for it (a ThreadPoolExecutor joins its threads at exit)."""
    future: Future = Future()

    def run() -> None:
        try:
            future.set_result(fn(*args))
        except BaseException as exc:  # noqa: BLE001 - handed to whoever waits for it
            future.set_exception(exc)

    threading.Thread(target=run, name="tin-refine line z", daemon=True).start()
    return future


@dataclass
class _Stage:
    """Times the stages and relays progress and cancellation."""

    progress: Progress | None
    cancel: Callable[[], bool] | None
    timings: dict[str, float]

    def run(self, name: str, fn: Callable[[], Any]) -> Any:
        if self.cancel is not None and self.cancel():
            raise Cancelled(f"cancelled before stage {name}")
        if self.progress is not None:
            self.progress(name, 0.0)
        start = time.perf_counter()
        out = fn()
        self.timings[name] = time.perf_counter() - start
        if self.progress is not None:
            self.progress(name, 1.0)
        return out


@dataclass
class _Soundings:
    xy: np.ndarray
    z: np.ndarray
    n_read: int
    n_merged: int
    source: np.ndarray  # (N,) uint8 vertex source: sounding or hazard
    contributor: np.ndarray  # (N,) int32 index into the build's contributors
    n_hazards_read: int = 0
    n_superseded: int = 0
    superseded_by_input: dict[str, int] | None = None
    coverage_notes: list[str] | None = None
    #: Each kept sounding's stated 95 % uncertainty, NaN where its input states none;
    #: None when no input states one.
    uncertainty: np.ndarray | None = None


@dataclass
class _Constraints:
    """Line vertices (after snapping and merging) and the segments between them."""

    xy: np.ndarray  # (L, 2) new vertices, appended after the soundings
    z: np.ndarray  # (L,) own Z, NaN if none
    source: np.ndarray  # (L,) uint8 vertex source
    segments: np.ndarray  # (M, 2) indices into [soundings, line vertices]
    kind: np.ndarray  # (M,) uint8 line kind
    n_snapped: int
    n_zero_length: int
    contributor: np.ndarray  # (L,) int32 the line input of each new vertex
    segment_contributor: np.ndarray  # (M,) int32 the line input of each segment
    closure: coast_closure.Closure | None = None


def build_tin(
    survey: Survey,
    options: BuildOptions | None = None,
    *,
    progress: Progress | None = None,
    cancel: Callable[[], bool] | None = None,
) -> SurfaceTin:
    """Conforming Delaunay TIN with Z of ``survey``, land removed.

    ``progress(stage, fraction)`` is called at the start and end of each stage;
    ``cancel()`` is polled between stages and during the engine, and raises
    :class:`Cancelled` when true.
    """
    opts = options or BuildOptions()
    timings: dict[str, float] = {}
    stage = _Stage(progress, cancel, timings)
    total_start = time.perf_counter()

    snd = stage.run("merge", lambda: _merge_soundings(survey, opts))
    lines = stage.run("snap", lambda: _collect_lines(survey, snd, opts))
    points = np.concatenate([snd.xy, lines.xy]) if len(lines.xy) else snd.xy
    # Line vertices without Z take it from the soundings' own surface, which does not
    # depend on the conforming TIN: it is built on the second core while the engine runs
    # (both release the GIL), so the "z" timing is what is left of it after the engine.
    line_z = _in_background(_line_vertex_z, snd, lines)
    tin = stage.run("engine", lambda: _triangulate(survey, points, lines, opts, cancel))
    valid = None
    if opts.check:
        valid = stage.run(
            "check",
            lambda: validate(tin, points, lines.segments, raise_on_error=True).is_valid,
        )
    z, source = stage.run("z", lambda: _vertex_z(tin, snd, lines, opts, line_z.result()))
    contributor = _vertex_contributor(tin, snd, lines)
    # The engine keeps its freed blocks for a next call, but here numpy and the writer come
    # next: held, they raised the peak of a 1e6-sounding build from 570 to 706 MB.
    api.release_memory()
    keep, domain, open_ends = stage.run(
        "domain", lambda: _domain(survey, tin, lines, len(snd.z), opts)
    )
    surface = _compact(
        survey, tin, z, source, lines, keep, contributor, _vertex_uncertainty(tin, snd)
    )
    timings["total"] = time.perf_counter() - total_start

    # The surface keeps only vertices of water triangles: the soundings it lost are outside,
    # and so are Steiner points the engine put on a line that lies wholly on land (one on
    # the bundled sample): the count reported is the surface's, as in its vertex layer.
    soundings_kept = int(np.isin(surface.source, [_SOURCE["sounding"], _SOURCE["hazard"]]).sum())
    steiner_kept = int((surface.source == _SOURCE["steiner"]).sum())
    if soundings_kept == 0 and len(snd.z):
        raise SurveyError(
            f"{_removed_by(survey, opts, domain)}: the domain keeps no sounding: all "
            f"{_soundings(snd)} are outside it (no TIN is made of the boundary alone)"
        )
    n_hazards = int((surface.source == _SOURCE["hazard"]).sum())
    report = {
        "soundings_read": snd.n_read,
        "soundings_merged": snd.n_merged,
        "hazards_read": snd.n_hazards_read,
        "hazards": n_hazards,
        "soundings_superseded": snd.n_superseded,
        "superseded_by_input": dict(snd.superseded_by_input or {}),
        "contributors": list(surface.contributors),
        "coastline_ends_closed": 0 if lines.closure is None else len(lines.closure.closed),
        "coastline_open_ends": open_ends,
        "soundings_outside_domain": len(snd.z) - soundings_kept,
        "merge_tolerance": opts.merge_tolerance,
        "merge_rule": opts.merge_rule,
        "line_vertices_snapped": lines.n_snapped,
        "zero_length_segments_dropped": lines.n_zero_length,
        "constraint_segments": len(lines.segments),
        "steiner_added": steiner_kept,
        "steiner_outside_domain": int(tin.n_steiner) - steiner_kept,
        "crossing_vertices": int(tin.n_crossing_vertices),
        "vertices": surface.n_vertices,
        "triangles": surface.n_triangles,
        **domain,
        "method": opts.method,
        "valid": valid,
        "crs": survey.crs,
        "vertical_datum": survey.vertical_datum,
        "z_convention": "elevation positive up; depth = -z",
        "engine_stats": tin.stats,
        "timings": {**timings, "engine_stages": tin.timings},
        "quality": quality(surface),
        "notes": list(survey.notes),
    }
    report["notes"] += list(snd.coverage_notes or [])
    if snd.n_superseded:
        listed = ", ".join(f"{n} of {src}" for src, n in report["superseded_by_input"].items())
        report["notes"].append(
            f"{snd.n_superseded} soundings superseded by a higher-priority survey's coverage "
            f"({listed})"
        )
    if report["coastline_ends_closed"]:
        report["notes"].append(
            f"{report['coastline_ends_closed']} open coastline ends near the data's extent "
            f"({lines.closure.extent}) closed along it"
        )
    if open_ends:
        report["warnings"] = [_open_ends_warning(open_ends, survey.crs)]
        report["notes"].append(report["warnings"][0])
    if report["soundings_outside_domain"]:
        report["notes"].append(_domain_note(survey, opts, report, _soundings(snd)))
    return replace(surface, report=report)


def _open_ends_warning(open_ends: list[dict[str, float]], crs: str | None) -> str:
    """One line for every coastline end left open well inside the data."""
    first = open_ends[0]
    others = f" and {len(open_ends) - 1} more" if len(open_ends) > 1 else ""
    area = sum(e["ambiguous_area"] for e in open_ends)
    return (
        f"coastline open well inside the data at ({first['x']:.2f}, {first['y']:.2f})"
        f"{others} ({crs or 'working CRS'}; {first['distance_to_extent']:.1f} m from the "
        f"extent): land and water meet around it, so {area:.0f} m² around it is taken as "
        "water (close the coastline, or give land polygons or a boundary)"
    )


# --- stage 1: soundings and lines ---------------------------------------------------------


def contributors_of(survey: Survey) -> tuple[str, ...]:
    """The names of the build's inputs, as ``SurfaceTin.contributors`` lists them: every
    sounding input (its ``contributor`` or ``source``), then every line input, each once."""
    names = [p.contributor or p.source for p in survey.soundings]
    names += [ln.source for ln in survey.lines if ln.kind not in _NOT_CONSTRAINTS]
    return tuple(dict.fromkeys(names))


def _merge_soundings(survey: Survey, opts: BuildOptions) -> _Soundings:
    if not survey.soundings or survey.n_soundings == 0:
        raise SurveyError("no soundings: the survey needs at least three soundings")
    names = contributors_of(survey)
    inputs = survey.soundings
    counts = [len(p) for p in inputs]
    xy = np.concatenate([np.asarray(p.xy, dtype=np.float64) for p in inputs])
    z = np.concatenate([np.asarray(p.z, dtype=np.float64) for p in inputs])
    owner = np.repeat(np.arange(len(inputs)), counts)
    hazard = np.repeat([p.hazard for p in inputs], counts).astype(bool)
    u = _stated_uncertainty(survey)
    n_read = len(z)
    superseded, by_input, coverage_notes = _superseded(survey, xy, owner, hazard)
    if superseded.any():
        keep = ~superseded
        xy, z, owner, hazard = xy[keep], z[keep], owner[keep], hazard[keep]
        u = None if u is None else u[keep]
    n = len(z)
    # Only soundings with another within the tolerance can merge (kernels.crowded): the
    # leader clustering runs on those alone, which for survey data is a handful.
    order = np.flatnonzero(kernels.crowded(xy, opts.merge_tolerance))
    # Leaders are created in this order, so the first of a cluster in it survives: hazards
    # first (shoalest first), so that a hazard is never merged away, then by the rule.
    if opts.merge_rule == "shoal":
        order = order[np.argsort(-z[order], kind="stable")]
    elif opts.merge_rule == "deep":
        order = order[np.argsort(z[order], kind="stable")]
    if hazard[order].any():
        by_depth = order[np.argsort(-z[order], kind="stable")]
        order = np.concatenate([by_depth[hazard[by_depth]], order[~hazard[order]]])
    leader_sorted = kernels.merge_close(np.ascontiguousarray(xy[order]), opts.merge_tolerance)
    cluster_of = np.arange(n)
    cluster_of[order] = order[leader_sorted]  # leader of each point, as an original index
    leaders = np.flatnonzero(cluster_of == np.arange(n))  # kept, in input order
    kept_z = z[leaders]
    slot = np.searchsorted(leaders, cluster_of)
    kept_u = None if u is None else u[leaders]
    if opts.merge_rule == "mean":
        sums = np.bincount(slot, weights=z, minlength=len(leaders))
        members = np.bincount(slot, minlength=len(leaders))
        kept_z = sums / members
        if u is not None:  # a mean of soundings is as uncertain as the worst stated one
            worst = np.full(len(leaders), -np.inf)
            np.maximum.at(worst, slot, np.where(np.isfinite(u), u, -np.inf))
            kept_u = np.where(np.isfinite(worst), worst, np.nan)
    elif hazard.any():
        # With hazards leading, the rule's value is the cluster's extreme (or its first).
        if opts.merge_rule == "shoal":
            np.maximum.at(kept_z, slot, z)
        elif opts.merge_rule == "deep":
            np.minimum.at(kept_z, slot, z)
        else:  # first: the member earliest in input order
            first = np.full(len(leaders), n, dtype=np.int64)
            np.minimum.at(first, slot, np.arange(n))
            kept_z = z[first]
            kept_u = None if u is None else u[first]
    source = np.full(len(leaders), _SOURCE["sounding"], np.uint8)
    if hazard.any():
        # A merge never makes a hazard deeper: its cluster keeps at least its least depth.
        kept_hazard = hazard[leaders]
        kept_z = np.where(kept_hazard, np.maximum(kept_z, z[leaders]), kept_z)
        source[kept_hazard] = _SOURCE["hazard"]
    index_of = {name: k for k, name in enumerate(names)}
    contributor_of_input = np.array(
        [index_of[p.contributor or p.source] for p in inputs], dtype=np.int32
    )
    return _Soundings(
        xy[leaders],
        kept_z,
        n_read,
        n - len(leaders),
        source,
        contributor_of_input[owner[leaders]],
        int(hazard.sum()),
        int(superseded.sum()),
        by_input,
        coverage_notes,
        kept_u,
    )


def _superseded(
    survey: Survey, xy: np.ndarray, owner: np.ndarray, hazard: np.ndarray
) -> tuple[np.ndarray, dict[str, int], list[str]]:
    """Which soundings a higher-priority survey's coverage supersedes, how many of each
    input, and notes on coverages taken as the soundings' hull.

    Within the coverage of the surveys of priority P (their ``coverage`` rings, else the
    convex hull of their soundings), every sounding of a lower priority is dropped, as a
    chart compilation takes the better survey where it has one. Hazards are never dropped:
    a charted danger stays until a survey that covers it is given as hazard-free by its
    own hazards input.
    """
    inputs = survey.soundings
    dropped = np.zeros(len(xy), dtype=bool)
    priorities = sorted({p.priority for p in inputs if not p.hazard})
    if len(priorities) < 2:
        return dropped, {}, []
    priority = np.array([p.priority for p in inputs])[owner]
    notes = []
    for level in priorities[1:]:
        lower = ~dropped & ~hazard & (priority < level)
        if not lower.any():
            continue
        rings = [ln for ln in survey.lines_of("coverage") if ln.priority == level]
        if not rings:
            mine = ~hazard & (priority == level)
            hull = coast_closure.convex_hull(xy[mine])
            if len(hull) < 3:
                continue
            ring = np.vstack([hull, hull[:1]])
            rings = [
                Lines(ring, np.full(len(ring), np.nan), np.array([0, len(ring)]),
                      np.zeros(1, np.int64), "coverage", f"priority {level}")
            ]  # fmt: skip
            sources = ", ".join(p.source for p in inputs if p.priority == level and not p.hazard)
            notes.append(
                f"coverage of priority {level} ({sources}): the convex hull of its soundings "
                "(give --coverage FILE@PRIORITY for its real limit)"
            )
        candidates = np.flatnonzero(lower)
        dropped[candidates[_inside_any(xy[candidates], rings)]] = True
    by_input: dict[str, int] = {}
    for k in np.unique(owner[dropped]):
        by_input[inputs[int(k)].source] = int((owner[dropped] == k).sum())
    return dropped, by_input, notes


def _stated_uncertainty(survey: Survey) -> np.ndarray | None:
    """Every sounding's stated uncertainty (NaN where its layer states none), or None."""
    if all(p.uncertainty is None for p in survey.soundings):
        return None
    return np.concatenate([
        np.full(len(p.z), np.nan) if p.uncertainty is None
        else np.asarray(p.uncertainty, dtype=np.float64)
        for p in survey.soundings
    ])  # fmt: skip


def _collect_lines(survey: Survey, snd: _Soundings, opts: BuildOptions) -> _Constraints:
    layers = [
        line for line in survey.lines if line.n_parts > 0 and line.kind not in _NOT_CONSTRAINTS
    ]
    n_snd = len(snd.z)
    if not layers:
        empty = np.empty((0, 2))
        return _Constraints(
            empty,
            np.empty(0),
            np.empty(0, np.uint8),
            np.empty((0, 2), np.int64),
            np.empty(0, np.uint8),
            0,
            0,
            np.empty(0, np.int32),
            np.empty(0, np.int32),
        )
    names = {name: k for k, name in enumerate(contributors_of(survey))}
    layer_contributor = np.array([names[ln.source] for ln in layers], dtype=np.int32)
    xy = np.concatenate([np.asarray(ln.xy, dtype=np.float64) for ln in layers])
    z = np.concatenate([np.asarray(ln.z, dtype=np.float64) for ln in layers])
    kind = np.concatenate([np.full(len(ln.xy), _KIND[ln.kind], np.uint8) for ln in layers])
    vertex_layer = np.repeat(np.arange(len(layers)), [len(ln.xy) for ln in layers])
    tol = opts.merge_tolerance

    # A line vertex within the tolerance of a sounding becomes that sounding.
    snapped = kernels.nearest_within(snd.xy, np.ascontiguousarray(xy), tol)
    free = np.flatnonzero(snapped < 0)
    # Free line vertices within the tolerance of each other become one (shared ends of
    # lines digitised separately); the first in input order is kept.
    leader_free = free[kernels.merge_close(np.ascontiguousarray(xy[free]), tol)]
    index = np.empty(len(xy), dtype=np.int64)
    index[snapped >= 0] = snapped[snapped >= 0]
    kept = np.flatnonzero(leader_free == free)
    new_index = np.full(len(xy), -1, dtype=np.int64)
    new_index[free[kept]] = n_snd + np.arange(len(kept))
    index[free] = new_index[leader_free]

    # A kept vertex takes the first own Z of its cluster; a coastline vertex without
    # one gets coast_z; the rest (2-D lines) stay NaN for the surface.
    kept_xy = xy[free[kept]]
    kept_z = np.full(len(kept), np.nan)
    kept_source = np.full(len(kept), _SOURCE["breakline"], np.uint8)
    slot = index[free] - n_snd
    members = free[np.argsort(slot, kind="stable")]
    member_slot = index[members] - n_snd
    has_z = ~np.isnan(z[members])
    first_z = np.unique(member_slot[has_z], return_index=True)
    kept_z[first_z[0]] = z[members[has_z][first_z[1]]]
    kept_contributor = layer_contributor[vertex_layer[free[kept]]]
    coast = np.isin(kind[members], [_KIND["coastline"], _KIND["land"]])
    coast_slots = np.unique(member_slot[coast])
    still_nan = coast_slots[np.isnan(kept_z[coast_slots])]
    kept_z[still_nan] = opts.coast_z
    # Source: coastline beats boundary beats breakline for a vertex shared by lines.
    for name in ("breakline", "boundary", "coastline"):
        kinds = [_KIND[k] for k, src in _SOURCE_OF_KIND.items() if src == name]
        kept_source[np.unique(member_slot[np.isin(kind[members], kinds)])] = _SOURCE[name]

    segments, seg_kind, seg_layer = [], [], []
    offset = 0
    for k, ln in enumerate(layers):
        parts = np.asarray(ln.parts, dtype=np.int64)
        idx = index[offset : offset + len(ln.xy)]
        starts = np.arange(parts[0], parts[-1] - 1)
        # Consecutive vertices of one part form a segment; the last vertex of a part does
        # not link to the next part's first.
        is_last = np.zeros(len(ln.xy), dtype=bool)
        is_last[parts[1:] - 1] = True
        starts = starts[~is_last[starts]]
        segments.append(np.stack([idx[starts], idx[starts + 1]], axis=1))
        seg_kind.append(np.full(len(starts), _KIND[ln.kind], np.uint8))
        seg_layer.append(np.full(len(starts), layer_contributor[k], np.int32))
        offset += len(ln.xy)
    segs = np.concatenate(segments)
    kinds = np.concatenate(seg_kind)
    seg_contributor = np.concatenate(seg_layer)
    nonzero = segs[:, 0] != segs[:, 1]
    out = _Constraints(
        kept_xy,
        kept_z,
        kept_source,
        np.ascontiguousarray(segs[nonzero]),
        kinds[nonzero],
        int((snapped >= 0).sum()),
        int((~nonzero).sum()),
        kept_contributor,
        seg_contributor[nonzero],
    )
    return _close_coastlines(snd, out, opts)


def _close_coastlines(snd: _Soundings, lines: _Constraints, opts: BuildOptions) -> _Constraints:
    """Open coastline ends near the extent joined to it (:mod:`tin_refine.coast_closure`),
    as coastline segments whose new far vertex has the coast's Z."""
    kinds = lines.kind
    coast = kinds == _KIND["coastline"]
    if not coast.any():
        return lines
    barrier = np.isin(kinds, [_KIND[k] for k in _BARRIER_KINDS])
    xy = np.concatenate([snd.xy, lines.xy])
    closure = coast_closure.close_open_ends(
        xy,
        len(snd.z),
        lines.segments,
        coast,
        barrier,
        kinds == _KIND["boundary"],
        opts.merge_tolerance,
    )
    lines.closure = closure
    if len(closure.xy) == 0:
        return lines
    n_new = len(closure.xy)
    # The closing segment belongs to the coastline it continues.
    end_segment = np.full(len(xy), -1, dtype=np.int64)
    coast_ids = np.flatnonzero(coast)
    end_segment[lines.segments[coast_ids, 0]] = coast_ids
    end_segment[lines.segments[coast_ids, 1]] = coast_ids
    contributor = lines.segment_contributor[end_segment[closure.closed]]
    return replace(
        lines,
        xy=np.concatenate([lines.xy, closure.xy]),
        z=np.concatenate([lines.z, np.full(n_new, opts.coast_z)]),
        source=np.concatenate([lines.source, np.full(n_new, _SOURCE["coastline"], np.uint8)]),
        segments=np.concatenate([lines.segments, closure.segments]),
        kind=np.concatenate([kinds, np.full(n_new, _KIND["coastline"], np.uint8)]),
        contributor=np.concatenate([lines.contributor, contributor]),
        segment_contributor=np.concatenate([lines.segment_contributor, contributor]),
    )


# --- stage 2: the engine --------------------------------------------------------------------


def _triangulate(
    survey: Survey,
    points: np.ndarray,
    lines: _Constraints,
    opts: BuildOptions,
    cancel: Callable[[], bool] | None,
):
    try:
        return api.conforming_delaunay(
            points,
            lines.segments,
            method=opts.method,
            max_steiner=opts.max_steiner,
            cancel=cancel,
        )
    except InputError as exc:
        names = ", ".join(p.source for p in survey.soundings)
        raise SurveyError(f"{names}: {exc}") from None


# --- stage 3: z -----------------------------------------------------------------------------


def _surface(xy: np.ndarray, z: np.ndarray, queries: np.ndarray) -> np.ndarray:
    """Linear interpolation on the Delaunay TIN of (xy, z); outside its hull, the value
    at the nearest point of the hull."""
    if len(queries) == 0:
        return np.empty(0)
    return kernels.surface_values(xy, z, queries)


def _line_vertex_z(snd: _Soundings, lines: _Constraints) -> np.ndarray:
    """Z of the line vertices: their own, else (NaN: a 2-D line) the soundings' surface."""
    z = np.array(lines.z, dtype=np.float64)
    missing = np.flatnonzero(np.isnan(z))
    z[missing] = _surface(snd.xy, snd.z, lines.xy[missing])
    return z


def _vertex_z(
    tin: Any, snd: _Soundings, lines: _Constraints, opts: BuildOptions, line_z: np.ndarray
):
    """Z and source of every vertex of ``tin``; ``line_z`` is :func:`_line_vertex_z`."""
    n_snd = len(snd.z)
    n_input = tin.n_input
    z = np.empty(tin.n_vertices)
    z[:n_snd] = snd.z
    z[n_snd:n_input] = line_z
    source = np.empty(tin.n_vertices, dtype=np.uint8)
    source[:n_snd] = snd.source
    source[n_snd:n_input] = lines.source
    source[n_input:] = _SOURCE["steiner"]

    added = np.arange(n_input, tin.n_vertices)
    if opts.steiner_z == "surface":
        z[added] = _surface(tin.vertices[:n_input], z[:n_input], tin.vertices[added])
    elif len(added):
        seg = lines.segments[tin.added_vertex_segment]
        a, b = seg[:, 0], seg[:, 1]
        pa, pb = tin.vertices[a], tin.vertices[b]
        d = pb - pa
        t = ((tin.vertices[added] - pa) * d).sum(axis=1) / (d * d).sum(axis=1)
        t = np.clip(t, 0.0, 1.0)
        za, zb = z[a], z[b]
        # Written so that equal end heights (a depth contour) give exactly that height.
        z[added] = np.where(za == zb, za, za + t * (zb - za))
    return z, source


def _vertex_contributor(tin: Any, snd: _Soundings, lines: _Constraints) -> np.ndarray:
    """The input each vertex came from: the sounding input that won its cluster, the line
    of a line vertex, the constraint segment a Steiner or crossing point was added on."""
    n_snd = len(snd.z)
    out = np.empty(tin.n_vertices, dtype=np.int32)
    out[:n_snd] = snd.contributor
    out[n_snd : tin.n_input] = lines.contributor
    if tin.n_vertices > tin.n_input:
        out[tin.n_input :] = lines.segment_contributor[tin.added_vertex_segment]
    return out


# --- stage 4: domain ------------------------------------------------------------------------


# Why a triangle is not in the domain (0: it is), in the order a sounding on the border
# of two removed triangles is counted: land first.
_KEPT, _LAND, _OUTSIDE, _MAX_EDGE = 0, 1, 2, 3
_DROPPED_KEYS = {
    _LAND: "soundings_removed_land",
    _OUTSIDE: "soundings_removed_outside_boundary",
    _MAX_EDGE: "soundings_removed_max_edge",
}


def _domain(survey: Survey, tin: Any, lines: _Constraints, n_snd: int, opts: BuildOptions):
    """Which triangles are water (kept), and the counts for the report."""
    triangles = tin.triangles
    n_tri = len(triangles)
    reason = np.zeros(n_tri, dtype=np.uint8)
    counts: dict[str, int] = {}
    edge_kind = lines.kind[tin.constraint_edge_segment]
    barrier = np.isin(edge_kind, [_KIND[k] for k in _BARRIER_KINDS])
    land_layers = survey.lines_of("land")
    coast_layers = survey.lines_of("coastline")
    boundary_layers = survey.lines_of("boundary")
    open_ends: list[dict[str, float]] = []
    if (land_layers or coast_layers or boundary_layers) and n_tri:
        regions = kernels.triangle_regions(triangles, tin.constraint_edges[barrier])
        n_regions = int(regions.max()) + 1
        rep = _region_representatives(tin.vertices, triangles, regions, n_regions)
        land = np.zeros(n_regions, dtype=bool)
        if land_layers:
            land |= _inside_any(rep, land_layers)
        if coast_layers:
            barrier_vertex = np.zeros(tin.n_vertices, dtype=bool)
            barrier_vertex[tin.constraint_edges[barrier].ravel()] = True
            holds = (triangles < n_snd) & ~barrier_vertex[triangles]
            wet = np.zeros(n_regions, dtype=bool)
            wet[regions[holds.any(axis=1)]] = True
            land |= ~wet
        outside = np.zeros(n_regions, dtype=bool)
        if boundary_layers:
            outside = ~_inside_any(rep, boundary_layers)
        reason[land[regions]] = _LAND
        reason[(outside & ~land)[regions]] = _OUTSIDE
        if lines.closure is not None and len(lines.closure.open_ends):
            open_ends = _open_end_regions(tin, regions, reason, lines.closure)
        counts["regions"] = n_regions
        counts["triangles_removed_land"] = int((reason == _LAND).sum())
        counts["triangles_removed_outside_boundary"] = int((reason == _OUTSIDE).sum())
    keep = reason == _KEPT
    if opts.max_edge is not None and n_tri:
        trimmed = _trim_long_hull_triangles(tin, keep, opts.max_edge)
        reason[keep & ~trimmed] = _MAX_EDGE
        counts["triangles_removed_max_edge"] = int((keep & ~trimmed).sum())
        keep = trimmed
    counts.update(_dropped_soundings(triangles, reason, n_snd, tin.n_vertices))
    if n_tri and not keep.any():
        raise SurveyError(
            f"{_removed_by(survey, opts, counts)}: no water left: every triangle was "
            "removed as land or outside"
        )
    return keep, counts, open_ends


def _open_end_regions(tin: Any, regions: np.ndarray, reason: np.ndarray, closure) -> list:
    """Each coastline end left open: where it is, how far inside the extent, and the area
    of the region around it kept as water (where land and water could not be told apart)."""
    p = tin.vertices[tin.triangles]
    area = 0.5 * np.abs(
        (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
        - (p[:, 1, 1] - p[:, 0, 1]) * (p[:, 2, 0] - p[:, 0, 0])
    )
    region_area = np.bincount(regions[reason == _KEPT], weights=area[reason == _KEPT],
                              minlength=int(regions.max()) + 1)  # fmt: skip
    # Input vertex ids are mesh output rows (the engine keeps input rows first).
    out = []
    for vertex, distance in zip(closure.open_ends, closure.open_distance):
        touching = np.flatnonzero((tin.triangles == vertex).any(axis=1))
        kept_regions = np.unique(regions[touching][reason[touching] == _KEPT])
        x, y = tin.vertices[vertex]
        out.append(
            {
                "x": float(x),
                "y": float(y),
                "distance_to_extent": float(distance),
                "ambiguous_area": float(region_area[kept_regions].sum()),
            }
        )
    return out


def _dropped_soundings(
    triangles: np.ndarray, reason: np.ndarray, n_snd: int, n_vertices: int
) -> dict[str, int]:
    """Soundings no kept triangle uses, by the reason their triangles were removed."""
    out = dict.fromkeys(_DROPPED_KEYS.values(), 0)
    if not reason.any():
        return out
    counted = np.zeros(n_snd, dtype=bool)
    used = np.zeros(n_vertices, dtype=bool)
    for code in (_KEPT, *_DROPPED_KEYS):
        used[:] = False
        used[triangles[reason == code].ravel()] = True
        if code != _KEPT:
            out[_DROPPED_KEYS[code]] = int((used[:n_snd] & ~counted).sum())
        counted |= used[:n_snd]
    return out


def _removed_by(survey: Survey, opts: BuildOptions, counts: dict[str, int]) -> str:
    """The inputs that removed the most soundings (or triangles), as messages name them."""
    by_kind = {
        _LAND: ", ".join(ln.source for ln in survey.lines_of("land", "coastline")),
        _OUTSIDE: ", ".join(ln.source for ln in survey.lines_of("boundary")),
        _MAX_EDGE: f"max edge {opts.max_edge:g}" if opts.max_edge is not None else "",
    }
    triangle_keys = {
        _LAND: "triangles_removed_land",
        _OUTSIDE: "triangles_removed_outside_boundary",
        _MAX_EDGE: "triangles_removed_max_edge",
    }
    ranked = sorted(
        by_kind,
        key=lambda k: (counts.get(_DROPPED_KEYS[k], 0), counts.get(triangle_keys[k], 0)),
        reverse=True,
    )
    return next((by_kind[k] for k in ranked if by_kind[k]), "the domain")


def _soundings(snd: _Soundings) -> str:
    """What the domain chose from: "7152 soundings (of 7164 read, 12 merged)"."""
    merged = f" (of {snd.n_read} read, {snd.n_merged} merged)" if snd.n_merged else ""
    return f"{len(snd.z)} soundings{merged}"


def _domain_note(survey: Survey, opts: BuildOptions, report: dict[str, Any], of: str) -> str:
    """One line: how many soundings the domain left out, and by which input."""
    causes = [
        (_LAND, "on land", ", ".join(ln.source for ln in survey.lines_of("land", "coastline"))),
        (_OUTSIDE, "outside the boundary",
         ", ".join(ln.source for ln in survey.lines_of("boundary"))),
        (_MAX_EDGE, "trimmed with long hull triangles",
         f"max edge {opts.max_edge:g}" if opts.max_edge is not None else ""),
    ]  # fmt: skip
    parts = [
        f"{report[_DROPPED_KEYS[code]]} {what} ({source})"
        for code, what, source in causes
        if report.get(_DROPPED_KEYS[code])
    ]
    n = report["soundings_outside_domain"]
    return f"{n} of {of} are outside the domain and not in the TIN" + (
        ": " + ", ".join(parts) if parts else ""
    )


def _region_representatives(vertices, triangles, regions, n_regions) -> np.ndarray:
    """One point strictly inside each region: the centroid of its largest triangle, which
    keeps the point far from the region's (barrier) edges."""
    p = vertices[triangles]
    area = np.abs(
        (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
        - (p[:, 1, 1] - p[:, 0, 1]) * (p[:, 2, 0] - p[:, 0, 0])
    )
    order = np.lexsort((-area, regions))
    first = order[np.searchsorted(regions[order], np.arange(n_regions))]
    return p[first].mean(axis=1)


def _inside_any(points: np.ndarray, layers: list[Lines]) -> np.ndarray:
    """Even-odd inside test of each point against the polygons (one per feature) of the
    ring layers; True when inside any polygon."""
    inside = np.zeros(len(points), dtype=bool)
    for ln in layers:
        parts = np.asarray(ln.parts)
        xy = np.asarray(ln.xy, dtype=np.float64)
        is_last = np.zeros(len(xy), dtype=bool)
        is_last[parts[1:] - 1] = True
        starts = np.flatnonzero(~is_last)
        part_of = np.searchsorted(parts, starts, side="right") - 1
        feature = np.asarray(ln.fid)[part_of]
        # Edges grouped by feature; each polygon is tested only against the points in its
        # bounding box (a chart has hundreds of small land polygons).
        by_feature = np.argsort(feature, kind="stable")
        starts, feature = starts[by_feature], feature[by_feature]
        bounds = np.flatnonzero(np.r_[True, feature[1:] != feature[:-1], True])
        for lo, hi in zip(bounds[:-1], bounds[1:]):
            a, b = xy[starts[lo:hi]], xy[starts[lo:hi] + 1]
            ring = np.concatenate([a, b])
            (x0, y0), (x1, y1) = ring.min(axis=0), ring.max(axis=0)
            cand = np.flatnonzero(
                ~inside
                & (points[:, 0] >= x0)
                & (points[:, 0] <= x1)
                & (points[:, 1] >= y0)
                & (points[:, 1] <= y1)
            )
            if len(cand) == 0:
                continue
            qx, qy = points[cand, :1], points[cand, 1:2]
            straddle = (a[:, 1] > qy) != (b[:, 1] > qy)
            with np.errstate(divide="ignore", invalid="ignore"):
                x_cross = a[:, 0] + (qy - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
            crossings = (straddle & (qx < x_cross)).sum(axis=1)
            inside[cand[crossings % 2 == 1]] = True
    return inside


def _neighbours(triangles: np.ndarray) -> np.ndarray:
    """(T, 3) index of the triangle across edge k (opposite vertex k), -1 on the boundary."""
    n = len(triangles)
    a = triangles[:, [1, 2, 0]].ravel()
    b = triangles[:, [2, 0, 1]].ravel()
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    order = np.lexsort((hi, lo))
    same = (lo[order][1:] == lo[order][:-1]) & (hi[order][1:] == hi[order][:-1])
    nb = np.full(3 * n, -1, dtype=np.int64)
    first, second = order[:-1][same], order[1:][same]
    nb[first] = second // 3
    nb[second] = first // 3
    return nb.reshape(n, 3)


def _trim_long_hull_triangles(tin: Any, keep: np.ndarray, max_edge: float) -> np.ndarray:
    """Peels triangles off the outer boundary while their boundary edge is longer than
    ``max_edge`` and is not a constraint edge."""
    tri = tin.triangles
    nb = _neighbours(tri)
    keep = keep.copy()
    p = tin.vertices
    constraint = {(int(u), int(v)) for u, v in tin.constraint_edges}

    def long_open_edge(t: int) -> bool:
        for k in range(3):
            n = nb[t, k]
            if n >= 0 and keep[n]:
                continue
            u, v = int(tri[t, (k + 1) % 3]), int(tri[t, (k + 2) % 3])
            if (min(u, v), max(u, v)) in constraint:
                continue
            if np.hypot(*(p[u] - p[v])) > max_edge:
                return True
        return False

    open_side = (nb < 0) | ~keep[np.maximum(nb, 0)]
    frontier = [int(t) for t in np.flatnonzero(keep & open_side.any(axis=1))]
    while frontier:
        nxt = []
        for t in frontier:
            if keep[t] and long_open_edge(t):
                keep[t] = False
                nxt.extend(int(n) for n in nb[t] if n >= 0 and keep[n])
        frontier = nxt
    return keep


# --- output ---------------------------------------------------------------------------------


def _vertex_uncertainty(tin: Any, snd: _Soundings) -> np.ndarray | None:
    """Per vertex of ``tin`` its stated uncertainty: the soundings' own (the engine keeps
    the input points first, in order), NaN for line and Steiner vertices; None when no
    input states one."""
    if snd.uncertainty is None:
        return None
    out = np.full(tin.n_vertices, np.nan)
    out[: len(snd.z)] = snd.uncertainty
    return out


def _compact(
    survey, tin, z, source, lines: _Constraints, keep, contributor, uncertainty=None
) -> SurfaceTin:
    """Keeps the water triangles and the vertices they use, renumbered in order."""
    triangles = tin.triangles[keep]
    used = np.zeros(tin.n_vertices, dtype=bool)
    used[triangles.ravel()] = True
    new = np.cumsum(used) - 1
    edges = tin.constraint_edges
    kinds = lines.kind[tin.constraint_edge_segment] if len(edges) else np.empty(0, np.uint8)
    # A constraint edge survives when it is an edge of a kept triangle.
    n = tin.n_vertices
    if keep.all():  # nothing removed: every constraint edge is an edge of a kept triangle
        on_kept = np.ones(len(edges), dtype=bool)
    else:
        on_kept = _is_member(edges[:, 0] * n + edges[:, 1], _edge_keys(triangles, n))
    return SurfaceTin(
        vertices=np.ascontiguousarray(tin.vertices[used]),
        z=z[used],
        source=source[used],
        triangles=new[triangles],
        constraint_edges=new[edges[on_kept]],
        constraint_kind=kinds[on_kept].astype(np.uint8),
        crs=survey.crs,
        vertical_datum=survey.vertical_datum,
        contributor=contributor[used],
        contributors=contributors_of(survey),
        uncertainty=None if uncertainty is None else uncertainty[used],
    )


def _is_member(keys: np.ndarray, pool: np.ndarray) -> np.ndarray:
    """``np.isin`` for int64 keys by sort and binary search (isin hashes, slower here)."""
    if len(pool) == 0:
        return np.zeros(len(keys), dtype=bool)
    pool = np.sort(pool)
    at = np.minimum(np.searchsorted(pool, keys), len(pool) - 1)
    return pool[at] == keys


def _edge_keys(triangles: np.ndarray, n_vertices: int) -> np.ndarray:
    """Each triangle edge as one int64 ``lower * n + higher`` (edges shared twice appear
    twice; callers only test membership)."""
    a = triangles.ravel()
    b = triangles[:, [1, 2, 0]].ravel()
    return np.minimum(a, b) * n_vertices + np.maximum(a, b)
