"""Rainflow matrices (from-to, range-mean) and range histograms of shaft torque (N·m).

Bin convention (everywhere in this module): bins are right-closed, ``(lo, hi]``; the first bin
of an axis also includes its left edge, ``[e0, e1]``, so the smallest value is counted. A
value outside the edges is an error, never dropped silently. Range histograms are labelled
by the right edge of each bin (as the ``rainflow`` package does).

With right-closed bins, a crossing of level L (a move from ``<= L`` to ``> L`` or back) is
decided exactly by the bins at every *interior* edge, so :meth:`RainflowMatrix.level_crossings`
of a from-to matrix equals the signal's mean of up- and down-crossings there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from .result import Cycles, LevelCounts


def make_edges(values: np.ndarray, bins: Any, lo: float | None = None) -> np.ndarray:
    """Bin edges (N·m) from an int (equal bins from ``lo`` or min to max) or explicit edges."""
    if np.ndim(bins) == 0:
        nb = int(bins)
        if nb < 1:
            raise ValueError(f"number of bins must be >= 1; got {bins}")
        vmin = float(values.min()) if lo is None and values.size else (lo or 0.0)
        vmax = float(values.max()) if values.size else vmin + 1.0
        if vmax <= vmin:
            vmax = vmin + 1.0
        return np.linspace(vmin, vmax, nb + 1)
    edges = np.asarray(bins, dtype=float)
    if edges.ndim != 1 or edges.size < 2 or not bool(np.all(np.diff(edges) > 0)):
        raise ValueError("bin edges must be a strictly increasing 1-D sequence of >= 2 values")
    return edges


def bin_index(values: np.ndarray, edges: np.ndarray, what: str = "value") -> np.ndarray:
    """Index of the right-closed bin ``(lo, hi]`` (first bin ``[e0, e1]``) of each value."""
    idx = np.searchsorted(edges, values, side="left") - 1
    idx[values == edges[0]] = 0
    bad = (idx < 0) | (idx >= edges.size - 1)
    if bad.any():
        v = values[bad][0]
        raise ValueError(
            f"{int(bad.sum())} {what}(s) outside the bin edges [{edges[0]:g}, {edges[-1]:g}] "
            f"N·m, e.g. {v:g}; widen the edges"
        )
    return idx


@dataclass(frozen=True)
class RangeHistogram:
    """Cycle counts per torque-range bin; ``range`` is the right edge of each bin (N·m)."""

    edges: np.ndarray
    count: np.ndarray

    @property
    def range(self) -> np.ndarray:
        """Right edge of each bin, N·m."""
        return self.edges[1:]

    def as_pairs(self) -> list[tuple[float, float]]:
        """``[(right edge, count), ...]`` like ``rainflow.count_cycles``."""
        return [(float(a), float(b)) for a, b in zip(self.range, self.count, strict=True)]

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python form, suitable for JSON."""
        return {"edges_Nm": self.edges.tolist(), "count": self.count.tolist(),
                "bins": "(lo, hi], labelled by hi"}

    def to_frame(self) -> pd.DataFrame:
        """One row per bin: lo, hi (N·m), count."""
        return pd.DataFrame({"lo": self.edges[:-1], "hi": self.edges[1:], "count": self.count})


def range_histogram(cycles: Cycles, nbins: int | None = None, binsize: float | None = None,
                    edges: Any = None) -> RangeHistogram:
    """Histogram of cycle ranges (N·m), weighted by count; bins ``(lo, hi]`` from 0.

    Give exactly one of ``nbins`` (equal bins from 0 to the largest range), ``binsize``
    (N·m; bins from 0 up to the first multiple at or above the largest range) or ``edges``.
    """
    if sum(v is not None for v in (nbins, binsize, edges)) != 1:
        raise ValueError("give exactly one of nbins, binsize or edges")
    r = cycles.range
    rmax = float(r.max()) if r.size else 0.0
    if nbins is not None:
        e: np.ndarray = np.linspace(0.0, rmax if rmax > 0 else 1.0, int(nbins) + 1)
    elif binsize is not None:
        if binsize <= 0:
            raise ValueError(f"binsize must be > 0 N·m; got {binsize}")
        nb = max(1, int(np.ceil(rmax / binsize - 1e-9)))
        e = np.arange(nb + 1, dtype=np.float64) * np.float64(binsize)
    else:
        e = make_edges(r, edges)
    idx = bin_index(r, e, "range")
    return RangeHistogram(e, np.bincount(idx, weights=cycles.count, minlength=e.size - 1))


@dataclass(frozen=True)
class RainflowMatrix:
    """A rainflow matrix: counts per (row bin, column bin).

    Attributes
    ----------
    count : ndarray, shape (n_rows, n_cols)
        Cycle counts (half cycles contribute 0.5).
    row_edges, col_edges : ndarray
        Bin edges, N·m, right-closed ``(lo, hi]`` (first bin closed).
    kind : {"from-to", "range-mean"}
        From-to: rows = from torque, columns = to torque. Range-mean: rows = range,
        columns = mean torque.
    """

    count: np.ndarray
    row_edges: np.ndarray
    col_edges: np.ndarray
    kind: str

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python form, suitable for JSON."""
        rows, cols = ("from", "to") if self.kind == "from-to" else ("range", "mean")
        return {"kind": self.kind, f"{rows}_edges_Nm": self.row_edges.tolist(),
                f"{cols}_edges_Nm": self.col_edges.tolist(), "count": self.count.tolist(),
                "bins": "(lo, hi], first bin [lo, hi]"}

    def to_frame(self) -> pd.DataFrame:
        """The matrix with interval labels on both axes."""
        rows = pd.IntervalIndex.from_breaks(self.row_edges, closed="right")
        cols = pd.IntervalIndex.from_breaks(self.col_edges, closed="right")
        return pd.DataFrame(self.count, index=rows, columns=cols)

    def level_crossings(self) -> LevelCounts:
        """Mean of up- and down-crossings at each interior edge (from-to matrices only).

        A cycle with minimum ``lo`` and maximum ``hi`` crosses level L (``lo <= L < hi``)
        once up and once down per full cycle; with right-closed bins this is decided exactly
        at interior edges.
        """
        if self.kind != "from-to":
            raise ValueError("level crossings need a from-to matrix, not a range-mean matrix")
        e = self.row_edges
        nb = e.size - 1
        i, j = np.meshgrid(np.arange(nb), np.arange(nb), indexing="ij")
        lo_bin, hi_bin = np.minimum(i, j), np.maximum(i, j)
        out = np.empty(nb - 1)
        for k in range(1, nb):  # edge e[k]: lower value's bin ends at/below it, higher above
            mask = (lo_bin <= k - 1) & (hi_bin >= k)
            out[k - 1] = self.count[mask].sum()
        return LevelCounts(e[1:-1].copy(), out, "level crossings from matrix (mean up/down)")


def from_to_matrix(cycles: Cycles, bins: Any = 32) -> RainflowMatrix:
    """From-to rainflow matrix; ``bins`` is a count (min to max torque) or edges (N·m)."""
    both = np.concatenate((cycles.from_value, cycles.to_value))
    e = make_edges(both, bins)
    i = bin_index(cycles.from_value, e, "from torque")
    j = bin_index(cycles.to_value, e, "to torque")
    nb = e.size - 1
    m = np.bincount(i * nb + j, weights=cycles.count, minlength=nb * nb).reshape(nb, nb)
    return RainflowMatrix(m, e, e.copy(), "from-to")


def range_mean_matrix(cycles: Cycles, range_bins: Any = 32, mean_bins: Any = 32) -> RainflowMatrix:
    """Range-mean rainflow matrix; ranges binned from 0, means from min to max (N·m)."""
    r, mu = cycles.range, cycles.mean
    er = make_edges(r, range_bins, lo=0.0)
    em = make_edges(mu, mean_bins)
    i = bin_index(r, er, "range")
    j = bin_index(mu, em, "mean")
    nr, nm = er.size - 1, em.size - 1
    m = np.bincount(i * nm + j, weights=cycles.count, minlength=nr * nm).reshape(nr, nm)
    return RainflowMatrix(m, er, em, "range-mean")
