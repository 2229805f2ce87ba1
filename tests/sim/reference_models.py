"""Independent reference solutions for the simulator tests (``tests/sim``).

A plain Python/NumPy re-derivation of the torque laws of MODEL.md section 3 and of the
Hooke's-joint equations (29)-(33) of section 4, integrated with
:func:`scipy.integrate.solve_ivp` (DOP853, ``rtol=1e-10``, ``atol=1e-12``).  Nothing here
imports ``sim``: the laws are written again from the model description so that a mistake in
the compiled kernel cannot hide in the reference.

Discontinuous laws are integrated as *hybrid* systems.  Each law splits the state space into
regions (free flight, contact, stick, slip, ...) inside which its right-hand side is smooth.
Inside a segment the formula of the current region is used even slightly beyond the region,
so that the integrator sees a smooth field; ``solve_ivp`` events stop the integration exactly
on the region boundaries (contact, separation, slip start, stick, ratchet tooth); the region
entered is classified from the state a nanosecond later and the integration restarts.  State
jumps (a ratchet tooth passing) are applied at the event.  The reference is therefore accurate
to the solver tolerance across switching points, unlike a fixed-step integrator.

Readings of MODEL.md adopted here (each one stated in the table of section 3):

* physical contacts (backlash, free play, overrun clutch) follow the Modelica
  ``ElastoBacklash`` rule: with spring torque τc (measured from the contact point) and damper
  torque τd = c·ẏ, the contact transmits 0 when τc + τd would pull and τc + min(τc, τd)
  otherwise (mirrored on the negative side) -- this is what makes "no torque jump at contact"
  and "contacts never pull" hold;
* the overrun clutch with pitch p: the engagement angle (memory) ``z`` is constant while the
  spring is engaged; p = ∞ never moves it; p = 0 (sprag) makes it follow the twist while the
  twist decreases below it (``ż = ẏ``) and re-engages as soon as ẏ turns positive; a finite p
  moves it down by one tooth each time the twist runs a further p below it;
* the physical slip clutch: spring (and damper) in series with a friction clutch; while
  slipping the transmitted torque is ±T_s and the slip rate follows from the damper,
  ṡ = ẏ + (τc ∓ T_s)/c; it starts to slip when the stuck torque exceeds the breakaway torque
  and re-sticks when the slip rate reaches zero;
* the paper's slip clutch (eqs. 24-25) literally: k·y + c·ẏ for |y| < y_s = T_s/k, T_s·sign y
  elsewhere, no memory.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

RTOL = 1e-10
ATOL = 1e-12
#: look-ahead (s) used to classify the region entered at a switching point
DELTA = 1e-9
#: angles (rad) this close to a switching angle count as on it (sprag re-engagement)
EPS_ANGLE = 1e-13
#: grid (s) on which each integration segment is scanned for missed boundary crossings
SCAN_DT = 5e-5

EventFn = Callable[[float, float, float], float]  # (y, ydot, z) -> value


# --------------------------------------------------------------------------------------------
# spring characteristics
# --------------------------------------------------------------------------------------------
def spring(u: float, k: float, k1: float, paper: bool) -> float:
    """Elastic torque: physical k·u + ½·k1·u·|u| (tangent k + k1·|u|), paper (k + k1·u)·u."""
    if paper:
        return (k + k1 * u) * u
    return k * u + 0.5 * k1 * u * abs(u)


def potential(u: float, k: float, k1: float, paper: bool) -> float:
    """Elastic energy, the integral of :func:`spring` from 0 to u."""
    if paper:
        return 0.5 * k * u * u + k1 * u**3 / 3.0
    return 0.5 * k * u * u + k1 * abs(u) ** 3 / 6.0


# --------------------------------------------------------------------------------------------
# shaft laws as hybrid automata
# --------------------------------------------------------------------------------------------
class Law:
    """A shaft torque law T(y, ẏ, z, mode) with an optional internal state z.

    Subclasses define :meth:`torque` (returns ``(T, ż)``), :meth:`events` (the boundaries of
    the region ``mode`` as ``(tag, g(y, ẏ, z), direction)``, the region being where g stays
    on the side it leaves in ``direction``), :meth:`classify` and optionally :meth:`jump`,
    :meth:`project` and :meth:`potential`.
    """

    def torque(self, y: float, yd: float, z: float, mode: str) -> tuple[float, float]:
        raise NotImplementedError

    def events(self, mode: str) -> list[tuple[str, EventFn, int]]:
        return []

    def classify(self, y: float, yd: float, z: float, prev: str) -> str:
        return "smooth"

    def jump(self, tag: str, y: float, yd: float, z: float) -> float:
        return z

    def project(self, mode: str, y: float, z: float) -> float:
        return z

    def potential(self, y: float, z: float) -> float:
        raise NotImplementedError


@dataclass
class Smooth(Law):
    """Linear spring-damper or hardening spring (no switching)."""

    k: float
    c: float
    k1: float = 0.0
    paper: bool = False

    def torque(self, y, yd, z, mode):
        return spring(y, self.k, self.k1, self.paper) + self.c * yd, 0.0

    def potential(self, y, z):
        return potential(y, self.k, self.k1, self.paper)


def _contact_sub(tc: float, td: float, side: int) -> str:
    """Modelica ElastoBacklash sub-region on the positive (side 1) or negative (−1) side."""
    if side > 0:
        if tc + td <= 0.0:
            return "zero"
        return "double" if td >= tc else "sum"
    if tc + td >= 0.0:
        return "zero"
    return "double" if td <= tc else "sum"


def _contact_torque(tc: float, td: float, sub: str) -> float:
    if sub == "zero":
        return 0.0
    if sub == "double":
        return 2.0 * tc
    return tc + td


def _contact_events(side: int, tcf: EventFn, tdf: EventFn, sub: str) -> list:
    s = side
    if sub == "sum":
        return [("zero", lambda y, yd, z: tcf(y, yd, z) + tdf(y, yd, z), -s),
                ("double", lambda y, yd, z: tdf(y, yd, z) - tcf(y, yd, z), s)]
    if sub == "double":
        return [("sum", lambda y, yd, z: tdf(y, yd, z) - tcf(y, yd, z), -s)]
    return [("sum", lambda y, yd, z: tcf(y, yd, z) + tdf(y, yd, z), s)]


@dataclass
class BacklashLaw(Law):
    """Symmetric dead band of half-width g (eqs. 26-27; physical: ElastoBacklash rule)."""

    k: float
    c: float
    gap: float
    k1: float = 0.0
    paper: bool = False

    def _tc(self, y: float, side: int) -> float:
        if self.paper:
            return spring(y, self.k, self.k1, True)
        return spring(y - side * self.gap, self.k, self.k1, False)

    def torque(self, y, yd, z, mode):
        if mode == "free":
            return 0.0, 0.0
        side = 1 if mode[0] == "p" else -1
        tc = self._tc(y, side)
        if self.paper:
            return tc + self.c * yd, 0.0
        return _contact_torque(tc, self.c * yd, mode[2:]), 0.0

    def events(self, mode):
        g = self.gap
        if mode == "free":
            return [("contact+", lambda y, yd, z: y - g, 1),
                    ("contact-", lambda y, yd, z: y + g, -1)]
        side = 1 if mode[0] == "p" else -1
        ev = [("free", lambda y, yd, z: y - side * g, -side)]
        if not self.paper:
            ev += _contact_events(side, lambda y, yd, z: self._tc(y, side),
                                  lambda y, yd, z: self.c * yd, mode[2:])
        return ev

    def classify(self, y, yd, z, prev):
        if abs(y) <= self.gap:
            return "free"
        side = 1 if y > 0 else -1
        pre = "p" if side > 0 else "n"
        if self.paper:
            return pre + "-contact"
        return pre + "-" + _contact_sub(self._tc(y, side), self.c * yd, side)

    def potential(self, y, z):
        g = self.gap
        if abs(y) <= g:
            return 0.0
        side = 1.0 if y > 0 else -1.0
        if self.paper:
            return (potential(y, self.k, self.k1, True)
                    - potential(side * g, self.k, self.k1, True))
        return potential(y - side * g, self.k, self.k1, False)


@dataclass
class OneSidedLaw(Law):
    """Free play γ0 and/or overrun clutch of pitch p (eqs. 18-23).

    ``pitch=None`` means no overrun clutch (free play alone, no memory); ``math.inf`` the
    paper's unilateral contact with the whole angle remembered; ``0`` a sprag; finite > 0 a
    ratchet.  z is the engagement angle (ratchet memory); the spring twist is u = y − z.
    """

    k: float
    c: float
    gap: float = 0.0
    pitch: float | None = math.inf
    k1: float = 0.0
    paper: bool = False

    @property
    def sprag(self) -> bool:
        return (not self.paper) and self.pitch == 0.0

    @property
    def ratchet(self) -> bool:
        return (not self.paper) and self.pitch is not None and 0.0 < self.pitch < math.inf

    def _tc(self, y: float, z: float) -> float:
        u = y - z
        if self.paper:
            return spring(u, self.k, self.k1, True)
        return spring(u - self.gap, self.k, self.k1, False)

    def torque(self, y, yd, z, mode):
        if mode == "overrun":
            return 0.0, yd
        if mode == "free":
            return 0.0, 0.0
        tc = self._tc(y, z)
        if self.paper:
            return tc + self.c * yd, 0.0
        return _contact_torque(tc, self.c * yd, mode), 0.0

    def events(self, mode):
        g = self.gap
        if mode == "overrun":
            return [("engage", lambda y, yd, z: yd, 1)]
        if mode == "free":
            ev = [("contact", lambda y, yd, z: y - z - g, 1)]
            if self.sprag:
                ev.append(("overrun", lambda y, yd, z: y - z, -1))
            if self.ratchet:
                p = self.pitch
                ev.append(("tooth", lambda y, yd, z: y - z + p, -1))
            return ev
        ev = [("free", lambda y, yd, z: y - z - g, -1)]
        if not self.paper:
            ev += _contact_events(1, lambda y, yd, z: self._tc(y, z),
                                  lambda y, yd, z: self.c * yd, mode)
        return ev

    def jump(self, tag, y, yd, z):
        if tag == "tooth":
            return z - self.pitch
        return z

    def project(self, mode, y, z):
        return y if mode == "overrun" else z

    def classify(self, y, yd, z, prev):
        u = y - z
        if self.sprag:
            # u is held at 0 while overrunning; within EPS_ANGLE it counts as 0 and the
            # sign of the twist rate decides (overrun while ẏ < 0, engaged otherwise)
            if prev == "overrun" and yd < 0.0:
                return "overrun"
            if u < -EPS_ANGLE or (u <= EPS_ANGLE and yd < 0.0):
                return "overrun"
            if u <= EPS_ANGLE:
                # re-engages at once: the free play or the spring (from u = 0) takes over
                return "free" if self.gap > 0.0 else "double"
        if u <= self.gap:
            return "free"
        if self.paper:
            return "contact"
        return _contact_sub(self._tc(y, z), self.c * yd, 1)

    def potential(self, y, z):
        u = y - z
        if u <= self.gap:
            return 0.0
        if self.paper:
            return (potential(u, self.k, self.k1, True)
                    - potential(self.gap, self.k, self.k1, True))
        return potential(u - self.gap, self.k, self.k1, False)


@dataclass
class SlipLaw(Law):
    """Overload slip clutch (eqs. 24-25); physical: friction clutch in series, z = slip."""

    k: float
    c: float
    ts: float
    tb: float | None = None
    k1: float = 0.0
    paper: bool = False

    @property
    def breakaway(self) -> float:
        return self.ts if self.tb is None else self.tb

    @property
    def ys(self) -> float:
        return self.ts / self.k

    def _stuck(self, y: float, yd: float, z: float) -> float:
        return spring(y - z, self.k, self.k1, False) + self.c * yd

    def _sdot(self, y: float, yd: float, z: float, sign: float) -> float:
        return yd + (spring(y - z, self.k, self.k1, False) - sign * self.ts) / self.c

    def torque(self, y, yd, z, mode):
        if self.paper:
            if mode == "in":
                return spring(y, self.k, self.k1, True) + self.c * yd, 0.0
            return (self.ts if mode == "pos" else -self.ts), 0.0
        if mode == "stick":
            return self._stuck(y, yd, z), 0.0
        sign = 1.0 if mode == "slip+" else -1.0
        return sign * self.ts, self._sdot(y, yd, z, sign)

    def events(self, mode):
        if self.paper:
            ys = self.ys
            if mode == "in":
                return [("pos", lambda y, yd, z: y - ys, 1), ("neg", lambda y, yd, z: y + ys, -1)]
            if mode == "pos":
                return [("in", lambda y, yd, z: y - ys, -1)]
            return [("in", lambda y, yd, z: y + ys, 1)]
        tb = self.breakaway
        if mode == "stick":
            return [("slip+", lambda y, yd, z: self._stuck(y, yd, z) - tb, 1),
                    ("slip-", lambda y, yd, z: self._stuck(y, yd, z) + tb, -1)]
        if mode == "slip+":
            return [("stick", lambda y, yd, z: self._sdot(y, yd, z, 1.0), -1)]
        return [("stick", lambda y, yd, z: self._sdot(y, yd, z, -1.0), 1)]

    def classify(self, y, yd, z, prev):
        if self.paper:
            if y >= self.ys:
                return "pos"
            if y <= -self.ys:
                return "neg"
            return "in"
        if prev == "slip+":
            return "slip+" if self._sdot(y, yd, z, 1.0) > 0.0 else "stick"
        if prev == "slip-":
            return "slip-" if self._sdot(y, yd, z, -1.0) < 0.0 else "stick"
        t = self._stuck(y, yd, z)
        if t > self.breakaway:
            return "slip+"
        if t < -self.breakaway:
            return "slip-"
        return "stick"

    def potential(self, y, z):
        if self.paper:
            ys = self.ys
            if abs(y) < ys:
                return 0.5 * self.k * y * y
            return 0.5 * self.k * ys * ys + self.ts * (abs(y) - ys)
        return potential(y - z, self.k, self.k1, False)


# --------------------------------------------------------------------------------------------
# the two-inertia driveline (eqs. 1-2) with one shaft law, as a hybrid system
# --------------------------------------------------------------------------------------------
@dataclass
class Solution:
    """Piecewise dense solution of a hybrid reference integration."""

    segments: list = field(default_factory=list)  # (t0, t1, dense, mode)
    switches: list = field(default_factory=list)  # (t, tag, new mode)
    model: TwoInertia | None = None

    def state(self, t: np.ndarray) -> tuple[np.ndarray, list[str]]:
        """States (5, n) and the region at each time."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.empty((5, t.size))
        modes = [""] * t.size
        starts = np.array([s[0] for s in self.segments])
        idx = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(self.segments) - 1)
        for si in np.unique(idx):
            sel = np.nonzero(idx == si)[0]
            t0, t1, dense, mode = self.segments[si]
            out[:, sel] = dense(t[sel])
            for i in sel:
                modes[i] = mode
        return out, modes

    def frame(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """Channels named as the simulator's frame columns (2-inertia, shaft ``pto``)."""
        x, modes = self.state(t)
        assert self.model is not None
        law = self.model.law
        y, yd, th2, w2, z = x
        torque = np.array([law.torque(y[i], yd[i], z[i], modes[i])[0] for i in range(y.size)])
        return {
            "time": np.asarray(t, dtype=float),
            "twist": y,
            "twist_rate": yd,
            "angle_machine": th2,
            "angle_tractor": th2 + y,
            "speed_machine": w2,
            "speed_tractor": w2 + yd,
            "z": z,
            "torque": torque,
            "mode": np.array(modes),
        }


@dataclass
class TwoInertia:
    """I1·θ1'' + T_r = T1(t), I2·θ2'' − T_r = −T2(t) with a hybrid shaft law.

    State ``[y, ẏ, θ2, ω2, z]`` (twist and its rate are integrated directly so that their
    tolerance is not swamped by the large absolute angles).
    """

    i1: float
    i2: float
    law: Law
    drive: Callable[[float], float]
    load: Callable[[float], float]

    def field(self, t: float, x: np.ndarray, mode: str) -> list[float]:
        y, yd, _th2, w2, z = x
        tr, zd = self.law.torque(y, yd, z, mode)
        a1 = (self.drive(t) - tr) / self.i1
        a2 = (tr - self.load(t)) / self.i2
        return [yd, a1 - a2, w2, a2, zd]

    def _settle(self, t: float, x: np.ndarray, mode: str) -> tuple[str, np.ndarray]:
        """Classify the region entered at (t, x): look DELTA ahead with the current field,
        repeat with the new region's own field until the region is self-consistent."""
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

    def _scan(self, dense, evs, t0: float, t1: float) -> tuple[int, float] | None:
        """First crossing of a region boundary missed between solver steps, or None."""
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
            tr = brentq(h, grid[j - 1], grid[j], xtol=1e-15, rtol=4 * np.finfo(float).eps)
            if found is None or tr < found[1]:
                found = (i, tr)
        return found

    def solve(self, x0: list[float] | np.ndarray, t_end: float, mode: str | None = None,
              max_segments: int = 20000) -> Solution:
        """Integrate from t = 0 to ``t_end`` through every switching point."""
        law = self.law
        x = np.array(x0, dtype=float)
        if mode is None:
            mode = law.classify(x[0], x[1], x[4], "stick" if isinstance(law, SlipLaw) else "")
        mode, x = self._settle(0.0, x, mode)
        sol = Solution(model=self)
        t = 0.0
        stalls = 0
        while t < t_end:
            if len(sol.segments) > max_segments:
                raise RuntimeError("reference integration: too many switching points")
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
            # earliest event reported by solve_ivp
            best, te, xe = None, math.inf, None
            if r.status == 1:
                for i, (tev, yev) in enumerate(zip(r.t_events, r.y_events, strict=True)):
                    if len(tev) and tev[0] < te:
                        best, te, xe = i, float(tev[0]), np.array(yev[0])
            # solve_ivp only compares the signs at the ends of its (long) steps, so a
            # boundary crossed and re-crossed within one step goes unnoticed: scan the
            # dense output on a fine grid for excursions out of the region
            missed = self._scan(r.sol, evs, t, float(r.t[-1]))
            if missed is not None and missed[1] < te:
                best, te = missed
                xe = r.sol(te)
            sol.segments.append((t, te if best is not None else float(r.t[-1]), r.sol, mode))
            if best is None:
                break
            stalls = stalls + 1 if te - t < 1e-12 else 0
            if stalls > 50:
                raise RuntimeError(f"reference integration stalls at t={t} in {mode}")
            tag = evs[best][0]
            xe[4] = law.jump(tag, xe[0], xe[1], xe[4])
            mode, xe = self._settle(te, xe, mode)
            sol.switches.append((te, tag, mode))
            t, x = te, xe
        return sol


# --------------------------------------------------------------------------------------------
# Hooke's joint (MODEL.md section 4, eqs. 29-33)
# --------------------------------------------------------------------------------------------
def joint_output(theta_in: float | np.ndarray, r: float) -> np.ndarray:
    """Continuous solution of tan θ_out = r·tan θ_in (θ_out − θ_in stays small)."""
    th = np.asarray(theta_in, dtype=float)
    return np.arctan(r * np.tan(th)) + np.pi * np.round(th / np.pi)


def joint_ratio(theta_in: float | np.ndarray, r: float) -> np.ndarray:
    """ω_out/ω_in = r / (1 − (1 − r²)·sin²θ_in) (eqs. 29-30; r = cos δ for one joint)."""
    s = np.sin(np.asarray(theta_in, dtype=float))
    return r / (1.0 - (1.0 - r * r) * s * s)


@dataclass
class HookeTwoInertia:
    """Eqs. 31-33: shafts k1, c1 before and k2, c2 after a massless, lossless joint.

    State ``[θ1, ω1, θ2, ω2, θ11]``; the node θ11 is first order (the node torque balance
    k1·(θ1 − θ11) + c1·(ω1 − θ11') = q·[k2·(θ12 − θ2) + c2·(q·θ11' − ω2)] solved for θ11').
    """

    i1: float
    i2: float
    k1: float
    c1: float
    k2: float
    c2: float
    r: float
    drive: Callable[[float], float]
    load: Callable[[float], float]

    def torques(self, x: np.ndarray) -> tuple[float, float, float, float]:
        """(T_in, T_out, q, θ11') at state x."""
        th1, w1, th2, w2, nd = x
        q = float(joint_ratio(nd, self.r))
        th12 = float(joint_output(nd, self.r))
        ndd = ((self.k1 * (th1 - nd) + self.c1 * w1 - q * self.k2 * (th12 - th2)
                + q * self.c2 * w2) / (self.c1 + q * q * self.c2))
        t_in = self.k1 * (th1 - nd) + self.c1 * (w1 - ndd)
        t_out = self.k2 * (th12 - th2) + self.c2 * (q * ndd - w2)
        return t_in, t_out, q, ndd

    def field(self, t: float, x: np.ndarray) -> list[float]:
        t_in, t_out, _q, ndd = self.torques(x)
        return [x[1], (self.drive(t) - t_in) / self.i1, x[3], (t_out - self.load(t)) / self.i2,
                ndd]

    def solve(self, x0: np.ndarray, t_end: float):
        return solve_ivp(self.field, (0.0, t_end), np.asarray(x0, dtype=float),
                         method="DOP853", rtol=RTOL, atol=ATOL, dense_output=True)
