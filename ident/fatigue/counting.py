"""Counting methods other than rainflow (ASTM E1049-85 sections 4-5, WAFO ``tp2mm``).

Every function accepts a torque signal (N·m; then turning points are found with the rules of
:mod:`ident.fatigue.turning`) or ready :class:`TurningPoints`. Counts never pair turning
points of different segments (NaN runs split the signal, see ``nan_policy``).

* :func:`min_max` — each minimum to the following maximum and each maximum to the following
  minimum (WAFO ``tp2mm``): two sets of full cycles. Differs from simple-range counting.
* :func:`simple_range` — ASTM 5.3: every range between successive turning points is a half
  cycle.
* :func:`range_pair` — ASTM 5.4.2 (range-pair): a range Y with X >= Y is one cycle; what is
  left is read once more backwards (the residue pairs from the end). Full cycles only.
* :func:`peak_counts` — ASTM 5.2: peaks above and valleys below the reference level.
* :func:`level_crossings` — ASTM 5.1: at levels at or above the reference the up-crossings,
  below it the down-crossings. A crossing of level L is a move from ``<= L`` to ``> L`` (up)
  or from ``> L`` to ``<= L`` (down).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from . import _kernel as K
from .result import Cycles, LevelCounts, TurningPoints
from .turning import turning_points


def as_turning_points(
    data: Any, time: Any = None, hysteresis: float = 0.0, nan_policy: str = "raise"
) -> TurningPoints:
    """``data`` if it already is :class:`TurningPoints`, else the turning points of it."""
    if isinstance(data, TurningPoints):
        return data
    return turning_points(data, time, hysteresis=hysteresis, nan_policy=nan_policy)


def _legs(tp: TurningPoints) -> tuple[np.ndarray, np.ndarray]:
    """Positions (k, k+1) of consecutive turning points within one segment."""
    k = np.flatnonzero(tp.segment[1:] == tp.segment[:-1])
    return k, k + 1


def _cycles(tp: TurningPoints, a: np.ndarray, b: np.ndarray, count: float, method: str) -> Cycles:
    return Cycles(
        from_value=tp.value[a], to_value=tp.value[b], count=np.full(a.shape[0], count),
        start_index=tp.index[a], end_index=tp.index[b],
        start_time=None if tp.time is None else tp.time[a],
        end_time=None if tp.time is None else tp.time[b],
        kind=np.full(a.shape[0], K.KIND_CLOSED, np.int8), segment=tp.segment[a],
        residue=None, method=method, residue_policy="none", n_samples=tp.n_samples,
    )


@dataclass(frozen=True)
class MinMax:
    """Min-max counts: ``min_to_max`` (each minimum to the next maximum) and ``max_to_min``."""

    min_to_max: Cycles
    max_to_min: Cycles

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python form, suitable for JSON."""
        return {"min_to_max": self.min_to_max.to_dict(), "max_to_min": self.max_to_min.to_dict()}

    def to_frame(self) -> pd.DataFrame:
        """Both sets in one table with a ``direction`` column."""
        a = self.min_to_max.to_frame().assign(direction="min-max")
        b = self.max_to_min.to_frame().assign(direction="max-min")
        return pd.concat([a, b], ignore_index=True)


def min_max(data: Any, time: Any = None, *, hysteresis: float = 0.0,
            nan_policy: str = "raise") -> MinMax:
    """Min-max counting (WAFO ``tp2mm``) of shaft torque (N·m); full cycles, ranges in N·m."""
    tp = as_turning_points(data, time, hysteresis, nan_policy)
    a, b = _legs(tp)
    up = tp.value[b] > tp.value[a]
    return MinMax(
        min_to_max=_cycles(tp, a[up], b[up], 1.0, "min-max"),
        max_to_min=_cycles(tp, a[~up], b[~up], 1.0, "max-min"),
    )


def simple_range(data: Any, time: Any = None, *, hysteresis: float = 0.0,
                 nan_policy: str = "raise") -> Cycles:
    """Simple-range counting (ASTM E1049-85 5.3): each range between turning points is ½."""
    tp = as_turning_points(data, time, hysteresis, nan_policy)
    a, b = _legs(tp)
    return _cycles(tp, a, b, 0.5, "simple-range")


def range_pair(data: Any, time: Any = None, *, hysteresis: float = 0.0,
               nan_policy: str = "raise") -> Cycles:
    """Range-pair counting (ASTM E1049-85 5.4.2): full cycles of shaft torque (N·m).

    A forward pass counts each range Y as one cycle when the following range X >= Y and
    removes its two turning points; the turning points left are then read backwards with the
    same rule, which pairs the residue from its end (ASTM Fig. 5). Whatever is still left
    (at most a monotone envelope) is not counted.
    """
    tp = as_turning_points(data, time, hysteresis, nan_policy)
    firsts, seconds = [], []
    bounds = np.flatnonzero(np.diff(tp.segment)) + 1
    for lo, hi in zip(np.r_[0, bounds], np.r_[bounds, len(tp)], strict=True):
        v = tp.value[lo:hi]
        keep = np.ones(v.shape[0], np.bool_)
        fwd = K.range_pair_pass(v, keep)
        rest = np.flatnonzero(keep)[::-1]
        keep2 = np.ones(rest.shape[0], np.bool_)
        bwd = rest[K.range_pair_pass(v[rest], keep2)][:, ::-1]
        pairs = np.concatenate((fwd, bwd)) + lo
        firsts.append(pairs[:, 0])
        seconds.append(pairs[:, 1])
    a = np.concatenate(firsts) if firsts else np.empty(0, np.int64)
    b = np.concatenate(seconds) if seconds else np.empty(0, np.int64)
    return _cycles(tp, a, b, 1.0, "range-pair")


def peak_counts(data: Any, time: Any = None, *, reference: float = 0.0,
                include_endpoints: bool = False, hysteresis: float = 0.0,
                nan_policy: str = "raise") -> LevelCounts:
    """Peak counting (ASTM E1049-85 5.2): peaks above and valleys below ``reference`` (N·m).

    Returns the distinct peak/valley torques (N·m) and how often each occurs. The first and
    last turning point of a segment are not peaks unless ``include_endpoints`` (ASTM Fig. 3).
    """
    tp = as_turning_points(data, time, hysteresis, nan_policy)
    v, seg = tp.value, tp.segment
    n = v.shape[0]
    prev_same = np.r_[False, seg[1:] == seg[:-1]]
    next_same = np.r_[seg[1:] == seg[:-1], False]
    interior = prev_same & next_same
    left = np.r_[v[0] if n else 0.0, v[:-1]]
    right = np.r_[v[1:], v[-1] if n else 0.0]
    is_max = np.where(prev_same, v > left, v > right)
    keep = interior if not include_endpoints else (prev_same | next_same)
    sel = keep & ((is_max & (v > reference)) | (~is_max & (v < reference)))
    levels, counts = np.unique(v[sel], return_counts=True)
    return LevelCounts(levels, counts.astype(float), "peaks above / valleys below reference",
                       float(reference))


def level_crossings(data: Any, levels: Any = None, time: Any = None, *,
                    reference: float = 0.0, direction: str = "astm", hysteresis: float = 0.0,
                    nan_policy: str = "raise") -> LevelCounts:
    """Level-crossing counting (ASTM E1049-85 5.1) of shaft torque (N·m).

    Parameters
    ----------
    data : array_like or TurningPoints
        Torque signal (N·m) or its turning points.
    levels : array_like of float, optional
        Torque levels, N·m (default: 32 levels evenly spread between min and max).
    reference : float
        Reference level, N·m (``direction="astm"``: up-crossings counted at levels
        ``>= reference``, down-crossings below).
    direction : {"astm", "up", "down", "mean"}
        ``"mean"`` is (up + down) / 2, the quantity a from-to rainflow matrix reproduces.
    """
    tp = as_turning_points(data, time, hysteresis, nan_policy)
    if levels is None:
        levels = np.linspace(tp.value.min(), tp.value.max(), 34)[1:-1]
    lv = np.asarray(levels, dtype=float)
    a_pos, b_pos = _legs(tp)
    a, b = tp.value[a_pos], tp.value[b_pos]
    rising = b > a
    lo_up, hi_up = np.sort(a[rising]), np.sort(b[rising])
    lo_dn, hi_dn = np.sort(b[~rising]), np.sort(a[~rising])
    # a <= L < b  <=>  count(a <= L) - count(b <= L) since a < b
    up = np.searchsorted(lo_up, lv, "right") - np.searchsorted(hi_up, lv, "right")
    down = np.searchsorted(lo_dn, lv, "right") - np.searchsorted(hi_dn, lv, "right")
    if direction == "astm":
        counts = np.where(lv >= reference, up, down).astype(float)
    elif direction == "up":
        counts = up.astype(float)
    elif direction == "down":
        counts = down.astype(float)
    elif direction == "mean":
        counts = 0.5 * (up + down)
    else:
        raise ValueError(f"direction must be 'astm', 'up', 'down' or 'mean'; got {direction!r}")
    return LevelCounts(lv, counts, f"level crossings ({direction})", float(reference))
