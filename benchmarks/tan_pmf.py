"""Point-mass (grid) filters for the TAN validation (``tan_validation.py``).

Bergman's point-mass filter (Bergman, Ljung & Gustafsson 1999): the posterior of the
vehicle's position offset from its nominal track is kept as weights on a lattice of
offsets, multiplied by each measurement's likelihood and (along a track) spread by the
motion model between steps. The estimate is the posterior mean. Depth is the terrain's
exact TIN interpolant (:class:`tan_terrains.GridTerrain`), so the filter's model is the
simulation's: it is as good as a filter can be, and its error can be compared with the
Cramér–Rao bound without a model mismatch.

``fix_estimate``: one fix from one batch of depths, with a Gaussian prior. Two lattices:
the first over ±5 prior σ in the axes of the expected posterior with a spacing of one
expected posterior σ (so the peak of the likelihood cannot fall between nodes unseen),
the second around the first's posterior at a tenth of its spread.

``track_filter``: the recursion along a track, on a lattice in the principal axes of the
predicted density (±5 σ) every step, and once more around the posterior when a step
narrows it to a few nodes. The motion model's Gaussian is isotropic, so it factors in the
old lattice's axes and the prediction at the new nodes is two small matrix products.
"""

from __future__ import annotations

import numpy as np
from tan_terrains import GridTerrain


def _log_likelihood(
    terrain: GridTerrain, nominal: np.ndarray, z: np.ndarray, var: np.ndarray, nodes: np.ndarray
) -> np.ndarray:
    """``log p(z | offset)`` (up to a constant) at each node offset ``(N, 2)``; -inf where
    a footprint would fall off the terrain."""
    out = np.empty(len(nodes))
    chunk = max(1, 2_000_000 // max(len(z), 1))
    for a in range(0, len(nodes), chunk):
        pred = terrain.depth(nominal[None, :, :] + nodes[a : a + chunk, None, :])
        r = z[None, :] - pred
        ll = -0.5 * np.sum(r * r / var[None, :], axis=1)
        out[a : a + chunk] = np.where(np.isnan(ll), -np.inf, ll)
    return out


def _moments(nodes: np.ndarray, logw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    w = np.exp(logw - logw.max())
    w /= w.sum()
    mean = w @ nodes
    d = nodes - mean
    return mean, (d * w[:, None]).T @ d


def _lattice(centre: np.ndarray, axes: np.ndarray, half: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Nodes ``centre + axes @ (u, v)`` with ``u, v`` evenly over ``±half``."""
    u = np.linspace(-half[0], half[0], int(n[0]))
    v = np.linspace(-half[1], half[1], int(n[1]))
    uu, vv = np.meshgrid(u, v)
    local = np.column_stack([uu.ravel(), vv.ravel()])
    return centre + local @ axes.T


def fix_estimate(
    terrain: GridTerrain,
    nominal: np.ndarray,
    z: np.ndarray,
    var: np.ndarray,
    sigma0: float,
    information: np.ndarray,
    nodes: int = 121,
    refine: int = 61,
) -> np.ndarray:
    """The posterior-mean offset of a fix (see the module notes). ``information``: the
    Fisher information of the fix at the nominal position (2 × 2), which only sets the
    lattice."""
    lam, axes = np.linalg.eigh(np.asarray(information) + np.eye(2) / sigma0**2)
    spread = 1.0 / np.sqrt(lam)
    half = np.full(2, 5.0 * sigma0)
    n = np.minimum(nodes, 2 * np.ceil(half / spread) + 1).astype(int)
    grid = _lattice(np.zeros(2), axes, half, n)
    prior = -0.5 * np.sum(grid * grid, axis=1) / sigma0**2
    mean, cov = _moments(grid, prior + _log_likelihood(terrain, nominal, z, var, grid))
    lam2, axes2 = np.linalg.eigh(cov)
    step = 2 * half / np.maximum(n - 1, 1)
    half2 = np.maximum(5.0 * np.sqrt(np.maximum(lam2, 0.0)), 2.0 * step.max())
    fine = _lattice(mean, axes2, half2, np.array([refine, refine]))
    prior = -0.5 * np.sum(fine * fine, axis=1) / sigma0**2
    mean, _ = _moments(fine, prior + _log_likelihood(terrain, nominal, z, var, fine))
    return mean


class _Lattice:
    """Weights on ``centre + axes @ (a_i, b_j)``: a lattice in the principal axes of the
    density it holds (``logw[j, i]``)."""

    def __init__(self, mean: np.ndarray, cov: np.ndarray, n: int) -> None:
        lam, self.axes = np.linalg.eigh(cov)
        half = 5.0 * np.sqrt(np.maximum(lam, 1e-12))
        self.centre = np.asarray(mean, dtype=np.float64)
        self.a = np.linspace(-half[0], half[0], n)
        self.b = np.linspace(-half[1], half[1], n)
        self.logw = np.zeros((n, n))

    def nodes(self) -> np.ndarray:
        aa, bb = np.meshgrid(self.a, self.b)
        return self.centre + np.column_stack([aa.ravel(), bb.ravel()]) @ self.axes.T

    def moments(self) -> tuple[np.ndarray, np.ndarray]:
        return _moments(self.nodes(), self.logw.ravel())

    def spacing(self) -> np.ndarray:
        return np.array([self.a[1] - self.a[0], self.b[1] - self.b[0]])

    def spread_at(self, points: np.ndarray, q: float) -> np.ndarray:
        """Log-density at ``points`` of this one spread by the motion model ``N(0, q I)``
        (and each node over its cell). ``q I`` is isotropic, so the Gaussian factors in
        this lattice's axes whatever the points: two small matrices and a product."""
        local = (points - self.centre) @ self.axes
        sa, sb = self.spacing()
        ka = np.exp(-0.5 * (local[:, :1] - self.a[None, :]) ** 2 / (q + sa * sa / 12.0))
        kb = np.exp(-0.5 * (local[:, 1:] - self.b[None, :]) ** 2 / (q + sb * sb / 12.0))
        top = self.logw.max()
        w = np.exp(self.logw - top)
        p = np.sum((ka @ w.T) * kb, axis=1)
        with np.errstate(divide="ignore"):
            return np.log(p) + top


def track_filter(
    terrain: GridTerrain,
    footprints: list[np.ndarray],
    depths: list[np.ndarray],
    variances: list[np.ndarray],
    sigma0: float,
    q_step: float,
    nodes: int = 41,
) -> np.ndarray:
    """Posterior-mean offsets ``(steps, 2)`` after each step's depths (see the module
    notes); ``q_step``: the motion model's variance per axis between steps."""
    out = np.empty((len(footprints), 2))
    state: _Lattice | None = None

    def predicted(points: np.ndarray) -> np.ndarray:
        if state is None:
            return -0.5 * np.sum(points * points, axis=1) / sigma0**2
        return state.spread_at(points, q_step)

    for k, (foot, z, var) in enumerate(zip(footprints, depths, variances)):
        if state is None:
            mean, cov = np.zeros(2), np.eye(2) * sigma0**2
        else:
            mean, cov = state.moments()
            cov = cov + q_step * np.eye(2)
        lattice = _Lattice(mean, cov, nodes)
        pts = lattice.nodes()
        logw = predicted(pts) + _log_likelihood(terrain, foot, z, var, pts)
        mean2, cov2 = _moments(pts, logw)
        # a step that narrows the density to a few nodes: once more, on a lattice around it
        if np.sqrt(np.linalg.eigvalsh(cov2)).min() < 3.0 * lattice.spacing().min():
            lattice = _Lattice(mean2, cov2 + 1e-12 * np.eye(2), nodes)
            pts = lattice.nodes()
            logw = predicted(pts) + _log_likelihood(terrain, foot, z, var, pts)
        lattice.logw = logw.reshape(nodes, nodes)
        state = lattice
        out[k] = _moments(pts, logw)[0]
    return out
