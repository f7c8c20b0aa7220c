"""The Processing provider ``tin_refine``: registers the algorithms, with or without the
core (without it, each algorithm explains how to install it instead of running)."""

from __future__ import annotations

from qgis.core import QgsProcessingProvider
from qgis.PyQt.QtGui import QIcon

from . import core
from .build_tin_algorithm import BuildTinAlgorithm
from .contours_algorithm import ContoursAlgorithm
from .tan_map_algorithm import TanMapAlgorithm
from .tin_to_dem_algorithm import TinToDemAlgorithm


class TinRefineProvider(QgsProcessingProvider):
    def id(self) -> str:
        return "tin_refine"

    def name(self) -> str:
        return "tin-refine"

    def longName(self) -> str:
        if core.available():
            return f"tin-refine {core.VERSION} (core {core.CORE_VERSION})"
        return f"tin-refine {core.VERSION} (core not installed)"

    def icon(self) -> QIcon:
        return QIcon(str(core.PLUGIN_DIR / "icon.svg"))

    def svgIconPath(self) -> str:
        return str(core.PLUGIN_DIR / "icon.svg")

    def versionInfo(self) -> str:
        return core.VERSION

    def supportedOutputRasterLayerExtensions(self) -> list[str]:
        return ["tif", "tiff"]  # DEMs are GeoTIFFs written through QGIS's GDAL

    def defaultRasterFileExtension(self) -> str:
        return "tif"

    def loadAlgorithms(self) -> None:
        self.addAlgorithm(BuildTinAlgorithm())
        self.addAlgorithm(TinToDemAlgorithm())
        self.addAlgorithm(ContoursAlgorithm())
        self.addAlgorithm(TanMapAlgorithm())
