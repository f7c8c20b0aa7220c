"""The interpolation uncertainty of a gridded TIN, fitted on the survey's own soundings.

Linear interpolation on a triangle errs by how much the seabed departs from the plane of
its three corners. That departure is modelled, as in geostatistics, by the seabed's
*structure function* ``γ(h)``: half the mean squared difference of depths ``h`` apart,
with the terms a plane contributes removed (linear interpolation reproduces planes, so a
regional slope must not count as error; the seabed is treated as an intrinsic random
function of order 1, Matheron 1973). For the power model

    γ(h) = c0 + s·b·h^p   (h > 0),   γ(0) = 0,   s = +1 for 0 < p < 2, −1 for 2 < p < 4

the variance of the difference between the interpolant at ``x`` and a new measurement
there is, with ``λ_k`` the barycentric weights of ``x`` in its triangle, ``d_k`` the
distances to the corners and ``d_kl`` the edge lengths,

    σ²(x) = 2 Σ λ_k γ(d_k) − 2 Σ_{k<l} λ_k λ_l γ(d_kl).

It is zero at a sounding, ``c0·(1 + Σλ²)`` plus a term growing with the triangle's size in
between: small triangles (dense soundings) give small uncertainty, long slivers large.
``c0`` (the nugget) holds the survey's noise and the relief below the sounding spacing,
``p`` says how rough the seabed is (1: like a random walk; near 2 and above: smooth).

**The fit** (:func:`fit_structure`) never sees a cell it is later judged on: the soundings
are split into ``FOLDS`` folds; each fold is interpolated from the Delaunay TIN of the
others, and the squared errors ``e²`` at its soundings are the data. For every ``p`` of
:data:`EXPONENTS` (and the best one's neighbours), ``c0`` and ``b`` follow from ``E[e²] = σ²`` by iteratively reweighted
least squares (the Gaussian maximum likelihood, ``c0, b ≥ 0``); the ``p`` with the
highest likelihood wins. The errors of real surveys are heavier-tailed than a normal
law (a rock, a wreck, the edge of a swath), so the coverage factor is not 1.96 but the
conformal quantile of the normalised cross-validation errors ``|e|/σ``: the
``⌈0.95·(n + 1)⌉``-th smallest (Vovk et al. 2005), which covers 95 % of exchangeable new
errors whatever their distribution. ``benchmarks/uncertainty_calibration.py`` checks the
result on held-out cells of real BAGs.

**The data part.** Each vertex carries its own 95 % uncertainty: the one the input states
(a sounding's SOUACC, TPU or uncertainty field, a BAG's uncertainty band), else the IHO
S-44 allowance of the survey order at its depth (:func:`vertex_uncertainty`; the product
metadata says how many of each). Between vertices it is interpolated linearly, and added
to the interpolation part root-sum-square. The nugget holds the soundings' noise too, so
the total counts it twice where both are stated: on the safe side.

**Extrapolated cells.** A cell farther than ``max_distance`` from every sounding (default
:func:`default_max_distance`: three times the median edge of the soundings' Delaunay
triangulation) is flagged extrapolated and gets no uncertainty: the model was fitted on
distances the survey has, not on kilometre-long slivers between a coastline and a contour.

Only numpy and the compiled core: the QGIS plugin uses this module as the CLI does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import api, kernels
from ..errors import InputError

#: Exponents ``p`` tried first by the fit (2 itself is no valid model of order 1); the
#: best one's neighbours 0.1 either side are tried next.
EXPONENTS = tuple(round(0.2 * k, 1) for k in range(1, 20) if k != 10)
#: Cross-validation folds.
FOLDS = 5
#: Fewer cross-validation errors than this: the fallback of :func:`fit_structure`.
MIN_RESIDUALS = 50
#: At most this many cross-validation errors are used (a random subset): enough for the
#: 95 % quantile to within a fraction of a percent, and fitting stays a second on 1e6
#: soundings.
MAX_RESIDUALS = 50_000
#: The 95 % two-sided normal quantile (the fallback's coverage factor).
Z95 = 1.959963984540054
#: ``max_distance`` default: this many median Delaunay edges of the soundings.
REACH_EDGES = 3.0


@dataclass(frozen=True)
class InterpolationModel:
    """The fitted structure function and coverage factor (see the module notes).

    ``nugget`` c0 in m², ``scale`` b in m² per m^p, ``exponent`` p, ``coverage`` the
    factor k with ``interpolation_uncertainty = k·σ`` at 95 %, ``max_distance`` in metres,
    ``residuals`` how many cross-validation errors the fit used (0 for the fallback),
    ``method`` a few words on how it was obtained.
    """

    nugget: float
    scale: float
    exponent: float
    coverage: float
    max_distance: float
    residuals: int = 0
    method: str = "given"

    def __post_init__(self) -> None:
        values = (self.nugget, self.scale, self.coverage, self.max_distance)
        if not all(math.isfinite(v) and v >= 0 for v in values):
            raise InputError(
                f"nugget, scale, coverage and max distance must be finite and >= 0, got {values}"
            )
        if not (0 < self.exponent < 4 and self.exponent != 2):
            raise InputError(f"the exponent must lie in (0, 2) or (2, 4), got {self.exponent}")

    def as_kernel(self) -> tuple[float, float, float, float, float]:
        """The ``model`` tuple of :func:`tin_refine.kernels.grid_tin`."""
        return (self.nugget, self.scale, self.exponent, self.coverage, self.max_distance)

    def gamma(self, h: np.ndarray) -> np.ndarray:
        """``γ(h)`` (0 at ``h = 0``)."""
        h = np.asarray(h, dtype=np.float64)
        sign = 1.0 if self.exponent < 2 else -1.0
        return np.where(h > 0, self.nugget + sign * self.scale * h**self.exponent, 0.0)

    def describe(self) -> str:
        """One line for product metadata."""
        sign = "+" if self.exponent < 2 else "-"
        return (
            f"interpolation part, 95%: {self.coverage:.3f} * sigma, sigma^2 = 2 sum l_k "
            f"g(d_k) - 2 sum_(k<l) l_k l_l g(d_kl) (barycentric weights l, distances d to "
            f"the triangle's corners), g(h) = {self.nugget:.4g} {sign} {self.scale:.4g} "
            f"h^{self.exponent:g} m^2 ({self.method}); cells farther than "
            f"{self.max_distance:.4g} m from every sounding are extrapolated, without "
            "uncertainty"
        )


def sounding_edges(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The triangles and unique edges of the Delaunay triangulation of ``xy``."""
    tri = api.delaunay(xy).triangles
    edges = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    return tri, np.unique(np.sort(edges, axis=1), axis=0)


def default_max_distance(xy: np.ndarray) -> float:
    """:data:`REACH_EDGES` times the median edge of the Delaunay TIN of the soundings."""
    xy = np.asarray(xy, dtype=np.float64)
    if len(xy) < 3:
        raise InputError(f"{len(xy)} soundings: at least 3 are needed for a max distance")
    _, edges = sounding_edges(xy)
    lengths = np.hypot(*(xy[edges[:, 0]] - xy[edges[:, 1]]).T)
    return float(REACH_EDGES * np.median(lengths))


@dataclass(frozen=True)
class _Residuals:
    """Cross-validation errors ``e`` with their geometry: barycentric weights ``lam``
    (n, 3), squared distances to the corners ``d2`` (n, 3), squared edge lengths ``e2``
    (n, 3) for the edges (0, 1), (1, 2), (2, 0)."""

    e: np.ndarray
    lam: np.ndarray
    d2: np.ndarray
    edge2: np.ndarray

    def terms(self, p: float) -> tuple[np.ndarray, np.ndarray]:
        """``σ² = c0·A + b·B``: the coefficients ``A`` and ``B`` at exponent ``p``."""
        lam = self.lam
        pairs = lam[:, [0, 1, 2]] * lam[:, [1, 2, 0]]
        a = 2.0 - 2.0 * pairs.sum(axis=1)
        half = 0.5 * p
        b = 2.0 * (lam * self.d2**half).sum(axis=1) - 2.0 * (pairs * self.edge2**half).sum(axis=1)
        return a, (b if p < 2 else -b)


def _barycentric(corners: np.ndarray, q: np.ndarray) -> np.ndarray:
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    e1, e2, eq = b - a, c - a, q - a
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    l1 = (eq[:, 0] * e2[:, 1] - eq[:, 1] * e2[:, 0]) / det
    l2 = (e1[:, 0] * eq[:, 1] - e1[:, 1] * eq[:, 0]) / det
    return np.column_stack([1.0 - l1 - l2, l1, l2])


def _cross_validation(xy: np.ndarray, z: np.ndarray, rng: np.random.Generator) -> _Residuals:
    n = len(z)
    fold = rng.integers(0, FOLDS, n)
    # Each fold gives about n / FOLDS errors: with many soundings a few folds suffice.
    wanted = min(MAX_RESIDUALS, n)
    parts = []
    got = 0
    for f in range(FOLDS):
        if got >= wanted:
            break
        train, test = fold != f, np.flatnonzero(fold == f)
        if train.sum() < 3 or test.size == 0:
            continue
        if test.size > wanted - got:
            test = rng.choice(test, wanted - got, replace=False)
        txy, tz = xy[train], z[train]
        tri = api.delaunay(txy).triangles
        value, owner = kernels.interpolate(txy, tri, tz, xy[test])
        inside = owner >= 0
        test, value, owner = test[inside], value[inside], owner[inside]
        corners = txy[tri[owner]]
        q = xy[test]
        d2 = ((corners - q[:, None, :]) ** 2).sum(axis=2)
        edge2 = ((corners[:, [1, 2, 0]] - corners) ** 2).sum(axis=2)
        lam = np.clip(_barycentric(corners, q), 0.0, 1.0)
        lam /= lam.sum(axis=1, keepdims=True)
        parts.append((value - z[test], lam, d2, edge2))
        got += len(test)
    if not parts:
        empty = np.empty((0, 3))
        return _Residuals(np.empty(0), empty, empty, empty)
    return _Residuals(*(np.concatenate(p) for p in zip(*parts)))


def _fit_at(res: _Residuals, p: float) -> tuple[float, float, float]:
    """``(log-likelihood, c0, b)`` at exponent ``p``."""
    a, b = res.terms(p)
    e2 = res.e**2
    scale = max(float(e2.mean()), 1e-30)
    coef = np.array([0.5 * scale / max(a.mean(), 1e-30), 0.5 * scale / max(b.mean(), 1e-30)])
    floor = 1e-12 * scale
    for _ in range(20):
        pred = np.maximum(coef[0] * a + coef[1] * b, floor)
        w = 1.0 / pred
        m = np.column_stack([a, b]) * w[:, None]
        new = np.linalg.lstsq(m, e2 * w, rcond=None)[0]
        new = np.maximum(new, 0.0)
        if not new.any():
            new = np.array([0.0, scale / max(b.mean(), 1e-30)])
        if np.allclose(new, coef, rtol=1e-6, atol=0):
            coef = new
            break
        coef = new
    pred = np.maximum(coef[0] * a + coef[1] * b, floor)
    return float(-0.5 * np.sum(np.log(pred) + e2 / pred)), float(coef[0]), float(coef[1])


def conformal_factor(normalised: np.ndarray, level: float = 0.95) -> float:
    """The ``⌈level·(n + 1)⌉``-th smallest of ``normalised`` (the largest when that rank
    exceeds ``n``)."""
    s = np.sort(np.asarray(normalised, dtype=np.float64))
    rank = min(len(s), math.ceil(level * (len(s) + 1)))
    return float(s[rank - 1])


def fit_structure(
    xy: np.ndarray,
    z: np.ndarray,
    *,
    max_distance: float | None = None,
    seed: int = 2009,
) -> InterpolationModel:
    """Fit the :class:`InterpolationModel` of the module notes on soundings ``xy`` (N, 2),
    ``z`` (N,) (elevation; only differences matter).

    With fewer than :data:`MIN_RESIDUALS` cross-validation errors the fallback is a linear
    structure function (``p = 1``, no nugget) whose slope is the mean half squared
    difference per metre along the soundings' Delaunay edges, with the normal 1.96: not
    validated, and the method says so. Fewer than 3 soundings: :class:`InputError`.
    """
    xy = np.ascontiguousarray(xy, dtype=np.float64)
    z = np.ascontiguousarray(z, dtype=np.float64)
    if len(xy) < 3:
        raise InputError(
            f"{len(xy)} soundings: the interpolation uncertainty needs at least 3 "
            "(or give the model)"
        )
    reach = default_max_distance(xy) if max_distance is None else float(max_distance)
    rng = np.random.default_rng(seed)
    res = _cross_validation(xy, z, rng)
    if len(res.e) < MIN_RESIDUALS:
        _, edges = sounding_edges(xy)
        h = np.hypot(*(xy[edges[:, 0]] - xy[edges[:, 1]]).T)
        half_sq = 0.5 * (z[edges[:, 0]] - z[edges[:, 1]]) ** 2
        slope = float(half_sq.sum() / max(h.sum(), 1e-30))
        return InterpolationModel(
            0.0,
            slope,
            1.0,
            Z95,
            reach,
            0,
            f"fallback for {len(xy)} soundings: linear structure function from their "
            "Delaunay edges, not cross-validated",
        )
    coarse = max((_fit_at(res, p) + (p,) for p in EXPONENTS), key=lambda t: t[0])
    near = [round(coarse[3] + d, 1) for d in (-0.1, 0.1)]
    fine = [_fit_at(res, p) + (p,) for p in near if 0 < p < 4 and p != 2]
    best = max([coarse, *fine], key=lambda t: t[0])
    _, c0, b, p = best
    a_terms, b_terms = res.terms(p)
    sigma = np.sqrt(np.maximum(c0 * a_terms + b * b_terms, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        normalised = np.where(sigma > 0, np.abs(res.e) / sigma, np.where(res.e == 0, 0, np.inf))
    k = conformal_factor(normalised)
    if not math.isfinite(k):  # an error where the model allows none: fall back to 1.96
        k = Z95
    return InterpolationModel(
        c0,
        b,
        p,
        k,
        reach,
        len(res.e),
        f"fitted on {len(res.e):,} {FOLDS}-fold cross-validation errors of {len(xy):,} "
        "soundings; coverage factor their conformal 95% quantile",
    )
