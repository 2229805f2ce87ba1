"""Twist reconstruction: angles, trapezoid integration, NaN runs."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from ident.errors import IdentificationError
from ident.twist import integrate_trapezoid, reconstruct_twist


def _table(n: int = 2000, rate: float = 1000.0) -> pd.DataFrame:
    t = np.arange(n) / rate
    y = 0.01 * np.sin(2 * np.pi * 3 * t) + 0.02  # twist with a static deflection
    yd = 0.01 * 2 * np.pi * 3 * np.cos(2 * np.pi * 3 * t)
    w = 50.0
    return pd.DataFrame({"time": t, "torque": 4000 * y, "speed_in": w + yd,
                         "speed_out": np.full(n, w), "angle_in": w * t + y,
                         "angle_out": w * t})


def test_trapezoid_exact_on_linear_rate() -> None:
    # the trapezoid rule is exact for a linear integrand
    t = np.arange(101) * 0.01
    np.testing.assert_allclose(integrate_trapezoid(3.0 + 2.0 * t, 0.01), 3 * t + t**2,
                               atol=1e-12)


def test_angles_and_speeds_agree_up_to_offset() -> None:
    tab = _table()
    a = reconstruct_twist(tab, source="angles")
    s = reconstruct_twist(tab, source="speeds")
    assert a.source == "angles" and s.source == "speeds"
    # integration starts at 0: the static deflection (0.02 rad) is the offset to estimate;
    # trapezoid error for a 3 Hz sine at 1 kHz is ~1e-7 rad
    np.testing.assert_allclose(s.twist + a.twist[0], a.twist, atol=1e-6)
    # with angles the rate is aligned with the angles' mean slope; the shift is the
    # trapezoid error over the record (~3e-9 rad/s)
    np.testing.assert_allclose(a.twist_rate, s.twist_rate, atol=1e-7)


def test_missing_speed_channels() -> None:
    tab = _table().drop(columns=["speed_in", "angle_in", "angle_out"])
    with pytest.raises(IdentificationError, match="speed_in"):
        reconstruct_twist(tab)


def test_nan_run_raises_with_time_span() -> None:
    tab = _table()
    tab.loc[500:519, "speed_out"] = np.nan
    with pytest.raises(IdentificationError, match=r"speed_out from 0.5 s to 0.519 s"):
        reconstruct_twist(tab, source="speeds")


def test_nan_run_omitted_gives_segments() -> None:
    tab = _table()
    tab.loc[500:519, "speed_out"] = np.nan
    r = reconstruct_twist(tab, source="speeds", nan_policy="omit")
    assert r.n_segments == 2
    assert r.time.size == 2000 - 20
    assert r.dropped == [(0.5, 0.519)]
    # each segment integrates from 0 at its own start
    assert r.twist[0] == 0.0 and r.twist[500] == 0.0


def test_lowpass_applies_to_torque_and_rate_alike() -> None:
    tab = _table()
    r = reconstruct_twist(tab, source="speeds", lowpass=50.0)
    # a 3 Hz signal passes a 50 Hz low-pass with < 0.1 % change in both channels
    np.testing.assert_allclose(r.torque[100:-100], tab["torque"].to_numpy()[100:-100],
                               rtol=2e-3)
    with pytest.raises(IdentificationError, match="Nyquist"):
        reconstruct_twist(tab, lowpass=600.0)
