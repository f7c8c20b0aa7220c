"""Terrain-aided navigation (TAN) products of a TIN: how well a vehicle can fix its
position by matching measured depths against this map, per cell and along a planned
track. See ``docs/tan.md`` for the formulas and their sources.

The computation (this package's modules other than :mod:`.writers` and :mod:`.report`)
needs numpy and the engine only, so the QGIS plugin imports it inside QGIS's Python.
"""

from __future__ import annotations

from .cellmap import BAND_NAMES, BANDS, TanMap, TanOptions, map_of_terrain, tan_map
from .information import CLASSES, Thresholds
from .sensors import SENSOR_KINDS, Sensor
from .terrain import Terrain, map_sigma, terrain_of
from .track import TrackOptions, TrackResult, track_bound

__all__ = [
    "BANDS",
    "BAND_NAMES",
    "CLASSES",
    "SENSOR_KINDS",
    "Sensor",
    "TanMap",
    "TanOptions",
    "Terrain",
    "Thresholds",
    "TrackOptions",
    "TrackResult",
    "map_of_terrain",
    "map_sigma",
    "tan_map",
    "terrain_of",
    "track_bound",
]
