"""The QGIS plugin object: puts the ``tin_refine`` provider into the Processing registry.

QGIS calls ``initProcessing`` for a plugin with ``hasProcessingProvider=yes`` (also in
``qgis_process``, which has no GUI), then ``initGui`` in the desktop application.
"""

from __future__ import annotations

from qgis.core import QgsApplication

from .provider import TinRefineProvider


class TinRefinePlugin:
    def __init__(self, iface=None) -> None:
        self.iface = iface
        self.provider: TinRefineProvider | None = None

    def initProcessing(self) -> None:
        if self.provider is None:
            self.provider = TinRefineProvider()
            QgsApplication.processingRegistry().addProvider(self.provider)

    def initGui(self) -> None:
        self.initProcessing()

    def unload(self) -> None:
        if self.provider is not None:
            QgsApplication.processingRegistry().removeProvider(self.provider)
            self.provider = None
