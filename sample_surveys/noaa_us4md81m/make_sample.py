"""Cuts the bundled sample survey from NOAA ENC cell US4MD81M (Chesapeake Bay).

Run from the repository root with the shared data beside it:

    python sample_surveys/noaa_us4md81m/make_sample.py ../shared/data/real/noaa-enc-us4md81m/US4MD81M.000

Writes ``cove_point.npz`` beside this script: the soundings (SOUNDG), coastline (COALNE),
depth contours (DEPCNT) and dredged-area outlines (DRGARE) inside a 17 km × 18 km box
around Cove Point, projected to WGS 84 / UTM zone 18N (EPSG:32618). Arrays:

- ``points`` (N, 2) float64 easting, northing (m); ``z`` (N,) float64 depth, metres,
  positive down, below MLLW (soundings: as charted; contours: VALDCO; coastline: 0;
  dredged outlines: DRVAL1);
- ``source`` (N,) uint8: 0 sounding, 1 coastline, 2 depth contour, 3 dredged area;
- ``segments`` (M, 2) int64 indices into ``points`` (consecutive vertices of each line),
  ``segment_kind`` (M,) uint8 with the same codes as ``source``.

Lines are clipped to the box by keeping the runs of consecutive vertices inside it.
Deterministic: the same cell gives the same bytes.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

BOX_LONLAT = (-76.56, 38.40, -76.36, 38.56)  # lon_min, lat_min, lon_max, lat_max
LAYERS = ((1, "COALNE", None), (2, "DEPCNT", "VALDCO"), (3, "DRGARE", "DRVAL1"))


def _inside(lonlat: np.ndarray) -> np.ndarray:
    x0, y0, x1, y1 = BOX_LONLAT
    return (lonlat[:, 0] >= x0) & (lonlat[:, 0] <= x1) & (lonlat[:, 1] >= y0) & (lonlat[:, 1] <= y1)


def main(cell: str) -> None:
    import pyproj

    from tin_refine.io import s57

    to_utm = pyproj.Transformer.from_crs(4326, 32618, always_xy=True)
    snd = s57.read_soundings(cell)
    snd = snd[_inside(snd[:, :2])]
    points = [np.column_stack(to_utm.transform(snd[:, 0], snd[:, 1]))]
    z, source = [snd[:, 2]], [np.zeros(len(snd), np.uint8)]
    segments, kinds = [], []
    offset = len(snd)
    for code, layer, field in LAYERS:
        lines = s57.read_lines(cell, layer, field)
        for start, stop, value in zip(lines.parts[:-1], lines.parts[1:], lines.values):
            run = lines.vertices[start:stop]
            keep = _inside(run)
            # Runs of consecutive inside vertices become polylines of their own.
            edges = np.flatnonzero(keep[:-1] & keep[1:])
            if len(edges) == 0:
                continue
            used = np.unique(np.concatenate([edges, edges + 1]))
            local = np.full(len(run), -1)
            local[used] = np.arange(len(used)) + offset
            xy = np.column_stack(to_utm.transform(run[used, 0], run[used, 1]))
            points.append(xy)
            z.append(np.full(len(used), 0.0 if np.isnan(value) else value))
            source.append(np.full(len(used), code, np.uint8))
            segments.append(np.column_stack([local[edges], local[edges + 1]]))
            kinds.append(np.full(len(edges), code, np.uint8))
            offset += len(used)
    out = Path(__file__).with_name("cove_point.npz")
    np.savez_compressed(
        out,
        points=np.concatenate(points),
        z=np.concatenate(z),
        source=np.concatenate(source),
        segments=np.concatenate(segments).astype(np.int64),
        segment_kind=np.concatenate(kinds),
        crs=np.array("EPSG:32618"),
        vertical_datum=np.array("MLLW"),
        z_positive=np.array("down"),
    )
    print(f"wrote {out}: {offset} points, {sum(len(s) for s in segments)} segments")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "../shared/data/real/noaa-enc-us4md81m/US4MD81M.000")
