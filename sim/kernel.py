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

# the shaft flags and parameter columns live in sim.layout (no numba: a configuration is
# checked without loading the compiled kernel)
from sim.layout import (  # noqa: E402, F401  (re-exported: sim.kernel.F_* as before)
    F_BACKLASH,
    F_FREEPLAY,
    F_HARD,
    F_HOOKE,
    F_OVERRUN,
    F_PAPER,
    F_SLIP,
    INF_PITCH,
    N_PARAM,
    P_C,
    P_CA,
    P_CB,
    P_FLAGS,
    P_GAP,
    P_K,
    P_K1,
    P_KA,
    P_KB,
    P_PHASE,
    P_PITCH,
    P_R,
    P_TB,
    P_TS,
)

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
            # eqs. 24-25 as written (MODEL.md section 3, paper column): k·y + c·ẏ for
            # |y| < y_s = T_s/k, ±T_s beyond, no memory (the torque jumps by c·ẏ at ±y_s)
            ys = ts / k
            if abs(u) > ys:
                t = ts if u > 0 else -ts
                tc = t
                v = 0.5 * k * ys * ys + ts * (abs(u) - ys)
        elif mode != 0.0:
            t = mode * ts
            if contact > 0.0 and c > 0.0:
                sdot = yd + (tc - mode * ts) / c
    return t, sdot, tc, contact, v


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


# --------------------------------------------------------------------------------------------
# Specialised kernel for the two-inertia driveline (Figs. 1, 3 and the benchmarks).
#
# Same model, state layout, discrete updates and output columns as ``integrate``, with the
# continuous states in scalar locals and the torque law inlined: about 2-3x faster. It covers
# every shaft element except the Hooke's joint, and no prescribed motion; the dispatcher in
# sim.simulate falls back to ``integrate`` otherwise. It lives in this file on purpose: numba's
# on-disk cache is invalidated by changes to the file a function is defined in, not to the
# files of the functions it calls, so the law and both kernels must share one file.
# --------------------------------------------------------------------------------------------

_law = njit(inline="always", error_model="numpy")(law.py_func)


@njit(cache=True, nogil=True, error_model="numpy")
def integrate2(x: np.ndarray, off: np.ndarray, mode: np.ndarray, inertia: np.ndarray,
               sp: np.ndarray, src: np.ndarray, tab: np.ndarray, t0: float, h: float,
               n_steps: int, decim: int, out: np.ndarray) -> None:
    """Integrate a two-inertia chain, in place (see :func:`sim.kernel.integrate`)."""
    fl = int(sp[0, P_FLAGS])
    k, c, g, k1, ts, tb = sp[0, P_K], sp[0, P_C], sp[0, P_GAP], sp[0, P_K1], sp[0, P_TS], \
        sp[0, P_TB]
    pitch = sp[0, P_PITCH]
    ratchet = (fl & F_OVERRUN) != 0 and (fl & F_PAPER) == 0 and pitch < INF_PITCH
    slipper = (fl & F_SLIP) != 0 and (fl & F_PAPER) == 0
    ratchet_shift = g if (fl & F_BACKLASH) else 0.0
    inv1 = 1.0 / inertia[0]
    inv2 = 1.0 / inertia[1]
    th1, th2, w1, w2, s, ed, wi = x[0], x[1], x[2], x[3], x[4], x[6], x[7]
    o = off[0]
    md = mode[0]
    nsrc = src.shape[0]
    ph_c = np.zeros(nsrc)
    ph_s = np.zeros(nsrc)
    rot_c = np.ones(nsrc)
    rot_s = np.zeros(nsrc)
    has_imp = False
    simple = True  # only constant and harmonic sources: evaluated without calls
    for r in range(nsrc):
        if src[r, 0] == 5.0:
            has_imp = True
        if src[r, 0] == 1.0:
            rot_c[r] = math.cos(src[r, 5] * 0.5 * h)
            rot_s[r] = math.sin(src[r, 5] * 0.5 * h)
        elif src[r, 0] != 0.0:
            simple = False
    ea = np.zeros(3)  # signed time-only torque on inertia 0 at t, t+h/2, t+h
    eb = np.zeros(3)  # on inertia 1
    da = np.zeros(3)  # drive part (for the record)
    db = np.zeros(3)
    record = out.shape[0] > 0
    ro = 0
    total = n_steps + 1 if record else n_steps
    for step in range(total):
        t = t0 + step * h
        if step % 1024 == 0:
            for r in range(nsrc):
                if src[r, 0] == 1.0:
                    ph_c[r] = math.cos(src[r, 5] * t + src[r, 6])
                    ph_s[r] = math.sin(src[r, 5] * t + src[r, 6])
        for sub in range(3):
            a0 = 0.0
            a1 = 0.0
            d0 = 0.0
            d1 = 0.0
            for r in range(nsrc):
                kind = src[r, 0]
                if kind == 5.0:
                    continue
                if kind == 0.0:
                    v = src[r, 3]
                elif kind == 1.0:
                    v = src[r, 3] + src[r, 4] * ph_c[r]
                elif simple:
                    v = 0.0
                else:
                    v = source_torque(src, tab, r, t + 0.5 * h * sub)
                sv = src[r, 2] * v
                if src[r, 1] == 0.0:
                    a0 += sv
                    if sv > 0 or src[r, 2] > 0:
                        d0 += v if src[r, 2] > 0 else 0.0
                else:
                    a1 += sv
                    d1 += v if src[r, 2] > 0 else 0.0
            ea[sub] = a0
            eb[sub] = a1
            da[sub] = d0
            db[sub] = d1
            if sub < 2:
                for r in range(nsrc):
                    if src[r, 0] == 1.0:
                        c_ = ph_c[r] * rot_c[r] - ph_s[r] * rot_s[r]
                        ph_s[r] = ph_s[r] * rot_c[r] + ph_c[r] * rot_s[r]
                        ph_c[r] = c_
        # ---- stage 1 -----------------------------------------------------------------
        e0, e1 = ea[0], eb[0]
        if has_imp:
            e0, e1 = _impacts2(src, th1, th2, e0, e1)
        tq, sd, tc, ct, vv = _law(fl, k, c, g, k1, ts, th1 - th2, w1 - w2, s, o, md)
        if record and step % decim == 0:
            row = out[ro]
            ro += 1
            row[0] = th1
            row[1] = th2
            row[2] = w1
            row[3] = w2
            row[4] = tq
            row[5] = th1 - th2
            row[6] = s
            row[7] = o
            row[8] = md
            row[9] = ct
            row[10] = vv
            row[11] = ed
            row[12] = wi
            row[13] = da[0]
            row[14] = db[0]
            row[15] = da[0] - e0
            row[16] = db[0] - e1
        if step == n_steps:
            break
        k1a = w1
        k1b = w2
        k1c = (e0 - tq) * inv1
        k1d = (e1 + tq) * inv2
        k1s = sd
        k1e = tq * (w1 - w2) - tc * (w1 - w2 - sd)
        k1w = e0 * w1 + e1 * w2
        # ---- stage 2 -----------------------------------------------------------------
        hh = 0.5 * h
        y1, y2 = th1 + hh * k1a, th2 + hh * k1b
        v1, v2 = w1 + hh * k1c, w2 + hh * k1d
        ss = s + hh * k1s
        e0, e1 = ea[1], eb[1]
        if has_imp:
            e0, e1 = _impacts2(src, y1, y2, e0, e1)
        tq, sd, tc, ct, vv = _law(fl, k, c, g, k1, ts, y1 - y2, v1 - v2, ss, o, md)
        k2a, k2b = v1, v2
        k2c = (e0 - tq) * inv1
        k2d = (e1 + tq) * inv2
        k2s = sd
        k2e = tq * (v1 - v2) - tc * (v1 - v2 - sd)
        k2w = e0 * v1 + e1 * v2
        # ---- stage 3 -----------------------------------------------------------------
        y1, y2 = th1 + hh * k2a, th2 + hh * k2b
        v1, v2 = w1 + hh * k2c, w2 + hh * k2d
        ss = s + hh * k2s
        if has_imp:
            e0, e1 = _impacts2(src, y1, y2, ea[1], eb[1])
        tq, sd, tc, ct, vv = _law(fl, k, c, g, k1, ts, y1 - y2, v1 - v2, ss, o, md)
        k3a, k3b = v1, v2
        k3c = (e0 - tq) * inv1
        k3d = (e1 + tq) * inv2
        k3s = sd
        k3e = tq * (v1 - v2) - tc * (v1 - v2 - sd)
        k3w = e0 * v1 + e1 * v2
        # ---- stage 4 -----------------------------------------------------------------
        y1, y2 = th1 + h * k3a, th2 + h * k3b
        v1, v2 = w1 + h * k3c, w2 + h * k3d
        ss = s + h * k3s
        e0, e1 = ea[2], eb[2]
        if has_imp:
            e0, e1 = _impacts2(src, y1, y2, e0, e1)
        tq, sd, tc, ct, vv = _law(fl, k, c, g, k1, ts, y1 - y2, v1 - v2, ss, o, md)
        k4c = (e0 - tq) * inv1
        k4d = (e1 + tq) * inv2
        k4e = tq * (v1 - v2) - tc * (v1 - v2 - sd)
        k4w = e0 * v1 + e1 * v2
        h6 = h / 6.0
        th1 += h6 * (k1a + 2.0 * k2a + 2.0 * k3a + v1)
        th2 += h6 * (k1b + 2.0 * k2b + 2.0 * k3b + v2)
        w1 += h6 * (k1c + 2.0 * k2c + 2.0 * k3c + k4c)
        w2 += h6 * (k1d + 2.0 * k2d + 2.0 * k3d + k4d)
        s += h6 * (k1s + 2.0 * k2s + 2.0 * k3s + sd)
        ed += h6 * (k1e + 2.0 * k2e + 2.0 * k3e + k4e)
        wi += h6 * (k1w + 2.0 * k2w + 2.0 * k3w + k4w)
        # ---- discrete element states ---------------------------------------------------
        if ratchet:
            u = th1 - th2 - s - o + ratchet_shift
            if pitch == 0.0:
                if u < 0.0:
                    o += u
            elif u < -pitch:
                o -= pitch * math.floor(-u / pitch)
        if slipper:
            if md == 0.0:
                tq, sd, tc, ct, vv = _law(fl, k, c, g, k1, ts, th1 - th2, w1 - w2, s, o, 0.0)
                if tq > tb:
                    md = 1.0
                elif tq < -tb:
                    md = -1.0
            else:
                tq, sd, tc, ct, vv = _law(fl, k, c, g, k1, ts, th1 - th2, w1 - w2, s, o, md)
                if md * sd <= 0.0 or ct == 0.0:
                    md = 0.0
    x[0], x[1], x[2], x[3], x[4], x[6], x[7] = th1, th2, w1, w2, s, ed, wi
    off[0] = o
    mode[0] = md


@njit(cache=True, error_model="numpy")
def _impacts2(src: np.ndarray, th1: float, th2: float, e0: float,
              e1: float) -> tuple[float, float]:
    for r in range(src.shape[0]):
        if src[r, 0] == 5.0:
            th = th1 if src[r, 1] == 0.0 else th2
            pitch = 2.0 * math.pi / src[r, 5]
            phi = src[r, 7] * th + src[r, 8]
            loc = phi - pitch * math.floor(phi / pitch)
            v = src[r, 3]
            if loc < src[r, 6]:
                v += src[r, 4] * math.sin(math.pi * loc / src[r, 6])
            if src[r, 1] == 0.0:
                e0 += src[r, 2] * v
            else:
                e1 += src[r, 2] * v
    return e0, e1
