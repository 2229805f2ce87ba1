"""The drift spline's Jacobian columns for a sprag (``characteristic._spline_design``) are
the derivative of the residual with respect to the spline coefficients: a sprag
re-engages where the overrunning stopped, so a twist correction s(t) reaches its law as
s(t) − s(t_anchor). Checked against central differences of the residual itself."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ident.characteristic import _memory_anchor, _Problem, _spline_design
from ident.drift import DriftSpline
from ident.twist import reconstruct_twist


def _record():
    t = np.arange(0.0, 20.0, 1e-3)
    # the machine runs ahead a little more every cycle (as a sprag record does): each overrun
    # reaches a new low, so the engagement angle moves at every one (no ties between minima)
    y = (0.02 * np.sin(2 * np.pi * 0.7 * t) + 0.004 * np.sin(2 * np.pi * 3.1 * t) - 0.006
         - 0.0005 * t)
    om = 50.0
    table = pd.DataFrame({"time": t, "torque": 4000.0 * np.maximum(y, 0.0),
                          "angle_in": om * t + y, "angle_out": om * t})
    return reconstruct_twist(table, source="angles")


def _plain_anchor(mem: np.ndarray, seg: np.ndarray) -> np.ndarray:
    out = np.empty(mem.size, dtype=np.int64)
    last, prev = -1, 0.0
    for i in range(mem.size):
        if i == 0 or seg[i] != seg[i - 1]:
            last, prev = -1, 0.0
        if mem[i] != prev:
            last = i
        prev = mem[i]
        out[i] = last
    return out


def test_anchor_against_a_plain_loop():
    rng = np.random.default_rng(3)
    mem = np.repeat(rng.normal(size=40), rng.integers(1, 30, 40))
    mem[:5] = 0.0
    seg = np.repeat([0, 1, 2], [mem.size // 3, mem.size // 3, mem.size - 2 * (mem.size // 3)])

    class P:  # the attributes _memory_anchor reads
        memory, pitch = True, 0.0

    P.mem, P.seg = mem, seg
    np.testing.assert_array_equal(_memory_anchor(P), _plain_anchor(mem, seg))  # type: ignore[arg-type]


def test_sprag_spline_columns_are_the_residuals_derivative():
    rec = _record()
    prob = _Problem("overrun", rec, 1.0, None, pitch=0.0)
    v = {"k": 4000.0, "c": 30.0, "twist_offset": 0.0, "twist_drift": 0.0, "twist_scale": 0.0}
    spl = DriftSpline(rec.time, rec.segment, 2.0)
    prob.residual(v)
    anchor = _memory_anchor(prob)
    assert anchor is not None and (anchor >= 0).mean() > 0.9  # the sprag moves, often
    design, (gy, gd) = _spline_design(prob, spl, v)
    naive = spl.design(gy, gd)  # the columns without the memory's move
    y0, ys, yd = prob.y0, prob.ys, prob.yd
    h = 1e-7
    worst_new, worst_naive = 0.0, 0.0
    for j in (2, 4, 5, 7):
        b = spl.basis[:, j].toarray().ravel()
        bd = spl.rate_basis[:, j].toarray().ravel()
        r = []
        for sgn in (1.0, -1.0):
            prob.y0, prob.ys, prob.yd = y0 + sgn * h * b, ys + sgn * h * b, yd + sgn * h * bd
            r.append(prob.residual(v))
        prob.y0, prob.ys, prob.yd = y0, ys, yd
        num = -(r[0] - r[1]) / (2 * h)  # ∂T̂/∂a (the residual is T − T̂)
        scale = float(np.max(np.abs(num)))
        assert scale > 0
        # away from the few samples where the law switches inside ±h
        ok = np.abs(num - design[:, j].toarray().ravel()) <= 1e-3 * scale
        assert ok.mean() > 0.999, (j, ok.mean())
        worst_new = max(worst_new, float(np.median(np.abs(num - design[:, j].toarray().ravel()))))
        worst_naive = max(worst_naive,
                          float(np.max(np.abs(num - naive[:, j].toarray().ravel())) / scale))
    assert worst_new < 1e-6 * 4000
    assert worst_naive > 0.5  # without the anchor the columns are wrong (this test can fail)
