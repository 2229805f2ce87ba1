"""Frequency response: analytic for the linear model, stepped sine for the non-linear one.

The stepped-sine sweep is the calculation behind the paper's Figs. 5, 8, 11 and 13: the
machine load is ``T0 + T·cos(2π f t)`` (eq. 2), the engine torque is ``T0`` (eq. 1); at each
frequency the driveline is simulated until the transient has decayed and the steady-state
amplitudes (half the peak-to-peak value) of the machine speed variation, the shaft torque and
the twist are measured. Sweeping up and down, each frequency starts from the final state of
the previous one, which reveals jump resonance (hardening spring). The two directions, or
independent frequencies, run in parallel threads (the compiled kernel releases the GIL).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pandas as pd

from sim import kernel as kn
from sim.driveline import Driveline
from sim.errors import ConfigError
from sim.excitation import Constant, Excitation, Harmonic, encode
from sim.modal import modal_analysis
from sim.model import CompiledModel, compile_model, fastest_rate
from sim.simulate import ACCURACY_LIMIT, State, run_kernel, static_state

Direction = Literal["up", "down", "both", "independent"]


@dataclass(frozen=True)
class LinearResponse:
    """Analytic frequency response of the linearised chain to a unit machine-load amplitude.

    Attributes
    ----------
    frequency : ndarray
        Hz.
    speed : ndarray
        Complex machine-speed response, (rad/s) per N·m of load amplitude.
    twist : ndarray
        Complex twist of the measured shaft, rad per N·m.
    torque : ndarray
        Complex shaft torque of the measured shaft (k + jΩc)·twist, N·m per N·m.
    """

    frequency: np.ndarray
    speed: np.ndarray
    twist: np.ndarray
    torque: np.ndarray

    def to_frame(self) -> pd.DataFrame:
        """Amplitudes (absolute values) and phases (rad) as a table."""
        return pd.DataFrame({
            "frequency_hz": self.frequency,
            "speed_amp": np.abs(self.speed), "speed_phase": np.angle(self.speed),
            "twist_amp": np.abs(self.twist), "twist_phase": np.angle(self.twist),
            "torque_amp": np.abs(self.torque), "torque_phase": np.angle(self.torque),
        })


def linear_response(driveline: Driveline, frequency: Sequence[float] | np.ndarray,
                    load_inertia: int | None = None) -> LinearResponse:
    """Analytic response of the linear (small-signal) model to a harmonic machine load.

    Parameters
    ----------
    driveline : Driveline
        The driveline; non-linear elements are linearised in contact.
    frequency : array_like
        Excitation frequencies, Hz.
    load_inertia : int, optional
        Inertia the load acts on (default: the machine side of the measured shaft).
    """
    f = np.asarray(frequency, dtype=float)
    m, c, k = driveline.matrices()
    j = driveline.measured_shaft
    sign = driveline.shaft_sign(j)
    i_out = j + 1 if sign > 0 else j
    li = i_out if load_inertia is None else load_inertia
    force = np.zeros(driveline.n, dtype=complex)
    force[li] = -1.0  # a load resists the motion (eq. 2: −T2)
    speed = np.empty(f.size, dtype=complex)
    twist = np.empty(f.size, dtype=complex)
    for q, fq in enumerate(f):
        w = 2 * math.pi * fq
        theta = np.linalg.solve(-w * w * m + 1j * w * c + k, force)
        speed[q] = 1j * w * theta[i_out]
        twist[q] = sign * (theta[j] - theta[j + 1])
    s = driveline.shafts[j]
    torque = (s.k + 1j * 2 * math.pi * f * s.c) * twist
    return LinearResponse(f, speed, twist, torque)


@dataclass
class SweepResult:
    """Steady-state amplitudes of a stepped-sine sweep.

    ``frame`` columns: ``frequency_hz``, ``direction`` ("up", "down" or "independent"),
    ``speed_amp`` (rad/s, half peak-to-peak of the machine speed), ``twist_rate_amp``
    (rad/s, the machine speed variation relative to the governed engine, φ' of eq. 14,
    which is what the paper's Figs. 5 and 8 plot), ``torque_amp`` (N·m),
    ``twist_amp`` (rad), ``torque_mean`` (N·m), ``torque_min``/``torque_max`` (N·m),
    ``disengaged`` (share of the measuring window with the shaft out of contact),
    ``slipping`` (share with the slip clutch slipping), and for every inertia and shaft
    ``speed_amp_<inertia>`` (rad/s) and ``torque_amp_<shaft>`` (N·m).
    """

    frame: pd.DataFrame
    mean_torque: float
    amplitude: float
    settings: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready form."""
        return {"mean_torque": self.mean_torque, "amplitude": self.amplitude,
                "settings": dict(self.settings),
                "points": self.frame.to_dict(orient="records")}

    def peak(self, direction: str | None = None, column: str = "speed_amp") -> tuple[float, float]:
        """(frequency in Hz, value) of the largest ``column`` value."""
        df = self.frame if direction is None else self.frame[self.frame.direction == direction]
        i = int(np.argmax(df[column].to_numpy()))
        return float(df.frequency_hz.iloc[i]), float(df[column].iloc[i])


def _settle_time(driveline: Driveline) -> float:
    m = modal_analysis(driveline)
    rates = m.damping_ratios * 2 * math.pi * m.natural_frequencies
    rate = max(float(np.min(rates)) if rates.size else 1.0, 1e-3)
    return 6.0 / rate  # the transient decays by e^-6 ≈ 0.25 %


def _run_sequence(cm: CompiledModel, driveline: Driveline, freqs: np.ndarray,
                  mean_torque: float, amplitude: float, settle: float, periods: int,
                  continuation: bool, lam: float) -> list[dict[str, float]]:
    n = driveline.n
    m = n - 1
    j = driveline.measured_shaft
    sign = driveline.shaft_sign(j)
    i_out = j + 1 if sign > 0 else j
    base: list[Excitation] = [Constant(mean_torque, "drive"),
                              Harmonic(mean_torque, amplitude, float(freqs[0]))]
    st: State = static_state(driveline, base, cm)
    st0 = st.copy()
    phase = 0.0
    rows = []
    ncol = kn.n_output_columns(n)
    for f in freqs:
        # continuation keeps the load phase continuous across frequency steps, so that a
        # step does not kick the driveline from one branch of a bistable response to the other
        exc: list[Excitation] = [Constant(mean_torque, "drive"),
                                 Harmonic(mean_torque, amplitude, float(f), phase=phase)]
        enc = encode(driveline, exc, 1.0)
        period = 1.0 / f
        spp = 200  # samples (and at least this many steps) per period
        h = min(ACCURACY_LIMIT / lam, period / spp)
        decim = max(1, int(round(period / spp / h)))
        h = period / spp / decim
        if not continuation:
            st = st0.copy()
        n_settle = int(math.ceil(settle / h))
        empty = np.zeros((0, ncol))
        run_kernel(cm, enc, st, 0.0, h, n_settle, decim, empty)
        t1 = n_settle * h
        n_meas = periods * spp * decim
        out = np.zeros((n_meas // decim + 1, ncol))
        run_kernel(cm, enc, st, t1, h, n_meas, decim, out)
        if continuation:
            phase = (phase + 2 * math.pi * f * (t1 + n_meas * h)) % (2 * math.pi)
        w = out[:, n + i_out]
        wrel = sign * (out[:, n + j] - out[:, n + j + 1])
        tq = sign * out[:, 2 * n + j]
        y = out[:, 2 * n + m + j]
        eng = out[:, 2 * n + 5 * m + j]
        slip = out[:, 2 * n + 4 * m + j]
        row: dict[str, float] = {}
        for i, inert in enumerate(driveline.inertias):
            row[f"speed_amp_{inert.name}"] = 0.5 * float(np.ptp(out[:, n + i]))
        for jj, sh in enumerate(driveline.shafts):
            row[f"torque_amp_{sh.name}"] = 0.5 * float(np.ptp(out[:, 2 * n + jj]))
        rows.append(row | {
            "frequency_hz": float(f),
            "speed_amp": 0.5 * float(np.ptp(w)),
            "twist_rate_amp": 0.5 * float(np.ptp(wrel)),
            "torque_amp": 0.5 * float(np.ptp(tq)),
            "twist_amp": 0.5 * float(np.ptp(y)),
            "torque_mean": float(np.mean(tq)),
            "torque_min": float(np.min(tq)),
            "torque_max": float(np.max(tq)),
            "disengaged": float(np.mean(eng == 0.0)),
            "slipping": float(np.mean(slip != 0.0)),
        })
    return rows


def stepped_sine(
    driveline: Driveline,
    frequency: Sequence[float] | np.ndarray,
    mean_torque: float,
    amplitude: float,
    *,
    direction: Direction = "both",
    settle: float | None = None,
    periods: int = 10,
    workers: int | None = None,
) -> SweepResult:
    """Non-linear frequency response by stepped sine (Figs. 5, 8, 11, 13).

    Parameters
    ----------
    driveline : Driveline
        The driveline.
    frequency : array_like
        Excitation frequencies, Hz (sorted ascending for the sweep).
    mean_torque : float
        Mean load T0 = engine torque, N·m.
    amplitude : float
        Load fluctuation amplitude T, N·m.
    direction : {"up", "down", "both", "independent"}
        Sweep with continuation up, down or both ways (in parallel), or every frequency
        from the static state (in parallel over frequencies).
    settle : float, optional
        Settling time per frequency, s (default six time constants of the least damped
        mode).
    periods : int
        Periods measured per frequency after settling.
    workers : int, optional
        Threads (default: the number of CPUs).
    """
    f = np.sort(np.asarray(frequency, dtype=float))
    if f.size == 0 or np.any(f <= 0) or not np.all(np.isfinite(f)):
        raise ConfigError("frequencies must be positive and finite", field="frequency")
    if amplitude < 0:
        raise ConfigError("amplitude must be ≥ 0 N·m", field="amplitude")
    if periods < 1:
        raise ConfigError("periods must be ≥ 1", field="periods")
    cm = compile_model(driveline)
    lam = fastest_rate(driveline, cm)
    st = _settle_time(driveline) if settle is None else float(settle)
    nw = workers or os.cpu_count() or 1
    jobs: list[tuple[str, np.ndarray, bool]] = []
    if direction in ("up", "both"):
        jobs.append(("up", f, True))
    if direction in ("down", "both"):
        jobs.append(("down", f[::-1], True))
    if direction == "independent":
        for chunk in np.array_split(f, min(nw, f.size)):
            jobs.append(("independent", chunk, False))
    if not jobs:
        raise ConfigError(f"direction must be up, down, both or independent, found "
                          f"{direction!r}", field="direction")
    with ThreadPoolExecutor(max_workers=nw) as pool:
        futs = [pool.submit(_run_sequence, cm, driveline, fr, mean_torque, amplitude, st,
                            periods, cont, lam) for _, fr, cont in jobs]
        results = [fu.result() for fu in futs]
    rows: list[dict[str, object]] = []
    for (name, _fr, _c), res in zip(jobs, results, strict=True):
        for r in res:
            rows.append({**r, "direction": name})
    df = pd.DataFrame(rows)
    df = df[["frequency_hz", "direction"] + [c for c in df.columns
                                             if c not in ("frequency_hz", "direction")]]
    df = df.sort_values(["direction", "frequency_hz"], kind="stable").reset_index(drop=True)
    return SweepResult(df, mean_torque, amplitude,
                       {"settle_s": st, "periods": float(periods)})


def _run_speeds(cm: CompiledModel, driveline: Driveline, speeds: np.ndarray,
                mean_torque: float, settle: float, periods: int,
                lam: float) -> list[dict[str, float]]:
    n = driveline.n
    m = n - 1
    ncol = kn.n_output_columns(n)
    exc: list[Excitation] = [Constant(mean_torque, "drive"), Constant(mean_torque, "load")]
    enc = encode(driveline, exc, 1.0)
    rows = []
    for w0 in speeds:
        st = static_state(driveline, exc, cm, speed=float(w0))
        # the joint forces at twice the shaft speed: measure whole shaft revolutions
        period = 2 * math.pi / w0
        spp = 400
        h = min(ACCURACY_LIMIT / lam, period / spp)
        decim = max(1, int(round(period / spp / h)))
        h = period / spp / decim
        n_settle = int(math.ceil(settle / h))
        run_kernel(cm, enc, st, 0.0, h, n_settle, decim, np.zeros((0, ncol)))
        n_meas = periods * spp * decim
        out = np.zeros((n_meas // decim + 1, ncol))
        run_kernel(cm, enc, st, n_settle * h, h, n_meas, decim, out)
        row: dict[str, float] = {"speed": float(w0), "speed_rpm": float(w0) * 30 / math.pi}
        for i, inert in enumerate(driveline.inertias):
            row[f"speed_amp_{inert.name}"] = 0.5 * float(np.ptp(out[:, n + i]))
        for j, s in enumerate(driveline.shafts):
            tq = out[:, 2 * n + j]
            row[f"torque_amp_{s.name}"] = 0.5 * float(np.ptp(tq))
            row[f"twist_amp_{s.name}"] = 0.5 * float(np.ptp(out[:, 2 * n + m + j]))
        rows.append(row)
    return rows


def speed_sweep(
    driveline: Driveline,
    speeds: Sequence[float] | np.ndarray,
    mean_torque: float,
    *,
    settle: float | None = None,
    periods: int = 10,
    workers: int | None = None,
) -> pd.DataFrame:
    """Steady-state variation against p.t.o. speed with constant engine torque and load.

    The calculation behind Fig. 11: no external fluctuation is applied; a Hooke's joint (or
    impacts) in the driveline excites it at an order of the shaft speed.

    Parameters
    ----------
    driveline : Driveline
        The driveline (a Hooke's joint in one of its shafts).
    speeds : array_like
        Mean p.t.o. speeds, rad/s.
    mean_torque : float
        Engine torque = machine load, N·m.
    settle : float, optional
        Settling time per speed, s (default six time constants of the least damped mode).
    periods : int
        Shaft revolutions measured per speed.
    workers : int, optional
        Threads (default: the number of CPUs).

    Returns
    -------
    pandas.DataFrame
        ``speed`` (rad/s), ``speed_rpm``, ``speed_amp_<inertia>`` (rad/s),
        ``torque_amp_<shaft>`` (N·m) and ``twist_amp_<shaft>`` (rad), half peak-to-peak.
    """
    w = np.sort(np.asarray(speeds, dtype=float))
    if w.size == 0 or np.any(w <= 0) or not np.all(np.isfinite(w)):
        raise ConfigError("speeds must be positive and finite", field="speeds")
    cm = compile_model(driveline)
    lam = fastest_rate(driveline, cm)
    st = _settle_time(driveline) if settle is None else float(settle)
    nw = workers or os.cpu_count() or 1
    chunks = [c for c in np.array_split(w, min(nw, w.size)) if c.size]
    with ThreadPoolExecutor(max_workers=nw) as pool:
        res = list(pool.map(lambda c: _run_speeds(cm, driveline, c, mean_torque, st, periods,
                                                  lam), chunks))
    return pd.DataFrame([r for part in res for r in part]).sort_values("speed").reset_index(
        drop=True)
