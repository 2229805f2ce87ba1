"""Speeds blended with their equation of motion (``ident.fusion``), on a record written down
directly: a known machine speed, its acceleration times the inertia in the torques, white
noise on every channel. The crossover is checked against the analytic one, and the blend
against the truth."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from ident.fusion import MAX_CROSSOVER_HZ, complete_speeds
from ident.inertia import InertiaEstimate

FS, SECONDS, I2 = 1000.0, 60.0, 20.0
SIG_T = SIG_L = 1.0  # N·m


def _record(sig_w: float, seed: int = 4) -> tuple[pd.DataFrame, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, SECONDS, 1.0 / FS)
    freqs = np.array([0.4, 0.9, 1.7, 2.6, 3.9, 5.3, 7.7, 11.0, 14.0])
    amp = 0.4 / (1.0 + freqs)
    ph = rng.uniform(0, 2 * np.pi, freqs.size)
    w = 57.0 + np.sum(amp[:, None] * np.sin(2 * np.pi * freqs[:, None] * t + ph[:, None]), 0)
    a = np.sum((amp * 2 * np.pi * freqs)[:, None]
               * np.cos(2 * np.pi * freqs[:, None] * t + ph[:, None]), 0)
    load = 300.0 + 40.0 * np.sin(2 * np.pi * 0.7 * t)
    torque = load + I2 * a
    n = t.size
    table = pd.DataFrame({
        "time": t,
        "torque": torque + SIG_T * rng.standard_normal(n),
        "load_torque": load + SIG_L * rng.standard_normal(n),
        "speed_in": np.full(n, 200.0),
        "speed_out": w + sig_w * rng.standard_normal(n)})
    return table, w


def _estimates(r2: float = 0.999, why: str = "") -> tuple[InertiaEstimate, InertiaEstimate]:
    i1 = InertiaEstimate("I1", math.nan, math.nan, why="not identifiable: no governor here")
    return i1, InertiaEstimate("I2", I2, 0.01, r2=r2, why=why)


def test_crossover_and_blend_against_the_truth():
    sig_w = 0.005
    table, w = _record(sig_w)
    out, done = complete_speeds(table, FS, _estimates())
    (c,) = done
    # the channel's flat PSD 2·σ_w²/fs against the torques' integrated one,
    # 2·(σ_T² + σ_L²)/fs / (I·2π·f)²: equal at f_c = √(σ_T² + σ_L²) / (2π·I·σ_w)
    fc = math.hypot(SIG_T, SIG_L) / (2 * math.pi * I2 * sig_w)
    assert c.channel == "speed_out" and c.applied
    assert c.crossover_hz == pytest.approx(fc, rel=0.15)
    err_logged = table["speed_out"].to_numpy() - w
    err_blend = out["speed_out"].to_numpy() - w
    # above the crossover the blend's error is the torques' (far below the channel's);
    # the slow part (the integrated torque noise below f_c) is what the twist spline takes
    from scipy.signal import butter, sosfiltfilt

    hp = butter(2, 2 * fc, "high", fs=FS, output="sos")
    rms = lambda x: float(np.sqrt(np.mean(sosfiltfilt(hp, x)[2000:-2000] ** 2)))  # noqa: E731
    assert rms(err_blend) < 0.3 * rms(err_logged)
    # the other side (no usable estimate) is untouched, and so is the input table
    assert np.array_equal(out["speed_in"].to_numpy(), table["speed_in"].to_numpy())
    assert not np.array_equal(out["speed_out"].to_numpy(), table["speed_out"].to_numpy())


def test_a_clean_channel_is_left_as_logged():
    table, _ = _record(1e-6)
    out, (c,) = complete_speeds(table, FS, _estimates())
    assert c.crossover_hz >= MAX_CROSSOVER_HZ and not c.applied
    assert np.array_equal(out["speed_out"].to_numpy(), table["speed_out"].to_numpy())


@pytest.mark.parametrize("r2, why", [(0.5, ""), (0.999, "not identifiable: test")])
def test_an_equation_that_does_not_hold_is_not_used(r2, why):
    table, _ = _record(0.005)
    out, done = complete_speeds(table, FS, _estimates(r2, why))
    assert done == []
    assert np.array_equal(out["speed_out"].to_numpy(), table["speed_out"].to_numpy())


def test_nan_runs_stay_nan_and_each_run_is_blended():
    table, w = _record(0.005)
    table.loc[20000:20500, "speed_out"] = np.nan
    out, (c,) = complete_speeds(table, FS, _estimates())
    y = out["speed_out"].to_numpy()
    assert c.applied and np.isnan(y[20000:20501]).all() and np.isfinite(np.delete(
        y, np.arange(20000, 20501))).all()
    assert np.sqrt(np.mean((y[30000:50000] - w[30000:50000]) ** 2)) < 0.005
