"""Makes ``coast_cut.gpkg`` beside this script from NOAA ENC cell US4MD81M (see README.md):

    python tests/data/noaa_coalne_cut/make_cut.py ../shared/data/real/noaa-enc-us4md81m/US4MD81M.000

The cell's coastline (COALNE, merged where its edges meet end to end) and land areas
(LNDARE polygons) clipped to a small box on the Magothy River's shore (north-west of the cell)
that the coastline crosses 20 times, in the chart's CRS (EPSG:4326). Deterministic: the same cell gives the same bytes.
"""

from __future__ import annotations

import sys
from pathlib import Path

#: lon/lat box (west, south, east, north): 2.6 km x 3.3 km, a quarter of it land, where
#: every end of the clipped coastline lies on the box (COALNE alone bounds the land there).
BOX = (-76.50, 38.90, -76.47, 38.93)
ISSUE_DATE = "2025-09-23T00:00:00Z"  # the cell's issue date, as the file's timestamps


def main(cell: str, out: Path) -> None:
    import pyogrio
    import pyogrio.raw
    import shapely

    pyogrio.set_gdal_config_options({"OGR_CURRENT_DATE": ISSUE_DATE})
    box = shapely.box(*BOX)
    _, _, wkb, _ = pyogrio.raw.read(cell, layer="COALNE")
    coast = shapely.from_wkb(wkb)
    coast = shapely.line_merge(shapely.union_all(coast[~shapely.is_missing(coast)]))
    coast = shapely.get_parts(shapely.intersection(coast, box))
    coast = coast[shapely.get_type_id(coast) == 1]
    _, _, wkb, _ = pyogrio.raw.read(cell, layer="LNDARE")
    land = shapely.from_wkb(wkb)
    land = land[shapely.get_type_id(land) == 3]
    land = shapely.get_parts(shapely.intersection(shapely.union_all(land), box))
    land = land[shapely.get_type_id(land) == 3]
    out.unlink(missing_ok=True)
    for layer, geoms, kind in (("coastline", coast, "LineString"), ("land", land, "Polygon")):
        pyogrio.raw.write(
            str(out),
            shapely.to_wkb(geoms),
            [],
            [],
            layer=layer,
            driver="GPKG",
            geometry_type=kind,
            crs="EPSG:4326",
            append=out.exists(),
            dataset_options=None if out.exists() else {"VERSION": "1.3"},
        )
    print(
        f"{out}: {len(coast)} coastline lines, "
        f"{len(shapely.get_coordinates(coast))} vertices; {len(land)} land polygons"
    )


if __name__ == "__main__":
    main(sys.argv[1], Path(__file__).with_name("coast_cut.gpkg"))
