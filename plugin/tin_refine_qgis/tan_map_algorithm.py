"""Processing algorithm ``tin_refine:tanmap``: the command line's ``tin-refine tan -o
MAP.tif`` on a TIN layer: how well a vehicle can fix its position over each cell.

The TIN comes back from its layers by :mod:`.tin_layer`, the DEM is gridded as
``tin_refine:tintodem`` grids it (:mod:`.dem`), and the map is the core's
(``tin_refine.products.tan``: numpy and the engine). Written through QGIS's own GDAL with
the bands, units and tags of the command line's file (tiled GeoTIFF, as the DEM),
atomically.
"""

from __future__ import annotations

import json

from qgis.core import (
    QgsProcessingException,
    QgsProcessingOutputNumber,
    QgsProcessingOutputString,
    QgsProcessingParameterDefinition,
    QgsProcessingParameterEnum,
    QgsProcessingParameterExtent,
    QgsProcessingParameterNumber,
    QgsProcessingParameterRasterDestination,
)

from . import common
from .common import tr
from .tin_to_dem_algorithm import DEFAULT_ORDER, S44_ORDERS

#: ``tin_refine.products.tan.SENSOR_KINDS`` and ``CLASSES``, spelled here so the dialog
#: builds without the core; tests/test_qgis_tan.py checks them.
SENSORS = ("multibeam", "dvl", "single")
CLASSES = ("none", "poor", "fair", "good")

_SPANS = {"read": (0, 30), "grid": (30, 50), "map": (50, 85), "write": (85, 100)}
Double = QgsProcessingParameterNumber.Double
Integer = QgsProcessingParameterNumber.Integer

#: (name, label, type, default, minimum, advanced): the fix and the sensor, as the
#: command line's options (same defaults).
NUMBERS = (
    ("WINDOW", "Window: metres of track a fix uses (and the roughness square)", Double, 100.0,
     0.0, False),
    ("HEADING", "Heading of the fixes, degrees clockwise from grid north", Double, 0.0,
     -360.0, False),
    ("SENSOR_SIGMA", "Depth noise of one beam, 1-sigma, metres", Double, 0.1, 0.0, False),
    ("SWATH_WIDTH", "Multibeam swath width across track, metres", Double, 100.0, 0.0, True),
    ("BEAMS", "Multibeam beams", Integer, 128, 1, True),
    ("BEAM_ANGLE", "DVL beam angle from vertical, degrees", Double, 30.0, 0.0, True),
    ("ALTITUDE", "Altitude above the seabed, metres", Double, 30.0, 0.0, True),
    ("BEAM_WIDTH", "Beam width, degrees", Double, 1.5, 0.0, True),
    ("SPEED", "Vehicle speed, m/s", Double, 1.5, 0.0, True),
    ("PING_RATE", "Pings per second", Double, 1.0, 0.0, True),
    ("CLASS_GOOD", "Class good: position bound at most, metres", Double, 2.0, 0.0, True),
    ("CLASS_FAIR", "Class fair: position bound at most, metres", Double, 5.0, 0.0, True),
    ("CLASS_POOR", "Class poor: position bound at most, metres", Double, 15.0, 0.0, True),
    ("MIN_RELIEF", "Class none below this relief (std of depth) over noise", Double, 0.5,
     0.0, True),
)  # fmt: skip


class TanMapAlgorithm(common.TinInputAlgorithm):
    CELL_SIZE = "CELL_SIZE"
    EXTENT = "EXTENT"
    SENSOR = "SENSOR"
    S44_ORDER = "S44_ORDER"
    OUTPUT = "OUTPUT"
    HELP = (
        "How well a vehicle can fix its position by matching measured depths against this "
        "TIN, at every cell of the DEM's grid: the command line's <code>tin-refine tan -o "
        "MAP.tif</code>.<br><br>"
        "A fix at a cell uses the depths the <b>sensor</b> measures while the vehicle runs "
        "<b>window</b> metres along <b>heading</b> through it: a multibeam swath of "
        "<i>beams</i> across <i>swath width</i>, the four beams of a DVL (<i>beam "
        "angle</i>, <i>altitude</i>) or a single beam, a ping every <i>speed / ping "
        "rate</i> metres. Each map cell it reads counts once, with the variance "
        "sigma_s²/n + sigma_m², sigma_m the DEM's 95 % uncertainty / 1.96.<br>"
        "<b>Cell size</b> (default: the sensor's resolution) and <b>extent</b> as in "
        "<i>TIN to DEM</i>.<br><br>"
        "Output bands: depth gradient east and north (of the TIN's planes), slope, "
        "roughness, relief, the Fisher information J (ee, en, nn), the Cramér–Rao bound "
        "sqrt(trace(J⁻¹)) (<i>position_bound_m</i>; +inf where no fix is possible), the "
        "worst axis and its azimuth, the suitability class (0 none, 1 poor, 2 fair, 3 "
        "good), the noise of one measurement and sigma_m; NaN where the DEM is nodata or "
        "the fix leaves it. See the project's docs/tan.md."
    )

    def name(self) -> str:
        return "tanmap"

    def displayName(self) -> str:
        return tr("Terrain-aided navigation map")

    def tags(self) -> list[str]:
        return ["tin", "tan", "trn", "navigation", "auv", "cramer-rao", "suitability",
                "bathymetry"]  # fmt: skip

    def createInstance(self) -> TanMapAlgorithm:
        return TanMapAlgorithm()

    def initAlgorithm(self, config=None) -> None:
        self.add_tin_parameters(
            "TIN vertices (PointZ with source: which vertices are soundings; optional)"
        )
        self.addParameter(
            QgsProcessingParameterNumber(
                self.CELL_SIZE, tr("Cell size (CRS units; default: the sensor's resolution)"),
                Double, optional=True,
            )
        )  # fmt: skip
        self.addParameter(
            QgsProcessingParameterExtent(
                self.EXTENT, tr("Extent (default: the TIN's, snapped to the cell)"), optional=True
            )
        )
        self.addParameter(
            QgsProcessingParameterEnum(self.SENSOR, tr("Sensor"), options=list(SENSORS),
                                       defaultValue=0)
        )  # fmt: skip
        for name, label, kind, default, minimum, advanced in NUMBERS:
            p = QgsProcessingParameterNumber(name, tr(label), kind, defaultValue=default,
                                             minValue=minimum)  # fmt: skip
            if advanced:
                p.setFlags(p.flags() | QgsProcessingParameterDefinition.FlagAdvanced)
            self.addParameter(p)
        order = QgsProcessingParameterEnum(
            self.S44_ORDER, tr("IHO S-44 order of the DEM's uncertainty (gives sigma_m)"),
            options=list(S44_ORDERS), defaultValue=DEFAULT_ORDER,
        )  # fmt: skip
        order.setFlags(order.flags() | QgsProcessingParameterDefinition.FlagAdvanced)
        self.addParameter(order)
        self.add_datum_parameter()
        self.addParameter(QgsProcessingParameterRasterDestination(self.OUTPUT, tr("TAN map")))
        self.addOutput(QgsProcessingOutputNumber("NX", tr("Columns")))
        self.addOutput(QgsProcessingOutputNumber("NY", tr("Rows")))
        for name in CLASSES:
            self.addOutput(QgsProcessingOutputNumber(f"CELLS_{name.upper()}",
                                                     tr(f"Cells of class {name}")))  # fmt: skip
        self.addOutput(QgsProcessingOutputString("SUMMARY", tr("Map summary (JSON)")))

    def run_algorithm(self, parameters, context, feedback):
        self.start(feedback)
        return common.run_guarded(lambda: self._run(parameters, context, feedback))

    def _options(self, parameters, context):
        from tin_refine.products.tan import Sensor, TanOptions, Thresholds

        def number(name: str) -> float:
            return self.parameterAsDouble(parameters, name, context)

        sensor = Sensor(
            kind=SENSORS[self.parameterAsEnum(parameters, self.SENSOR, context)],
            sigma=number("SENSOR_SIGMA"),
            swath_width=number("SWATH_WIDTH"),
            beams=self.parameterAsInt(parameters, "BEAMS", context),
            beam_angle=number("BEAM_ANGLE"),
            altitude=number("ALTITUDE"),
            beam_width=number("BEAM_WIDTH"),
            speed=number("SPEED"),
            ping_rate=number("PING_RATE"),
        )
        thresholds = Thresholds(number("CLASS_GOOD"), number("CLASS_FAIR"), number("CLASS_POOR"),
                                min_relief=number("MIN_RELIEF"))  # fmt: skip
        return TanOptions(window=number("WINDOW"), heading=number("HEADING"), sensor=sensor,
                          thresholds=thresholds)  # fmt: skip

    def _run(self, parameters, context, feedback) -> dict:
        from tin_refine.products.tan.cellmap import BANDS, map_of_terrain
        from tin_refine.products.tan.metadata import band_statistics, tan_tags
        from tin_refine.products.tan.terrain import terrain_of

        from . import dem

        options = self._options(parameters, context)
        cell = None
        if parameters.get(self.CELL_SIZE) not in (None, ""):
            cell = dem.check_cell(parameters[self.CELL_SIZE])
        inputs = self.input_files(parameters, context, (self.INPUT, self.VERTICES))
        path = self.output_path(parameters, context, self.OUTPUT, inputs)
        if not path:
            raise QgsProcessingException(f"{self.OUTPUT}: give a GeoTIFF file (.tif)")
        dem.check_destination(path, self.OUTPUT)
        order = S44_ORDERS[self.parameterAsEnum(parameters, self.S44_ORDER, context)]

        common.progress(feedback, _SPANS, "read", 0.0)
        read = self.read_tin(parameters, context, feedback, with_vertices=True)
        if read.crs.isGeographic():
            raise QgsProcessingException(
                f"{read.where}: its CRS is geographic; TAN needs a projected CRS in metres"
            )
        common.progress(feedback, _SPANS, "read", 1.0)
        common.check_cancel(feedback, "grid")
        common.progress(feedback, _SPANS, "grid", 0.0)
        grid = dem.grid(read.tin, cell or options.sensor.resolution(),
                        bounds=self._bounds(parameters, context, read.crs), order=order,
                        triangles=True)  # fmt: skip
        terrain = terrain_of(read.tin, grid)
        common.progress(feedback, _SPANS, "grid", 1.0)
        common.check_cancel(feedback, "map")
        common.progress(feedback, _SPANS, "map", 0.0)
        tan = map_of_terrain(terrain, options)
        common.progress(feedback, _SPANS, "map", 1.0)
        common.check_cancel(feedback, "write")
        common.progress(feedback, _SPANS, "write", 0.0)
        bands = [(name, unit, tan.bands[name]) for name, unit, _ in BANDS]
        band_tags = [{"meaning": meaning, **band_statistics(tan.bands[name])}
                     for name, _, meaning in BANDS]  # fmt: skip
        dem.write_bands(grid, path, bands, {"AREA_OR_POINT": "Area", **tan_tags(tan)},
                        band_tags=band_tags)  # fmt: skip
        common.progress(feedback, _SPANS, "write", 1.0)
        summary = tan.summary()
        counts = summary["class_cells"]
        feedback.pushInfo(
            f"{grid.nx} x {grid.ny} cells of {grid.cell:g} ("
            + ", ".join(f"{n} {k}" for k, n in counts.items())
            + f") -> {path}"
        )
        return {
            self.OUTPUT: path,
            "NX": grid.nx,
            "NY": grid.ny,
            **{f"CELLS_{k.upper()}": n for k, n in counts.items()},
            "SUMMARY": json.dumps(summary, sort_keys=True),
        }

    def _bounds(self, parameters, context, crs):
        if parameters.get(self.EXTENT) in (None, ""):
            return None
        rect = self.parameterAsExtent(parameters, self.EXTENT, context, crs)
        if rect.isNull() or rect.isEmpty():
            raise QgsProcessingException(f"{self.EXTENT}: the extent is empty")
        return (rect.xMinimum(), rect.yMinimum(), rect.xMaximum(), rect.yMaximum())
