"""Raster writers for a :class:`~tin_refine.products.grid.Grid`; every one atomic.

Formats (chosen by extension, or by ``format=``):

``cog`` (``.tif``/``.tiff``, the default for them) and ``tif``
    Cloud-Optimized GeoTIFF (GDAL's COG driver: tiled, DEFLATE, overviews by nearest
    neighbour) or, with ``--format tif``, a plain tiled GeoTIFF, written with rasterio.
    Four float32 bands in one file: 1 ``elevation`` (metres, positive up), 2
    ``uncertainty`` (metres, 95 %, total), 3 ``flag`` (:data:`~.grid.FLAG_LEGEND`), 4
    ``interpolation_uncertainty`` (metres, 95 %, its interpolation part) and, when the TIN
    knows each vertex's input, 5 ``contributor`` (the input each cell leans on: the owning
    triangle's corner nearest the cell's centre), its names in the ``CONTRIBUTORS`` tag and
    in GDAL's raster attribute table beside the file (``.tif.aux.xml``). One file rather
    than sidecars so the flag cannot be separated from its surface; float32 because a
    TIFF's bands share one type. Nodata is NaN in every band (a finite sentinel such as
    -9999 is a plausible ocean elevation). Pixel-is-area (``AREA_OR_POINT=Area``). The CRS
    is compound: the horizontal CRS plus a vertical one, gravity-related height positive
    up above the vertical datum (:mod:`tin_refine.products.vertical`); the dataset tags
    state ``Z_POSITIVE=up``, ``VERTICAL_DATUM``, the uncertainty model and the flag values.
``bag`` (``.bag``)
    Bathymetry Attributed Grid through GDAL's BAG driver (``Create``, GDAL >= 3.2; the
    GDAL in rasterio's wheels has it): band 1 elevation positive up, band 2 the total
    uncertainty (``productUncert``), nodata 1 000 000 (BAG's) in both, also for
    extrapolated cells (a BAG cell needs an uncertainty). The vertical CRS is a
    ``VERT_CS`` with ``AXIS["gravity-related height",UP]``. The ISO 19139 metadata the
    driver builds holds the abstract, process step (with the uncertainty model: the
    interpolation part has no BAG layer, it is described there), citation, contact and
    legal constraints from :class:`ProductMetadata`.
``s102`` (``.h5``)
    IHO S-102 edition 3.0 (``INT.IHO.S-102.3.0.0``) through h5py, laid out as s100py
    writes it: depth positive down, fill value 1 000 000, a WGS 84 / UTM CRS (EPSG
    326xx/327xx in the root's ``horizontalCRS``),
    ``BathymetryCoverage/BathymetryCoverage.01/Group_001/values`` (compound ``depth``,
    ``uncertainty``: the total; rows south to north), ``axisNames``, and
    ``QualityOfBathymetryCoverage`` whose id grid marks measured-adjacent (1) and
    interpolated (2) cells, described in its ``featureAttributeTable`` (only
    measured-adjacent cells are assessed as surveyed). Extrapolated cells are fill values.
    S-102 has no place for the interpolation part; the ISO 19115-3 discovery metadata
    beside it (``MD_<name>.XML``, named in the root's ``metadata`` attribute;
    :mod:`tin_refine.products.s100_metadata`) describes the model. Compared with a file
    s100py 2.0.1 writes for the same grid (``tests/test_s102_s100py.py``): the same
    groups, datasets and attribute types, strings variable-length, bounds float32 (the
    instances' in CRS units at the cells' outer edges), ``extent`` as s100py writes it.
    Kept apart on purpose: ``horizontalPositionUncertainty``/``verticalUncertainty`` are
    -1.0 (S-100's "unknown", where s100py leaves 0.0), ``timePoint`` is the creation time
    (s100py writes ``10101T000000Z``), ``issueTime`` is given, and the quality coverage
    has its ``featureAttributeTable`` (S-102 3.0 requires it with the id grid).
``nc`` (``.nc``)
    CF-1.8 netCDF (classic 64-bit-offset format, written directly by numpy, so no netCDF
    library is needed), GMT-readable, pixel-registered (``node_offset = 1``, so GMT's
    region is the cells' edges as GDAL's): variables ``x``, ``y`` (cell centres, y increasing),
    ``z`` = elevation positive up first (GMT reads it; GDAL as ``NETCDF:file:z``), then
    ``uncertainty``, ``interpolation_uncertainty`` (95 %) and ``flag`` (CF flag values),
    NaN fill, the CRS as a CF grid mapping ``crs`` with its
    projection parameters and WKT (``crs_wkt``, compound with the vertical CRS). Beside it
    ``<stem>_std.nc``, the same grid of the 1-σ standard deviation
    (``uncertainty / 1.96``) for terrain-relative navigation: GMT reads one z per file.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import re
import struct
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from ..errors import OutputError
from ..io.atomic import atomic_path, check_output
from .grid import (
    FLAG_EXTRAPOLATED,
    FLAG_INTERPOLATED,
    FLAG_LEGEND,
    FLAG_MEASURED,
    FLAG_NODATA,
    Grid,
)
from .metadata import ProductMetadata
from .s100_metadata import discovery_path
from .vertical import compound_wkt, vertical_wkt1

FORMATS = ("tif", "cog", "bag", "s102", "nc")
_EXTENSIONS = {".tif": "cog", ".tiff": "cog", ".bag": "bag", ".h5": "s102", ".nc": "nc"}

#: Fill value of BAG and S-102 (both specifications fix it).
BAG_NODATA = 1_000_000.0
S102_FILL = 1_000_000.0


def grid_format(path: str | os.PathLike[str], format: str | None = None) -> str:
    """The format of ``path``: ``format`` if given, else by its extension."""
    if format is not None:
        if format not in FORMATS:
            raise OutputError(f"unknown raster format {format!r}; one of {', '.join(FORMATS)}")
        return format
    suffix = Path(path).suffix.lower()
    if suffix not in _EXTENSIONS:
        raise OutputError(
            f"{path}: cannot tell the raster format from {suffix or 'no extension'!r}; "
            "use .tif, .bag, .h5 (S-102) or .nc, or --format"
        )
    return _EXTENSIONS[suffix]


def output_paths(path: str | os.PathLike[str], format: str) -> list[Path]:
    """Every file the writer of ``format`` may create for ``path`` (a GeoTIFF's table of
    contributors is GDAL's ``.aux.xml`` beside it, written when the grid has them)."""
    path = Path(path)
    if format == "nc":
        return [path, std_path(path)]
    if format == "s102":
        return [path, discovery_path(path)]
    if format in ("tif", "cog"):
        return [path, rat_path(path)]
    return [path]


def rat_path(path: str | os.PathLike[str]) -> Path:
    """``dem.tif`` → ``dem.tif.aux.xml``, where GDAL reads a GeoTIFF's attribute tables."""
    path = Path(path)
    return path.with_name(path.name + ".aux.xml")


def std_path(path: str | os.PathLike[str]) -> Path:
    """``out.nc`` → ``out_std.nc``."""
    path = Path(path)
    return path.with_name(f"{path.stem}_std{path.suffix or '.nc'}")


def check_grid_outputs(
    path: str | os.PathLike[str],
    format: str | None = None,
    inputs: Iterable[str | os.PathLike[str]] = (),
    overwrite: bool = False,
) -> str:
    """Refuse bad outputs before any work; returns the format."""
    fmt = grid_format(path, format)
    for out in output_paths(path, fmt):
        check_output(out, [Path(p) for p in inputs], overwrite)
    return fmt


def write_grid(
    grid: Grid,
    path: str | os.PathLike[str],
    *,
    format: str | None = None,
    overwrite: bool = False,
    inputs: Iterable[str | os.PathLike[str]] = (),
    metadata: ProductMetadata | None = None,
) -> list[Path]:
    """Write ``grid`` to ``path`` in ``format`` (default: by extension); returns the files
    written. Atomic, refuses to replace an existing file without ``overwrite`` and never
    writes over one of ``inputs``. ``metadata`` fills the BAG's and S-102's citation,
    contact and licence, the netCDF's institution, creator, licence and time coverage and
    the GeoTIFF's description, artist and copyright tags."""
    fmt = check_grid_outputs(path, format, inputs, overwrite)
    writer = {
        "tif": write_geotiff,
        "cog": write_cog,
        "bag": write_bag,
        "s102": write_s102,
        "nc": write_netcdf,
    }[fmt]
    writer(grid, path, overwrite=overwrite, metadata=metadata)
    table = rat_path(path) if grid.contributor is None else None
    return [p for p in output_paths(path, fmt) if p != table]


# ---------------------------------------------------------------------------- metadata


def _datum(grid: Grid) -> str:
    return grid.vertical_datum or "unknown"


def _generator() -> str:
    from .. import __version__

    return f"tin-refine {__version__}"


def sign_tags(grid: Grid) -> dict[str, str]:
    """What a GeoTIFF (and the netCDF globals) say about heights and the other bands."""
    return {
        "Z_POSITIVE": "up",
        "Z_MEANING": "band 1 elevation above the vertical datum (depth = -elevation)",
        "VERTICAL_DATUM": _datum(grid),
        "VERTICAL_UNITS": "metre",
        "UNCERTAINTY": "band 2 total, band 4 its interpolation part, metres, 95% "
        "confidence: " + grid.describe_uncertainty(),
        "FLAG_VALUES": "band 3 " + FLAG_LEGEND,
        "GENERATOR": _generator(),
    }


# ---------------------------------------------------------------------------- GeoTIFF


#: The GeoTIFF's bands, in order (their descriptions).
BAND_NAMES = ("elevation", "uncertainty", "flag", "interpolation_uncertainty")
#: The contributor band's number, after :data:`BAND_NAMES`, when the grid has one.
CONTRIBUTOR_BAND = len(BAND_NAMES) + 1


def _interpolation(grid: Grid) -> np.ndarray:
    if grid.interpolation_uncertainty is None:
        return np.full(grid.shape, np.nan, dtype=np.float32)
    return grid.interpolation_uncertainty


def _tiff_crs(grid: Grid):
    """The grid's CRS compounded with its vertical CRS (height up), as rasterio takes it."""
    if not grid.crs:
        return None
    from rasterio.crs import CRS

    wkt = compound_wkt(grid.crs, grid.vertical_datum)
    return CRS.from_wkt(wkt) if wkt else grid.crs


def _flag_as_float(grid: Grid) -> np.ndarray:
    out = grid.flag.astype(np.float32)
    out[grid.flag == FLAG_NODATA] = np.nan
    return out


def metadata_tags(meta: ProductMetadata) -> dict[str, str]:
    """``--metadata`` as GeoTIFF tags: TIFF's own description, artist and copyright, and
    the source surveys and their period; only what is given."""
    tags = {}
    if meta.title:
        tags["TIFFTAG_IMAGEDESCRIPTION"] = meta.title
    who = ", ".join(v for v in (meta.individual, meta.organisation) if v)
    if who:
        tags["TIFFTAG_ARTIST"] = who
    if meta.licence:
        tags["TIFFTAG_COPYRIGHT"] = meta.licence
    if meta.survey_ids:
        tags["SURVEY_IDS"] = ", ".join(meta.survey_ids)
    if meta.survey_period():
        tags["SURVEY_START"], tags["SURVEY_END"] = meta.survey_period()
    return tags


def _write_tiff(
    grid: Grid, path: Path, driver: str, options: dict[str, str], meta: ProductMetadata | None
) -> None:
    import rasterio
    from rasterio.transform import Affine

    names = band_names(grid)
    profile = {
        "driver": driver,
        "width": grid.nx,
        "height": grid.ny,
        "count": len(names),
        "dtype": "float32",
        "nodata": np.nan,
        "crs": _tiff_crs(grid),
        "transform": Affine(grid.cell, 0.0, grid.x0, 0.0, -grid.cell, grid.y_top),
        **options,
    }
    with rasterio.open(path, "w", **profile) as dst:
        for band, data in enumerate(band_arrays(grid), start=1):
            dst.write(data, band)
        dst.update_tags(AREA_OR_POINT="Area", **contributor_tags(grid),
                        **metadata_tags(meta or ProductMetadata()))  # fmt: skip
        for band, name in enumerate(names, start=1):
            dst.set_band_description(band, name)
        dst.units = ("metre", "metre", "", "metre", "")[: len(names)]


def band_arrays(grid: Grid) -> list[np.ndarray]:
    """The float32 bands of a GeoTIFF/COG DEM in order (:func:`band_names`), NaN nodata:
    the command line's writer and the QGIS plugin's (``plugin/tin_refine_qgis/dem.py``)
    both write these."""
    bands = [
        np.asarray(grid.elevation, dtype=np.float32),
        np.asarray(grid.uncertainty, dtype=np.float32),
        _flag_as_float(grid),
        np.asarray(_interpolation(grid), dtype=np.float32),
    ]
    if grid.contributor is not None:
        bands.append(_contributor_as_float(grid))
    return bands


def contributor_tags(grid: Grid) -> dict[str, str]:
    """A GeoTIFF DEM's dataset tags: :func:`sign_tags` and, with a contributor band, the
    contributors' names in band-value order (``CONTRIBUTORS``, a JSON list)."""
    tags = sign_tags(grid)
    if grid.contributor is not None:
        tags["CONTRIBUTORS"] = json.dumps(list(grid.contributors))
    return tags


def band_names(grid: Grid) -> tuple[str, ...]:
    """The GeoTIFF's band descriptions in order: :data:`BAND_NAMES` and, when the grid
    knows its contributors, ``contributor`` (band :data:`CONTRIBUTOR_BAND`)."""
    return (*BAND_NAMES, "contributor") if grid.contributor is not None else BAND_NAMES


def _contributor_as_float(grid: Grid) -> np.ndarray:
    out = grid.contributor.astype(np.float32)
    out[grid.contributor < 0] = np.nan
    return out


def contributor_table_xml(grid: Grid) -> str:
    """GDAL's raster attribute table of the contributor band (:data:`CONTRIBUTOR_BAND`)
    as the ``.aux.xml`` GDAL reads beside a GeoTIFF: ``Value`` (the band's value) and
    ``contributor`` (the input's name), one row per contributor."""
    import xml.etree.ElementTree as ET

    root = ET.Element("PAMDataset")
    band = ET.SubElement(root, "PAMRasterBand", band=str(CONTRIBUTOR_BAND))
    table = ET.SubElement(band, "GDALRasterAttributeTable", tableType="thematic")
    # GDAL's field types (0 integer, 2 string) and usages (5 min-max value, 2 name).
    for index, (name, kind, usage) in enumerate((("Value", 0, 5), ("contributor", 2, 2))):
        field = ET.SubElement(table, "FieldDefn", index=str(index))
        ET.SubElement(field, "Name").text = name
        ET.SubElement(field, "Type").text = str(kind)
        ET.SubElement(field, "Usage").text = str(usage)
    for row, name in enumerate(grid.contributors):
        element = ET.SubElement(table, "Row", index=str(row))
        ET.SubElement(element, "F").text = str(row)
        ET.SubElement(element, "F").text = name
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def _write_contributor_table(grid: Grid, path: Path, overwrite: bool) -> None:
    if grid.contributor is None:
        return
    with atomic_path(rat_path(path), overwrite=overwrite) as tmp:
        tmp.write_text(contributor_table_xml(grid), encoding="utf-8")


def write_geotiff(
    grid: Grid,
    path: str | os.PathLike[str],
    *,
    overwrite: bool = False,
    metadata: ProductMetadata | None = None,
) -> None:
    """Tiled, DEFLATE-compressed GeoTIFF (see the module notes)."""
    options = {
        "tiled": True,
        "blockxsize": 256,
        "blockysize": 256,
        "compress": "deflate",
        "predictor": 3,
        "BIGTIFF": "IF_SAFER",
    }
    with atomic_path(Path(path), overwrite=overwrite) as tmp:
        _write_tiff(grid, tmp, "GTiff", options, metadata)
    _write_contributor_table(grid, Path(path), overwrite)


def write_cog(
    grid: Grid,
    path: str | os.PathLike[str],
    *,
    overwrite: bool = False,
    metadata: ProductMetadata | None = None,
) -> None:
    """Cloud-Optimized GeoTIFF through GDAL's COG driver; overviews by nearest neighbour
    (never a value no cell had, and flags stay flags)."""
    options = {
        "COMPRESS": "DEFLATE",
        "PREDICTOR": "YES",
        "BLOCKSIZE": "512",
        "OVERVIEW_RESAMPLING": "NEAREST",
        "BIGTIFF": "IF_SAFER",
    }
    with atomic_path(Path(path), overwrite=overwrite) as tmp:
        _write_tiff(grid, tmp, "COG", options, metadata)
    _write_contributor_table(grid, Path(path), overwrite)


# ---------------------------------------------------------------------------- BAG


def _xml(text: str) -> str:
    from xml.sax.saxutils import escape

    return escape(text, {'"': "&quot;"})


def _bag_citation(grid: Grid, meta: ProductMetadata) -> str:
    """The ``gmd:CI_Citation`` of a BAG's identification: title, date, the source surveys
    as identifiers and the responsible party."""
    title = meta.title or f"Bathymetry gridded from a TIN by {_generator()}"
    today = _dt.date.today().isoformat()
    ids = "".join(
        "<gmd:identifier><gmd:MD_Identifier><gmd:code><gco:CharacterString>"
        f"{_xml(i)}</gco:CharacterString></gmd:code></gmd:MD_Identifier></gmd:identifier>"
        for i in meta.survey_ids
    )
    party = ""
    if meta.organisation or meta.individual:
        party = (
            "<gmd:citedResponsibleParty><gmd:CI_ResponsibleParty>"
            f"<gmd:individualName><gco:CharacterString>{_xml(meta.individual or 'not given')}"
            "</gco:CharacterString></gmd:individualName>"
            f"<gmd:organisationName><gco:CharacterString>{_xml(meta.organisation or 'not given')}"
            "</gco:CharacterString></gmd:organisationName>"
            '<gmd:role><gmd:CI_RoleCode codeList="http://www.isotc211.org/2005/resources/'
            f'Codelist/gmxCodelists.xml#CI_RoleCode" codeListValue="{meta.role}">'
            f"{meta.role}</gmd:CI_RoleCode></gmd:role>"
            "</gmd:CI_ResponsibleParty></gmd:citedResponsibleParty>"
        )
    return (
        f"<gmd:CI_Citation><gmd:title><gco:CharacterString>{_xml(title)}"
        "</gco:CharacterString></gmd:title><gmd:date><gmd:CI_Date><gmd:date>"
        f"<gco:Date>{today}</gco:Date></gmd:date><gmd:dateType><gmd:CI_DateTypeCode "
        'codeList="http://www.isotc211.org/2005/resources/Codelist/gmxCodelists.xml#'
        'CI_DateTypeCode" codeListValue="creation">creation</gmd:CI_DateTypeCode>'
        f"</gmd:dateType></gmd:CI_Date></gmd:date>{ids}{party}</gmd:CI_Citation>"
    )


def write_bag(
    grid: Grid,
    path: str | os.PathLike[str],
    *,
    overwrite: bool = False,
    metadata: ProductMetadata | None = None,
) -> None:
    """BAG 1.6 through GDAL (see the module notes): elevation positive up, uncertainty."""
    import rasterio
    from rasterio.transform import Affine

    if not grid.crs:
        raise OutputError(f"{path}: a BAG needs a CRS; the grid has none")
    meta = metadata or ProductMetadata()
    keep = grid.assessed
    elevation = np.where(keep, grid.elevation, np.float32(BAG_NODATA))
    uncertainty = np.where(keep, grid.uncertainty, np.float32(BAG_NODATA))
    datum = _datum(grid).replace('"', "'")
    abstract = meta.abstract or (
        "Gridded bathymetry: linear interpolation of a conforming Delaunay TIN at cell "
        f"centres by {_generator()}. Elevation positive up, metres, vertical datum {datum}. "
        "Cells with no sounding within the stated max distance (extrapolated) are nodata."
    )
    not_given = "not given (tin-refine --metadata)"
    profile = {
        "driver": "BAG",
        "width": grid.nx,
        "height": grid.ny,
        "count": 2,
        "dtype": "float32",
        "nodata": BAG_NODATA,
        "crs": grid.crs,
        "transform": Affine(grid.cell, 0.0, grid.x0, 0.0, -grid.cell, grid.y_top),
        "VAR_ABSTRACT": abstract,
        "VAR_PROCESS_STEP_DESCRIPTION": "Soundings, breaklines and coastlines triangulated "
        "as a conforming Delaunay TIN (ETCM); TIN linearly interpolated at each cell "
        "centre; uncertainty band: " + grid.describe_uncertainty(),
        "VAR_VERTICAL_UNCERT_CODE": "productUncert",
        "VAR_VERT_WKT": vertical_wkt1(grid.vertical_datum),
        "VAR_ORGANISATION_NAME": meta.organisation or not_given,
        "VAR_INDIVIDUAL_NAME": meta.individual or not_given,
        "VAR_POSITION_NAME": meta.position or not_given,
        "VAR_CONTACT_ROLE": meta.role,
        "VAR_RESTRICTION_CODE": "otherRestrictions",
        "VAR_RESTRICTION_OTHER_CONSTRAINTS": (
            f"licence: {meta.licence}" if meta.licence else "licence " + not_given
        )
        + "; not for navigation unless the producing office states otherwise",
        "VAR_XML_IDENTIFICATION_CITATION": _bag_citation(grid, meta),
    }
    with atomic_path(Path(path), overwrite=overwrite) as tmp:
        with rasterio.open(tmp, "w", **profile) as dst:
            dst.write(elevation, 1)
            dst.write(uncertainty, 2)
        if meta.survey_period():
            _bag_add_survey_period(tmp, Path(path), *meta.survey_period())


def _bag_add_survey_period(tmp: Path, target: Path, start: str, end: str) -> None:
    """The survey dates as the identification's temporal extent (where hyo2.bag and
    BAG readers look for them): GDAL's BAG template has no place for them, so they go
    into the metadata GDAL wrote."""
    import h5py

    period = (
        "<gmd:temporalElement><gmd:EX_TemporalExtent><gmd:extent>"
        f'<gml:TimePeriod gml:id="survey_period"><gml:beginPosition>{_xml(start)}'
        f"</gml:beginPosition><gml:endPosition>{_xml(end)}</gml:endPosition></gml:TimePeriod>"
        "</gmd:extent></gmd:EX_TemporalExtent></gmd:temporalElement>"
    )
    with h5py.File(tmp, "r+") as f:
        dataset = f["BAG_root/metadata"]
        xml = bytes(dataset[()]).decode("utf-8")
        anchor = "</gmd:geographicElement>"
        if xml.count(anchor) != 1:
            raise OutputError(f"{target}: GDAL's BAG metadata has no single extent to date")
        data = np.frombuffer(xml.replace(anchor, anchor + period).encode("utf-8"), np.uint8)
        dataset.resize(data.shape)
        # Raw bytes in the file's own type: h5py's conversion to GDAL's 1-byte
        # null-terminated strings would write every character as empty.
        dataset.id.write(h5py.h5s.ALL, h5py.h5s.ALL, data, mtype=dataset.id.get_type())


# ---------------------------------------------------------------------------- S-102

#: S-100 vertical datum codes (S-100 Part 17 / the S-57 VERDAT list) by name and
#: abbreviation, lower case.
S100_VERTICAL_DATUMS = {
    "mlws": 1, "meanlowwatersprings": 1,
    "mllws": 2, "meanlowerlowwatersprings": 2,
    "msl": 3, "meansealevel": 3,
    "llw": 4, "lowestlowwater": 4,
    "mlw": 5, "meanlowwater": 5,
    "llws": 6, "lowestlowwatersprings": 6,
    "amlws": 7, "approximatemeanlowwatersprings": 7,
    "islw": 8, "indianspringlowwater": 8,
    "lws": 9, "lowwatersprings": 9,
    "alat": 10, "approximatelowestastronomicaltide": 10,
    "nllw": 11, "nearlylowestlowwater": 11,
    "mllw": 12, "meanlowerlowwater": 12,
    "lw": 13, "lowwater": 13,
    "amlw": 14, "approximatemeanlowwater": 14,
    "amllw": 15, "approximatemeanlowerlowwater": 15,
    "mhw": 16, "meanhighwater": 16,
    "mhws": 17, "meanhighwatersprings": 17,
    "hw": 18, "highwater": 18,
    "amsl": 19, "approximatemeansealevel": 19,
    "hws": 20, "highwatersprings": 20,
    "mhhw": 21, "meanhigherhighwater": 21,
    "eslw": 22, "equinoctialspringlowwater": 22,
    "lat": 23, "lowestastronomicaltide": 23,
    "localdatum": 24,
    "igld1985": 25, "internationalgreatlakesdatum1985": 25,
    "mwl": 26, "meanwaterlevel": 26,
    "llwlt": 27, "lowerlowwaterlargetide": 27,
    "hhwlt": 28, "higherhighwaterlargetide": 28,
    "nhhw": 29, "nearlyhighesthighwater": 29,
    "hat": 30, "highestastronomicaltide": 30,
}  # fmt: skip


def s100_vertical_datum(name: str | None) -> int:
    """The S-100 code of a vertical datum name (``MLLW``, ``Lowest Astronomical Tide``,
    ...); :class:`OutputError` if it is not one."""
    key = re.sub(r"[^a-z0-9]", "", (name or "").lower())
    if key not in S100_VERTICAL_DATUMS:
        raise OutputError(
            f"S-102 needs a vertical datum from the S-100 list (MLLW, LAT, MSL, ...); the "
            f"grid's is {name or 'unknown'!r} (give it with --vertical-datum when building)"
        )
    return S100_VERTICAL_DATUMS[key]


def utm_epsg(crs: str | None) -> int:
    """The EPSG code of a WGS 84 / UTM CRS, else :class:`OutputError`."""
    match = re.fullmatch(r"\s*EPSG:(\d+)\s*", crs or "", flags=re.IGNORECASE)
    code = int(match.group(1)) if match else None
    if code is None and crs:
        try:
            import pyproj
            from pyproj.exceptions import CRSError
        except ImportError:
            pass
        else:
            try:
                code = pyproj.CRS.from_user_input(crs).to_epsg()
            except CRSError:
                code = None
    if code is None or not (32601 <= code <= 32660 or 32701 <= code <= 32760):
        raise OutputError(
            f"S-102 needs a WGS 84 / UTM CRS (EPSG:326xx or 327xx); the grid's is "
            f"{crs or 'unknown'} (rebuild the TIN with --crs EPSG:326NN)"
        )
    return int(code)


def _geographic_bounds(grid: Grid, epsg: int) -> tuple[float, float, float, float] | None:
    """(west, south, east, north) in degrees of WGS 84, from the densified grid edges."""
    try:
        import pyproj
    except ImportError:
        return None
    xmin, ymin, xmax, ymax = grid.bounds
    t = np.linspace(0.0, 1.0, 21)
    xs = np.concatenate([xmin + (xmax - xmin) * t, np.full(21, xmax), xmin + (xmax - xmin) * t,
                         np.full(21, xmin)])  # fmt: skip
    ys = np.concatenate([np.full(21, ymin), ymin + (ymax - ymin) * t, np.full(21, ymax),
                         ymin + (ymax - ymin) * t])  # fmt: skip
    to_geo = pyproj.Transformer.from_crs(epsg, 4326, always_xy=True)
    lon, lat = to_geo.transform(xs, ys)
    return float(lon.min()), float(lat.min()), float(lon.max()), float(lat.max())


def _strings(rows: list[tuple[str, ...]], names: tuple[str, ...]) -> np.ndarray:
    import h5py

    dtype = np.dtype([(n, h5py.string_dtype("utf-8")) for n in names])
    return np.array(rows, dtype=dtype)


def _set(obj, **attrs) -> None:
    for key, value in attrs.items():
        key = key.replace("__", ".")
        if isinstance(value, str):
            import h5py

            obj.attrs.create(key, value, dtype=h5py.string_dtype("utf-8"))  # variable length, as s100py
        else:
            obj.attrs[key] = value


def _grid_instance_attrs(grid: Grid) -> dict:
    """Grid geometry of a feature instance: the south-west cell centre, spacing, counts
    and the bounds of the cells' outer edges, float32 (CRS units: the instance's CRS is
    projected), as s100py writes them."""
    x, y = grid.cell_centres()
    xmin, ymin, xmax, ymax = grid.bounds
    return {
        "gridOriginLongitude": np.float64(x[0]),
        "gridOriginLatitude": np.float64(y[-1]),
        "gridSpacingLongitudinal": np.float64(grid.cell),
        "gridSpacingLatitudinal": np.float64(grid.cell),
        "numPointsLongitudinal": np.uint32(grid.nx),
        "numPointsLatitudinal": np.uint32(grid.ny),
        "startSequence": "0,0",
        "numGRP": np.uint8(1),
        "westBoundLongitude": np.float32(xmin),
        "eastBoundLongitude": np.float32(xmax),
        "southBoundLatitude": np.float32(ymin),
        "northBoundLatitude": np.float32(ymax),
    }


def _container_attrs(data_coding_format: int) -> dict:
    return {
        "dataCodingFormat": np.uint8(data_coding_format),
        "dimension": np.uint8(2),
        "commonPointRule": np.uint8(2),  # low: the shoaler value where coverages meet
        "horizontalPositionUncertainty": np.float32(-1.0),  # unknown
        "verticalUncertainty": np.float32(-1.0),
        "numInstances": np.uint8(1),
        "sequencingRule.type": np.uint8(1),  # linear
        "sequencingRule.scanDirection": "Easting, Northing",
        "interpolationType": np.uint8(1),  # nearest neighbour: cells hold their values
        "dataOffsetCode": np.uint8(5),  # the value is at the cell centre
    }


#: S-102 file names (S-102 3.0 §12.1): "102", a four-character producer code, up to 12
#: characters of identifier, ".h5".
S102_NAME = re.compile(r"102[A-Z0-9]{4}[A-Z0-9_]{1,12}\.[hH]5")


def s102_name_ok(path: str | os.PathLike[str]) -> bool:
    """Whether ``path``'s file name follows the S-102 pattern :data:`S102_NAME`."""
    return S102_NAME.fullmatch(Path(path).name) is not None


def write_s102(
    grid: Grid,
    path: str | os.PathLike[str],
    *,
    overwrite: bool = False,
    metadata: ProductMetadata | None = None,
) -> None:
    """IHO S-102 edition 3.0 through h5py (see the module notes)."""
    from ..io.hdf5 import hdf5_file

    epsg = utm_epsg(grid.crs)
    datum = s100_vertical_datum(grid.vertical_datum)
    valid = grid.assessed[::-1]  # S-102 rows run south to north
    values = np.empty(grid.shape, dtype=[("depth", "<f4"), ("uncertainty", "<f4")])
    values["depth"] = np.where(valid, grid.depth[::-1], np.float32(S102_FILL))
    values["uncertainty"] = np.where(valid, grid.uncertainty[::-1], np.float32(S102_FILL))
    quality = np.where(valid, grid.flag[::-1], 0).astype(np.uint32)
    now = _dt.datetime.now(_dt.timezone.utc)
    meta = metadata or ProductMetadata()
    discovery = discovery_path(path)
    # Nested, as netCDF's pair: the metadata is renamed into place only if the dataset
    # it describes was written and read back.
    with (
        atomic_path(discovery, overwrite=overwrite) as tmp_md,
        atomic_path(Path(path), overwrite=overwrite) as tmp,
    ):
        tmp_md.write_text(_s102_discovery(grid, Path(path), epsg, datum, now, meta), "utf-8")
        with hdf5_file(tmp) as f:
            _s102_root(f, grid, epsg, datum, now, discovery.name, meta)
            _s102_feature_information(f)
            _s102_bathymetry(f, grid, values, now)
            _s102_quality(f, grid, quality)


def _s102_discovery(
    grid: Grid, path: Path, epsg: int, datum: int, now: _dt.datetime, meta: ProductMetadata
) -> str:
    from .s100_metadata import discovery_xml

    title = meta.title or f"Bathymetric surface {path.stem} (S-102)"
    abstract = meta.abstract or (
        "Gridded bathymetry (IHO S-102 3.0): linear interpolation of a conforming Delaunay "
        f"TIN at cell centres by {_generator()}; depth positive down, metres, below "
        f"{_datum(grid)}. The uncertainty band is the total: " + grid.describe_uncertainty()
        + ". Its interpolation part, which S-102 has no place for, is the GeoTIFF's "
        "interpolation_uncertainty band."
    )  # fmt: skip
    lineage = (
        "Source surveys: " + ", ".join(meta.survey_ids) if meta.survey_ids
        else "Source surveys not given (tin-refine --metadata)"
    )  # fmt: skip
    return discovery_xml(
        dataset=path.name, title=title, abstract=abstract, epsg=epsg,
        vertical_datum=_datum(grid), vertical_datum_code=datum,
        bounds=_geographic_bounds(grid, epsg), created=now, meta=meta, lineage=lineage,
        generator=_generator(),
    )  # fmt: skip


def _s102_root(
    f, grid: Grid, epsg: int, datum: int, now: _dt.datetime, discovery: str,
    meta: ProductMetadata,
) -> None:  # fmt: skip
    root = {
        "productSpecification": "INT.IHO.S-102.3.0.0",
        "issueDate": now.strftime("%Y%m%d"),
        "issueTime": now.strftime("%H%M%SZ"),
        "horizontalCRS": np.int32(epsg),
        "verticalCS": np.int32(6498),  # EPSG: depth, metres, positive down
        "verticalCoordinateBase": np.uint8(2),  # vertical datum
        "verticalDatumReference": np.uint8(1),  # the S-100 vertical datum list
        "verticalDatum": np.uint16(datum),
        "metadata": discovery,  # the discovery metadata file beside the dataset
    }
    if meta.geographic_identifier:
        root["geographicIdentifier"] = meta.geographic_identifier
    bounds = _geographic_bounds(grid, epsg)
    if bounds is not None:
        west, south, east, north = bounds
        root.update(
            westBoundLongitude=np.float32(west),
            eastBoundLongitude=np.float32(east),
            southBoundLatitude=np.float32(south),
            northBoundLatitude=np.float32(north),
        )
    _set(f, **root)


def _s102_feature_information(f) -> None:
    import h5py

    names = ("code", "name", "uom.name", "fillValue", "datatype", "lower", "upper", "closure")
    group = f.create_group("Group_F")
    group.create_dataset(
        "featureCode",
        data=np.array(["BathymetryCoverage", "QualityOfBathymetryCoverage"], dtype=object),
        dtype=h5py.string_dtype("utf-8"),
    )
    fill = f"{S102_FILL:.0f}"
    group.create_dataset(
        "BathymetryCoverage",
        data=_strings(
            [
                ("depth", "depth", "metres", fill, "H5T_FLOAT", "-14", "11050", "closedInterval"),
                ("uncertainty", "uncertainty", "metres", fill, "H5T_FLOAT", "0", "",
                 "geSemiInterval"),
            ],
            names,
        ),
    )  # fmt: skip
    group.create_dataset(
        "QualityOfBathymetryCoverage",
        data=_strings([("iD", "ID", "", "0", "H5T_INTEGER", "1", "", "geSemiInterval")], names),
    )


def _s102_bathymetry(f, grid: Grid, values: np.ndarray, now: _dt.datetime) -> None:
    import h5py

    container = f.create_group("BathymetryCoverage")
    _set(container, **_container_attrs(2))
    container.create_dataset(
        "axisNames",
        data=np.array(["Easting", "Northing"], dtype=object),
        dtype=h5py.string_dtype("utf-8"),
    )
    instance = container.create_group("BathymetryCoverage.01")
    _set(instance, **_grid_instance_attrs(grid))
    # The grid envelope as s100py writes it: low (0, 0), high (rows, columns).
    instance.create_dataset("extent", data=np.array([[0, 0], [grid.ny, grid.nx]], np.int64))
    group = instance.create_group("Group_001")
    valid = values["depth"] != np.float32(S102_FILL)
    depth, unc = values["depth"][valid], values["uncertainty"][valid]
    _set(
        group,
        minimumDepth=np.float32(depth.min() if depth.size else S102_FILL),
        maximumDepth=np.float32(depth.max() if depth.size else S102_FILL),
        minimumUncertainty=np.float32(unc.min() if unc.size else S102_FILL),
        maximumUncertainty=np.float32(unc.max() if unc.size else S102_FILL),
        timePoint=now.strftime("%Y%m%dT%H%M%SZ"),
    )
    group.create_dataset("values", data=values, chunks=True, compression="gzip")


def _s102_quality(f, grid: Grid, quality: np.ndarray) -> None:
    import h5py

    container = f.create_group("QualityOfBathymetryCoverage")
    _set(container, **_container_attrs(9))
    text = h5py.string_dtype("utf-8")
    container.create_dataset("axisNames", data=np.array(["Easting", "Northing"], dtype=object),
                             dtype=text)  # fmt: skip
    table = np.array(
        [
            (FLAG_MEASURED, 1, 0, 0, 1, 3, "tin-refine: a sounding in or next to the cell"),
            # Interpolated between soundings: not a surveyed value (3: unassessed).
            (FLAG_INTERPOLATED, 3, 0, 0, 0, 3, "tin-refine: interpolated on the TIN"),
        ],
        dtype=[
            ("id", "<u4"),
            ("dataAssessment", "u1"),  # 1: assessed, 3: unassessed
            ("featuresDetected.significantFeaturesDetected", "u1"),
            ("fullSeafloorCoverageAchieved", "u1"),
            ("bathyCoverage", "u1"),  # 1: a measurement is at hand, 0: interpolated
            ("typeOfBathymetricEstimationUncertainty", "u1"),  # 3: product uncertainty
            ("sourceSurveyID", text),
        ],
    )
    container.create_dataset("featureAttributeTable", data=table)
    instance = container.create_group("QualityOfBathymetryCoverage.01")
    _set(instance, **_grid_instance_attrs(grid))
    group = instance.create_group("Group_001")
    group.create_dataset("values", data=quality, chunks=True, compression="gzip", fillvalue=0)


# ---------------------------------------------------------------------------- netCDF
#
# The classic format (Unidata's "NetCDF Classic and 64-bit Offset Format" spec): a
# big-endian header of dimensions, global attributes and variables (each with its
# attributes, type, size and file offset), then the variables' data, each padded to 4
# bytes. Version 2 (64-bit offsets) allows files past 2 GiB.

_NC_DIMENSION, _NC_VARIABLE, _NC_ATTRIBUTE = 0x0A, 0x0B, 0x0C
_NC_TYPES = {"|i1": 1, "S1": 2, ">i4": 4, ">f4": 5, ">f8": 6}


def _pad4(data: bytes) -> bytes:
    return data + b"\0" * (-len(data) % 4)


def _nc_name(name: str) -> bytes:
    raw = name.encode("utf-8")
    return struct.pack(">i", len(raw)) + _pad4(raw)


def _nc_attrs(attrs: dict) -> bytes:
    if not attrs:
        return struct.pack(">ii", 0, 0)
    out = [struct.pack(">ii", _NC_ATTRIBUTE, len(attrs))]
    for name, value in attrs.items():
        if isinstance(value, str):
            raw = value.encode("utf-8")
            out.append(_nc_name(name) + struct.pack(">ii", 2, len(raw)) + _pad4(raw))
            continue
        arr = np.atleast_1d(np.asarray(value))
        kinds = {np.dtype(np.float64): ">f8", np.dtype(np.float32): ">f4", np.dtype(np.int8): "|i1"}
        kind = kinds.get(arr.dtype, ">i4")
        arr = arr.astype(kind)
        out.append(
            _nc_name(name) + struct.pack(">ii", _NC_TYPES[kind], arr.size) + _pad4(arr.tobytes())
        )
    return b"".join(out)


def _nc_write(path: Path, dims: dict[str, int], gattrs: dict, variables: list) -> None:
    """``variables``: ``(name, dim names, attrs, array)`` with a big-endian array."""

    def header(begins: list[int]) -> bytes:
        parts = [b"CDF\x02", struct.pack(">i", 0)]
        parts.append(struct.pack(">ii", _NC_DIMENSION, len(dims)))
        for name, size in dims.items():
            parts.append(_nc_name(name) + struct.pack(">i", size))
        parts.append(_nc_attrs(gattrs))
        parts.append(struct.pack(">ii", _NC_VARIABLE, len(variables)))
        ids = list(dims)
        for (name, vdims, attrs, data), begin in zip(variables, begins):
            parts.append(_nc_name(name) + struct.pack(">i", len(vdims)))
            parts.append(b"".join(struct.pack(">i", ids.index(d)) for d in vdims))
            parts.append(_nc_attrs(attrs))
            vsize = min(data.nbytes + (-data.nbytes % 4), 2**32 - 1)
            parts.append(struct.pack(">iIq", _NC_TYPES[data.dtype.str], vsize, begin))
        return b"".join(parts)

    size = len(header([0] * len(variables)))
    begins = []
    for _, _, _, data in variables:
        begins.append(size)
        size += data.nbytes + (-data.nbytes % 4)
    with open(path, "wb") as out:
        out.write(header(begins))
        for _, _, _, data in variables:
            data.tofile(out)
            out.write(b"\0" * (-data.nbytes % 4))


def _nc_range(values: np.ndarray) -> np.ndarray:
    finite = values[np.isfinite(values)]
    if not finite.size:
        return np.array([np.nan, np.nan], dtype=np.float32)
    return np.array([finite.min(), finite.max()], dtype=np.float32)


def _nc_crs_attrs(grid: Grid) -> dict:
    """The CF grid mapping of the grid's CRS (projection parameters, ``crs_wkt`` with the
    vertical CRS, ``spatial_ref`` for GDAL); an empty mapping without pyproj."""
    try:
        import pyproj
    except ImportError:
        return {}
    if not grid.crs:
        return {}
    cf = pyproj.CRS.from_user_input(grid.crs).to_cf()
    attrs = {k: (np.float64(v) if isinstance(v, float) else str(v)) for k, v in cf.items()}
    compound = compound_wkt(grid.crs, grid.vertical_datum)
    if compound:
        attrs["crs_wkt"] = compound
        attrs["geopotential_datum_name"] = _datum(grid)
    # GDAL reads spatial_ref first: the compound WKT gives it the vertical CRS too.
    attrs["spatial_ref"] = compound or str(cf.get("crs_wkt", ""))
    return attrs


def _nc_band(values: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(values[::-1], dtype=">f4")  # rows south to north


def _nc_who(meta: ProductMetadata) -> dict:
    """Who made it and on what terms, as CF and ACDD name them."""
    attrs: dict = {"institution": meta.organisation or "not given (tin-refine --metadata)"}
    if meta.individual:
        attrs["creator_name"] = meta.individual
    if meta.email:
        attrs["creator_email"] = meta.email
    if meta.licence:
        attrs["license"] = meta.licence
    if meta.survey_ids:
        attrs["source_surveys"] = ", ".join(meta.survey_ids)
    if meta.survey_period():
        attrs["time_coverage_start"], attrs["time_coverage_end"] = meta.survey_period()
    return attrs


def _nc_grid(
    grid: Grid, bands: list[tuple[str, np.ndarray, dict]], path: Path, title: str,
    meta: ProductMetadata,
) -> None:  # fmt: skip
    """A CF-1.8 netCDF of ``bands`` (name, (ny, nx) array, attributes), the first read by
    GMT."""
    x, y = grid.cell_centres()
    gattrs = {
        "Conventions": "CF-1.8",
        "title": (
            f"{meta.title} ({title})" if meta.title
            else f"{title} gridded from a TIN by {_generator()}"
        ),
        **_nc_who(meta),
        "source": "conforming Delaunay TIN, linear interpolation at cell centres",
        "history": f"{_dt.datetime.now(_dt.timezone.utc):%Y-%m-%dT%H:%M:%SZ} {_generator()}",
        "references": "tin-refine README, section The DEM's uncertainty",
        "comment": "Not for navigation unless the producing office states otherwise.",
        "vertical_datum": _datum(grid),
        "flag_legend": FLAG_LEGEND,
        # GMT's pixel registration: the values are at cell centres, the region is their
        # edges, as GDAL reads it. x and y carry no actual_range: GMT takes it as the
        # region (edges) where CF has it the coordinate values' range (centres).
        "node_offset": np.int32(1),
    }
    variables = [
        ("crs", (), _nc_crs_attrs(grid), np.zeros(1, dtype=">i4")),
        ("x", ("x",), {"long_name": "x coordinate of projection (cell centre)",
                       "standard_name": "projection_x_coordinate", "axis": "X",
                       "units": "m"},
         x.astype(">f8")),
        ("y", ("y",), {"long_name": "y coordinate of projection (cell centre)",
                       "standard_name": "projection_y_coordinate", "axis": "Y",
                       "units": "m"},
         y[::-1].astype(">f8")),
    ]  # fmt: skip
    for name, values, attrs in bands:
        attrs = {"grid_mapping": "crs", **attrs}
        if values.dtype == np.int8:
            data = np.ascontiguousarray(values[::-1], dtype="|i1")
        else:
            data = _nc_band(values)
            attrs.update(_FillValue=np.float32(np.nan), actual_range=_nc_range(values))
        variables.append((name, ("y", "x"), attrs, data))
    _nc_write(path, {"x": grid.nx, "y": grid.ny}, gattrs, variables)


def _nc_flag(grid: Grid) -> np.ndarray:
    return grid.flag.astype(np.int8)  # 0 where nodata: the fill value


def write_netcdf(
    grid: Grid,
    path: str | os.PathLike[str],
    *,
    overwrite: bool = False,
    metadata: ProductMetadata | None = None,
) -> None:
    """CF-1.8 netCDF of the elevation, its uncertainty bands and flag, and
    ``<stem>_std.nc`` of the 1-σ standard deviation (see the module notes). Both are
    renamed into place only when both are written."""
    path = Path(path)
    datum = _datum(grid)
    described = grid.describe_uncertainty()
    z = (
        "z",
        grid.elevation,
        {
            "long_name": f"elevation above {datum}",
            "standard_name": "height_above_geopotential_datum",
            "units": "m",
            "positive": "up",
            "comment": f"elevation above {datum}, metres, positive up (depth = -z)",
            "ancillary_variables": "uncertainty interpolation_uncertainty flag",
        },
    )
    uncertainty = (
        "uncertainty",
        grid.uncertainty,
        {"long_name": "95% vertical uncertainty of z (total)", "units": "m",
         "comment": described},
    )  # fmt: skip
    interp = (
        "interpolation_uncertainty",
        _interpolation(grid),
        {"long_name": "95% vertical uncertainty of z, interpolation part", "units": "m"},
    )
    flag = (
        "flag",
        _nc_flag(grid),
        {
            "long_name": "how the cell's value was obtained",
            "flag_values": np.array(
                [FLAG_MEASURED, FLAG_INTERPOLATED, FLAG_EXTRAPOLATED], dtype=np.int8
            ),
            "flag_meanings": "measured_adjacent interpolated extrapolated",
            "_FillValue": np.int8(FLAG_NODATA),
            "comment": FLAG_LEGEND,
        },
    )
    std = (
        "z",
        grid.std,
        {"long_name": "1-sigma vertical standard deviation of the elevation", "units": "m",
         "comment": "95% uncertainty / 1.96; " + described},
    )  # fmt: skip
    with (
        atomic_path(std_path(path), overwrite=overwrite) as tmp_std,
        atomic_path(path, overwrite=overwrite) as tmp,
    ):
        meta = metadata or ProductMetadata()
        _nc_grid(grid, [z, uncertainty, interp, flag], tmp, "elevation", meta)
        _nc_grid(grid, [std], tmp_std, "standard deviation", meta)
