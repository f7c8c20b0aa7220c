"""Sums over the cells a fix reads, for every cell of a grid at once.

A :class:`CellPattern` is a set of cells relative to the fix's own cell (rows ``dj``
southward, columns ``di`` eastward). Its sum over a grid is evaluated run by run: a run of consecutive columns on one row is the
difference of two row-wise cumulative sums, and runs of equal span on consecutive rows are
added with one more cumulative sum down the columns (a summed-area table, taken one axis at
a time). The cost is a few passes over the grid per distinct run, not per cell of the
pattern, and a window holding only zeros sums to exactly zero (adding zeros leaves a
cumulative sum unchanged), so flat terrain has exactly no information.

Cells where the pattern does not fit inside the grid are NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CellPattern:
    """Cells ``(dj, di)`` relative to the fix's cell, each read once by a fix, with
    ``count`` the footprints that measurement averages (see :meth:`from_footprints`)."""

    dj: np.ndarray
    di: np.ndarray
    count: np.ndarray
    footprints: int

    @classmethod
    def from_footprints(cls, offsets: np.ndarray, steps: np.ndarray, cell: float) -> CellPattern:
        """The cells that ``(K, 2)`` east/north offsets (metres, from a cell centre) fall
        in; an offset on a cell edge goes to the cell east / north of it. A cell is one
        measurement, made when a footprint first lands in it: its ``count`` is the number
        of its footprints in that first step (``steps``, a label per footprint, increasing
        along the track); footprints of later steps add nothing (they see the same map
        error)."""
        offsets = np.asarray(offsets, dtype=np.float64).reshape(-1, 2)
        di = np.floor(offsets[:, 0] / cell + 0.5).astype(np.int64)
        dj = -np.floor(offsets[:, 1] / cell + 0.5).astype(np.int64)
        steps = np.asarray(steps, dtype=np.int64).reshape(-1)
        keys, hits = np.unique(np.column_stack([dj, di, steps]), axis=0, return_counts=True)
        # keys are sorted by cell, then step: the first row of each cell is its first step
        first = np.ones(len(keys), dtype=bool)
        first[1:] = (keys[1:, 0] != keys[:-1, 0]) | (keys[1:, 1] != keys[:-1, 1])
        return cls(
            dj=keys[first, 0],
            di=keys[first, 1],
            count=hits[first].astype(np.int64),
            footprints=len(di),
        )

    @classmethod
    def square(cls, half: int) -> CellPattern:
        """The ``(2 half + 1)²`` cells centred on the fix's cell."""
        r = np.arange(-half, half + 1)
        dj, di = np.meshgrid(r, r, indexing="ij")
        ones = np.ones(dj.size, dtype=np.int64)
        return cls(dj=dj.ravel(), di=di.ravel(), count=ones, footprints=dj.size)

    @property
    def cells(self) -> int:
        return len(self.dj)

    @property
    def mean_count(self) -> float:
        """Mean footprints per measurement (``n_eff``)."""
        return float(self.count.mean()) if self.cells else 1.0

    def runs(self) -> dict[tuple[int, int], list[int]]:
        """``{(first di, last di): [dj, ...]}``: maximal runs of consecutive columns."""
        out: dict[tuple[int, int], list[int]] = {}
        order = np.lexsort((self.di, self.dj))
        dj, di = self.dj[order], self.di[order]
        start = 0
        for k in range(1, len(dj) + 1):
            if k == len(dj) or dj[k] != dj[k - 1] or di[k] != di[k - 1] + 1:
                out.setdefault((int(di[start]), int(di[k - 1])), []).append(int(dj[start]))
                start = k
        return out


def _blocks(rows: list[int]) -> list[tuple[int, int]]:
    """Consecutive stretches ``(first, last)`` of sorted row offsets."""
    rows = sorted(rows)
    out, first = [], rows[0]
    for prev, row in zip(rows, rows[1:] + [math.inf]):
        if row != prev + 1:
            out.append((first, prev))
            first = row
    return out


class WindowSums:
    """:func:`pattern_sum` over grids of one shape, keeping its work arrays between calls
    (on the development VM a fresh 32 MB array costs more in page faults than a pass over
    it)."""

    def __init__(self, shape: tuple[int, int]) -> None:
        self.shape = (int(shape[0]), int(shape[1]))
        ny, nx = self.shape
        self._prefix = np.empty((ny, nx + 1))
        self._down = np.empty((ny + 1) * nx)
        self._tmp = np.empty(ny * nx)

    def __call__(
        self, values: np.ndarray, pattern: CellPattern, out: np.ndarray | None = None
    ) -> np.ndarray:
        """``out[j, i] = Σ values[j + dj, i + di]`` over the pattern's cells,
        float64; NaN where the pattern leaves the grid."""
        ny, nx = self.shape
        if values.shape != self.shape:
            raise ValueError(f"values have shape {values.shape}, the sums {self.shape}")
        # out may be values itself: everything is read into the prefix sums first.
        if out is None:
            out = np.empty(self.shape)
        if pattern.cells == 0:
            out.fill(np.nan)
            return out
        j_lo, j_hi = max(0, -int(pattern.dj.min())), ny - max(0, int(pattern.dj.max()))
        i_lo, i_hi = max(0, -int(pattern.di.min())), nx - max(0, int(pattern.di.max()))
        if j_lo >= j_hi or i_lo >= i_hi:
            out.fill(np.nan)
            return out
        h, w = j_hi - j_lo, i_hi - i_lo
        prefix = self._prefix
        prefix[:, 0] = 0.0
        np.cumsum(values, axis=1, out=prefix[:, 1:])  # before out is touched: it may be values
        out[:j_lo] = np.nan
        out[j_hi:] = np.nan
        out[:, :i_lo] = np.nan
        out[:, i_hi:] = np.nan
        acc = out[j_lo:j_hi, i_lo:i_hi]
        tmp = self._tmp[: h * w].reshape(h, w)
        first_term = True

        def add(hi: np.ndarray, lo: np.ndarray) -> None:
            nonlocal first_term
            if first_term:  # the first difference goes straight into the output
                np.subtract(hi, lo, out=acc)
                first_term = False
            else:
                np.subtract(hi, lo, out=tmp)
                np.add(acc, tmp, out=acc)

        for (a, b), rows in pattern.runs().items():
            blocks = _blocks(rows)
            if max(last - first for first, last in blocks) < 2:
                for dj in rows:  # short blocks: one difference per row
                    r = slice(j_lo + dj, j_hi + dj)
                    add(
                        prefix[r, i_lo + b + 1 : i_hi + b + 1],
                        prefix[r, i_lo + a : i_hi + a],
                    )
                continue
            # Row sums of this span on every row a block needs, then sums down the columns.
            r0, r1 = j_lo + min(rows), j_hi + max(rows)
            down = self._down[: (r1 - r0 + 1) * w].reshape(r1 - r0 + 1, w)
            down[0] = 0.0
            np.subtract(
                prefix[r0:r1, i_lo + b + 1 : i_hi + b + 1],
                prefix[r0:r1, i_lo + a : i_hi + a],
                out=down[1:],
            )
            np.cumsum(down[1:], axis=0, out=down[1:])
            for first, last in blocks:
                add(
                    down[j_lo + last + 1 - r0 : j_hi + last + 1 - r0],
                    down[j_lo + first - r0 : j_hi + first - r0],
                )
        return out


def pattern_sum(values: np.ndarray, pattern: CellPattern) -> np.ndarray:
    """``out[j, i] = Σ values[j + dj, i + di]`` over the pattern's cells, float64;
    NaN where the pattern leaves the grid."""
    values = np.asarray(values, dtype=np.float64)
    return WindowSums(values.shape)(values, pattern)


def complete(
    invalid: np.ndarray, pattern: CellPattern, sums: WindowSums | None = None
) -> np.ndarray:
    """Where every cell the pattern reads lies inside the grid and is valid."""
    invalid = np.asarray(invalid, dtype=np.float64)
    missing = (sums or WindowSums(invalid.shape))(invalid, pattern)
    return missing == 0  # NaN (outside) compares False
