"""Linear/non-linear boundary of a two-inertia driveline with an overrun device (Fig. 4).

With constant engine torque T0 and machine load T0 + T·cos Ωt, the deviation φ of the
twist from its static value β = T0/k obeys eq. 14, φ'' + 2νω_n·φ' + ω_n²·φ = (T/I2)·cos Ωt,
so its steady amplitude is ``(T/I2) / (ω_n²·D(q))`` with ``D = √((1 − q²)² + (2νq)²)`` and
q = Ω/ω_n. The overrun clutch stays engaged (twist y = β + φ > 0 at all times) when that
amplitude is below β, i.e. (MODEL.md section 2)::

    T0/T > (I/I2) / D(q)                                   criterion "twist"

The project's physical clutch (a contact that never pulls, :mod:`sim.elements`) also
opens when the shaft torque k·y + c·ẏ would turn negative while y > 0. The torque
deviation k·φ + c·φ' has amplitude |φ|·k·√(1 + (2νq)²), hence::

    T0/T > (I/I2)·√(1 + (2νq)²) / D(q)                     criterion "torque"

which is the stricter boundary (by 2 % at resonance for ν = 0.1). The paper's literal
clutch (``form="paper"``) follows the twist criterion exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
import pandas as pd

from sim.driveline import Driveline
from sim.elements import Form, Overrun
from sim.errors import ConfigError
from sim.excitation import Constant, Excitation, Harmonic
from sim.modal import TwoInertia

Criterion = Literal["twist", "torque"]


def critical_torque_ratio(q: np.ndarray | float, damping_ratio: float, inertia_ratio: float,
                          criterion: Criterion = "twist") -> np.ndarray:
    """Smallest T0/T that keeps the overrun clutch engaged, as a function of q = Ω/ω_n.

    Parameters
    ----------
    q : float or ndarray
        Dimensionless disturbing frequency Ω/ω_n.
    damping_ratio : float
        ν of eq. 17, dimensionless.
    inertia_ratio : float
        I/I2 = I1/(I1 + I2), dimensionless.
    criterion : {"twist", "torque"}
        ``"twist"``: twist stays positive (MODEL.md section 2, the paper's clutch);
        ``"torque"``: shaft torque also stays positive (the project's physical clutch).
    """
    q = np.asarray(q, dtype=float)
    two_nu_q = 2.0 * damping_ratio * q
    d = np.sqrt((1.0 - q * q) ** 2 + two_nu_q**2)
    r = inertia_ratio / d
    if criterion == "torque":
        r = r * np.sqrt(1.0 + two_nu_q**2)
    elif criterion != "twist":
        raise ConfigError(f"criterion must be 'twist' or 'torque', found {criterion!r}",
                          field="criterion")
    return np.asarray(r)


@dataclass(frozen=True)
class OverrunBoundary:
    """The boundary T0/T against disturbing frequency for one driveline.

    Attributes
    ----------
    frequency : ndarray
        Disturbing frequency Ω/2π, Hz.
    q : ndarray
        Ω/ω_n, dimensionless.
    torque_ratio : ndarray
        Smallest T0/T for linear (always engaged) operation, dimensionless.
    natural_frequency : float
        f_n, Hz.
    damping_ratio : float
        ν, dimensionless.
    inertia_ratio : float
        I/I2, dimensionless.
    criterion : str
        ``"twist"`` or ``"torque"`` (see the module docstring).
    """

    frequency: np.ndarray
    q: np.ndarray
    torque_ratio: np.ndarray
    natural_frequency: float
    damping_ratio: float
    inertia_ratio: float
    criterion: str = "twist"

    def critical_amplitude(self, mean_torque: float) -> np.ndarray:
        """Largest load amplitude T, N·m, that keeps the clutch engaged at mean torque T0."""
        return np.asarray(mean_torque / self.torque_ratio)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        return {
            "frequency_hz": [float(v) for v in self.frequency],
            "q": [float(v) for v in self.q],
            "torque_ratio": [float(v) for v in self.torque_ratio],
            "natural_frequency_hz": self.natural_frequency,
            "damping_ratio": self.damping_ratio,
            "inertia_ratio": self.inertia_ratio,
            "criterion": self.criterion,
        }

    def to_frame(self) -> pd.DataFrame:
        """Columns ``frequency_hz``, ``q``, ``torque_ratio``."""
        return pd.DataFrame({"frequency_hz": self.frequency, "q": self.q,
                             "torque_ratio": self.torque_ratio})


def overrun_boundary(driveline: Driveline, frequency: npt.ArrayLike,
                     criterion: Criterion = "twist") -> OverrunBoundary:
    """The linear/non-linear boundary of a two-inertia driveline at the given frequencies.

    Parameters
    ----------
    driveline : Driveline
        Two inertias (tractor first, machine second); the shaft is linearised in contact.
    frequency : float or ndarray
        Disturbing frequencies, Hz.
    criterion : {"twist", "torque"}
        See :func:`critical_torque_ratio`.
    """
    eq = TwoInertia.from_driveline(driveline)
    f = np.atleast_1d(np.asarray(frequency, dtype=float))
    if np.any(~np.isfinite(f)) or np.any(f < 0):
        raise ConfigError("frequencies must be finite and ≥ 0 Hz", field="frequency")
    q = f / eq.natural_frequency
    ratio = eq.inertia / eq.i2
    return OverrunBoundary(
        frequency=f, q=q,
        torque_ratio=critical_torque_ratio(q, eq.damping_ratio, ratio, criterion),
        natural_frequency=eq.natural_frequency, damping_ratio=eq.damping_ratio,
        inertia_ratio=ratio, criterion=criterion,
    )


@dataclass(frozen=True)
class BoundaryCheck:
    """Simulated engagement at one frequency, just inside and just outside the boundary.

    Attributes
    ----------
    frequency : float
        Hz.
    critical_amplitude : float
        Predicted largest linear load amplitude T_c = T0 / (T0/T)_boundary, N·m.
    inside_amplitude, outside_amplitude : float
        Simulated amplitudes T_c·(1 − margin) and T_c·(1 + margin), N·m.
    inside_disengaged, outside_disengaged : bool
        Whether the shaft lost contact (``engaged_<shaft>`` = 0) after the transient.
    inside_min_twist, outside_min_twist : float
        Smallest twist after the transient, rad.
    """

    frequency: float
    critical_amplitude: float
    inside_amplitude: float
    outside_amplitude: float
    inside_disengaged: bool
    outside_disengaged: bool
    inside_min_twist: float
    outside_min_twist: float

    @property
    def confirmed(self) -> bool:
        """True when inside stays engaged and outside disengages."""
        return (not self.inside_disengaged) and self.outside_disengaged

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        return {
            "frequency_hz": self.frequency, "critical_amplitude": self.critical_amplitude,
            "inside_amplitude": self.inside_amplitude,
            "outside_amplitude": self.outside_amplitude,
            "inside_disengaged": self.inside_disengaged,
            "outside_disengaged": self.outside_disengaged,
            "inside_min_twist": self.inside_min_twist,
            "outside_min_twist": self.outside_min_twist, "confirmed": self.confirmed,
        }


def _with_overrun(d: Driveline, form: Form) -> Driveline:
    s = d.shafts[0]
    elements = s.elements if s.overrun is not None else s.elements + (Overrun(),)
    return d.with_shaft(0, elements=elements, form=form)


def confirm_boundary(
    driveline: Driveline,
    frequencies: npt.ArrayLike,
    mean_torque: float,
    *,
    margin: float = 0.1,
    form: Form = "paper",
    settle_time_constants: float = 8.0,
    measure_periods: float = 6.0,
    rate: float | None = None,
) -> list[BoundaryCheck]:
    """Simulate points just inside and just outside the boundary and report engagement.

    An overrun clutch (paper's form, infinite pitch, unless the shaft already has one) is
    put in the shaft; the engine gets the constant torque T0 and the machine the load
    ``T0 + T·cos(2πft)``. After ``settle_time_constants`` time constants 1/(ν·ω_n) of the
    transient, the shaft is called disengaged when ``engaged_<shaft>`` is 0 at any sample
    of the next ``measure_periods`` forcing periods (at least one second).

    Parameters
    ----------
    driveline : Driveline
        Two-inertia driveline (linear shaft, or one with an overrun clutch).
    frequencies : sequence of float
        Disturbing frequencies, Hz.
    mean_torque : float
        T0, N·m (> 0).
    margin : float
        Relative distance from the boundary of the two simulated amplitudes.
    form : {"paper", "physical"}
        Clutch form; the boundary criterion follows: ``"paper"`` → twist,
        ``"physical"`` → torque.
    settle_time_constants : float
        Transient allowance in time constants 1/(ν·ω_n).
    measure_periods : float
        Forcing periods examined after the transient.
    rate : float, optional
        Output sample rate, Hz (default 400 samples per forcing period, at least 1 kHz).
    """
    from sim.simulate import simulate  # deferred: keeps the analytic part import-light

    if not mean_torque > 0:
        raise ConfigError(f"mean torque must be positive, found {mean_torque}",
                          field="mean_torque")
    if not 0 < margin < 1:
        raise ConfigError(f"margin must lie in (0, 1), found {margin}", field="margin")
    eq = TwoInertia.from_driveline(driveline)
    if eq.damping_ratio <= 0:
        raise ConfigError("the boundary check needs shaft damping c > 0 (the transient "
                          "must decay)", field="shaft[0].c")
    criterion: Criterion = "twist" if form == "paper" else "torque"
    dl = _with_overrun(driveline, form)
    shaft = dl.shafts[0].name
    settle = settle_time_constants / (eq.damping_ratio * eq.omega_n)
    out: list[BoundaryCheck] = []
    for f in np.atleast_1d(np.asarray(frequencies, dtype=float)):
        b = overrun_boundary(driveline, float(f), criterion)
        tc = float(b.critical_amplitude(mean_torque)[0])
        window = max(measure_periods / f, 1.0)
        fs = rate if rate is not None else max(1000.0, 400.0 * f)
        res = {}
        for label, amp in (("inside", tc * (1 - margin)), ("outside", tc * (1 + margin))):
            exc: list[Excitation] = [Constant(mean_torque, role="drive"),
                   Harmonic(mean_torque, amp, float(f), role="load")]
            frame = simulate(replace(dl), exc, settle + window, rate=fs).frame
            late = frame["time"] >= settle
            eng = frame.loc[late, f"engaged_{shaft}"].to_numpy()
            tw = frame.loc[late, f"twist_{shaft}"].to_numpy()
            res[label] = (amp, bool(np.any(eng == 0.0)), float(np.min(tw)))
        out.append(BoundaryCheck(
            frequency=float(f), critical_amplitude=tc,
            inside_amplitude=res["inside"][0], outside_amplitude=res["outside"][0],
            inside_disengaged=res["inside"][1], outside_disengaged=res["outside"][1],
            inside_min_twist=res["inside"][2], outside_min_twist=res["outside"][2],
        ))
    return out

