"""Sensor models of terrain-aided navigation: where a vehicle's depth measurements fall.

A sensor pings every ``ping_spacing = speed / ping_rate`` metres along the track; each
ping returns one depth per beam at a fixed offset from the vehicle, given in the vehicle's
frame as ``(across, along)`` metres (starboard and forward positive):

``single``
    one vertical beam: the depth under the vehicle (an echo sounder, or a DVL used only
    for its altitude).
``dvl``
    the four beams of a Janus-configured Doppler velocity log, ``beam_angle`` from the
    vertical at azimuths 45°, 135°, 225° and 315° from the heading (the common "X"
    mounting): each lands ``altitude · tan(beam_angle)`` from nadir.
``multibeam``
    ``beams`` beams spread evenly across a swath of ``swath_width`` metres, perpendicular
    to the heading (equidistant mode).

Headings are degrees clockwise from grid north; east/north offsets follow from them.
``sigma`` is the 1-σ depth noise of one beam (the ``σ_s`` of the Fisher information).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...errors import InputError

SENSOR_KINDS = ("multibeam", "dvl", "single")

#: DVL beam azimuths from the heading, degrees (the "X" mounting).
DVL_AZIMUTHS = (45.0, 135.0, 225.0, 315.0)


@dataclass(frozen=True)
class Sensor:
    """A depth sensor on a vehicle moving at ``speed`` (m/s), pinging at ``ping_rate``
    (Hz); see the module notes for ``kind``."""

    kind: str = "multibeam"
    sigma: float = 0.1
    swath_width: float = 100.0
    beams: int = 128
    beam_angle: float = 30.0
    altitude: float = 30.0
    beam_width: float = 1.5
    speed: float = 1.5
    ping_rate: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in SENSOR_KINDS:
            raise InputError(f"sensor must be one of {', '.join(SENSOR_KINDS)}, got {self.kind!r}")
        for name in ("sigma", "swath_width", "altitude", "beam_width", "speed", "ping_rate"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InputError(f"sensor {name} must be a finite number > 0, got {value!r}")
        if not (isinstance(self.beams, int) and self.beams >= 1):
            raise InputError(f"sensor beams must be an integer >= 1, got {self.beams!r}")
        if not (math.isfinite(self.beam_angle) and 0 <= self.beam_angle < 80):
            raise InputError(f"DVL beam angle must be in [0, 80) degrees, got {self.beam_angle!r}")

    @property
    def ping_spacing(self) -> float:
        """Metres travelled between pings."""
        return self.speed / self.ping_rate

    def beam_offsets(self) -> np.ndarray:
        """``(B, 2)`` offsets ``(across, along)`` in metres of one ping's footprints."""
        if self.kind == "single":
            return np.zeros((1, 2))
        if self.kind == "dvl":
            radius = self.altitude * math.tan(math.radians(self.beam_angle))
            az = np.radians(DVL_AZIMUTHS)
            return np.column_stack([radius * np.sin(az), radius * np.cos(az)])
        if self.beams == 1:
            return np.zeros((1, 2))
        across = np.linspace(-self.swath_width / 2, self.swath_width / 2, self.beams)
        return np.column_stack([across, np.zeros(self.beams)])

    def beam_spacing(self) -> float:
        """Across-track distance between neighbouring multibeam footprints (0 for the
        others, whose beams are far apart)."""
        if self.kind != "multibeam" or self.beams == 1:
            return 0.0
        return self.swath_width / (self.beams - 1)

    def footprint(self) -> float:
        """Diameter of one beam's footprint at nadir, ``2 · altitude · tan(beam_width/2)``."""
        return 2.0 * self.altitude * math.tan(math.radians(self.beam_width) / 2.0)

    def resolution(self) -> float:
        """The map cell this sensor can use: the spacing of its independent depths (ping
        spacing along track, beam spacing across) or its footprint, whichever is largest,
        rounded up to 1, 2, 2.5 or 5 times a power of ten."""
        return nice_ceiling(max(self.ping_spacing, self.beam_spacing(), self.footprint()))

    def describe(self) -> str:
        """One line for metadata."""
        common = (
            f"sigma_s {self.sigma:g} m, {self.ping_rate:g} Hz at {self.speed:g} m/s "
            f"(a ping every {self.ping_spacing:g} m)"
        )
        if self.kind == "single":
            return f"single beam, {common}"
        if self.kind == "dvl":
            return (
                f"DVL, 4 beams at {self.beam_angle:g} deg from vertical, altitude "
                f"{self.altitude:g} m, {common}"
            )
        return f"multibeam, {self.beams} beams over a {self.swath_width:g} m swath, {common}"


def nice_ceiling(value: float) -> float:
    """The smallest of 1, 2, 2.5, 5 times a power of ten that is >= ``value``."""
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"a resolution must be finite and > 0, got {value!r}")
    power = 10.0 ** math.floor(math.log10(value))
    for step in (1.0, 2.0, 2.5, 5.0, 10.0):
        if step * power >= value * (1 - 1e-12):
            return step * power
    return 10.0 * power  # pragma: no cover - the loop ends at 10


def heading_axes(heading: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """``(forward, starboard)`` unit vectors ``(east, north)`` for headings in degrees
    clockwise from north; arrays of shape ``(..., 2)``."""
    h = np.radians(np.asarray(heading, dtype=np.float64))
    forward = np.stack([np.sin(h), np.cos(h)], axis=-1)
    starboard = np.stack([np.cos(h), -np.sin(h)], axis=-1)
    return forward, starboard


def to_east_north(offsets: np.ndarray, heading: float) -> np.ndarray:
    """``(across, along)`` offsets in the vehicle frame → ``(east, north)`` metres."""
    forward, starboard = heading_axes(heading)
    offsets = np.asarray(offsets, dtype=np.float64)
    return offsets[:, :1] * starboard + offsets[:, 1:2] * forward


def fix_footprints(
    sensor: Sensor, length: float, heading: float, step: float
) -> tuple[np.ndarray, np.ndarray]:
    """Every depth a fix gathers while the vehicle runs ``length`` metres along
    ``heading`` through the fix centre: pings every ``ping_spacing``, centred on the fix
    (at least one). Returns ``(K, 2)`` east/north offsets from the centre and ``(K,)``
    step labels: the pings of each ``step`` metres of travel share a label (a step is one
    map cell of travel, see :mod:`.information`)."""
    if not (math.isfinite(length) and length > 0):
        raise InputError(f"the fix length must be finite and > 0, got {length!r}")
    pings = max(1, round(length / sensor.ping_spacing))
    along = (np.arange(pings) - (pings - 1) / 2.0) * sensor.ping_spacing
    beams = sensor.beam_offsets()
    pattern = np.empty((pings * len(beams), 2))
    pattern[:, 0] = np.tile(beams[:, 0], pings)
    pattern[:, 1] = np.repeat(along, len(beams)) + np.tile(beams[:, 1], pings)
    steps = np.floor((np.repeat(along, len(beams)) - along[0]) / step + 1e-9).astype(np.int64)
    return to_east_north(pattern, heading), steps
