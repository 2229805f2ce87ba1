"""The paper's qualitative findings (MODEL.md section 7), asserted as numbers from the sweeps.

Figures 5, 8 and 13 of Crolla (1978) are recomputed by :mod:`sim.paper`; the linear curve is
checked against the analytic response, and each non-linear effect the paper describes is
turned into an inequality with a margin well above the sweep's resolution (60 log-spaced
frequencies from 0.5 to 10 Hz: neighbouring points are 5 % apart).
"""

from __future__ import annotations

import numpy as np
import pytest

from sim import paper
from sim.frequency import linear_response
from sim.modal import modal_analysis

F = np.geomspace(0.5, 10.0, 60)


def _peak(df, column="twist_rate_amp"):  # type: ignore[no-untyped-def]
    i = int(np.argmax(df[column].to_numpy()))
    return float(df.frequency_hz.iloc[i]), float(df[column].iloc[i])


@pytest.fixture(scope="module")
def fig5():  # type: ignore[no-untyped-def]
    return paper.fig5(F)


@pytest.fixture(scope="module")
def fig8():  # type: ignore[no-untyped-def]
    return paper.fig8(F)


def test_linear_curve_equals_analytic_response(fig5) -> None:  # type: ignore[no-untyped-def]
    # the stepped sine settles for six time constants (e^-6 = 0.25 % residual transient),
    # so the steady amplitudes agree with the closed form to better than 1 %
    lin = fig5["linear"]
    h = linear_response(paper.table1(), F)
    ref = paper.FIG5_AMPLITUDE * np.abs(h.twist) * 2 * np.pi * F
    np.testing.assert_allclose(lin.twist_rate_amp, ref, rtol=1e-2)
    fp, _ = _peak(lin)
    assert fp == pytest.approx(3.27, abs=0.1)  # Table 1 f_n within one frequency step


def test_overrun_lower_mean_torque_lowers_resonance(fig5) -> None:  # type: ignore[no-untyped-def]
    # Fig. 5: "lower mean torque -> lower apparent resonance frequency (it can be halved)"
    f_lin, _ = _peak(fig5["linear"])
    f_hi, _ = _peak(fig5["overrun, T0 = 300 N·m"])
    f_lo, _ = _peak(fig5["overrun, T0 = 100 N·m"])
    assert f_lo < 0.7 * f_lin
    assert f_lo < f_hi <= f_lin * 1.01


def test_overrun_one_steep_flank(fig5) -> None:  # type: ignore[no-untyped-def]
    # Fig. 5: one steep side where the response jumps from linear to non-linear operation:
    # the largest rise between neighbouring frequencies is several times the linear one
    lo = fig5["overrun, T0 = 100 N·m"].twist_rate_amp.to_numpy()
    lin = fig5["linear"].twist_rate_amp.to_numpy()
    rise = np.max(np.abs(np.diff(np.log(lo))))
    rise_lin = np.max(np.abs(np.diff(np.log(lin))))
    assert rise > 3 * rise_lin


def test_freeplay_raises_speed_variation(fig5) -> None:  # type: ignore[no-untyped-def]
    # Fig. 5: 0.05 rad of free play + overrun: "overall amplitudes of speed variation are
    # increased but the shape of the curve remains similar"
    _, a_ov = _peak(fig5["overrun, T0 = 300 N·m"])
    _, a_fp = _peak(fig5["free play 0.05 rad + overrun, T0 = 300 N·m"])
    assert a_fp > 1.05 * a_ov


def test_backlash_shifts_frequency_and_raises_variation(fig8) -> None:  # type: ignore[no-untyped-def]
    # Fig. 8: backlash alters the natural frequency and raises the speed variation
    # substantially
    lin = fig8[f"linear, ν = {paper.FIG8_DAMPING}"]
    bl = fig8[f"backlash γ0 = {paper.FIG8_BACKLASH} rad"]
    f_lin, a_lin = _peak(lin)
    f_bl, a_bl = _peak(bl[bl.direction == "up"])
    assert f_bl < 0.85 * f_lin
    assert a_bl > 1.5 * a_lin


def test_front_rear_has_two_resonances() -> None:
    # Fig. 13: two natural frequencies to be avoided; the sweep shows a torque peak near each
    d = paper.front_rear()
    fn = modal_analysis(d).natural_frequencies
    assert fn.size == 2
    f = np.geomspace(0.5, 15.0, 80)
    df = paper.fig13(f, d)["front and rear machines"]
    tq = df.torque_amp_front.to_numpy()
    peaks = [i for i in range(1, tq.size - 1) if tq[i] > tq[i - 1] and tq[i] > tq[i + 1]]
    assert len(peaks) == 2
    np.testing.assert_allclose(f[peaks], fn, rtol=0.06)  # within about one sweep step
