"""Processing algorithm ``tin_refine:buildtin``: the command line's ``tin-refine build``.

Layers are read through the QGIS API into the survey model (:mod:`.reader`), transformed
into one working CRS (:mod:`.working_crs`), built by the same pipeline as the command line
(``tin_refine.pipeline.build_tin``) and written through QGIS feature sinks (:mod:`.sinks`).

No output is created before the TIN is built: every bad input (and a cancel) fails before
any sink exists, so no half-written layer or file is left behind.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import time
from pathlib import Path

from qgis.core import (
    QgsProcessing,
    QgsProcessingException,
    QgsProcessingOutputNumber,
    QgsProcessingOutputString,
    QgsProcessingParameterCrs,
    QgsProcessingParameterDefinition,
    QgsProcessingParameterEnum,
    QgsProcessingParameterFeatureSink,
    QgsProcessingParameterFeatureSource,
    QgsProcessingParameterField,
    QgsProcessingParameterMultipleLayers,
    QgsProcessingParameterNumber,
    QgsProcessingParameterRasterDestination,
    QgsProcessingParameterString,
    QgsVectorLayer,
)

from . import core
from .base import CoreAlgorithm, tr

# The pipeline's choices, spelled here so the dialog builds without the core
# (tests/test_qgis_plugin.py checks they equal tin_refine.pipeline's).
MERGE_RULES = ("shoal", "deep", "mean", "first")
STEINER_Z = ("linear", "surface")
Z_SIGNS = ("down", "up", "auto")  # enum order of Z_POSITIVE / BREAKLINES_Z_POSITIVE

# Share of the progress bar per stage: reading, the pipeline's stages, writing.
_STAGE_SPAN = {
    "read": (0, 15),
    "merge": (15, 20),
    "snap": (20, 25),
    "engine": (25, 70),
    "check": (70, 72),
    "z": (72, 78),
    "domain": (78, 85),
    "grid": (85, 90),  # only with OUTPUT_DEM
    "write": (90, 100),
}
_OUTPUTS = (
    ("OUTPUT_TRIANGLES", "triangles"),
    ("OUTPUT_VERTICES", "vertices"),
    ("OUTPUT_EDGES", "constraint_edges"),
)


class BuildTinAlgorithm(CoreAlgorithm):
    SOUNDINGS = "SOUNDINGS"
    Z_FIELD = "Z_FIELD"
    Z_POSITIVE = "Z_POSITIVE"
    BREAKLINES = "BREAKLINES"
    BREAKLINES_Z_POSITIVE = "BREAKLINES_Z_POSITIVE"
    COASTLINE = "COASTLINE"
    BOUNDARY = "BOUNDARY"
    HAZARDS = "HAZARDS"
    SOUNDINGS_PRIORITY = "SOUNDINGS_PRIORITY"
    SURVEYS = "SURVEYS"
    SURVEY_PRIORITIES = "SURVEY_PRIORITIES"
    COVERAGE = "COVERAGE"
    COVERAGE_PRIORITIES = "COVERAGE_PRIORITIES"
    MERGE_TOLERANCE = "MERGE_TOLERANCE"
    MERGE_RULE = "MERGE_RULE"
    COAST_Z = "COAST_Z"
    STEINER_Z = "STEINER_Z"
    MAX_EDGE = "MAX_EDGE"
    CRS = "CRS"
    VERTICAL_DATUM = "VERTICAL_DATUM"
    MAX_STEINER = "MAX_STEINER"
    CELL_SIZE = "CELL_SIZE"
    OUTPUT_DEM = "OUTPUT_DEM"
    HELP = (
        "Builds a conforming Delaunay TIN (every triangle Delaunay, every breakline, "
        "coastline and boundary a chain of TIN edges) with Z for every vertex, land "
        "removed: the command line's <code>tin-refine build</code>.<br><br>"
        "<b>Soundings</b>: points; Z from the chosen field, else from a depth-named field "
        "(depth, VALSOU, dpt …: positive down), else from the geometry. Say the sign "
        "with <i>Z is positive</i> unless the field is named like depth.<br>"
        "<b>Breaklines</b>: 2-D (Z from the soundings' surface) or 3-D (Z from the line, "
        "its sign stated).<br>"
        "<b>Coastline / land</b>: lines (regions without soundings are land) or polygons "
        "(their inside is land); coastline vertices get <i>Coastline Z</i>.<br>"
        "<b>Boundary</b>: triangles outside it are removed.<br>"
        "<b>Hazards</b>: charted rocks, wrecks and obstructions (S-57 UWTROC, WRECKS, "
        "OBSTRN) added as soundings at their least depth (VALSOU); no merge makes them "
        "deeper.<br>"
        "<b>Several surveys</b>: further sounding layers, each with a priority (the "
        "command line's <code>SOUNDINGS@PRIORITY</code>; higher wins, default 0): within "
        "the coverage of a higher priority (its <i>coverage</i> polygons, e.g. a cell's "
        "M_COVR, each layer given the priority it covers; else the convex hull of its "
        "soundings) lower-priority soundings are dropped and counted. Every vertex names "
        "its <i>contributor</i>, the DEM gets a contributor band.<br>"
        "A layer of an S-57 chart cell means what its object class means: SOUNDG's Z is "
        "a depth, DEPCNT's is VALDCO, M_COVR is the coverage, and the vertical datum is the "
        "cell's (its sounding datum).<br>"
        "Soundings closer than the merge tolerance are merged by the merge rule "
        "(default: the shoalest survives). Geographic input is projected to its UTM "
        "zone unless a working CRS is given.<br><br>"
        "Outputs: triangles (depth_min, depth_max, depth_mean positive down, slope in "
        "degrees, aar, area), vertices (z positive up, depth positive down, source) and "
        "constraint edges (kind); optionally a DEM (GeoTIFF of elevation, uncertainty "
        "and flag at the given cell size, as <i>TIN to DEM</i> writes it)."
    )

    # --- identity ---------------------------------------------------------------------------

    def name(self) -> str:
        return "buildtin"

    def displayName(self) -> str:
        return tr("Build conforming TIN")

    def tags(self) -> list[str]:
        return ["tin", "delaunay", "conforming", "bathymetry", "soundings", "breaklines", "etcm"]

    def createInstance(self) -> BuildTinAlgorithm:
        return BuildTinAlgorithm()

    # --- parameters -------------------------------------------------------------------------

    def initAlgorithm(self, config=None) -> None:
        self.addParameter(
            QgsProcessingParameterFeatureSource(
                self.SOUNDINGS, tr("Soundings"), [QgsProcessing.TypeVectorPoint]
            )
        )
        self.addParameter(
            QgsProcessingParameterField(
                self.Z_FIELD,
                tr("Z field (default: a depth-named field, else the geometry's Z)"),
                parentLayerParameterName=self.SOUNDINGS,
                type=QgsProcessingParameterField.Numeric,
                optional=True,
            )
        )
        self.addParameter(_sign_parameter(self.Z_POSITIVE, tr("Soundings' Z is positive")))
        self.addParameter(
            QgsProcessingParameterMultipleLayers(
                self.BREAKLINES,
                tr("Breaklines (2-D or 3-D lines)"),
                QgsProcessing.TypeVectorLine,
                optional=True,
            )
        )
        self.addParameter(
            _sign_parameter(self.BREAKLINES_Z_POSITIVE, tr("Breaklines' Z is positive"))
        )
        self.addParameter(
            QgsProcessingParameterMultipleLayers(
                self.COASTLINE,
                tr("Coastline lines or land polygons"),
                QgsProcessing.TypeVectorAnyGeometry,
                optional=True,
            )
        )
        self.addParameter(
            QgsProcessingParameterFeatureSource(
                self.BOUNDARY,
                tr("Survey boundary"),
                [QgsProcessing.TypeVectorPolygon],
                optional=True,
            )
        )
        self.addParameter(
            QgsProcessingParameterMultipleLayers(
                self.HAZARDS,
                tr("Hazards (rocks, wrecks, obstructions with VALSOU)"),
                QgsProcessing.TypeVectorAnyGeometry,
                optional=True,
            )
        )
        self.addParameter(
            QgsProcessingParameterNumber(
                self.SOUNDINGS_PRIORITY,
                tr("Soundings' priority (in a compilation of several surveys; higher wins)"),
                QgsProcessingParameterNumber.Integer,
                defaultValue=0,
            )
        )
        self.addParameter(
            QgsProcessingParameterMultipleLayers(
                self.SURVEYS,
                tr("Further surveys (sounding layers; Z field and sign as the soundings')"),
                QgsProcessing.TypeVectorPoint,
                optional=True,
            )
        )
        self.addParameter(
            QgsProcessingParameterString(
                self.SURVEY_PRIORITIES,
                tr("Their priorities, one per layer in order (e.g. 2,1; default 0)"),
                optional=True,
            )
        )
        self.addParameter(
            QgsProcessingParameterMultipleLayers(
                self.COVERAGE,
                tr("Survey coverage polygons (e.g. M_COVR; default: each survey's hull)"),
                QgsProcessing.TypeVectorPolygon,
                optional=True,
            )
        )
        self.addParameter(
            QgsProcessingParameterString(
                self.COVERAGE_PRIORITIES,
                tr("The priority each coverage layer is the coverage of, one per layer"),
                optional=True,
            )
        )
        self.addParameter(
            QgsProcessingParameterNumber(
                self.MERGE_TOLERANCE,
                tr("Merge tolerance (m): closer soundings are merged"),
                QgsProcessingParameterNumber.Double,
                defaultValue=0.01,
                minValue=0.0,
            )
        )
        self.addParameter(
            QgsProcessingParameterNumber(
                self.MAX_EDGE,
                tr("Trim hull triangles with an open edge longer than (m)"),
                QgsProcessingParameterNumber.Double,
                optional=True,
                minValue=0.0,
            )
        )
        self.addParameter(
            QgsProcessingParameterCrs(
                self.CRS,
                tr("Working CRS (default: the soundings' projected CRS, or their UTM zone)"),
                optional=True,
            )
        )
        # Rarely changed: under "Advanced parameters" in the dialog.
        advanced = [
            QgsProcessingParameterEnum(
                self.MERGE_RULE, tr("Merge rule"), options=list(MERGE_RULES), defaultValue=0
            ),
            QgsProcessingParameterNumber(
                self.COAST_Z,
                tr("Coastline Z (elevation of coastline vertices without Z)"),
                QgsProcessingParameterNumber.Double,
                defaultValue=0.0,
            ),
            QgsProcessingParameterEnum(
                self.STEINER_Z,
                tr("Z of added points"),
                options=[tr("linear along their line"), tr("from the surface")],
                defaultValue=0,
            ),
            QgsProcessingParameterString(
                self.VERTICAL_DATUM, tr("Vertical datum name (e.g. MLLW)"), optional=True
            ),
            QgsProcessingParameterNumber(
                self.MAX_STEINER,
                tr("Steiner budget (default: the engine's)"),
                QgsProcessingParameterNumber.Integer,
                optional=True,
                minValue=0,
            ),
        ]
        for parameter in advanced:
            parameter.setFlags(parameter.flags() | QgsProcessingParameterDefinition.FlagAdvanced)
            self.addParameter(parameter)
        self.addParameter(
            QgsProcessingParameterFeatureSink(
                "OUTPUT_TRIANGLES", tr("Triangles"), QgsProcessing.TypeVectorPolygon
            )
        )
        self.addParameter(
            QgsProcessingParameterFeatureSink(
                "OUTPUT_VERTICES", tr("Vertices"), QgsProcessing.TypeVectorPoint, optional=True
            )
        )
        self.addParameter(
            QgsProcessingParameterFeatureSink(
                "OUTPUT_EDGES", tr("Constraint edges"), QgsProcessing.TypeVectorLine, optional=True
            )
        )
        self.addParameter(
            QgsProcessingParameterNumber(
                self.CELL_SIZE,
                tr("DEM cell size (CRS units; needed with a DEM)"),
                QgsProcessingParameterNumber.Double,
                optional=True,
            )
        )
        self.addParameter(
            QgsProcessingParameterRasterDestination(
                self.OUTPUT_DEM,
                tr("DEM (GeoTIFF)"),
                optional=True,
                createByDefault=False,
            )
        )
        for name, label in (
            ("SOUNDINGS_READ", "Soundings read"),
            ("SOUNDINGS_MERGED", "Soundings merged"),
            ("STEINER_ADDED", "Steiner points added"),
            ("VERTICES", "Vertices"),
            ("TRIANGLES", "Triangles"),
        ):
            self.addOutput(QgsProcessingOutputNumber(name, tr(label)))
        self.addOutput(QgsProcessingOutputString("WORKING_CRS", tr("Working CRS")))
        self.addOutput(QgsProcessingOutputString("REPORT", tr("Build report (JSON)")))

    # --- running ----------------------------------------------------------------------------

    def run_algorithm(self, parameters, context, feedback):
        if not core.available():
            raise QgsProcessingException(core.missing_message())
        warning = core.version_warning()
        if warning:
            feedback.reportError(warning, fatalError=False)
        from tin_refine.errors import TinRefineError
        from tin_refine.pipeline import BuildOptions, Cancelled, build_tin

        started = time.perf_counter()
        try:
            self._refuse_input_as_output(parameters, context)
            dem_path, cell = self._dem_request(parameters, context)
            _progress(feedback, "read", 0.0)
            survey, target = self._read_survey(parameters, context)
            for note in survey.notes:
                feedback.pushInfo(note)
            _progress(feedback, "read", 1.0)
            options = BuildOptions(
                merge_tolerance=self.parameterAsDouble(parameters, self.MERGE_TOLERANCE, context),
                merge_rule=MERGE_RULES[self.parameterAsEnum(parameters, self.MERGE_RULE, context)],
                coast_z=self.parameterAsDouble(parameters, self.COAST_Z, context),
                steiner_z=STEINER_Z[self.parameterAsEnum(parameters, self.STEINER_Z, context)],
                max_edge=_optional_number(self, parameters, self.MAX_EDGE, context, float),
                max_steiner=_optional_number(self, parameters, self.MAX_STEINER, context, int),
            )
            read_seconds = time.perf_counter() - started
            surface = build_tin(
                survey,
                options,
                progress=lambda stage, fraction: _progress(feedback, stage, fraction),
                cancel=feedback.isCanceled,
            )
        except Cancelled as exc:
            raise QgsProcessingException(str(exc)) from None
        except (TinRefineError, ValueError, RuntimeError, OSError) as exc:
            raise QgsProcessingException(_one_line(exc)) from None
        from . import dem

        grid = after = None
        dem_figures: dict = {}
        if dem_path:
            if feedback.isCanceled():
                raise QgsProcessingException("cancelled before stage grid")
            _progress(feedback, "grid", 0.0)
            gridding = time.perf_counter()
            try:
                grid = dem.grid(surface, cell)
            except (TinRefineError, ValueError, RuntimeError) as exc:
                raise QgsProcessingException(_one_line(exc)) from None
            dem_figures["seconds"] = time.perf_counter() - gridding
            _progress(feedback, "grid", 1.0)
        if feedback.isCanceled():  # the last moment before any output exists
            raise QgsProcessingException("cancelled before stage write")

        if grid is not None:

            def after() -> None:
                writing = time.perf_counter()
                dem_figures["outputs"] = dem.write_geotiff(grid, dem_path)
                dem_figures["write_seconds"] = time.perf_counter() - writing

        results = self._write(surface, target, parameters, context, feedback, after)
        report = dict(surface.report)
        if grid is not None:
            # the command line's ``dem`` entry (``cli/grid.grid_and_write``), key for key
            report["dem"] = {**dem.summary(grid), **dem_figures}
            results[self.OUTPUT_DEM] = dem_path
        report["timings"] = {
            "read": read_seconds,
            **report.get("timings", {}),
            "total_with_io": time.perf_counter() - started,
        }
        report["inputs"] = survey.input_summary()
        report["outputs"] = [str(results[name]) for name, _ in _OUTPUTS if name in results]
        from . import working_crs

        transforms = context.transformContext()
        report["geodesic"] = working_crs.geodesic_summary(survey, target, transforms)
        for warning in report.get("warnings", []):  # an open coastline end, once
            feedback.reportError(warning, fatalError=False)
        feedback.pushInfo(
            f"{report['soundings_read']} soundings ({report['soundings_merged']} merged), "
            f"{report['steiner_added']} Steiner points -> {report['triangles']} triangles"
        )
        results.update(
            {
                "SOUNDINGS_READ": report["soundings_read"],
                "SOUNDINGS_MERGED": report["soundings_merged"],
                "STEINER_ADDED": report["steiner_added"],
                "VERTICES": report["vertices"],
                "TRIANGLES": report["triangles"],
                "WORKING_CRS": survey.crs,
                "REPORT": json.dumps(report, default=_json_default, sort_keys=True),
            }
        )
        return results

    def _read_survey(self, parameters, context):
        from tin_refine.errors import SurveyError

        from . import reader, working_crs

        vertical_datum = self.parameterAsString(parameters, self.VERTICAL_DATUM, context) or None
        z_field = self.parameterAsString(parameters, self.Z_FIELD, context) or None
        source = self.parameterAsSource(parameters, self.SOUNDINGS, context)
        if source is None:
            raise QgsProcessingException(self.invalidSourceError(parameters, self.SOUNDINGS))
        layer = self.parameterAsVectorLayer(parameters, self.SOUNDINGS, context)
        z_positive = self._sign(parameters, self.Z_POSITIVE, context)
        surveys = self._vector_layers(parameters, self.SURVEYS, context)
        priorities = [
            self.parameterAsInt(parameters, self.SOUNDINGS_PRIORITY, context),
            *self._priorities(parameters, self.SURVEY_PRIORITIES, context, len(surveys), 0),
        ]
        inputs = [(layer, source), *((survey, survey) for survey in surveys)]
        soundings = []
        for (one_layer, one_source), priority in zip(inputs, priorities):
            inp = reader.layer_input(one_layer, one_source)
            points = reader.read_points(
                inp, z_field=z_field, z_positive=z_positive, vertical_datum=vertical_datum
            )
            soundings.append((dataclasses.replace(points, priority=priority), inp.crs))
        notes = []
        for layer in self._vector_layers(parameters, self.HAZARDS, context):
            inp = reader.layer_input(layer, layer)
            hazards, without_depth = reader.read_hazards(inp, vertical_datum=vertical_datum)
            soundings.append((hazards, inp.crs))
            if without_depth:
                notes.append(
                    f"{hazards.source}: {without_depth} hazards without a depth (VALSOU) left out"
                )
        lines = []
        coverages = self._vector_layers(parameters, self.COVERAGE, context)
        levels = self._priorities(
            parameters, self.COVERAGE_PRIORITIES, context, len(coverages), None
        )
        for layer, level in zip(coverages, levels):
            inp = reader.layer_input(layer, layer)
            ring = reader.read_lines(inp, "coverage", vertical_datum=vertical_datum)
            lines.append((dataclasses.replace(ring, priority=level), inp.crs))
        breakline_sign = self._sign(parameters, self.BREAKLINES_Z_POSITIVE, context)
        for layer in self._vector_layers(parameters, self.BREAKLINES, context):
            inp = reader.layer_input(layer, layer)
            kind = "contour" if inp.chart is not None and inp.chart.role == "contour" else None
            lines.append(
                (
                    reader.read_lines(
                        inp,
                        kind or "breakline",
                        z_positive=breakline_sign,
                        vertical_datum=vertical_datum,
                    ),
                    inp.crs,
                )
            )
        for layer in self._vector_layers(parameters, self.COASTLINE, context):
            inp = reader.layer_input(layer, layer)
            kind = reader.coast_kind(layer)
            lines.append((reader.read_lines(inp, kind, vertical_datum=vertical_datum), inp.crs))
        boundary = self.parameterAsSource(parameters, self.BOUNDARY, context)
        if boundary is not None:
            layer = self.parameterAsVectorLayer(parameters, self.BOUNDARY, context)
            inp = reader.layer_input(layer, boundary)
            lines.append(
                (reader.read_lines(inp, "boundary", vertical_datum=vertical_datum), inp.crs)
            )
        crs = self.parameterAsCrs(parameters, self.CRS, context)
        survey, target = working_crs.to_working_crs(
            soundings, lines, context.transformContext(), crs if crs.isValid() else None
        )
        survey.notes += notes
        if vertical_datum:
            survey.vertical_datum = vertical_datum
        if survey.n_soundings == 0:
            raise SurveyError("no soundings: the survey needs at least three soundings")
        return survey, target

    def _priorities(self, parameters, name, context, count, default) -> list[int]:
        """One integer per layer from a comma list such as ``2,1``; ``default`` for all
        when the list is empty (None: the list is needed)."""
        text = (self.parameterAsString(parameters, name, context) or "").strip()
        if not text:
            if default is None and count:
                raise QgsProcessingException(
                    f"{name}: give the priority each layer is the coverage of (e.g. 2,1)"
                )
            return [default] * count
        items = [item.strip() for item in text.split(",")]
        if not all(item.lstrip("-").isdigit() for item in items):
            raise QgsProcessingException(f"{name}: whole numbers separated by commas, not {text!r}")
        if len(items) != count:
            raise QgsProcessingException(
                f"{name}: {len(items)} priorities for {count} layers ({text!r})"
            )
        return [int(item) for item in items]

    def _dem_request(self, parameters, context) -> tuple[str | None, float | None]:
        """The DEM's file and cell size, checked before the build (the CLI's rules for
        ``--dem`` and ``--cell``)."""
        from . import dem

        has_cell = parameters.get(self.CELL_SIZE) not in (None, "")
        path = None
        if parameters.get(self.OUTPUT_DEM) not in (None, ""):
            path = self.parameterAsOutputLayer(parameters, self.OUTPUT_DEM, context) or None
        if path is None:
            if has_cell:
                raise QgsProcessingException("CELL_SIZE needs OUTPUT_DEM")
            return None, None
        if not has_cell:
            raise QgsProcessingException("OUTPUT_DEM needs CELL_SIZE")
        value = parameters[self.CELL_SIZE]
        if not isinstance(value, (int, float)):
            value = self.parameterAsString(parameters, self.CELL_SIZE, context)
        cell = dem.check_cell(value)
        dem.check_destination(path)
        for name, _ in _OUTPUTS:
            if parameters.get(name) is None:
                continue
            other = _destination_path(self.parameterAsOutputLayer(parameters, name, context))
            if other and os.path.realpath(other) == os.path.realpath(path):
                raise QgsProcessingException(f"{path}: given both as OUTPUT_DEM and as {name}")
        return path, cell

    def _vector_layers(self, parameters, name, context) -> list[QgsVectorLayer]:
        layers = self.parameterAsLayerList(parameters, name, context) or []
        for layer in layers:
            if not isinstance(layer, QgsVectorLayer):
                raise QgsProcessingException(f"{layer.name()}: not a vector layer ({name})")
        return layers

    def _sign(self, parameters, name, context) -> str | None:
        sign = Z_SIGNS[self.parameterAsEnum(parameters, name, context)]
        return None if sign == "auto" else sign

    def _refuse_input_as_output(self, parameters, context) -> None:
        """An output file must not be one of the inputs (QGIS would replace the file)."""
        from . import reader

        inputs = set()
        for name in (self.SOUNDINGS, self.BOUNDARY):
            path = reader.file_path(self.parameterAsVectorLayer(parameters, name, context))
            if path:
                inputs.add(os.path.realpath(path))
        for name in (self.BREAKLINES, self.COASTLINE, self.HAZARDS, self.SURVEYS, self.COVERAGE):
            for layer in self.parameterAsLayerList(parameters, name, context) or []:
                path = reader.file_path(layer) if isinstance(layer, QgsVectorLayer) else None
                if path:
                    inputs.add(os.path.realpath(path))
        for name in [n for n, _ in _OUTPUTS] + [self.OUTPUT_DEM]:
            if parameters.get(name) in (None, ""):
                continue
            target = _destination_path(self.parameterAsOutputLayer(parameters, name, context))
            if target and os.path.realpath(target) in inputs:
                raise QgsProcessingException(f"{target}: is an input; refusing to overwrite it")

    def _write(self, surface, target, parameters, context, feedback, after=None) -> dict:
        """Every TIN layer into its sink, then ``after()`` (the DEM, written atomically). A
        sink that fails part-way has its new file removed, and so have the files written
        before it (also when the DEM fails): no half-written output."""
        from . import sinks

        _progress(feedback, "write", 0.0)
        results = {}
        created: list[str] = []  # files this run made (not ones it added a table to)
        wanted = [
            (name, layer)
            for name, layer in _OUTPUTS
            if name == "OUTPUT_TRIANGLES" or parameters.get(name) is not None
        ]
        try:
            for k, (name, layer) in enumerate(wanted):
                path = _destination_path(self.parameterAsOutputLayer(parameters, name, context))
                is_new = bool(path) and not os.path.exists(path)
                sink, dest = self.parameterAsSink(
                    parameters,
                    name,
                    context,
                    sinks.fields_of(layer, surface),
                    sinks.GEOMETRY_TYPES[layer],
                    target,
                )
                if sink is None:
                    if name == "OUTPUT_TRIANGLES":
                        raise QgsProcessingException(self.invalidSinkError(parameters, name))
                    continue
                if is_new:
                    created.append(path)

                def step(fraction: float, k: int = k) -> None:
                    _progress(feedback, "write", (k + fraction) / len(wanted))

                try:
                    sinks.write_layer(sink, surface, layer, step)
                finally:
                    del sink  # flush and close the file now, not at garbage collection
                results[name] = dest
            if after is not None:
                after()
        except (RuntimeError, OSError, ValueError, QgsProcessingException) as exc:
            failure = _one_line(exc)
        else:
            return results
        # Out of the except block: its traceback (and the frames holding the sink) is gone,
        # so the sink is closed before its file is removed.
        for path in created:
            with contextlib.suppress(OSError):
                os.remove(path)
        raise QgsProcessingException(failure)


def _sign_parameter(name: str, description: str) -> QgsProcessingParameterEnum:
    return QgsProcessingParameterEnum(
        name,
        description,
        options=[
            tr("down (depth)"),
            tr("up (elevation)"),
            tr("auto: depth-named fields are positive down, else it must be stated"),
        ],
        defaultValue=2,
    )


def _optional_number(alg, parameters, name, context, kind):
    value = parameters.get(name)
    if value is None or value == "":
        return None
    number = alg.parameterAsDouble(parameters, name, context)
    return kind(number)


def _progress(feedback, stage: str, fraction: float) -> None:
    lo, hi = _STAGE_SPAN.get(stage, (None, None))
    if lo is None:
        return
    if fraction <= 0.0:
        feedback.pushInfo(f"{stage} …")
    feedback.setProgress(lo + fraction * (hi - lo))


def _destination_path(destination: str | None) -> str | None:
    """The file behind a Processing output destination (``/a/b.gpkg``, ``ogr:dbname=...``),
    or None for a memory layer."""
    if not destination or destination.startswith("memory:"):
        return None
    if destination.startswith("ogr:"):
        for part in destination[4:].split():
            if part.startswith("dbname="):
                return part[len("dbname=") :].strip("'\"")
        return None
    path = destination.split("|", 1)[0]
    return path if Path(path).suffix else None


def _one_line(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return lines[0] if lines else type(exc).__name__


def _json_default(value):
    import numpy as np

    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)
