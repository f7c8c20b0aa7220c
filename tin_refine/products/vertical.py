"""The vertical CRS of a product: gravity-related height, positive up, above the survey's
vertical datum, so that a reader gets the sign from the CRS and not only from a tag.

EPSG has height CRSs for few tidal datums (``MSL height``, EPSG:5714) and depth CRSs for
many (``MLLW depth``, EPSG:5866, axis down). Products here store elevation positive up,
so a depth CRS would be wrong: for a datum with only a depth CRS in EPSG, a height CRS is
built on that CRS's datum (keeping the datum's EPSG id), with the axis
``gravity-related height (H)``, up. An unknown datum name gives a vertical CRS on a datum
of that name, without an id. Needs pyproj; without it (inside QGIS, say) there is no
vertical CRS and the products carry the datum as a tag only.
"""

from __future__ import annotations

import re
from functools import lru_cache

#: Common abbreviations the EPSG names use (``MLLW depth``), by the words they stand for.
_ABBREVIATIONS = {
    "meanlowerlowwater": "MLLW",
    "meanlowwater": "MLW",
    "meanlowwatersprings": "MLWS",
    "meanlowerlowwatersprings": "MLLWS",
    "lowestastronomicaltide": "LAT",
    "meansealevel": "MSL",
    "meanhighwater": "MHW",
    "meanhigherhighwater": "MHHW",
}


def _key(name: str) -> str:
    return re.sub(r"[^a-z0-9]", "", name.lower())


@lru_cache(maxsize=64)
def vertical_wkt2(datum: str | None) -> str | None:
    """WKT2 of the height CRS above ``datum`` (see the module notes), or ``None``."""
    if not datum or _key(datum) in ("", "unknown"):
        return None
    try:
        import pyproj
        from pyproj.database import query_crs_info
    except ImportError:
        return None
    short = _ABBREVIATIONS.get(_key(datum), datum.strip())
    names = {i.name.lower(): i for i in query_crs_info("EPSG", pj_types=["VERTICAL_CRS"])}
    height = names.get(f"{short} height".lower())
    if height is not None:
        return pyproj.CRS.from_epsg(int(height.code)).to_wkt("WKT2_2019")
    depth = names.get(f"{short} depth".lower())
    if depth is not None:
        d = pyproj.CRS.from_epsg(int(depth.code)).datum
        ident = d.to_json_dict().get("id") or {}
        datum_id = f',ID["{ident["authority"]}",{ident["code"]}]' if ident else ""
        datum_wkt = f'VDATUM["{d.name}"{datum_id}]'
    else:
        datum_wkt = f'VDATUM["{datum.strip()}"]'
    name = f"{short} height".replace('"', "'")
    return (
        f'VERTCRS["{name}",{datum_wkt},CS[vertical,1],'
        'AXIS["gravity-related height (H)",up,LENGTHUNIT["metre",1]]]'
    )


def vertical_wkt1(datum: str | None) -> str:
    """WKT1 ``VERT_CS`` with ``AXIS["gravity-related height",UP]`` (what BAG's metadata
    takes); a datum-only ``VERT_CS`` without pyproj."""
    wkt2 = vertical_wkt2(datum)
    if wkt2 is not None:
        import pyproj

        wkt1 = pyproj.CRS.from_wkt(wkt2).to_wkt("WKT1_GDAL")
        if "AXIS[" not in wkt1:
            wkt1 = wkt1[:-1] + ',AXIS["gravity-related height",UP]]'
        return wkt1
    name = (datum or "unknown").replace('"', "'")
    return (
        f'VERT_CS["{name} height",VERT_DATUM["{name}",2005],UNIT["metre",1],'
        'AXIS["gravity-related height",UP]]'
    )


def compound_wkt(horizontal: str | None, datum: str | None) -> str | None:
    """WKT2 of ``horizontal`` + the height CRS above ``datum``; ``None`` without either
    (or pyproj)."""
    vertical = vertical_wkt2(datum)
    if not horizontal or vertical is None:
        return None
    import pyproj

    h = pyproj.CRS.from_user_input(horizontal)
    if h.is_compound:
        return h.to_wkt("WKT2_2019")
    compound = pyproj.CRS.from_json_dict(
        {
            "type": "CompoundCRS",
            "name": f"{h.name} + {pyproj.CRS.from_wkt(vertical).name}",
            "components": [h.to_json_dict(), pyproj.CRS.from_wkt(vertical).to_json_dict()],
        }
    )
    return compound.to_wkt("WKT2_2019")


def horizontal_crs(crs: str | None) -> str | None:
    """The horizontal part of ``crs`` as ``AUTHORITY:code`` where it has one (else its
    WKT2): what a compound CRS a product stores (GeoPackage, GeoTIFF) reads back as for
    the code that works in the plane. Other CRSs, and any without pyproj, unchanged."""
    if not crs or re.fullmatch(r"[A-Za-z]+:\w+", crs):
        return crs
    try:
        import pyproj

        parsed = pyproj.CRS.from_user_input(crs)
    except Exception:  # noqa: BLE001 - pyproj missing or a CRS it cannot read: as given
        return crs
    if not parsed.is_compound:
        return crs
    h = parsed.sub_crs_list[0]
    authority = h.to_authority(min_confidence=70)
    return f"{authority[0]}:{authority[1]}" if authority else h.to_wkt("WKT2_2019")
