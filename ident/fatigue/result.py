"""Declared result objects of fatigue counting: turning points, cycles and level counts.

All torque values are shaft torque in N·m, all times in s, all indices are sample indices
of the counted signal (counted from the first sample fed to the counter). Ranges are
peak-to-valley (``|to - from|``); amplitudes are half ranges. Each object converts to plain
Python with ``to_dict()`` and to a :class:`pandas.DataFrame` with ``to_frame()``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

#: ``Cycles.kind`` codes.
KIND_NAMES = {0: "residue", 1: "closed", 2: "repeated-residue"}


def _opt_list(a: np.ndarray | None) -> list[Any] | None:
    return None if a is None else a.tolist()


@dataclass(frozen=True)
class TurningPoints:
    """Turning points (reversals) of a torque signal.

    Attributes
    ----------
    value : ndarray of float
        Torque at each turning point, N·m (exact sample values, never quantised).
    index : ndarray of int
        Sample index of each turning point; on a plateau, the last sample of the plateau.
    time : ndarray of float or None
        Time of each turning point, s (None when no time vector was given).
    segment : ndarray of int
        Finite segment (NaN-free run, or merged source) each turning point belongs to.
    n_samples : int
        Number of samples that were examined (NaN samples included).
    """

    value: np.ndarray
    index: np.ndarray
    time: np.ndarray | None
    segment: np.ndarray
    n_samples: int = 0

    def __len__(self) -> int:
        return int(self.value.shape[0])

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python form (lists), suitable for JSON."""
        return {
            "value_Nm": self.value.tolist(),
            "index": self.index.tolist(),
            "time_s": _opt_list(self.time),
            "segment": self.segment.tolist(),
            "n_samples": self.n_samples,
        }

    def to_frame(self) -> pd.DataFrame:
        """One row per turning point: value (N·m), index, time (s), segment."""
        cols: dict[str, Any] = {"value": self.value, "index": self.index}
        if self.time is not None:
            cols["time"] = self.time
        cols["segment"] = self.segment
        return pd.DataFrame(cols)


@dataclass(frozen=True)
class Cycles:
    """Counted load cycles (rainflow, range-pair, simple-range, min-max).

    Attributes
    ----------
    from_value, to_value : ndarray of float
        Torque at the start and end turning point of each cycle, N·m.
    count : ndarray of float
        1.0 for a full cycle, 0.5 for a half cycle.
    start_index, end_index : ndarray of int
        Sample index of the start and end turning point.
    start_time, end_time : ndarray of float or None
        Time of the start and end turning point, s (None without a time vector).
    kind : ndarray of int8
        0 residue (open) cycle, 1 closed cycle, 2 cycle closed by the repeated residue.
    segment : ndarray of int
        Segment (NaN-free run or merged source) of each cycle.
    residue : TurningPoints or None
        The residue: turning points of the open cycles, always returned by rainflow.
    method : str
        Counting method, e.g. ``"astm"`` or ``"fourpoint"``.
    residue_policy : str
        How the residue entered ``count``: ``"half"``, ``"full"``, ``"repeated"`` or
        ``"discard"``.
    hysteresis : float
        Hysteresis gate h, N·m (0: every reversal counts).
    n_samples : int
        Number of samples examined.
    """

    from_value: np.ndarray
    to_value: np.ndarray
    count: np.ndarray
    start_index: np.ndarray
    end_index: np.ndarray
    start_time: np.ndarray | None
    end_time: np.ndarray | None
    kind: np.ndarray
    segment: np.ndarray
    residue: TurningPoints | None = None
    method: str = "astm"
    residue_policy: str = "half"
    hysteresis: float = 0.0
    n_samples: int = 0
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.from_value.shape[0])

    @property
    def range(self) -> np.ndarray:
        """Peak-to-valley torque range of each cycle, N·m."""
        return np.abs(self.to_value - self.from_value)

    @property
    def amplitude(self) -> np.ndarray:
        """Torque amplitude (half range) of each cycle, N·m."""
        return 0.5 * self.range

    @property
    def mean(self) -> np.ndarray:
        """Mean torque of each cycle, N·m."""
        return 0.5 * (self.from_value + self.to_value)

    @property
    def total_count(self) -> float:
        """Sum of the counts (full cycles; a half cycle contributes 0.5)."""
        return float(self.count.sum())

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python form (lists and settings), suitable for JSON."""
        return {
            "method": self.method,
            "residue_policy": self.residue_policy,
            "hysteresis_Nm": self.hysteresis,
            "n_samples": self.n_samples,
            "total_count": self.total_count,
            "from_Nm": self.from_value.tolist(),
            "to_Nm": self.to_value.tolist(),
            "range_Nm": self.range.tolist(),
            "mean_Nm": self.mean.tolist(),
            "count": self.count.tolist(),
            "start_index": self.start_index.tolist(),
            "end_index": self.end_index.tolist(),
            "start_time_s": _opt_list(self.start_time),
            "end_time_s": _opt_list(self.end_time),
            "kind": [KIND_NAMES[int(k)] for k in self.kind],
            "segment": self.segment.tolist(),
            "residue": None if self.residue is None else self.residue.to_dict(),
        }

    def to_frame(self) -> pd.DataFrame:
        """One row per cycle: from, to, range, mean, amplitude (N·m), count, indices, times."""
        cols: dict[str, Any] = {
            "from": self.from_value,
            "to": self.to_value,
            "range": self.range,
            "mean": self.mean,
            "amplitude": self.amplitude,
            "count": self.count,
            "start_index": self.start_index,
            "end_index": self.end_index,
        }
        if self.start_time is not None and self.end_time is not None:
            cols["start_time"] = self.start_time
            cols["end_time"] = self.end_time
        cols["kind"] = [KIND_NAMES[int(k)] for k in self.kind]
        cols["segment"] = self.segment
        return pd.DataFrame(cols)


@dataclass(frozen=True)
class LevelCounts:
    """Counts per torque level (level crossings, peaks).

    Attributes
    ----------
    level : ndarray of float
        Torque level, N·m.
    count : ndarray of float
        Number of events at each level.
    what : str
        What was counted, e.g. ``"level crossings (ASTM: up above, down below reference)"``.
    reference : float
        Reference level, N·m.
    """

    level: np.ndarray
    count: np.ndarray
    what: str = ""
    reference: float = 0.0

    def as_pairs(self) -> list[tuple[float, float]]:
        """``[(level, count), ...]`` as Python floats."""
        return [(float(a), float(b)) for a, b in zip(self.level, self.count, strict=True)]

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python form, suitable for JSON."""
        return {
            "what": self.what,
            "reference_Nm": self.reference,
            "level_Nm": self.level.tolist(),
            "count": self.count.tolist(),
        }

    def to_frame(self) -> pd.DataFrame:
        """One row per level: level (N·m), count."""
        return pd.DataFrame({"level": self.level, "count": self.count})


