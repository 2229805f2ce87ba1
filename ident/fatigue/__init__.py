"""Fatigue counting of shaft torque (N·m): turning points, rainflow, counts, matrices, damage.

Pure analysis on arrays and signal tables; no file I/O. See ``docs/fatigue.md`` for the
conventions (range vs amplitude, residue policy, bin edges, endpoints).
"""

from ._validate import SignalError
from .rainflow import rainflow
from .result import Cycles, LevelCounts, TurningPoints
from .stream import FatigueWarning, RainflowCounter

__all__ = [
    "Cycles",
    "FatigueWarning",
    "LevelCounts",
    "RainflowCounter",
    "SignalError",
    "TurningPoints",
    "rainflow",
]
