"""One projected working CRS for a survey, with QGIS's own PROJ (the twin of
``tin_refine.io.crs``, which uses pyproj for the command line).

The rule is the command line's: the CRS asked for (it must be projected); else the CRS of
the first soundings when it is projected; else (geographic soundings, e.g. a chart in
WGS 84) the UTM zone of the centre of the data's longitude/latitude extent, on the
soundings' datum when QGIS's CRS database has UTM zones for it (NAD83 → EPSG:269zz,
ETRS89 → EPSG:258zz), else WGS 84 (EPSG:326zz north, 327zz south): the zone pyproj picks
for the command line on the same data. Every input is transformed with one
``QgsCoordinateTransform`` per source CRS, applied to a whole layer's coordinates at once.
"""

from __future__ import annotations

import dataclasses
import sqlite3
from typing import Union

import numpy as np
from qgis.core import (
    QgsApplication,
    QgsCoordinateReferenceSystem,
    QgsCoordinateTransform,
    QgsCoordinateTransformContext,
    QgsCsException,
    QgsLineString,
    QgsPoint,
)

from tin_refine import crs_rules
from tin_refine.errors import SurveyError
from tin_refine.survey import Lines, Points, Survey

from .reader import crs_label, wkb_xyz

Input = Union[Points, Lines]
WGS84 = "EPSG:4326"


def to_working_crs(
    soundings: list[tuple[Points, QgsCoordinateReferenceSystem]],
    lines: list[tuple[Lines, QgsCoordinateReferenceSystem]],
    context: QgsCoordinateTransformContext,
    crs: QgsCoordinateReferenceSystem | None = None,
) -> tuple[Survey, QgsCoordinateReferenceSystem]:
    """Every input transformed into one projected working CRS, as a :class:`Survey`, and
    that CRS. An input without a CRS is refused; inputs carrying Z must agree on their
    vertical datum. ``Survey.notes`` says which CRS was chosen and warns when the data
    spans more than one UTM zone."""
    if not soundings:
        raise SurveyError("no soundings given")
    inputs = [*soundings, *lines]
    for item, item_crs in inputs:
        if item_crs is None or not item_crs.isValid():
            raise SurveyError(f"{item.source}: no CRS; set the layer's CRS")
    extent = lonlat_extent(inputs, context)
    first_crs = soundings[0][1]
    asked = crs is not None and crs.isValid()
    how = crs_rules.choice(
        asked,
        asked and not crs.isGeographic(),
        not first_crs.isGeographic(),
        f"CRS {crs.authid() or crs.description()}" if asked else "",
    )
    target = {"asked": crs, "first": first_crs}.get(how) or utm_crs(extent, first_crs)
    label = crs_label(target)
    notes = crs_rules.notes(how, target.description(), label, utm_zones(extent))
    out: list[Input] = []
    for item, source in inputs:
        if source == target:
            out.append(dataclasses.replace(item, crs=label))
        else:
            transform = QgsCoordinateTransform(source, target, context)
            out.append(_transform(item, transform, label))
    survey = Survey(
        soundings=[p for p in out if isinstance(p, Points)],
        lines=[ln for ln in out if isinstance(ln, Lines)],
        crs=label,
        vertical_datum=vertical_datum([item for item, _ in inputs]),
        notes=notes,
    )
    return survey, target


def utm_crs(
    extent: tuple[float, float, float, float], like: QgsCoordinateReferenceSystem | None = None
) -> QgsCoordinateReferenceSystem:
    """The UTM zone holding the centre of ``(west, south, east, north)``, on ``like``'s
    datum when the CRS database has that zone for it, else on WGS 84."""
    code = crs_rules.wgs84_utm_code(extent)
    if like is not None and like.isValid():
        datum = like.description()
        if datum and datum != "WGS 84":
            hemisphere = "N" if code < 32700 else "S"
            found = _by_name(f"{datum} / UTM zone {code % 100}{hemisphere}")
            if found is not None:
                return found
    return QgsCoordinateReferenceSystem(f"EPSG:{code}")


utm_zones = crs_rules.utm_zones


def lonlat_extent(
    inputs: list[tuple[Input, QgsCoordinateReferenceSystem]],
    context: QgsCoordinateTransformContext,
) -> tuple[float, float, float, float]:
    """(west, south, east, north) of every input in degrees (WGS 84: the datum shift is
    far below what choosing a UTM zone needs)."""
    wgs84 = QgsCoordinateReferenceSystem(WGS84)
    boxes = []
    for item, source in inputs:
        if len(item.xy) == 0:
            continue
        xy = item.xy
        if not source.isGeographic():
            xy = transform_xy(xy, QgsCoordinateTransform(source, wgs84, context))
        boxes.append(
            (np.nanmin(xy[:, 0]), np.nanmin(xy[:, 1]), np.nanmax(xy[:, 0]), np.nanmax(xy[:, 1]))
        )
    return crs_rules.union_box(boxes)


def transform_xy(xy: np.ndarray, transform: QgsCoordinateTransform) -> np.ndarray:
    """(n, 2) coordinates through ``transform`` in one call (a QgsLineString transformed in
    C++), NaN where a point cannot be transformed."""
    if len(xy) == 0:
        return np.empty((0, 2))
    if len(xy) == 1:
        xy = np.vstack([xy, xy])
        return transform_xy(xy, transform)[:1]
    line = QgsLineString(xy[:, 0].tolist(), xy[:, 1].tolist())
    try:
        line.transform(transform)
    except QgsCsException:
        return _transform_each(xy, transform)
    return np.ascontiguousarray(wkb_xyz(bytes(line.asWkb()))[:, :2])


def _transform_each(xy: np.ndarray, transform: QgsCoordinateTransform) -> np.ndarray:
    """Point by point, so the failing points are known (only after a failed batch)."""
    out = np.full(xy.shape, np.nan)
    for i, (x, y) in enumerate(xy):
        point = QgsPoint(float(x), float(y))
        try:
            point.transform(transform)
        except QgsCsException:
            continue
        out[i] = point.x(), point.y()
    return out


vertical_datum = crs_rules.vertical_datum


# --- helpers --------------------------------------------------------------------------------


def _by_name(description: str) -> QgsCoordinateReferenceSystem | None:
    """The non-deprecated EPSG CRS of that exact name in QGIS's CRS database, if any."""
    try:
        with sqlite3.connect(
            f"file:{QgsApplication.srsDatabaseFilePath()}?mode=ro", uri=True
        ) as db:
            row = db.execute(
                "SELECT auth_name, auth_id FROM tbl_srs WHERE description = ? AND "
                "deprecated = 0 AND auth_name = 'EPSG' ORDER BY CAST(auth_id AS INTEGER) LIMIT 1",
                (description,),
            ).fetchone()
    except sqlite3.Error:
        row = None
    if row is None:
        return None
    found = QgsCoordinateReferenceSystem(f"{row[0]}:{row[1]}")
    return found if found.isValid() and not found.isGeographic() else None


def _transform(item: Input, transform: QgsCoordinateTransform, label: str | None) -> Input:
    xy = transform_xy(np.asarray(item.xy, dtype=np.float64), transform)
    bad = ~np.isfinite(xy).all(axis=1)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        if isinstance(item, Points):
            feature = item.fid[first]
        else:
            feature = item.fid[int(np.searchsorted(item.parts, first, side="right") - 1)]
        raise SurveyError(
            f"{item.source}: feature {feature}: coordinates outside the working CRS's domain"
        )
    return dataclasses.replace(item, xy=np.ascontiguousarray(xy, dtype=np.float64), crs=label)


def geodesic_summary(
    survey: Survey, target: QgsCoordinateReferenceSystem, context: QgsCoordinateTransformContext
) -> dict:
    """The report's geodesic figures, as the command line gives them
    (``tin_refine.io.crs.geodesic_summary``), on the working CRS's ellipsoid with QGIS's
    own geodesic code (``QgsDistanceArea``): the extent in degrees, the area and perimeter
    of the soundings' convex hull (its bounding box when the hull is degenerate)."""
    from qgis.core import QgsDistanceArea, QgsGeometry, QgsPointXY

    from tin_refine.coast_closure import convex_hull

    geographic = QgsCoordinateReferenceSystem(target.geographicCrsAuthId() or WGS84)
    to_lonlat = QgsCoordinateTransform(target, geographic, context)
    everything = [item.xy for item in (*survey.soundings, *survey.lines) if len(item.xy)]
    lonlat = transform_xy(np.concatenate(everything), to_lonlat)
    extent = (
        float(np.nanmin(lonlat[:, 0])),
        float(np.nanmin(lonlat[:, 1])),
        float(np.nanmax(lonlat[:, 0])),
        float(np.nanmax(lonlat[:, 1])),
    )
    hull = convex_hull(np.concatenate([p.xy for p in survey.soundings]))
    area_of = "convex hull"
    if len(hull) < 3:
        (x0, y0), (x1, y1) = hull.min(axis=0), hull.max(axis=0)
        hull = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
        area_of = "bounding box"
    ring = [QgsPointXY(float(x), float(y)) for x, y in hull]
    polygon = QgsGeometry.fromPolygonXY([ring + ring[:1]])
    measure = QgsDistanceArea()
    measure.setSourceCrs(target, context)
    measure.setEllipsoid(target.ellipsoidAcronym() or "WGS84")
    return crs_rules.geodesic_figures(
        extent,
        measure.measureArea(polygon),
        measure.measurePerimeter(polygon),
        area_of,
        measure.ellipsoid(),
    )
