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

Also writes ``cove_point.gpkg``: the same kind of cut as a survey *file*, in the chart's
own CRS (EPSG:4326, lon/lat, so the reader's CRS → UTM path is exercised), over a box
reaching further north (``GPKG_BOX_LONLAT``, 17 km × 44 km) so that it holds two dredged
channels (Parker Creek and Fishing Creek); no DRGARE falls inside the npz box. Layers:

- ``soundings`` Point, field ``depth`` (metres below MLLW, positive down);
- ``coastline`` LineString (COALNE runs inside the box);
- ``contours`` LineString, field ``valdco`` (metres, positive down);
- ``channels`` Polygon (DRGARE wholly inside the box), fields ``drval1``, ``drval2``
  (metres, positive down) and ``objnam``;
- ``land`` Polygon (LNDARE clipped to the box; islets charted as points are left out).

Each layer's metadata states ``vertical_datum=MLLW`` and ``z_positive=down``.
Deterministic: the same cell gives the same bytes (GPKG timestamps are pinned with
``OGR_CURRENT_DATE`` to the cell's issue date).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

BOX_LONLAT = (-76.56, 38.40, -76.36, 38.56)  # lon_min, lat_min, lon_max, lat_max
GPKG_BOX_LONLAT = (-76.56, 38.40, -76.36, 38.80)
LAYERS = ((1, "COALNE", None), (2, "DEPCNT", "VALDCO"), (3, "DRGARE", "DRVAL1"))
ISSUE_DATE = "2025-09-23T00:00:00Z"  # edition 31, update 3 of the cell
LAYER_METADATA = {
    "vertical_datum": "MLLW",
    "z_positive": "down",
    "source": "NOAA ENC US4MD81M, edition 31 update 3",
    "terms": "not an official NOAA ENC; NOT FOR NAVIGATION; see README.md",
}


def _inside(lonlat: np.ndarray, box: tuple[float, float, float, float] = BOX_LONLAT) -> np.ndarray:
    x0, y0, x1, y1 = box
    return (lonlat[:, 0] >= x0) & (lonlat[:, 0] <= x1) & (lonlat[:, 1] >= y0) & (lonlat[:, 1] <= y1)


def _inside_runs(run: np.ndarray, box: tuple[float, float, float, float]) -> list[np.ndarray]:
    """The runs of two or more consecutive vertices of ``run`` inside ``box``."""
    keep = _inside(run, box)
    cuts = np.flatnonzero(np.diff(keep.astype(np.int8))) + 1
    pieces = np.split(np.arange(len(run)), cuts)
    return [run[ids] for ids in pieces if keep[ids[0]] and len(ids) >= 2]


def write_gpkg(cell: str, out: Path) -> None:
    """``cove_point.gpkg`` (see the module docstring), replacing any earlier one."""
    import pyogrio
    import pyogrio.raw
    import shapely

    from tin_refine.io import s57

    box = GPKG_BOX_LONLAT
    pyogrio.set_gdal_config_options({"OGR_CURRENT_DATE": ISSUE_DATE})
    out.unlink(missing_ok=True)

    def write(layer, geoms, geometry_type, fields=None):
        fields = fields or {}
        pyogrio.raw.write(
            str(out),
            shapely.to_wkb(geoms),
            list(fields.values()),
            list(fields),
            layer=layer,
            driver="GPKG",
            geometry_type=geometry_type,
            crs="EPSG:4326",
            append=out.exists(),
            layer_metadata=LAYER_METADATA,
            # GeoPackage 1.3, not GDAL's default 1.4: QGIS 3.22's GDAL 3.6 (Debian 12)
            # warns that 1.4 "may only be partially supported".
            dataset_options=None if out.exists() else {"VERSION": "1.3"},
        )

    snd = s57.read_soundings(cell)
    snd = snd[_inside(snd[:, :2], box)]
    write("soundings", shapely.points(snd[:, :2]), "Point", {"depth": snd[:, 2]})
    for layer, name, field in (("coastline", "COALNE", None), ("contours", "DEPCNT", "VALDCO")):
        lines = s57.read_lines(cell, name, field)
        geoms, values = [], []
        for start, stop, value in zip(lines.parts[:-1], lines.parts[1:], lines.values):
            for piece in _inside_runs(lines.vertices[start:stop], box):
                geoms.append(shapely.linestrings(piece))
                values.append(value)
        attrs = {"valdco": np.asarray(values, dtype=np.float64)} if field else {}
        write(layer, np.asarray(geoms, dtype=object), "LineString", attrs)
    meta, _, wkb, data = pyogrio.raw.read(cell, layer="DRGARE")
    names = list(meta["fields"])
    channels = shapely.from_wkb(wkb)
    inside = shapely.within(channels, shapely.box(*box))
    write(
        "channels",
        channels[inside],
        "Polygon",
        {
            "drval1": np.asarray(data[names.index("DRVAL1")], dtype=np.float64)[inside],
            "drval2": np.asarray(data[names.index("DRVAL2")], dtype=np.float64)[inside],
            "objnam": np.asarray(
                [v or "" for v in data[names.index("OBJNAM")][inside]], dtype=object
            ),
        },
    )
    _, _, wkb, _ = pyogrio.raw.read(cell, layer="LNDARE")
    land = shapely.from_wkb(wkb)
    land = land[shapely.get_type_id(land) == 3]  # areas; LNDARE islets may be points
    land = shapely.clip_by_rect(land[shapely.intersects(land, shapely.box(*box))], *box)
    land = shapely.get_parts(land[~shapely.is_empty(land)])
    land = land[shapely.get_type_id(land) == 3]
    write("land", land, "Polygon")
    print(f"wrote {out}: {out.stat().st_size} bytes")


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
    write_gpkg(cell, out.with_name("cove_point.gpkg"))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "../shared/data/real/noaa-enc-us4md81m/US4MD81M.000")
