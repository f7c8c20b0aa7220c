"""The working-CRS rules both front ends apply, without pyproj or QGIS (numpy only).

The engine works in metres, so the working CRS is projected: the one asked for (refused
when geographic); else the first soundings' CRS when it is projected; else the UTM zone of
the data's extent. Each front end finds the CRS objects with its own library (pyproj on the
command line, QGIS's PROJ in the plugin); what the rule decides, the notes it leaves in the
report and the vertical-datum check are here, once.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .errors import SurveyError


def choice(asked: bool, asked_projected: bool, first_projected: bool, asked_name: str) -> str:
    """Which CRS the survey is worked in: ``"asked"``, ``"first"`` (the first soundings')
    or ``"utm"``. An asked geographic CRS is refused in one line."""
    if asked:
        if not asked_projected:
            raise SurveyError(f"{asked_name}: the working CRS must be projected (metres)")
        return "asked"
    return "first" if first_projected else "utm"


def utm_zone(lon: float) -> int:
    """The UTM zone (1…60) of a longitude."""
    # numpy's floor and clip: a longitude of inf (a coordinate out of any CRS, refused
    # later naming its point) still gives a zone.
    return int(np.clip(np.floor((lon + 180.0) / 6.0) + 1, 1, 60))


def utm_zones(lonlat_extent: tuple[float, float, float, float]) -> list[int]:
    """UTM zone numbers (1…60) spanned by the extent's longitudes."""
    west, _, east, _ = lonlat_extent
    return list(range(utm_zone(west), utm_zone(east) + 1))


def union_box(boxes: list[tuple[float, float, float, float]]) -> tuple[float, ...]:
    """``(west, south, east, north)`` holding every box."""
    box = np.asarray(boxes, dtype=np.float64)
    return (
        float(box[:, 0].min()),
        float(box[:, 1].min()),
        float(box[:, 2].max()),
        float(box[:, 3].max()),
    )


def wgs84_utm_code(lonlat_extent: tuple[float, float, float, float]) -> int:
    """EPSG code of the WGS 84 UTM zone holding the extent's centre (326zz / 327zz)."""
    west, south, east, north = lonlat_extent
    zone = utm_zone((west + east) / 2.0)
    return (32600 if (south + north) / 2.0 >= 0 else 32700) + zone


def notes(how: str, name: str, label: str | None, zones: list[int]) -> list[str]:
    """The report's notes on the working CRS ``name`` (``label``: its authority code)."""
    out = []
    if how == "utm":
        out.append(f"geographic input projected to {name} ({label}) for the data's extent")
    if len(zones) > 1:
        out.append(f"survey spans UTM zones {', '.join(str(z) for z in zones)}; working CRS {name}")
    return out


def vertical_datum(inputs: list[Any]) -> str | None:
    """The one vertical datum of the inputs that carry Z; disagreeing datums are refused."""
    stated: dict[str, str] = {}
    for item in inputs:
        if item.vertical_datum and not np.isnan(item.z).all():
            stated.setdefault(item.vertical_datum, item.source)
    if len(stated) > 1:
        listed = ", ".join(f"{source}: {datum}" for datum, source in stated.items())
        raise SurveyError(f"inputs are on different vertical datums ({listed})")
    return next(iter(stated), None)


def geodesic_figures(
    extent: tuple[float, ...], area: float, perimeter: float, area_of: str, ellipsoid: Any
) -> dict[str, Any]:
    """The report's ``geodesic`` entry: the extent in degrees, the area and perimeter of
    the soundings' hull (``area_of`` says which figure it is) on ``ellipsoid``."""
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
        "ellipsoid": ellipsoid,
    }
