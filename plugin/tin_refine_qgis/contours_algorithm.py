"""Processing algorithm ``tin_refine:contours``: the command line's ``tin-refine contours``
on a TIN layer.

Contours (``VALDCO``, ``safety``, ``closed``) and depth areas (``DRVAL1``, ``DRVAL2``) are
the core's (``tin_refine.products.contours``: ``choose_levels``, ``contours``,
``depth_areas``; numpy and the engine), computed exactly on the triangles; they are
written through QGIS sinks only once both are computed, so a bad input or a cancel leaves
no output, and a sink failing part-way has the files of this run removed.
"""

from __future__ import annotations

import json

import numpy as np
from qgis.core import (
    QgsProcessing,
    QgsProcessingException,
    QgsProcessingOutputNumber,
    QgsProcessingOutputString,
    QgsProcessingParameterFeatureSink,
    QgsProcessingParameterNumber,
    QgsProcessingParameterString,
)

from . import common
from .common import tr

_SPANS = {"read": (0, 30), "contours": (30, 50), "areas": (50, 75), "write": (75, 100)}


def parse_levels(text: str) -> list[float]:
    """``"2, 5,10"`` → ``[2.0, 5.0, 10.0]`` (the command line's ``--levels``)."""
    try:
        values = [float(v) for v in str(text).replace(" ", "").split(",") if v]
    except ValueError:
        raise QgsProcessingException(f"LEVELS: not a list of depths: {text!r}") from None
    if not values:
        raise QgsProcessingException("LEVELS: no levels given")
    return values


class ContoursAlgorithm(common.TinInputAlgorithm):
    LEVELS = "LEVELS"
    INTERVAL = "INTERVAL"
    BASE = "BASE"
    SAFETY_DEPTH = "SAFETY_DEPTH"
    OUTPUT_CONTOURS = "OUTPUT_CONTOURS"
    OUTPUT_DEPTH_AREAS = "OUTPUT_DEPTH_AREAS"
    HELP = (
        "Depth contours (VALDCO) and depth areas (DRVAL1, DRVAL2) computed exactly on the "
        "triangles of a TIN: the command line's <code>tin-refine contours</code>.<br><br>"
        "<b>TIN triangles</b>: a PolygonZ layer of triangles (Z elevation, positive up), "
        "e.g. the triangles layer of <i>Build conforming TIN</i>.<br>"
        "<b>Levels</b> are depths in metres, positive down: a comma-separated list, or a "
        "level every <b>interval</b> metres counted from <b>base</b>. A vertex exactly at "
        "a level counts as deeper than it; contours run with the deeper side on their "
        "right.<br>"
        "<b>Safety depth</b>: the shallowest level deeper than or equal to it is the "
        "safety contour (S-52); its lines have <i>safety</i> set.<br><br>"
        "Outputs: contours (LineString: VALDCO, safety, closed) and depth areas (Polygon: "
        "DRVAL1 the shallower, DRVAL2 the deeper bound; together they tile the TIN)."
    )

    def name(self) -> str:
        return "contours"

    def displayName(self) -> str:
        return tr("Contours / depth areas")

    def tags(self) -> list[str]:
        return ["tin", "contours", "depth areas", "depare", "depcnt", "valdco", "drval", "s-57"]

    def createInstance(self) -> ContoursAlgorithm:
        return ContoursAlgorithm()

    def initAlgorithm(self, config=None) -> None:
        self.add_tin_parameters(None)
        self.addParameter(
            QgsProcessingParameterString(
                self.LEVELS, tr("Levels: depths, comma-separated (e.g. 2,5,10,20)"), optional=True
            )
        )
        self.addParameter(
            QgsProcessingParameterNumber(
                self.INTERVAL,
                tr("Or a level every (m of depth)"),
                QgsProcessingParameterNumber.Double,
                optional=True,
            )
        )
        self.addParameter(
            QgsProcessingParameterNumber(
                self.BASE,
                tr("Depth the interval counts from (m)"),
                QgsProcessingParameterNumber.Double,
                defaultValue=0.0,
            )
        )
        self.addParameter(
            QgsProcessingParameterNumber(
                self.SAFETY_DEPTH,
                tr("Safety depth (m): flags the safety contour"),
                QgsProcessingParameterNumber.Double,
                optional=True,
            )
        )
        self.addParameter(
            QgsProcessingParameterFeatureSink(
                self.OUTPUT_CONTOURS, tr("Contours"), QgsProcessing.TypeVectorLine
            )
        )
        self.addParameter(
            QgsProcessingParameterFeatureSink(
                self.OUTPUT_DEPTH_AREAS,
                tr("Depth areas"),
                QgsProcessing.TypeVectorPolygon,
                optional=True,
            )
        )
        for name, label in (("CONTOUR_LINES", "Contour lines"), ("DEPTH_AREAS", "Depth areas")):
            self.addOutput(QgsProcessingOutputNumber(name, tr(label)))
        self.addOutput(QgsProcessingOutputNumber("SAFETY_CONTOUR", tr("Safety contour (m)")))
        self.addOutput(QgsProcessingOutputString("LEVELS_USED", tr("Levels (m, comma list)")))
        self.addOutput(QgsProcessingOutputString("SUMMARY", tr("Summary (JSON)")))

    def run_algorithm(self, parameters, context, feedback):
        self.start(feedback)
        return common.run_guarded(lambda: self._run(parameters, context, feedback))

    def _run(self, parameters, context, feedback) -> dict:
        from tin_refine.products import contours as products

        from . import sinks

        levels, interval, base = self._levels(parameters, context)
        safety = None
        if parameters.get(self.SAFETY_DEPTH) not in (None, ""):
            safety = self.parameterAsDouble(parameters, self.SAFETY_DEPTH, context)
        inputs = self.input_files(parameters, context, (self.INPUT,))
        for name in (self.OUTPUT_CONTOURS, self.OUTPUT_DEPTH_AREAS):
            self.output_path(parameters, context, name, inputs)
        want_areas = parameters.get(self.OUTPUT_DEPTH_AREAS) not in (None, "")

        common.progress(feedback, _SPANS, "read", 0.0)
        read = self.read_tin(parameters, context, feedback, with_vertices=False)
        tin = read.tin
        common.progress(feedback, _SPANS, "read", 1.0)
        chosen = products.choose_levels(tin.depth, levels, interval, base)
        common.check_cancel(feedback, "contours")
        common.progress(feedback, _SPANS, "contours", 0.0)
        lines = products.contours(tin, chosen, safety_depth=safety)
        common.progress(feedback, _SPANS, "contours", 1.0)
        areas = None
        if want_areas:
            common.check_cancel(feedback, "areas")
            common.progress(feedback, _SPANS, "areas", 0.0)
            areas = products.depth_areas(tin, chosen)
            common.progress(feedback, _SPANS, "areas", 1.0)
        common.check_cancel(feedback, "write")
        common.progress(feedback, _SPANS, "write", 0.0)

        line_wkb = products.linestring_wkb(lines.xy, lines.offsets)
        line_rows = [
            [float(v), bool(s), bool(c)]
            for v, s, c in zip(lines.valdco.tolist(), lines.safety.tolist(), lines.closed.tolist())
        ]
        specs = [
            (
                self.OUTPUT_CONTOURS,
                sinks.product_fields("contours"),
                sinks.PRODUCT_GEOMETRY_TYPES["contours"],
                lambda sink, step: sinks.write_wkb_features(
                    sink, line_wkb, line_rows, sinks.product_fields("contours"), "contours", step
                ),
                True,
            )
        ]
        if areas is not None:
            area_wkb = products.polygon_wkb(areas)
            area_rows = [[float(a), float(b)] for a, b in zip(areas.drval1, areas.drval2)]
            specs.append(
                (
                    self.OUTPUT_DEPTH_AREAS,
                    sinks.product_fields("depth_areas"),
                    sinks.PRODUCT_GEOMETRY_TYPES["depth_areas"],
                    lambda sink, step: sinks.write_wkb_features(
                        sink,
                        area_wkb,
                        area_rows,
                        sinks.product_fields("depth_areas"),
                        "depth areas",
                        step,
                    ),
                    False,
                )
            )
        results = self.write_sinks(
            parameters,
            context,
            specs,
            read.crs,
            lambda f: common.progress(feedback, _SPANS, "write", f),
        )
        common.progress(feedback, _SPANS, "write", 1.0)
        figures = products.summary(lines, areas)
        figures["triangles"] = tin.n_triangles
        if safety is not None and lines.safety_level is None:
            feedback.pushInfo(
                f"no contour level is at or deeper than the safety depth {safety:g} m"
            )
        feedback.pushInfo(
            f"{lines.n_parts} contour lines at {len(chosen)} levels"
            + ("" if areas is None else f", {areas.n_polygons} depth areas")
        )
        results.update(
            {
                "CONTOUR_LINES": lines.n_parts,
                "DEPTH_AREAS": areas.n_polygons if areas is not None else 0,
                "SAFETY_CONTOUR": lines.safety_level,
                "LEVELS_USED": ",".join(str(v) for v in np.asarray(chosen).tolist()),
                "SUMMARY": json.dumps(figures, sort_keys=True, default=float),
            }
        )
        return results

    def _levels(self, parameters, context):
        has_levels = parameters.get(self.LEVELS) not in (None, "")
        has_interval = parameters.get(self.INTERVAL) not in (None, "")
        if has_levels == has_interval:
            raise QgsProcessingException("give either LEVELS or INTERVAL (one of them)")
        base = self.parameterAsDouble(parameters, self.BASE, context)
        if has_levels:
            return (
                parse_levels(self.parameterAsString(parameters, self.LEVELS, context)),
                None,
                base,
            )
        interval = self.parameterAsDouble(parameters, self.INTERVAL, context)
        return None, interval, base
