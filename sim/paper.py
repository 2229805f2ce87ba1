"""The calculations behind Crolla (1978)'s Figs. 5, 8, 11 and 13, on the Table 1 driveline.

Each function returns the sweep tables of one figure (no plotting, no file I/O); the
example ``examples/crolla1978.py`` plots them. The load amplitudes and mean torques are not
printed in the paper; the values chosen here are stated in each docstring and in
``docs/figures.md``.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from sim.driveline import Driveline, Inertia, Segment, Shaft, two_inertia
from sim.elements import Backlash, FreePlay, HookesJoint, Overrun
from sim.frequency import speed_sweep, stepped_sine

#: Table 1 (medium-power tractor, 2.2 m twin-drum mower and conditioner).
TRACTOR_INERTIA, MOWER_INERTIA = 1.1, 11.0
TRACTOR_K, MOWER_K = 8000.0, 8400.0
TRACTOR_C, MOWER_C = 80.0, 80.0
RATIOS = {540: (3.52, 1.76), 1000: (1.9, 0.95)}


def table1(pto_rpm: int = 540, damping_ratio: float | None = None, elements: tuple = (),
           form: str = "physical", hooke: HookesJoint | None = None) -> Driveline:
    """The Table 1 driveline referred to the p.t.o. shaft (I1 = 13.63, I2 = 34.07 kg·m² at
    540 rev/min; k = 4098 N·m/rad and c = 40 N·m·s/rad from eqs. 5-6).

    Parameters
    ----------
    pto_rpm : {540, 1000}
        P.t.o. standard, selects the gear ratios of Table 1.
    damping_ratio : float, optional
        Replace the damping so that ν (eq. 17) takes this value.
    elements, form, hooke
        Non-linear elements of the shaft (see :class:`sim.driveline.Shaft`).
    """
    ne, nm = RATIOS[pto_rpm]
    i1 = TRACTOR_INERTIA * ne**2
    i2 = MOWER_INERTIA * nm**2
    k = 1.0 / (1.0 / TRACTOR_K + 1.0 / MOWER_K)
    c = 1.0 / (1.0 / TRACTOR_C + 1.0 / MOWER_C)
    if damping_ratio is not None:
        ie = i1 * i2 / (i1 + i2)
        c = damping_ratio * 2.0 * math.sqrt(k * ie)
    return two_inertia(i1, i2, k, c, elements=elements, form=form,  # type: ignore[arg-type]
                       speed=pto_rpm * math.pi / 30.0, hooke=hooke, name=f"table1-{pto_rpm}")


#: Fig. 5 settings: load amplitude T and the two mean torques T0, N·m.
FIG5_AMPLITUDE = 250.0
FIG5_MEANS = (300.0, 100.0)
FIG5_FREEPLAY = 0.05


def fig5(frequency: np.ndarray | None = None) -> dict[str, pd.DataFrame]:
    """Effect of overrun and free play on the machine speed variation (Fig. 5).

    Linear Table 1 system; with an overrun clutch at T0 = 300 and 100 N·m; with 0.05 rad of
    free play plus overrun at T0 = 300 N·m; load amplitude 250 N·m. The elements use the
    paper's literal forms (eqs. 18-23), as the figure was drawn with them: with the physical
    form, free play in series with a memory-keeping (p = ∞) clutch only shifts the
    engagement angle and leaves the response unchanged.
    """
    f = np.geomspace(0.5, 10.0, 60) if frequency is None else frequency
    amp = FIG5_AMPLITUDE
    out = {"linear": stepped_sine(table1(), f, FIG5_MEANS[0], amp, direction="up").frame}
    for t0 in FIG5_MEANS:
        d = table1(elements=(Overrun(),), form="paper")
        out[f"overrun, T0 = {t0:g} N·m"] = stepped_sine(d, f, t0, amp, direction="up").frame
    d = table1(elements=(FreePlay(FIG5_FREEPLAY), Overrun()), form="paper")
    out[f"free play {FIG5_FREEPLAY} rad + overrun, T0 = {FIG5_MEANS[0]:g} N·m"] = stepped_sine(
        d, f, FIG5_MEANS[0], amp, direction="up").frame
    return out


#: Fig. 8 settings: damping ratio ("slightly more damping"), backlash γ0, T0 and T.
FIG8_DAMPING, FIG8_BACKLASH, FIG8_MEAN, FIG8_AMPLITUDE = 0.15, 0.05, 100.0, 250.0


def fig8(frequency: np.ndarray | None = None) -> dict[str, pd.DataFrame]:
    """Effect of backlash on the machine speed variation (Fig. 8): ν = 0.15, γ0 = 0.05 rad,
    T0 = 100 N·m, T = 250 N·m, the physical (Modelica ElastoBacklash) contact law.

    The paper's literal law (eq. 27, a torque jump of k·γ0 at contact) makes a driveline
    whose mean torque is below k·γ0 chatter at the jump instead of resonating.
    """
    f = np.geomspace(0.5, 10.0, 60) if frequency is None else frequency
    lin = table1(damping_ratio=FIG8_DAMPING)
    bl = table1(damping_ratio=FIG8_DAMPING, elements=(Backlash(FIG8_BACKLASH),))
    return {
        f"linear, ν = {FIG8_DAMPING}": stepped_sine(lin, f, FIG8_MEAN, FIG8_AMPLITUDE,
                                                    direction="up").frame,
        f"backlash γ0 = {FIG8_BACKLASH} rad": stepped_sine(bl, f, FIG8_MEAN, FIG8_AMPLITUDE,
                                                         direction="both").frame,
    }


#: Fig. 11 settings: joint angle, damping ratio, mean torque.
FIG11_ANGLE_DEG, FIG11_DAMPING, FIG11_MEAN = 20.0, 0.25, 500.0


def fig11(speeds_rpm: np.ndarray | None = None) -> dict[str, pd.DataFrame]:
    """Single Hooke's joint at 540 and 1000 rev/min set-ups, ν = 0.25 (Fig. 11)."""
    rpm = np.linspace(30.0, 600.0, 96) if speeds_rpm is None else speeds_rpm
    hj = HookesJoint(math.radians(FIG11_ANGLE_DEG))
    out = {}
    for std in (540, 1000):
        d = table1(std, damping_ratio=FIG11_DAMPING, hooke=hj)
        out[f"{std} rev/min set-up"] = speed_sweep(d, rpm * math.pi / 30.0, FIG11_MEAN)
    return out


#: Fig. 13 three-inertia data: front mower referred inertia, front shaft k and c.
FIG13_FRONT_INERTIA, FIG13_FRONT_K, FIG13_FRONT_C = 20.0, 3000.0, 30.0
FIG13_CRANK_K = 100.0 * 4098.0


def front_rear() -> Driveline:
    """Front machine – engine – rear machine (Fig. 12) referred to the rear p.t.o. shaft.

    The front shaft is the crankshaft (100× the rear driveline stiffness) in series with the
    front p.t.o. and machine shafts (eq. 36); the rear shaft is Table 1's.
    """
    base = table1()
    rear = base.shafts[0]
    return Driveline(
        inertias=(Inertia("front", FIG13_FRONT_INERTIA), Inertia("engine", 13.63),
                  Inertia("rear", 34.07)),
        shafts=(Shaft("front", (Segment(FIG13_CRANK_K, 0.0), Segment(FIG13_FRONT_K,
                                                                      FIG13_FRONT_C))),
                Shaft("rear", rear.segments)),
        name="front-rear", speed=base.speed, drive=1, measured_shaft=1)


def fig13(frequency: np.ndarray | None = None, driveline: Driveline | None = None
          ) -> dict[str, pd.DataFrame]:
    """Speed and torque variation of a front-and-rear machine driveline (Fig. 13)."""
    f = np.geomspace(0.5, 15.0, 80) if frequency is None else frequency
    d = front_rear() if driveline is None else driveline
    return {"front and rear machines": stepped_sine(d, f, 500.0, 100.0,
                                                    direction="up").frame}


#: Jump-resonance settings (section 6, no figure in the paper): ν, k1, load amplitude.
JUMP_DAMPING, JUMP_K1, JUMP_AMPLITUDE = 0.05, 2e5, 300.0


def jump_resonance(frequency: np.ndarray | None = None) -> dict[str, pd.DataFrame]:
    """Hardening spring (eq. 28, physical form k1 = 2e5 N·m/rad²) swept up and down: the
    response jumps at different frequencies (section 6); ν = 0.05, T0 = 0, T = 300 N·m."""
    from sim.elements import Hardening

    f = np.linspace(2.5, 7.0, 46) if frequency is None else frequency
    d = table1(damping_ratio=JUMP_DAMPING, elements=(Hardening(JUMP_K1),))
    lin = table1(damping_ratio=JUMP_DAMPING)
    return {
        "linear": stepped_sine(lin, f, 0.0, JUMP_AMPLITUDE, direction="up").frame,
        f"hardening k1 = {JUMP_K1:g} N·m/rad²": stepped_sine(d, f, 0.0, JUMP_AMPLITUDE,
                                                             direction="both").frame,
    }
