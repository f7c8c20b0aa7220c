"""The base every tin-refine algorithm shares: its group, a help text and
``canExecute`` that say how to install the core when it is missing, and the hand-back
of the engine's kept memory when a run ends."""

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

    def processAlgorithm(self, parameters, context, feedback):
        try:
            return self.run_algorithm(parameters, context, feedback)
        finally:
            # The engine keeps freed large arrays for its next call; in a desktop session
            # the next call may be far off, so QGIS gets the memory back now.
            if core.available():
                import tin_refine

                release = getattr(tin_refine, "release_memory", None)  # older cores lack it
                if release is not None:
                    release()

    def run_algorithm(self, parameters, context, feedback):
        raise NotImplementedError
