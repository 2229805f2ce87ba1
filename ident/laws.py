"""Torque laws T(y, ẏ; θ) of the candidate models, hard and smoothed, vectorised (numba).

The hard laws are the project's physical forms (MODEL.md section 3), identical to
``sim.kernel.law`` for a shaft without memory states; the spring is
``spring(δ) = k·δ + ½·k1·δ·|δ|`` (``k1 = 0`` except for the hardening model) and the damper
``τd = c·ẏ``:

``linear``, ``hardening``
    ``T = spring(y) + τd``.
``backlash`` (half-width γ0, ``gap``)
    Spring deformation ``δ = y − γ0·sign(y)`` outside the dead band, 0 inside, and the
    Modelica ElastoBacklash contact rule: for ``y > γ0``, ``T = 0`` if ``τc + τd ≤ 0`` else
    ``τc + min(τc, τd)`` (mirrored below −γ0), i.e. ``T = relu(τc + min(τc, τd))``.
``overrun`` / ``freeplay-overrun``
    One-sided contact engaging at ``y = 0`` / ``y = γ0`` without a torque jump, with the same
    rule on the positive flank only (the clutch never transmits negative torque), on
    ``y − off`` with ``off`` the clutch's engagement angle (:func:`engagement_memory`: 0 for
    the paper's pitch ∞; a sprag or a ratchet moves it after overruns).
``slip``
    Spring in series with a friction clutch of slip torque T_s:
    ``T = clip(spring(y) + τd, −T_s, T_s)``, with ``y`` the twist *relative to the current
    stuck segment* (the accumulated slip removed). The characteristic fit uses the physical
    form given the detected stick/slip state instead (:func:`slip_stick_law`: unclipped
    while stuck, up to a breakaway torque above T_s; ±T_s while slipping).

:func:`residual_kernel` fuses the nuisance twist terms, the engagement memory and the law
into one compiled pass over the samples (the characteristic fit's residual).

The **smoothed** laws (``eps > 0``, a width in rad) replace ``relu(x)`` by
``(x + √(x² + w²))/2`` and ``min(a, b)`` by ``(a + b − √((a − b)² + w²))/2``, with ``w = eps``
on twists and ``w = k·eps`` on torques. Each is within ``w/2`` of the hard function, so the
smoothed law tends to the hard one uniformly as ``eps → 0``; it is smooth in the thresholds,
so finite-difference Jacobians do not stall on the dead band (annealing ``eps`` to 0).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ident.models import MODELS

#: model name → law code of the compiled kernel (each candidate's ``law_code``)
LAW_CODES: dict[str, int] = {name: m.law_code for name, m in MODELS.items()}


@njit(cache=True, inline="always")
def _relu(x: float, w: float) -> float:
    if w <= 0.0:
        return x if x > 0.0 else 0.0
    return 0.5 * (x + math.sqrt(x * x + w * w))


@njit(cache=True, inline="always")
def _min(a: float, b: float, w: float) -> float:
    if w <= 0.0:
        return a if a < b else b
    d = a - b
    return 0.5 * (a + b - math.sqrt(d * d + w * w))


@njit(cache=True, inline="always")
def _spring(d: float, k: float, k1: float) -> float:
    return k * d + 0.5 * k1 * d * abs(d)


@njit(cache=True, inline="always")
def _law1(code: int, k: float, c: float, gap: float, k1: float, ts: float, w: float,
          wt: float, u: float, ydm: float) -> float:
    td = c * ydm
    if code == 0 or code == 5:
        t = _spring(u, k, k1) + td
    elif code == 1:
        dp = _relu(u - gap, w)
        dn = _relu(-u - gap, w)
        tp = _spring(dp, k, k1)
        tn = _spring(dn, k, k1)
        t = _relu(tp + _min(tp, td, wt), wt) - _relu(tn + _min(tn, -td, wt), wt)
    elif code == 2 or code == 3:
        g = gap if code == 3 else 0.0
        tp = _spring(_relu(u - g, w), k, k1)
        t = _relu(tp + _min(tp, td, wt), wt)
    else:
        t = _spring(u, k, k1) + td
        t = -_min(-_min(t, ts, wt), ts, wt)
    return t


@njit(cache=True, nogil=True)
def _torque_kernel(code: int, k: float, c: float, gap: float, k1: float, ts: float,
                   eps: float, y: np.ndarray, yd: np.ndarray, out: np.ndarray) -> None:
    w = eps
    wt = abs(k) * eps
    for i in range(y.size):
        out[i] = _law1(code, k, c, gap, k1, ts, w, wt, y[i], yd[i])


@njit(cache=True, nogil=True)
def residual_kernel(code: int, k: float, c: float, gap: float, k1: float, ts: float,
                    eps: float, drift: float, scale: float, offsets: np.ndarray,
                    pitch: float, y0: np.ndarray, yd: np.ndarray, t: np.ndarray,
                    seg: np.ndarray, b: np.ndarray, bd: np.ndarray, ys: np.ndarray,
                    bs: np.ndarray, tq: np.ndarray, inv_sigma: float, r: np.ndarray,
                    pred: np.ndarray, mem: np.ndarray) -> None:
    """Fused equation-error residual ``(T − T_model)/σ`` of the non-slip models, one pass.

    The modelled twist ``y0 + offsets[seg] + drift·t + scale·b`` and rate
    ``yd + drift + scale·bd`` go through the overrun clutch's engagement memory (pitch
    finite; tracked on the smoothed twist ``ys + offsets[seg] + drift·t + scale·bs``, and
    restarted at 0 where a new segment begins: what the clutch did in a gap is not
    recorded, and the segment's own twist offset places its engagement) and the law of
    ``code``; writes the residual, the prediction and the memory.
    """
    w = eps
    wt = abs(k) * eps
    track = pitch < 1e300
    o = 0.0
    for i in range(y0.size):
        nu = offsets[seg[i]] + drift * t[i]
        y = y0[i] + nu + scale * b[i]
        ydm = yd[i] + drift + scale * bd[i]
        if track:
            if i > 0 and seg[i] != seg[i - 1]:
                o = 0.0  # after a gap: a fresh engagement, placed by the segment's offset
            uu = ys[i] + nu + scale * bs[i] - o
            if pitch == 0.0:
                if uu < 0.0:
                    o += uu
            elif uu < -pitch:
                o -= pitch * math.floor(-uu / pitch)
            mem[i] = o
        tm = _law1(code, k, c, gap, k1, ts, w, wt, y - o, ydm)
        pred[i] = tm
        r[i] = (tq[i] - tm) * inv_sigma


def torque_law(model: str, y: np.ndarray, yd: np.ndarray, *, k: float, c: float,
               backlash: float = 0.0, freeplay: float = 0.0, k1: float = 0.0,
               slip_torque: float = math.inf, eps: float = 0.0,
               out: np.ndarray | None = None) -> np.ndarray:
    """Shaft torque of a candidate model for arrays of twist and twist rate.

    Parameters
    ----------
    model : str
        A key of :data:`LAW_CODES` (the models of :data:`ident.models.MODELS`).
    y : ndarray
        Twist, rad (for ``slip``: relative to the current stuck segment).
    yd : ndarray
        Twist rate, rad/s.
    k : float
        Stiffness, N·m/rad.
    c : float
        Damping, N·m·s/rad.
    backlash : float
        Half-width γ0 of the dead band, rad (``backlash`` model).
    freeplay : float
        Free play before engagement, rad (``freeplay-overrun`` model).
    k1 : float
        Hardening coefficient, N·m/rad² (tangent stiffness k + k1·|y|).
    slip_torque : float
        Slip torque T_s, N·m (``slip`` model).
    eps : float
        Smoothing width, rad; 0 gives the hard law.
    out : ndarray, optional
        Output buffer (same length as ``y``).

    Returns
    -------
    ndarray
        Torque, N·m.
    """
    if model not in LAW_CODES:
        raise ValueError(f"unknown model {model!r}; expected one of {', '.join(LAW_CODES)}")
    y = np.ascontiguousarray(y, dtype=float)
    yd = np.ascontiguousarray(yd, dtype=float)
    if y.shape != yd.shape:
        raise ValueError(f"y and yd differ in shape: {y.shape} and {yd.shape}")
    if out is None:
        out = np.empty_like(y)
    cand = MODELS[model]
    code = cand.law_code
    gap = backlash if cand.two_sided else freeplay
    _torque_kernel(code, float(k), float(c), float(gap), float(k1), float(slip_torque),
                   float(eps), y.ravel(), yd.ravel(), out.ravel())
    return out


@njit(cache=True, nogil=True)
def _memory_kernel(y: np.ndarray, pitch: float, off0: float, seg: np.ndarray,
                   out: np.ndarray) -> None:
    o = off0
    inf = pitch >= 1e300
    for i in range(y.size):
        if i > 0 and seg.size and seg[i] != seg[i - 1]:
            o = 0.0
        if not inf:
            u = y[i] - o
            if pitch == 0.0:
                if u < 0.0:
                    o = y[i]
            elif u < -pitch:
                o -= pitch * math.floor(-u / pitch)
        out[i] = o


def engagement_memory(y: np.ndarray, pitch: float, off0: float = 0.0,
                      out: np.ndarray | None = None,
                      segment: np.ndarray | None = None) -> np.ndarray:
    """Engagement angle of an overrun clutch with tooth pitch ``pitch`` along a twist record.

    The same discrete update as the simulator (``sim.kernel``), applied after every sample:
    with ``u = y − off``, a sprag (``pitch = 0``) follows the twist down whenever it overruns
    (``off = y`` when ``u < 0``), so it re-engages where the overrunning stopped; a pawl
    ratchet moves in whole teeth (``off −= p·floor(−u/p)`` when ``u < −p``); ``pitch = ∞``
    never moves (the paper's memory of the whole angle run ahead). The one-sided contact law
    is then evaluated on ``y − off`` (see :func:`torque_law`).

    Parameters
    ----------
    y : ndarray
        Twist, rad (including the nuisance offset and drift).
    pitch : float
        Tooth pitch, rad (0 sprag, ``math.inf`` no re-engagement memory).
    off0 : float
        Engagement angle before the first sample, rad.
    out : ndarray, optional
        Output buffer.
    segment : ndarray of int, optional
        Segment number of every sample (:class:`ident.twist.TwistRecord`): the memory
        restarts at 0 where a new segment begins (a gap; its twist offset is its own).

    Returns
    -------
    ndarray
        Engagement angle after each sample's update, rad.
    """
    y = np.ascontiguousarray(y, dtype=float)
    if out is None:
        out = np.empty_like(y)
    if not pitch >= 0.0:
        raise ValueError(f"pitch must be ≥ 0 (0 sprag, inf no memory), found {pitch}")
    seg = (np.zeros(0, dtype=np.int64) if segment is None
           else np.ascontiguousarray(segment, dtype=np.int64))
    if seg.size and seg.shape != y.shape:
        raise ValueError(f"segment and y differ in shape: {seg.shape} and {y.shape}")
    _memory_kernel(y, float(min(pitch, 1e300)), float(off0), seg, out)
    return out


def slip_stick_law(z: np.ndarray, yd: np.ndarray, slip_sign: np.ndarray, *, k: float,
                   c: float, slip_torque: float, out: np.ndarray | None = None) -> np.ndarray:
    """Physical slip clutch given its stick/slip state: ``k·z + c·ẏ`` while stuck (up to the
    breakaway torque, no clipping), ``±T_s`` while slipping.

    Parameters
    ----------
    z : ndarray
        Spring deformation: twist minus the slip accumulated so far, rad.
    yd : ndarray
        Twist rate, rad/s.
    slip_sign : ndarray
        0 where stuck, ±1 where slipping in that direction.
    k, c, slip_torque : float
        Stiffness N·m/rad, damping N·m·s/rad, slip torque N·m.
    out : ndarray, optional
        Output buffer.
    """
    if out is None:
        out = np.empty_like(z, dtype=float)
    np.multiply(z, k, out=out)
    out += c * yd
    m = slip_sign != 0
    out[m] = slip_sign[m] * slip_torque
    return out
