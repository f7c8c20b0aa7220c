"""Makes the synthetic harbour survey ``harbour.gpkg`` beside this script (deterministic).

    python sample_surveys/synthetic_harbour/make_survey.py

A 1 km × 0.8 km harbour basin in WGS 84 / UTM zone 18N (EPSG:32618), chart datum MLLW:

- ``soundings`` (Point, field ``depth``: metres positive down): multibeam-like survey
  lines every 25 m (north-south) with a sounding every 4 m, two east-west cross lines,
  and a handful of repeat soundings within 5 mm of another (the merge rule has work);
- ``breaklines`` (LineStringZ, Z = elevation positive up): the toes and crests of a dredged
  channel (toe at -12 m, crest at the natural seabed), and the toe of a quay wall;
- ``coastline`` (LineString): the shore along the south and the quay face in the east,
  one open line from the west edge to the north edge;
- ``land`` (Polygon): an island in the basin;
- ``boundary`` (Polygon): the survey limit.

The seabed is a smooth function (``seabed``), so tests can check interpolated depths
against it. Everything here is invented; licence: CC0.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ORIGIN = (370_000.0, 4_250_000.0)  # easting, northing of the local (0, 0)
CRS = "EPSG:32618"
CHANNEL_Y = 400.0  # channel centre line, local metres
TOE_HALF, CREST_HALF = 30.0, 55.0  # half widths of the channel floor and of its top
CHANNEL_DEPTH = 12.0
QUAY_X = 900.0  # the quay face runs north-south here, land east of it
ISLAND = (300.0, 620.0, 70.0, 40.0)  # centre x, y, semi-axes


def natural_depth(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Natural seabed, metres positive down: shoaling towards the southern shore."""
    return 1.0 + 9.0 * (1.0 - np.exp(-y / 250.0)) + 0.8 * np.sin(x / 90.0) * np.cos(y / 70.0)


def seabed(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Depth (positive down) with the dredged channel cut in: flat floor between the toes,
    linear side slopes up to the crests."""
    d = natural_depth(x, y)
    off = np.abs(y - CHANNEL_Y)
    in_channel = x <= QUAY_X
    floor = np.maximum(d, CHANNEL_DEPTH)
    t = np.clip((off - TOE_HALF) / (CREST_HALF - TOE_HALF), 0.0, 1.0)
    dredged = floor + t * (d - floor)
    return np.where(in_channel & (off < CREST_HALF), np.maximum(dredged, d), d)


def shore_y(x: np.ndarray) -> np.ndarray:
    return 30.0 + 12.0 * np.sin(x / 110.0)


def _in_island(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    cx, cy, ax, ay = ISLAND
    return ((x - cx) / ax) ** 2 + ((y - cy) / ay) ** 2 < 1.0


def soundings(rng: np.random.Generator) -> np.ndarray:
    lines = []
    for x0 in np.arange(10.0, QUAY_X, 25.0):
        y = np.arange(0.0, 800.0, 4.0)
        x = x0 + rng.normal(0.0, 0.3, len(y))
        lines.append(np.stack([x, y + rng.uniform(-0.2, 0.2, len(y))], axis=1))
    for y0 in (250.0, 650.0):
        x = np.arange(5.0, QUAY_X - 2.0, 4.0)
        lines.append(np.stack([x, y0 + rng.normal(0.0, 0.3, len(x))], axis=1))
    xy = np.concatenate(lines)
    x, y = xy[:, 0], xy[:, 1]
    wet = (y > shore_y(x) + 3.0) & (y < 795.0) & (x > 3.0) & (x < QUAY_X - 1.0)
    wet &= ~_in_island(x, y * 1.0) & ~_in_island(x, y + 3.0) & ~_in_island(x, y - 3.0)
    xy = xy[wet]
    # Repeat soundings 2-5 mm from an earlier one: merged by the 1 cm tolerance.
    repeat = rng.choice(len(xy), 12, replace=False)
    angle = rng.uniform(0.0, 2 * np.pi, 12)
    dist = rng.uniform(0.002, 0.005, 12)
    extra = xy[repeat] + np.stack([np.cos(angle), np.sin(angle)], axis=1) * dist[:, None]
    xy = np.concatenate([xy, extra])
    depth = seabed(xy[:, 0], xy[:, 1]) + rng.normal(0.0, 0.05, len(xy))
    return np.column_stack([xy, np.round(depth, 2)])


def channel_lines() -> list[np.ndarray]:
    """3-D lines (x, y, elevation up): the toes and the crests of the channel, and the
    toe of the quay wall (half a metre off its face)."""
    x = np.linspace(0.0, QUAY_X - 0.5, 61)
    out = []
    for off in (-TOE_HALF, TOE_HALF):
        y = np.full_like(x, CHANNEL_Y + off)
        out.append(np.column_stack([x, y, np.full_like(x, -CHANNEL_DEPTH)]))
    for off in (-CREST_HALF, CREST_HALF):
        y = np.full_like(x, CHANNEL_Y + off)
        out.append(np.column_stack([x, y, -seabed(x, y)]))
    y = np.linspace(60.0, 800.0, 38)
    x = np.full_like(y, QUAY_X - 0.5)
    out.append(np.column_stack([x, y, -seabed(x, y)]))
    return out


def coastline() -> np.ndarray:
    x = np.linspace(0.0, QUAY_X, 46)
    shore = np.column_stack([x, shore_y(x)])
    quay = np.array([[QUAY_X, 60.0], [QUAY_X, 800.0]])
    return np.concatenate([shore, quay])


def island() -> np.ndarray:
    cx, cy, ax, ay = ISLAND
    t = np.linspace(0.0, 2 * np.pi, 41)[:-1]
    ring = np.column_stack([cx + ax * np.cos(t), cy + ay * np.sin(t)])
    return np.concatenate([ring, ring[:1]])


def boundary() -> np.ndarray:
    return np.array([[0.0, 0.0], [1000.0, 0.0], [1000.0, 800.0], [0.0, 800.0], [0.0, 0.0]])


def _to_utm(xy: np.ndarray) -> np.ndarray:
    out = np.array(xy, dtype=np.float64)
    out[:, 0] += ORIGIN[0]
    out[:, 1] += ORIGIN[1]
    return out


def write(path: Path) -> None:
    import os

    # GDAL stamps the GeoPackage with the time of writing; a fixed stamp keeps the bytes
    # the same from run to run.
    os.environ["OGR_CURRENT_DATE"] = "2026-12-13T00:00:00.000Z"
    import pyogrio.raw
    import shapely

    rng = np.random.default_rng(20261213)
    snd = soundings(rng)
    if path.exists():
        path.unlink()

    def layer(name, geoms, fields: dict, geometry_type: str) -> None:
        pyogrio.raw.write(
            str(path),
            shapely.to_wkb(geoms, output_dimension=3 if geometry_type.endswith("Z") else 2),
            field_data=list(fields.values()),
            fields=list(fields),
            layer=name,
            driver="GPKG",
            geometry_type=geometry_type,
            crs=CRS,
            append=path.exists(),
            layer_options={"SPATIAL_INDEX": "NO"},
            # GeoPackage 1.3, not GDAL's default 1.4: QGIS 3.22's GDAL 3.6 (Debian 12)
            # warns that 1.4 "may only be partially supported".
            dataset_options=None if path.exists() else {"VERSION": "1.3"},
        )

    layer(
        "soundings",
        shapely.points(_to_utm(snd[:, :2])),
        {"depth": snd[:, 2], "line": np.arange(len(snd), dtype=np.int32) // 320},
        "Point",
    )
    lines = channel_lines()
    layer(
        "breaklines",
        np.array(
            [shapely.linestrings(np.column_stack([_to_utm(ln[:, :2]), ln[:, 2]])) for ln in lines]
        ),
        {
            "name": np.array(
                ["toe south", "toe north", "crest south", "crest north", "quay toe"], dtype=object
            )
        },
        "LineString Z",
    )
    layer(
        "coastline",
        np.array([shapely.linestrings(_to_utm(coastline()))]),
        {"name": np.array(["shore and quay"], dtype=object)},
        "LineString",
    )
    layer(
        "land",
        np.array([shapely.polygons(_to_utm(island()))]),
        {"name": np.array(["island"], dtype=object)},
        "Polygon",
    )
    layer(
        "boundary",
        np.array([shapely.polygons(_to_utm(boundary()))]),
        {"name": np.array(["survey limit"], dtype=object)},
        "Polygon",
    )
    print(f"{path}: {len(snd)} soundings, {len(lines)} breaklines, coastline, island, boundary")


if __name__ == "__main__":
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).with_name("harbour.gpkg")
    write(out)
