"""S-N curves, Miner rules, damage over time."""

import math

import numpy as np
import pytest

from ident import fatigue as F

CURVE = F.SNCurve("range", s_knee=100.0, n_knee=2e6, k1=5.0, k2=9.0, s_cutoff=50.0)


def test_trilinear_curve_branches():
    n = CURVE.cycles_to_failure([200.0, 100.0, 70.0, 40.0])
    assert n[0] == pytest.approx(2e6 * 2.0**-5, rel=1e-15)
    assert n[1] == 2e6
    assert n[2] == pytest.approx(2e6 * 0.7**-9, rel=1e-15)
    assert math.isinf(n[3])  # below the cut-off


def test_miner_rules():
    lin = F.SNCurve("range", 100.0, 2e6, 5.0)
    assert math.isinf(lin.cycles_to_failure([70.0], "original")[0])
    assert lin.cycles_to_failure([70.0], "elementary")[0] == pytest.approx(2e6 * 0.7**-5)
    assert lin.cycles_to_failure([70.0], "haibach")[0] == pytest.approx(2e6 * 0.7**-9)


def test_amplitude_curve_halves_ranges():
    c = F.rainflow([0.0, 200.0, 0.0], residue="full")  # two ranges of 200 N·m
    d_amp = F.miner_damage(c, F.SNCurve("amplitude", 100.0, 1e6, 5.0)).total
    d_rng = F.miner_damage(c, F.SNCurve("range", 200.0, 1e6, 5.0)).total
    assert d_amp == pytest.approx(d_rng, rel=1e-15)
    assert d_rng == pytest.approx(2 / 1e6, rel=1e-15)


def test_damage_accumulates_in_time_order():
    x = np.cumsum(np.random.default_rng(1).standard_normal(2000)) * 30
    c = F.rainflow(x, np.arange(2000) * 0.01)
    d = F.miner_damage(c, F.SNCurve("range", 50.0, 1e6, 4.0), mean_stress="goodman",
                       ultimate=1e5, symmetric=True)
    acc = d.accumulated()
    assert acc["damage"].iloc[-1] == pytest.approx(d.total, rel=1e-12)  # summation order
    assert acc["time"].is_monotonic_increasing


def test_sn_from_dict_errors():
    with pytest.raises(ValueError, match="unknown key"):
        F.SNCurve.from_dict({"quantity": "range", "s_knee": 1, "n_knee": 1, "k1": 3, "x": 1})
    with pytest.raises(ValueError, match="quantity"):
        F.SNCurve.from_dict({"quantity": "stress", "s_knee": 1, "n_knee": 1, "k1": 3})
    with pytest.raises(ValueError, match="missing"):
        F.SNCurve.from_dict({"quantity": "range"})


def test_goodman_mean_at_ultimate_is_error():
    with pytest.raises(ValueError, match="ultimate"):
        F.mean_stress_correction([10.0], [600.0], "goodman", 510.0)
