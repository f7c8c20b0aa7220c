"""Fisher information of a terrain fix and the Cramér–Rao bound on its position error.

One depth measured at a point where the map's depth gradient is ``g`` (m/m), with sensor
noise ``σ_s`` and map uncertainty ``σ_m`` (both 1-σ, metres), carries the information
``g gᵀ / (σ_s² + σ_m²)`` about the vehicle's horizontal position; independent depths add.
``n`` footprints in one map cell share that cell's map error, so together they count as
one depth of variance ``σ_s²/n + σ_m²`` (the exact information of ``n`` equal-gradient
measurements whose errors are ``σ_s`` apart and ``σ_m`` in common).

From the 2 × 2 information ``J`` (m⁻²): the 2-D bound ``sqrt(trace(J⁻¹))`` (the smallest
possible RMS radial error of an unbiased fix), the worst axis ``sqrt(λ_max(J⁻¹))`` and its
direction, the eigenvector of ``J``'s smallest eigenvalue as an azimuth in degrees
clockwise from grid north in ``[0, 180)``. ``J`` is singular (bounds infinite) when its
smallest eigenvalue is at most :data:`SINGULAR` times its largest: a plane, or a ridge
that is the same all along.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Relative size of J's smallest eigenvalue below which J counts as singular.
SINGULAR = 1e-9

#: Suitability classes, by code.
CLASSES = ("none", "poor", "fair", "good")
CLASS_NONE, CLASS_POOR, CLASS_FAIR, CLASS_GOOD = range(4)


@dataclass(frozen=True)
class Thresholds:
    """Upper limits of ``position_bound_m`` (metres) for the classes good, fair and poor;
    above ``poor`` (or singular) is none. Also none, whatever the bound, where the depths
    a fix reads vary by less than ``min_relief`` times the noise of one measurement:
    there the relief it would match is buried in the noise, its likelihood has peaks
    all over the search area, and no filter comes near the bound (see docs/tan.md)."""

    good: float = 2.0
    fair: float = 5.0
    poor: float = 15.0
    min_relief: float = 0.5

    def __post_init__(self) -> None:
        from ...errors import InputError

        values = (self.good, self.fair, self.poor)
        if not all(np.isfinite(values)) or not (0 < self.good <= self.fair <= self.poor):
            raise InputError(
                f"class thresholds must satisfy 0 < good <= fair <= poor, got {values}"
            )
        if not (np.isfinite(self.min_relief) and self.min_relief >= 0):
            raise InputError(f"the relief ratio must be finite and >= 0, got {self.min_relief!r}")

    def describe(self) -> str:
        return (
            f"good: bound <= {self.good:g} m; fair: <= {self.fair:g} m; poor: <= "
            f"{self.poor:g} m; none: larger, no fix possible (J singular), or the depths "
            f"a fix reads vary (std) by less than {self.min_relief:g} x their noise"
        )


def measurement_weight(sigma_s: float, sigma_m: np.ndarray, n: float = 1.0) -> np.ndarray:
    """``1 / (σ_s²/n + σ_m²)``: the weight of one map cell read ``n`` times."""
    return 1.0 / (sigma_s * sigma_s / n + np.square(sigma_m))


def information_terms(
    gradient_east: np.ndarray, gradient_north: np.ndarray, weight: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(w gₑ², w gₑ gₙ, w gₙ²)`` with NaN (nodata) turned into 0."""
    ge = np.nan_to_num(gradient_east, nan=0.0)
    gn = np.nan_to_num(gradient_north, nan=0.0)
    w = np.nan_to_num(weight, nan=0.0)
    return w * ge * ge, w * ge * gn, w * gn * gn


@dataclass(frozen=True)
class Bounds:
    """What the information says about a fix (arrays of one shape)."""

    position: np.ndarray  # sqrt(trace(J⁻¹)), m; inf where J is singular
    worst: np.ndarray  # sqrt(λ_max(J⁻¹)), m; inf where J is singular
    best: np.ndarray  # sqrt(λ_min(J⁻¹)), m; inf where J is 0
    azimuth: np.ndarray  # of the worst axis, degrees clockwise from north, [0, 180)


def bounds(jee: np.ndarray, jen: np.ndarray, jnn: np.ndarray) -> Bounds:
    """The bounds of the 2 × 2 information ``[[jee, jen], [jen, jnn]]`` (NaN stays NaN).
    The azimuth is NaN where the axes are undefined (``J`` zero or a multiple of the
    identity)."""
    jee, jen, jnn = (np.asarray(a, dtype=np.float64) for a in (jee, jen, jnn))
    half_trace = jee + jnn
    half_trace *= 0.5
    radius = jee - jnn
    radius *= 0.5
    np.hypot(radius, jen, out=radius)
    lam_max = half_trace + radius
    lam_min = np.subtract(half_trace, radius, out=half_trace)
    np.maximum(lam_min, 0.0, out=lam_min)
    singular = lam_min <= SINGULAR * lam_max
    with np.errstate(divide="ignore", invalid="ignore"):
        worst = np.divide(1.0, lam_min, out=lam_min)
        best = np.divide(1.0, lam_max, out=lam_max)
        position = worst + best
    np.sqrt(position, out=position)
    np.sqrt(worst, out=worst)
    np.sqrt(best, out=best)
    position[singular] = np.inf
    worst[singular] = np.inf
    # The worst axis is J's eigenvector of the smallest eigenvalue: the major axis of J is
    # at 0.5·atan2(2 jen, jee − jnn) from east (counter-clockwise), the minor one 90° on,
    # so its azimuth (clockwise from north) is 90° − that, modulo 180°.
    azimuth = np.arctan2(2.0 * jen, jee - jnn)
    azimuth *= -90.0 / np.pi
    np.mod(azimuth, 180.0, out=azimuth)
    azimuth[np.float32(azimuth) >= np.float32(180.0)] = 0.0  # would round up to 180 in files
    azimuth[~(radius > 0)] = np.nan
    nodata = np.isnan(jee) | np.isnan(jen) | np.isnan(jnn)
    for band in (position, worst, best, azimuth):
        band[nodata] = np.nan
    return Bounds(position=position, worst=worst, best=best, azimuth=azimuth)


def classify(
    position_bound: np.ndarray, thresholds: Thresholds, relief_ratio: np.ndarray | None = None
) -> np.ndarray:
    """Class codes (:data:`CLASSES`) as float32, NaN where the bound (or the relief
    ratio, when given: relief over the noise of one measurement) is NaN."""
    b = np.asarray(position_bound, dtype=np.float64)
    out = np.full(b.shape, float(CLASS_NONE), dtype=np.float32)
    with np.errstate(invalid="ignore"):
        out[b <= thresholds.poor] = CLASS_POOR
        out[b <= thresholds.fair] = CLASS_FAIR
        out[b <= thresholds.good] = CLASS_GOOD
        if relief_ratio is not None:
            out[relief_ratio < thresholds.min_relief] = CLASS_NONE
    out[np.isnan(b)] = np.nan
    if relief_ratio is not None:
        out[np.isnan(relief_ratio)] = np.nan
    return out
