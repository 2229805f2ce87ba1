"""Speed channels completed by their side's equation of motion where it is the better one.

A speed channel (J1939 EEC1 at 100 Hz with the engine's own noise, a latest-value tooth
wheel, the ISOBUS p.t.o. speed) integrates into a twist whose error above the drift
spline's band scatters and biases the torque law's parameters. The side's equation of
motion, fitted by :func:`ident.inertia.estimate_inertias`, predicts the same speed's
fluctuation from the 1 kHz torques: on the drive side ``I1·ω̇1 = −T − g·(ω1 − ω̄1) + const``
(governed engine), on the machine side ``I2·ω̇2 = T − T_L``. Its error is the torque noise
integrated once, a PSD ``B/f²``; the channel's is about flat, ``A``. The difference
``d = ω − m`` of the channel and the prediction ``m = ∫(a − ā)dt`` has the PSD ``A + B/f²``
(independent errors), fitted on 0.3–20 Hz; where the two are equal,

    f_c = √(B/A),

and the Wiener blend of the two is ``ω̂ = m + L(d)`` with ``L`` a first-order low-pass at
f_c applied forwards and backwards (its gain 1/(1 + (f/f_c)²) is the channel's Wiener weight
``B/f² / (A + B/f²)``). A channel whose crossover lies at or above :data:`MAX_CROSSOVER_HZ`
is better than the equation across the band and is left as logged. The torque's gain error
cancels (the inertia comes from the same torque); the torque law is not used, so every
candidate model sees the same speeds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.optimize import nnls
from scipy.signal import butter, sosfiltfilt, welch

from ident.inertia import InertiaEstimate, side_force
from ident.twist import integrate_trapezoid, true_runs

#: band on which the difference spectrum ``A + B/f²`` is fitted, Hz
BAND_HZ = (0.3, 20.0)
#: a crossover at or above this leaves the channel as logged, Hz
MAX_CROSSOVER_HZ = 20.0
#: Welch segment of the difference spectrum, s (shorter where the record's runs are)
SEGMENT_S = 8.0


@dataclass
class Completion:
    """What :func:`complete_speeds` did to one speed channel."""

    channel: str
    #: crossover f_c = √(B/A), Hz (NaN where the spectrum could not be fitted)
    crossover_hz: float
    #: completed (the crossover lies below :data:`MAX_CROSSOVER_HZ`)
    applied: bool


def _prediction(table: pd.DataFrame, est: InertiaEstimate, ch: str) -> np.ndarray | None:
    """The side's equation-of-motion acceleration, rad/s² (None where it has no force)."""
    if est.name == "I2" and "load_torque" not in table.columns:
        return None
    force = side_force(table, est.name)
    if est.name == "I1" and "drive_torque" not in table.columns:
        # the governed engine: T_e = T0 − g·(ω − ω̄), its constant taken out with the mean
        w = table[ch].to_numpy(dtype=float)
        g = float(est.extra.get("governor_gain", 0.0))
        if np.isfinite(g):
            force = force - g * (w - np.nanmean(w))
    return force / est.value


def _crossover(diffs: list[np.ndarray], rate: float) -> float:
    """f_c = √(B/A) of the difference spectrum A + B/f² (NaN where it cannot be fitted,
    ``inf`` where the channel shows no noise of its own)."""
    longest = max((d.size for d in diffs), default=0)
    nper = int(min(SEGMENT_S * rate, longest // 2))
    if nper < rate / BAND_HZ[0]:  # a segment shorter than the band's lowest period
        return float("nan")
    acc, n = None, 0
    f = np.zeros(0)
    for d in diffs:
        if d.size < 2 * nper:
            continue
        f, p = welch(d - d.mean(), fs=rate, nperseg=nper)
        acc = p * d.size if acc is None else acc + p * d.size
        n += d.size
    if acc is None:
        return float("nan")
    psd = acc / n
    sel = (f >= BAND_HZ[0]) & (f <= BAND_HZ[1]) & (psd > 0)
    if sel.sum() < 4:
        return float("nan")
    # relative least squares: each periodogram value weighs by its own level
    x = np.column_stack([np.ones(sel.sum()), f[sel] ** -2.0]) / psd[sel, None]
    (a, b), _ = nnls(x, np.ones(sel.sum()))
    if not b > 0:
        return float("nan")  # no integrated-noise part: the spectrum is not the model's
    return float(np.sqrt(b / a)) if a > 0 else float("inf")  # inf: a channel without noise


def complete_speeds(table: pd.DataFrame, rate: float,
                    inertias: tuple[InertiaEstimate, InertiaEstimate]
                    ) -> tuple[pd.DataFrame, list[Completion]]:
    """The table with each speed channel blended with its equation of motion.

    Parameters
    ----------
    table : DataFrame
        Signal table (SI): ``time`` s, ``torque`` N·m, ``speed_in``/``speed_out`` rad/s,
        ``load_torque`` and optionally ``drive_torque`` N·m; speeds already aligned with
        the torque (:func:`ident.inertia.align_speeds`).
    rate : float
        Sample rate, Hz.
    inertias : (InertiaEstimate, InertiaEstimate)
        The drive and machine side's estimates; a side is used only where its equation
        holds (a finite, positive inertia, no reason against it, R² ≥
        :data:`ident.inertia.MIN_R2`).

    Returns
    -------
    (DataFrame, list of Completion)
        The table (a copy; NaN where the channel is NaN) and, per channel examined, its
        crossover and whether it was completed.
    """
    out = table.copy()
    out.attrs = dict(table.attrs)
    done: list[Completion] = []
    for est, ch in zip(inertias, ("speed_in", "speed_out"), strict=True):
        if ch not in table.columns or not (est.ok and not est.why and est.equation_holds):
            continue
        acc = _prediction(table, est, ch)
        if acc is None:
            continue
        w = table[ch].to_numpy(dtype=float)
        runs = true_runs(np.isfinite(w) & np.isfinite(acc))
        preds, diffs = [], []
        for a, b in runs:
            m = integrate_trapezoid(acc[a:b] - acc[a:b].mean(), 1.0 / rate)
            preds.append(m)
            diffs.append(w[a:b] - m)
        fc = _crossover(diffs, rate)
        applied = bool(np.isfinite(fc) and fc < MAX_CROSSOVER_HZ)
        done.append(Completion(ch, fc, applied))
        if not applied:
            continue
        sos = butter(1, fc, "low", fs=rate, output="sos")
        pad = int(np.ceil(5.0 * rate / fc))
        y = np.full_like(w, np.nan)
        for (a, b), m, d in zip(runs, preds, diffs, strict=True):
            if b - a > 7:
                d = sosfiltfilt(sos, d, padlen=min(pad, b - a - 1))
            else:
                d = np.full(b - a, d.mean())
            y[a:b] = m + d
        out[ch] = y
    return out, done
