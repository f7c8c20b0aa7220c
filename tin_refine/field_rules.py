"""The readers' rules for fields and heights, without GDAL (numpy only).

Shared by the command line's readers (:mod:`tin_refine.io`) and the QGIS plugin's, so both
apply the same rules with the same messages: which field names mean "depth, positive
down"; the sign rule (a field named like a depth defaults to positive down, any other Z
needs its sign stated); finding a field by name; refusing NaN Z.
"""

from __future__ import annotations

import re

import numpy as np

from .errors import SurveyError

# Best first: when a layer has several (DRGARE has DRVAL1 and DRVAL2) the first pattern
# that matches wins. S-57 attribute acronyms: VALSOU value of sounding, VALDCO value of
# depth contour, DRVAL1/2 depth range minimum/maximum.
DEPTH_PATTERNS = tuple(
    re.compile(p)
    for p in (
        r"depth",
        r"depth_?m",
        r"depth.*",
        r".*_depth",
        r"dpt|dep",
        r"valsou",
        r"valdco",
        r"drval1",
        r"drval2",
        r"sounding.*|sndg|sdg",
    )
)


def is_depth_name(name: str) -> bool:
    """Whether a field named ``name`` holds depth, positive down, by convention."""
    lowered = name.lower()
    return any(p.fullmatch(lowered) for p in DEPTH_PATTERNS)


def depth_fields(fields: list[str]) -> list[str]:
    """The depth-like fields of ``fields``, best first (pattern order, then field order)."""
    ranked = []
    for position, name in enumerate(fields):
        rank = next((r for r, p in enumerate(DEPTH_PATTERNS) if p.fullmatch(name.lower())), None)
        if rank is not None:
            ranked.append((rank, position, name))
    return [name for _, _, name in sorted(ranked)]


def pick_depth_field(fields: list[str]) -> str | None:
    """The best depth-like field of ``fields``, or None."""
    found = depth_fields(fields)
    return found[0] if found else None


def listing(fields: list[str]) -> str:
    """Field names for a message: ``"a, b"`` or ``"none"``."""
    return ", ".join(fields) if fields else "none"


def find_field(fields: list[str], name: str, where: str) -> str:
    """``name`` among ``fields`` (exact, else case-insensitive), or a SurveyError listing them."""
    if name in fields:
        return name
    matches = [f for f in fields if f.lower() == name.lower()]
    if len(matches) == 1:
        return matches[0]
    raise SurveyError(f"{where}: no field {name!r} (fields: {listing(fields)})")


def apply_sign(
    z: np.ndarray, z_from: str | None, z_positive: str | None, where: str, hint: str
) -> np.ndarray:
    """Elevation positive up from stored values: ``z_positive`` when stated, else down for a
    depth-named field ``z_from``; geometry Z (``z_from`` None) or any other field without a
    stated sign is refused, the message ending with ``hint`` (how to state the sign in the
    caller's interface)."""
    if z_positive is None:
        if z_from is not None and is_depth_name(z_from):
            z_positive = "down"
        else:
            what = "the geometry" if z_from is None else f"field {z_from!r}"
            raise SurveyError(f"{where}: Z from {what} has no stated sign; {hint}")
    return 0.0 - z if z_positive == "down" else z.copy()  # 0.0 - z: no -0.0 elevations


def check_finite_z(z: np.ndarray, fid: np.ndarray, where: str) -> None:
    """Refuses NaN/inf Z, naming the first feature that has one."""
    bad = ~np.isfinite(z)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise SurveyError(f"{where}: feature {fid[first]}: Z is NaN ({int(bad.sum())} values)")


def hazard_vertices(
    coords: np.ndarray, feature: np.ndarray, value: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """The vertices that become hazards: every vertex of a feature that has a depth
    (``value`` per vertex, NaN for a wreck of unknown depth), a ring's repeated closing
    vertex once. Returns the kept ``coords``, ``feature`` and ``value`` and how many
    features had no depth (left out; the caller says so)."""
    known = np.isfinite(value)
    without_depth = len(np.unique(feature[~known]))
    coords, feature, value = coords[known], feature[known], value[known]
    repeat = np.zeros(len(feature), dtype=bool)
    if len(feature) > 1:
        first = np.r_[True, feature[1:] != feature[:-1]]
        start = np.maximum.accumulate(np.where(first, np.arange(len(feature)), 0))
        same_as_previous = np.r_[False, (coords[1:, :2] == coords[:-1, :2]).all(axis=1)]
        closes = (coords[:, :2] == coords[start, :2]).all(axis=1)
        repeat = ~first & (same_as_previous | closes)
    keep = ~repeat
    return coords[keep], feature[keep], value[keep], without_depth


def line_z(
    z: np.ndarray, z_from: str | None, z_positive: str | None, where: str, hint: str,
    fid: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """Elevations of a line's vertices: a 2-D line (Z NaN from the geometry) keeps NaN, the
    pipeline gives it Z; any Z it carries (a field's, a 3-D geometry's) needs its sign
    (:func:`apply_sign`) and may not be NaN (:func:`check_finite_z`, ``fid`` per vertex)."""
    if z_from is None and np.isnan(z).all():
        return z
    z = apply_sign(z, z_from, z_positive, where, hint)
    check_finite_z(z, fid, where)
    return z


#: Field names that state a sounding's own vertical uncertainty (95 %, metres), compared
#: case-insensitively: a generic name, total propagated uncertainty, S-57's SOUACC.
UNCERTAINTY_NAMES = ("uncertainty", "tpu", "souacc")


def uncertainty_field(fields: list[str]) -> str | None:
    """The field of ``fields`` that states each sounding's uncertainty, or None."""
    for wanted in UNCERTAINTY_NAMES:
        for f in fields:
            if f.lower() == wanted:
                return f
    return None


def check_uncertainty(
    values: np.ndarray, fid: np.ndarray, field: str, where: str, item: str = "feature"
) -> np.ndarray:
    """Stated uncertainties as float64, NaN where none is stated (null); a negative or
    infinite one is a one-line :class:`SurveyError` naming the feature."""
    u = np.asarray(values, dtype=np.float64)
    bad = np.isinf(u) | (u < 0)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise SurveyError(
            f"{where}: {item} {int(fid[k])}: {field} = {float(u[k])!r} is no uncertainty "
            "(a finite number of metres >= 0, or empty)"
        )
    return u
