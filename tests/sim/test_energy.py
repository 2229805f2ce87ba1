"""Energy balance on every shaft element: work in − Δ(kinetic + stored) = dissipated.

``work_in`` and ``dissipated_<shaft>`` are integrated by the kernel as extra states; the
kinetic energy is recomputed here from the speeds (½·ΣI·ω²) and the stored energy from the
twist, slip and ratchet memory with the independent potentials of ``reference_models`` (the
kernel's ``energy_<shaft>`` column is checked against them too).

Tolerances, relative to the energy scale E = final dissipated + peak stored energy:

* 2e-8 where the torque is continuous inside every RK4 step (physical contacts, whose torque
  is continuous; sprag, ratchet and slip clutch, whose discrete state is held fixed during a
  step and updated between steps, so each step integrates a smooth ODE): the residual is the
  RK4 truncation error plus rounding, measured ≤ 2e-9;
* 3e-4 for the paper's literal forms, whose torque jumps (by k·γ0 or c·ẏ) between the stages
  of the step that straddles a switch, which costs ≈ ΔT·h·|ẏ| per switch: measured ≤ 3e-5.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import reference_models as rm  # noqa: E402
from test_vs_solve_ivp import CASES, Case  # noqa: E402

from sim.driveline import two_inertia  # noqa: E402
from sim.elements import Backlash, HookesJoint  # noqa: E402
from sim.excitation import Constant, Harmonic  # noqa: E402
from sim.model import compile_model  # noqa: E402
from sim.simulate import simulate, static_state  # noqa: E402

I1, I2, K, C = 13.63, 34.07, 4098.0, 40.0
DT = 1e-5
DURATION = 2.0
TOL_SMOOTH = 2e-8
TOL_JUMP = 3e-4

LINEAR = Case("linear", (), "physical", rm.Smooth(K, C), 200.0, 300.0, 3.0, False)
ENERGY_CASES = [LINEAR, *CASES]


def run(case: Case, dt: float = DT, duration: float = DURATION, rate: float = 1000.0):
    d = two_inertia(I1, I2, K, C, elements=case.elements, form=case.form)
    exc = [Constant(case.t0), Harmonic(case.t0, case.amp, case.freq)]
    return simulate(d, exc, duration, rate=rate, dt=dt).frame


def kinetic(fr) -> np.ndarray:
    return 0.5 * I1 * fr["speed_tractor"].to_numpy() ** 2 + 0.5 * I2 * fr[
        "speed_machine"].to_numpy() ** 2


def stored(case: Case, fr, law: rm.Law | None = None) -> np.ndarray:
    law = case.law if law is None else law
    z = fr["slip_pto"] if isinstance(law, rm.SlipLaw) else fr["offset_pto"]
    return np.array([law.potential(y, zz) for y, zz in zip(fr["twist_pto"], z, strict=True)])


def residual(fr, ke: np.ndarray, v: np.ndarray) -> np.ndarray:
    return (fr["work_in"].to_numpy() - (ke - ke[0]) - (v - v[0])
            - fr["dissipated_pto"].to_numpy())


@pytest.fixture(scope="module")
def frames():
    return {c.name: run(c) for c in ENERGY_CASES}


@pytest.mark.parametrize("case", ENERGY_CASES, ids=lambda c: c.name)
def test_energy_balance(case, frames):
    fr = frames[case.name]
    v = stored(case, fr)
    ed = fr["dissipated_pto"].to_numpy()
    scale = ed[-1] + v.max()
    assert scale > 1.0
    res = residual(fr, kinetic(fr), v)
    tol = TOL_JUMP if case.form == "paper" and isinstance(
        case.law, rm.BacklashLaw | rm.OneSidedLaw | rm.SlipLaw) else TOL_SMOOTH
    assert np.max(np.abs(res)) <= tol * scale, (np.max(np.abs(res)) / scale, tol)
    # the kernel's stored-energy column is the same potential
    assert np.max(np.abs(fr["energy_pto"].to_numpy() - v)) <= 1e-9 * scale
    # dissipation is never negative and never decreases
    assert ed[0] == 0.0
    assert np.all(ed >= 0.0)
    assert np.min(np.diff(ed)) >= -1e-12 * scale
    # and the power really flows: the work done swings by more than the dissipation
    assert np.ptp(fr["work_in"]) > 0.1 * ed[-1]


def test_linear_dissipation_is_damper_work(frames):
    """For the linear shaft E_d = ∫ c·ẏ² dt; trapezoid on a 10 kHz grid has an error
    ≈ Δt²/12·∫|f''| ≈ 1e-6 of E_d (f = c·ẏ² at 2·3 Hz); tolerance 1e-5."""
    fr = run(LINEAR, rate=10000.0)
    yd = fr["speed_tractor"].to_numpy() - fr["speed_machine"].to_numpy()
    t = fr["time"].to_numpy()
    ed = C * np.concatenate([[0.0], np.cumsum(0.5 * (yd[1:] ** 2 + yd[:-1] ** 2)
                                              * np.diff(t))])
    got = fr["dissipated_pto"].to_numpy()
    assert got[-1] > 5.0
    assert np.max(np.abs(got - ed)) < 1e-5 * got[-1]


def test_balance_detects_a_wrong_stored_energy(frames):
    """Negative control: charging the physical backlash with the paper's potential
    ½k(y² − γ0²) instead of ½k(|y| − γ0)² breaks the balance by far more than the
    tolerance, so the check above does test the stored energy."""
    case = next(c for c in CASES if c.name == "backlash-physical")
    fr = frames[case.name]
    wrong = rm.BacklashLaw(K, C, case.elements[0].gap, paper=True)
    v = stored(case, fr, wrong)
    res = residual(fr, kinetic(fr), v)
    assert np.max(np.abs(res)) > 1e3 * TOL_SMOOTH * fr["dissipated_pto"].iloc[-1]
    assert isinstance(case.elements[0], Backlash)


def test_energy_balance_hooke():
    """Lossless joint: the balance closes with the two shaft springs' energy, and the
    kernel's stored energy and dissipation equal the reference's (eqs. 31-33)."""
    delta, speed, t0, duration = math.radians(20.0), 10.5, 200.0, 1.5
    d = two_inertia(I1, I2, K, C, hooke=HookesJoint(delta), speed=speed)
    exc = [Constant(t0), Harmonic(t0, 100.0, 2.0)]
    fr = simulate(d, exc, duration, rate=5000.0, dt=2e-5).frame
    v = fr["energy_pto"].to_numpy()
    ed = fr["dissipated_pto"].to_numpy()
    res = residual(fr, kinetic(fr), v)
    scale = ed[-1] + v.max()
    assert np.max(np.abs(res)) <= TOL_SMOOTH * scale
    assert np.all(np.diff(ed) >= -1e-12 * scale)
    # the same energies from the independent reference solution
    x = static_state(d, exc, compile_model(d)).x
    ref = rm.HookeTwoInertia(I1, I2, 2 * K, 2 * C, 2 * K, 2 * C, math.cos(delta),
                             lambda t: t0, lambda t: t0 + 100.0 * math.cos(4 * math.pi * t))
    sol = ref.solve([x[0], x[2], x[1], x[3], x[5]], duration)
    t = fr["time"].to_numpy()
    th1, w1, th2, w2, nd = sol.sol(t)
    th12 = rm.joint_output(nd, ref.r)
    v_ref = 0.5 * ref.k1 * (th1 - nd) ** 2 + 0.5 * ref.k2 * (th12 - th2) ** 2
    assert np.max(np.abs(v - v_ref)) < 1e-6 * np.ptp(v_ref)
    ndd = np.array([ref.torques(sol.sol(tt))[3] for tt in t])
    q = rm.joint_ratio(nd, ref.r)
    p = ref.c1 * (w1 - ndd) ** 2 + ref.c2 * (q * ndd - w2) ** 2
    ed_ref = np.concatenate([[0.0], np.cumsum(0.5 * (p[1:] + p[:-1]) * np.diff(t))])
    assert np.max(np.abs(ed - ed_ref)) < 1e-4 * ed[-1]
