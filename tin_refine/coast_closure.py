"""Open coastline ends closed against the data's extent (numpy only).

A coastline cut to a chart cell, a survey limit or a tile ends where it was cut. When that
end lies exactly on the outer edge of the TIN, the coastline and that edge part land from
water; when it lies a little inside (the soundings reach a little further, or a straight cut
in longitude and latitude is a curve in UTM), land and water regions meet around the end and
the flood fill keeps the land. Each such end is joined to the extent by a short coastline
segment that reaches just past it: the survey boundary when one is given, else the convex
hull of every sounding and line vertex (the TIN's own outer edge; there the segment runs
straight out to the data's bounding box, so that the closed ends of one side lie on one
straight outer edge of the TIN).

An end is *near* the extent when it lies within :data:`NEAR_SPACINGS` typical sounding
spacings of it (the spacing is the side of the square each sounding would have if they
covered the hull evenly), or within the merge tolerance of another coastline, land or
boundary line (a digitising gap). An end farther inside is left open and reported: there the
coastline does not say which side is land.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

#: How many typical sounding spacings from the extent an open end may lie and still be
#: taken as cut by it.
NEAR_SPACINGS = 2.5


@dataclass
class Closure:
    """What :func:`close_open_ends` found: new vertices ``xy`` (each the far end of one new
    segment), the new ``segments`` (indices into the caller's vertices followed by ``xy``),
    the end vertex of each (``closed``) and the ends left open (``open_ends`` vertex ids,
    ``open_distance`` to the extent)."""

    xy: np.ndarray
    segments: np.ndarray
    closed: np.ndarray
    open_ends: np.ndarray
    open_distance: np.ndarray
    extent: str = "hull"
    spacing: float = 0.0
    notes: list[str] = field(default_factory=list)


def convex_hull(xy: np.ndarray) -> np.ndarray:
    """Vertices of the convex hull of ``xy``, counter-clockwise (Andrew's monotone chain
    on the points that can be hull vertices)."""
    pts = np.unique(hull_candidates(xy), axis=0)
    if len(pts) < 3:
        return pts
    order = np.lexsort((pts[:, 1], pts[:, 0]))
    pts = pts[order]

    def chain(points: np.ndarray) -> list[np.ndarray]:
        out: list[np.ndarray] = []
        for p in points:
            while len(out) >= 2:
                a, b = out[-2], out[-1]
                if (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) > 0:
                    break
                out.pop()
            out.append(p)
        return out

    lower = chain(pts)
    upper = chain(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def hull_candidates(xy: np.ndarray) -> np.ndarray:
    """The points that may be convex-hull vertices (Akl-Toussaint): those not strictly
    inside the polygon of the extreme points in eight directions. A million soundings
    shrink to a few thousand before the exact hull is taken."""
    if len(xy) < 1000:
        return xy
    x, y = xy[:, 0] - xy[:, 0].mean(), xy[:, 1] - xy[:, 1].mean()
    # Counter-clockwise order of the directions: +x, +x+y, +y, -x+y, -x, -x-y, -y, +x-y.
    keys = (x, x + y, y, y - x, -x, -x - y, -y, x - y)
    corners = np.array([int(np.argmax(k)) for k in keys])
    poly = np.stack([x[corners], y[corners]], axis=1)
    inside = np.ones(len(xy), dtype=bool)
    for a, b in zip(poly, np.roll(poly, -1, axis=0)):
        if a[0] == b[0] and a[1] == b[1]:
            continue
        # Strictly left of each CCW edge, with a margin against rounding.
        cross = (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0])
        scale = abs(b[0] - a[0]) + abs(b[1] - a[1])
        inside &= cross > 1e-9 * scale * (np.abs(x).max() + np.abs(y).max())
    return xy[~inside]


def _nearest_on_segments(
    p: np.ndarray, a: np.ndarray, b: np.ndarray, exclude: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each point of ``p`` (n, 2): the distance to the nearest segment ``a``–``b``
    (m, 2 each), the foot point on it and that segment's index; ``exclude`` (n,) names a
    segment each point must not take (its own)."""
    n = len(p)
    dist = np.full(n, np.inf)
    foot = np.zeros((n, 2))
    which = np.full(n, -1, dtype=np.int64)
    if len(a) == 0 or n == 0:
        return dist, foot, which
    d = b - a
    length2 = (d * d).sum(axis=1)
    step = max(1, 2_000_000 // max(len(a), 1))
    for lo in range(0, n, step):
        q = p[lo : lo + step, None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((q - a) * d).sum(axis=2) / length2
        t = np.clip(np.nan_to_num(t, nan=0.0), 0.0, 1.0)
        f = a + t[..., None] * d
        dd = np.hypot(*(q - f).transpose(2, 0, 1))
        if exclude is not None:
            dd[np.arange(len(dd)), exclude[lo : lo + step]] = np.inf
        k = np.argmin(dd, axis=1)
        rows = np.arange(len(k))
        dist[lo : lo + step] = dd[rows, k]
        foot[lo : lo + step] = f[rows, k]
        which[lo : lo + step] = k
    return dist, foot, which


def _inside(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Even-odd test of the points ``p`` against the closed rings made of the edges a–b."""
    inside = np.zeros(len(p), dtype=bool)
    for lo in range(0, len(p), 256):
        qx, qy = p[lo : lo + 256, :1], p[lo : lo + 256, 1:2]
        straddle = (a[:, 1] > qy) != (b[:, 1] > qy)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = a[:, 0] + (qy - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
        inside[lo : lo + 256] = (straddle & (qx < x_cross)).sum(axis=1) % 2 == 1
    return inside


def close_open_ends(
    xy: np.ndarray,
    n_soundings: int,
    segments: np.ndarray,
    coast: np.ndarray,
    barrier: np.ndarray,
    boundary: np.ndarray,
    tolerance: float,
) -> Closure:
    """Join the open coastline ends near the extent to it (see the module docstring).

    ``xy`` every vertex (soundings first, ``n_soundings`` of them, then line vertices);
    ``segments`` (M, 2) into ``xy``; ``coast``, ``barrier``, ``boundary`` (M,) masks of
    the coastline segments, of every land-water barrier (coastline, land, boundary) and of
    the boundary's; ``tolerance`` the merge tolerance.
    """
    empty = Closure(
        np.empty((0, 2)),
        np.empty((0, 2), np.int64),
        np.empty(0, np.int64),
        np.empty(0, np.int64),
        np.empty(0),
    )
    if not coast.any():
        return empty
    degree = np.bincount(segments[barrier].ravel(), minlength=len(xy))
    coast_degree = np.bincount(segments[coast].ravel(), minlength=len(xy))
    ends = np.flatnonzero((coast_degree == 1) & (degree == 1))
    if len(ends) == 0:
        return empty
    p = xy[ends]

    # A gap within the tolerance to another barrier line: closed by reaching across it.
    bar = segments[barrier]
    segment_of = np.full(len(xy), -1, dtype=np.int64)
    segment_of[bar[:, 0]] = np.arange(len(bar))
    segment_of[bar[:, 1]] = np.arange(len(bar))
    d_other, foot_other, _ = _nearest_on_segments(
        p, xy[bar[:, 0]], xy[bar[:, 1]], exclude=segment_of[ends]
    )

    hull = convex_hull(xy)
    area = _ring_area(hull)
    spacing = float(np.sqrt(area / max(n_soundings, 1))) if area > 0 else 0.0
    near = max(NEAR_SPACINGS * spacing, tolerance)
    if boundary.any():
        edges = segments[boundary]
        a, b = xy[edges[:, 0]], xy[edges[:, 1]]
        extent = "boundary"
        outside = ~_inside(p, a, b)
    else:
        a, b = hull, np.roll(hull, -1, axis=0)
        extent = "hull"
        outside = np.zeros(len(p), dtype=bool)
    d_ext, foot_ext, edge = _nearest_on_segments(p, a, b)
    # The extent edge's normal pointing out of the data: the hull is counter-clockwise;
    # a boundary ring's outside is found by a probe.
    along = b[edge] - a[edge]
    normal = np.column_stack([along[:, 1], -along[:, 0]])
    normal /= np.maximum(np.hypot(normal[:, 0], normal[:, 1]), 1e-300)[:, None]
    if extent == "boundary":
        probe = foot_ext + normal * max(1e-6 * float(np.abs(xy).max()), tolerance)
        normal[_inside(probe, a, b)] *= -1.0

    use_other = (d_other <= tolerance) & (d_other < d_ext)
    dist = np.where(use_other, d_other, d_ext)
    foot = np.where(use_other[:, None], foot_other, foot_ext)
    close = ~outside & (use_other | (d_ext <= near))
    # Reach past the extent (or the other line) so that the new segment properly crosses
    # it, or becomes part of the outer edge: a segment ending on it to the last bit would
    # leave the same sliver the end did.
    scale = float(np.abs(xy).max())
    reach = max(4.0 * tolerance, 0.1 * spacing, 1e-9 * scale)
    direction = foot - p
    length = np.hypot(direction[:, 0], direction[:, 1])
    unit = direction / np.where(length > 0, length, 1.0)[:, None]
    # On the extent to rounding (the foot a few ulps off the end, in any direction): out
    # along the extent's normal instead.
    flat = ~use_other & (length <= 1e-9 * max(scale, 1.0))
    unit[flat] = normal[flat]
    far = foot + unit * reach
    if extent == "hull":
        # Not just past the hull: the new ends would make a new hull, curved as the old one
        # was (a cut along a parallel is a curve in UTM), with the middle ones inside it
        # again. They go straight out to the bounding box, grown by ``reach``, on the side
        # the hull edge faces: ends on one side then share one exact coordinate, a straight
        # outer edge of the TIN that every one of them lies on.
        to_box = ~use_other
        (x0, y0), (x1, y1) = xy.min(axis=0) - reach, xy.max(axis=0) + reach
        side = np.argmax(np.column_stack([normal[:, 0], -normal[:, 0], normal[:, 1],
                                          -normal[:, 1]]), axis=1)  # fmt: skip
        box = far.copy()
        box[:, 0] = np.where(side == 0, x1, np.where(side == 1, x0, p[:, 0]))
        box[:, 1] = np.where(side == 2, y1, np.where(side == 3, y0, p[:, 1]))
        far[to_box] = box[to_box]
    closed = ends[close]
    new_xy = far[close]
    new_segments = np.column_stack([closed, len(xy) + np.arange(len(closed))])
    left = ~close & ~outside
    return Closure(
        np.ascontiguousarray(new_xy),
        new_segments.astype(np.int64),
        closed,
        ends[left],
        dist[left],
        extent,
        spacing,
    )


def _ring_area(ring: np.ndarray) -> float:
    """Plan area of a ring, the same to the last bit under any numpy: relative to its
    first corner and summed exactly (``np.dot`` goes to the BLAS, whose summation order
    differs between builds, and the closure's reach and box follow from this area)."""
    if len(ring) < 3:
        return 0.0
    x, y = ring[:, 0] - ring[0, 0], ring[:, 1] - ring[0, 1]
    return abs(math.fsum((x * np.roll(y, -1) - y * np.roll(x, -1)).tolist())) / 2.0
