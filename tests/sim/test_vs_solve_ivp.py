"""Every non-linear shaft element against an independent ``solve_ivp`` reference (issue 2).

The reference (``reference_models.py``) re-derives each torque law from MODEL.md section 3 and
integrates the two-inertia model (eqs. 1-2, Table 1 values) with DOP853 at rtol 1e-10,
stopping at every switching point (contact, separation, slip start, stick, ratchet tooth).
The simulator is a fixed-step RK4 (dt = 1e-5 s here) whose discrete element states are
updated after each step, so a switching point is resolved only to within one step.

Tolerances (relative to the range of the reference signal over the run):

* laws whose torque is continuous across switching (the physical forms: ElastoBacklash
  contact, sprag, ratchet, slip without breakaway, hardening): the kernel's error per switch
  is of second order in h (a kink in the force) and the measured error is below 2e-7 of the
  range; the tolerance is 5e-6, an order of magnitude above the measurement, four orders
  below what a wrong law (an offset gap, a sign, a missing min()) produces (≥ 1e-2);
* laws with a torque jump (the paper's literal forms, a breakaway torque above the slip
  torque): the switch time is uncertain by up to h, which costs ΔT·h/I in speed per switch;
  measured up to 7e-5 of the range, tolerance 1e-3.  The torque itself is compared only
  away (> 0.2 ms) from the reference's switching instants there, since at a jump a sample a
  step either side differs by the whole jump.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import reference_models as rm  # noqa: E402

from sim import simulate as simulate_module  # noqa: E402
from sim.driveline import two_inertia  # noqa: E402
from sim.elements import Backlash, FreePlay, Hardening, Overrun, SlipClutch  # noqa: E402
from sim.excitation import Constant, Harmonic  # noqa: E402
from sim.simulate import simulate  # noqa: E402

# Table 1 (540 rev/min), referred to the p.t.o. shaft
I1, I2, K, C = 13.63, 34.07, 4098.0, 40.0
GAP = 0.05
DT = 1e-5
DURATION = 3.0
RATE = 1000.0
TOL_CONTINUOUS = 5e-6
TOL_JUMP = 1e-3


@dataclass(frozen=True)
class Case:
    name: str
    elements: tuple
    form: str
    law: rm.Law
    t0: float  # mean torque T0 (engine drive = mean machine load), N·m
    amp: float  # load fluctuation T, N·m
    freq: float  # Hz
    jump: bool  # the law has torque discontinuities


def _slip(ts, tb=None, k1=0.0, paper=False):
    return rm.SlipLaw(K, C, ts, tb, k1=k1, paper=paper)


CASES = [
    Case("backlash-physical", (Backlash(GAP),), "physical", rm.BacklashLaw(K, C, GAP),
         50.0, 400.0, 3.0, False),
    # paper backlash jumps by k·γ0 = 205 N·m at contact; T0 > k·γ0 and a load that stays
    # positive keep the motion off a sliding mode at the jump
    Case("backlash-paper", (Backlash(GAP),), "paper", rm.BacklashLaw(K, C, GAP, paper=True),
         300.0, 280.0, 3.0, True),
    Case("freeplay-overrun-physical", (FreePlay(GAP), Overrun()), "physical",
         rm.OneSidedLaw(K, C, GAP, math.inf), 200.0, 300.0, 3.0, False),
    Case("freeplay-sprag-physical", (FreePlay(GAP), Overrun(0.0)), "physical",
         rm.OneSidedLaw(K, C, GAP, 0.0), 200.0, 300.0, 3.0, False),
    Case("freeplay-overrun-paper", (FreePlay(GAP), Overrun()), "paper",
         rm.OneSidedLaw(K, C, GAP, math.inf, paper=True), 300.0, 300.0, 3.0, True),
    Case("overrun-inf-physical", (Overrun(),), "physical", rm.OneSidedLaw(K, C, 0.0, math.inf),
         200.0, 300.0, 3.0, False),
    Case("overrun-inf-paper", (Overrun(),), "paper",
         rm.OneSidedLaw(K, C, 0.0, math.inf, paper=True), 200.0, 300.0, 3.0, True),
    Case("overrun-sprag", (Overrun(0.0),), "physical", rm.OneSidedLaw(K, C, 0.0, 0.0),
         200.0, 300.0, 3.0, False),
    Case("overrun-ratchet", (Overrun(0.02),), "physical", rm.OneSidedLaw(K, C, 0.0, 0.02),
         200.0, 300.0, 3.0, False),
    Case("slip-physical", (SlipClutch(350.0),), "physical", _slip(350.0),
         200.0, 300.0, 3.0, False),
    Case("slip-both-ways", (SlipClutch(250.0),), "physical", _slip(250.0),
         20.0, 400.0, 3.0, False),
    Case("slip-breakaway", (SlipClutch(350.0, 450.0),), "physical", _slip(350.0, 450.0),
         200.0, 300.0, 3.0, True),
    Case("slip-paper", (SlipClutch(350.0),), "paper", _slip(350.0, paper=True),
         200.0, 300.0, 3.0, True),
    Case("hardening-physical", (Hardening(2e5),), "physical", rm.Smooth(K, C, 2e5),
         200.0, 300.0, 3.0, False),
    Case("hardening-paper", (Hardening(2e5),), "paper", rm.Smooth(K, C, 2e5, paper=True),
         200.0, 300.0, 3.0, False),
    Case("slip-hardening", (SlipClutch(350.0), Hardening(2e5)), "physical",
         _slip(350.0, k1=2e5), 200.0, 300.0, 3.0, False),
]



def run_pair(case: Case, dt: float = DT, duration: float = DURATION, chain: bool = False):
    """Kernel frame and reference channels on the same grid from the same initial state.

    ``chain=True`` forces the general chain kernel instead of the specialised two-inertia
    one that :func:`sim.simulate.simulate` picks for this driveline.
    """
    d = two_inertia(I1, I2, K, C, elements=case.elements, form=case.form)
    w = 2.0 * math.pi * case.freq
    exc = [Constant(case.t0), Harmonic(case.t0, case.amp, case.freq)]
    if chain:
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(simulate_module, "use_two_inertia_kernel", lambda cm, enc: False)
            res = simulate(d, exc, duration, rate=RATE, dt=dt)
    else:
        res = simulate(d, exc, duration, rate=RATE, dt=dt)
    fr = res.frame
    row = fr.iloc[0]
    z0 = row["slip_pto"] if isinstance(case.law, rm.SlipLaw) else row["offset_pto"]
    x0 = [row["twist_pto"], row["speed_tractor"] - row["speed_machine"],
          row["angle_machine"], row["speed_machine"], z0]
    key = (case.name, dt, duration)
    if key not in _REFERENCES:
        model = rm.TwoInertia(I1, I2, case.law, lambda t: case.t0,
                              lambda t: case.t0 + case.amp * math.cos(w * t))
        sol = model.solve(x0, duration)
        _REFERENCES[key] = (sol, sol.frame(fr["time"].to_numpy()))
    sol, ref = _REFERENCES[key]
    return fr, ref, sol


_REFERENCES: dict = {}


@pytest.fixture(scope="module")
def pairs():
    return {}


def _get(pairs, case, chain=False):
    if (case.name, chain) not in pairs:
        pairs[(case.name, chain)] = run_pair(case, chain=chain)
    return pairs[(case.name, chain)]


def _rel_err(a: np.ndarray, b: np.ndarray, mask: np.ndarray | None = None) -> float:
    scale = float(np.ptp(b))
    assert scale > 0
    d = np.abs(a - b)
    if mask is not None:
        d = d[mask]
    return float(d.max()) / scale


@pytest.mark.parametrize("kernel", ["two-inertia", "chain"])
@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_states_and_torque_match_reference(case, kernel, pairs):
    fr, ref, sol = _get(pairs, case, chain=kernel == "chain")
    tol = TOL_JUMP if case.jump else TOL_CONTINUOUS
    errs = {
        "twist": _rel_err(fr["twist_pto"].to_numpy(), ref["twist"]),
        "speed_tractor": _rel_err(fr["speed_tractor"].to_numpy(), ref["speed_tractor"]),
        "speed_machine": _rel_err(fr["speed_machine"].to_numpy(), ref["speed_machine"]),
    }
    mask = None
    if case.jump:
        ts = np.array([s[0] for s in sol.switches])
        t = ref["time"]
        near = np.zeros(t.size, dtype=bool)
        for tsw in ts:
            near |= np.abs(t - tsw) < 2e-4
        mask = ~near
        assert mask.mean() > 0.9
    errs["torque"] = _rel_err(fr["torque_pto"].to_numpy(), ref["torque"], mask)
    bad = {k: v for k, v in errs.items() if not v <= tol}
    assert not bad, f"{case.name}: relative errors {errs} (tolerance {tol})"
    if not isinstance(case.law, rm.Smooth):
        # the run must really exercise the non-linearity: several switching points
        assert len(sol.switches) >= 4, sol.switches


@pytest.mark.parametrize("case", [c for c in CASES if not c.form == "paper"
                                  and isinstance(c.law, rm.OneSidedLaw | rm.SlipLaw)],
                         ids=lambda c: c.name)
def test_internal_state_matches_reference(case, pairs):
    """Ratchet memory (``offset_``) or accumulated slip (``slip_``) follow the reference."""
    fr, ref, sol = _get(pairs, case)
    col = "slip_pto" if isinstance(case.law, rm.SlipLaw) else "offset_pto"
    k = fr[col].to_numpy()
    z = ref["z"]
    if isinstance(case.law, rm.OneSidedLaw) and case.law.pitch == math.inf:
        assert np.all(k == 0.0) and np.all(z == 0.0)
        return
    # the memory really moves (a ratchet passes teeth, a sprag overruns, a clutch slips)
    assert np.ptp(z) > 0.01
    # the state is an angle integrated through the switching points: same O(h) argument
    tol = TOL_JUMP if case.jump else TOL_CONTINUOUS
    assert np.max(np.abs(k - z)) <= tol * np.ptp(z) + 1e-12, np.max(np.abs(k - z))
    if isinstance(case.law, rm.OneSidedLaw) and case.law.ratchet:
        # whole teeth only
        teeth = k / case.law.pitch
        assert np.allclose(teeth, np.round(teeth), atol=1e-9)
        assert len(np.unique(np.round(teeth))) >= 3


def test_modes_visited():
    """The chosen loads drive every element through all its regions (the comparison above
    would be weak if, say, the backlash never reached the negative flank)."""
    expect = {
        "backlash-physical": {"free", "p-sum", "p-double", "p-zero", "n-sum", "n-double"},
        "freeplay-overrun-physical": {"free", "sum", "double", "zero"},
        "freeplay-sprag-physical": {"free", "overrun", "sum", "double"},
        "overrun-sprag": {"overrun", "sum", "double"},
        "overrun-ratchet": {"free", "sum", "double"},
        "slip-physical": {"stick", "slip+"},
        "slip-both-ways": {"stick", "slip+", "slip-"},
        "slip-breakaway": {"stick", "slip+"},
        "slip-paper": {"in", "pos"},
        "backlash-paper": {"free", "p-contact"},
    }
    by_name = {c.name: c for c in CASES}
    for name, modes in expect.items():
        _fr, ref, _sol = run_pair(by_name[name], dt=1e-4, duration=DURATION)
        seen = set(ref["mode"].tolist())
        assert modes <= seen, (name, seen)


def test_hardening_is_strongly_nonlinear(pairs):
    """k1·|y| reaches a good fraction of k, so the hardening term matters."""
    for name in ("hardening-physical", "hardening-paper"):
        case = next(c for c in CASES if c.name == name)
        fr, ref, _ = _get(pairs, case)
        assert 2e5 * np.max(np.abs(ref["twist"])) > 0.5 * K


def test_engaged_flag_matches_reference(pairs):
    case = next(c for c in CASES if c.name == "backlash-physical")
    fr, ref, _ = _get(pairs, case)
    engaged = ref["mode"] != "free"
    agree = (fr["engaged_pto"].to_numpy() > 0.5) == engaged
    assert agree.mean() > 0.995


def test_reference_is_converged_and_kernel_converges():
    """The differences are the kernel's step error, not the reference's: they shrink with
    dt, at about first order for a law with torque jumps (paper overrun, c·ẏ at contact)."""
    case = next(c for c in CASES if c.name == "overrun-inf-paper")
    dts = np.array([4e-5, 2e-5, 1e-5, 5e-6])
    errs = []
    for dt in dts:
        fr, ref, _ = run_pair(case, dt=float(dt))
        errs.append(_rel_err(fr["twist_pto"].to_numpy(), ref["twist"]))
    order = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    # the error at a jump depends on where the jump falls inside a step, hence the scatter
    # around 1; a reference error would show as a floor (order near 0)
    assert errs[-1] < errs[0] / 4.0, errs
    assert 0.6 < order < 2.5, (errs, order)
