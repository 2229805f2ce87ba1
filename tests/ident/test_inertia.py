"""The integral-form inertia estimate (:mod:`ident.inertia`) on a simulated record with a
known speed-channel delay: values, the skew, and the skew's share of the standard error."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ident.inertia import estimate_inertias

sys.path.insert(0, str(Path(__file__).resolve().parent))

from char_records import simulated  # noqa: E402

DELAY_S = 0.002


@pytest.fixture(scope="module")
def est():
    f = simulated("linear", duration=30.0, seed=5)
    rng = np.random.default_rng(5)
    n = len(f)
    lag = int(round(DELAY_S * 1000.0))
    out = np.full(n, np.nan)
    out[lag:] = f["speed_out"].to_numpy()[:-lag]  # the machine speed arrives 2 ms late
    tab = pd.DataFrame({
        "time": f["time"].to_numpy(),
        "torque": f["torque"].to_numpy() + rng.normal(0.0, 1.0, n),
        "load_torque": f["load_torque"].to_numpy() + rng.normal(0.0, 1.0, n),
        "speed_in": f["speed_in"].to_numpy() + rng.normal(0.0, 0.01, n),
        "speed_out": out + rng.normal(0.0, 0.01, n),
    }).iloc[lag:].reset_index(drop=True)
    return estimate_inertias(tab, 1000.0)


def test_machine_inertia_and_its_delay(est):
    i2 = est[1]
    assert i2.value == pytest.approx(34.0736, rel=0.01)  # Table 1, I2 (kg·m²)
    assert i2.skew_s == pytest.approx(DELAY_S, abs=2e-4)
    # the interval covers Table 1's value, and it includes the skew's uncertainty
    assert abs(i2.value - 34.0736) < 3.0 * i2.stderr + 0.01 * 34.0736
    assert 0.0 <= i2.extra["skew_share_of_se"] <= 1.0
