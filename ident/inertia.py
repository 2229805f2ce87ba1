"""Inertias and channel skew from the equations of motion in integral form (IDENT.md).

Machine side (needs ``load_torque``)::

    I2·(ω2(t) − ω2(t0)) = ∫(T − T_L)dt + b·(t − t0)

Drive side, a governed engine ``T_e ≈ T0 − g·(ω1 − ω̄1)`` (or the recorded ``drive_torque``)::

    I1·(ω1(t) − ω1(t0)) + ∫T dt = T0·(t − t0) − g·∫(ω1 − ω̄1)dt

Both are linear in the unknowns once every window of ``WINDOW_S`` seconds has its own
constant and slope removed (which absorbs ω(t0), the torque offsets b and T0 and the
mean-speed terms): the speed is regressed on the integrated torque (and on the drive-side
angle fluctuation for the governor's gain g). Noise on the speed sits in the regressand and
biases nothing; the regressors are integrals, smooth by construction. Standard errors are
cluster-robust with the windows as clusters (the residual is coloured within a window and
nearly independent between windows).

Skew: the torque telemetry and the speed messages come from different ECUs, so a constant
delay of a few milliseconds between them is normal. In the characteristic fit such a delay
``d`` looks exactly like damping (``k·y(t − d) ≈ k·y − k·d·ẏ``), so it cannot be found
there; the equations of motion hold no damper and fix it: each speed channel is shifted
against the torque until its equation fits best (grid of 0.25 ms, then a parabola through
the best three points). Units: s, N·m, rad/s, kg·m².
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from ident.twist import integrate_trapezoid, true_runs

#: window of the per-window detrending, s (removes content below about 1/WINDOW_S Hz)
WINDOW_S = 4.0
#: shortest stretch between gaps that is used, s
MIN_WINDOW_S = 0.5
#: largest skew searched, s
MAX_SKEW_S = 0.025
#: least share of the detrended speed's variance the equation of motion must explain before
#: its inertia and its channel skew are used: on the validation corpus R² ≥ 0.99 on both
#: sides of every record; a drive that is not the governed engine the drive-side equation
#: assumes gave R² = 0.40 and a skew of +4 ms (7 of its standard errors) that took the
#: damping to its bound (tests/ident/test_torque_zero.py)
MIN_R2 = 0.9
#: grid step of the skew search, s
SKEW_STEP_S = 0.00025
#: samples used by the regressions (evenly spaced: the integrals are smooth)
MAX_SAMPLES = 60_000
#: window samples above which the skew search brackets its minimum on every 4th sample
COARSE_SAMPLES = 10_000


@dataclass
class InertiaEstimate:
    """One side's inertia (kg·m²) with its standard error, the skew of its speed channel
    against the torque (s; positive: the speed arrives late) and notes.

    ``value`` is NaN (with ``why``) when the side is not identifiable from the record.
    """

    name: str
    value: float
    stderr: float
    skew_s: float = 0.0
    skew_stderr_s: float = math.nan
    r2: float = math.nan
    extra: dict[str, float] = field(default_factory=dict)
    why: str = ""

    @property
    def equation_holds(self) -> bool:
        """The side's equation of motion explains at least :data:`MIN_R2` of its speed, so
        its skew (and its prediction of the speed, :mod:`ident.fusion`) can be used."""
        return bool(self.r2 >= MIN_R2)

    @property
    def ok(self) -> bool:
        """A finite, positive estimate with a finite standard error."""
        return bool(np.isfinite(self.value) and self.value > 0 and np.isfinite(self.stderr))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {"name": self.name, "value": self.value, "stderr": self.stderr,
                "skew_s": self.skew_s, "skew_stderr_s": self.skew_stderr_s, "r2": self.r2,
                **self.extra, "why": self.why}


class _Windows:
    """Windows of at most ``w`` samples (and at least ``w_min``) inside the finite runs, as a
    flat index with a window label per sample, and per-window detrending.

    Runs shorter than ``w_min`` (between two dropped frames, say) are not used; a run is cut
    into windows of equal length close to ``w``. ``margin`` samples are kept clear at both
    ends of every run so that shifted reads stay inside it.
    """

    def __init__(self, runs: list[tuple[int, int]], w: int, step: int, margin: int = 0,
                 w_min: int = 16):
        self.margin = margin
        self.step = step
        idx, lab = [], []
        g = 0
        for a, b in runs:
            a2, b2 = a + margin, b - margin
            n = b2 - a2
            if n < w_min:
                continue
            # short records: at least four windows where the run allows (the robust
            # standard error needs several clusters)
            k = max(1, int(round(n / w)), min(4, n // w_min))
            edges = np.linspace(a2, b2, k + 1).round().astype(np.int64)
            for lo, hi in zip(edges[:-1], edges[1:], strict=True):
                ii = np.arange(lo, hi, step, dtype=np.int64)
                if ii.size < 4:
                    continue
                idx.append(ii)
                lab.append(np.full(ii.size, g, dtype=np.int64))
                g += 1
        self.n_windows = g
        self.idx = np.concatenate(idx) if idx else np.zeros(0, dtype=np.int64)
        self.lab = np.concatenate(lab) if lab else np.zeros(0, dtype=np.int64)
        cnt = np.bincount(self.lab, minlength=g).astype(float)
        self.cnt = np.maximum(cnt, 1.0)
        pos = self.idx.astype(float)
        pm = np.bincount(self.lab, pos, minlength=g) / self.cnt
        self.tc = pos - pm[self.lab]
        ss = np.bincount(self.lab, self.tc * self.tc, minlength=g)
        self.tss = np.where(ss > 0, ss, 1.0)

    def detrend(self, x: np.ndarray, t: np.ndarray | None = None, d: float = 0.0
                ) -> np.ndarray:
        """``x`` on the window samples (``x(t + d)`` by linear interpolation when ``d`` ≠ 0),
        each window with its mean and slope removed (flat array)."""
        if d and t is not None:
            # uniform grid: x(t + d) = x[i + m + f] by linear interpolation between samples
            q = d / float(t[1] - t[0])
            m = int(math.floor(q))
            if abs(m) + 1 > self.margin:
                raise ValueError("shift beyond the window margin")
            f = q - m
            a = (1.0 - f) * x[self.idx + m] + f * x[self.idx + m + 1]
        else:
            a = x[self.idx]
        g = self.n_windows
        mean = np.bincount(self.lab, a, minlength=g) / self.cnt
        a = a - mean[self.lab]
        slope = np.bincount(self.lab, a * self.tc, minlength=g) / self.tss
        return a - slope[self.lab] * self.tc


def _regress(y: np.ndarray, xs: list[np.ndarray], lab: np.ndarray, n_windows: int,
             cov_needed: bool = True) -> tuple[np.ndarray, np.ndarray, float,
                                                             float]:
    """Pooled least squares of detrended windows: coefficients, cluster-robust covariance
    (windows as clusters), R² and the residual sum of squares."""
    cols = [np.ascontiguousarray(v).ravel() for v in xs]
    yy = np.ascontiguousarray(y).ravel()
    p = len(cols)
    # einsum, not BLAS: a threaded ddot on a busy 2-core machine is 100× slower
    xtx = np.array([[float(np.einsum("i,i->", a, b)) for b in cols] for a in cols])
    xty = np.array([float(np.einsum("i,i->", a, yy)) for a in cols])
    try:
        inv = np.linalg.inv(xtx)
    except np.linalg.LinAlgError:
        return np.full(p, np.nan), np.full((p, p), np.nan), np.nan, np.nan
    beta = inv @ xty
    den = float(np.einsum("i,i->", yy, yy))
    rss = max(den - float(beta @ xty), 0.0)
    if not cov_needed:
        return beta, np.full((p, p), np.nan), (1.0 - rss / den) if den > 0 else np.nan, rss
    r = yy.copy()
    for b, c in zip(beta, cols, strict=True):
        r -= b * c
    rss = float(np.einsum("i,i->", r, r))
    nw = n_windows
    g = np.stack([np.bincount(lab, c * r, minlength=nw) for c in cols], axis=1)
    meat = g.T @ g * nw / max(nw - 1, 1)
    cov = inv @ meat @ inv
    return beta, cov, (1.0 - rss / den) if den > 0 else np.nan, rss


def _skew_search(cost: Any, coarse_cost: Any = None) -> tuple[float, float]:
    """Minimise ``cost(d)`` over the skew grid; parabolic refinement; (d, curvature-based
    half-width of a unit cost increase). ``coarse_cost`` (default ``cost``), a cheaper
    cost with the same minimum, brackets it on the coarse pass."""
    grid = np.arange(-MAX_SKEW_S, MAX_SKEW_S + 0.5 * SKEW_STEP_S, SKEW_STEP_S)
    # coarse pass every 4th point, then the fine grid around the best
    coarse = grid[::4]
    cc = np.array([(coarse_cost or cost)(d) for d in coarse])
    if not np.isfinite(cc).any():
        return 0.0, math.nan  # a degenerate regression (constant signals): no skew
    j = int(np.nanargmin(cc))
    lo = max(0, 4 * j - 4)
    hi = min(grid.size, 4 * j + 5)
    fine = grid[lo:hi]
    cf = np.array([cost(d) for d in fine])
    k = int(np.nanargmin(cf))
    d = float(fine[k])
    if 0 < k < fine.size - 1:
        y0, y1, y2 = cf[k - 1], cf[k], cf[k + 1]
        den = y0 - 2 * y1 + y2
        if den > 0:
            d += 0.5 * SKEW_STEP_S * (y0 - y2) / den
            return d, float(den / SKEW_STEP_S**2)
    return d, math.nan


def estimate_inertias(table: pd.DataFrame, rate: float, *, skew: bool = True
                      ) -> tuple[InertiaEstimate, InertiaEstimate]:
    """I2 from the machine-side and I1 from the drive-side equation of motion.

    Parameters
    ----------
    table : DataFrame
        Signal table: ``time`` s, ``torque`` N·m, ``speed_in``/``speed_out`` rad/s, and
        ``load_torque`` N·m (for I2) and/or ``drive_torque`` N·m (for I1; else the governed
        engine law is assumed).
    rate : float
        Sample rate, Hz.
    skew : bool
        Estimate each speed channel's delay against the torque.

    Returns
    -------
    (InertiaEstimate, InertiaEstimate)
        Drive side (I1), machine side (I2).
    """
    t = table["time"].to_numpy(dtype=float)
    dt = 1.0 / rate
    w = max(int(round(WINDOW_S * rate)), 16)
    out = []
    for side in ("I1", "I2"):
        speed = "speed_in" if side == "I1" else "speed_out"
        need = ["torque", speed] + (["load_torque"] if side == "I2" else [])
        if side == "I2" and "load_torque" not in table.columns:
            out.append(InertiaEstimate(side, math.nan, math.nan, why=(
                "not identifiable: the machine's load torque is not recorded; map "
                "load_torque (the machine's input torque transducer) to identify I2 from "
                "I2·ω̇2 = T − T_L")))
            continue
        if speed not in table.columns:
            out.append(InertiaEstimate(side, math.nan, math.nan,
                                       why=f"not identifiable: no {speed} channel"))
            continue
        drive = side == "I1" and "drive_torque" in table.columns
        if drive:
            need.append("drive_torque")
        ok = np.ones(t.size, dtype=bool)
        for ch in need:
            ok &= np.isfinite(table[ch].to_numpy(dtype=float))
        margin = int(math.ceil(MAX_SKEW_S * rate)) + 2
        w_min = max(int(round(MIN_WINDOW_S * rate)), 16)
        runs = [(a, b) for a, b in true_runs(ok) if b - a >= w_min + 2 * margin]
        n_used = sum(b - a for a, b in runs)
        step = max(1, n_used // MAX_SAMPLES)
        win = _Windows(runs, w, step, margin=margin, w_min=w_min)
        if win.n_windows < 2:
            out.append(InertiaEstimate(side, math.nan, math.nan, why=(
                f"not identifiable: fewer than two stretches of {MIN_WINDOW_S:g} s without "
                "a gap in " + ", ".join(need))))
            continue
        om = table[speed].to_numpy(dtype=float)
        force = side_force(table, side)
        integ = np.zeros(t.size)
        theta = np.zeros(t.size)
        for a, b in runs:
            integ[a:b] = integrate_trapezoid(np.nan_to_num(force[a:b]), dt)
            if side == "I1" and not drive:
                theta[a:b] = integrate_trapezoid(om[a:b] - np.mean(om[a:b]), dt)
        governed = side == "I1" and not drive
        # the speed is delayed by d: ω_meas(t) = ω(t − d) = F(t − d)/I. The smooth integral
        # is shifted, never the noisy speed: interpolating a noisy signal at a fractional
        # shift averages its noise and makes every half-sample shift look better
        y_w = win.detrend(om)
        th_w = win.detrend(theta) if governed else None

        def fit_at(d: float, cov_needed: bool = False, win: _Windows = win,
                   integ: np.ndarray = integ, th_w: np.ndarray | None = th_w,
                   y_w: np.ndarray = y_w) -> tuple[np.ndarray, np.ndarray, float, float]:
            xs = [win.detrend(integ, t, -d)]
            if th_w is not None:
                xs.append(th_w)
            return _regress(y_w, xs, win.lab, win.n_windows, cov_needed)

        d_est, curv = 0.0, math.nan
        if skew:
            coarse = None
            if win.idx.size > 4 * COARSE_SAMPLES:
                # the coarse pass only brackets the minimum: every 4th window sample does
                cw = _Windows(runs, w, 4 * step, margin=margin, w_min=w_min)
                if cw.n_windows == win.n_windows:
                    cy = cw.detrend(om)
                    cth = cw.detrend(theta) if governed else None
                    coarse = lambda d, cw=cw, cy=cy, cth=cth, ig=integ: fit_at(  # noqa: E731
                        d, False, cw, ig, cth, cy)[3]
            d_est, curv = _skew_search(lambda d: fit_at(d)[3], coarse)
        beta, cov, r2, rss = fit_at(d_est, True)
        nres = win.idx.size
        s2 = rss / max(nres - len(beta), 1)
        # skew standard error from the cost curvature, inflated like the coefficients
        # (cluster-robust over naive)
        fx = win.detrend(integ, t, -d_est)
        naive = s2 / float(np.einsum("i,i->", fx, fx))
        infl = math.sqrt(max(cov[0, 0] / naive, 1.0)) if naive > 0 else 1.0
        d_se = (math.sqrt(2.0 * s2 / curv) * infl) if np.isfinite(curv) and curv > 0 \
            else math.nan
        b0 = float(beta[0])
        extra: dict[str, float] = {"windows": float(win.n_windows),
                                   "noise_psd0": _long_run_psd(
                                       y_w - _fitted(fit_at, d_est, beta, win, integ, t, th_w),
                                       win, step / rate)}
        if governed and len(beta) > 1:
            extra["governor_gain"] = float(-beta[1] / b0) if b0 != 0 else math.nan
        if not np.isfinite(b0) or b0 <= 0 or not np.isfinite(cov[0, 0]):
            out.append(InertiaEstimate(side, math.nan, math.nan, d_est, d_se, r2, extra,
                                       why=_why_not(side, b0, r2)))
            continue
        inertia = 1.0 / b0
        var_b = max(float(cov[0, 0]), 0.0)
        if np.isfinite(d_se) and d_se > 0:
            # d and b are estimated jointly: b's marginal variance adds its sensitivity to
            # the skew times the skew's variance (the regression's is conditional on d)
            db = (float(fit_at(d_est + SKEW_STEP_S)[0][0])
                  - float(fit_at(d_est - SKEW_STEP_S)[0][0])) / (2.0 * SKEW_STEP_S)
            if np.isfinite(db):
                var_b += (db * d_se) ** 2
                extra["skew_share_of_se"] = float(abs(db) * d_se / math.sqrt(var_b))
        se = math.sqrt(var_b) / b0**2
        est = InertiaEstimate(side, inertia, se, d_est, d_se, r2, extra)
        if se > inertia or not est.equation_holds:
            est.why = _why_not(side, b0, r2)
        out.append(est)
    return out[0], out[1]


def _fitted(fit_at: Any, d: float, beta: np.ndarray, win: _Windows, integ: np.ndarray,
            t: np.ndarray, th_w: np.ndarray | None) -> np.ndarray:
    """The regression's fitted speed (detrended windows) at skew ``d``."""
    out = beta[0] * win.detrend(integ, t, -d)
    if th_w is not None and beta.size > 1:
        out = out + beta[1] * th_w
    return out


#: block length of the batch-means estimate of the speed error's long-run variance, s
BLOCK_S = 0.25


def _long_run_psd(r: np.ndarray, win: _Windows, h: float) -> float:
    """One-sided low-frequency PSD level of the speed error, (rad/s)²/Hz, by batch means.

    ``r`` is the speed regression's residual on the window samples (interval ``h`` s). Block
    means over :data:`BLOCK_S` inside each window give the long-run variance
    ``LRV = B·Var(block mean)`` (B samples a block) whatever the error's colour (coloured
    sensor noise, interpolated slow messages); the PSD level at low frequency is ``2·h·LRV``.
    """
    b = max(int(round(BLOCK_S / h)), 1)
    if r.size < 4 * b:
        return float("nan")
    pos = np.arange(r.size)
    # block label: window label and position within the window
    start = np.concatenate(([0], np.flatnonzero(np.diff(win.lab)) + 1))
    first = np.repeat(start, np.diff(np.concatenate((start, [r.size]))))
    blk = win.lab * 1_000_000 + (pos - first) // b
    _, inv, cnt = np.unique(blk, return_inverse=True, return_counts=True)
    means = np.bincount(inv, r) / cnt
    full = cnt == b
    if np.count_nonzero(full) < 4:
        return float("nan")
    lrv = b * float(np.var(means[full]))
    return 2.0 * h * lrv


def _why_not(side: str, b0: float, r2: float) -> str:
    if side == "I1":
        return ("not identifiable: the drive-side speed does not follow the shaft torque "
                f"(R² = {r2:.2g}); the drive acts like a speed source or the engine is not "
                "governed as assumed; map drive_torque (EEC1 actual engine percent torque × "
                "EC1 reference torque) to identify I1")
    return (f"not identifiable: the machine-side speed does not follow T − T_L (R² = {r2:.2g}); "
            "check the load_torque sign and channel")


def side_force(table: pd.DataFrame, side: str) -> np.ndarray:
    """The torque (N·m) that accelerates one side's inertia, as the equations of motion use
    it: ``I2``: T − T_L; ``I1``: T_drive − T with a mapped engine torque, else −T (the
    governed engine's own torque is the regression's constant and speed term)."""
    tq = table["torque"].to_numpy(dtype=float)
    if side == "I2":
        return tq - table["load_torque"].to_numpy(dtype=float)
    if "drive_torque" in table.columns:
        return table["drive_torque"].to_numpy(dtype=float) - tq
    return -tq


def align_speeds(table: pd.DataFrame, skews: dict[str, float]) -> pd.DataFrame:
    """A copy of the table with each speed channel shifted by its skew, ``ω(t + d)``, so
    that it lines up with the torque; the last ``d`` seconds of every finite run (where
    the shift would need data past the run) become NaN, never extrapolated."""
    out = table.copy()
    t = table["time"].to_numpy(dtype=float)
    for ch, d in skews.items():
        if ch not in out.columns or d == 0.0 or not np.isfinite(d):
            continue
        x = out[ch].to_numpy(dtype=float)
        y = np.full_like(x, np.nan)
        for a, b in true_runs(np.isfinite(x)):
            tt = t[a:b]
            q = tt + d
            v = np.interp(q, tt, x[a:b])
            v[(q < tt[0]) | (q > tt[-1])] = np.nan
            y[a:b] = v
        out[ch] = y
    out.attrs = dict(table.attrs)
    return out
