"""What the layers of an S-57 chart cell mean, without GDAL (no imports beyond the standard
library): one catalogue for the command line's reader (:mod:`tin_refine.io.vector`, via
pyogrio) and the QGIS plugin's (through the QGIS API), so that a cell gives the same survey
in both.

For each object class read: its role in a build, where its Z comes from and its sign, and
which features count (M_COVR: only CATCOV = 1, "coverage available"). Depths in S-57 are
positive down and reduced to the cell's sounding datum (DSID's DSPM_SDAT); DSPM_VDAT is the
datum of heights (a light's elevation, a bridge's clearance). Every Z read from a cell is a
depth, so :func:`chart_datum` gives SDAT, falling back to VDAT where a cell states no SDAT
(US4MD81M: SDAT 12 = MLLW, VDAT 16 = MHW).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import PurePath

#: Codes of the S-57 attribute VERDAT, also used by the DSPM fields SDAT and VDAT
#: (IHO S-57 Appendix A, chapter 2 attribute list).
VERTICAL_DATUMS = {
    1: "MLWS",
    2: "MLLWS",
    3: "MSL",
    4: "LLW",
    5: "MLW",
    6: "LLWS",
    7: "AMLWS",
    8: "ISLW",
    9: "LWS",
    10: "ALAT",
    11: "NLLW",
    12: "MLLW",
    13: "LW",
    14: "AMLW",
    15: "AMLLW",
    16: "MHW",
    17: "MHWS",
    18: "HW",
    19: "AMSL",
    20: "HWS",
    21: "MHHW",
    22: "ESLW",
    23: "LAT",
    24: "local datum",
    25: "IGLD 1985",
    26: "MWL",
    27: "LLWLT",
    28: "HHWLT",
    29: "NHHW",
    30: "HAT",
}

#: Roles an object class can play in a build.
ROLES = ("soundings", "contour", "coastline", "land", "breakline", "boundary", "hazard")


@dataclass(frozen=True)
class ChartClass:
    """One S-57 object class as a build input.

    ``role``: one of :data:`ROLES`; ``z_field``: the attribute holding its depth (None: the
    geometry's Z for soundings, no Z for a 2-D line); ``z_positive``: the sign of that Z
    (depths: ``"down"``; None where the class has no Z); ``only``: attribute values a
    feature must have to count (M_COVR's CATCOV); ``primitives``: the geometry kinds read
    (an object class may be point, line or area: a LNDARE islet is a point).
    """

    name: str
    role: str
    z_field: str | None
    z_positive: str | None
    primitives: tuple[str, ...]
    only: tuple[tuple[str, int], ...] = ()
    note: str = ""


#: The object classes a build reads, by acronym.
CATALOGUE: dict[str, ChartClass] = {
    c.name: c
    for c in (
        # SOUNDG: a multipoint whose Z is the depth (GDAL's ADD_SOUNDG_DEPTH also copies it
        # into a DEPTH field, which the command line's reader uses).
        ChartClass("SOUNDG", "soundings", None, "down", ("point",), note="depth = geometry Z"),
        ChartClass("DEPCNT", "contour", "VALDCO", "down", ("line",), note="depth = VALDCO"),
        # A depth area's outline lies at DRVAL1 where it borders shoaler water and at DRVAL2
        # where it borders deeper: no one Z, so it is a 2-D breakline taking Z from the
        # surface (its depths are what DEPCNT and the soundings carry).
        ChartClass("DEPARE", "breakline", None, None, ("line", "area"), note="DRVAL1..DRVAL2"),
        ChartClass("DRGARE", "breakline", None, None, ("line", "area"), note="dredged area"),
        ChartClass("COALNE", "coastline", None, None, ("line",)),
        ChartClass("LNDARE", "land", None, None, ("area",)),
        ChartClass("M_COVR", "boundary", None, None, ("area",), only=(("CATCOV", 1),)),
        ChartClass("UWTROC", "hazard", "VALSOU", "down", ("point",), note="underwater rock"),
        ChartClass("WRECKS", "hazard", "VALSOU", "down", ("point", "area"), note="wreck"),
        ChartClass("OBSTRN", "hazard", "VALSOU", "down", ("point", "line", "area")),
    )
}

#: What a cell named without a layer stands for, per input role of ``tin-refine build``
#: (and of the plugin's parameters).
DEFAULT_LAYERS = {
    "soundings": ("SOUNDG",),
    "breaklines": ("DEPCNT", "DRGARE"),
    "contours": ("DEPCNT",),
    "coastline": ("COALNE", "LNDARE"),
    "boundary": ("M_COVR",),
    "coverage": ("M_COVR",),
    "hazards": ("UWTROC", "WRECKS", "OBSTRN"),
}

#: GDAL S57 open options: one feature per sounding, with its depth as a ``DEPTH`` field.
#: Updates (.001 …) beside the .000 are applied by GDAL (``UPDATES=APPLY``, the default).
OPEN_OPTIONS = {"SPLIT_MULTIPOINT": "ON", "ADD_SOUNDG_DEPTH": "ON"}


def is_cell(path: str | PurePath) -> bool:
    """An S-57 base cell (``.000``); its updates ``.001`` … are applied by GDAL."""
    return PurePath(str(path)).suffix == ".000"


def chart_class(path: str | PurePath, layer: str | None) -> ChartClass | None:
    """The catalogue entry of ``layer`` when ``path`` is a cell and the class is one a build
    reads (the acronym in any case), else None."""
    if layer is None or not is_cell(path):
        return None
    return CATALOGUE.get(layer.upper())


def line_kind(entry: ChartClass | None, default: str) -> str:
    """The line kind (``tin_refine.survey.LINE_KINDS``) a class gives, else ``default``."""
    if entry is None or entry.role in ("soundings", "hazard"):
        return default
    return entry.role


def keeps(entry: ChartClass | None, attributes: dict[str, object]) -> bool:
    """Whether a feature with ``attributes`` counts (:attr:`ChartClass.only`)."""
    if entry is None:
        return True
    for name, wanted in entry.only:
        value = attributes.get(name)
        try:
            if value is None or int(value) != wanted:  # type: ignore[call-overload]
                return False
        except (TypeError, ValueError):
            return False
    return True


def datum_name(code: object) -> str | None:
    """``12`` → ``"MLLW"``; an unknown code → ``"S-57 datum N"``; nothing → None. A name
    already decoded (``"MLLW"``) is given back."""
    if isinstance(code, str) and code and not code.strip().isdigit():
        return code
    try:
        number = int(code)  # type: ignore[call-overload]
    except (TypeError, ValueError):
        return None
    return VERTICAL_DATUMS.get(number, f"S-57 datum {number}")


def chart_datum(sdat: object, vdat: object) -> str | None:
    """The datum of every Z read from a cell: its sounding datum SDAT, else VDAT (codes or
    names)."""
    return datum_name(sdat) or datum_name(vdat)
