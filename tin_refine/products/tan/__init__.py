"""Terrain-aided navigation (TAN) products of a TIN: how well a vehicle can fix its
position by matching measured depths against this map, per cell and along a planned
track. See ``docs/tan.md`` for the formulas and their sources.

The computation (this package's modules other than :mod:`.writers` and :mod:`.report`)
needs numpy and the engine only, so the QGIS plugin imports it inside QGIS's Python.
"""

from __future__ import annotations

from .cellmap import BAND_NAMES, BANDS, TanMap, TanOptions, tan_map
from .information import CLASSES, Thresholds
from .sensors import SENSOR_KINDS, Sensor
from .terrain import map_sigma

__all__ = [
    "BANDS",
    "BAND_NAMES",
    "CLASSES",
    "SENSOR_KINDS",
    "Sensor",
    "TanMap",
    "TanOptions",
    "Thresholds",
    "map_sigma",
    "tan_map",
]
