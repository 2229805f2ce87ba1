"""Compiled (numba) torque laws and fixed-step RK4 integrator of the driveline chain.

The kernel works on plain arrays built by :mod:`sim.model`; users call
:func:`sim.simulate.simulate`. Layout of the continuous state ``x`` for N inertias and
M = N − 1 shafts::

    x[0:N]        θ_i   angles, rad
    x[N:2N]       ω_i   speeds, rad/s
    x[2N:2N+M]    s_j   accumulated slip of the slip clutch, rad
    x[2N+M:2N+2M] ν_j   angle of the massless Hooke's-joint node θ11, rad
    x[2N+2M:2N+3M] E_d,j energy dissipated in shaft j, J
    x[2N+3M]      W_in  work done on the chain by the excitation, J

Discrete element states, updated after every step: ``off[j]`` the overrun clutch's
engagement angle (ratchet memory) and ``mode[j]`` the slip-clutch state (0 stuck,
±1 slipping in that direction).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# flags of a shaft (column 0 of the shaft parameter array)
F_BACKLASH = 1
F_FREEPLAY = 2
F_OVERRUN = 4
F_SLIP = 8
F_HARD = 16
F_HOOKE = 32
F_PAPER = 64
# shaft parameter columns
P_FLAGS, P_K, P_C, P_GAP, P_PITCH, P_TS, P_TB, P_K1 = 0, 1, 2, 3, 4, 5, 6, 7
P_R, P_PHASE, P_KA, P_CA, P_KB, P_CB = 8, 9, 10, 11, 12, 13
N_PARAM = 14
INF_PITCH = 1e300

# output columns per sample, in blocks: θ(N) ω(N) T(M) y(M) s(M) off(M) mode(M) engaged(M)
# V(M) Ed(M) W(1) drive(N) load(N)


@njit(cache=True, inline="always", error_model="numpy")
def _spring(u: float, k: float, k1: float, paper: bool) -> float:
    if paper:
        return (k + k1 * u) * u
    return k * u + 0.5 * k1 * u * abs(u)


@njit(cache=True, inline="always", error_model="numpy")
def _energy(u: float, k: float, k1: float, paper: bool) -> float:
    if paper:
        return 0.5 * k * u * u + k1 * u * u * u / 3.0
    au = abs(u)
    return 0.5 * k * u * u + k1 * au * au * au / 6.0


@njit(cache=True, error_model="numpy")
def law(flags: int, k: float, c: float, g: float, k1: float, ts: float, y: float, yd: float,
        s: float, off: float, mode: float) -> tuple[float, float, float, float, float]:
    """Torque law of one (non-Hooke) shaft, on scalars (no array arguments, so that the
    compiled call carries no reference counting).

    Returns ``(T, sdot, tc, contact, V)``: transmitted torque (N·m), slip rate (rad/s),
    spring torque (N·m), 1.0 when the elastic path is in contact, stored energy (J).
    """
    paper = (flags & F_PAPER) != 0
    u = y - s
    if flags & F_OVERRUN:
        u -= off
    td = c * yd
    tc = 0.0
    v = 0.0
    contact = 1.0
    if (flags & F_BACKLASH) and not (flags & F_OVERRUN):
        au = abs(u)
        if au <= g:
            contact = 0.0
            t = 0.0
        else:
            sg = 1.0 if u > 0 else -1.0
            if paper:
                tc = _spring(u, k, k1, True)
                v = _energy(u, k, k1, True) - _energy(sg * g, k, k1, True)
                t = tc + td
            else:
                uc = u - sg * g
                tc = _spring(uc, k, k1, False)
                v = _energy(uc, k, k1, False)
                if u > 0:
                    t = 0.0 if tc + td <= 0.0 else tc + min(tc, td)
                else:
                    t = 0.0 if tc + td >= 0.0 else tc + max(tc, td)
    elif flags & (F_FREEPLAY | F_OVERRUN):
        # one-sided contact: free play, overrun clutch, or backlash in series with an
        # overrun clutch (the negative flank is never loaded; see the ratchet update)
        if u <= g:
            contact = 0.0
            t = 0.0
        elif paper:
            tc = _spring(u, k, k1, True)
            v = _energy(u, k, k1, True) - _energy(g, k, k1, True)
            t = tc + td
        else:
            uc = u - g
            tc = _spring(uc, k, k1, False)
            v = _energy(uc, k, k1, False)
            t = 0.0 if tc + td <= 0.0 else tc + min(tc, td)
    else:
        tc = _spring(u, k, k1, paper)
        v = _energy(u, k, k1, paper)
        t = tc + td
    sdot = 0.0
    if flags & F_SLIP:
        if paper:
            # eqs. 24-25: the torque saturates at ±T_s beyond y_s = T_s/k, no memory
            if t > ts:
                t = ts
            elif t < -ts:
                t = -ts
            ys = ts / k
            if abs(u) > ys:
                tc = ts if u > 0 else -ts
                v = 0.5 * k * ys * ys + ts * (abs(u) - ys)
        elif mode != 0.0:
            t = mode * ts
            if contact > 0.0 and c > 0.0:
                sdot = yd + (tc - mode * ts) / c
    return t, sdot, tc, contact, v


def shaft_law(p: np.ndarray, y: float, yd: float, s: float, off: float,
              mode: float) -> tuple[float, float, float, float, float]:
    """Torque law of one shaft from its parameter row (Python-level convenience)."""
    return law(int(p[P_FLAGS]), p[P_K], p[P_C], p[P_GAP], p[P_K1], p[P_TS], y, yd, s, off,
               mode)


@njit(cache=True, error_model="numpy")
def hooke_kin(r: float, phase: float, a: float) -> tuple[float, float]:
    """Output angle and speed ratio q of a Hooke's joint (pair) at input angle a."""
    b = a - phase
    sb = math.sin(b)
    cb = math.cos(b)
    den = cb * cb + r * sb * sb
    out = a + math.atan2((r - 1.0) * sb * cb, den)
    q = r / (cb * cb + r * r * sb * sb)
    return out, q


@njit(cache=True, error_model="numpy")
def source_torque(src: np.ndarray, tab: np.ndarray, r: int, t: float) -> float:
    """Value of time-dependent source row r at time t (N·m, sign not applied)."""
    kind = src[r, 0]
    if kind == 0.0:
        return src[r, 3]
    if kind == 1.0:
        return src[r, 3] + src[r, 4] * math.cos(src[r, 5] * t + src[r, 6])
    if kind == 2.0 or kind == 3.0:
        mean, amp, f0, f1, dur = src[r, 3], src[r, 4], src[r, 5], src[r, 6], src[r, 7]
        te = t if t < dur else dur
        if kind == 2.0 or abs(f1 - f0) < 1e-12 * f0:
            ph = 2.0 * math.pi * (f0 * te + 0.5 * (f1 - f0) / dur * te * te)
        else:
            beta = dur / math.log(f1 / f0)
            ph = 2.0 * math.pi * beta * f0 * (math.pow(f1 / f0, te / dur) - 1.0)
        if t > dur:
            ph += 2.0 * math.pi * f1 * (t - dur)
        return mean + amp * math.cos(ph)
    if kind == 4.0:
        return _interp(tab, src[r, 3], src[r, 4], int(src[r, 5]), int(src[r, 6]), t)
    return 0.0


@njit(cache=True, error_model="numpy")
def _interp(tab: np.ndarray, t0: float, dt: float, off: int, n: int, t: float) -> float:
    z = (t - t0) / dt
    m = int(math.floor(z))
    if m < 0:
        m = 0
    if m > n - 2:
        m = n - 2
    fr = z - m
    return tab[off + m] + fr * (tab[off + m + 1] - tab[off + m])


@njit(cache=True, error_model="numpy")
def _presc(presc: np.ndarray, ptab: np.ndarray, i: int, t: float) -> tuple[float, float]:
    """Prescribed speed (rad/s) and acceleration (rad/s²) of inertia i at time t."""
    if presc[i, 0] == 0.0:
        w0, w1, t0, t1 = presc[i, 1], presc[i, 2], presc[i, 3], presc[i, 4]
        if t <= t0:
            return w0, 0.0
        if t >= t1:
            return w1, 0.0
        a = (w1 - w0) / (t1 - t0)
        return w0 + a * (t - t0), a
    t0, dt = presc[i, 1], presc[i, 2]
    off, n = int(presc[i, 3]), int(presc[i, 4])
    z = (t - t0) / dt
    m = int(math.floor(z))
    if m < 0:
        m = 0
    if m > n - 2:
        m = n - 2
    v0 = ptab[off + m]
    v1 = ptab[off + m + 1]
    return v0 + (z - m) * (v1 - v0), (v1 - v0) / dt


def n_output_columns(n: int) -> int:
    """Number of output columns for a chain of n inertias.

    Blocks: θ(N) ω(N) | per shaft T, y, s, off, mode, engaged, V, E_d (8·M) | W_in |
    drive torque (N) | load torque (N).
    """
    m = n - 1
    return 2 * n + 8 * m + 1 + 2 * n


@njit(cache=True, nogil=True, error_model="numpy")
def integrate(x: np.ndarray, off: np.ndarray, mode: np.ndarray, inertia: np.ndarray,
              sp: np.ndarray, src: np.ndarray, tab: np.ndarray, presc: np.ndarray,
              ptab: np.ndarray, t0: float, h: float, n_steps: int, decim: int,
              out: np.ndarray) -> None:
    """Integrate ``n_steps`` classical RK4 steps of size ``h`` from ``t0``, in place.

    Records a row of ``out`` at the start and after every ``decim`` steps
    (``out.shape[0] == n_steps // decim + 1``); ``out`` may have zero rows (no recording).
    The right-hand side is written once inside the stage loop (no per-stage function call
    with array arguments, whose reference counting would dominate the cost).
    """
    n = inertia.size
    m = n - 1
    nx = x.size
    nsrc = src.shape[0]
    kb = np.zeros((4, nx))  # stage derivatives
    xt = np.empty(nx)
    ext = np.empty(n)
    tq = np.empty(n)
    drv = np.zeros((3, n))  # time-only drive torques at t, t+h/2, t+h
    lod = np.zeros((3, n))  # time-only load torques
    ph_c = np.zeros(nsrc)
    ph_s = np.zeros(nsrc)
    rot_c = np.ones(nsrc)
    rot_s = np.zeros(nsrc)
    has_imp = False
    has_presc = False
    for r in range(nsrc):
        if src[r, 0] == 5.0:
            has_imp = True
        if src[r, 0] == 1.0:
            rot_c[r] = math.cos(src[r, 5] * 0.5 * h)
            rot_s[r] = math.sin(src[r, 5] * 0.5 * h)
    for i in range(n):
        if presc[i, 0] >= 0.0:
            has_presc = True
    flags = np.empty(m, dtype=np.int64)
    any_discrete = False
    for j in range(m):
        flags[j] = int(sp[j, P_FLAGS])
        if (flags[j] & (F_OVERRUN | F_SLIP)) and not (flags[j] & (F_PAPER | F_HOOKE)):
            any_discrete = True
    record = out.shape[0] > 0
    ro = 0
    ib = 2 * n  # slip states
    inode = 2 * n + m  # Hooke nodes
    ied = 2 * n + 2 * m  # dissipated energy
    iw = 2 * n + 3 * m  # work in
    total = n_steps + 1 if record else n_steps
    for step in range(total):
        t = t0 + step * h
        last = step == n_steps  # only the final recording pass
        # ---- time-only sources at t, t + h/2, t + h ------------------------------------
        if step % 1024 == 0:
            for r in range(nsrc):
                if src[r, 0] == 1.0:
                    ph_c[r] = math.cos(src[r, 5] * t + src[r, 6])
                    ph_s[r] = math.sin(src[r, 5] * t + src[r, 6])
        for sub in range(3):
            ts_ = t + 0.5 * h * sub
            for i in range(n):
                drv[sub, i] = 0.0
                lod[sub, i] = 0.0
            for r in range(nsrc):
                kind = src[r, 0]
                if kind == 5.0:
                    continue
                if kind == 0.0:
                    v = src[r, 3]
                elif kind == 1.0:
                    v = src[r, 3] + src[r, 4] * ph_c[r]
                else:
                    v = source_torque(src, tab, r, ts_)
                i = int(src[r, 1])
                if src[r, 2] > 0:
                    drv[sub, i] += v
                else:
                    lod[sub, i] += v
            if sub < 2:
                for r in range(nsrc):
                    if src[r, 0] == 1.0:
                        c_ = ph_c[r] * rot_c[r] - ph_s[r] * rot_s[r]
                        ph_s[r] = ph_s[r] * rot_c[r] + ph_c[r] * rot_s[r]
                        ph_c[r] = c_
        # after two half-step rotations the phasors hold t + h, the next step's t
        # ---- the four RK4 stages (stage 0 also serves the recording) --------------------
        nstage = 1 if last else 4
        for stage in range(nstage):
            if stage == 0:
                for v in range(nx):
                    xt[v] = x[v]
                sub = 0
                ts_ = t
            elif stage == 3:
                for v in range(nx):
                    xt[v] = x[v] + h * kb[2, v]
                sub = 2
                ts_ = t + h
            else:
                for v in range(nx):
                    xt[v] = x[v] + 0.5 * h * kb[stage - 1, v]
                sub = 1
                ts_ = t + 0.5 * h
            for i in range(n):
                ext[i] = drv[sub, i] - lod[sub, i]
                tq[i] = 0.0
            if has_imp:
                for r in range(nsrc):
                    if src[r, 0] == 5.0:
                        i = int(src[r, 1])
                        pitch = 2.0 * math.pi / src[r, 5]
                        phi = src[r, 7] * xt[i] + src[r, 8]
                        loc = phi - pitch * math.floor(phi / pitch)
                        v = src[r, 3]
                        if loc < src[r, 6]:
                            v += src[r, 4] * math.sin(math.pi * loc / src[r, 6])
                        ext[i] += src[r, 2] * v
            for j in range(m):
                fl = flags[j]
                th1 = xt[j]
                th2 = xt[j + 1]
                w1 = xt[n + j]
                w2 = xt[n + j + 1]
                if fl & F_HOOKE:
                    nd = xt[inode + j]
                    ka, ca, kbb, cbb = sp[j, P_KA], sp[j, P_CA], sp[j, P_KB], sp[j, P_CB]
                    th12, q = hooke_kin(sp[j, P_R], sp[j, P_PHASE], nd)
                    ndd = (ka * (th1 - nd) + ca * w1 - q * kbb * (th12 - th2)
                           + q * cbb * w2) / (ca + q * q * cbb)
                    ta = ka * (th1 - nd) + ca * (w1 - ndd)
                    tb = kbb * (th12 - th2) + cbb * (q * ndd - w2)
                    tq[j] -= ta
                    tq[j + 1] += tb
                    kb[stage, ib + j] = 0.0
                    kb[stage, inode + j] = ndd
                    e1 = w1 - ndd
                    e2 = q * ndd - w2
                    kb[stage, ied + j] = ca * e1 * e1 + cbb * e2 * e2
                else:
                    yd = w1 - w2
                    t_, sdot, tc, _c, _v = law(fl, sp[j, P_K], sp[j, P_C], sp[j, P_GAP],
                                               sp[j, P_K1], sp[j, P_TS], th1 - th2, yd,
                                               xt[ib + j], off[j], mode[j])
                    tq[j] -= t_
                    tq[j + 1] += t_
                    kb[stage, ib + j] = sdot
                    kb[stage, inode + j] = 0.0
                    kb[stage, ied + j] = t_ * yd - tc * (yd - sdot)
            pw = 0.0
            for i in range(n):
                if has_presc and presc[i, 0] >= 0.0:
                    w, a = _presc(presc, ptab, i, ts_)
                    kb[stage, i] = w
                    kb[stage, n + i] = a
                    pw += (inertia[i] * a - tq[i] - ext[i]) * w + ext[i] * w
                else:
                    kb[stage, i] = xt[n + i]
                    kb[stage, n + i] = (ext[i] + tq[i]) / inertia[i]
                    pw += ext[i] * xt[n + i]
            kb[stage, iw] = pw
            # ---- recording (state at time t, before the step) -------------------------------
            if stage == 0 and record and step % decim == 0:
                row = out[ro]
                ro += 1
                for i in range(2 * n):
                    row[i] = x[i]
                for j in range(m):
                    fl = flags[j]
                    y = x[j] - x[j + 1]
                    if fl & F_HOOKE:
                        nd = x[inode + j]
                        th12, q = hooke_kin(sp[j, P_R], sp[j, P_PHASE], nd)
                        t_ = sp[j, P_KB] * (th12 - x[j + 1]) + sp[j, P_CB] * (
                            q * kb[0, inode + j] - x[n + j + 1])
                        ct = 1.0
                        vv = 0.5 * sp[j, P_KA] * (x[j] - nd) ** 2 + 0.5 * sp[j, P_KB] * (
                            th12 - x[j + 1]) ** 2
                    else:
                        t_, _sd, _tc, ct, vv = law(fl, sp[j, P_K], sp[j, P_C], sp[j, P_GAP],
                                                   sp[j, P_K1], sp[j, P_TS], y,
                                                   x[n + j] - x[n + j + 1], x[ib + j], off[j],
                                                   mode[j])
                    row[2 * n + j] = t_
                    row[2 * n + m + j] = y
                    row[2 * n + 2 * m + j] = x[ib + j]
                    row[2 * n + 3 * m + j] = off[j]
                    row[2 * n + 4 * m + j] = mode[j]
                    row[2 * n + 5 * m + j] = ct
                    row[2 * n + 6 * m + j] = vv
                    row[2 * n + 7 * m + j] = x[ied + j]
                base = 2 * n + 8 * m
                row[base] = x[iw]
                for i in range(n):
                    if presc[i, 0] >= 0.0:
                        # torque needed to impose the motion
                        row[base + 1 + i] = drv[0, i] + inertia[i] * kb[0, n + i] - tq[i] - ext[i]
                        row[base + 1 + n + i] = lod[0, i]
                    else:
                        row[base + 1 + i] = drv[0, i]
                        # time-only loads plus angle-dependent impact loads
                        row[base + 1 + n + i] = drv[0, i] - ext[i]
        if last:
            break
        # ---- combine the stages ------------------------------------------------------------
        h6 = h / 6.0
        for v in range(nx):
            x[v] += h6 * (kb[0, v] + 2.0 * kb[1, v] + 2.0 * kb[2, v] + kb[3, v])
        if has_presc:
            tn = t + h
            for i in range(n):
                if presc[i, 0] >= 0.0:
                    w, _a = _presc(presc, ptab, i, tn)
                    x[n + i] = w
        # ---- discrete element states: ratchet memory and slip-clutch stick/slip --------
        if any_discrete:
            for j in range(m):
                fl = flags[j]
                if fl & (F_HOOKE | F_PAPER):
                    continue
                if fl & F_OVERRUN:
                    pitch = sp[j, P_PITCH]
                    if pitch < INF_PITCH:
                        u = x[j] - x[j + 1] - x[ib + j] - off[j]
                        if fl & F_BACKLASH:  # the machine pushes the play to its far flank
                            u += sp[j, P_GAP]
                        if pitch == 0.0:
                            if u < 0.0:
                                off[j] += u
                        elif u < -pitch:
                            off[j] -= pitch * math.floor(-u / pitch)
                if fl & F_SLIP:
                    y = x[j] - x[j + 1]
                    yd = x[n + j] - x[n + j + 1]
                    if mode[j] == 0.0:
                        t_, _sd, _tc, _ct, _v = law(fl, sp[j, P_K], sp[j, P_C], sp[j, P_GAP],
                                                    sp[j, P_K1], sp[j, P_TS], y, yd,
                                                    x[ib + j], off[j], 0.0)
                        if t_ > sp[j, P_TB]:
                            mode[j] = 1.0
                        elif t_ < -sp[j, P_TB]:
                            mode[j] = -1.0
                    else:
                        _t, sd, _tc, ct, _v = law(fl, sp[j, P_K], sp[j, P_C], sp[j, P_GAP],
                                                  sp[j, P_K1], sp[j, P_TS], y, yd,
                                                  x[ib + j], off[j], mode[j])
                        if mode[j] * sd <= 0.0 or ct == 0.0:
                            mode[j] = 0.0
