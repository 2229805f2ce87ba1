"""Time simulation of a driveline with the compiled fixed-step integrator."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pandas as pd

from sim import kernel as kn
from sim.driveline import Driveline
from sim.errors import ConfigError, StabilityError
from sim.excitation import (
    Chirp,
    Constant,
    Encoded,
    Excitation,
    Harmonic,
    Impacts,
    RandomBand,
    Series,
    SpeedRamp,
    SpeedSeries,
    encode,
)
from sim.kernel import integrate2
from sim.model import CompiledModel, compile_model, fastest_rate

#: RK4 is stable for |λ·h| below about 2.78 (real axis) to 2.83 (imaginary axis).
STABILITY_LIMIT = 2.5
#: default accuracy target: |λ|·h at most this (about 200 steps per period of the
#: fastest mode).
ACCURACY_LIMIT = 0.03


@dataclass
class State:
    """Complete integrator state (continuous and discrete), for continuation."""

    x: np.ndarray
    offset: np.ndarray
    mode: np.ndarray
    time: float = 0.0

    def copy(self) -> State:
        """A deep copy."""
        return State(self.x.copy(), self.offset.copy(), self.mode.copy(), self.time)


@dataclass
class SimulationResult:
    """Outcome of :func:`simulate`.

    Attributes
    ----------
    frame : pandas.DataFrame
        Uniform time grid with the canonical columns (SI units), see :func:`simulate`.
    driveline : Driveline
        The simulated driveline.
    dt : float
        Integration step, s.
    rate : float
        Output sample rate, Hz.
    final : State
        State at the end, to continue a simulation.
    """

    frame: pd.DataFrame
    driveline: Driveline
    dt: float
    rate: float
    final: State
    steps: int = 0
    meta: dict[str, object] = field(default_factory=dict)

    def to_frame(self) -> pd.DataFrame:
        """The result table (a copy)."""
        return self.frame.copy()


def _mean_of(src: Excitation) -> float:
    if isinstance(src, Constant):
        return src.torque
    if isinstance(src, Harmonic | Chirp | RandomBand):
        return src.mean
    if isinstance(src, Series):
        return float(np.mean(src.torque))
    if isinstance(src, Impacts):
        return src.mean + src.peak * (2.0 / math.pi) * src.width * src.n / (2.0 * math.pi)
    return 0.0


def mean_loads(d: Driveline, excitation: Sequence[Excitation]) -> np.ndarray:
    """Mean load torque on each inertia (positive resisting), N·m."""
    loads = np.zeros(d.n)
    names = [i.name for i in d.inertias]
    for src in excitation:
        if isinstance(src, SpeedRamp | SpeedSeries):
            continue
        role = src.role
        default = d.drive if role == "drive" else d.n - 1
        i = names.index(src.target) if src.target in names else default
        v = _mean_of(src)
        loads[i] += v if role == "load" else -v
    return loads


def static_state(d: Driveline, excitation: Sequence[Excitation], cm: CompiledModel,
                 speed: float | None = None) -> State:
    """Steady initial state: every inertia at the mean speed, shafts at static twist.

    The drive inertia is taken to supply the mean of all loads (the governed engine of
    eq. 1), so each shaft carries the mean load beyond it.
    """
    n, m = d.n, d.n - 1
    w0 = d.speed if speed is None else speed
    for src in excitation:
        if isinstance(src, SpeedRamp):
            w0 = src.speed0
        elif isinstance(src, SpeedSeries):
            w0 = float(src.speed[0])
    loads = mean_loads(d, excitation)
    x = np.zeros(cm.n_state)
    x[n:2 * n] = w0
    th = 0.0
    for j, s in enumerate(d.shafts):
        if j >= d.drive:
            tj = float(np.sum(loads[j + 1:]))
        else:
            tj = -float(np.sum(loads[: j + 1]))
        if s.overrun is not None and tj <= 0:
            twist = 0.0
        else:
            try:
                twist = s.static_twist(tj) if s.hooke is None else tj / s.k
            except ValueError:
                twist = 0.0
        if s.slip is not None:
            ts = s.slip_torque_referred[0]
            if abs(tj) > ts:
                raise ConfigError(f"the mean load {tj:.1f} N·m exceeds the slip torque "
                                  f"{ts:.1f} N·m: the clutch slips continuously",
                                  field=f"shaft[{j}] ({s.name}).slip.torque")
        x[j] = th
        if s.hooke is not None:
            (ka, _ca), (kb, _cb) = s.hooke_sides()
            nd = th - tj / ka
            x[2 * n + m + j] = nd
            th12 = s.hooke.output_angle(nd)
            th = th12 - tj / kb
        else:
            th = th - twist
    x[n - 1] = th
    return State(x=x, offset=np.zeros(m), mode=np.zeros(m))


def choose_step(d: Driveline, excitation: Sequence[Excitation], rate: float,
                dt: float | None, cm: CompiledModel | None = None) -> tuple[float, int]:
    """Integration step and output decimation.

    The step is chosen from the stiffest mode (|λ|·h ≤ :data:`ACCURACY_LIMIT`), the fastest
    excitation and the output rate unless ``dt`` is given; a given step is checked against
    the RK4 stability limit. Returns ``(h, decim)`` with ``decim·h = 1/rate``.
    """
    if not (rate > 0 and math.isfinite(rate)):
        raise ConfigError(f"output rate must be positive, found {rate}", field="rate")
    lam = fastest_rate(d, cm)
    out_dt = 1.0 / rate
    if dt is not None:
        if not dt > 0:
            raise ConfigError(f"step must be positive, found {dt}", field="dt")
        if lam * dt > STABILITY_LIMIT:
            raise StabilityError(
                f"step {dt:g} s is too large for stability: the stiffest mode "
                f"(|λ| = {lam:.4g} 1/s) needs dt < {STABILITY_LIMIT / lam:.3g} s", field="dt")
        decim = round(out_dt / dt)
        if decim < 1 or abs(decim * dt - out_dt) > 1e-9 * out_dt:
            raise ConfigError(f"the output interval 1/rate = {out_dt:g} s must be a whole "
                              f"multiple of the step dt = {dt:g} s", field="dt")
        return dt, decim
    h = ACCURACY_LIMIT / lam
    w = d.speed
    for src in excitation:
        if isinstance(src, Harmonic):
            h = min(h, 1.0 / (200.0 * max(src.frequency, 1e-9)))
        elif isinstance(src, Chirp):
            h = min(h, 1.0 / (200.0 * max(src.f0, src.f1)))
        elif isinstance(src, RandomBand):
            h = min(h, 1.0 / (50.0 * src.f_hi))
        elif isinstance(src, Impacts):
            ratio = src.ratio if src.ratio is not None else 1.0
            pulse = src.width / max(abs(ratio * w), 1e-9)
            h = min(h, pulse / 20.0)
    decim = max(1, math.ceil(out_dt / h))
    return out_dt / decim, decim


def columns(d: Driveline) -> list[str]:
    """Raw kernel output column names (without ``time`` and the measured channels)."""
    names = [i.name for i in d.inertias]
    sh = [s.name for s in d.shafts]
    cols = [f"angle_{a}" for a in names] + [f"speed_{a}" for a in names]
    for prefix in ("torque", "twist", "slip", "offset", "slip_state", "engaged", "energy",
                   "dissipated"):
        cols += [f"{prefix}_{s}" for s in sh]
    cols += ["work_in"]
    cols += [f"drive_torque_{a}" for a in names] + [f"load_torque_{a}" for a in names]
    return cols


def _frame(d: Driveline, out: np.ndarray, t0: float, rate: float) -> pd.DataFrame:
    cols = columns(d)
    df = pd.DataFrame(out, columns=cols)
    df.insert(0, "time", t0 + np.arange(out.shape[0]) / rate)
    j = d.measured_shaft
    s = d.shafts[j]
    sign = d.shaft_sign(j)
    a_in, a_out = (d.inertias[j].name, d.inertias[j + 1].name)
    if sign < 0:
        a_in, a_out = a_out, a_in
    df["torque"] = sign * df[f"torque_{s.name}"]
    df["speed_in"] = df[f"speed_{a_in}"]
    df["speed_out"] = df[f"speed_{a_out}"]
    df["angle_in"] = df[f"angle_{a_in}"]
    df["angle_out"] = df[f"angle_{a_out}"]
    df["load_torque"] = df[f"load_torque_{a_out}"]
    df["drive_torque"] = df[f"drive_torque_{d.inertias[d.drive].name}"]
    return df


def use_two_inertia_kernel(cm: CompiledModel, enc: Encoded) -> bool:
    """True when the specialised two-inertia kernel applies (no Hooke's joint, no
    prescribed motion)."""
    return (cm.n == 2 and not (int(cm.shafts[0, kn.P_FLAGS]) & kn.F_HOOKE)
            and bool(np.all(enc.prescribed[:, 0] < 0)))


def run_kernel(cm: CompiledModel, enc: Encoded, st: State, t0: float, h: float, n_steps: int,
               decim: int, out: np.ndarray) -> None:
    """Advance ``st`` in place by ``n_steps`` steps, recording into ``out`` (may be empty).

    Dispatches to the specialised two-inertia kernel (:func:`sim.kernel.integrate2`) when it
    applies, else to the general chain kernel (:func:`sim.kernel.integrate`).
    """
    if use_two_inertia_kernel(cm, enc):
        integrate2(st.x, st.offset, st.mode, cm.inertia, cm.shafts, enc.sources, enc.tables,
                   t0, h, n_steps, decim, out)
    else:
        kn.integrate(st.x, st.offset, st.mode, cm.inertia, cm.shafts, enc.sources, enc.tables,
                     enc.prescribed, enc.ptables, t0, h, n_steps, decim, out)


def simulate(
    driveline: Driveline,
    excitation: Sequence[Excitation],
    duration: float,
    *,
    rate: float = 1000.0,
    dt: float | None = None,
    initial: Literal["static", "rest"] | State = "static",
    model: CompiledModel | None = None,
) -> SimulationResult:
    """Simulate the driveline under the given excitation.

    Parameters
    ----------
    driveline : Driveline
        The driveline (referred to its reference shaft).
    excitation : sequence
        Torque sources (:mod:`sim.excitation`) and optional prescribed speeds.
    duration : float
        Simulated time, s.
    rate : float
        Output sample rate, Hz (the frame's uniform grid).
    dt : float, optional
        Integration step, s; chosen from the stiffest mode when omitted.
    initial : {"static", "rest"} or State
        ``"static"``: mean speed and static twist under the mean loads; ``"rest"``: mean
        speed and zero twist; or the ``final`` state of a previous result to continue.
    model : CompiledModel, optional
        Pre-compiled arrays of ``driveline`` (saves validation in loops).

    Returns
    -------
    SimulationResult
        Its ``frame`` holds ``time`` (s), ``angle_<inertia>`` (rad) and ``speed_<inertia>``
        (rad/s, referred), per shaft ``torque_`` (N·m), ``twist_`` (rad), ``slip_`` (rad),
        ``offset_`` (ratchet memory, rad), ``slip_state_`` (0 stuck, ±1 slipping),
        ``engaged_`` (1 in contact), ``energy_`` (stored, J), ``dissipated_`` (J),
        ``work_in`` (J), per inertia ``drive_torque_``/``load_torque_`` (N·m), and the
        measured channels ``torque``, ``speed_in``, ``speed_out``, ``angle_in``,
        ``angle_out``, ``load_torque``, ``drive_torque``.
    """
    if not (duration > 0 and math.isfinite(duration)):
        raise ConfigError(f"duration must be positive, found {duration}", field="duration")
    cm = model if model is not None else compile_model(driveline)
    enc: Encoded = encode(driveline, excitation, duration)
    h, decim = choose_step(driveline, excitation, rate, dt, cm)
    n_steps = int(round(duration * rate)) * decim
    if isinstance(initial, State):
        st = initial.copy()
        t0 = initial.time
        if st.x.size != cm.n_state:
            raise ConfigError("initial state does not match the driveline", field="initial")
    elif initial == "static":
        st = static_state(driveline, excitation, cm)
        t0 = 0.0
    elif initial == "rest":
        # zero twist, but a prescribed speed still sets the starting speed
        st = static_state(driveline, [e for e in excitation
                                      if isinstance(e, SpeedRamp | SpeedSeries)], cm)
        t0 = 0.0
    else:
        raise ConfigError(f"initial must be 'static', 'rest' or a State, found {initial!r}",
                          field="initial")
    nrec = n_steps // decim + 1
    out = np.zeros((nrec, kn.n_output_columns(driveline.n)))
    run_kernel(cm, enc, st, t0, h, n_steps, decim, out)
    st.time = t0 + n_steps * h
    frame = _frame(driveline, out, t0, rate)
    return SimulationResult(frame=frame, driveline=driveline, dt=h, rate=rate, final=st,
                            steps=n_steps)
