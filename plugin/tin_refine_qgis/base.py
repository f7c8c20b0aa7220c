"""The base every tin-refine algorithm shares: its group, and a help text and
``canExecute`` that say how to install the core when it is missing."""

from __future__ import annotations

from qgis.core import QgsProcessingAlgorithm
from qgis.PyQt.QtCore import QCoreApplication

from . import core


def tr(text: str) -> str:
    return QCoreApplication.translate("tin_refine", text)


class CoreAlgorithm(QgsProcessingAlgorithm):
    """Base of every tin-refine algorithm: the group, and a help text and ``canExecute``
    that say how to install the core when it is missing."""

    HELP = ""

    def group(self) -> str:
        return tr("TIN")

    def groupId(self) -> str:
        return "tin"

    def shortHelpString(self) -> str:
        text = tr(self.HELP)
        if not core.available():
            text = (
                "<p><b>"
                + tr("The tin_refine core is not installed, so this algorithm cannot run.")
                + "</b></p><p>"
                + core.install_text().replace("\n", "</p><p>")
                + "</p>"
                + text
            )
        return text

    def canExecute(self):
        if not core.available():
            return False, core.missing_message()
        return True, ""
