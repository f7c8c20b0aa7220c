"""The tin_refine core inside QGIS's Python: imported once, or explained when missing.

The plugin is pure Python; the engine is the compiled ``tin_refine`` package (one abi3
wheel). QGIS does not install it, so the plugin must load without it: the provider and its
algorithms still register, and the dialog, the help and the error say how to install it.
Nothing here imports the core's I/O layer (``tin_refine.io``: pyogrio, pyproj, shapely),
which would bring pip's own GDAL/GEOS/PROJ into QGIS (DESIGN.md §1).
"""

from __future__ import annotations

import configparser
import platform
import sys
from pathlib import Path

#: The plugin release and the core release it is made for are the same version.
PLUGIN_DIR = Path(__file__).resolve().parent


def _plugin_version() -> str:
    meta = configparser.ConfigParser()
    meta.read(PLUGIN_DIR / "metadata.txt", encoding="utf-8")
    return meta.get("general", "version", fallback="0.0.0")


VERSION = _plugin_version()

try:  # the core: numpy (QGIS's own) and the compiled engine
    import tin_refine
    from tin_refine import pipeline as _pipeline  # noqa: F401 - imports the engine kernels

    CORE_VERSION: str | None = str(tin_refine.__version__)
    IMPORT_ERROR: BaseException | None = None
except Exception as exc:  # noqa: BLE001 - any failure means "no usable core"
    CORE_VERSION = None
    IMPORT_ERROR = exc


def available() -> bool:
    """Whether ``tin_refine`` (with its compiled engine) imports in this Python."""
    return IMPORT_ERROR is None


def wheel_platform() -> str:
    """The wheel platform tag to look for on this machine (a hint, not a guarantee)."""
    machine = platform.machine().lower() or "x86_64"
    if sys.platform.startswith("linux"):
        return f"manylinux_*_{machine}"
    if sys.platform == "darwin":
        return "macosx_*"
    if sys.platform == "win32":
        return "win_amd64"
    return "<platform>"


def install_text() -> str:
    """Plain-text instructions for installing the core into QGIS's Python (one paragraph
    per line: fit for the help panel and for an error message)."""
    wheel = f"tin_refine-{VERSION}-cp39-abi3-<platform>.whl"
    return (
        f"tin-refine needs its core, the Python package tin_refine {VERSION}: one compiled "
        f"wheel ({wheel}, on this machine <platform> looks like {wheel_platform()}), "
        "installed into the Python that QGIS runs. numpy comes from QGIS's own Python, so "
        "install the wheel without its dependencies.\n"
        f"Debian/Ubuntu QGIS: /usr/bin/python3 -m pip install --user --no-deps {wheel} "
        "(Debian 12's pip refuses --user installs unless you add --break-system-packages; "
        "with --user --no-deps it writes only to ~/.local, never to the system).\n"
        f"Windows (OSGeo4W Shell): python -m pip install --no-deps {wheel}.\n"
        "macOS: /Applications/QGIS.app/Contents/MacOS/bin/python3 -m pip install --user "
        f"--no-deps {wheel}.\n"
        "Do not pip-install GDAL, shapely, pyproj, rasterio or h5py into QGIS: those wheels "
        "bundle their own libraries and can crash QGIS. Restart QGIS after installing. "
        "See the plugin's README.md."
    )


def missing_message() -> str:
    """One line for an error: why the core did not import and what to run."""
    wheel = f"tin_refine-{VERSION}-cp39-abi3-<platform>.whl"
    reason = (str(IMPORT_ERROR).strip().splitlines() or [type(IMPORT_ERROR).__name__])[0]
    return (
        f"the tin_refine core is not installed in QGIS's Python ({reason}); install it "
        f"with: /usr/bin/python3 -m pip install --user --no-deps {wheel} (Debian's QGIS; "
        "Debian 12 also needs --break-system-packages; numpy comes from QGIS's Python; see "
        "the plugin's README.md), then restart QGIS"
    )


def version_warning() -> str | None:
    """A note when the installed core is not the release this plugin is made for."""
    if CORE_VERSION is not None and CORE_VERSION != VERSION:
        return f"tin_refine core {CORE_VERSION} is installed; this plugin is made for {VERSION}"
    return None
