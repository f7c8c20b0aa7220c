"""One entry point for every TIN product format: :func:`write_tin`.

The GeoPackage and Shapefile writers need pyogrio and are imported only when asked for,
so LandXML and 2DM work in an environment without it.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from pathlib import Path

from ..errors import OutputError
from ..survey import SurfaceTin

#: Format names accepted by :func:`write_tin`, and the extensions that select them.
FORMATS = ("gpkg", "shp", "landxml", "2dm")
EXTENSIONS = {
    ".gpkg": "gpkg",
    ".shp": "shp",
    ".xml": "landxml",
    ".landxml": "landxml",
    ".2dm": "2dm",
}
_ALIASES = {"geopackage": "gpkg", "shapefile": "shp", "esri shapefile": "shp", "xml": "landxml"}


def format_for(path: str | os.PathLike[str], format: str | None = None) -> str:
    """The format name for ``path``: ``format`` if given (case-insensitive, with aliases
    such as ``"GeoPackage"``), else from the extension."""
    if format is not None:
        name = format.strip().lower()
        name = _ALIASES.get(name, name)
        if name not in FORMATS:
            raise OutputError(f"{path}: unknown output format {format!r} (one of {FORMATS})")
        return name
    suffix = Path(path).suffix.lower()
    if suffix not in EXTENSIONS:
        known = ", ".join(EXTENSIONS)
        raise OutputError(f"{path}: cannot tell the output format from {suffix!r} ({known})")
    return EXTENSIONS[suffix]


def output_paths(path: str | os.PathLike[str], format: str | None = None) -> list[Path]:
    """The main files :func:`write_tin` makes for ``path`` (two for a Shapefile set)."""
    name = format_for(path, format)
    if name == "shp":
        from .gpkg import shapefile_paths

        return list(shapefile_paths(path).values())
    return [Path(path)]


def output_files(path: str | os.PathLike[str], format: str | None = None) -> list[Path]:
    """Every file :func:`write_tin` may make for ``path``: the main files, a Shapefile
    set's ``.shx``, ``.dbf``, ``.prj`` and ``.cpg``, a 2DM's CRS sidecars."""
    name = format_for(path, format)
    if name == "2dm":
        from .mesh2dm import crs_sidecars

        return [Path(path), *crs_sidecars(path)]
    if name != "shp":
        return output_paths(path, name)
    from .gpkg import SHAPEFILE_PARTS, shapefile_paths

    return [
        shp.with_name(shp.stem + suffix)
        for shp in shapefile_paths(path).values()
        for suffix in SHAPEFILE_PARTS
    ]


#: Modules each format's writer needs beyond numpy (for the CLI's check before the work).
MODULES = {"gpkg": ("pyogrio",), "shp": ("pyogrio",), "landxml": (), "2dm": ()}


def _writer(name: str) -> Callable[..., None]:
    if name in ("gpkg", "shp"):
        from . import gpkg

        return gpkg.write_gpkg if name == "gpkg" else gpkg.write_shapefile
    if name == "landxml":
        from .landxml import write_landxml

        return write_landxml
    from .mesh2dm import write_2dm

    return write_2dm


def write_tin(
    tin: SurfaceTin,
    path: str | os.PathLike[str],
    *,
    format: str | None = None,
    overwrite: bool = False,
    inputs: Iterable[str | os.PathLike[str]] = (),
) -> list[Path]:
    """Write ``tin`` to ``path`` as GeoPackage, Shapefile set, LandXML or 2DM.

    The format is ``format`` (one of :data:`FORMATS`) or follows the extension (``.gpkg``,
    ``.shp``, ``.xml``/``.landxml``, ``.2dm``). Every writer is atomic: nothing appears
    under the target name unless the whole product was written. An existing output is
    replaced only with ``overwrite``; an output that is one of ``inputs`` is refused.
    Returns the main files written (:func:`output_paths`).
    """
    name = format_for(path, format)
    _writer(name)(tin, path, overwrite=overwrite, inputs=list(inputs))
    return output_paths(path, name)
