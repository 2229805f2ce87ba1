"""Dynamic fit (output error): simulate the driveline with the measured excitation and fit
the simulated shaft torque and speeds to the measured ones (issue 4, estimator 2).

The two-inertia model of MODEL.md (eqs. 1-2 with the shaft element laws of section 3) is
integrated by the compiled ``sim`` kernel with the measured inputs: ``load_torque`` on the
machine inertia and, on the tractor side, either the measured ``drive_torque`` (then I1 and
I2 are both identified and ``speed_in`` is fitted too) or the measured ``speed_in`` as a
prescribed motion (then I1 does not enter the model and is not fitted). Residuals are
(measured − simulated)/σ per channel, σ each channel's noise level estimated from the data
(:func:`ident.segments.noise_level`).

Strategy (see also :mod:`ident.segments` and :mod:`ident.output_error`):

1. **Start values** from the data unless given (``start=``, a characteristic estimate, or
   ``params``): I2 (and I1) from the inertia equation I·ω̇ = ΣT by linear regression, k and c
   from Ṫ = k·ẏ + c·ÿ on the samples in contact, k1 from the extra regressor |T|·ẏ/k,
   the slip torque from the torque's saturation level, the gap range from the twist range.
2. **Multiple shooting**: segments of ``segment_s`` (default 5 s for the smooth models, 1 s
   with a threshold) with fitted initial states per segment (nuisance parameters): the
   twist, and the speed of each torque-driven inertia, started from the smoothed
   measurement (a prescribed speed is the measurement itself).
3. **Global stage** for a threshold (backlash, free play, slip torque): a grid over the
   threshold, each grid value with a short least-squares fit of the other parameters on the
   first ≤ 10 s, the best grid value seeding
4. **the polish**: bounded Levenberg-Marquardt on the normal equations (:mod:`ident.lm`)
   on the whole record, with the structured finite-difference Jacobian (physical columns
   dense, nuisance columns compact) and the step by the Schur complement over the
   per-segment nuisance blocks: memory and time linear in the number of segments.
5. **Uncertainty**: covariance (J^T·J)^-1·χ²/(n − p) from the Jacobian at the solution,
   standard errors and 95% intervals (±1.96σ) of the physical parameters, marginalised over
   the nuisances (the inverse of the Schur complement, never the dense inverse).

``method`` other than ``"least_squares"`` hands the same residual (nuisances included as
lmfit parameters ``twist0_segNN``, ``speed_out0_segNN``) to :func:`lmfit.minimize` with that
method, without the global stage and the structured Jacobian (slower; for cross-checks).
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Mapping
from typing import Any

import lmfit
import numpy as np
import pandas as pd
from scipy.signal import butter, sosfiltfilt

from ident.errors import IdentificationError
from ident.estimator import EstimatorOutput
from ident.lm import BlockJacobian, NormalEquations, covariance_blocks, levenberg_marquardt
from ident.models import Candidate, candidate
from ident.output_error import (
    COL_ENGAGED,
    COL_MODE,
    GLOBALS,
    IDX,
    Channels,
    OutputErrorProblem,
)
from ident.segments import default_segment_s, derivative, noise_level, smooth, split
from ident.signal_table import SignalTableError, validate_signal_table
from sim.driveline import Driveline
from sim.elements import Form

#: threshold parameters that get the coarse global stage
THRESHOLDS = ("backlash", "freeplay", "slip_torque")
#: length of the record used by the global stage, s
GLOBAL_STAGE_S = 10.0
#: relative finite-difference step of the physical parameters
FD_STEP = 1e-4


# -- input --------------------------------------------------------------------------------
def _channels(table: pd.DataFrame) -> Channels:
    try:
        validate_signal_table(table, required=("torque",), source="dynamic fit")
    except SignalTableError as e:
        raise IdentificationError(str(e)) from None
    have = set(table.columns)
    if "load_torque" not in have and "drive_torque" not in have:
        raise IdentificationError(
            "dynamic fit: the excitation is not measured — channels 'load_torque' and "
            "'drive_torque' are both missing (the output-error fit needs at least one input "
            "torque; without them use the characteristic fit)")
    need = ["torque"]
    need.append("drive_torque" if "drive_torque" in have else "speed_in")
    need.append("load_torque" if "load_torque" in have else "speed_out")
    if "drive_torque" in have and "load_torque" not in have:
        need.append("speed_in")
    if "load_torque" in have:
        need.append("speed_out")
    missing = [c for c in dict.fromkeys(need) if c not in have]
    if missing:
        raise IdentificationError(
            f"dynamic fit: channel(s) {', '.join(repr(m) for m in missing)} missing; "
            f"found {', '.join(c for c in table.columns if c != 'time')} "
            "(speed_in is prescribed on the tractor side when drive_torque is not measured; "
            "speed_out is the fitted machine speed)")
    t = table["time"].to_numpy(dtype=float)
    t = t - t[0]

    def col(name: str, is_input: bool) -> np.ndarray | None:
        if name not in have:
            return None
        v = table[name].to_numpy(dtype=float)
        if is_input and not np.all(np.isfinite(v)):
            i = int(np.argmax(~np.isfinite(v)))
            raise IdentificationError(
                f"dynamic fit: input channel {name!r} has NaN/inf from t = {t[i]:.3f} s "
                "(the simulation needs the excitation everywhere; cut the record at the gap)")
        if np.ptp(v[np.isfinite(v)]) == 0.0 and name in ("torque", "load_torque"):
            raise IdentificationError(
                f"dynamic fit: channel {name!r} is constant — nothing excites the driveline")
        return v

    drive = col("drive_torque", True)
    load = col("load_torque", True)
    return Channels(
        time=t,
        torque=col("torque", False),  # type: ignore[arg-type]
        speed_in=col("speed_in", drive is None),
        speed_out=col("speed_out", load is None),
        load_torque=load,
        drive_torque=drive,
    )


def _lowpass(x: np.ndarray, rate: float, cutoff: float | None) -> np.ndarray:
    if cutoff is None or cutoff >= 0.45 * rate or x.size < 30:
        return x
    sos = butter(4, cutoff, fs=rate, output="sos")
    return np.asarray(sosfiltfilt(sos, x), dtype=float)


def _filtered_inputs(ch: Channels, cutoff: float | None) -> Channels:
    """The record with its input channels (torques applied, speeds prescribed) low-passed."""
    r = ch.rate

    def f(x: np.ndarray | None) -> np.ndarray | None:
        return None if x is None else _lowpass(x, r, cutoff)

    return Channels(
        time=ch.time, torque=ch.torque,
        speed_in=ch.speed_in if ch.drive_torque is not None else f(ch.speed_in),
        speed_out=ch.speed_out if ch.load_torque is not None else f(ch.speed_out),
        load_torque=f(ch.load_torque), drive_torque=f(ch.drive_torque))


# -- start values from the data -------------------------------------------------------------
def _regress(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ok = np.all(np.isfinite(a), axis=1) & np.isfinite(b)
    sol, *_ = np.linalg.lstsq(a[ok], b[ok], rcond=None)
    return np.asarray(sol)


def data_start(ch: Channels, model: str | Candidate, segments: list[Any]) -> dict[str, float]:
    """Rough start values from equation-error regressions on the data (see module doc)."""
    cand = candidate(model)
    rate = ch.rate
    tq = ch.torque
    out: dict[str, float] = {}
    tq_s = smooth(np.nan_to_num(tq), rate, 0.101)
    absq = float(np.nanquantile(np.abs(tq), 0.999))
    if ch.load_torque is not None and ch.speed_out is not None:
        acc = derivative(np.nan_to_num(ch.speed_out), rate, 0.101)
        rhs = tq_s - smooth(ch.load_torque, rate, 0.101)
        sol = _regress(np.column_stack([acc, np.ones_like(acc)]), rhs)
        out["I2"] = float(sol[0]) if sol[0] > 0 else 1.0
    if ch.drive_torque is not None and ch.speed_in is not None:
        acc = derivative(np.nan_to_num(ch.speed_in), rate, 0.101)
        rhs = smooth(ch.drive_torque, rate, 0.101) - tq_s
        sol = _regress(np.column_stack([acc, np.ones_like(acc)]), rhs)
        out["I1"] = float(sol[0]) if sol[0] > 0 else 1.0
    assert ch.speed_in is not None and ch.speed_out is not None
    yd = smooth(np.nan_to_num(ch.speed_in - ch.speed_out), rate, 0.101)
    ydd = derivative(yd, rate, 0.101)
    tdot = derivative(np.nan_to_num(tq), rate, 0.101)
    sel = np.abs(tq_s) > (0.2 * absq if not cand.plain else -1.0)
    if cand.slip:
        sel &= np.abs(tq_s) < 0.8 * absq
    if np.count_nonzero(sel) < 50:
        sel = np.ones_like(sel)
    sol = _regress(np.column_stack([yd[sel], ydd[sel]]), tdot[sel])
    k0 = float(sol[0]) if sol[0] > 0 else 1000.0
    c0 = float(sol[1]) if sol[1] > 0 else 0.01 * k0
    out["k"], out["c"] = k0, c0
    if cand.hardening:
        z = np.abs(tq_s) / k0 * yd
        sol = _regress(np.column_stack([yd[sel], z[sel], ydd[sel]]), tdot[sel])
        out["k"] = float(sol[0]) if sol[0] > 0 else k0
        out["k1"] = max(float(sol[1]), 0.01 * k0)
    if cand.slip:
        out["slip_torque"] = absq
    # twist range (speed integral, detrended per segment) bounds the gaps
    y = np.cumsum(np.nan_to_num(ch.speed_in - ch.speed_out)) / rate
    parts = []
    for s in segments:
        ys = y[s.start:s.stop]
        tt = np.arange(ys.size)
        p = np.polyfit(tt, ys, 1) if ys.size > 2 else np.zeros(2)
        parts.append(ys - np.polyval(p, tt))
    yy = np.concatenate(parts)
    span = float(np.quantile(yy, 0.995) - np.quantile(yy, 0.005))
    out["_twist_span"] = max(span, 1e-6)
    if cand.gap is not None:
        out[cand.gap] = 0.25 * span
    out["_absq"] = absq
    return out


def _initial_twist(g: np.ndarray, model: str | Candidate, t0: np.ndarray,
                   yd0: np.ndarray) -> np.ndarray:
    """Initial twist of each segment inverting the static law at the measured torque."""
    cand = candidate(model)
    k, c = g[IDX["k"]], g[IDX["c"]]
    u_t = t0 - c * yd0
    if cand.hardening and g[IDX["k1"]] > 0:
        k1 = g[IDX["k1"]]
        u = np.sign(u_t) * (-k + np.sqrt(k * k + 2.0 * k1 * np.abs(u_t))) / k1
    else:
        u = u_t / k
    return cand.initial_twist(u, t0, {n: float(g[i]) for n, i in IDX.items()})


# -- the least-squares core -------------------------------------------------------------------
class _Solver:
    """Maps the optimiser's vector (varied physical parameters, then initial twists) to the
    problem, caches the last residual for the Jacobian, and handles ``expr`` constraints."""

    def __init__(self, prob: OutputErrorProblem, pars: lmfit.Parameters, phys: list[str],
                 g_fixed: np.ndarray, vary_y0: bool) -> None:
        self.prob = prob
        self.pars = pars
        self.vary = [n for n in phys if pars[n].vary and not pars[n].expr]
        self.expr = [n for n in phys if pars[n].expr]
        self.vidx = [IDX[n] for n in self.vary]
        self.g_fixed = g_fixed.copy()
        self.vary_y0 = vary_y0
        self.n_seg = len(prob.segments)
        self.n_nu = len(prob.nuisance_names)
        self._x: np.ndarray | None = None
        self._r: np.ndarray | None = None
        self.y0_fixed = np.zeros((self.n_seg, self.n_nu))

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g = self.g_fixed.copy()
        nv = len(self.vary)
        g[self.vidx] = x[:nv]
        if self.expr:
            for n, v in zip(self.vary, x[:nv], strict=True):
                self.pars[n].value = float(v)
            self.pars.update_constraints()
            for n in self.expr:
                g[IDX[n]] = self.pars[n].value
        y0 = x[nv:].reshape(self.n_seg, self.n_nu) if self.vary_y0 else self.y0_fixed
        return g, y0

    def fun(self, x: np.ndarray) -> np.ndarray:
        g, y0 = self.unpack(x)
        r = self.prob.residual(g, y0)
        self._x, self._r = x.copy(), r.copy()
        return r

    def jac(self, x: np.ndarray) -> BlockJacobian:
        """Jacobian at x in block form (globals dense, nuisances compact)."""
        g, y0 = self.unpack(x)
        r0 = self._r if (self._x is not None and np.array_equal(x, self._x)) else None
        steps = np.array([FD_STEP * max(abs(g[j]), self.scale[j]) for j in self.vidx])
        upper = np.array([self.pars[n].max for n in self.vary])
        if self.expr:  # a constrained parameter moves with its sources: plain differences
            return self._plain_jac(x, r0)
        return self.prob.jacobian(g, y0, self.vidx, self.vary_y0, steps, upper, r0)

    def _plain_jac(self, x: np.ndarray, r0: np.ndarray | None) -> BlockJacobian:
        """Forward differences one variable at a time (the path with ``expr`` constraints,
        where a constrained parameter moves with its sources): one simulation per variable,
        nuisances included, stored in the same block form (a nuisance's column is kept on
        its own segment's rows only)."""
        if r0 is None:
            r0 = self.fun(x)
        nv = len(self.vary)
        n_nu = self.n_nu if self.vary_y0 else 0
        jg = np.empty((r0.size, nv))
        jn = np.zeros((r0.size, n_nu))
        for i in range(x.size):
            xp = x.copy()
            hs = FD_STEP * max(abs(x[i]), self.scale[self.vidx[i]] if i < nv else 1e-3)
            xp[i] += hs
            diff = (self.fun(xp) - r0) / hs
            if i < nv:
                jg[:, i] = diff
            else:
                seg, m = divmod(i - nv, n_nu)
                rows = self.prob.rows_of([seg])
                jn[rows, m] = diff[rows]
        self.fun(x)
        return BlockJacobian(glob=jg, nuis=jn, row_segment=self.prob.row_segment,
                             n_seg=self.n_seg if self.vary_y0 else 0)

    scale: np.ndarray = np.ones(len(GLOBALS))

    def solve(self, y0: np.ndarray, max_nfev: int) -> Any:
        self.y0_fixed = y0.copy()
        x0 = [self.pars[n].value for n in self.vary]
        lb = [self.pars[n].min for n in self.vary]
        ub = [self.pars[n].max for n in self.vary]
        if self.vary_y0:
            x0 += list(y0.ravel())
            lb += [-np.inf] * y0.size
            ub += [np.inf] * y0.size
        typ = [self.scale[j] for j in self.vidx]
        if self.vary_y0:
            typ += [1e-3, 1e-2, 1e-2][: self.n_nu] * self.n_seg
        return levenberg_marquardt(self.fun, self.jac, np.array(x0, dtype=float),
                                   np.array(lb, dtype=float), np.array(ub, dtype=float),
                                   typical=np.array(typ), max_nfev=max_nfev)


def _covariance(jac: BlockJacobian, chisqr: float, n_data: int,
                ) -> tuple[tuple[np.ndarray, np.ndarray] | None, str]:
    """Covariance (JᵀJ)⁻¹·χ²/(n − p) in blocks, without the dense (n_g + S·n_ν)² matrix.

    Nuisances without influence (a segment's initial twist while its clutch overruns the
    whole segment) are dropped first and get zero variance; a rank-deficient system is
    reported. Returns ``(cov_g, var_nu)`` — the covariance of the physical parameters
    marginalised over the nuisances (the inverse of the Schur complement,
    :func:`ident.lm.covariance_blocks`) and the nuisance variances (segments × kinds) — or
    None and the reason.
    """
    ne = NormalEquations.from_jacobian(jac)
    dg = np.diag(ne.agg)
    dn = np.einsum("smm->sm", ne.ann)
    norms_g, norms_n = np.sqrt(dg), np.sqrt(dn)
    ref = float(np.max(norms_g)) if norms_g.size else float(np.max(norms_n, initial=0.0))
    keep = norms_n > 1e-9 * max(ref, 1e-300)
    p = dg.size + int(np.count_nonzero(keep))
    if n_data <= p:
        return None, "fewer residuals than parameters"
    if np.any(dg == 0):
        return None, "a physical parameter does not affect the residuals (not identifiable)"
    # dropped nuisances: their rows and columns replaced by the identity
    mk = keep.astype(float)
    ne.agn = ne.agn * mk[:, None, :]
    ne.ann = ne.ann * mk[:, :, None] * mk[:, None, :]
    idx = np.arange(mk.shape[1])
    ne.ann[:, idx, idx] += 1.0 - mk
    blocks = covariance_blocks(ne)
    if blocks is None:
        return None, "the Jacobian is rank deficient (a parameter is not identifiable)"
    cov_g, var_nu = blocks
    f = chisqr / (n_data - p)
    return (cov_g * f, np.where(keep, var_nu * f, 0.0)), ""


# -- public API -------------------------------------------------------------------------------
def fit_dynamic(table: pd.DataFrame, model: str, *, driveline: Driveline | None = None,
                params: lmfit.Parameters | None = None, method: str = "least_squares",
                segment_s: float | None = None, start: Mapping[str, float] | None = None,
                max_nfev: int = 60, grid_points: int = 7,
                input_cutoff_hz: float | None = 50.0) -> EstimatorOutput:
    """Fit a candidate model to a record by output error (simulation), see the module doc.

    Parameters
    ----------
    table : DataFrame
        Signal table: ``time`` (s), ``torque`` (N·m), ``speed_in``, ``speed_out`` (rad/s)
        and at least one measured input torque, ``load_torque`` and/or ``drive_torque``
        (N·m, referred to the p.t.o. shaft).
    model : str
        A key of :data:`ident.models.MODELS`.
    driveline : Driveline, optional
        Known values: a two-inertia driveline whose referred inertias are taken as known
        (fixed; override with ``params``), whose shaft values seed the start values, and
        whose overrun clutch pitch (rad) and torque-law form are used.
    params : lmfit.Parameters, optional
        Overrides (value, bounds, ``vary``, ``expr``) of the physical parameters ``I1``
        (kg·m²), ``I2`` (kg·m²), ``k`` (N·m/rad), ``c`` (N·m·s/rad), ``backlash``,
        ``freeplay`` (rad), ``slip_torque`` (N·m), ``k1`` (N·m/rad²).
    method : str
        ``"least_squares"`` (the structured fast path) or any :func:`lmfit.minimize` method.
    segment_s : float, optional
        Shooting segment length, s (default :func:`ident.segments.default_segment_s`: 5 s
        for the smooth models, 1 s for those with a contact or clutch threshold; ``0`` for
        single shooting over the whole record).
    start : mapping of str → float, optional
        Start values (e.g. from the characteristic fit), overriding those from the data.
    max_nfev : int
        Iteration budget of the polish (function evaluations, Jacobians excluded).
    grid_points : int
        Number of grid values of the threshold's global stage.
    input_cutoff_hz : float or None
        The input channels (applied torques, prescribed speeds) are low-passed at this
        frequency, Hz (zero-phase 4th-order Butterworth), so that their sensor noise does
        not enter the simulation: a noisy prescribed speed puts c·noise into the simulated
        torque and biases c low (errors in variables). It must lie well above the
        driveline's modes and the excitation band; ``None`` disables the filter.

    Returns
    -------
    EstimatorOutput
        ``estimator="dynamic"``; ``extra`` holds ``segments`` (start/end s, fitted initial
        twist and its standard error), ``ci95``, ``fit_percent`` per channel, ``sigma``,
        ``global_stage`` (grid values and costs), ``events`` (shares of time disengaged or
        slipping and numbers of events), ``timing`` and ``inputs``.

    Raises
    ------
    IdentificationError
        Unknown model, missing channel (named), non-finite input, constant excitation, or a
        driveline that is not a two-inertia chain.
    """
    t_start = _time.perf_counter()
    try:
        cand = candidate(model)
    except KeyError as e:
        raise IdentificationError(e.args[0]) from None
    ch = _channels(table)
    pitch = 0.0
    form: Form = "physical"
    known: dict[str, float] = {}
    if driveline is not None:
        if driveline.n != 2 or driveline.shafts[0].hooke is not None:
            raise IdentificationError(
                f"dynamic fit: driveline {driveline.name!r} has {driveline.n} inertias"
                f"{' and a Hooke joint' if driveline.shafts[0].hooke else ''}; the dynamic "
                "fit identifies a two-inertia chain without joints (refer the chain to it)")
        sh = driveline.shafts[0]
        form = sh.form
        if sh.overrun is not None:
            p = sh.pitch_referred
            pitch = p if math.isfinite(p) else math.inf
        known = {"I1": float(driveline.inertia_vector[0]),
                 "I2": float(driveline.inertia_vector[1])}
    rate = ch.rate
    if segment_s is None:
        segment_s = default_segment_s(model)
    segments = split(ch.time.size, rate, segment_s)
    sigma = {"torque": noise_level(ch.torque)}
    if ch.speed_in is not None:
        sigma["speed_in"] = noise_level(ch.speed_in)
    if ch.speed_out is not None:
        sigma["speed_out"] = noise_level(ch.speed_out)
    ch_raw = ch
    ch = _filtered_inputs(ch_raw, input_cutoff_hz)
    prob = OutputErrorProblem(ch, model, segments, sigma, pitch=pitch, form=form)

    # ---- parameters: data < driveline < start < params ----------------------------------
    ds = data_start(ch_raw, model, segments)
    phys = []
    if prob.torque_driven_in:
        phys.append("I1")
    if prob.torque_driven_out:
        phys.append("I2")
    phys += ["k", "c"]
    phys += list(cand.element_parameters[:1])
    vals = {n: ds[n] for n in phys if n in ds}
    if driveline is not None:
        sh = driveline.shafts[0]
        dv = {"k": sh.k, "c": sh.c, "backlash": sh.gap_referred, "freeplay": sh.gap_referred,
              "slip_torque": sh.slip_torque_referred[0], "k1": sh.k1_referred}
        for n in phys:
            if n in dv and math.isfinite(dv[n]) and dv[n] > 0:
                vals[n] = float(dv[n])
        vals.update({n: v for n, v in known.items() if n in phys})
    if start:
        vals.update({n: float(v) for n, v in start.items() if n in phys})
    span = ds["_twist_span"]
    bounds = {"I1": (1e-6, np.inf), "I2": (1e-6, np.inf), "k": (1e-6, np.inf),
              "c": (0.02 * vals["c"] if cand.slip else 0.0, np.inf),
              "backlash": (0.0, max(span, 2.0 * vals.get("backlash", 0.0))),
              "freeplay": (0.0, max(span, 2.0 * vals.get("freeplay", 0.0))),
              "slip_torque": (1e-6, np.inf), "k1": (0.0, np.inf)}
    pars = lmfit.Parameters()
    for n in phys:
        lo, hi = bounds[n]
        pars.add(n, value=float(np.clip(vals[n], lo, hi)), min=lo, max=hi,
                 vary=n not in known)
    if params is not None:
        for n, p in params.items():
            if n in pars:
                pars[n].set(value=p.value, min=p.min, max=p.max, vary=p.vary,
                            expr=p.expr or None)
    pars.update_constraints()
    g0 = np.zeros(len(GLOBALS))
    g0[IDX["I1"]] = g0[IDX["I2"]] = 1.0
    for n in phys:
        g0[IDX[n]] = pars[n].value
    scale = np.abs(g0).copy()
    scale[IDX["backlash"]] = scale[IDX["freeplay"]] = max(span, 1e-6)
    scale[IDX["k1"]] = max(scale[IDX["k1"]], 0.01 * g0[IDX["k"]])
    scale[scale == 0] = 1.0

    starts = np.array([s.start for s in segments])
    t_seg = smooth(np.nan_to_num(ch.torque), rate)[starts]
    yd_seg = prob.w1_0 - prob.w2_0
    extra: dict[str, Any] = {"inputs": {"drive": "drive_torque" if prob.torque_driven_in
                                        else "speed_in (prescribed)",
                                        "load": "load_torque" if prob.torque_driven_out
                                        else "speed_out (prescribed)"},
                             "sigma": dict(prob.sigma), "start": {n: pars[n].value
                                                                  for n in phys},
                             "pitch": pitch, "form": form}
    timing: dict[str, float] = {}

    if method != "least_squares":
        return _fit_lmfit(prob, pars, phys, g0, model, method, t_seg, yd_seg, extra, t_start)

    # ---- global stage on the threshold ------------------------------------------------------
    thr = next((n for n in phys if n in THRESHOLDS and pars[n].vary), None)
    if thr is not None:
        t1 = _time.perf_counter()
        n_sub = min(ch.time.size, int(round(GLOBAL_STAGE_S * rate)) + 1)
        sub = Channels(ch.time[:n_sub], ch.torque[:n_sub],
                       *(None if a is None else a[:n_sub] for a in
                         (ch.speed_in, ch.speed_out, ch.load_torque, ch.drive_torque)))
        sub_segs = split(n_sub, rate, segment_s)
        sprob = OutputErrorProblem(sub, model, sub_segs, prob.sigma, pitch=pitch, form=form)
        lo, hi = pars[thr].min, pars[thr].max
        if thr == "slip_torque":
            absq = ds["_absq"]
            grid = np.linspace(0.6 * absq, 1.05 * absq, grid_points)
        else:
            grid = np.linspace(0.0, hi, grid_points)
        grid = np.unique(np.clip(np.append(grid, pars[thr].value), lo, hi))
        costs = []
        best: tuple[float, np.ndarray] | None = None
        for v in grid:
            gp = pars.copy()
            gp[thr].set(value=float(v), vary=False)
            gs = g0.copy()
            gs[IDX[thr]] = v
            sol = _Solver(sprob, gp, phys, gs, vary_y0=True)
            sol.scale = scale
            y0 = sprob.nuisance_start(_initial_twist(gs, model, t_seg[: len(sub_segs)],
                                                     (sprob.w1_0 - sprob.w2_0)))
            res = sol.solve(y0, max_nfev=6)
            cost = float(2.0 * res.cost)
            costs.append(cost)
            if best is None or cost < best[0]:
                gb, _ = sol.unpack(res.x)
                best = (cost, gb)
        assert best is not None
        for n in phys:
            if pars[n].vary and not pars[n].expr:
                pars[n].value = float(np.clip(best[1][IDX[n]], pars[n].min, pars[n].max))
        g0 = best[1].copy()
        extra["global_stage"] = {"parameter": thr, "grid": grid.tolist(), "cost": costs,
                                 "record_s": (n_sub - 1) / rate, "nfev": sprob.nfev}
        timing["global_stage_s"] = _time.perf_counter() - t1

    # ---- polish ---------------------------------------------------------------------------------
    t2 = _time.perf_counter()
    sol = _Solver(prob, pars, phys, g0, vary_y0=True)
    sol.scale = scale
    y0 = prob.nuisance_start(_initial_twist(g0, model, t_seg, yd_seg))
    res = sol.solve(y0, max_nfev=max_nfev)
    g, y0 = sol.unpack(res.x)
    r = prob.residual(g, y0)
    timing["polish_s"] = _time.perf_counter() - t2
    jac = res.jac
    n_ok = int(sum(np.count_nonzero(w) for w in prob.weight.values()))
    chisqr = float(r @ r)
    assert isinstance(jac, BlockJacobian)
    cov, cov_msg = _covariance(jac, chisqr, n_ok)
    nv = len(sol.vary)
    messages = [str(res.message)]
    success = bool(res.status > 0)
    if not success:
        messages.insert(0, f"not converged within {max_nfev} evaluations")
    out = _finish(prob, pars, phys, sol, g, y0, r, cov, model, extra)
    if cov is None:
        success = False
        messages.insert(0, f"no covariance: {cov_msg}")
    problems = _sanity(pars, sol, model, extra)
    if problems:
        success = False
        messages = problems + messages
    timing["total_s"] = _time.perf_counter() - t_start
    extra["timing"] = timing
    extra["nfev_simulations"] = prob.nfev
    extra["iterations"] = int(res.njev)
    return EstimatorOutput(
        model=model, estimator="dynamic", params=pars, residual=r,
        measured={c: np.where(prob.weight[c] > 0, prob.meas[c], np.nan) for c in prob.outputs},
        predicted=prob.predicted(), n_data=n_ok,
        n_free=nv + (y0.size if sol.vary_y0 else 0), success=success,
        message="; ".join(messages), nfev=int(res.nfev), covar=out,
        var_names=list(sol.vary), extra=extra)


def _finish(prob: OutputErrorProblem, pars: lmfit.Parameters, phys: list[str], sol: _Solver,
            g: np.ndarray, y0: np.ndarray, r: np.ndarray,
            cov: tuple[np.ndarray, np.ndarray] | None, model: str, extra: dict[str, Any],
            ) -> np.ndarray | None:
    """Write values, stderr and intervals; segment and event statistics into ``extra``.

    ``cov`` is :func:`_covariance`'s (physical covariance, nuisance variances); returns the
    physical covariance."""
    for n in phys:
        pars[n].value = float(g[IDX[n]])
        pars[n].stderr = None
    ci: dict[str, tuple[float, float]] = {}
    if cov is not None:
        for i, n in enumerate(sol.vary):
            se = float(math.sqrt(max(cov[0][i, i], 0.0)))
            pars[n].stderr = se
            ci[n] = (pars[n].value - 1.96 * se, pars[n].value + 1.96 * se)
    extra["ci95"] = ci
    t = prob.ch.time
    segs = []
    nn = prob.nuisance_names
    for i, s in enumerate(prob.segments):
        e: dict[str, Any] = {"start_s": float(t[s.start]), "end_s": float(t[s.stop - 1])}
        for m, name in enumerate(nn):
            e[name] = float(y0[i, m])
            e[name + "_stderr"] = (float(math.sqrt(max(cov[1][i, m], 0.0)))
                                   if cov is not None and sol.vary_y0 else None)
        segs.append(e)
    extra["segments"] = segs
    fp = {}
    for c in prob.outputs:
        w = prob.weight[c] > 0
        y = prob.meas[c][w]
        yhat = prob.out[w, {"torque": 4, "speed_in": 2, "speed_out": 3}[c]]
        den = float(np.linalg.norm(y - y.mean()))
        fp[c] = 100.0 * (1.0 - float(np.linalg.norm(y - yhat)) / den) if den > 0 else 0.0
    extra["fit_percent"] = fp
    eng = prob.out[:, COL_ENGAGED]
    mode = prob.out[:, COL_MODE]
    ev: dict[str, float] = {}
    cand = candidate(model)
    if cand.opens:
        dis = eng < 0.5
        ev["share_disengaged"] = float(np.mean(dis))
        ev["disengagements"] = float(np.count_nonzero(np.diff(dis.astype(int)) == 1))
    if cand.slip:
        sl = mode != 0.0
        ev["share_slipping"] = float(np.mean(sl))
        ev["slip_events"] = float(np.count_nonzero(np.diff(sl.astype(int)) == 1))
    extra["events"] = ev
    if cov is None:
        return None
    return cov[0].copy()


def _sanity(pars: lmfit.Parameters, sol: _Solver, model: str,
            extra: dict[str, Any]) -> list[str]:
    """Reasons to distrust a converged fit (the data do not support the model)."""
    msgs = []
    ev = extra["events"]
    cand = candidate(model)
    if cand.opens and ev.get("share_disengaged", 1.0) == 0.0:
        msgs.append("the shaft never disengages in the fitted model: the data do not support "
                    f"the {model!r} model (its gap/clutch is not identifiable)")
    if cand.slip and ev.get("share_slipping", 1.0) == 0.0:
        msgs.append("the clutch never slips in the fitted model: slip_torque is only bounded "
                    "below by the peak torque, not identifiable")
    for n in sol.vary:
        p = pars[n]
        tol = 1e-6 * max(abs(p.value), 1e-12)
        if (np.isfinite(p.min) and p.value - p.min <= tol and n not in ("c", "k1")) or (
                np.isfinite(p.max) and p.max - p.value <= tol):
            msgs.append(f"{n} = {p.value:.6g} sits at its bound [{p.min:.6g}, {p.max:.6g}]")
    return msgs


def _fit_lmfit(prob: OutputErrorProblem, pars: lmfit.Parameters, phys: list[str],
               g0: np.ndarray, model: str, method: str, t_seg: np.ndarray,
               yd_seg: np.ndarray, extra: dict[str, Any], t_start: float) -> EstimatorOutput:
    """Any lmfit method on the same residual (nuisances as lmfit parameters)."""
    allp = pars.copy()
    nu0 = prob.nuisance_start(_initial_twist(g0, model, t_seg, yd_seg))
    shape = nu0.shape
    names = [f"{kind}_seg{i:02d}" for i in range(shape[0]) for kind in prob.nuisance_names]
    for n, v in zip(names, nu0.ravel(), strict=True):
        allp.add(n, value=float(v))

    def resid(p: lmfit.Parameters) -> np.ndarray:
        g = g0.copy()
        for n in phys:
            g[IDX[n]] = p[n].value
        return prob.residual(g, np.array([p[n].value for n in names]).reshape(shape))

    res = lmfit.minimize(resid, allp, method=method)
    g = g0.copy()
    for n in phys:
        g[IDX[n]] = res.params[n].value
        pars[n].value = res.params[n].value
        pars[n].stderr = res.params[n].stderr
    nu = np.array([res.params[n].value for n in names]).reshape(shape)
    r = prob.residual(g, nu)
    vary = [n for n in phys if pars[n].vary and not pars[n].expr]
    covar = None
    if res.covar is not None:
        idx = [res.var_names.index(n) for n in vary]
        covar = res.covar[np.ix_(idx, idx)]
    extra["ci95"] = {n: (pars[n].value - 1.96 * pars[n].stderr,
                         pars[n].value + 1.96 * pars[n].stderr)
                     for n in vary if pars[n].stderr is not None}
    extra["timing"] = {"total_s": _time.perf_counter() - t_start}
    n_ok = int(sum(np.count_nonzero(w) for w in prob.weight.values()))
    return EstimatorOutput(
        model=model, estimator="dynamic", params=pars, residual=r,
        measured={c: prob.meas[c].copy() for c in prob.outputs}, predicted=prob.predicted(),
        n_data=n_ok, n_free=len(vary) + len(names), success=bool(res.success),
        message=str(res.message), nfev=int(res.nfev), covar=covar, var_names=vary,
        extra=extra)
