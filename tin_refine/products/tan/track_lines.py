"""Planned tracks from a line layer (pyogrio/pyproj, through the project's line reader),
in the TIN's CRS: I/O only, not for QGIS's Python."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ...errors import SurveyError


def read_track_lines(
    spec: str | Path, crs: str | None, *, assume_crs: str | None = None
) -> list[tuple[int, np.ndarray]]:
    """``[(feature id, (K, 2) vertices), ...]``, one per line part, transformed into
    ``crs``. Z, if the lines carry it, is ignored (the vehicle's depth is not used)."""
    import pyproj

    from ...io import crs as crs_io
    from ...io.vector import read_lines

    lines = read_lines(spec, "breakline", z_positive="up", assume_crs=assume_crs)
    if crs is None:
        raise SurveyError(f"{spec}: the TIN has no CRS to put the track in")
    target = pyproj.CRS.from_user_input(crs)
    source = crs_io._parse_crs(lines)
    if source != target:
        transformer = pyproj.Transformer.from_crs(source, target, always_xy=True)
        lines = crs_io._transform(lines, transformer, crs)
    lines = dataclasses.replace(lines, z=np.full(len(lines.xy), np.nan))
    return [(int(lines.fid[p]), lines.part(p)) for p in range(lines.n_parts)]


def check_projected(crs: str | None, where: str) -> None:
    """Refuse a geographic (degree) CRS: gradients and bounds are in metres."""
    if not crs:
        return
    import pyproj

    if pyproj.CRS.from_user_input(crs).is_geographic:
        raise SurveyError(f"{where}: its CRS is geographic; TAN needs a projected CRS in metres")
