"""Characteristic fit (equation error): the shaft torque against twist and twist rate.

The measured torque is compared sample by sample with the torque law of a candidate model
(:mod:`ident.laws`) evaluated on the reconstructed twist (:mod:`ident.twist`)::

    r_i = (T_i − T_model(y_base,i + twist_offset + twist_drift·t_i, ẏ_i; θ)) / σ_T

with σ_T the torque noise SD estimated from the record. No simulation is needed and the
load need not be measured, so it works on field data.

Strategy (thresholds make finite-difference Jacobians stall, so the fit never starts cold):

1. **Start values from the data** (:func:`ident.char_start.data_start`): a trimmed linear
   regression in the loaded region gives k, c, the offset, the drift and the dead band.
   Values given by the caller in ``params`` are used as start values instead.
2. **Global stage** (:func:`ident.char_start.grid_thresholds`): a coarse then fine grid over
   the 1-2 threshold parameters (γ0, the twist offset that places the engagement), with k and
   c solved linearly at every point, on a subsample.
3. **Annealing**: smoothed laws with widths ε = 0.3, 0.1, 0.03 of the twist scale, each
   fitted by lmfit on the subsample, then
4. **Polish**: the hard law on all samples with lmfit (``method``, default
   ``"least_squares"``). The standard errors and the covariance are lmfit's, from the
   Jacobian of the hard-law residual at the solution (scaled by the reduced χ²). The
   physical laws are continuous in every parameter, so the Jacobian exists almost
   everywhere there; the equation-error residuals are taken as independent, which is
   optimistic when the model error is coloured (see ``extra["residual_lag1"]``).

Slip clutch: the accumulated slip shifts the twist after each slip event; the events are
detected where the torque sits on its plateau while the twist runs on
(:mod:`ident.slip_segments`), each stuck segment gets its own twist offset, and the offsets
are solved in closed form inside the residual (variable projection), so lmfit varies only
``k``, ``c``, ``slip_torque`` and ``twist_drift``. ``twist_offset`` is the first segment's.

Unidentifiable structure is reported, never guessed: ``success=False`` with a message that
says why, and the unidentifiable parameter's value set to NaN (``extra["unidentifiable"]``).
"""

from __future__ import annotations

import math
import time as _time
from typing import Any

import lmfit
import numpy as np
import pandas as pd

from ident.char_start import data_start, grid_thresholds, noise_scale
from ident.laws import torque_law
from ident.params import MODELS, EstimatorOutput, IdentificationError
from ident.slip_segments import detect_slip, segment_offsets
from ident.twist import NanPolicy, TwistRecord, TwistSource, reconstruct_twist

#: smoothing widths of the annealing stages, as fractions of the twist scale
ANNEAL = (0.3, 0.1, 0.03)
#: samples used by the global stage and by the annealing (the polish uses all)
GRID_SAMPLES = 10_000
ANNEAL_SAMPLES = 20_000


def default_parameters(model: str, n_segments: int = 1, twist_from_angles: bool = False
                       ) -> lmfit.Parameters:
    """The lmfit Parameters of a model, with physical names, bounds and placeholders.

    Parameters
    ----------
    model : str
        A key of :data:`ident.params.MODELS`.
    n_segments : int
        Finite segments of the record; segments after the first get ``twist_offset_<i>``.
    twist_from_angles : bool
        The twist comes from the angles: ``twist_offset`` and ``twist_drift`` are fixed at 0.
    """
    p = lmfit.Parameters()
    p.add("k", value=1.0, min=0.0)
    p.add("c", value=0.0, min=0.0)
    if model == "backlash":
        p.add("backlash", value=0.0, min=0.0)
    if model == "freeplay-overrun":
        p.add("freeplay", value=0.0, min=0.0)
    if model == "slip":
        p.add("slip_torque", value=1.0, min=0.0)
    if model == "hardening":
        p.add("k1", value=0.0)
    p.add("overrun", value=1.0 if model in ("overrun", "freeplay-overrun") else 0.0,
          vary=False)
    p.add("twist_offset", value=0.0, vary=not twist_from_angles)
    p.add("twist_drift", value=0.0, vary=not twist_from_angles)
    for i in range(1, n_segments):
        p.add(f"twist_offset_{i}", value=0.0, vary=not twist_from_angles)
    return p


def _merge(p: lmfit.Parameters, user: lmfit.Parameters | None) -> set[str]:
    """Copy the caller's values, bounds, vary flags and expressions; return the names given."""
    given: set[str] = set()
    if user is None:
        return given
    for name, up in user.items():
        if name not in p:
            raise IdentificationError(f"parameter {name!r} is not part of this model; "
                                      f"expected one of {', '.join(p)}")
        q = p[name]
        q.set(value=up.value, vary=up.vary, min=up.min, max=up.max, expr=up.expr)
        given.add(name)
    return given


def _offsets(p: lmfit.Parameters | dict[str, float], n_seg: int) -> np.ndarray:
    vals = p.valuesdict() if isinstance(p, lmfit.Parameters) else p
    return np.array([vals["twist_offset"]] + [vals[f"twist_offset_{i}"]
                                              for i in range(1, n_seg)])


class _Problem:
    """Residual of one model on (a subsample of) a record."""

    def __init__(self, model: str, rec: TwistRecord, sigma: float, idx: np.ndarray | None,
                 slip: Any = None):
        self.model = model
        self.rec = rec
        self.sigma = sigma
        sl = slice(None) if idx is None else idx
        self.t = rec.time[sl]
        self.y0 = rec.twist[sl]
        self.yd = rec.twist_rate[sl]
        self.tq = rec.torque[sl]
        self.seg = rec.segment[sl]
        self.n_seg = rec.n_segments
        self.eps = 0.0
        self.slip = slip
        self.out = np.empty_like(self.tq)
        if slip is not None:
            self.sseg = slip.segment[sl]
            self.stuck = ~slip.slipping[sl]
            self.n_sseg = int(slip.segment.max()) + 1

    def slip_offsets(self, v: dict[str, float]) -> np.ndarray:
        sub = TwistRecord(self.t, self.tq, self.y0, self.yd, self.sseg, "", 1.0)
        return segment_offsets(sub, self.sseg, self.stuck, v["k"], v["c"], v["twist_drift"],
                               self.n_sseg)

    def predict(self, p: lmfit.Parameters) -> np.ndarray:
        v = p.valuesdict()
        if self.model == "slip":
            off = self.slip_offsets(v)
            y = self.y0 + off[self.sseg] + v["twist_drift"] * self.t
        else:
            y = self.y0 + _offsets(v, self.n_seg)[self.seg] + v["twist_drift"] * self.t
        yd = self.yd + v["twist_drift"]  # the rate of the modelled twist
        return torque_law(self.model, y, yd, k=v["k"], c=v["c"],
                          backlash=v.get("backlash", 0.0), freeplay=v.get("freeplay", 0.0),
                          k1=v.get("k1", 0.0), slip_torque=v.get("slip_torque", math.inf),
                          eps=self.eps, out=self.out)

    def residual(self, p: lmfit.Parameters) -> np.ndarray:
        return (self.tq - self.predict(p)) / self.sigma


def _data_value(pname: str, start: dict[str, Any], q: lmfit.Parameter) -> float:
    """The data-based start value of a parameter (the current value if there is none)."""
    key = {"twist_drift": "drift", "backlash": "gap", "freeplay": "gap"}.get(pname, pname)
    if pname.startswith("twist_offset"):
        offs = np.asarray(start.get("offsets", []))
        i = 0 if pname == "twist_offset" else int(pname.rsplit("_", 1)[1])
        val = float(offs[i]) if i < offs.size else q.value
    else:
        val = float(start.get(key, q.value))
    if not np.isfinite(val):
        return float(q.value)
    return float(np.clip(val, q.min, q.max))


def _check_signals(rec: TwistRecord, sigma: float, name: str) -> None:
    span_t = float(np.ptp(rec.torque))
    span_y = float(np.ptp(rec.twist))
    if span_t <= 10.0 * sigma or span_t == 0.0:
        raise IdentificationError(
            f"{name}: nothing to identify: the torque is constant (range {span_t:.3g} N·m, "
            f"noise {sigma:.3g} N·m); the record needs torque variation")
    if span_y == 0.0 or np.ptp(rec.twist_rate) == 0.0:
        raise IdentificationError(
            f"{name}: nothing to identify: the twist is constant (the speeds or angles do "
            "not change relative to each other)")


def _subsample(n: int, m: int) -> np.ndarray:
    step = max(1, n // m)
    return np.arange(0, n, step)


def _minimize(prob: _Problem, p: lmfit.Parameters, method: str, max_nfev: int | None
              ) -> lmfit.minimizer.MinimizerResult:
    mini = lmfit.Minimizer(prob.residual, p)
    kws: dict[str, Any] = {}
    if max_nfev is not None:
        kws["max_nfev"] = max_nfev
    if method == "least_squares":
        kws["x_scale"] = "jac"
    return mini.minimize(method=method, **kws)


def fit_characteristic(table: pd.DataFrame, model: str, *, params: lmfit.Parameters | None = None,
                       method: str = "least_squares", nan_policy: NanPolicy = "raise",
                       twist_source: TwistSource = "auto", lowpass: float | None = None,
                       global_stage: bool = True, name: str = "signal table"
                       ) -> EstimatorOutput:
    """Fit a candidate model's torque law to the measured torque, twist and twist rate.

    Parameters
    ----------
    table : DataFrame
        Signal table: ``time`` (s), ``torque`` (N·m), ``speed_in``/``speed_out`` (rad/s) and/or
        ``angle_in``/``angle_out`` (rad).
    model : str
        A key of :data:`ident.params.MODELS`.
    params : lmfit.Parameters, optional
        Overrides (by name: ``k`` N·m/rad, ``c`` N·m·s/rad, ``backlash``/``freeplay`` rad,
        ``slip_torque`` N·m, ``k1`` N·m/rad², ``twist_offset`` rad, ``twist_drift`` rad/s):
        their values become start values (or fixed values with ``vary=False``), and their
        bounds and expressions apply.
    method : str
        lmfit method of the annealing and polish stages (``"least_squares"``, ``"leastsq"``,
        ``"nelder"``...).
    nan_policy : {"raise", "omit"}
        NaN runs raise, or split the record into segments with their own twist offsets.
    twist_source : {"auto", "angles", "speeds"}
        Where the twist comes from (see :func:`ident.twist.reconstruct_twist`).
    lowpass : float, optional
        Zero-phase low-pass of torque and twist rate, Hz.
    global_stage : bool
        Run the grid stage on the thresholds (switch off only to study the annealing).
    name : str
        Name used in messages.

    Returns
    -------
    EstimatorOutput
        With ``estimator="characteristic"``; ``extra`` holds the stage times, the start
        values, the smoothing schedule, slip and overrun statistics and the segments.

    Raises
    ------
    IdentificationError
        Missing channels, NaN runs (``nan_policy="raise"``), constant signals, unknown model.
    """
    t_start = _time.perf_counter()
    if model not in MODELS:
        raise IdentificationError(f"unknown model {model!r}; expected one of "
                                  f"{', '.join(MODELS)}")
    rec = reconstruct_twist(table, source=twist_source, nan_policy=nan_policy,
                            lowpass=lowpass, name=name)
    sigma = noise_scale(rec.torque)
    span = float(np.ptp(rec.torque))
    sigma = max(sigma, 1e-6 * span, 1e-12)
    _check_signals(rec, sigma, name)
    p = default_parameters(model, rec.n_segments, rec.source == "angles")
    given = _merge(p, params)
    vary_off = p["twist_offset"].vary
    vary_drift = p["twist_drift"].vary
    threshold = max(5.0 * sigma, 0.02 * float(np.max(np.abs(rec.torque))))
    extra: dict[str, Any] = {"sigma_torque": sigma, "twist_source": rec.source,
                             "segments": rec.segments, "dropped": rec.dropped,
                             "threshold": threshold}
    unident: dict[str, str] = {}
    times: dict[str, float] = {}
    gap_name = {"backlash": "backlash", "freeplay-overrun": "freeplay"}.get(model)

    # ---- identifiability of the structure ---------------------------------------------------
    if model == "backlash":
        npos = int(np.count_nonzero(rec.torque > threshold))
        nneg = int(np.count_nonzero(rec.torque < -threshold))
        if min(npos, nneg) < max(20, rec.torque.size // 1000):
            unident["backlash"] = (
                "unidentifiable: the torque never reverses, so the dead band is never crossed "
                f"({npos} samples above +{threshold:.3g} N·m, {nneg} below −{threshold:.3g} "
                "N·m); backlash and twist_offset are not separable")
    if model == "freeplay-overrun" and vary_off and p["freeplay"].vary:
        unident["freeplay"] = (
            "unidentifiable: with a speed-integrated twist the free play and the twist "
            "offset enter only as twist_offset − freeplay; record the angles or fix "
            "twist_offset (the static deflection) to separate them; the engagement twist "
            "of the integrated twist is in extra['engagement_twist']")
    for pname in unident:
        p[pname].set(value=0.0, vary=False)

    # ---- start values -----------------------------------------------------------------------
    t0 = _time.perf_counter()
    slip = None
    off0 = _offsets(p, rec.n_segments)
    if model == "slip":
        slip, k_s, c_s, d_s, soff = detect_slip(rec, sigma, vary_drift=vary_drift,
                                                drift=p["twist_drift"].value)
        start: dict[str, Any] = {"k": k_s, "c": c_s, "drift": d_s, "offsets": soff,
                                 "slip_torque": slip.level}
        for i in range(rec.n_segments):  # solved inside the residual (variable projection)
            p["twist_offset" if i == 0 else f"twist_offset_{i}"].vary = False
        extra.update(slip_events=slip.n_events, slip_share=float(slip.slipping.mean()),
                     slip_intervals=slip.events)
        if slip.n_events == 0:
            unident["slip_torque"] = (
                "unidentifiable: the torque never sits on a plateau while the twist runs on, "
                f"so the clutch never slips; the slip torque exceeds max|T| = "
                f"{float(np.max(np.abs(rec.torque))):.4g} N·m")
            p["slip_torque"].set(value=max(np.max(np.abs(rec.torque)) * 10.0, 1.0),
                                 min=0.0, vary=False)
    else:
        start = data_start(model, rec, threshold, off0, vary_off, p["twist_drift"].value,
                           vary_drift, gap_known=None if gap_name is None or p[gap_name].vary
                           else p[gap_name].value)
    extra["start"] = {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                      for k, v in start.items()}

    def set_start(pname: str, value: float) -> None:
        q = p[pname]
        if q.vary and pname not in given and q.expr is None and np.isfinite(value):
            lo = q.min if np.isfinite(q.min) else -np.inf
            hi = q.max if np.isfinite(q.max) else np.inf
            q.value = float(np.clip(value, lo, hi))

    set_start("k", float(start["k"]))
    set_start("c", max(float(start["c"]), 0.0))
    set_start("twist_drift", float(start["drift"]))
    if model != "slip":
        offs = np.asarray(start["offsets"])
        set_start("twist_offset", float(offs[0]))
        for i in range(1, rec.n_segments):
            set_start(f"twist_offset_{i}", float(offs[i]))
    if gap_name:
        set_start(gap_name, float(start["gap"]))
    if model == "hardening":
        set_start("k1", float(start.get("k1", 0.0)))
    if model == "slip" and "slip_torque" not in unident:
        set_start("slip_torque", float(start["slip_torque"]))
    if given & {n for n in p if p[n].vary}:
        # multi-start: the caller's start values against the data's, on the hard law
        probe = _Problem(model, rec, sigma, _subsample(rec.torque.size, ANNEAL_SAMPLES), slip)
        data_p = p.copy()
        for pname in given:
            if p[pname].vary:
                data_p[pname].value = _data_value(pname, start, p[pname])
        cu, cd = (float(np.sum(probe.residual(q) ** 2)) for q in (p, data_p))
        extra["start_cost"] = {"given": cu, "data": cd}
        if np.isfinite(cd) and (cd < cu or not np.isfinite(cu)):
            p = data_p
    times["start"] = _time.perf_counter() - t0

    # ---- global stage on the thresholds -----------------------------------------------------
    t0 = _time.perf_counter()
    idx = _subsample(rec.torque.size, GRID_SAMPLES)
    yscale = float(np.std(rec.twist - np.polyval(np.polyfit(rec.time, rec.twist, 1),
                                                   rec.time)))
    yscale = max(yscale, 1e-9)
    grid_gap = bool(gap_name and p[gap_name].vary and p[gap_name].expr is None)
    grid_off = bool(model in ("backlash", "overrun", "freeplay-overrun") and vary_off
                    and p["twist_offset"].expr is None)
    if global_stage and (grid_gap or grid_off):
        best = grid_thresholds(model, rec, idx, p[gap_name].value if gap_name else 0.0,
                               grid_gap, p["twist_offset"].value, grid_off,
                               _offsets(p, rec.n_segments), p["twist_drift"].value,
                               0.2 * yscale)
        extra["grid"] = best
        if grid_gap and gap_name:
            p[gap_name].value = best["gap"]
        if grid_off:
            p["twist_offset"].value = best["offset"]
        for pname in ("k", "c"):
            if p[pname].vary and p[pname].expr is None and best[pname] > 0:
                p[pname].value = float(np.clip(best[pname], p[pname].min, p[pname].max))
    times["global"] = _time.perf_counter() - t0

    # ---- annealing on the subsample ---------------------------------------------------------
    t0 = _time.perf_counter()
    nfev = 0
    schedule: list[float] = []
    if model in ("backlash", "overrun", "freeplay-overrun"):
        sub = _Problem(model, rec, sigma, _subsample(rec.torque.size, ANNEAL_SAMPLES), slip)
        gscale = max(p[gap_name].value, 0.1 * yscale) if gap_name else 0.1 * yscale
        for frac in ANNEAL:
            sub.eps = frac * gscale
            schedule.append(sub.eps)
            r = _minimize(sub, p, method, 200)
            nfev += r.nfev
            p = r.params
    extra["schedule"] = schedule
    times["anneal"] = _time.perf_counter() - t0

    # ---- polish: the hard law on all samples ------------------------------------------------
    t0 = _time.perf_counter()
    full = _Problem(model, rec, sigma, None, slip)
    res = _minimize(full, p, method, 400)
    nfev += res.nfev
    extra["nfev_polish"] = int(res.nfev)
    p = res.params
    times["polish"] = _time.perf_counter() - t0
    pred = full.predict(p).copy()
    resid = (full.tq - pred) / sigma

    # ---- diagnostics and verdict ------------------------------------------------------------
    messages = []
    success = bool(res.success)
    if not success:
        messages.append(f"the optimiser did not converge: {res.message}")
    if res.covar is None and success:
        messages.append("no covariance (a parameter at a bound or not determined by the data)")
    for pname in ("k",):
        if p[pname].vary and p[pname].value <= 0:
            success = False
            messages.append("k is not positive: the torque does not follow the twist")
    if model == "slip" and slip is not None and slip.n_events:
        v = p.valuesdict()
        offs = full.slip_offsets(v)
        extra["segment_offsets"] = offs.tolist()
        p["twist_offset"].set(value=float(offs[0]), vary=False)
    if model in ("overrun", "freeplay-overrun", "backlash"):
        extra["disengaged_share"] = float(np.mean(np.abs(pred) <= 1e-9 * max(span, 1.0)))
    if "freeplay" in unident:
        extra["engagement_twist"] = -float(p["twist_offset"].value)
    for pname, why in unident.items():
        success = False
        messages.insert(0, why)
        p[pname].set(value=np.nan, vary=False)
        p[pname].stderr = None
    if len(resid) > 2:
        rr = resid - resid.mean()
        extra["residual_lag1"] = float(rr[1:] @ rr[:-1] / max(rr @ rr, 1e-300))
    times["total"] = _time.perf_counter() - t_start
    extra["times"] = times
    var_names = list(res.var_names)
    return EstimatorOutput(
        model=model, estimator="characteristic", params=p, residual=resid,
        measured={"torque": full.tq.copy()}, predicted={"torque": pred},
        n_data=int(resid.size), n_free=len(var_names) + (
            int(slip.segment.max()) + 1 if model == "slip" and slip is not None else 0),
        success=success, message="; ".join(messages) if messages else str(res.message),
        nfev=int(nfev), covar=res.covar, var_names=var_names, extra=extra)
