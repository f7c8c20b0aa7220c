"""The survey model: what the readers produce and the pipeline consumes.

Everything is plain numpy so that the CLI readers (pyogrio) and the QGIS plugin (QGIS's
own API) can both fill it. Heights are stored one way only: ``z`` is **elevation,
positive up**, relative to ``vertical_datum``; readers apply the input's sign
(``--z-positive down`` flips a depth into an elevation) and products flip back where
their format wants depth.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Kinds of line input. Contours are breaklines that carry their own Z (VALDCO); land and
#: boundary lines are polygon rings.
LINE_KINDS = ("breakline", "contour", "coastline", "land", "boundary")

#: Vertex source codes (``SurfaceTin.source``), in this order.
VERTEX_SOURCES = ("sounding", "breakline", "coastline", "steiner", "boundary")


@dataclass(frozen=True)
class Points:
    """Soundings of one input layer.

    ``xy`` (N, 2) float64 in ``crs``; ``z`` (N,) float64 elevation positive up (never NaN:
    readers refuse NaN Z naming the feature); ``fid`` (N,) int64 the feature id in the
    source, for messages; ``source`` names the input as ``"FILE:LAYER"``; ``uncertainty``
    (N,) float64 each sounding's own 95 % vertical uncertainty in metres as the input
    states it (NaN where it states none), or ``None`` when it states none.
    """

    xy: np.ndarray
    z: np.ndarray
    fid: np.ndarray
    source: str
    crs: str | None = None
    vertical_datum: str | None = None
    uncertainty: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.xy.shape[0])


@dataclass(frozen=True)
class Lines:
    """Polylines (or polygon rings) of one input layer.

    ``xy`` (K, 2) float64 in ``crs``; ``z`` (K,) float64 elevation positive up, NaN where
    the line has no Z of its own (a 2-D breakline takes Z from the surface); ``parts``
    (P + 1,) int64 start offsets into ``xy``, so part ``p`` is ``xy[parts[p]:parts[p+1]]``
    (every part has at least two vertices; a ring repeats its first vertex at its end);
    ``fid`` (P,) int64 the source feature of each part; ``kind`` one of
    :data:`LINE_KINDS`.
    """

    xy: np.ndarray
    z: np.ndarray
    parts: np.ndarray
    fid: np.ndarray
    kind: str
    source: str
    crs: str | None = None
    vertical_datum: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in LINE_KINDS:
            raise ValueError(f"{self.source}: unknown line kind {self.kind!r}")

    @property
    def n_parts(self) -> int:
        return int(len(self.parts) - 1)

    def part(self, p: int) -> np.ndarray:
        return self.xy[self.parts[p] : self.parts[p + 1]]


@dataclass
class Survey:
    """All inputs of one build, transformed into one projected working CRS.

    ``crs`` is the working CRS as WKT (or an authority string such as ``"EPSG:32618"``);
    every ``Points``/``Lines`` here is already in it. ``notes`` collects warnings for the
    report (e.g. "survey spans UTM zones 17 and 18").
    """

    soundings: list[Points]
    lines: list[Lines] = field(default_factory=list)
    crs: str | None = None
    vertical_datum: str | None = None
    notes: list[str] = field(default_factory=list)

    def lines_of(self, *kinds: str) -> list[Lines]:
        return [line for line in self.lines if line.kind in kinds]

    @property
    def n_soundings(self) -> int:
        return sum(len(p) for p in self.soundings)


@dataclass(frozen=True)
class SurfaceTin:
    """The conforming TIN with Z, land removed: what the writers and products consume.

    ``vertices`` (K, 2) float64 in ``crs``; ``z`` (K,) float64 elevation positive up;
    ``source`` (K,) uint8 index into :data:`VERTEX_SOURCES`; ``triangles`` (T, 3) int64
    CCW, water triangles only (every vertex is used by at least one triangle);
    ``constraint_edges`` (E, 2) int64 mesh edges lying on input lines, with
    ``constraint_kind`` (E,) uint8 index into :data:`LINE_KINDS`; ``report`` the JSON
    summary figures (``soundings_read``, ``soundings_merged``, ``steiner_added``, ...);
    ``uncertainty`` (K,) float64 the 95 % vertical uncertainty the input states for each
    vertex (NaN where none is stated: products then use the IHO S-44 allowance), or
    ``None`` when no vertex has one.
    """

    vertices: np.ndarray
    z: np.ndarray
    source: np.ndarray
    triangles: np.ndarray
    constraint_edges: np.ndarray
    constraint_kind: np.ndarray
    crs: str | None
    vertical_datum: str | None = None
    report: dict = field(default_factory=dict, compare=False)
    uncertainty: np.ndarray | None = field(default=None, compare=False)

    @property
    def depth(self) -> np.ndarray:
        """Depth positive down (the chart convention): ``-z``."""
        return -self.z

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_triangles(self) -> int:
        return int(self.triangles.shape[0])
