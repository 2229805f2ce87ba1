"""The linear two-inertia model (Fig. 1, Table 1 at 540 rev/min) against its analytic solution.

Eq. 14: φ'' + (c/I)·φ' + (k/I)·φ = (T/I2)·cos Ωt for the twist φ = y − β about the static
twist β = T0/k, with 1/I = 1/I1 + 1/I2.  The simulator is a fixed-step RK4; on this smooth
problem its global error is O((ω·h)^4), about 1e-8 of the amplitude at the default step
(|λ|·h = 0.03), so the comparisons below use 1e-6 of the amplitude: two orders above the
integration error, far below the effect of any wrong coefficient (a 1 % error in k, c or an
inertia moves the resonant response by ≥ 1e-2).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.driveline import two_inertia
from sim.excitation import Constant, Harmonic
from sim.model import compile_model
from sim.simulate import State, simulate, static_state

I1, I2, K, C = 13.63, 34.07, 4098.0, 40.0
I = I1 * I2 / (I1 + I2)
WN = math.sqrt(K / I)
NU = C / (2.0 * math.sqrt(K * I))
T0 = 300.0
BETA = T0 / K
W540 = 540.0 * 2.0 * math.pi / 60.0


def test_table1_modal_values():
    """MODEL.md section 7: f_n = 3.27 Hz, ν = 0.100 (opentorsion: ω_n = 20.52 rad/s)."""
    assert WN == pytest.approx(20.52, abs=0.005)
    assert WN / (2 * math.pi) == pytest.approx(3.27, abs=0.005)
    assert NU == pytest.approx(0.1001, abs=5e-5)


def steady(amp: float, freq: float, t: np.ndarray, w0: float = W540):
    """Analytic steady state: twist, twist rate, tractor and machine speeds."""
    om = 2.0 * math.pi * freq
    a = (amp / I2) / math.hypot(WN**2 - om**2, C / I * om)
    psi = math.atan2(C / I * om, WN**2 - om**2)
    y = BETA + a * np.cos(om * t - psi)
    yd = -a * om * np.sin(om * t - psi)
    # total momentum: (I1 + I2)·ω_cm' = T1 − T2 = −T·cos Ωt
    wcm = w0 - amp / ((I1 + I2) * om) * np.sin(om * t)
    w1 = wcm + I2 / (I1 + I2) * yd
    w2 = wcm - I1 / (I1 + I2) * yd
    return y, yd, w1, w2, a, psi


def start_state(d, exc, y0: float, yd0: float, w0: float) -> State:
    """Kernel state (layout in sim.kernel) with given twist, twist rate and mean speed."""
    st = static_state(d, exc, compile_model(d))
    x = st.x.copy()
    x[0], x[1] = 0.0, -y0
    x[2] = w0 + I2 / (I1 + I2) * yd0
    x[3] = w0 - I1 / (I1 + I2) * yd0
    return State(x=x, offset=st.offset.copy(), mode=st.mode.copy())


@pytest.mark.parametrize("freq", [0.7, 2.5, WN / (2 * math.pi), 4.2, 9.0])
def test_steady_state_amplitude_and_phase(freq):
    """Started on the analytic steady state, the simulation stays on it (2 s)."""
    amp = 400.0
    d = two_inertia(I1, I2, K, C)
    exc = [Constant(T0), Harmonic(T0, amp, freq)]
    y0, yd0, *_ = steady(amp, freq, np.array([0.0]))
    res = simulate(d, exc, 2.0, rate=500.0, initial=start_state(d, exc, y0[0], yd0[0], W540))
    fr = res.frame
    t = fr["time"].to_numpy()
    y, yd, w1, w2, a, _psi = steady(amp, freq, t)
    tol = 1e-6 * a
    assert np.max(np.abs(fr["twist_pto"] - y)) < tol
    assert np.max(np.abs(fr["speed_tractor"] - w1)) < tol * 2 * math.pi * freq
    assert np.max(np.abs(fr["speed_machine"] - w2)) < tol * 2 * math.pi * freq
    torque = K * y + C * yd
    assert np.max(np.abs(fr["torque_pto"] - torque)) < tol * math.hypot(K, C * 2 * math.pi * freq)
    assert np.max(np.abs(fr["torque"] - fr["torque_pto"])) == 0.0


def test_transient_decays_to_the_analytic_steady_state():
    """From the static state the response converges to amplitude and phase of eq. 14.

    After 8 s the free transient has decayed by e^(−ν·ω_n·6) ≈ 5e-6 at the start of the fit
    window; fitted amplitude and phase are compared to 1e-4 (relative, rad)."""
    amp, freq = 300.0, 3.0
    d = two_inertia(I1, I2, K, C)
    res = simulate(d, [Constant(T0), Harmonic(T0, amp, freq)], 8.0, rate=500.0)
    fr = res.frame[res.frame["time"] >= 6.0]
    t = fr["time"].to_numpy()
    om = 2 * math.pi * freq
    basis = np.column_stack([np.ones_like(t), np.cos(om * t), np.sin(om * t)])
    coef, *_ = np.linalg.lstsq(basis, fr["twist_pto"].to_numpy(), rcond=None)
    mean, ca, sa = coef
    a_fit, psi_fit = math.hypot(ca, sa), math.atan2(sa, ca)
    *_, a, psi = steady(amp, freq, t)
    assert mean == pytest.approx(BETA, rel=1e-5)
    assert a_fit == pytest.approx(a, rel=1e-4)
    assert psi_fit == pytest.approx(psi, abs=1e-4)
    # the same phase from the non-dimensional form: tan ψ = 2νq / (1 − q²), q = Ω/ω_n
    q = om / WN
    assert psi_fit == pytest.approx(math.atan2(2 * NU * q, 1 - q * q), abs=1e-4)
    assert math.degrees(psi_fit) == pytest.approx(49.7, abs=0.1)


def test_free_decay_closed_form():
    """Twisted by φ0 and released: φ = φ0·e^(−νω_n t)(cos ω_d t + ν/√(1−ν²)·sin ω_d t)."""
    phi0 = 0.02
    d = two_inertia(I1, I2, K, C)
    exc = [Constant(T0), Constant(T0, role="load")]
    res = simulate(d, exc, 2.0, rate=2000.0, initial=start_state(d, exc, BETA + phi0, 0.0, W540))
    fr = res.frame
    t = fr["time"].to_numpy()
    wd = WN * math.sqrt(1.0 - NU**2)
    phi = phi0 * np.exp(-NU * WN * t) * (np.cos(wd * t) + NU / math.sqrt(1 - NU**2)
                                          * np.sin(wd * t))
    sim_phi = fr["twist_pto"].to_numpy() - BETA
    assert np.max(np.abs(sim_phi - phi)) < 1e-6 * phi0
    # the damped frequency and the damping ratio read off the simulation itself
    up = np.nonzero((sim_phi[:-1] < 0) & (sim_phi[1:] >= 0))[0]
    tz = t[up] - sim_phi[up] * (t[up + 1] - t[up]) / (sim_phi[up + 1] - sim_phi[up])
    period = np.mean(np.diff(tz))
    assert 2 * math.pi / period == pytest.approx(wd, rel=1e-4)
    assert wd == pytest.approx(20.42, abs=0.01)  # ω_n·√(1 − 0.1²)
    peaks = [np.argmax(sim_phi[(t >= a) & (t < b)]) + np.searchsorted(t, a)
             for a, b in zip(tz[:-1], tz[1:], strict=True)]
    delta = np.mean(np.diff(np.log(sim_phi[peaks]))) * -1.0
    nu_measured = delta / math.sqrt(4 * math.pi**2 + delta**2)
    assert nu_measured == pytest.approx(0.1001, abs=5e-4)
    # no net torque: the mean speed stays, momentum is conserved
    mom = I1 * fr["speed_tractor"] + I2 * fr["speed_machine"]
    assert np.max(np.abs(mom - (I1 + I2) * W540)) < 1e-9 * (I1 + I2) * W540


def test_response_independent_of_mean_speed():
    """Eq. 14 does not contain ω0: twist and speed deviations are the same at 540 and
    1000 rev/min (to rounding of the larger angles)."""
    exc = [Constant(T0), Harmonic(T0, 300.0, 3.0)]
    frames = []
    for rpm in (540.0, 1000.0, 0.0):
        d = two_inertia(I1, I2, K, C, speed=rpm * 2 * math.pi / 60)
        frames.append((rpm * 2 * math.pi / 60, simulate(d, exc, 2.0, rate=500.0).frame))
    w_ref, ref = frames[0]
    for w0, fr in frames[1:]:
        assert np.max(np.abs(fr["twist_pto"] - ref["twist_pto"])) < 1e-10
        for col in ("speed_tractor", "speed_machine"):
            dev = (fr[col] - w0) - (ref[col] - w_ref)
            assert np.max(np.abs(dev)) < 1e-9
        assert np.max(np.abs(fr["torque_pto"] - ref["torque_pto"])) < 1e-6


def test_wrong_stiffness_is_detected():
    """The tolerance above is tight enough to see a 1 % stiffness error at resonance."""
    amp, freq = 400.0, WN / (2 * math.pi)
    d = two_inertia(I1, I2, K * 1.01, C)
    exc = [Constant(T0), Harmonic(T0, amp, freq)]
    y0, yd0, *_ = steady(amp, freq, np.array([0.0]))
    fr = simulate(d, exc, 2.0, rate=500.0,
                  initial=start_state(d, exc, y0[0], yd0[0], W540)).frame
    y, *_rest, a, _psi = steady(amp, freq, fr["time"].to_numpy())
    assert np.max(np.abs(fr["twist_pto"] - y)) > 1e-3 * a
