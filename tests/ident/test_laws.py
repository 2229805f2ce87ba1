"""Torque laws of ident.laws: equal to the simulator's law, smoothed → hard as ε → 0."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ident.laws import LAW_CODES, torque_law
from sim.kernel import F_BACKLASH, F_FREEPLAY, F_HARD, F_OVERRUN, law

K, C, GAP, K1, TS = 4000.0, 40.0, 0.03, 2.0e5, 150.0
FLAGS = {"linear": 0, "backlash": F_BACKLASH, "overrun": F_OVERRUN,
         "freeplay-overrun": F_FREEPLAY | F_OVERRUN, "hardening": F_HARD}
KW: dict[str, dict[str, Any]] = {"linear": {}, "backlash": {"backlash": GAP}, "overrun": {},
      "freeplay-overrun": {"freeplay": GAP}, "hardening": {"k1": K1},
      "slip": {"slip_torque": TS}}


def _samples(n: int = 3000) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(7)
    return rng.uniform(-0.1, 0.1, n), rng.normal(0.0, 2.0, n)


@pytest.mark.parametrize("model", list(FLAGS))
def test_hard_law_equals_simulator_law(model: str) -> None:
    # the simulator's scalar law is the reference (exact: same arithmetic)
    y, yd = _samples()
    got = torque_law(model, y, yd, k=K, c=C, **KW[model])
    g = GAP if model in ("backlash", "freeplay-overrun") else 0.0
    k1 = K1 if model == "hardening" else 0.0
    ref = np.array([law.py_func(FLAGS[model], K, C, g, k1, TS, a, b, 0.0, 0.0, 0.0)[0]
                    for a, b in zip(y, yd, strict=True)])
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-9)


def test_slip_law_is_clipped_stuck_law() -> None:
    y, yd = _samples()
    got = torque_law("slip", y, yd, k=K, c=C, slip_torque=TS)
    np.testing.assert_allclose(got, np.clip(K * y + C * yd, -TS, TS))


@pytest.mark.parametrize("model", list(LAW_CODES))
def test_smoothed_law_tends_to_hard_law(model: str) -> None:
    # each smoothed relu/min is within w/2 of the hard one (w = ε on twists, k·ε on
    # torques), so the error must fall roughly in proportion to ε
    y, yd = _samples()
    hard = torque_law(model, y, yd, k=K, c=C, **KW[model])
    errs = [float(np.max(np.abs(torque_law(model, y, yd, k=K, c=C, eps=e, **KW[model])
                                - hard))) for e in (1e-2, 1e-3, 1e-4, 1e-5)]
    assert errs[-1] <= 4.0 * K * 1e-5 + 1e-12
    assert all(b <= a + 1e-12 for a, b in zip(errs, errs[1:], strict=False))


@settings(max_examples=50, deadline=None)
@given(st.floats(-0.2, 0.2), st.floats(-5.0, 5.0), st.floats(1e-4, 0.05))
def test_contact_never_pulls(y: float, yd: float, gap: float) -> None:
    # ElastoBacklash rule: in contact on the positive flank the torque is never negative,
    # and the one-sided (overrun) laws never transmit negative torque
    ya, yda = np.array([y]), np.array([yd])
    tb = torque_law("backlash", ya, yda, k=K, c=C, backlash=gap)[0]
    if y > gap:
        assert tb >= 0.0
    elif y < -gap:
        assert tb <= 0.0
    else:
        assert tb == 0.0
    for m in ("overrun", "freeplay-overrun"):
        assert torque_law(m, ya, yda, k=K, c=C, freeplay=gap)[0] >= 0.0


def test_unknown_model() -> None:
    with pytest.raises(ValueError, match="unknown model"):
        torque_law("nope", np.zeros(2), np.zeros(2), k=1.0, c=0.0)


@pytest.mark.parametrize("pitch", [0.0, 0.02, float("inf")])
def test_engagement_memory_follows_simulator_update(pitch: float) -> None:
    from ident.laws import engagement_memory

    y = 0.05 * np.sin(np.linspace(0.0, 20.0, 2000)) + np.linspace(0.0, -0.1, 2000)
    got = engagement_memory(y, pitch)
    o, ref = 0.0, np.empty_like(y)
    for i, yi in enumerate(y):  # sim.kernel's discrete update after every step
        u = yi - o
        if pitch == 0.0 and u < 0.0:
            o += u
        elif 0.0 < pitch < float("inf") and u < -pitch:
            o -= pitch * np.floor(-u / pitch)
        ref[i] = o
    np.testing.assert_allclose(got, ref, atol=1e-15)


@pytest.mark.parametrize("pitch", [0.0, 0.02])
def test_engagement_memory_restarts_with_each_segment(pitch: float) -> None:
    """After a gap the clutch's state is unknown: the memory restarts at 0 in every segment
    (the segment's own twist offset places its engagement), in the standalone memory and in
    the fused residual kernel alike."""
    from ident.laws import LAW_CODES, engagement_memory, residual_kernel

    n = 3000
    y = 0.05 * np.sin(np.linspace(0.0, 30.0, n)) + np.linspace(0.0, -0.2, n)
    seg = np.repeat([0, 1, 2], n // 3)
    got = engagement_memory(y, pitch, segment=seg)
    for s in range(3):  # each segment on its own is the unsegmented memory from 0
        m = seg == s
        np.testing.assert_allclose(got[m], engagement_memory(y[m], pitch), atol=1e-15)
    assert got[n // 3 - 1] < -0.05  # it had moved before the first gap

    zeros = np.zeros(n)
    offsets = np.array([0.0, 0.01, -0.02])
    r, pred, mem = np.empty(n), np.empty(n), np.empty(n)
    tq = np.zeros(n)
    residual_kernel(LAW_CODES["overrun"], 1000.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                    offsets, pitch, y, zeros, np.linspace(0, 3, n), seg, zeros, zeros, y,
                    zeros, tq, 1.0, r, pred, mem)
    want = engagement_memory(y + offsets[seg], pitch, segment=seg)
    np.testing.assert_allclose(mem, want, atol=1e-15)
    np.testing.assert_allclose(pred, 1000.0 * np.maximum(y + offsets[seg] - want, 0.0),
                               atol=1e-9)


def test_slip_stick_law() -> None:
    from ident.laws import slip_stick_law

    z, yd = _samples()
    sign = np.where(z > 0.05, 1.0, np.where(z < -0.05, -1.0, 0.0))
    got = slip_stick_law(z, yd, sign, k=K, c=C, slip_torque=TS)
    np.testing.assert_allclose(got, np.where(sign != 0, sign * TS, K * z + C * yd))
