"""Specialised RK4 kernel for the two-inertia driveline (Figs. 1, 3 and the benchmarks).

Same model, state layout, discrete updates and output columns as
:func:`sim.kernel.integrate`, but with the six continuous states held in scalar locals and
the torque law inlined, which makes it about 2–3× faster than the general chain kernel. It
covers every shaft element except the Hooke's joint and no prescribed motion; the
dispatcher in :mod:`sim.simulate` falls back to the general kernel otherwise. The tests
check that both kernels give the same result to rounding.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sim.kernel import (
    F_BACKLASH,
    F_OVERRUN,
    F_PAPER,
    F_SLIP,
    INF_PITCH,
    P_C,
    P_FLAGS,
    P_GAP,
    P_K,
    P_K1,
    P_PITCH,
    P_TB,
    P_TS,
    law,
    source_torque,
)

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
