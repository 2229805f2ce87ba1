"""Encoding of a :class:`~sim.driveline.Driveline` into the arrays of the compiled kernel."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim import layout as kn
from sim.driveline import Driveline, Shaft
from sim.errors import ConfigError


@dataclass(frozen=True)
class CompiledModel:
    """Arrays the kernel integrates: referred inertias and shaft parameters."""

    inertia: np.ndarray
    shafts: np.ndarray

    @property
    def n(self) -> int:
        """Number of inertias."""
        return int(self.inertia.size)

    def set_shaft(self, j: int, *, k: float | None = None, c: float | None = None,
                  gap: float | None = None, slip_torque: float | None = None,
                  breakaway_torque: float | None = None, k1: float | None = None) -> None:
        """Change shaft ``j``'s referred parameters in place (SI: N·m/rad, N·m·s/rad, rad,
        N·m, N·m/rad²); the element flags stay. Fitters that integrate the same model with
        new values call this instead of writing the kernel's columns themselves."""
        row = self.shafts[j]
        for col, v in ((kn.P_K, k), (kn.P_C, c), (kn.P_GAP, gap), (kn.P_TS, slip_torque),
                       (kn.P_TB, breakaway_torque), (kn.P_K1, k1)):
            if v is not None:
                row[col] = v

    @property
    def n_state(self) -> int:
        """Length of the continuous state vector."""
        n = self.n
        m = n - 1
        return 2 * n + 3 * m + 1


def shaft_row(s: Shaft, field: str = "shaft") -> np.ndarray:
    """Kernel parameter row of one shaft (validated)."""
    p = np.zeros(kn.N_PARAM)
    flags = 0
    if s.backlash is not None:
        flags |= kn.F_BACKLASH
        if s.freeplay is not None:
            raise ConfigError("backlash cannot be combined with free play in one shaft (a "
                              "dead band and a one-sided gap: give one of them)", field=field)
    if s.freeplay is not None:
        flags |= kn.F_FREEPLAY
    if s.overrun is not None:
        flags |= kn.F_OVERRUN
    if s.slip is not None:
        flags |= kn.F_SLIP
    if s.hardening is not None:
        flags |= kn.F_HARD
    if s.form == "paper":
        flags |= kn.F_PAPER
    elif s.form != "physical":
        raise ConfigError(f"form must be 'physical' or 'paper', found {s.form!r}", field=field)
    k, c = s.k, s.c
    if not (k > 0 and math.isfinite(k)):
        raise ConfigError(f"stiffness must be positive and finite, found {k}", field=field + ".k")
    if c < 0 or not math.isfinite(c):
        raise ConfigError(f"damping must be ≥ 0, found {c}", field=field + ".c")
    p[kn.P_K] = k
    p[kn.P_C] = c
    p[kn.P_GAP] = s.gap_referred
    if p[kn.P_GAP] < 0:
        raise ConfigError("gap must be ≥ 0 rad", field=field + ".gap")
    pitch = s.pitch_referred
    if pitch < 0:
        raise ConfigError("ratchet pitch must be ≥ 0 rad (0 = sprag, inf = paper form)",
                          field=field + ".overrun.pitch")
    p[kn.P_PITCH] = kn.INF_PITCH if math.isinf(pitch) else pitch
    ts, tb = s.slip_torque_referred
    if s.slip is not None:
        if not ts > 0:
            raise ConfigError(f"slip torque must be positive, found {ts}",
                              field=field + ".slip.torque")
        if tb < ts:
            raise ConfigError(f"breakaway torque {tb} must be at least the slip torque {ts}",
                              field=field + ".slip.breakaway")
        if s.form == "physical" and c <= 0:
            raise ConfigError("a slip clutch in series with the shaft spring needs shaft "
                              "damping c > 0 (the slip rate follows from the damper)",
                              field=field + ".c")
    p[kn.P_TS] = ts if math.isfinite(ts) else 0.0
    p[kn.P_TB] = tb if math.isfinite(tb) else 0.0
    p[kn.P_K1] = s.k1_referred
    if p[kn.P_K1] < 0:
        raise ConfigError("hardening k1 must be ≥ 0", field=field + ".hardening.k1")
    if s.hooke is not None:
        if s.elements:
            raise ConfigError("a shaft with a Hooke's joint carries linear segments only; put "
                              "non-linear elements in another shaft", field=field + ".hooke")
        if len(s.segments) < 2:
            raise ConfigError("a Hooke's joint needs a segment before and one after it",
                              field=field + ".segments")
        flags |= kn.F_HOOKE
        (ka, ca), (kb, cb) = s.hooke_sides()
        if ca + cb <= 0:
            raise ConfigError("a shaft with a Hooke's joint needs damping on at least one "
                              "side (the massless node is then a first-order state)",
                              field=field + ".c")
        r = s.hooke.ratio_parameter
        if not (0 < r < 10) or abs(s.hooke.angle) >= math.pi / 2:
            raise ConfigError("joint angle must lie in (−90°, 90°)", field=field + ".hooke.angle")
        p[kn.P_R] = r
        p[kn.P_PHASE] = s.hooke.phase
        p[kn.P_KA], p[kn.P_CA], p[kn.P_KB], p[kn.P_CB] = ka, ca, kb, cb
    p[kn.P_FLAGS] = flags
    return p


def compile_model(d: Driveline) -> CompiledModel:
    """Validate a driveline and build its kernel arrays."""
    inertia = d.inertia_vector
    for i, (v, obj) in enumerate(zip(inertia, d.inertias, strict=True)):
        if not (v > 0 and math.isfinite(v)):
            raise ConfigError(f"inertia must be positive, found {obj.inertia} kg·m² "
                              f"(ratio {obj.ratio})", field=f"inertia[{i}] ({obj.name})")
    rows = [shaft_row(s, field=f"shaft[{j}] ({s.name})") for j, s in enumerate(d.shafts)]
    return CompiledModel(inertia=inertia.astype(float), shafts=np.array(rows))


def fastest_rate(d: Driveline, cm: CompiledModel | None = None) -> float:
    """Largest eigenvalue magnitude of the linearised system (contact, stuck), 1/s.

    Includes the first-order rates of the slip clutch (k/c) and of the Hooke's-joint node.
    """
    m, c, k = d.matrices()
    n = d.n
    minv = np.diag(1.0 / np.diag(m))
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -minv @ k
    a[n:, n:] = -minv @ c
    lam = float(np.max(np.abs(np.linalg.eigvals(a))))
    for s in d.shafts:
        if s.slip is not None and s.c > 0:
            lam = max(lam, s.k / s.c)
        if s.hooke is not None:
            (ka, ca), (kb, cb) = s.hooke_sides()
            r = s.hooke.ratio_parameter
            for q in (r, 1.0 / r, 1.0):
                den = ca + q * q * cb
                if den > 0:
                    lam = max(lam, (ka + q * q * kb) / den)
    return lam
