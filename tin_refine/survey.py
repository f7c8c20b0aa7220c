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
#: boundary lines are polygon rings; coverage rings say where a survey of some priority
#: was made (they are no constraints: they only decide which soundings a compilation keeps).
LINE_KINDS = ("breakline", "contour", "coastline", "land", "boundary", "coverage")

#: Vertex source codes (``SurfaceTin.source``), in this order (new codes go at the end, so
#: files written before keep their meaning).
VERTEX_SOURCES = ("sounding", "breakline", "coastline", "steiner", "boundary", "hazard")


@dataclass(frozen=True)
class Points:
    """Soundings of one input layer.

    ``xy`` (N, 2) float64 in ``crs``; ``z`` (N,) float64 elevation positive up (never NaN:
    readers refuse NaN Z naming the feature); ``fid`` (N,) int64 the feature id in the
    source, for messages; ``source`` names the input as ``"FILE:LAYER"``. ``hazard``: the
    points are charted hazards (rocks, wrecks, obstructions with their least depth), which
    a merge never makes deeper; ``priority``: in a compilation of several surveys, where a
    higher-priority survey's coverage reaches, lower-priority soundings are dropped;
    ``contributor``: the name the outputs give this input (default: ``source``);
    ``uncertainty`` (N,) float64 each sounding's own 95 % vertical uncertainty in metres as
    the input states it (NaN where it states none), or ``None`` when it states none.
    """

    xy: np.ndarray
    z: np.ndarray
    fid: np.ndarray
    source: str
    crs: str | None = None
    vertical_datum: str | None = None
    hazard: bool = False
    priority: int = 0
    contributor: str | None = None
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
    :data:`LINE_KINDS`; ``priority``: for ``coverage`` rings, the priority of the surveys
    whose coverage they are.
    """

    xy: np.ndarray
    z: np.ndarray
    parts: np.ndarray
    fid: np.ndarray
    kind: str
    source: str
    crs: str | None = None
    vertical_datum: str | None = None
    priority: int | None = None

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

    def input_summary(self) -> dict:
        """The report's ``inputs``: every sounding input (with its role and priority) and
        every line input (kind, parts), as both front ends write it."""
        return {
            "soundings": [p.source for p in self.soundings],
            "sounding_inputs": [
                {
                    "source": p.source,
                    "contributor": p.contributor or p.source,
                    "role": "hazard" if p.hazard else "soundings",
                    "priority": p.priority,
                    "points": len(p),
                }
                for p in self.soundings
            ],
            "lines": [
                {"source": ln.source, "kind": ln.kind, "parts": ln.n_parts} for ln in self.lines
            ],
        }


@dataclass(frozen=True)
class SurfaceTin:
    """The conforming TIN with Z, land removed: what the writers and products consume.

    ``vertices`` (K, 2) float64 in ``crs``; ``z`` (K,) float64 elevation positive up;
    ``source`` (K,) uint8 index into :data:`VERTEX_SOURCES`; ``triangles`` (T, 3) int64
    CCW, water triangles only (every vertex is used by at least one triangle);
    ``constraint_edges`` (E, 2) int64 mesh edges lying on input lines, with
    ``constraint_kind`` (E,) uint8 index into :data:`LINE_KINDS`; ``report`` the JSON
    summary figures (``soundings_read``, ``soundings_merged``, ``steiner_added``, ...);
    ``contributor`` (K,) int32 index into ``contributors`` (the input each vertex came
    from: the sounding layer that won, the line a line vertex or Steiner point lies on),
    None for a TIN read back without them; ``uncertainty`` (K,) float64 the 95 % vertical
    uncertainty the input states for each vertex (NaN where none is stated: products then
    use the IHO S-44 allowance), or ``None`` when no vertex has one.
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
    contributor: np.ndarray | None = field(default=None, compare=False)
    contributors: tuple[str, ...] = ()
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
