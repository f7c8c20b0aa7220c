"""One working CRS for a survey (pyproj), and its geodesic figures (GeographicLib).

The engine works in metres, so the working CRS is projected: ``crs`` when given; else the
CRS of the first soundings when that is projected; else (geographic soundings, e.g. an
S-57 cell in WGS 84) the UTM zone pyproj picks for the data's extent, on the soundings'
datum when EPSG has UTM zones for it (NAD83 → EPSG:269xx), else on WGS 84. Every input
is transformed with one vectorised ``Transformer.transform`` call (``always_xy=True``).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Union

import numpy as np

from ..errors import SurveyError
from ..survey import Lines, Points, Survey
from .layers import crs_string

Input = Union[Points, Lines]


def to_working_crs(soundings: list[Points], lines: list[Lines], crs: str | None = None) -> Survey:
    """Transform every input into one projected working CRS and bundle them as a Survey.

    An input without a CRS is refused (give the reader ``assume_crs``). Inputs that carry
    Z must agree on their vertical datum. ``Survey.notes`` says which CRS was chosen and
    warns when the data spans more than one UTM zone.
    """
    import pyproj

    inputs: list[Input] = [*soundings, *lines]
    if not soundings:
        raise SurveyError("no soundings given")
    crs_of = {id(item): _parse_crs(item) for item in inputs}
    notes: list[str] = []
    # The extent picks the UTM zone only for geographic soundings without --crs; otherwise
    # it only says whether the data spans several zones, and a cheap box around it does
    # (the exact extent is computed when that box spans several).
    pick_zone = crs is None and not crs_of[id(soundings[0])].is_projected
    lonlat_extent = _lonlat_extent(inputs, crs_of, exact=pick_zone)
    if not pick_zone and len(utm_zones(lonlat_extent)) > 1:
        lonlat_extent = _lonlat_extent(inputs, crs_of, exact=True)
    if crs is not None:
        target = _parse_user_crs(crs)
    elif crs_of[id(soundings[0])].is_projected:
        target = crs_of[id(soundings[0])]
    else:
        target = utm_crs(lonlat_extent, crs_of[id(soundings[0])])
        notes.append(
            f"geographic input projected to {target.name} ({crs_string(target)}) "
            "for the data's extent"
        )
    zones = utm_zones(lonlat_extent)
    if len(zones) > 1:
        notes.append(
            f"survey spans UTM zones {', '.join(str(z) for z in zones)}; working CRS {target.name}"
        )
    label = crs_string(target)
    transformers: dict[str, Any] = {}
    out: list[Input] = []
    for item in inputs:
        source = crs_of[id(item)]
        if source == target:
            out.append(dataclasses.replace(item, crs=label))
            continue
        key = source.to_wkt()
        if key not in transformers:
            transformers[key] = pyproj.Transformer.from_crs(source, target, always_xy=True)
        out.append(_transform(item, transformers[key], label))
    return Survey(
        soundings=[p for p in out if isinstance(p, Points)],
        lines=[line for line in out if isinstance(line, Lines)],
        crs=label,
        vertical_datum=_vertical_datum(inputs),
        notes=notes,
    )


def utm_crs(lonlat_extent: tuple[float, float, float, float], like: Any = None) -> Any:
    """The UTM CRS pyproj picks for ``(west, south, east, north)``: among the zones whose
    area of use meets the extent, the one holding its centre; on ``like``'s datum when
    EPSG has UTM zones for it, else WGS 84."""
    import pyproj
    from pyproj.aoi import AreaOfInterest
    from pyproj.database import query_utm_crs_info

    west, south, east, north = lonlat_extent
    area = AreaOfInterest(west, south, east, north)
    datum_names = ["WGS 84"]
    if like is not None and like.geodetic_crs is not None:
        datum_names.insert(0, like.geodetic_crs.name)
    centre_lon, centre_lat = (west + east) / 2, (south + north) / 2
    for datum in datum_names:
        found = query_utm_crs_info(datum_name=datum, area_of_interest=area)
        if not found:
            continue

        def holds_centre(info: Any) -> bool:
            use = info.area_of_use
            return use.west <= centre_lon <= use.east and use.south <= centre_lat <= use.north

        best = next((info for info in found if holds_centre(info)), found[0])
        return pyproj.CRS.from_authority(best.auth_name, best.code)
    raise SurveyError(f"no UTM zone for the extent {lonlat_extent}; pass --crs")


def utm_zones(lonlat_extent: tuple[float, float, float, float]) -> list[int]:
    """UTM zone numbers (1…60) spanned by the extent's longitudes."""
    west, _, east, _ = lonlat_extent

    def zone(lon: float) -> int:
        return int(np.clip(np.floor((lon + 180.0) / 6.0) + 1, 1, 60))

    return list(range(zone(west), zone(east) + 1))


def geodesic_summary(survey: Survey) -> dict[str, Any]:
    """Geodesic figures for the report, on the working CRS's ellipsoid (GeographicLib via
    ``pyproj.Geod``): ``west``/``south``/``east``/``north`` (degrees, every input),
    ``area_m2`` and ``perimeter_m`` of the soundings' convex hull (its bounding box when
    the hull is degenerate), ``area_of`` saying which, and ``utm_zones``."""
    import pyproj
    import shapely

    if survey.crs is None:
        raise SurveyError("survey has no CRS")
    crs = pyproj.CRS.from_user_input(survey.crs)
    geographic = crs.geodetic_crs
    to_lonlat = pyproj.Transformer.from_crs(crs, geographic, always_xy=True)
    everything = [item.xy for item in (*survey.soundings, *survey.lines) if len(item.xy)]
    xy = np.concatenate(everything)
    lon, lat = to_lonlat.transform(xy[:, 0], xy[:, 1])
    extent = (float(np.min(lon)), float(np.min(lat)), float(np.max(lon)), float(np.max(lat)))
    soundings = _hull_candidates(np.concatenate([p.xy for p in survey.soundings]))
    # Coordinates far outside any CRS (1e300) overflow in GEOS; the engine refuses them in
    # one line naming the point, so numpy's warning about it would only be noise.
    with np.errstate(all="ignore"):
        hull = shapely.convex_hull(shapely.multipoints(soundings))
    area_of = "convex hull"
    if shapely.get_type_id(hull) != 3:  # Point or LineString: collinear soundings
        hull = shapely.box(*shapely.bounds(hull))
        area_of = "bounding box"
    ring = shapely.get_coordinates(shapely.get_exterior_ring(hull))
    hull_lon, hull_lat = to_lonlat.transform(ring[:, 0], ring[:, 1])
    geod = crs.get_geod() or pyproj.Geod(ellps="WGS84")
    area, perimeter = geod.polygon_area_perimeter(hull_lon, hull_lat)
    west, south, east, north = extent
    return {
        "west": west,
        "south": south,
        "east": east,
        "north": north,
        "area_m2": abs(float(area)),
        "perimeter_m": float(perimeter),
        "area_of": f"soundings' {area_of}",
        "utm_zones": utm_zones(extent),
        "ellipsoid": geographic.ellipsoid.name if geographic.ellipsoid else None,
    }


# --- helpers ------------------------------------------------------------------------------


def _hull_candidates(xy: np.ndarray) -> np.ndarray:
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


def _parse_crs(item: Input) -> Any:
    import pyproj

    if item.crs is None:
        raise SurveyError(f"{item.source}: no CRS; pass --assume-crs")
    try:
        return pyproj.CRS.from_user_input(item.crs)
    except pyproj.exceptions.CRSError as exc:
        raise SurveyError(f"{item.source}: unusable CRS: {exc}") from None


def _parse_user_crs(crs: str) -> Any:
    import pyproj

    try:
        target = pyproj.CRS.from_user_input(crs)
    except pyproj.exceptions.CRSError as exc:
        raise SurveyError(f"--crs {crs}: not a CRS: {exc}") from None
    if not target.is_projected:
        raise SurveyError(f"--crs {crs}: the working CRS must be projected (metres)")
    return target


#: Points per side of a projected bounding box for :func:`_lonlat_extent`'s cheap box,
#: and the margin (degrees, about a centimetre) that covers the sampling between them.
_BOX_SAMPLES = 64
_BOX_MARGIN = 1e-7


def _lonlat_extent(
    inputs: list[Input], crs_of: dict[int, Any], *, exact: bool = True
) -> tuple[float, ...]:
    """(west, south, east, north) of every input in degrees on its own datum (the datum
    shift is far below what choosing a UTM zone needs).

    Not ``exact``: for projected inputs, the longitudes and latitudes of the boundary of
    their projected bounding box (sampled, plus a margin) instead of every vertex. That
    box contains the vertices' extent: a coordinate of a smooth invertible map has no
    extreme inside a region, only on its boundary. A million soundings then cost nothing
    instead of a tenth of a second.
    """
    import pyproj

    boxes = []
    for item in inputs:
        if len(item.xy) == 0:
            continue
        source = crs_of[id(item)]
        x, y = item.xy[:, 0], item.xy[:, 1]
        if not source.is_geographic:
            to_lonlat = pyproj.Transformer.from_crs(source, source.geodetic_crs, always_xy=True)
            if not exact:
                x, y = _box_boundary(x, y)
            x, y = to_lonlat.transform(x, y)
            if not exact:
                if not (np.isfinite(x).all() and np.isfinite(y).all()):
                    return _lonlat_extent(inputs, crs_of, exact=True)
                x = np.array([x.min() - _BOX_MARGIN, x.max() + _BOX_MARGIN])
                y = np.array([y.min() - _BOX_MARGIN, y.max() + _BOX_MARGIN])
        boxes.append((np.nanmin(x), np.nanmin(y), np.nanmax(x), np.nanmax(y)))
    box = np.asarray(boxes, dtype=np.float64)
    return (
        float(box[:, 0].min()),
        float(box[:, 1].min()),
        float(box[:, 2].max()),
        float(box[:, 3].max()),
    )


def _box_boundary(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points along the boundary of the bounding box of (x, y), corners included."""
    x0, x1, y0, y1 = np.nanmin(x), np.nanmax(x), np.nanmin(y), np.nanmax(y)
    t = np.linspace(0.0, 1.0, _BOX_SAMPLES)
    along_x, along_y = x0 + t * (x1 - x0), y0 + t * (y1 - y0)
    bx = np.concatenate([along_x, along_x, np.full_like(t, x0), np.full_like(t, x1)])
    by = np.concatenate([np.full_like(t, y0), np.full_like(t, y1), along_y, along_y])
    return bx, by


def _transform(item: Input, transformer: Any, label: str | None) -> Input:
    x, y = transformer.transform(item.xy[:, 0], item.xy[:, 1])
    xy = np.ascontiguousarray(np.column_stack([x, y]), dtype=np.float64)
    bad = ~np.isfinite(xy).all(axis=1)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        feature = item.fid[first] if isinstance(item, Points) else item.fid[_part_of(item, first)]
        raise SurveyError(
            f"{item.source}: feature {feature}: coordinates outside the working CRS's domain"
        )
    return dataclasses.replace(item, xy=xy, crs=label)


def _part_of(lines: Lines, vertex: int) -> int:
    return int(np.searchsorted(lines.parts, vertex, side="right") - 1)


def _vertical_datum(inputs: list[Input]) -> str | None:
    """The one vertical datum of the inputs that carry Z; disagreeing datums are refused."""
    stated = {}
    for item in inputs:
        if item.vertical_datum and not np.isnan(item.z).all():
            stated.setdefault(item.vertical_datum, item.source)
    if len(stated) > 1:
        listed = ", ".join(f"{source}: {datum}" for datum, source in stated.items())
        raise SurveyError(f"inputs are on different vertical datums ({listed})")
    return next(iter(stated), None)
