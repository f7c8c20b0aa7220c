"""Depth contours and depth areas computed exactly on the TIN's triangles.

Charts speak depth, so everything here does too: **levels are depths in metres, positive
down** (the TIN stores elevation ``z`` positive up; depth is ``-z``, exactly).

Rules (the engine's, ``crates/engine/src/contour.rs``):

- A vertex exactly at a level counts as deeper than it: a 10.0 m sounding lies in the
  10–20 m area, and the 10 m contour passes through the vertex itself. With this rule lines
  never branch, and lines of different levels never cross or touch.
- Contours run with the **deeper side on the right**; a closed contour around a deep hole
  is clockwise, around a shoal counter-clockwise. A line is closed or ends on the TIN's
  boundary (coastline, survey limit, hull).
- Depth areas are the bands between consecutive levels, S-57 DEPARE style: ``DRVAL1`` the
  shallower bound, ``DRVAL2`` the deeper. The shallowest band's ``DRVAL1`` is the data's
  minimum depth (negative where the TIN dries; not ``-inf``, which GIS tools handle badly)
  and the deepest band's ``DRVAL2`` is the maximum depth. Each polygon is one connected
  piece of a band; exterior rings counter-clockwise, holes clockwise; together they tile the
  TIN without gaps or overlaps.
- Safety contour (S-52): the shallowest contour level deeper than or equal to the safety
  depth among the levels that have lines in the data; its lines are flagged ``safety``.

>>> import numpy as np
>>> from tin_refine.survey import SurfaceTin
>>> xy = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]])
>>> tin = SurfaceTin(xy, -np.array([1.0, 9.0, 9.0, 1.0]), np.zeros(4, np.uint8),
...                  np.array([[0, 1, 2], [0, 2, 3]]), np.empty((0, 2), np.int64),
...                  np.empty(0, np.uint8), None)
>>> c = contours(tin, [5.0], safety_depth=4.0)
>>> c.part(0).tolist(), c.valdco.tolist(), c.safety.tolist()
([[2.0, 0.0], [2.0, 2.0], [2.0, 4.0]], [5.0], [True])
>>> areas = depth_areas(tin, [5.0])
>>> areas.drval1.tolist(), areas.drval2.tolist()
([1.0, 5.0], [5.0, 9.0])
"""

from __future__ import annotations

import math
import os
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import kernels
from ..errors import InputError
from ..survey import SurfaceTin

__all__ = [
    "ContourSet",
    "DepthAreaSet",
    "choose_levels",
    "contours",
    "depth_areas",
    "safety_contour",
    "write_contours_gpkg",
]

#: Most levels an ``interval`` may generate (a typo such as 0.001 m over 5000 m is refused).
MAX_LEVELS = 10_000


@dataclass(frozen=True)
class ContourSet:
    """Contour lines, flat: line ``i`` is ``xy[offsets[i]:offsets[i + 1]]``.

    ``levels`` (L,) the chosen depths (ascending, metres positive down); ``level_index``
    (n,) int64 into ``levels``; ``closed`` (n,) bool (closed lines repeat their first
    point); ``safety`` (n,) bool; ``safety_depth`` the depth asked for and
    ``safety_level`` the level chosen for it (``None`` when none qualifies).
    """

    levels: np.ndarray
    xy: np.ndarray
    offsets: np.ndarray
    level_index: np.ndarray
    closed: np.ndarray
    safety: np.ndarray
    safety_depth: float | None
    safety_level: float | None
    crs: str | None
    vertical_datum: str | None = None
    degenerate_dropped: int = 0

    @property
    def n_parts(self) -> int:
        return int(len(self.offsets) - 1)

    @property
    def valdco(self) -> np.ndarray:
        """Depth of each line (S-57 VALDCO), metres positive down."""
        return self.levels[self.level_index]

    def part(self, i: int) -> np.ndarray:
        return self.xy[self.offsets[i] : self.offsets[i + 1]]

    def with_safety(self, safety_depth: float | None) -> ContourSet:
        """The same lines with the safety contour chosen for ``safety_depth``."""
        used = np.unique(self.level_index)
        level = safety_contour(self.levels[used], safety_depth)
        flag = np.zeros(self.n_parts, dtype=bool)
        if level is not None:
            flag = self.valdco == level
        return ContourSet(
            self.levels,
            self.xy,
            self.offsets,
            self.level_index,
            self.closed,
            flag,
            None if safety_depth is None else float(safety_depth),
            level,
            self.crs,
            self.vertical_datum,
            self.degenerate_dropped,
        )


@dataclass(frozen=True)
class DepthAreaSet:
    """Depth-area polygons, flat: polygon ``i`` has rings
    ``ring_offsets[polygon_offsets[i]:polygon_offsets[i + 1] + 1]`` into ``xy`` (exterior
    first). ``band`` (n,) 0..L; ``drval1``/``drval2`` (n,) the band's depth bounds;
    ``band_area`` (L + 1,) plan area per band (CRS units squared)."""

    levels: np.ndarray
    xy: np.ndarray
    ring_offsets: np.ndarray
    polygon_offsets: np.ndarray
    band: np.ndarray
    drval1: np.ndarray
    drval2: np.ndarray
    band_area: np.ndarray
    crs: str | None
    vertical_datum: str | None = None
    degenerate_dropped: int = 0

    @property
    def n_polygons(self) -> int:
        return int(len(self.polygon_offsets) - 1)

    def rings(self, i: int) -> list[np.ndarray]:
        """The closed rings of polygon ``i``, exterior first."""
        r0, r1 = self.polygon_offsets[i], self.polygon_offsets[i + 1]
        return [self.xy[self.ring_offsets[r] : self.ring_offsets[r + 1]] for r in range(r0, r1)]


# ------------------------------------------------------------------------------ levels


def _depth(tin: SurfaceTin) -> np.ndarray:
    return -np.ascontiguousarray(tin.z, dtype=np.float64)


def choose_levels(
    depth: np.ndarray,
    levels: Sequence[float] | np.ndarray | None = None,
    interval: float | None = None,
    base: float = 0.0,
) -> np.ndarray:
    """The levels as a sorted, duplicate-free float64 array of depths.

    Exactly one of ``levels`` (depths, any order) and ``interval`` (> 0: every
    ``base + k * interval`` within the data's depth range, rounded to 1e-9 m so 0.1-m steps
    come out as 0.3, not 0.30000000000000004) must be given.
    """
    if (levels is None) == (interval is None):
        raise InputError("give either levels or interval")
    if levels is not None:
        out = np.asarray(levels, dtype=np.float64).reshape(-1)
        if not np.isfinite(out).all():
            raise InputError("levels must be finite depths")
        return np.unique(out)
    step, origin = float(interval), float(base)
    if not (math.isfinite(step) and step > 0.0 and math.isfinite(origin)):
        raise InputError(f"interval must be a positive number, got {interval!r}")
    if depth.size == 0:
        return np.empty(0, dtype=np.float64)
    lo = math.floor((float(depth.min()) - origin) / step) + 1
    hi = math.floor((float(depth.max()) - origin) / step)
    if hi - lo + 1 > MAX_LEVELS:
        raise InputError(f"interval {step} gives {hi - lo + 1} levels (most {MAX_LEVELS})")
    return np.unique(np.round(origin + step * np.arange(lo, hi + 1, dtype=np.float64), 9))


def safety_contour(
    levels: Sequence[float] | np.ndarray, safety_depth: float | None
) -> float | None:
    """S-52: the shallowest of ``levels`` deeper than or equal to ``safety_depth``, or
    ``None`` (no safety depth, or every level shallower than it)."""
    if safety_depth is None:
        return None
    candidates = np.asarray(levels, dtype=np.float64)
    candidates = candidates[candidates >= float(safety_depth)]
    return float(candidates.min()) if candidates.size else None


# ---------------------------------------------------------------------------- products


def contours(
    tin: SurfaceTin,
    levels: Sequence[float] | np.ndarray | None = None,
    interval: float | None = None,
    base: float = 0.0,
    *,
    safety_depth: float | None = None,
) -> ContourSet:
    """Depth contours of ``tin`` at ``levels`` (depths, metres positive down) or every
    ``interval`` metres from ``base`` (see :func:`choose_levels`), with the safety contour
    for ``safety_depth`` flagged (see :func:`safety_contour`; default: none)."""
    depth = _depth(tin)
    chosen = choose_levels(depth, levels, interval, base)
    out = kernels.contour_lines(tin.vertices, tin.triangles, depth, chosen)
    lines = ContourSet(
        chosen,
        out["xy"],
        out["part_offsets"],
        out["part_level"],
        out["part_closed"],
        np.zeros(len(out["part_level"]), dtype=bool),
        None,
        None,
        tin.crs,
        tin.vertical_datum,
        int(out["degenerate_dropped"]),
    )
    return lines.with_safety(safety_depth)


def depth_areas(
    tin: SurfaceTin,
    levels: Sequence[float] | np.ndarray | None = None,
    interval: float | None = None,
    base: float = 0.0,
) -> DepthAreaSet:
    """Depth areas of ``tin``: the bands between consecutive ``levels`` (depths), each with
    DRVAL1 (shallower bound) and DRVAL2 (deeper bound); the outer bands take the data's
    minimum and maximum depth."""
    depth = _depth(tin)
    chosen = choose_levels(depth, levels, interval, base)
    out = kernels.depth_areas(tin.vertices, tin.triangles, depth, chosen)
    if out["anomalies"]:
        raise RuntimeError(f"depth areas: {out['anomalies']} rings could not be assigned")
    lo = float(depth.min()) if depth.size else math.nan
    hi = float(depth.max()) if depth.size else math.nan
    bounds = np.concatenate([[lo], chosen, [hi]])
    band = out["polygon_band"]
    return DepthAreaSet(
        chosen,
        out["xy"],
        out["ring_offsets"],
        out["polygon_offsets"],
        band,
        bounds[band],
        bounds[band + 1],
        out["band_area"],
        tin.crs,
        tin.vertical_datum,
        int(out["degenerate_dropped"]),
    )


# ------------------------------------------------------------------------------ writer

# ISO WKB, 2-D: the lines and areas are flat; their depth is an attribute (VALDCO, DRVAL*).
_WKB_LINESTRING = 2
_WKB_POLYGON = 3


def _coords(xy: np.ndarray) -> bytes:
    return np.ascontiguousarray(xy, dtype="<f8").tobytes()


def linestring_wkb(xy: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """One LineString WKB per part (object array of bytes).

    Parts have different lengths, so this is a loop over parts (each a slice copy of the
    coordinates), unlike the fixed-size records of ``io/gpkg.py``.
    """
    out = np.empty(len(offsets) - 1, dtype=object)
    for i in range(len(out)):
        a, b = int(offsets[i]), int(offsets[i + 1])
        out[i] = struct.pack("<BII", 1, _WKB_LINESTRING, b - a) + _coords(xy[a:b])
    return out


def polygon_wkb(areas: DepthAreaSet) -> np.ndarray:
    """One Polygon WKB per depth-area polygon (object array of bytes)."""
    out = np.empty(areas.n_polygons, dtype=object)
    ro = areas.ring_offsets
    for i in range(len(out)):
        r0, r1 = int(areas.polygon_offsets[i]), int(areas.polygon_offsets[i + 1])
        chunks = [struct.pack("<BII", 1, _WKB_POLYGON, r1 - r0)]
        for r in range(r0, r1):
            a, b = int(ro[r]), int(ro[r + 1])
            chunks.append(struct.pack("<I", b - a) + _coords(areas.xy[a:b]))
        out[i] = b"".join(chunks)
    return out


def _layer_metadata(vertical_datum: str | None, what: str) -> dict[str, str]:
    return {
        "depth_positive": "down",
        "depth_meaning": what,
        "vertical_datum": vertical_datum or "unknown",
        "vertical_units": "metre",
        "tie_rule": "a vertex exactly at a level counts as deeper than it",
        "generator": "tin-refine contours",
    }


def write_contours_gpkg(
    path: str | os.PathLike[str],
    contours: ContourSet,
    depth_areas: DepthAreaSet | None = None,
    crs: str | None = None,
    overwrite: bool = False,
    inputs: Sequence[str | os.PathLike[str]] = (),
) -> None:
    """Write a GeoPackage with layer ``contours`` (LineString; ``VALDCO`` float metres
    positive down, ``safety`` bool, ``closed`` bool) and, if given, layer ``depth_areas``
    (Polygon; ``DRVAL1``, ``DRVAL2`` metres positive down). ``crs`` (default: the
    contours' CRS) is set on both. Atomic; an existing ``path`` is replaced only with
    ``overwrite``; ``path`` may not be one of ``inputs``.
    """
    from pyogrio import raw

    from ..io.atomic import atomic_path, check_output

    path = Path(path)
    check_output(path, [Path(p) for p in inputs], overwrite)
    crs = crs if crs is not None else contours.crs
    layers: list[tuple[str, str, np.ndarray, dict[str, np.ndarray], str]] = [
        (
            "contours",
            "LineString",
            linestring_wkb(contours.xy, contours.offsets),
            {
                "VALDCO": np.ascontiguousarray(contours.valdco, dtype=np.float64),
                "safety": np.asarray(contours.safety, dtype=bool),
                "closed": np.asarray(contours.closed, dtype=bool),
            },
            "VALDCO: depth of the contour, deeper side on the right of the line",
        )
    ]
    if depth_areas is not None:
        layers.append(
            (
                "depth_areas",
                "Polygon",
                polygon_wkb(depth_areas),
                {
                    "DRVAL1": np.ascontiguousarray(depth_areas.drval1, dtype=np.float64),
                    "DRVAL2": np.ascontiguousarray(depth_areas.drval2, dtype=np.float64),
                },
                "DRVAL1 shallower and DRVAL2 deeper bound of the area's depths",
            )
        )
    datum = contours.vertical_datum
    with atomic_path(path, overwrite=overwrite) as tmp:
        for i, (name, kind, wkb, fields, meaning) in enumerate(layers):
            raw.write(
                str(tmp),
                wkb,
                list(fields.values()),
                list(fields),
                layer=name,
                driver="GPKG",
                geometry_type=kind,
                crs=crs,
                promote_to_multi=False,
                layer_metadata=_layer_metadata(datum, meaning),
                # GeoPackage 1.3 as in io/gpkg.py (QGIS 3.22's GDAL warns about 1.4).
                dataset_options={"VERSION": "1.3"} if i == 0 else None,
            )


def summary(contours: ContourSet, areas: DepthAreaSet | None) -> dict[str, Any]:
    """Figures for the CLI's JSON summary."""
    out: dict[str, Any] = {
        "levels": contours.levels.tolist(),
        "contour_lines": contours.n_parts,
        "contour_points": len(contours.xy),
        "closed_lines": int(np.count_nonzero(contours.closed)),
        "degenerate_lines_dropped": contours.degenerate_dropped,
        "safety_depth": contours.safety_depth,
        "safety_contour": contours.safety_level,
        "safety_lines": int(np.count_nonzero(contours.safety)),
    }
    if areas is not None:
        out["depth_areas"] = areas.n_polygons
        out["band_area"] = areas.band_area.tolist()
        out["degenerate_rings_dropped"] = areas.degenerate_dropped
    return out
