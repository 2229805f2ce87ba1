"""The hardening spring's stiffness at the operating point (``ident.operating``), against
the law solved numerically (scipy) and a Monte Carlo of its interval."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from ident.operating import operating_stiffness

K, K1 = 5000.0, 8.0e4


@pytest.mark.parametrize("torque", [350.0, -350.0, 1e-3])
def test_the_tangent_at_the_static_twist(torque):
    law = lambda z: K * z + 0.5 * K1 * z * abs(z) - torque  # noqa: E731
    z = brentq(law, -1.0, 1.0, xtol=1e-15)
    op = operating_stiffness(K, K1, torque)
    assert op["twist_rad"] == pytest.approx(z, rel=1e-10)
    assert op["value"] == pytest.approx(K + K1 * abs(z), rel=1e-12)
    assert op["stderr"] is None and op["ci95"] is None


@pytest.mark.parametrize("b", [-25.0, 10.0, 40.0])
def test_a_zero_offset_does_not_move_it(b):
    # the record's quadratic with a zero offset b: k' = √(k² − 2·k1·b), T̄' = T̄ + b
    t = 420.0
    kb = math.sqrt(K * K - 2 * K1 * b)
    assert operating_stiffness(kb, K1, t + b)["value"] == pytest.approx(
        operating_stiffness(K, K1, t)["value"], rel=1e-13)


def test_interval_against_monte_carlo():
    cov = np.array([[120.0 ** 2, -0.8 * 120.0 * 2500.0], [-0.8 * 120.0 * 2500.0, 2500.0 ** 2]])
    t = 600.0
    op = operating_stiffness(K, K1, t, cov)
    draws = np.random.default_rng(3).multivariate_normal([K, K1], cov, 400_000)
    kop = np.sqrt(draws[:, 0] ** 2 + 2 * draws[:, 1] * t)
    assert op["stderr"] == pytest.approx(float(np.std(kop)), rel=0.01)
    assert op["value"] == pytest.approx(float(np.mean(kop)), rel=1e-3)
    lo, hi = op["ci95"]
    assert (hi - lo) / 2 == pytest.approx(1.959964 * op["stderr"], rel=1e-6)
    # the calibration's relative uncertainty adds in quadrature
    cal = operating_stiffness(K, K1, t, cov, calibration=0.005)
    assert cal["stderr"] == pytest.approx(math.hypot(op["stderr"], 0.005 * op["value"]),
                                          rel=1e-12)


@pytest.mark.parametrize("k, k1, t, match", [
    (0.0, K1, 100.0, "expected k > 0"), (K, -1.0, 100.0, "k1 ≥ 0"),
    (K, K1, math.nan, "must be finite")])
def test_bad_input(k, k1, t, match):
    with pytest.raises(ValueError, match=match):
        operating_stiffness(k, k1, t)


def test_bad_covariance():
    with pytest.raises(ValueError, match="2 × 2 covariance"):
        operating_stiffness(K, K1, 100.0, np.eye(3))
