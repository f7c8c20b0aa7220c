"""Reading an output back before it is renamed into place, and saying why a write failed.

GDAL's GeoTIFF and BAG drivers report success on a full disk (they print the error and
leave a truncated file); so every temporary is opened again by the library that reads its
format (GDAL for GeoPackage, Shapefile and GeoTIFF, h5py for BAG and S-102, the JSON and
XML parsers) and its header or its last block read, before :mod:`.atomic` renames it.
Used by :mod:`.atomic` only.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Callable
from pathlib import Path

from ..errors import OutputError

_TAIL = 4096
_HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"
_FULL = ("no space left on device", "disk is full", "errno = 28", "enospc", "disk quota")


class Unreadable(Exception):
    """The temporary does not read back as its format."""


def verify_output(tmp: Path, target: Path) -> None:
    """Raises :class:`Unreadable` unless ``tmp`` reads back as the format of ``target``."""
    check = _CHECKS.get(target.suffix.lower(), _not_missing)
    try:
        check(tmp)
    except Unreadable:
        raise
    except Exception as exc:  # any reader failure means unreadable
        raise Unreadable(_one_line(str(exc)) or type(exc).__name__) from exc


#: Formats whose GDAL drivers print a failed write and still report success.
_SILENT_WRITERS = (".tif", ".tiff", ".bag")


def check_write(target: Path, native: str) -> None:
    """After a writer returned: raises :class:`Unreadable` when what it printed on the
    process's stderr says a write failed (HDF5's error stack, a full disk), or when the
    disk is full after a GDAL raster driver, which says nothing then, wrote the file."""
    said = native.lower()
    if "hdf5-diag: error" in said or any(marker in said for marker in _FULL):
        raise Unreadable(_one_line(native.split("HDF5-DIAG", 1)[0]) or "the writer failed")
    if target.suffix.lower() in _SILENT_WRITERS and _free_bytes(target) < 64 * 1024:
        raise Unreadable(os.strerror(errno.ENOSPC))


def _free_bytes(target: Path) -> int:
    try:
        st = os.statvfs(target.parent)
    except (OSError, AttributeError):
        return 1 << 62
    return st.f_bavail * st.f_frsize


class WriteFailure(OutputError):
    """A write of an output failed; the message names it."""


def write_failure(exc: BaseException, tmp: Path, target: Path, native: str = "") -> OutputError:
    """The one-line :class:`OutputError` for a failed write of ``target``: the reason
    (a full disk said as such), never the temporary's name."""
    if isinstance(exc, WriteFailure):  # an inner output's failure, already said
        return exc
    text = _one_line(str(exc)).replace(str(tmp), str(target)).replace(tmp.name, target.name)
    if _disk_full(exc, text, native, target):
        return WriteFailure(f"{target}: cannot write: {os.strerror(errno.ENOSPC)}")
    if isinstance(exc, Unreadable):
        return WriteFailure(f"{target}: cannot write: the file written does not read back ({text})")
    if isinstance(exc, OutputError) and text.startswith(str(target)):
        return WriteFailure(text)
    if isinstance(exc, OSError) and exc.errno and exc.strerror:
        return WriteFailure(f"{target}: cannot write: {exc.strerror}")
    return WriteFailure(f"{target}: cannot write: {_short(text) or type(exc).__name__}")


def _disk_full(exc: BaseException, text: str, native: str, target: Path) -> bool:
    if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return True
    said = f"{text}\n{native}".lower()
    if any(marker in said for marker in _FULL):
        return True
    # A driver that said nothing about it (or said it only in a log).
    return _free_bytes(target) < 64 * 1024


def _one_line(text: str) -> str:
    lines = [ln.strip() for ln in text.strip().splitlines() if ln.strip()]
    return lines[0] if lines else ""


def _short(text: str, limit: int = 200) -> str:
    """GDAL and SQLite put whole statements in their messages; the end says why."""
    if len(text) <= limit:
        return text
    for marker in (") failed: ", "failed: ", ": "):
        if marker in text:
            tail = text.rsplit(marker, 1)[1].strip()
            if tail:
                return tail[:limit]
    return text[: limit - 3] + "..."


# -------------------------------------------------------------------------- the checks


def _not_missing(path: Path) -> None:
    if not os.path.lexists(path):
        raise Unreadable("the writer made no file")


def _head(path: Path, n: int = 65536) -> bytes:
    with open(path, "rb") as f:
        return f.read(n)


def _tail(path: Path, n: int = _TAIL) -> bytes:
    with open(path, "rb") as f:
        f.seek(0, os.SEEK_END)
        size = f.tell()
        f.seek(max(0, size - n))
        return f.read()


def _sqlite(path: Path) -> None:
    """A SQLite file holds every page its header counts."""
    head = _head(path, 100)
    if len(head) < 100 or not head.startswith(b"SQLite format 3\x00"):
        raise Unreadable("not a SQLite file")
    page_size = int.from_bytes(head[16:18], "big")
    page_size = 65536 if page_size == 1 else page_size
    change, pages = int.from_bytes(head[24:28], "big"), int.from_bytes(head[28:32], "big")
    valid_for = int.from_bytes(head[92:96], "big")
    size = os.path.getsize(path)
    if change == valid_for and pages and size < page_size * pages:
        raise Unreadable(f"truncated: {size} of {page_size * pages} bytes")


def _vector(path: Path) -> None:
    import pyogrio

    for name in pyogrio.list_layers(str(path))[:, 0]:
        pyogrio.read_info(str(path), layer=str(name))


def _gpkg(path: Path) -> None:
    _sqlite(path)
    _vector(path)


def _raster(path: Path | str) -> None:
    """GDAL opens it and reads the last block of every band (written last): through the
    binding the writer used, rasterio, or GDAL's own (inside QGIS, where rasterio, which
    bundles another GDAL, must not even be tried)."""
    if "rasterio" not in sys.modules and "osgeo.gdal" in sys.modules:
        _raster_gdal(path)
        return
    try:
        import rasterio
    except ImportError:
        _raster_gdal(path)
        return
    from rasterio.windows import Window

    with rasterio.open(path) as src:
        if not (src.width and src.height and src.count):
            raise Unreadable("no cells")
        bw, bh = src.block_shapes[0][1], src.block_shapes[0][0]
        col = (src.width - 1) // bw * bw
        row = (src.height - 1) // bh * bh
        window = Window(col, row, min(bw, src.width - col), min(bh, src.height - row))
        src.read(window=window)


def _raster_gdal(path: Path | str) -> None:
    from osgeo import gdal

    ds = gdal.OpenEx(str(path), gdal.OF_RASTER)
    if ds is None:
        raise Unreadable(gdal.GetLastErrorMsg() or "GDAL cannot open it")
    if not (ds.RasterXSize and ds.RasterYSize and ds.RasterCount):
        raise Unreadable("no cells")
    for k in range(1, ds.RasterCount + 1):
        band = ds.GetRasterBand(k)
        bw, bh = band.GetBlockSize()
        col = (ds.RasterXSize - 1) // bw * bw
        row = (ds.RasterYSize - 1) // bh * bh
        if band.ReadRaster(col, row, min(bw, ds.RasterXSize - col), min(bh, ds.RasterYSize - row)) is None:
            raise Unreadable(gdal.GetLastErrorMsg() or f"band {k} does not read")


def _hdf5(path: Path) -> None:
    try:
        import h5py
    except ImportError:
        _raster(path)  # a BAG GDAL wrote, GDAL reads back
        return
    if not _head(path, 8).startswith(_HDF5_MAGIC):
        raise Unreadable("not an HDF5 file")
    with h5py.File(path, "r") as f:
        if not list(f.keys()):
            raise Unreadable("an empty HDF5 file")
        for name in f:  # opening each group's objects reads the B-trees written last
            obj = f[name]
            if hasattr(obj, "keys"):
                list(obj.keys())


def _netcdf(path: Path) -> None:
    head = _head(path, 8)
    if not (head[:4] in (b"CDF\x01", b"CDF\x02") or head.startswith(_HDF5_MAGIC)):
        raise Unreadable("not a netCDF file")
    try:
        import rasterio
    except ImportError:
        return
    # A file of several grid variables opens as subdatasets, one per variable.
    with rasterio.open(path) as src:
        parts = list(src.subdatasets) if not src.count else []
    for part in parts or [path]:
        _raster(part)


def _json(path: Path) -> None:
    with open(path, encoding="utf-8") as f:
        json.load(f)


def _xml(path: Path) -> None:
    """The declaration and root element parse, and the file ends with the root's end tag."""
    parser = ET.XMLPullParser(events=("start",))
    parser.feed(_head(path))
    root = next((elem for _, elem in parser.read_events()), None)
    if root is None:
        raise Unreadable("no root element")
    local = root.tag.rsplit("}", 1)[-1]
    pattern = rb"</(?:[\w.-]+:)?" + re.escape(local.encode()) + rb">\s*$"
    if not re.search(pattern, _tail(path)):
        raise Unreadable(f"the root element <{local}> is not closed: truncated")


def _html(path: Path) -> None:
    if not _head(path, 512).lstrip().lower().startswith((b"<!doctype html", b"<html")):
        raise Unreadable("not an HTML page")
    if not _tail(path).rstrip().lower().endswith(b"</html>"):
        raise Unreadable("truncated: no </html>")


def _mesh2dm(path: Path) -> None:
    if not _head(path, 64).startswith(b"MESH2D"):
        raise Unreadable("no MESH2D header")


def _text(path: Path) -> None:
    _head(path).decode("utf-8")
    if os.path.getsize(path) == 0:
        raise Unreadable("empty")


def _npz(path: Path) -> None:
    with zipfile.ZipFile(path) as z:  # reads the central directory, written last
        if not z.namelist():
            raise Unreadable("no arrays")


_CHECKS: dict[str, Callable[[Path], None]] = {
    ".gpkg": _gpkg,
    ".shp": _vector,
    ".tif": _raster,
    ".tiff": _raster,
    ".bag": _hdf5,
    ".h5": _hdf5,
    ".nc": _netcdf,
    ".json": _json,
    ".xml": _xml,
    ".landxml": _xml,
    ".html": _html,
    ".htm": _html,
    ".2dm": _mesh2dm,
    ".prj": _text,
    ".qlr": _xml,
    ".npz": _npz,
}


# ------------------------------------------------------------------ native diagnostics


class NativeOutput:
    """Holds back what is written on file descriptor 2 while a writer runs (HDF5 prints
    its whole error stack there on a full disk). Use as a context manager, as often as
    needed; :meth:`replay` prints what was held back, :meth:`text` returns it."""

    def __init__(self, capture: bool) -> None:
        self.capture = capture
        self._held: list[bytes] = []
        self._saved: int | None = None
        self._file = None

    def __enter__(self) -> None:
        if not self.capture:
            return
        with contextlib.suppress(Exception):
            sys.stderr.flush()
        try:
            saved = os.dup(2)
        except OSError:  # no stderr at all (a daemon): nothing to hold back
            return
        self._file = tempfile.TemporaryFile()
        self._saved = saved
        os.dup2(self._file.fileno(), 2)

    def __exit__(self, *exc: object) -> None:
        if self._saved is None:
            return
        with contextlib.suppress(Exception):
            sys.stderr.flush()
        os.dup2(self._saved, 2)
        os.close(self._saved)
        self._saved = None
        assert self._file is not None
        self._file.seek(0)
        self._held.append(self._file.read())
        self._file.close()
        self._file = None

    def text(self) -> str:
        return b"".join(self._held).decode("utf-8", errors="replace")

    def replay(self) -> None:
        data = b"".join(self._held)
        self._held.clear()
        if data:
            with contextlib.suppress(OSError):
                os.write(2, data)
