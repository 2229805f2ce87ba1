"""Excitation of the driveline: torques applied to inertias and prescribed speeds.

Every torque is referred to the reference shaft (N·m on the p.t.o. shaft). A ``"drive"``
torque acts in the direction of rotation (the tractor engine, eq. 1: +T1); a ``"load"``
torque resists it (the machine, eq. 2: −T2), so a positive load is what the machine absorbs.
``target`` names the inertia the torque acts on; ``None`` means the drive inertia for a
drive torque and the last inertia for a load.

The sources are encoded into plain arrays (:func:`encode`) for the compiled integrator.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from sim.driveline import Driveline
from sim.errors import ConfigError

Role = Literal["drive", "load"]

# source kinds understood by the kernel (sim.kernel)
K_CONST, K_HARM, K_CHIRP_LIN, K_CHIRP_LOG, K_TABLE, K_IMPACT = 0, 1, 2, 3, 4, 5
# prescribed-motion kinds
P_RAMP, P_TABLE = 0, 1
#: number of columns of the encoded source array: kind, target, sign, p0..p6
SRC_COLS = 10


@dataclass(frozen=True)
class Constant:
    """A constant torque, N·m (the governed engine torque T0 of eq. 1, or a steady load)."""

    torque: float
    role: Role = "drive"
    target: str | None = None


@dataclass(frozen=True)
class Harmonic:
    """Constant plus sinusoid: ``mean + amplitude·cos(2π·frequency·t + phase)``.

    Parameters
    ----------
    mean, amplitude : float
        Torque, N·m (eq. 2: T2 = T0 + T·cos Ωt).
    frequency : float
        Hz.
    phase : float
        rad.
    """

    mean: float
    amplitude: float
    frequency: float
    phase: float = 0.0
    role: Role = "load"
    target: str | None = None


@dataclass(frozen=True)
class Chirp:
    """Swept sine ``mean + amplitude·cos(φ(t))`` from ``f0`` to ``f1`` Hz over ``duration`` s.

    ``method="linear"`` sweeps the frequency linearly, ``"log"`` logarithmically (both as
    :func:`scipy.signal.chirp`); after ``duration`` the frequency stays at ``f1``.
    """

    mean: float
    amplitude: float
    f0: float
    f1: float
    duration: float
    method: Literal["linear", "log"] = "linear"
    role: Role = "load"
    target: str | None = None


@dataclass(frozen=True)
class Series:
    """An arbitrary torque series (a measured load), linearly interpolated, N·m.

    Parameters
    ----------
    time : ndarray
        Uniformly spaced sample times, s (the series must cover the simulated interval).
    torque : ndarray
        Torque samples, N·m.
    """

    time: np.ndarray
    torque: np.ndarray
    role: Role = "load"
    target: str | None = None


@dataclass(frozen=True)
class RandomBand:
    """Band-limited Gaussian random torque (flat spectrum between ``f_lo`` and ``f_hi`` Hz).

    Realised once with ``numpy.random.default_rng(seed)`` on a grid of ``dt`` seconds
    (default: 1/(20·f_hi)) by shaping white noise in the frequency domain, then
    interpolated; ``rms`` is the RMS of the fluctuating part, N·m.
    """

    mean: float
    rms: float
    f_lo: float
    f_hi: float
    seed: int = 0
    dt: float | None = None
    role: Role = "load"
    target: str | None = None

    def realise(self, duration: float) -> Series:
        """The realisation as a :class:`Series` covering ``[0, duration]``."""
        dt = self.dt if self.dt is not None else 1.0 / (20.0 * self.f_hi)
        n = int(math.ceil(duration / dt)) + 2
        rng = np.random.default_rng(self.seed)
        spec = np.fft.rfft(rng.standard_normal(n))
        f = np.fft.rfftfreq(n, dt)
        spec[(f < self.f_lo) | (f > self.f_hi)] = 0.0
        x = np.fft.irfft(spec, n)
        s = float(np.std(x))
        x = x * (self.rms / s) if s > 0 else x
        return Series(np.arange(n) * dt, self.mean + x, self.role, self.target)


@dataclass(frozen=True)
class Impacts:
    """Periodic impacts: ``n`` blades or tines per revolution of the target part.

    Each impact is a half-sine torque pulse of height ``peak`` N·m lasting ``width`` rad of
    the part's own rotation, added to ``mean``; the part turns at ``ratio`` times the
    reference shaft (the target inertia's ratio by default), so the impacts arrive at
    ``n·ratio`` per reference-shaft revolution.
    """

    n: int
    peak: float
    width: float
    mean: float = 0.0
    phase: float = 0.0
    ratio: float | None = None
    role: Role = "load"
    target: str | None = None


@dataclass(frozen=True)
class SpeedRamp:
    """Prescribed speed of an inertia: ``speed0`` until ``t0``, linear to ``speed1`` at ``t1``.

    The inertia's motion is imposed (start-up or run-down); the torque needed to impose it
    is reported as ``drive_torque``. Speeds in rad/s of the reference shaft.
    """

    speed0: float
    speed1: float
    t0: float
    t1: float
    target: str | None = None


@dataclass(frozen=True)
class SpeedSeries:
    """Prescribed speed from a uniformly sampled series (a measured drive-side speed), rad/s."""

    time: np.ndarray
    speed: np.ndarray
    target: str | None = None


Source = Constant | Harmonic | Chirp | Series | RandomBand | Impacts
Prescribed = SpeedRamp | SpeedSeries
Excitation = Source | Prescribed


@dataclass
class Encoded:
    """Excitation as arrays for the kernel."""

    sources: np.ndarray  # (n_src, SRC_COLS)
    tables: np.ndarray  # concatenated table samples
    prescribed: np.ndarray  # (N, 6): kind (−1 none), p0..p4
    ptables: np.ndarray  # concatenated prescribed-speed tables
    roles: list[str]
    load_mask: np.ndarray  # sources counted in ``load_torque``


def _target_index(d: Driveline, target: str | None, default: int, what: str) -> int:
    if target is None:
        return default
    names = [i.name for i in d.inertias]
    if target not in names:
        raise ConfigError(f"unknown inertia {target!r}; the driveline has {names}", field=what)
    return names.index(target)


def _uniform(t: np.ndarray, field: str) -> tuple[float, float]:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ConfigError("a series needs at least two samples", field=field)
    dt = np.diff(t)
    if np.any(dt <= 0) or np.ptp(dt) > 1e-6 * dt.mean():
        raise ConfigError("series times must be uniformly spaced and increasing", field=field)
    return float(t[0]), float(dt.mean())


def encode(d: Driveline, excitation: Sequence[Excitation], duration: float) -> Encoded:
    """Encode excitation for the kernel, checking targets and series coverage.

    Parameters
    ----------
    d : Driveline
        The driveline (for inertia names and ratios).
    excitation : sequence
        Torque sources and at most one prescribed speed per inertia.
    duration : float
        Simulated time, s; series must cover ``[0, duration]``.
    """
    n = d.n
    rows: list[list[float]] = []
    tables: list[np.ndarray] = []
    roles: list[str] = []
    toff = 0
    presc = np.full((n, 6), -1.0)
    ptables: list[np.ndarray] = []
    poff = 0
    for k, src in enumerate(excitation):
        field = f"excitation[{k}]"
        if isinstance(src, SpeedRamp | SpeedSeries):
            i = _target_index(d, src.target, d.drive, field + ".target")
            if presc[i, 0] >= 0:
                raise ConfigError("two prescribed speeds on one inertia", field=field)
            if isinstance(src, SpeedRamp):
                if src.t1 < src.t0:
                    raise ConfigError("ramp end t1 must not precede t0", field=field)
                presc[i] = [P_RAMP, src.speed0, src.speed1, src.t0, src.t1, 0.0]
            else:
                t0, dt = _uniform(src.time, field + ".time")
                v = np.asarray(src.speed, dtype=float)
                if v.shape != np.shape(src.time):
                    raise ConfigError("speed and time differ in length", field=field)
                if t0 > 1e-12 or t0 + dt * (v.size - 1) < duration - 1e-9:
                    raise ConfigError(
                        f"speed series covers [{t0}, {t0 + dt * (v.size - 1)}] s, "
                        f"the simulation needs [0, {duration}] s", field=field)
                if not np.all(np.isfinite(v)):
                    raise ConfigError("speed series contains NaN or inf", field=field)
                presc[i] = [P_TABLE, t0, dt, poff, v.size, 0.0]
                ptables.append(v)
                poff += v.size
            continue
        role = src.role
        if role not in ("drive", "load"):
            raise ConfigError(f"role must be 'drive' or 'load', found {role!r}", field=field)
        default = d.drive if role == "drive" else n - 1
        i = _target_index(d, src.target, default, field + ".target")
        sign = 1.0 if role == "drive" else -1.0
        if isinstance(src, RandomBand):
            src = src.realise(duration)
        if isinstance(src, Constant):
            row = [K_CONST, i, sign, src.torque, 0, 0, 0, 0, 0, 0]
        elif isinstance(src, Harmonic):
            row = [K_HARM, i, sign, src.mean, src.amplitude, 2 * math.pi * src.frequency,
                   src.phase, 0, 0, 0]
        elif isinstance(src, Chirp):
            if src.duration <= 0 or src.f0 <= 0 or src.f1 <= 0:
                raise ConfigError("chirp needs positive f0, f1 and duration", field=field)
            kind = K_CHIRP_LIN if src.method == "linear" else K_CHIRP_LOG
            if src.method not in ("linear", "log"):
                raise ConfigError(f"chirp method must be 'linear' or 'log', found "
                                  f"{src.method!r}", field=field)
            row = [kind, i, sign, src.mean, src.amplitude, src.f0, src.f1, src.duration, 0, 0]
        elif isinstance(src, Series):
            t0, dt = _uniform(src.time, field + ".time")
            v = np.asarray(src.torque, dtype=float)
            if v.shape != np.shape(src.time):
                raise ConfigError("torque and time differ in length", field=field)
            if t0 > 1e-12 or t0 + dt * (v.size - 1) < duration - 1e-9:
                raise ConfigError(
                    f"torque series covers [{t0}, {t0 + dt * (v.size - 1)}] s, "
                    f"the simulation needs [0, {duration}] s", field=field)
            if not np.all(np.isfinite(v)):
                raise ConfigError("torque series contains NaN or inf", field=field)
            row = [K_TABLE, i, sign, t0, dt, toff, v.size, 0, 0, 0]
            tables.append(v)
            toff += v.size
        elif isinstance(src, Impacts):
            if src.n < 1 or src.width <= 0 or src.width > 2 * math.pi / src.n:
                raise ConfigError("impacts need n ≥ 1 and 0 < width ≤ 2π/n rad", field=field)
            ratio = d.inertias[i].ratio if src.ratio is None else src.ratio
            row = [K_IMPACT, i, sign, src.mean, src.peak, src.n, src.width, ratio, src.phase, 0]
        else:
            raise ConfigError(f"unknown excitation {type(src).__name__}", field=field)
        rows.append([float(v) for v in row])
        roles.append(role)
    sources = np.array(rows, dtype=float).reshape(-1, SRC_COLS)
    load_mask = np.array([r == "load" for r in roles], dtype=bool)
    return Encoded(
        sources=sources,
        tables=np.concatenate(tables) if tables else np.zeros(1),
        prescribed=presc,
        ptables=np.concatenate(ptables) if ptables else np.zeros(1),
        roles=roles,
        load_mask=load_mask,
    )
