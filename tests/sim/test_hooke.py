"""Hooke's joints (MODEL.md section 4): exact kinematics and the driveline with a joint.

Kinematics are checked against the closed forms (29)-(30), finite differences and the
composition of single joints; the simulated two-inertia driveline with a joint in the shaft
is checked against an independent solve_ivp solution of eqs. 31-33 (massless node, exact
kinematics, ``reference_models.HookeTwoInertia``) and against the power balance
T_in = q·T_out of the lossless joint.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import reference_models as rm  # noqa: E402

from sim import kernel as kn  # noqa: E402
from sim.driveline import two_inertia  # noqa: E402
from sim.elements import HookesJoint  # noqa: E402
from sim.excitation import Constant  # noqa: E402
from sim.model import compile_model  # noqa: E402
from sim.simulate import simulate, static_state  # noqa: E402

I1, I2, K, C = 13.63, 34.07, 4098.0, 40.0
DELTA = math.radians(20.0)
# avoid the points where tan θ is infinite when comparing tangents
THETA = np.linspace(-7.0, 7.0, 2001)
THETA = THETA[np.abs(np.cos(THETA)) > 1e-3]


# ------------------------------------------------------------------------------------------
# kinematics
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("deg", [5.0, 20.0, 40.0])
def test_single_joint_closed_form(deg):
    d = math.radians(deg)
    j = HookesJoint(d)
    out = np.array([j.output_angle(t) for t in THETA])
    q = np.array([j.speed_ratio(t) for t in THETA])
    # tan θ_out = cos δ · tan θ_in, and the unwrapped solution stays near θ_in
    assert np.allclose(np.tan(out), math.cos(d) * np.tan(THETA), rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(out - THETA)) < d * d / 2 + 1e-3
    assert np.allclose(out, rm.joint_output(THETA, math.cos(d)), rtol=0, atol=1e-13)
    # eq. 29
    q29 = math.cos(d) / (1.0 - math.sin(d) ** 2 * np.sin(THETA) ** 2)
    assert np.allclose(q, q29, rtol=1e-13)
    # q = dθ_out/dθ_in by central differences (error ~ h²·q''' ≈ 1e-10)
    h = 1e-5
    fd = np.array([(j.output_angle(t + h) - j.output_angle(t - h)) / (2 * h) for t in THETA])
    assert np.max(np.abs(fd - q)) < 1e-8
    # extremes cos δ at θ = 0 and 1/cos δ at θ = 90°
    assert j.speed_ratio(0.0) == pytest.approx(math.cos(d), rel=1e-14)
    assert j.speed_ratio(math.pi / 2) == pytest.approx(1 / math.cos(d), rel=1e-14)
    # one revolution in, one out: the mean of q over a revolution is 1
    th = np.linspace(0, 2 * math.pi, 4097)[:-1]
    assert np.mean([j.speed_ratio(t) for t in th]) == pytest.approx(1.0, abs=1e-12)
    assert j.output_angle(2 * math.pi) == pytest.approx(2 * math.pi, abs=1e-14)


def test_joint_fluctuation_is_twice_per_revolution():
    """q(θ) contains only even orders; the 2nd dominates (the joint forces at 2× speed)."""
    j = HookesJoint(DELTA)
    th = np.linspace(0, 2 * math.pi, 512, endpoint=False)
    spec = np.abs(np.fft.rfft([j.speed_ratio(t) for t in th])) / th.size
    assert np.max(spec[1::2]) < 1e-14
    assert spec[2] == pytest.approx(np.max(spec[1:]))
    assert spec[2] > 10 * spec[4]


@pytest.mark.parametrize(("d1", "d2"), [(20.0, 20.0), (20.0, 12.0), (8.0, 30.0)])
def test_pairs_are_compositions_of_single_joints(d1, d2):
    """In phase: the intermediate yoke meets joint 2 at 90° (tan θm = cos δ2·tan θ_out);
    90° out of phase: in the bend plane (tan θ_out = cos δ2·tan θm)."""
    a1, a2 = math.radians(d1), math.radians(d2)
    j1 = HookesJoint(a1)
    inv2 = 1.0 / math.cos(a2)
    ip = HookesJoint(a1, "in-phase", a2)
    op = HookesJoint(a1, "out-of-phase", a2)
    j2 = HookesJoint(a2)
    for t in THETA[::7]:
        m = j1.output_angle(t)
        assert ip.output_angle(t) == pytest.approx(float(rm.joint_output(m, inv2)), abs=1e-12)
        assert op.output_angle(t) == pytest.approx(j2.output_angle(m), abs=1e-12)
        # chain rule: the pair's ratio is the product of the joints' ratios
        q_ip = j1.speed_ratio(t) * float(rm.joint_ratio(m, inv2))
        q_op = j1.speed_ratio(t) * j2.speed_ratio(m)
        assert ip.speed_ratio(t) == pytest.approx(q_ip, rel=1e-12)
        assert op.speed_ratio(t) == pytest.approx(q_op, rel=1e-12)
        # eq. 30 with r = cos δ1 / cos δ2
        r = math.cos(a1) / math.cos(a2)
        assert ip.speed_ratio(t) == pytest.approx(r / (1 - (1 - r * r) * math.sin(t) ** 2),
                                                  rel=1e-12)
    if d1 == d2:
        # equal angles in phase cancel exactly
        assert ip.ratio_parameter == 1.0
        assert np.allclose([ip.speed_ratio(t) for t in THETA], 1.0, rtol=0, atol=4e-16)
        assert np.allclose([ip.output_angle(t) for t in THETA], THETA, atol=1e-15)
    # out of phase the effects add: larger fluctuation than either joint alone
    span = lambda j: np.ptp([j.speed_ratio(t) for t in THETA])  # noqa: E731
    assert span(op) > max(span(j1), span(j2))


def test_kernel_kinematics_match_reference():
    for r, phase in ((math.cos(DELTA), 0.0), (0.8, 0.3), (1.0 / 0.9, -1.0)):
        for t in THETA[::13]:
            out, q = kn.hooke_kin(r, phase, t)
            assert out == pytest.approx(float(rm.joint_output(t - phase, r)) + phase, abs=1e-12)
            assert q == pytest.approx(float(rm.joint_ratio(t - phase, r)), rel=1e-12)


# ------------------------------------------------------------------------------------------
# the driveline with a joint (eqs. 31-33)
# ------------------------------------------------------------------------------------------
SPEED = 10.5  # rad/s p.t.o.: 2× shaft speed ≈ ω_n, the Hooke's-joint resonance (Fig. 11)
T0 = 200.0
DURATION = 3.0


@pytest.fixture(scope="module")
def hooke_run():
    d = two_inertia(I1, I2, K, C, hooke=HookesJoint(DELTA), speed=SPEED)
    exc = [Constant(T0), Constant(T0, role="load")]
    res = simulate(d, exc, DURATION, rate=5000.0, dt=2e-5)
    st = static_state(d, exc, compile_model(d))
    x = st.x  # kernel layout: θ(2) ω(2) s n(ode) Ed W
    x0 = [x[0], x[2], x[1], x[3], x[5]]
    # the joint splits the shaft in two segments of 2k, 2c (series k, c)
    ref = rm.HookeTwoInertia(I1, I2, 2 * K, 2 * C, 2 * K, 2 * C, math.cos(DELTA),
                             lambda t: T0, lambda t: T0)
    sol = ref.solve(x0, DURATION)
    assert sol.success
    t = res.frame["time"].to_numpy()
    xs = sol.sol(t)
    tq = np.array([ref.torques(xs[:, i]) for i in range(t.size)])
    return res, ref, xs, tq


def test_driveline_with_joint_matches_reference(hooke_run):
    """Smooth problem: RK4 at dt = 2e-5 s is converged to ~1e-9 of the signal ranges;
    tolerance 1e-6 of the range."""
    res, _ref, xs, tq = hooke_run
    fr = res.frame
    th1, w1, th2, w2, _nd = xs
    checks = {
        "twist_pto": th1 - th2,
        "speed_tractor": w1,
        "speed_machine": w2,
        "torque_pto": tq[:, 1],  # the shaft torque reported is the output-side torque
    }
    for col, ref in checks.items():
        err = np.max(np.abs(fr[col].to_numpy() - ref)) / np.ptp(ref)
        assert err < 1e-6, (col, err)
    # the joint really acts: the machine speed fluctuates by several % at 2× shaft speed
    assert np.ptp(w2[t_after(fr, 1.0)]) > 0.05 * SPEED
    torque = fr["torque_pto"].to_numpy()[t_after(fr, 1.0)]
    spec = np.abs(np.fft.rfft(torque - torque.mean()))
    f = np.fft.rfftfreq(torque.size, 1.0 / res.rate)
    assert f[np.argmax(spec)] == pytest.approx(2 * SPEED / (2 * math.pi), abs=0.6)


def t_after(fr, t0: float) -> np.ndarray:
    return fr["time"].to_numpy() >= t0


def test_power_balance_through_joint(hooke_run):
    """T_in = q·T_out: the input torque read off the simulated tractor (T_in = T1 − I1·ω1')
    equals q(θ11)·(reported output torque).  ω1' by central differences at 5 kHz: error
    ~ Δt²/6·ω1''' ≈ 1e-6 of the torque range; tolerance 1e-4 of the range."""
    res, ref, xs, tq = hooke_run
    fr = res.frame
    w1 = fr["speed_tractor"].to_numpy()
    dt = 1.0 / res.rate
    acc = (w1[2:] - w1[:-2]) / (2 * dt)
    t_in = T0 - I1 * acc
    q = rm.joint_ratio(xs[4], ref.r)[1:-1]
    t_out = fr["torque_pto"].to_numpy()[1:-1]
    rng = np.ptp(t_out)
    assert rng > 50.0
    assert np.max(np.abs(t_in - q * t_out)) < 1e-4 * rng
    # and within the reference itself (two springs evaluated separately)
    assert np.allclose(tq[:, 0], tq[:, 2] * tq[:, 1], rtol=1e-12, atol=1e-9)
    # one revolution in, one out: the angles do not drift apart (the twist θ1 − θ2 is the
    # elastic twist plus the kinematic deviation, both bounded; it reaches ±0.16 rad here
    # at resonance, while one revolution of drift would be 2π)
    twist = fr["twist_pto"].to_numpy()
    assert np.max(np.abs(twist - T0 / K)) < 0.3
