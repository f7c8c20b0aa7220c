"""Roughness and relief: the standard deviation of depth about each window's
least-squares plane, and of the depths a fix reads about their mean.

For a complete ``k × k`` window (``k = 2 half + 1``) with cell offsets ``u`` (east) and
``v`` (south) from its centre, ``Σu = Σv = Σuv = 0``, so the plane ``d = a + b u + c v``
has ``a = Σd / n``, ``b = Σud / Σu²``, ``c = Σvd / Σv²`` and the residual sum of squares is
``Σd² − (Σd)²/n − (Σud)²/Σu² − (Σvd)²/Σv²`` (``n = k²``). The window sums come from
:func:`~.windows.pattern_sum`; depths are taken about the grid's mean first, so the sums
of squares stay small and exact planes give (nearly) zero.
"""

from __future__ import annotations

import numpy as np

from .windows import CellPattern, WindowSums, complete


def _centred(depth: np.ndarray, valid: np.ndarray) -> np.ndarray:
    d = np.asarray(depth, dtype=np.float64).copy()
    d -= d[valid].mean()
    d[~valid] = 0.0
    return d


def relief(
    depth: np.ndarray,
    valid: np.ndarray,
    pattern: CellPattern,
    sums: WindowSums | None = None,
    ok: np.ndarray | None = None,
) -> np.ndarray:
    """``(ny, nx)`` float64: the standard deviation of the depths of the pattern's cells
    around each cell, metres; NaN where the pattern is incomplete (``ok``, when the caller
    has it: :func:`~.windows.complete` of the pattern)."""
    valid = np.asarray(valid, dtype=bool)
    sums = sums or WindowSums(valid.shape)
    ok = complete(~valid, pattern, sums) if ok is None else ok
    d = _centred(depth, valid)
    n = float(pattern.cells)
    mean = sums(d, pattern)
    mean /= n
    np.square(d, out=d)
    spread = sums(d, pattern, out=d)
    spread /= n
    spread -= np.square(mean, out=mean)
    np.maximum(spread, 0.0, out=spread)
    np.sqrt(spread, out=spread)
    spread[~ok] = np.nan
    return spread


def roughness(
    depth: np.ndarray,
    valid: np.ndarray,
    half: int,
    sums: WindowSums | None = None,
    ok: np.ndarray | None = None,
) -> np.ndarray:
    """``(ny, nx)`` float64 RMS residual of depth about the window's plane, metres; NaN
    where the window is incomplete (leaves the grid or holds a nodata cell; ``ok``, when
    the caller has it: :func:`~.windows.complete` of the square)."""
    valid = np.asarray(valid, dtype=bool)
    ny, nx = valid.shape
    sums = sums or WindowSums(valid.shape)
    square = CellPattern.square(half)
    ok = complete(~valid, square, sums) if ok is None else ok
    out = np.full((ny, nx), np.nan)
    if not ok.any():
        return out
    d = _centred(depth, valid)
    cols = np.arange(nx, dtype=np.float64)[None, :]
    rows = np.arange(ny, dtype=np.float64)[:, None]
    s0 = sums(d, square)
    buf = d * d
    ssr = sums(buf, square)
    np.multiply(d, cols, out=buf)
    su = sums(buf, square)
    np.multiply(d, rows, out=buf)
    sv = sums(buf, square, out=d)
    np.multiply(s0, cols, out=buf)  # Σud = Σ(column · d) − column · Σd, likewise Σvd
    su -= buf
    np.multiply(s0, rows, out=buf)
    sv -= buf
    k = 2 * half + 1
    n = float(k * k)
    suu = k * half * (half + 1) * (2 * half + 1) / 3.0  # = Σv² too
    # Residual sum of squares: Σd² − (Σd)²/n − ((Σud)² + (Σvd)²)/Σu².
    np.square(s0, out=s0)
    s0 /= n
    ssr -= s0
    np.square(su, out=su)
    np.square(sv, out=sv)
    su += sv
    su /= suu
    ssr -= su
    np.maximum(ssr, 0.0, out=ssr)
    ssr /= n
    np.sqrt(ssr, out=ssr)
    out[ok] = ssr[ok]
    return out
