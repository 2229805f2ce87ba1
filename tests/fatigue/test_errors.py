"""Bad input gets a clear message; NaN runs are never bridged silently."""

import numpy as np
import pytest

from ident import fatigue as F


def test_empty():
    with pytest.raises(F.SignalError, match="empty"):
        F.rainflow([])


def test_constant_warns_and_counts_nothing():
    with pytest.warns(F.FatigueWarning, match="constant"):
        c = F.rainflow(np.full(100, 42.0))
    assert len(c) == 0


def test_nan_raises_with_location():
    x = np.array([0.0, 1, np.nan, np.nan, 2, 0])
    with pytest.raises(F.SignalError, match=r"2 NaN sample\(s\) in 1 run\(s\), first at sample 2"):
        F.rainflow(x)


def test_nan_split_counts_segments_separately():
    x = np.array([0.0, 5, 0, np.nan, 0, 1, 0])
    c = F.rainflow(x, nan_policy="split")
    assert sorted(c.range.tolist()) == [1, 1, 5, 5]  # no range of 5 -> 1 across the gap
    assert c.segment.tolist().count(0) == 2


def test_all_nan():
    with pytest.raises(F.SignalError, match="no finite samples"):
        F.rainflow([np.nan, np.nan], nan_policy="split")


def test_inf_is_an_error():
    with pytest.raises(F.SignalError, match="infinite"):
        F.rainflow([0.0, np.inf, 1.0], nan_policy="split")


def test_non_numeric():
    with pytest.raises(F.SignalError, match="numeric"):
        F.rainflow(["1.0", "abc"])
    with pytest.raises(F.SignalError, match="numeric"):
        F.rainflow([True, False])


def test_two_dimensional():
    with pytest.raises(F.SignalError, match="one-dimensional"):
        F.rainflow(np.zeros((3, 3)))


def test_bad_options():
    with pytest.raises(ValueError, match="residue"):
        F.rainflow([0, 1], residue="some")
    with pytest.raises(ValueError, match="nan_policy"):
        F.rainflow([0, 1], nan_policy="fill")
    with pytest.raises(ValueError, match="hysteresis"):
        F.rainflow([0, 1], hysteresis=-1)


def test_time_mismatch():
    with pytest.raises(F.SignalError, match="time has 2 samples"):
        F.rainflow([0.0, 1, 0], [0.0, 1])
