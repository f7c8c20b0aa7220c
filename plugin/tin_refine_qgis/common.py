"""What the algorithms on an existing TIN share (``tin_refine:tintodem``,
``tin_refine:contours``): the TIN input parameters, reading them, progress per stage, the
core-missing help, refusing an input as output, and writing sinks with no half-written
output left behind."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable

from qgis.core import (
    QgsProcessing,
    QgsProcessingException,
    QgsProcessingParameterFeatureSource,
    QgsProcessingParameterString,
    QgsVectorLayer,
)

from . import core
from .base import CoreAlgorithm, tr
from .build_tin_algorithm import _destination_path, _one_line


def progress(feedback, spans: dict, stage: str, fraction: float) -> None:
    """``feedback.setProgress`` within the stage's share of the bar; names the stage when
    it starts (as ``tin_refine:buildtin`` does)."""
    lo, hi = spans[stage]
    if fraction <= 0.0:
        feedback.pushInfo(f"{stage} …")
    feedback.setProgress(lo + fraction * (hi - lo))


def check_cancel(feedback, stage: str) -> None:
    if feedback.isCanceled():
        raise QgsProcessingException(f"cancelled before stage {stage}")


class TinInputAlgorithm(CoreAlgorithm):
    """Base of the algorithms that take a TIN layer (``INPUT``, optional ``VERTICES``)."""

    INPUT = "INPUT"
    VERTICES = "VERTICES"
    VERTICAL_DATUM = "VERTICAL_DATUM"

    def add_tin_parameters(self, vertices_help: str | None) -> None:
        self.addParameter(
            QgsProcessingParameterFeatureSource(
                self.INPUT,
                tr("TIN triangles (PolygonZ, e.g. the triangles layer of tin-refine build)"),
                [QgsProcessing.TypeVectorPolygon],
            )
        )
        if vertices_help is not None:
            self.addParameter(
                QgsProcessingParameterFeatureSource(
                    self.VERTICES,
                    tr(vertices_help),
                    [QgsProcessing.TypeVectorPoint],
                    optional=True,
                )
            )

    def add_datum_parameter(self) -> None:
        from qgis.core import QgsProcessingParameterDefinition

        parameter = QgsProcessingParameterString(
            self.VERTICAL_DATUM,
            tr("Vertical datum name (default: the layer's metadata, else unknown)"),
            optional=True,
        )
        parameter.setFlags(parameter.flags() | QgsProcessingParameterDefinition.FlagAdvanced)
        self.addParameter(parameter)

    def start(self, feedback) -> None:
        if not core.available():
            raise QgsProcessingException(core.missing_message())
        warning = core.version_warning()
        if warning:
            feedback.reportError(warning, fatalError=False)

    def read_tin(self, parameters, context, feedback, with_vertices: bool):
        """The :class:`~.tin_layer.TinLayer` of ``INPUT`` (and ``VERTICES``)."""
        from . import tin_layer

        source = self.parameterAsSource(parameters, self.INPUT, context)
        if source is None:
            raise QgsProcessingException(self.invalidSourceError(parameters, self.INPUT))
        layer = self.parameterAsVectorLayer(parameters, self.INPUT, context)
        vertices_layer = vertices_source = None
        if with_vertices and parameters.get(self.VERTICES) not in (None, ""):
            vertices_source = self.parameterAsSource(parameters, self.VERTICES, context)
            if vertices_source is None:
                raise QgsProcessingException(self.invalidSourceError(parameters, self.VERTICES))
            vertices_layer = self.parameterAsVectorLayer(parameters, self.VERTICES, context)
        datum = None
        if self.parameterDefinition(self.VERTICAL_DATUM) is not None:
            datum = self.parameterAsString(parameters, self.VERTICAL_DATUM, context) or None
        read = tin_layer.read_tin(
            layer,
            source,
            vertices_layer,
            vertices_source,
            vertical_datum=datum,
            cancel=feedback.isCanceled,
            sources_wanted=with_vertices,
        )
        for note in read.notes:
            feedback.pushInfo(note)
        return read

    def input_files(self, parameters, context, names: tuple[str, ...]) -> set[str]:
        from . import reader

        files = set()
        for name in names:
            if parameters.get(name) in (None, ""):
                continue
            layer = self.parameterAsLayer(parameters, name, context)
            path = None
            if isinstance(layer, QgsVectorLayer):
                path = reader.file_path(layer)
            elif layer is not None:
                path = layer.source().split("|", 1)[0]
            if path and os.path.exists(path):
                files.add(os.path.realpath(path))
        return files

    def output_path(self, parameters, context, name: str, inputs: set[str]) -> str | None:
        """The file an output goes to (None: memory or not asked for); refuses an input."""
        if parameters.get(name) in (None, ""):
            return None
        target = _destination_path(self.parameterAsOutputLayer(parameters, name, context))
        if target and os.path.realpath(target) in inputs:
            raise QgsProcessingException(f"{target}: is an input; refusing to overwrite it")
        return target

    def write_sinks(self, parameters, context, specs, crs, step, after=None) -> dict:
        """Every wanted sink of ``specs`` ``(name, fields, wkb type, write(sink, step),
        required)``, then ``after()`` (a raster written atomically); a failure removes the
        files this run made, closed first."""
        results: dict = {}
        created: list[str] = []
        wanted = [s for s in specs if s[4] or parameters.get(s[0]) not in (None, "")]
        try:
            for k, (name, fields, wkb_type, write, required) in enumerate(wanted):
                path = _destination_path(self.parameterAsOutputLayer(parameters, name, context))
                is_new = bool(path) and not os.path.exists(path)
                sink, dest = self.parameterAsSink(parameters, name, context, fields, wkb_type, crs)
                if sink is None:
                    if required:
                        raise QgsProcessingException(self.invalidSinkError(parameters, name))
                    continue
                if is_new:
                    created.append(path)
                try:
                    write(sink, lambda f, k=k: step((k + f) / len(wanted)))
                finally:
                    del sink  # flush and close the file now
                results[name] = dest
            if after is not None:
                after()
        except (RuntimeError, OSError, ValueError, QgsProcessingException) as exc:
            failure = _one_line(exc)
        else:
            return results
        for path in created:  # out of the except block: the sinks are closed by now
            with contextlib.suppress(OSError):
                os.remove(path)
        raise QgsProcessingException(failure)


def run_guarded(work: Callable[[], dict]) -> dict:
    """Runs ``work`` turning the core's errors into one-line Processing errors."""
    from tin_refine.errors import TinRefineError
    from tin_refine.pipeline import Cancelled

    try:
        return work()
    except Cancelled as exc:
        raise QgsProcessingException(str(exc)) from None
    except (TinRefineError, ValueError, RuntimeError, OSError) as exc:
        raise QgsProcessingException(_one_line(exc)) from None
