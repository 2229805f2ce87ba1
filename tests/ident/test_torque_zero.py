"""The torque transducer's zero offset and what a one-signed torque cannot separate from it.

For a hardening spring ``T = k·z + ½·k1·z·|z| + c·ż`` on a twist ``z = y + offset`` of one
sign, with ``y`` integrated from speeds (the offset unknown), the torque is a quadratic in
``y`` whose constant term carries the transducer's zero ``b``; solving for ``k`` gives
``dk/db = −k1/k`` (analytic; ``ident.fit._zero_offset``). The record is written down
directly (no simulator): a multi-sine twist that never reaches zero.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pandas as pd
import pytest

import ident
from ident.errors import IdentificationError
from ident.fit import torque_sign

K, K1, C = 4000.0, 1.0e5, 40.0


def _table(b: float, mean_twist: float = 0.06, seconds: float = 12.0) -> pd.DataFrame:
    rng = np.random.default_rng(7)
    t = np.arange(0.0, seconds, 1e-3)
    y = (mean_twist + 0.02 * np.sin(2 * np.pi * 1.3 * t)
         + 0.012 * np.sin(2 * np.pi * 3.1 * t + 1) + 0.006 * np.sin(2 * np.pi * 5.7 * t + 2))
    yd = np.gradient(y, t)
    torque = K * y + 0.5 * K1 * y * np.abs(y) + C * yd
    n = t.size
    return pd.DataFrame({"time": t, "torque": torque + b + 0.5 * rng.standard_normal(n),
                         "speed_in": 57.0 + yd + 1e-3 * rng.standard_normal(n),
                         "speed_out": 57.0 + 1e-3 * rng.standard_normal(n)})


@lru_cache(maxsize=8)
def _fit(b: float, u: float = 0.0, mean_twist: float = 0.06) -> ident.FitResult:
    return ident.fit(_table(b, mean_twist), model="hardening", torque_zero=u,
                     operating_point=False)


def _note(res: ident.FitResult) -> list[str]:
    return [n for n in res.notes if "extrapolated through the torque transducer's zero" in n]


def test_a_zero_offset_moves_k_by_minus_k1_over_k():
    r0, r1 = _fit(0.0), _fit(10.0)
    k0, k1 = r0.parameters["k"].value, r1.parameters["k"].value
    # exact for the quadratic: k' = sqrt(k² − 2·k1·b) with k and k1 those fitted at b = 0
    kk1 = r0.parameters["k1"].value
    expect = math.sqrt(k0 ** 2 - 2 * kk1 * 10.0)
    assert k1 == pytest.approx(expect, rel=2e-3)
    # k1 does not move
    assert r1.parameters["k1"].value == pytest.approx(kk1, rel=1e-3)
    # the note states the first-order sensitivity −k1/k of the fit it belongs to
    (note,) = _note(r1)
    sens = -r1.parameters["k1"].value / k1
    assert f"k moves by {sens:+.4g} N·m/rad" in note


def test_torque_zero_widens_k_only():
    r0, ru = _fit(10.0), _fit(10.0, 10.0)
    k, ku = r0.parameters["k"], ru.parameters["k"]
    assert ku.value == k.value
    sens = r0.parameters["k1"].value / k.value
    assert ku.stderr == pytest.approx(math.hypot(k.stderr, sens * 10.0), rel=1e-9)
    for name in ("c", "k1"):
        assert ru.parameters[name].stderr == r0.parameters[name].stderr
    assert "widened for a zero known to ±10 N·m" in _note(ru)[0]


def test_a_torque_through_zero_has_no_such_note():
    res = _fit(0.0, mean_twist=0.0)
    assert torque_sign(_table(0.0, 0.0)["torque"].to_numpy()) == 0
    assert not _note(res)


def test_torque_sign():
    assert torque_sign(np.array([1.0, 2.0, np.nan])) == 1
    assert torque_sign(-np.linspace(1, 2, 50)) == -1
    assert torque_sign(np.linspace(-1, 2, 50)) == 0


@pytest.mark.parametrize("u", [-1.0, math.nan, math.inf])
def test_bad_torque_zero_is_refused(u):
    with pytest.raises(IdentificationError, match="torque_zero"):
        ident.fit(_table(0.0, seconds=2.0), model="linear", torque_zero=u)


def test_the_operating_stiffness_is_what_the_zero_does_not_move():
    """The tangent stiffness at the static twist of the mean torque (``ident.operating``):
    k moves with the zero offset, k_op = √(k² + 2·k1·|T̄|) does not, and it is the true
    law's tangent at the true mean torque."""
    r0, r1 = _fit(0.0), _fit(10.0)
    op0, op1 = r0.operating_stiffness, r1.operating_stiffness
    assert abs(r1.parameters["k"].value / r0.parameters["k"].value - 1) > 0.02
    assert op1["value"] == pytest.approx(op0["value"], rel=2e-4)
    assert op1["mean_torque_Nm"] == pytest.approx(op0["mean_torque_Nm"] + 10.0, abs=1e-9)
    # the truth: the spring law's tangent where it carries the record's mean torque
    mean_t = float(np.mean(_table(0.0)["torque"]))
    z = (-K + math.sqrt(K * K + 2 * K1 * mean_t)) / K1
    assert op0["value"] == pytest.approx(K + K1 * z, rel=2e-4)
    lo, hi = op0["ci95"]
    assert lo < K + K1 * z < hi and hi - lo < 0.02 * (K + K1 * z)
    # reported where a user reads it
    assert "k at the operating twist" in r0.report()
    assert r0.to_dict()["operating_stiffness"]["value"] == op0["value"]
    assert ident.fit(_table(0.0, seconds=2.0), model="linear").operating_stiffness == {}


def test_a_drive_the_equation_does_not_describe_gives_no_skew():
    """This record's drive speed is not a governed engine's (speed_in is 57 rad/s plus the
    twist rate): the drive-side equation explains 40 % of it, and the +4 ms skew it would
    suggest (7 of its standard errors) took c from 40 to its bound 0 before
    ``inertia.MIN_R2``. Now neither its inertia nor its skew is used, and the fit says so."""
    from ident.inertia import MIN_R2, estimate_inertias

    i1, _ = estimate_inertias(_table(0.0), 1000.0)
    assert i1.r2 < MIN_R2 and abs(i1.skew_s) > 5 * i1.skew_stderr_s
    assert "does not follow the shaft torque" in i1.why
    res = _fit(0.0)
    assert any(n.startswith("skew of speed_in not estimated") for n in res.notes)
    assert not any(n.startswith("skew corrected") for n in res.notes)
    assert res.parameters["c"].value == pytest.approx(C, rel=0.01)
    assert res.reliable, res.warnings
