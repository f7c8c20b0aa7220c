"""XYZ / CSV text soundings: one sounding a line, numpy's C parser, no per-line Python.

The layout is sniffed from the first lines: delimiter (tab, semicolon, comma, else runs of
whitespace), an optional header whose column names pick x / y / z (``x,y,z``,
``easting,northing,depth``, ``lon;lat;depth`` …; without a header the first three
columns are x, y, z), decimal commas when the delimiter is not a comma, ``#`` comments.
A text file states no CRS: it comes from a ``.prj`` beside the file, else from
``assume_crs``. ``Points.fid`` is the 1-based line number in the file.
"""

from __future__ import annotations

import io
import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SurveyError
from ..survey import Points
from . import layers

_X_NAMES = ("x", "easting", "east", "e", "x_m", "easting_m", "lon", "long", "longitude", "lng")
_Y_NAMES = ("y", "northing", "north", "n", "y_m", "northing_m", "lat", "latitude")
#: Z columns without a conventional sign (``z_positive`` must be given).
_Z_NAMES = ("z", "z_m", "elev", "elevation", "height", "h", "value")
_SNIFF_LINES = 20
_DECIMAL_COMMA = re.compile(r"-?\d+,\d+")


@dataclass(frozen=True)
class Layout:
    """What :func:`sniff` found: ``delimiter`` (None: whitespace), ``names`` (header or
    ``x, y, z, 4, 5 …``), ``header_line`` (1-based line of the header, 0 for none),
    ``decimal_comma``."""

    delimiter: str | None
    names: tuple[str, ...]
    header_line: int
    decimal_comma: bool

    @property
    def has_header(self) -> bool:
        return self.header_line > 0


def sniff(path: str | Path, text: str | None = None) -> Layout:
    """The layout of a text soundings file (see the module docstring)."""
    path = Path(path)
    if text is None:
        text = _read_text(path)
    rows = _first_rows(text)
    if not rows:
        raise SurveyError(f"{path}: no soundings (the file is empty)")
    line_no, first = rows[0]
    delimiter = _delimiter(first)
    tokens = _split(first, delimiter)
    has_header = not all(_is_number(t.replace(",", ".")) for t in tokens)
    data = rows[1:] if has_header else rows
    decimal_comma = delimiter != "," and any(
        _DECIMAL_COMMA.fullmatch(t)
        for _, row in data[:_SNIFF_LINES]
        for t in _split(row, delimiter)
    )
    if has_header:
        names = tuple(t.strip().strip("\"'").strip() for t in tokens)
    else:
        names = ("x", "y", "z", *(str(i) for i in range(4, len(tokens) + 1)))[: len(tokens)]
    return Layout(delimiter, names, line_no if has_header else 0, decimal_comma)


def read_xyz(
    path: str | Path,
    *,
    z_field: str | None = None,
    z_positive: str | None = None,
    vertical_datum: str | None = None,
    assume_crs: str | None = None,
) -> Points:
    """Soundings of a text file as :class:`Points` (z elevation, positive up).

    Z is the column ``z_field`` (a header name, or a 1-based column number), else the
    depth-like column (``depth``, ``depth_m``, ``sounding`` …; positive down unless
    ``z_positive`` says otherwise), else a column named ``z`` / ``elevation`` … or the
    third column, whose sign ``z_positive`` must state.
    """
    path = Path(path)
    layers.check_exists(path)
    text = _read_text(path)
    layout = sniff(path, text)
    ix, iy, iz = _columns(layout, z_field, path)
    z_positive = _sign(layout, layout.names[iz], z_positive, path)
    from ..field_rules import check_uncertainty, uncertainty_field

    stated = uncertainty_field(list(layout.names)) if layout.has_header else None
    iu = layout.names.index(stated) if stated is not None else None
    table = _parse(text, layout, (ix, iy, iz) if iu is None else (ix, iy, iz, iu), path)
    line = _line_numbers(text, layout, len(table))
    uncertainty = None
    if iu is not None:
        uncertainty = check_uncertainty(table[:, 3], line, stated, str(path), "line")
    z = 0.0 - table[:, 2] if z_positive == "down" else table[:, 2].copy()
    for column, what in ((2, "Z is NaN"), (0, "x is not finite"), (1, "y is not finite")):
        bad = ~np.isfinite(table[:, column])
        if bad.any():
            raise SurveyError(f"{path}: line {line[int(np.flatnonzero(bad)[0])]}: {what}")
    return Points(
        xy=np.ascontiguousarray(table[:, :2]),
        z=np.ascontiguousarray(z),
        fid=line,
        source=str(path),
        crs=_prj_crs(path) or assume_crs,
        vertical_datum=vertical_datum,
        uncertainty=uncertainty,
    )


def _sign(layout: Layout, z_name: str, z_positive: str | None, path: Path) -> str:
    """The stated sign, or "down" for a depth-named column; refused when unstated."""
    if z_positive not in (None, "up", "down"):
        raise SurveyError(f"z_positive must be 'up' or 'down', not {z_positive!r}")
    if z_positive is not None:
        return z_positive
    if layout.has_header and layers.is_depth_name(z_name):
        return "down"
    what = f"column {z_name!r}" if layout.has_header else "the third column (no header)"
    raise SurveyError(f"{path}: Z from {what} has no stated sign; pass --z-positive up or down")


def describe(path: str | Path) -> dict[str, Any]:
    """The one "layer" of a text file, in the shape of :func:`tin_refine.io.layers.describe`."""
    path = Path(path)
    text = _read_text(path)
    layout = sniff(path, text)
    ix, iy, iz = _columns(layout, None, path)
    table = _parse(text, layout, (ix, iy, iz), path)
    z_name = layout.names[iz]
    positive = "down" if layout.has_header and layers.is_depth_name(z_name) else None
    finite = table[np.isfinite(table[:, 2]), 2]
    z_range = (
        {
            "source": z_name,
            "min": float(finite.min()),
            "max": float(finite.max()),
            "z_positive": positive,
        }
        if len(finite)
        else None
    )
    crs = _prj_crs(path)
    return {
        "name": path.stem,
        "geometry_type": "Point",
        "crs": layers._crs_label(crs),
        "features": len(table),
        "fields": list(layout.names),
        "z_range": z_range,
        "z_ranges": [z_range] if z_range else [],
        "driver": "text",
        "delimiter": layout.delimiter or "whitespace",
        "header": layout.has_header,
    }


# --- parsing ------------------------------------------------------------------------------


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8-sig", errors="replace")
    except OSError as exc:
        raise SurveyError(f"{path}: cannot read: {exc.strerror or exc}") from None


def _first_rows(text: str) -> list[tuple[int, str]]:
    """Up to ``_SNIFF_LINES`` non-blank, non-comment lines with their 1-based numbers."""
    rows = []
    for number, line in enumerate(io.StringIO(text), start=1):
        stripped = line.strip()
        if stripped and not stripped.startswith("#"):
            rows.append((number, stripped))
            if len(rows) > _SNIFF_LINES:
                break
    return rows


def _delimiter(line: str) -> str | None:
    for candidate in ("\t", ";", ","):
        if candidate in line:
            return candidate
    return None


def _split(line: str, delimiter: str | None) -> list[str]:
    return [t.strip() for t in line.split(delimiter)] if delimiter else line.split()


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _columns(layout: Layout, z_field: str | None, path: Path) -> tuple[int, int, int]:
    names = [n.lower() for n in layout.names]
    if len(names) < 3:
        raise SurveyError(f"{path}: needs at least 3 columns (x y z), found {len(names)}")
    if not layout.has_header:
        ix, iy, iz = 0, 1, 2
    else:
        ix, iy = _find(names, _X_NAMES), _find(names, _Y_NAMES)
        if ix is None or iy is None:
            raise SurveyError(
                f"{path}: no x/y columns in the header (columns: {', '.join(layout.names)}); "
                "name them x,y / easting,northing / lon,lat"
            )
        depth = layers.pick_depth_field(list(layout.names))
        iz = layout.names.index(depth) if depth else _find(names, _Z_NAMES)
    if z_field is not None:
        iz = _z_column(layout, z_field, path)
    if iz is None:
        raise SurveyError(
            f"{path}: no z column in the header (columns: {', '.join(layout.names)}); "
            "name it with --z-field"
        )
    return ix, iy, iz


def _find(names: list[str], wanted: tuple[str, ...]) -> int | None:
    for name in wanted:
        if name in names:
            return names.index(name)
    return None


def _z_column(layout: Layout, z_field: str, path: Path) -> int:
    names = [n.lower() for n in layout.names]
    if z_field.lower() in names:
        return names.index(z_field.lower())
    if z_field.isdigit() and 1 <= int(z_field) <= len(names):
        return int(z_field) - 1
    raise SurveyError(f"{path}: no column {z_field!r} (columns: {', '.join(layout.names)})")


def _optional_float(text: str | bytes) -> float:
    text = text.decode() if isinstance(text, bytes) else text
    return float(text) if text.strip() else float("nan")


def _parse(text: str, layout: Layout, usecols: tuple[int, ...], path: Path) -> np.ndarray:
    if layout.decimal_comma:
        text = text.replace(",", ".")
    try:
        with warnings.catch_warnings():
            # "input contained no data": a header-only file, reported below in one line.
            warnings.simplefilter("ignore", UserWarning)
            table = np.loadtxt(
                io.StringIO(text),
                delimiter=layout.delimiter,
                comments="#",
                skiprows=layout.header_line,
                usecols=usecols,
                ndmin=2,
                dtype=np.float64,
                # A fourth column (a stated uncertainty) may be empty: not stated.
                converters={usecols[3]: _optional_float} if len(usecols) > 3 else None,
            )
    except ValueError:
        _report_bad_line(text, layout, usecols, path)
        raise
    if len(table) == 0:
        raise SurveyError(f"{path}: no soundings (only a header)")
    return table


def _report_bad_line(text: str, layout: Layout, usecols: tuple[int, ...], path: Path) -> None:
    """Name the first line numpy could not parse (error path: a Python loop is fine)."""
    for number, line in enumerate(io.StringIO(text), start=1):
        stripped = line.split("#", 1)[0].strip()
        if number <= layout.header_line or not stripped:
            continue
        tokens = _split(stripped, layout.delimiter)
        if len(tokens) <= max(usecols):
            raise SurveyError(
                f"{path}: line {number}: expected {max(usecols) + 1} columns, got {len(tokens)}"
            )
        for column in usecols:
            if not _is_number(tokens[column]):
                raise SurveyError(f"{path}: line {number}: not a number: {tokens[column]!r}")


def _line_numbers(text: str, layout: Layout, n_rows: int) -> np.ndarray:
    """1-based file line of every parsed row."""
    first = layout.header_line + 1
    body_lines = text.count("\n", _offset_of_line(text, first)) + (not text.endswith("\n"))
    if body_lines == n_rows:  # no blank or comment lines after the header: the fast path
        start = first if layout.has_header else _first_rows(text)[0][0]
        return np.arange(start, start + n_rows, dtype=np.int64)
    numbers = [
        number
        for number, line in enumerate(io.StringIO(text), start=1)
        if number >= first and line.split("#", 1)[0].strip()
    ]
    return np.asarray(numbers, dtype=np.int64)


def _offset_of_line(text: str, line: int) -> int:
    offset = 0
    for _ in range(line - 1):
        found = text.find("\n", offset)
        if found < 0:
            return len(text)
        offset = found + 1
    return offset


def _prj_crs(path: Path) -> str | None:
    for prj in (path.with_suffix(".prj"), path.with_suffix(path.suffix + ".prj")):
        if prj.is_file():
            try:
                return layers.crs_string(prj.read_text(errors="replace"))
            except (ValueError, RuntimeError) as exc:  # pyproj CRSError is a RuntimeError
                raise SurveyError(f"{prj}: not a CRS: {layers._one_line(exc)}") from None
    return None
