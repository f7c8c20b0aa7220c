"""Processing algorithm ``tin_refine:tintodem``: the command line's ``tin-refine grid`` for
GeoTIFF, on a TIN layer.

The TIN comes back from its triangles layer (and optionally its vertices layer, for which
vertices are soundings) by :mod:`.tin_layer`; it is gridded by the core
(``tin_refine.products.grid.grid_surface``) and written through QGIS's own GDAL by
:mod:`.dem`, atomically: a bad input, a cancel or a failing write leaves no file.
"""

from __future__ import annotations

import json

from qgis.core import (
    QgsProcessingException,
    QgsProcessingOutputNumber,
    QgsProcessingOutputString,
    QgsProcessingParameterEnum,
    QgsProcessingParameterExtent,
    QgsProcessingParameterNumber,
    QgsProcessingParameterRasterDestination,
    QgsProcessingParameterRasterLayer,
)

from . import common
from .common import tr

#: The S-44 orders of ``tin_refine.products.grid.S44_ORDERS`` (and ``--s44-order``), spelled
#: here so the dialog builds without the core; tests/test_qgis_plugin.py checks them.
S44_ORDERS = ("exclusive", "special", "1a", "1b", "2")
DEFAULT_ORDER = S44_ORDERS.index("1a")

_SPANS = {"read": (0, 40), "grid": (40, 80), "write": (80, 100)}


class TinToDemAlgorithm(common.TinInputAlgorithm):
    CELL_SIZE = "CELL_SIZE"
    EXTENT = "EXTENT"
    TEMPLATE = "TEMPLATE"
    S44_ORDER = "S44_ORDER"
    OUTPUT_DEM = "OUTPUT_DEM"
    HELP = (
        "Grids a TIN into a GeoTIFF: the TIN's linear interpolant at every cell centre "
        "(cells outside the triangles are nodata), the command line's "
        "<code>tin-refine grid</code>.<br><br>"
        "<b>TIN triangles</b>: a PolygonZ layer of triangles, e.g. the triangles layer "
        "written by <i>Build conforming TIN</i> or <code>tin-refine build</code>; vertices "
        "are matched by exact coordinates, Z (elevation, positive up) from the geometry.<br>"
        "<b>TIN vertices</b> (optional): its vertices layer, whose <i>source</i> says which "
        "vertices are soundings. Without it no vertex is known as a sounding: every vertex "
        "stands for one in the uncertainty model and the extrapolation distance, and no "
        "cell is flagged 1 (measured-adjacent).<br>"
        "<b>Cell size</b> (CRS units), with an optional <b>extent</b> (default: the TIN's, "
        "snapped outward to multiples of the cell), or a <b>template raster</b> whose "
        "origin, cell size and shape are taken.<br><br>"
        "Output: the command line's Cloud-Optimized GeoTIFF, float32 bands, "
        "1 elevation (metres, positive up), 2 uncertainty (metres, 95 %: the soundings' "
        "own, else the IHO S-44 allowance of the chosen order, with the interpolation "
        "part), 3 flag (1 measured-adjacent, 2 interpolated, 3 extrapolated: no "
        "uncertainty), 4 interpolation_uncertainty (metres, 95 %) and, when the vertices "
        "layer has a <i>contributor</i> field, 5 contributor (the input each cell leans "
        "on; names in the CONTRIBUTORS tag and the band's attribute table); nodata NaN; "
        "CRS compounded with the height CRS of the vertical datum; tags Z_POSITIVE, "
        "VERTICAL_DATUM, VERTICAL_UNITS."
    )

    def name(self) -> str:
        return "tintodem"

    def displayName(self) -> str:
        return tr("TIN to DEM")

    def tags(self) -> list[str]:
        return ["tin", "dem", "grid", "raster", "geotiff", "bathymetry", "uncertainty", "s-44"]

    def createInstance(self) -> TinToDemAlgorithm:
        return TinToDemAlgorithm()

    def initAlgorithm(self, config=None) -> None:
        self.add_tin_parameters(
            "TIN vertices (PointZ with source: which vertices are soundings; optional)"
        )
        self.addParameter(
            QgsProcessingParameterNumber(
                self.CELL_SIZE,
                tr("Cell size (CRS units; not with a template)"),
                QgsProcessingParameterNumber.Double,
                optional=True,
            )
        )
        self.addParameter(
            QgsProcessingParameterExtent(
                self.EXTENT, tr("Extent (default: the TIN's, snapped to the cell)"), optional=True
            )
        )
        self.addParameter(
            QgsProcessingParameterRasterLayer(
                self.TEMPLATE,
                tr("Template raster (origin, cell size and shape; instead of cell size)"),
                optional=True,
            )
        )
        self.addParameter(
            QgsProcessingParameterEnum(
                self.S44_ORDER,
                tr("IHO S-44 order (TVU at a sounding)"),
                options=list(S44_ORDERS),
                defaultValue=DEFAULT_ORDER,
            )
        )
        self.add_datum_parameter()
        self.addParameter(
            QgsProcessingParameterRasterDestination(self.OUTPUT_DEM, tr("DEM (GeoTIFF)"))
        )
        for name, label in (
            ("NX", "Columns"),
            ("NY", "Rows"),
            ("VALID_CELLS", "Cells with data"),
            ("MEASURED_ADJACENT_CELLS", "Measured-adjacent cells"),
        ):
            self.addOutput(QgsProcessingOutputNumber(name, tr(label)))
        self.addOutput(QgsProcessingOutputString("GRID", tr("Grid summary (JSON)")))

    def run_algorithm(self, parameters, context, feedback):
        self.start(feedback)
        return common.run_guarded(lambda: self._run(parameters, context, feedback))

    def _run(self, parameters, context, feedback) -> dict:
        from . import dem

        cell, use_template = self._cell(parameters, context)
        inputs = self.input_files(parameters, context, (self.INPUT, self.VERTICES, self.TEMPLATE))
        path = self.output_path(parameters, context, self.OUTPUT_DEM, inputs)
        if not path:
            raise QgsProcessingException(f"{self.OUTPUT_DEM}: give a GeoTIFF file (.tif)")
        dem.check_destination(path)
        order = S44_ORDERS[self.parameterAsEnum(parameters, self.S44_ORDER, context)]

        common.progress(feedback, _SPANS, "read", 0.0)
        read = self.read_tin(parameters, context, feedback, with_vertices=True)
        common.progress(feedback, _SPANS, "read", 1.0)
        common.check_cancel(feedback, "grid")
        common.progress(feedback, _SPANS, "grid", 0.0)
        if use_template:
            layer = self.parameterAsRasterLayer(parameters, self.TEMPLATE, context)
            template = dem.template_geometry(layer, read.crs)
            grid = dem.grid(read.tin, template=template, order=order)
        else:
            grid = dem.grid(
                read.tin, cell, bounds=self._bounds(parameters, context, read.crs), order=order
            )
        common.progress(feedback, _SPANS, "grid", 1.0)
        common.check_cancel(feedback, "write")
        common.progress(feedback, _SPANS, "write", 0.0)
        written = dem.write_geotiff(grid, path)
        common.progress(feedback, _SPANS, "write", 1.0)
        figures = dem.summary(grid)
        figures["outputs"] = written
        feedback.pushInfo(
            f"{grid.nx} x {grid.ny} cells of {grid.cell:g} ({figures['valid_cells']} with "
            f"data, {figures['measured_adjacent_cells']} measured-adjacent) -> {path}"
        )
        return {
            self.OUTPUT_DEM: path,
            "NX": grid.nx,
            "NY": grid.ny,
            "VALID_CELLS": figures["valid_cells"],
            "MEASURED_ADJACENT_CELLS": figures["measured_adjacent_cells"],
            "GRID": json.dumps(figures, sort_keys=True),
        }

    def _cell(self, parameters, context) -> tuple[float | None, bool]:
        from . import dem

        has_cell = parameters.get(self.CELL_SIZE) not in (None, "")
        has_extent = parameters.get(self.EXTENT) not in (None, "")
        has_template = parameters.get(self.TEMPLATE) not in (None, "")
        if has_template:
            if has_cell or has_extent:
                raise QgsProcessingException(
                    "TEMPLATE gives the grid: leave out CELL_SIZE and EXTENT"
                )
            return None, True
        if not has_cell:
            raise QgsProcessingException("CELL_SIZE is needed (or a TEMPLATE raster)")
        value = parameters[self.CELL_SIZE]
        if not isinstance(value, (int, float)):
            value = self.parameterAsString(parameters, self.CELL_SIZE, context)
        return dem.check_cell(value), False

    def _bounds(self, parameters, context, crs):
        if parameters.get(self.EXTENT) in (None, ""):
            return None
        rect = self.parameterAsExtent(parameters, self.EXTENT, context, crs)
        if rect.isNull() or rect.isEmpty():
            raise QgsProcessingException(f"{self.EXTENT}: the extent is empty")
        return (rect.xMinimum(), rect.yMinimum(), rect.xMaximum(), rect.yMaximum())
