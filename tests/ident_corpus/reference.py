"""Truth models of the corpus: driveline motion computed without ``sim`` or ``ident``.

Two independent paths, both referred to the p.t.o. shaft (MODEL.md section 1) and both
written from the model description, not from the project's code:

* :class:`LinearChain` — a chain of N inertias with linear shafts (MODEL.md sections 2 and
  5), a governed engine ``T_e = T0 − g·(ω_e − ω̄)`` on one inertia, a measured machine load
  ``T_L(t) = T0 + Σ a_j·cos(Ω_j·t + φ_j)`` on the last one and constant loads elsewhere.
  The system is linear and time-invariant, so the motion that starts in its quasi-steady
  state is given in closed form, component by component, from the complex receptance
  ``(−Ω²·M + iΩ·C + K)⁻¹``: exact to rounding at every instant (used for the linear and the
  three-inertia cases, and for the long records).
* :class:`HybridTwoInertia` — the two-inertia model (eqs. 1-2) with a non-linear shaft law
  and the same governed engine, integrated by :func:`scipy.integrate.solve_ivp` (DOP853,
  ``rtol = 1e-8``) as a hybrid system: inside each region of the law (contact, free flight,
  overrun, stick, slip, ElastoBacklash sub-regions) the field is smooth; terminal events stop
  the integration on the region boundaries, a dense scan catches boundaries crossed and
  re-crossed within one solver step, and the region entered is classified from the state a
  nanosecond later. The torque laws themselves are the hybrid automata of
  ``tests/sim/reference_models.py`` (physical forms of MODEL.md section 3: ElastoBacklash
  backlash, free play + overrun, overrun clutch of pitch p = 0 and p = ∞, physical slip
  clutch, hardening spring ``k·y + ½·k1·y·|y| + c·ẏ``); that module imports nothing of
  ``sim`` either. Its own two-inertia integrator is not used (it has no state-dependent
  drive); the one here carries the governor.

State of the hybrid integration: ``[y, ẏ, φ2, w2, z]`` with ``y = θ1 − θ2`` the twist,
``φ2 = θ2 − ω̄·t`` and ``w2 = ω2 − ω̄`` the machine's deviation from the mean motion (so that
the tolerance is not spent on the large absolute angle) and ``z`` the law's memory.
"""

from __future__ import annotations

import importlib.util
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import linalg
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

RTOL = 1e-8
#: absolute tolerances of [y, ẏ, φ2, w2, z] (rad, rad/s)
ATOL = np.array([1e-11, 1e-9, 1e-10, 1e-9, 1e-11])
#: look-ahead (s) used to classify the region entered at a switching point
DELTA = 1e-9
#: grid (s) on which each integration segment is scanned for missed boundary crossings
SCAN_DT = 1e-4
#: samples per chunk of the closed-form evaluation (memory bound)
CHUNK = 20000

REFERENCE_MODELS = Path(__file__).resolve().parents[1] / "sim" / "reference_models.py"


def reference_models():
    """``tests/sim/reference_models.py`` loaded by path (``tests/sim`` is no package)."""
    name = "_ident_corpus_reference_models"
    mod = sys.modules.get(name)
    if mod is None:
        spec = importlib.util.spec_from_file_location(name, REFERENCE_MODELS)
        assert spec is not None and spec.loader is not None
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
    return mod


# --------------------------------------------------------------------------------------------
# excitation
# --------------------------------------------------------------------------------------------
@dataclass
class Multisine:
    """``mean + Σ amp_j·cos(2π·freq_j·t + phase_j)`` (N·m); non-commensurate frequencies
    with random phases give a non-periodic, band-limited random load."""

    mean: float
    freq_hz: np.ndarray
    amp: np.ndarray
    phase: np.ndarray

    def __post_init__(self) -> None:
        self.freq_hz = np.asarray(self.freq_hz, dtype=float)
        self.amp = np.asarray(self.amp, dtype=float)
        self.phase = np.asarray(self.phase, dtype=float)
        self._w = 2.0 * np.pi * self.freq_hz

    def __call__(self, t: float) -> float:
        return self.mean + float(self.amp @ np.cos(self._w * t + self.phase))

    def values(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        out = np.empty(t.size)
        for a in range(0, t.size, CHUNK):
            tt = t[a:a + CHUNK]
            out[a:a + CHUNK] = self.mean + np.cos(np.outer(tt, self._w) + self.phase) @ self.amp
        return out

    def derivatives(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Value, first and second time derivative at times t."""
        t = np.asarray(t, dtype=float)
        v, d1, d2 = (np.empty(t.size) for _ in range(3))
        w = self._w
        for a in range(0, t.size, CHUNK):
            x = np.outer(t[a:a + CHUNK], w) + self.phase
            co, si = np.cos(x), np.sin(x)
            v[a:a + CHUNK] = self.mean + co @ self.amp
            d1[a:a + CHUNK] = -(si @ (self.amp * w))
            d2[a:a + CHUNK] = -(co @ (self.amp * w * w))
        return v, d1, d2

    def hermite(self, t0: float, t1: float, h: float = 2e-3) -> QuinticTable:
        """A fast scalar evaluator on [t0, t1] (quintic Hermite on a grid of step h)."""
        n = int(math.ceil((t1 - t0) / h)) + 1
        grid = t0 + h * np.arange(n + 1)
        v, d1, d2 = self.derivatives(grid)
        return QuinticTable(t0, h, v, d1 * h, d2 * h * h)

    def scaled(self, factor: float, mean: float | None = None) -> Multisine:
        return Multisine(self.mean if mean is None else mean, self.freq_hz,
                         self.amp * factor, self.phase)


class QuinticTable:
    """Piecewise quintic Hermite interpolant of a function from its value, first and second
    derivative on a uniform grid (C² and within h⁶·max|f⁽⁶⁾|/46080 of the function: for the
    corpus loads, h = 2 ms, below 1e-6 N·m). Scalar evaluation costs about 1 µs, against
    15 µs for the 55-component sum, which is what the ODE right-hand side needs."""

    def __init__(self, t0: float, h: float, f: np.ndarray, d: np.ndarray, s: np.ndarray):
        f0, f1, d0, d1, s0, s1 = f[:-1], f[1:], d[:-1], d[1:], s[:-1], s[1:]
        df = f1 - f0
        a3 = 10.0 * df - 6.0 * d0 - 4.0 * d1 - (3.0 * s0 - s1) / 2.0
        a4 = -15.0 * df + 8.0 * d0 + 7.0 * d1 + (3.0 * s0 - 2.0 * s1) / 2.0
        a5 = 6.0 * df - 3.0 * (d0 + d1) - (s0 - s1) / 2.0
        self.t0, self.h, self.n = t0, h, f0.size
        self.coef = list(zip(f0.tolist(), d0.tolist(), (s0 / 2.0).tolist(), a3.tolist(),
                             a4.tolist(), a5.tolist(), strict=True))

    def __call__(self, t: float) -> float:
        x = (t - self.t0) / self.h
        i = min(max(int(x), 0), self.n - 1)
        u = x - i
        c0, c1, c2, c3, c4, c5 = self.coef[i]
        return c0 + u * (c1 + u * (c2 + u * (c3 + u * (c4 + u * c5))))


# --------------------------------------------------------------------------------------------
# linear chain, closed form
# --------------------------------------------------------------------------------------------
@dataclass
class LinearChain:
    """N inertias, N − 1 linear shafts; engine (governed) on ``engine``; measured load on the
    last inertia; constant ``front_load`` on inertia 0 when the engine is not inertia 0.

    The engine's mean torque equals the sum of the mean loads, so the mean speed is ω̄.
    Shaft j joins inertias j and j + 1; its twist is θ_j − θ_{j+1}... written for a chain
    whose drive sits at ``engine``: shafts left of it carry the front load, right of it the
    rear load.
    """

    inertias: list[float]
    k: list[float]
    c: list[float]
    engine: int
    g: float
    omega: float
    load: Multisine
    front_load: float = 0.0

    @property
    def n(self) -> int:
        return len(self.inertias)

    def matrices(self, with_governor: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = self.n
        m = np.diag(np.asarray(self.inertias, dtype=float))
        kk = np.zeros((n, n))
        cc = np.zeros((n, n))
        for j, (kj, cj) in enumerate(zip(self.k, self.c, strict=True)):
            for mat, v in ((kk, kj), (cc, cj)):
                mat[j, j] += v
                mat[j + 1, j + 1] += v
                mat[j, j + 1] -= v
                mat[j + 1, j] -= v
        if with_governor:
            cc[self.engine, self.engine] += self.g
        return m, cc, kk

    def static_twists(self) -> np.ndarray:
        """Mean twist θ_j − θ_{j+1} of each shaft (rad)."""
        tw = np.zeros(self.n - 1)
        for j in range(self.n - 1):
            # shaft right of the engine carries the rear load, left of it the front load
            tw[j] = self.load.mean / self.k[j] if j >= self.engine else -self.front_load / self.k[j]
        return tw

    def natural_frequencies_hz(self) -> np.ndarray:
        """Undamped natural frequencies of the free chain (rigid-body mode removed): the
        eigenvalues of K·φ = ω²·M·φ; the governor (a damper to ground) does not enter."""
        m, _c, kk = self.matrices(with_governor=False)
        w2 = linalg.eigh(kk, m, eigvals_only=True)
        w2 = np.sort(w2)[1:]
        return np.sqrt(np.clip(w2, 0.0, None)) / (2.0 * np.pi)

    def _receptance(self) -> np.ndarray:
        """Complex angle amplitudes (n, J) of every inertia per load component."""
        m, cc, kk = self.matrices()
        w = 2.0 * np.pi * self.load.freq_hz
        out = np.empty((self.n, w.size), dtype=complex)
        f = np.zeros(self.n, dtype=complex)
        for j, wj in enumerate(w):
            f[:] = 0.0
            f[-1] = -self.load.amp[j] * np.exp(1j * self.load.phase[j])
            out[:, j] = np.linalg.solve(-wj * wj * m + 1j * wj * cc + kk, f)
        return out

    def motion(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """Angle deviations ``phi`` (n, N: θ_i − ω̄·t − static offset) and speeds ``omega``
        (n, N) at times t; ``twist``/``twist_rate``/``torque`` (N−1, N) of every shaft."""
        t = np.asarray(t, dtype=float)
        a = self._receptance()
        w = 2.0 * np.pi * self.load.freq_hz
        ar, ai = np.real(a), np.imag(a)
        # Re(A·e^{iΩt}) = Ar·cos − Ai·sin;  Re(iΩ·A·e^{iΩt}) = −Ω·Ai·cos − Ω·Ar·sin
        phi = np.empty((self.n, t.size))
        dphi = np.empty((self.n, t.size))
        for s in range(0, t.size, CHUNK):
            x = np.outer(w, t[s:s + CHUNK])  # (J, chunk)
            co, si = np.cos(x), np.sin(x)
            phi[:, s:s + CHUNK] = ar @ co - ai @ si
            dphi[:, s:s + CHUNK] = -(ai * w) @ co - (ar * w) @ si
        st = self.static_twists()
        tw = phi[:-1] - phi[1:] + st[:, None]
        twr = dphi[:-1] - dphi[1:]
        tq = np.asarray(self.k)[:, None] * tw + np.asarray(self.c)[:, None] * twr
        return {"phi": phi, "omega": dphi + self.omega, "twist": tw, "twist_rate": twr,
                "torque": tq}

    def initial_two_inertia_state(self) -> np.ndarray:
        """[y, ẏ, φ2, w2, 0] of a two-inertia chain at t = 0 (start of a hybrid run)."""
        assert self.n == 2
        mo = self.motion(np.array([0.0]))
        return np.array([mo["twist"][0, 0], mo["twist_rate"][0, 0], mo["phi"][1, 0],
                         mo["omega"][1, 0] - self.omega, 0.0])


# --------------------------------------------------------------------------------------------
# hybrid two-inertia model with a governed engine
# --------------------------------------------------------------------------------------------
@dataclass
class HybridSolution:
    """Piecewise dense solution: segments (t0, t1, dense, mode)."""

    model: HybridTwoInertia
    segments: list = field(default_factory=list)
    switches: list = field(default_factory=list)

    def state(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """States (5, N) and the segment index of each time."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        starts = np.array([s[0] for s in self.segments])
        idx = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(self.segments) - 1)
        out = np.empty((5, t.size))
        order = np.argsort(idx, kind="stable")
        bounds = np.searchsorted(idx[order], np.arange(len(self.segments) + 1))
        for si in range(len(self.segments)):
            sel = order[bounds[si]:bounds[si + 1]]
            if sel.size:
                out[:, sel] = self.segments[si][2](t[sel])
        return out, idx

    def channels(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """Twist, shaft torque, speeds and the machine angle deviation at times t, and the
        region label of each sample."""
        x, idx = self.state(t)
        law = self.model.law
        tq = np.empty(x.shape[1])
        modes = np.empty(x.shape[1], dtype=object)
        for si in np.unique(idx):
            sel = idx == si
            mode = self.segments[si][3]
            v = law.torque(x[0, sel], x[1, sel], x[4, sel], mode)[0]
            tq[sel] = np.broadcast_to(np.asarray(v, dtype=float), (int(sel.sum()),))
            modes[sel] = mode
        om = self.model.omega
        return {"twist": x[0], "twist_rate": x[1], "phi2": x[2], "omega2": x[3] + om,
                "omega1": x[3] + x[1] + om, "z": x[4], "torque": tq, "mode": modes}

    def machine_angle(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(θ2 − ω̄·t, ω2) at times t."""
        x, _ = self.state(t)
        return x[2], x[3] + self.model.omega


@dataclass
class HybridTwoInertia:
    """I1·ω1' = T_e − T_r, I2·ω2' = T_r − T_L(t), T_e = t0e − g·(ω1 − ω̄)."""

    i1: float
    i2: float
    law: object
    g: float
    omega: float
    t0e: float
    load: Multisine

    def field(self, t: float, x: np.ndarray, mode: str) -> list[float]:
        y, yd, _p2, w2, z = x
        tr, zd = self.law.torque(y, yd, z, mode)
        te = self.t0e - self.g * (w2 + yd)
        a1 = (te - tr) / self.i1
        a2 = (tr - self._load(t)) / self.i2
        return [yd, a1 - a2, w2, a2, zd]

    def _settle(self, t: float, x: np.ndarray, mode: str) -> tuple[str, np.ndarray]:
        law = self.law
        for _ in range(20):
            f = np.asarray(self.field(t, x, mode))
            xa = x + DELTA * f
            new = law.classify(xa[0], xa[1], xa[4], mode)
            if new == mode:
                break
            mode = new
            x = x.copy()
            x[4] = law.project(mode, x[0], x[4])
        return mode, x

    @staticmethod
    def _scan(dense, evs, t0: float, t1: float) -> tuple[int, float] | None:
        n = max(2, int(math.ceil((t1 - t0) / SCAN_DT)) + 1)
        grid = np.linspace(t0, t1, n)
        keep = (grid > t0 + 1e-7) & (grid < t1 - 1e-9)
        if not keep.any():
            return None
        x = dense(grid)
        found = None
        for i, (_tag, g, d) in enumerate(evs):
            v = d * np.asarray(g(x[0], x[1], x[4]), dtype=float)
            bad = np.nonzero(keep & (v > 0.0))[0]
            if bad.size == 0:
                continue
            j = int(bad[0])

            def h(tt, g=g):
                xx = dense(tt)
                return float(g(xx[0], xx[1], xx[4]))

            tr = brentq(h, grid[j - 1], grid[j], xtol=1e-14, rtol=4 * np.finfo(float).eps)
            if found is None or tr < found[1]:
                found = (i, tr)
        return found

    def solve(self, x0: np.ndarray, t_end: float, max_segments: int = 200000) -> HybridSolution:
        rm = reference_models()
        self._load = self.load.hermite(0.0, t_end)
        law = self.law
        x = np.array(x0, dtype=float)
        mode = law.classify(x[0], x[1], x[4], "stick" if isinstance(law, rm.SlipLaw) else "")
        mode, x = self._settle(0.0, x, mode)
        sol = HybridSolution(model=self)
        t = 0.0
        stalls = 0
        while t < t_end:
            if len(sol.segments) > max_segments:
                raise RuntimeError("hybrid reference: too many switching points")
            evs = law.events(mode)
            funcs = []
            for _tag, g, d in evs:
                def ev(tt, xx, g=g):
                    return g(xx[0], xx[1], xx[4])
                ev.terminal = True
                ev.direction = d
                funcs.append(ev)

            def rhs(tt, xx, mode=mode):
                return self.field(tt, xx, mode)

            r = solve_ivp(rhs, (t, t_end), x, method="DOP853", rtol=RTOL, atol=ATOL,
                          events=funcs or None, dense_output=True)
            if r.status < 0:
                raise RuntimeError(r.message)
            best, te, xe = None, math.inf, None
            if r.status == 1:
                for i, (tev, yev) in enumerate(zip(r.t_events, r.y_events, strict=True)):
                    if len(tev) and tev[0] < te:
                        best, te, xe = i, float(tev[0]), np.array(yev[0])
            missed = self._scan(r.sol, evs, t, float(r.t[-1]))
            if missed is not None and missed[1] < te:
                best, te = missed
                xe = r.sol(te)
            sol.segments.append((t, te if best is not None else float(r.t[-1]), r.sol, mode))
            if best is None:
                break
            stalls = stalls + 1 if te - t < 1e-12 else 0
            if stalls > 50:
                raise RuntimeError(f"hybrid reference stalls at t={t} in {mode}")
            tag = evs[best][0]
            xe[4] = law.jump(tag, xe[0], xe[1], xe[4])
            mode, xe = self._settle(te, xe, mode)
            sol.switches.append((te, tag, mode))
            t, x = te, xe
        return sol


def static_twist_hardening(k: float, k1: float, torque: float) -> float:
    """Twist y ≥ 0 with k·y + ½·k1·y² = torque (hardening spring, positive torque)."""
    if k1 == 0.0:
        return torque / k
    return (-k + math.sqrt(k * k + 2.0 * k1 * torque)) / k1
