"""Which field names mean "depth, positive down" (numpy-free, GDAL-free).

Shared by the command line's readers (:mod:`tin_refine.io.layers`) and the QGIS plugin's,
so both apply the same sign rule: a field named like a depth defaults to positive down;
any other Z needs its sign stated.
"""

from __future__ import annotations

import re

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
