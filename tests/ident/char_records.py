"""Simulated recordings for the characteristic-fit tests (sim.simulate at 1 kHz, Table 1).

Noise: torque + 0.5 % of its range (a good strain-gauge bridge), speeds + 0.002 rad/s
(encoder jitter), and a deliberate speed-sensor mismatch: ``speed_in`` reads 0.2 % high,
which drifts the integrated twist by ≈ 0.11 rad/s·t.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pandas as pd

from sim import paper
from sim.elements import Backlash, FreePlay, Hardening, Overrun, SlipClutch
from sim.excitation import Constant, Excitation, RandomBand
from sim.simulate import simulate

K_TRUE, C_TRUE = 4097.5609756097565, 40.0  # Table 1 referred to the p.t.o. shaft (sim.paper.table1)
TRUTH: dict[str, dict[str, float]] = {
    "linear": {},
    "backlash": {"backlash": 0.03},
    "overrun": {},
    "freeplay-overrun": {"freeplay": 0.05},
    "slip": {"slip_torque": 250.0},
    "hardening": {"k1": 2.0e5},
}


def _elements(model: str) -> tuple:
    return {"linear": (), "backlash": (Backlash(0.03),), "overrun": (Overrun(),),
            "freeplay-overrun": (FreePlay(0.05), Overrun()),
            "slip": (SlipClutch(250.0),), "hardening": (Hardening(2.0e5),)}[model]


@lru_cache(maxsize=16)
def simulated(model: str, duration: float = 30.0, seed: int = 1, mean: float | None = None,
              rms: float = 150.0) -> pd.DataFrame:
    """The noise-free simulated frame (cached)."""
    m = (0.0 if model == "backlash" else 100.0) if mean is None else mean
    exc: list[Excitation] = [Constant(m, "drive"), RandomBand(m, rms, 0.5, 8.0, seed=seed)]
    return simulate(paper.table1(elements=_elements(model)), exc, duration).frame


def record(model: str, *, duration: float = 30.0, seed: int = 1, angles: bool = False,
           mismatch: float = 2e-3, noise: float = 0.005, speed_noise: float = 0.002,
           mean: float | None = None, rms: float = 150.0) -> pd.DataFrame:
    """A noisy signal table of the model's driveline."""
    f = simulated(model, duration, seed, mean, rms)
    rng = np.random.default_rng(seed + 100)
    tq = f["torque"].to_numpy()
    n = tq.size
    tab = pd.DataFrame({
        "time": f["time"].to_numpy(),
        "torque": tq + noise * np.ptp(tq) * rng.standard_normal(n),
        "speed_in": f["speed_in"].to_numpy() * (1 + mismatch)
        + speed_noise * rng.standard_normal(n),
        "speed_out": f["speed_out"].to_numpy() + speed_noise * rng.standard_normal(n),
    })
    if angles:
        tab["angle_in"] = f["angle_in"].to_numpy()
        tab["angle_out"] = f["angle_out"].to_numpy()
    return tab
