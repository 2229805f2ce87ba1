"""Fatigue counting of shaft torque (N·m): turning points, rainflow, counts, matrices, damage.

Pure analysis on arrays and signal tables; no file I/O. See ``docs/fatigue.md`` for the
conventions (range vs amplitude, residue policy, bin edges, endpoints).
"""

from ._validate import SignalError
from .counting import MinMax, level_crossings, min_max, peak_counts, range_pair, simple_range
from .damage import (
    Damage,
    SNCurve,
    damage_equivalent_load,
    mean_stress_correction,
    miner_damage,
)
from .gate import Gate, noise_gate
from .matrix import (
    RainflowMatrix,
    RangeHistogram,
    from_to_matrix,
    range_histogram,
    range_mean_matrix,
)
from .rainflow import rainflow
from .result import Cycles, LevelCounts, TurningPoints
from .stream import FatigueWarning, RainflowCounter
from .turning import TurningPointDetector, turning_points

__all__ = [
    "Cycles",
    "Damage",
    "FatigueWarning",
    "Gate",
    "LevelCounts",
    "MinMax",
    "RainflowCounter",
    "RainflowMatrix",
    "RangeHistogram",
    "SNCurve",
    "SignalError",
    "TurningPointDetector",
    "TurningPoints",
    "damage_equivalent_load",
    "from_to_matrix",
    "level_crossings",
    "mean_stress_correction",
    "min_max",
    "miner_damage",
    "noise_gate",
    "peak_counts",
    "rainflow",
    "range_histogram",
    "range_mean_matrix",
    "range_pair",
    "simple_range",
    "turning_points",
]
