"""``ident.fit``: identify a driveline from a signal table, with model selection.

Steps: validate the table; fit the requested model (or, with ``model="auto"``, every
candidate) with the characteristic (equation-error) estimator; pick by BIC; refine with the
dynamic (output-error) estimator when the excitation is measured (``load_torque``) and
``estimator`` allows it; then compute the fitted model's natural frequencies (inertias from
the dynamic fit or the driveline file), its effective resonance at the recording's operating
point, and the data-based estimate (H1 with a measured load, output-only otherwise).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import replace
from typing import Any, Literal

import lmfit
import numpy as np
import pandas as pd

from ident._parallel import parallel_map
from ident._threads import threadpool_limits
from ident.drift import DEFAULT_TAU
from ident.errors import IdentificationError
from ident.estimator import EstimatorOutput
from ident.inertia import MIN_R2, InertiaEstimate, align_speeds, estimate_inertias
from ident.models import MODELS, Candidate, candidate
from ident.noise import correlation_time
from ident.result import (
    Z95,
    EventStats,
    FitResult,
    ParameterEstimate,
    autocorrelation,
    fit_percent,
    parameter_estimates,
)
from ident.signal_table import CHANNELS, trim_edges, validate_signal_table
from ident.twist import true_runs
from sim.driveline import Driveline, two_inertia

Estimator = Literal["auto", "characteristic", "dynamic"]
NanPolicy = Literal["split", "raise", "omit"]


#: simplest first: on (near) ties of BIC the simpler model is preferred (each candidate's
#: ``simplicity``); the parallel candidates start costliest first (its ``cost``: on a 10-min
#: record the overrun clutch is fitted at two pitches, 0.7 s; slip and free play + overrun
#: 0.5 s; hardening, backlash 0.3 s)
SIMPLICITY = tuple(sorted(MODELS, key=lambda m: MODELS[m].simplicity))
#: a fit that explains less of the torque than this (NRMSE fit %) is not reported as a success
ADEQUATE_FIT_PERCENT = 70.0
#: largest reduced χ² (noise-scaled residuals) of the inertia fit that is accepted
MAX_REDUCED_CHI2 = 5.0
#: an element is claimed only on strong evidence: a more complex model must lower the BIC
#: (on the effective sample size) by more than this (Kass & Raftery: 6-10 is "strong")
BIC_TIE = 6.0
#: the effective sample size of model selection: ``"integrated"`` n/τ with τ the
#: integrated autocorrelation time (:func:`ident.noise.correlation_time`), or ``"ar1"``
#: n·(1 − ρ1)/(1 + ρ1)
SELECTION_NEFF = "integrated"


def select_model(outs: Mapping[str, EstimatorOutput]) -> str:
    """The model with the lowest BIC, unless a simpler one is within :data:`BIC_TIE`.

    An element that never acts in the record (an overrun clutch that never overruns) fits
    exactly as well as the plain shaft without adding parameters; the tie rule then keeps
    the plain shaft instead of claiming an element the data do not show.
    """
    best = min(outs, key=lambda m: outs[m].bic)
    for m in SIMPLICITY:
        if m in outs and outs[m].bic <= outs[best].bic + BIC_TIE:
            return m
    return best


def fitted_driveline(params: Mapping[str, float], model: str | Candidate, i1: float,
                     i2: float, speed: float | None = None) -> Driveline:
    """The two-inertia driveline of fitted parameters (referred values, SI)."""
    cand = candidate(model)
    d = two_inertia(i1, i2, float(params["k"]), float(params.get("c", 0.0)),
                    elements=cand.to_elements(params), name=f"fitted-{cand.name}")
    return d if speed is None else replace(d, speed=speed)


def _inertias(out: EstimatorOutput, driveline: Driveline | None) -> tuple[float, float, str]:
    p = out.params
    i1 = p["I1"].value if "I1" in p else None
    i2 = p["I2"].value if "I2" in p else None
    src = "fit"
    if driveline is not None:
        iv = driveline.inertia_vector
        j = driveline.measured_shaft
        d1, d2 = float(iv[j]), float(iv[j + 1])
        if i1 is None or not p["I1"].vary:
            i1, src = d1, "driveline" if i2 is None or not p["I2"].vary else "fit+driveline"
        if i2 is None:
            i2 = d2
            src = "driveline" if src == "driveline" else "fit+driveline"
    if i1 is None or i2 is None:
        missing = [n for n, v in (("I1", i1), ("I2", i2)) if v is None]
        raise IdentificationError(
            f"no value for {' and '.join(missing)}: the record does not identify "
            f"{'them' if len(missing) > 1 else 'it'}; give --driveline CONFIG with the "
            "inertias")
    return float(i1), float(i2), src


def _states(out: EstimatorOutput) -> tuple[EventStats | None, EventStats | None]:
    ex = out.extra
    dis = EventStats.from_mask(~np.asarray(ex["engaged"], bool)) if "engaged" in ex else None
    slip = EventStats.from_mask(np.asarray(ex["slipping"], bool)) if "slipping" in ex else None
    return dis, slip


def _run(estimator: str, table: pd.DataFrame, model: str, driveline: Driveline | None,
         params: lmfit.Parameters | None, method: str,
         start: Mapping[str, float] | None, drift_tau: float | None = DEFAULT_TAU,
         cache: dict[Any, Any] | None = None,
         skew_se: tuple[float, float] | None = None) -> EstimatorOutput:
    if estimator == "characteristic":
        from ident.characteristic import fit_characteristic

        return fit_characteristic(table, model, params=params, method=method,
                                  nan_policy="omit", drift_tau=drift_tau, cache=cache,
                                  skew_se=skew_se)
    from ident.dynamic import fit_dynamic

    return fit_dynamic(table, model, driveline=driveline, params=params, method=method,
                       start=dict(start) if start else None)


def nan_spans(table: pd.DataFrame) -> list[tuple[float, float, list[str]]]:
    """The interior NaN runs of the used channels: (first time, last time, channels), s."""
    cols = [c for c in CHANNELS if c in table.columns]
    if not cols:
        return []
    vals = table[cols].to_numpy(dtype=float)
    bad = ~np.all(np.isfinite(vals), axis=1)
    if not bad.any():
        return []
    t = table["time"].to_numpy(dtype=float)
    out = []
    for a, b in true_runs(bad):
        chans = [c for j, c in enumerate(cols) if not np.all(np.isfinite(vals[a:b, j]))]
        out.append((float(t[a]), float(t[b - 1]), chans))
    return out


#: default relative standard uncertainty of the torque calibration (Type B)
TORQUE_CALIBRATION = 0.005 / 3 ** 0.5
#: parameters proportional to the torque gain
TORQUE_SCALED = ("k", "c", "k1", "slip_torque", "breakaway_torque", "I1", "I2")


#: a skew is applied when it exceeds this many standard errors and this many seconds
SKEW_SIGNIFICANCE = 1.0
SKEW_MIN_S = 5e-5
#: refits of a candidate whose optimiser hit its evaluation limit
REFITS = 2


def _evaluation_limit(o: EstimatorOutput) -> bool:
    msg = o.message.lower()
    return (not o.success) and ("evaluation" in msg or "max_nfev" in msg
                                or "maximum number" in msg)


def fit(table: pd.DataFrame, model: str = "auto", *, estimator: Estimator = "auto",
        driveline: Driveline | None = None, params: lmfit.Parameters | None = None,
        method: str = "least_squares", operating_point: bool = True,
        nan_policy: NanPolicy = "split", skew: bool = True, blend_speeds: bool = True,
        drift_tau: float | str | None = "auto", threads: int = 2,
        torque_calibration: float = TORQUE_CALIBRATION,
        torque_zero: float = 0.0) -> FitResult:
    """Identify the driveline's parameters from a signal table.

    Parameters
    ----------
    table : DataFrame
        The signal table (``time`` s; ``torque`` N·m; ``speed_in``, ``speed_out`` rad/s;
        optional angles, ``load_torque``, ``drive_torque``).
    model : str
        ``"auto"`` (fit every candidate, pick by BIC) or one of ``linear``, ``backlash``,
        ``overrun``, ``freeplay-overrun``, ``slip``, ``hardening``.
    estimator : {"auto", "characteristic", "dynamic"}
        ``auto``/``characteristic``: the torque law by equation error (every sample, a
        B-spline twist offset for the drift) and the inertias from the equations of motion
        in integral form (:mod:`ident.inertia`; no simulation). ``dynamic``: output error
        through the compiled simulator (needs ``load_torque``; slow on long records).
    driveline : Driveline, optional
        Known values (inertias) from a driveline file; they replace the estimated ones.
    params : lmfit.Parameters, optional
        Overrides: fix parameters (``vary=False``), set bounds or start values.
    method : str
        lmfit minimiser method of the least-squares polish.
    operating_point : bool
        Compute the non-linear effective resonance at the recording's operating point.
    nan_policy : {"split", "raise"}
        ``split`` (default): NaN runs (dropped frames, gaps) split the record into segments,
        each with its own twist offset; the spans are reported in ``dropped_spans``.
        ``raise``: a NaN run is an error naming its span.
    skew : bool
        Estimate each speed channel's delay against the torque from the equations of motion
        and shift it into line (:mod:`ident.inertia`); a skew looks like damping otherwise.
    blend_speeds : bool
        Blend each speed channel with its side's equation of motion above the frequency
        where the equation's error falls below the channel's (:mod:`ident.fusion`), before
        the twist is integrated; ``False``: the channels as logged.
    drift_tau : "auto", float or None
        Knot spacing of the twist-offset spline, s (:mod:`ident.drift`); ``"auto"``
        (default): the longest of 8, 4, 2, 1, 0.5 s for which the wander of the integrated
        speed errors left above the spline's band stays below :data:`MAX_WANDER` of the
        twist there (:func:`choose_drift_tau`); ``None``: offset and linear drift only.
    threads : int
        Candidates fitted at once: forked worker processes on Linux where that is safe,
        threads elsewhere (:mod:`ident._parallel`).
    torque_calibration : float
        Relative standard uncertainty of the torque transducers' common gain (Type B,
        default :data:`TORQUE_CALIBRATION` = 0.5 %/√3 = 0.29 %: a shunt-calibrated
        strain-gauge telemetry of accuracy class 0.5, whose ±0.5 % limit is read as a
        rectangular distribution, GUM 4.3.7). No record can reveal a gain error, and it scales every
        torque-derived parameter (k, c, k1, slip and breakaway torque, I1, I2); it is added
        in quadrature to their standard errors and intervals. The natural frequency and the
        damping ratio do not depend on it (k and the inertias scale together).
    torque_zero : float
        Standard uncertainty of the torque transducer's zero offset, N·m (default 0: a
        transducer zeroed before the run). A record whose torque never reverses cannot
        separate that offset from the parameters measured against it: the slip (and
        breakaway) torque of a clutch that slipped one way, which move with it 1:1, and the
        hardening spring's k (its stiffness at zero twist, an extrapolation through the
        zero), which moves by −s·(k1/k) per N·m (s the torque's sign). It is added in
        quadrature to their standard errors and intervals; the notes give the sensitivity
        whether or not it is set.
    """
    t0 = time.perf_counter()
    validate_signal_table(table, required=("torque",), source="fit")
    have_speeds = {"speed_in", "speed_out"} <= set(table.columns) or \
        {"angle_in", "angle_out"} <= set(table.columns)
    if not have_speeds:
        raise IdentificationError(
            "the recording has no speed (or angle) channels on both sides of the shaft: the "
            "twist cannot be reconstructed; map speed_in and speed_out in signals.toml")
    if model != "auto" and model not in MODELS:
        raise IdentificationError(f"unknown model {model!r}; choose auto or one of "
                                  f"{', '.join(MODELS)}")
    if estimator not in ("auto", "characteristic", "dynamic"):
        raise IdentificationError(f"unknown estimator {estimator!r}")
    if not (np.isfinite(torque_zero) and torque_zero >= 0):
        raise IdentificationError(f"torque_zero must be a standard uncertainty ≥ 0 N·m, "
                                  f"found {torque_zero!r}")
    if nan_policy not in ("split", "raise", "omit"):
        raise IdentificationError(f"nan_policy must be 'split' or 'raise', found "
                                  f"{nan_policy!r}")
    table, head, tail = trim_edges(table)
    trimmed = head + tail
    cols = [c for c in CHANNELS if c in table.columns]
    if len(table) and not np.isfinite(table[cols].to_numpy(dtype=float)).all(axis=1).any():
        raise IdentificationError(f"no sample has every channel finite ({', '.join(cols)})")
    spans = nan_spans(table)
    if spans and nan_policy == "raise":
        a, b, chans = spans[0]
        raise IdentificationError(
            f"NaN run in {', '.join(chans)} from {a:.6g} s to {b:.6g} s ({len(spans)} run(s) "
            "in all); with nan_policy='split' (the default; `ptoid fit --nan split`) the "
            "record is split there into segments with their own twist offsets")
    rate = validate_signal_table(table, required=("torque",), source="fit")
    notes: list[str] = []
    inert: tuple[InertiaEstimate, InertiaEstimate] | None = None
    with_speeds = {"speed_in", "speed_out"} <= set(table.columns)
    t_in = time.perf_counter()
    if estimator != "dynamic" and with_speeds:
        with threadpool_limits(1):
            inert = estimate_inertias(table, rate, skew=skew)
        shifts = {}
        for ch, est in (("speed_in", inert[0]), ("speed_out", inert[1])):
            if not est.equation_holds:
                # the equation the skew was searched with does not hold: its best shift
                # means nothing, and the channel is left as logged
                if skew and np.isfinite(est.r2):
                    notes.append(
                        f"skew of {ch} not estimated: its side's equation of motion explains "
                        f"only {100 * est.r2:.0f} % of the speed (R² below {MIN_R2:g}); the "
                        "channel is used as logged and the intervals assume it is aligned "
                        "with the torque")
                continue
            d, se = est.skew_s, est.skew_stderr_s
            if skew and np.isfinite(d) and abs(d) > SKEW_MIN_S and (
                    not np.isfinite(se) or abs(d) > SKEW_SIGNIFICANCE * se):
                shifts[ch] = float(d)
        if shifts:
            table = align_speeds(table, shifts)
            notes.append("skew corrected: " + ", ".join(
                f"{ch} {1e3 * d:+.2f} ms" for ch, d in shifts.items())
                + " (positive: the speed arrived late against the torque)")
    logged = table  # the speeds as logged (aligned), for the data-based estimates
    if blend_speeds and inert is not None:
        from ident.fusion import complete_speeds

        table, comp = complete_speeds(table, rate, inert)
        used = [c for c in comp if c.applied]
        if used:
            notes.append(
                "speeds blended with their sides' equations of motion (the fitted "
                "inertias and the measured torques) above the frequency where the "
                "equation's error falls below the channel's: " + ", ".join(
                    f"{c.channel} above {c.crossover_hz:.3g} Hz" for c in used))
    if drift_tau == "auto":
        psd0 = (sum(e.extra.get("noise_psd0", np.nan) for e in inert)
                if inert is not None else np.nan)
        drift_tau, tau_info = choose_drift_tau(table, rate, float(psd0))
        if tau_info:
            notes.append(tau_info)
    elif isinstance(drift_tau, str):
        raise IdentificationError(f"drift_tau must be 'auto', a number of seconds or None, "
                                  f"found {drift_tau!r}")
    t_inertia = time.perf_counter() - t_in
    # the alignment's uncertainty (estimated or not, a residual skew reads as damping)
    skew_se: tuple[float, float] | None = None
    if inert is not None and skew:
        se_in, se_out = (e.skew_stderr_s if e.equation_holds else np.nan for e in inert)
        skew_se = (float(se_in), float(se_out))
    models = list(MODELS) if model == "auto" else [model]
    first = "dynamic" if estimator == "dynamic" else "characteristic"
    outs: dict[str, EstimatorOutput] = {}
    cands: list[dict[str, Any]] = []
    cache: dict[Any, Any] = {}

    def one(m: str) -> EstimatorOutput | IdentificationError:
        try:
            o = _run(first, table, m, driveline, params, method, None, drift_tau, cache,
                     skew_se)
            tries = 0
            while _evaluation_limit(o) and tries < REFITS and first == "characteristic":
                # a candidate that ran out of evaluations has not lost: refit it from its
                # current values, with the start and grid stages again
                tries += 1
                start = lmfit.Parameters()
                for name, q in o.params.items():
                    if q.vary and q.expr is None and np.isfinite(q.value) and \
                            not name.startswith("twist_offset_"):
                        start.add(name, value=q.value, min=q.min, max=q.max)
                if params is not None:
                    for name, q in params.items():
                        start[name] = q
                o2 = _run(first, table, m, driveline, start, method, None, drift_tau, cache,
                          skew_se)
                o2.extra["refits"] = tries
                o = o2 if (o2.success or o2.bic < o.bic) else o
            return o
        except IdentificationError as exc:
            return exc

    with threadpool_limits(1):
        # the first candidate fills the shared cache (twist, spline basis); the others run
        # two at a time (forked processes that inherit the cache, or threads: ident._parallel)
        results = {models[0]: one(models[0])}
        if len(models) > 1 and threads > 1:
            # the costliest first, so that the last to finish are short
            rest = sorted(models[1:], key=lambda m: -MODELS[m].cost)
            results.update(zip(rest, parallel_map(one, rest, threads), strict=True))
        else:
            results.update({m: one(m) for m in models[1:]})
    for m in models:
        o = results[m]
        if isinstance(o, IdentificationError):
            if len(models) == 1:
                raise o
            cands.append({"model": m, "success": False, "bic": None, "aic": None,
                          "message": str(o), "why": f"not fitted: {o}"})
            continue
        outs[m] = o
        cands.append({"model": m, "success": o.success, "bic": o.bic, "aic": o.aic,
                      "message": o.message, "n_free": o.n_free,
                      "refits": int(o.extra.get("refits", 0))})
    # a candidate that contains a simpler one (hardening at k1 = 0) but fits worse than it
    # is stuck in a local minimum: refit it from the simpler one's solution
    for m in list(outs):
        cand = MODELS[m]
        if cand.reduces_to is None or not cand.refit_when_worse or first != "characteristic":
            continue
        simple = outs.get(cand.reduces_to)
        if simple is None and len(models) == 1:
            # a forced model: the simpler one is fitted for the comparison only (it is not
            # a candidate and is not reported)
            with threadpool_limits(1):
                got = one(cand.reduces_to)
            simple = got if isinstance(got, EstimatorOutput) else None
        if simple is None:  # (in auto selection: the simpler candidate failed)
            continue
        o2 = _refit_nested(outs[m], simple, m, cand, table, driveline, params, method,
                           drift_tau, cache, skew_se)
        if o2 is not None:
            outs[m] = o2
            for c in cands:
                if c["model"] == m:
                    c.update(success=o2.success, bic=o2.bic, aic=o2.aic,
                             message=o2.message, refits=o2.extra["refits"])
    _fold_zero_element(outs, cands)
    t_sel = time.perf_counter()
    ok = {m: o for m, o in outs.items() if o.success}
    if not ok:
        if not outs:
            raise IdentificationError("no candidate model could be fitted: " + "; ".join(
                f"{c['model']}: {c['message']}" for c in cands))
        best = min(outs, key=lambda m: outs[m].bic)
    else:
        best, bic_eff = select_model_eff(ok)
        for c in cands:
            if c["model"] in bic_eff:
                c["bic_eff"] = bic_eff[c["model"]]
    _reasons(cands, best, outs)
    out = outs[best]
    if estimator == "auto" and first == "characteristic" and inert is not None \
            and driveline is None:
        _attach_inertias(out, inert, params)
    elif estimator == "auto" and first == "characteristic" and not with_speeds \
            and "load_torque" in table.columns and driveline is None:
        out = _add_inertias(table, out, best, params, method)
    t_fit = time.perf_counter()
    res = _result(logged, out, best, driveline, cands if model == "auto" else [],
                  operating_point, {"inertia_s": t_inertia, "select_s": t_sel - t0,
                                    "fit_s": t_fit - t0})
    res.trimmed_samples = trimmed
    res.dropped_spans = [(a, b) for a, b, _ in spans]
    if spans:
        notes.append(f"{len(spans)} gap(s) split the record ("
                     f"{sum(b - a for a, b, _ in spans) + len(spans) / rate:.3g} s in all)")
    if inert is not None:
        res.data_estimate.setdefault("inertia_regression",
                                     {"I1": inert[0].to_dict(), "I2": inert[1].to_dict()})
    res.reliable, res.warnings = reliability(res, out)
    one_way = len(out.extra.get("slip_directions", [])) == 1
    if MODELS[best].slip and one_way:
        notes.append(
            "the clutch slipped in one direction only: the slip (and breakaway) torque is "
            "measured against the torque transducer's zero, and this record cannot separate "
            "it from a zero offset (a clutch slipping both ways would); its interval holds "
            "for a transducer zeroed before the run" + (
                "" if torque_zero > 0 else " (torque_zero=, --torque-zero widens it)"))
    notes += _zero_offset(res, table, best, one_way, torque_zero)
    eiv = out.extra.get("errors_in_variables")
    if eiv and eiv.get("applied"):
        notes.append(
            "errors in variables: the speed-integrated twist's error, "
            f"{1e3 * eiv['twist_error_sd_rad']:.3g} mrad rms from the residual, debiased: "
            + ", ".join(f"{nm} {100 * x:+.2g} %" for nm, x in eiv["relative_change"].items()
                        if x) + " from the least-squares values")
    notes += _slip_detection_note(out, best)
    if torque_calibration > 0:
        _add_calibration(res, torque_calibration)
        notes.append(f"intervals of the torque-derived parameters include a torque "
                     f"calibration uncertainty of {100 * torque_calibration:g} % (standard)")
    if MODELS[best].hardening:
        res.operating_stiffness = _operating_stiffness(out, table, torque_calibration)
    res.notes = notes
    res.timing_s["total_s"] = time.perf_counter() - t0
    return res


def _operating_stiffness(out: EstimatorOutput, table: pd.DataFrame, calibration: float
                         ) -> dict[str, Any]:
    """The hardening spring's tangent stiffness at the static twist of the record's mean
    torque (:func:`ident.operating.operating_stiffness`), with its interval from the fit's
    (k, k1) covariance and the torque calibration; empty where k or k1 is not usable."""
    from ident.operating import operating_stiffness

    p = out.params
    if not ("k" in p and "k1" in p):
        return {}
    k, k1 = float(p["k"].value), float(p["k1"].value)
    mean_t = float(np.nanmean(table["torque"].to_numpy(dtype=float)))
    cov = None
    names = list(out.var_names or [])
    if out.covar is not None and "k" in names and "k1" in names:
        ix = [names.index("k"), names.index("k1")]
        cov = np.asarray(out.covar)[np.ix_(ix, ix)]
    try:
        return operating_stiffness(k, k1, mean_t, cov, calibration)
    except ValueError:
        return {}


def _slip_detection_note(out: EstimatorOutput, best: str) -> list[str]:
    """A note when the twist's error hides the slips: the slip detection keeps a slip run
    when the twist offset jumps across it by more than ``JUMP_UNITS·σ_T/k``, and a twist
    error (rad rms, from the errors-in-variables step) above that jump makes a torque peak
    that touches the plateau look like a slip and a small slip look like none."""
    from ident.slip_segments import JUMP_UNITS

    ex = out.extra
    eiv = ex.get("errors_in_variables") or {}
    se = float(eiv.get("twist_error_sd_rad", 0.0))
    k = out.params["k"].value if "k" in out.params else np.nan
    sigma = float(ex.get("sigma_torque", np.nan))
    n = int(ex.get("slip_events", 0))
    if not (MODELS[best].slip and n and k > 0 and np.isfinite(sigma)):
        return []
    jump = JUMP_UNITS * sigma / k
    if not se > jump:
        return []
    return [f"slip detection: the twist's error ({1e3 * se:.3g} mrad rms) exceeds the offset "
            f"jump that tells a slip from a torque peak touching the plateau "
            f"({1e3 * jump:.3g} mrad), so some of the {n} slip events may be mistaken and "
            "the damping is less certain than its interval says; a faster or cleaner "
            "machine-side speed (a toothed wheel) separates them"]


def torque_sign(torque: np.ndarray) -> int:
    """+1 or −1 when the torque keeps one sign (its 0.1 % and 99.9 % quantiles agree),
    else 0."""
    t = torque[np.isfinite(torque)]
    if t.size == 0:
        return 0
    lo, hi = np.quantile(t, [0.001, 0.999])
    return 1 if lo > 0 else (-1 if hi < 0 else 0)


def _zero_offset(res: FitResult, table: pd.DataFrame, best: str, one_way_slip: bool,
                 u: float) -> list[str]:
    """What the torque transducer's zero offset moves and cannot be separated from, with
    the standard uncertainty ``u`` (N·m) added to those parameters' intervals."""
    cand = MODELS[best]
    moved: dict[str, float] = {}   # parameter → its change per N·m of zero offset
    notes = []
    if cand.slip and one_way_slip:
        moved = {"slip_torque": 1.0, "breakaway_torque": 1.0}
    if cand.hardening:
        k, k1, off = (res.parameters.get(n) for n in ("k", "k1", "twist_offset"))
        s = torque_sign(table["torque"].to_numpy(dtype=float))
        if (k is not None and k1 is not None and off is not None and off.vary and s
                and k.value > 0 and np.isfinite(k1.value)):
            # T = k·z + ½·s·k1·z² with z = y + offset of one sign: the torque's constant
            # term C = k·offset + ½·s·k1·offset² carries the zero, and dk/dC = −s·k1/k
            moved = {"k": -s * k1.value / k.value}
            dk = moved["k"]
            notes.append(
                "hardening spring on a torque that never reverses: k, the stiffness at zero "
                "twist, is extrapolated through the torque transducer's zero, and this "
                f"record cannot separate a zero offset b from it (k moves by {dk:+.4g} "
                f"N·m/rad, {100 * dk / k.value:+.2g} %, per N·m of b; k1 and the tangent "
                "stiffness do not move); its interval holds for a transducer zeroed before "
                "the run" + (f", widened for a zero known to ±{u:g} N·m (standard)" if u > 0
                             else " (torque_zero=, --torque-zero widens it)"))
    if u > 0:
        for name, sens in moved.items():
            _widen(res.parameters.get(name), abs(sens) * u)
        if cand.slip and one_way_slip:
            notes.append(f"the slip torque's interval includes a transducer zero known to "
                         f"±{u:g} N·m (standard)")
    return notes


def _add_calibration(res: FitResult, u: float) -> None:
    """Add the torque calibration's relative uncertainty ``u`` in quadrature to the standard
    errors (and intervals) of the torque-scaled parameters."""
    for name in TORQUE_SCALED:
        pe = res.parameters.get(name)
        if pe is not None:
            _widen(pe, u * abs(pe.value))


def _widen(pe: ParameterEstimate | None, extra: float) -> None:
    """Add ``extra`` (a standard uncertainty, the parameter's unit) in quadrature to a
    varied, finite parameter's standard error and 95 % interval."""
    if pe is None or not pe.vary or pe.stderr is None or not np.isfinite(pe.value):
        return
    se = float(np.hypot(pe.stderr, extra))
    pe.stderr = se
    pe.ci95 = (pe.value - Z95 * se, pe.value + Z95 * se)


#: knot spacings tried by ``drift_tau="auto"``, s (longest first)
TAU_CHOICES = (8.0, 4.0, 2.0, 1.0, 0.5)
#: largest share of the twist variance above the spline band that the integrated speed
#: errors may take (it biases k low by about that share: errors in variables)
MAX_WANDER = 0.002


def choose_drift_tau(table: pd.DataFrame, rate: float, psd0: float
                     ) -> tuple[float | None, str]:
    """The drift spline's knot spacing from the speed sensors' error level.

    ``psd0`` is the low-frequency PSD of the two speed errors together, (rad/s)²/Hz (from
    the inertia regressions' residuals, :mod:`ident.inertia`). Integrated, it gives the
    twist error a PSD ``psd0/(2πf)²``: above the spline's band ``f_c = 1/(2τ)`` its variance
    is ``psd0/(4π²)·(1/f_c − 2/f_s)``. The longest τ of :data:`TAU_CHOICES` whose error
    stays below :data:`MAX_WANDER` of the twist variance above ``f_c`` is taken.
    Without speeds (angles) or an error estimate: :data:`DEFAULT_TAU`.
    """
    from scipy.signal import butter, sosfiltfilt

    if not ({"speed_in", "speed_out"} <= set(table.columns)) or not np.isfinite(psd0):
        return DEFAULT_TAU, ""
    wd = table["speed_in"].to_numpy(dtype=float) - table["speed_out"].to_numpy(dtype=float)
    runs = true_runs(np.isfinite(wd))
    dt = 1.0 / rate
    step = max(1, int(rate // 100))  # the band of interest is far below 50 Hz
    for tau in TAU_CHOICES:
        fc = 0.5 / tau
        sig, n = 0.0, 0
        sos = butter(2, fc, btype="highpass", fs=rate / step, output="sos")
        for a, b in runs:
            if (b - a) * dt < 4.0 * tau:
                continue
            y = np.cumsum(wd[a:b]) * dt
            yy = sosfiltfilt(sos, y[::step])
            sig += float(np.sum(yy * yy))
            n += yy.size
        if n == 0:
            continue
        var_sig = sig / n
        var_err = psd0 / (4.0 * np.pi**2) * max(1.0 / fc - 2.0 / rate, 0.0)
        if var_err <= MAX_WANDER * var_sig:
            return tau, (f"twist drift spline: knots every {tau:g} s (speed-error wander "
                         f"{100 * var_err / var_sig:.2g} % of the twist above {fc:.3g} Hz)")
    tau = TAU_CHOICES[-1]
    return tau, (f"twist drift spline: knots every {tau:g} s, the shortest tried: the "
                 "integrated speed errors still wander by more than "
                 f"{100 * MAX_WANDER:g} % of the twist; the law's parameters are debiased "
                 "for it (errors in variables) except the hardening spring's, whose k may "
                 "be biased low — record faster or cleaner speeds, or the angles")


def _refit_nested(o: EstimatorOutput, lin: EstimatorOutput, m: str, cand: Candidate,
                  table: pd.DataFrame, driveline: Driveline | None,
                  params: lmfit.Parameters | None, method: str, drift_tau: float | None,
                  cache: dict[Any, Any], skew_se: tuple[float, float] | None
                  ) -> EstimatorOutput | None:
    """Candidate ``m``'s fit ``o`` refitted from the solution ``lin`` of the simpler one it
    contains (``cand.reduces_to``) when it fits worse than that one: the refit if it fits
    better than ``o``, else ``None``."""
    if float(o.residual @ o.residual) <= float(lin.residual @ lin.residual):
        return None
    start = lmfit.Parameters()
    for name in ("k", "c", "twist_offset", "twist_drift"):
        if name in lin.params and lin.params[name].vary:
            start.add(name, value=float(lin.params[name].value),
                      min=lin.params[name].min, max=lin.params[name].max)
    start.add(cand.element_parameters[0], value=cand.nested_start * float(lin.params["k"].value),
              min=0.0)
    if params is not None:
        for name, q in params.items():
            start[name] = q
    try:
        with threadpool_limits(1):
            o2 = _run("characteristic", table, m, driveline, start, method, None, drift_tau,
                      cache, skew_se)
    except IdentificationError:
        return None
    if float(o2.residual @ o2.residual) >= float(o.residual @ o.residual):
        return None
    o2.extra["refits"] = int(o.extra.get("refits", 0)) + 1
    return o2


def _fold_zero_element(outs: dict[str, EstimatorOutput], cands: list[dict[str, Any]]
                       ) -> None:
    """A fit whose element parameter is indistinguishable from zero *is* the fit of the
    simpler candidate it reduces to (``fold_when_zero``: a free play + overrun fit with no
    free play is an overrun-clutch fit, a sprag or the memory clutch of its pitch); when it
    fits better than that candidate's own (a different start or grid stage found the better
    minimum), it becomes that candidate, so that selection compares like with like and the
    simpler model wins the tie."""
    for m in list(outs):
        cand = MODELS[m]
        if not cand.fold_when_zero or cand.reduces_to is None:
            continue
        fo, ov = outs[m], outs.get(cand.reduces_to)
        name = cand.element_parameters[0]
        if ov is None or name not in fo.params:
            continue
        q = fo.params[name]
        if not (np.isfinite(q.value) and q.vary):
            continue
        se = q.stderr if q.stderr is not None and np.isfinite(q.stderr) else 0.0
        if q.value > max(Z95 * se, 1e-9):
            continue
        if float(fo.residual @ fo.residual) >= float(ov.residual @ ov.residual):
            continue
        p = fo.params.copy()
        del p[name]
        names = [n for n in fo.var_names if n != name]
        cov = None
        if fo.covar is not None and name in fo.var_names:
            j = fo.var_names.index(name)
            keep = [i for i in range(len(fo.var_names)) if i != j]
            cov = fo.covar[np.ix_(keep, keep)]
        folded = replace(fo, model=cand.reduces_to, params=p, var_names=names, covar=cov,
                         n_free=fo.n_free - 1, success=True,
                         message=f"the {m} fit with zero {name}",
                         extra={**fo.extra, "folded_from": m})
        outs[cand.reduces_to] = folded
        for c in cands:
            if c["model"] == cand.reduces_to:
                c.update(success=True, bic=folded.bic, aic=folded.aic, message=folded.message)


def select_model_eff(outs: Mapping[str, EstimatorOutput]) -> tuple[str, dict[str, float]]:
    """Selection by BIC on the effective sample size of coloured residuals (IDENT.md):
    ``BIC = n_eff·ln(RSS/n) + p·ln(n_eff)``, ``n_eff = n/τ`` with τ the integrated
    autocorrelation time of the best-fitting candidate's residual
    (:func:`ident.noise.correlation_time`; one n_eff for all, so that the comparison stays
    a likelihood comparison). The AR(1) form ``n·(1 − ρ1)/(1 + ρ1)`` (``SELECTION_NEFF =
    "ar1"``) counts only the first lag: a twist error that wanders over tenths of a second
    made a 24 ms "slip" significant on a linear record. A simpler model within
    :data:`BIC_TIE` of the best is preferred. Returns the model and every candidate's BIC.
    """
    rss = {m: float(o.residual @ o.residual) for m, o in outs.items()}
    ref = min(rss, key=lambda m: rss[m])
    r = outs[ref].residual
    if SELECTION_NEFF == "integrated":
        tau = correlation_time(r)
    else:
        rr = r - r.mean()
        rho = float(rr[1:] @ rr[:-1] / max(rr @ rr, 1e-300)) if rr.size > 2 else 0.0
        rho = float(np.clip(rho, 0.0, 0.999))
        tau = (1.0 + rho) / (1.0 - rho)
    bic = {}
    for m, o in outs.items():
        n = max(o.residual.size, 1)
        neff = max(n / tau, 2.0)
        bic[m] = float(neff * np.log(max(rss[m], 1e-300) / n) + o.n_free * np.log(neff))
    best = min(bic, key=lambda m: bic[m])
    for m in SIMPLICITY:
        if m in bic and bic[m] <= bic[best] + BIC_TIE:
            return m, bic
    return best, bic


def _reasons(cands: list[dict[str, Any]], best: str, outs: Mapping[str, EstimatorOutput]
             ) -> None:
    """Say for every candidate why it lost (or that it was selected)."""
    b = next((c for c in cands if c["model"] == best), None)
    bb = b.get("bic_eff") if b else None
    for c in cands:
        if "why" in c:
            continue
        if c["model"] == best:
            c["why"] = "selected"
        elif not c["success"]:
            c["why"] = f"not successful: {c['message']}"
        elif c.get("bic_eff") is not None and bb is not None:
            dbic = c["bic_eff"] - bb
            if dbic < -1e-9:
                c["why"] = (f"BIC lower by {-dbic:.3g}, within {BIC_TIE:g} of the simpler "
                            f"{best}: the extra element is not supported by the data")
            else:
                c["why"] = f"BIC higher by {dbic:.3g} than {best}" + _better_fit(
                    outs.get(c["model"]), outs.get(best))
        else:
            c["why"] = "not compared"


def _better_fit(o: EstimatorOutput | None, best: EstimatorOutput | None) -> str:
    """For a candidate that lost on BIC: that it fits better all the same, when it does
    (lower residual sum of squares; the extra parameters then cost more than they gain on
    the record's effective sample size), else nothing."""
    if o is None or best is None:
        return ""
    rss, rss_b = float(o.residual @ o.residual), float(best.residual @ best.residual)
    if not (0.0 < rss < rss_b):
        return ""
    extra = o.n_free - best.n_free
    what = "its extra parameter costs" if extra == 1 else f"its {extra} extra parameters cost"
    return (f", though its residual sum of squares is {100 * (1 - rss / rss_b):.2g} % lower: "
            f"{what} more than that on the record's effective sample size")


def _attach_inertias(out: EstimatorOutput, inert: tuple[InertiaEstimate, InertiaEstimate],
                     params: lmfit.Parameters | None) -> None:
    """Add the integral-form inertia estimates to the selected fit's parameters."""
    whys = []
    for est in inert:
        user = params[est.name] if params is not None and est.name in params else None
        if user is not None and not user.vary:
            out.params.add(est.name, value=float(user.value), vary=False)
            continue
        if est.ok and not est.why:
            out.params.add(est.name, value=est.value, vary=True, min=0.0)
            out.params[est.name].stderr = est.stderr
        else:
            whys.append(f"{est.name} {est.why}")
    out.extra["inertia_fit"] = ("equations of motion in integral form"
                                + ("; " + "; ".join(whys) if whys else ""))
    if not whys:
        out.estimator = "characteristic+inertia"


def _add_inertias(table: pd.DataFrame, out: EstimatorOutput, model: str,
                  params: lmfit.Parameters | None, method: str) -> EstimatorOutput:
    """Estimate the inertias with the dynamic fit, the shaft and element parameters held at
    the characteristic fit's values (the equation-error fit measures the torque law
    directly, and is the more accurate of the two for it; the output-error fit adds what
    only the motion shows: the inertias). The inertia estimates, with their standard errors,
    are added to the characteristic result; if the dynamic fit fails, the result says why
    in ``extra["inertia_fit"]`` and carries no inertias.
    """
    fixed = lmfit.Parameters()
    for name, p in out.params.items():
        if name.startswith("twist_") or name in ("overrun", "torque_offset"):
            continue
        fixed.add(name, value=p.value, vary=False)
    if params is not None:
        for name, p in params.items():
            if name in ("I1", "I2"):
                fixed[name] = p
    try:
        dyn = _run("dynamic", table, model, None, fixed, method,
                   {k: p.value for k, p in out.params.items()})
    except IdentificationError as exc:
        out.extra["inertia_fit"] = f"not estimated: {exc}"
        return out
    if not dyn.success:
        out.extra["inertia_fit"] = f"not estimated: {dyn.message}"
        return out
    red = dyn.chisqr / max(dyn.n_data - dyn.n_free, 1)
    if red > MAX_REDUCED_CHI2:
        # residuals are scaled by the channels' noise: far above 1 the simulation does not
        # reproduce the record with these parameters (e.g. an overrun clutch whose memory
        # the simulation does not share), and its inertia would be a confident wrong number
        out.extra["inertia_fit"] = (
            f"not estimated: the dynamic fit with the characteristic parameters does not "
            f"reproduce the record (reduced χ² = {red:.3g}, residuals in noise units)")
        return out
    for name in ("I1", "I2"):
        if name in dyn.params and dyn.params[name].vary:
            src = dyn.params[name]
            out.params.add(name, value=src.value, vary=True, min=src.min, max=src.max)
            out.params[name].stderr = src.stderr
    out.extra["inertia_fit"] = "dynamic fit with the characteristic parameters held"
    out.estimator = "characteristic+dynamic"
    return out


def _result(table: pd.DataFrame, out: EstimatorOutput, model: str,
            driveline: Driveline | None, cands: list[dict[str, Any]], operating_point: bool,
            timing: dict[str, float]) -> FitResult:
    from sim.modal import modal_analysis

    pe = parameter_estimates(out)
    fp = {ch: fit_percent(out.measured[ch], out.predicted[ch]) for ch in out.measured}
    first = next(iter(out.measured), None)
    acf = (autocorrelation(out.measured[first] - out.predicted[first]) if first
           else np.full(20, np.nan))
    dis, slip = _states(out)
    res = FitResult(model=model, estimator=out.estimator, parameters=pe, success=out.success,
                    message=out.message, fit_percent=fp, aic=out.aic, bic=out.bic,
                    n_data=out.n_data, residual_acf=acf, disengaged=dis, slipping=slip,
                    candidates=cands, timing_s=timing,
                    best_fit=dict(out.extra.get("best_fit", {})))
    worst = min(fp.values()) if fp else float("nan")
    if res.success and np.isfinite(worst) and worst < ADEQUATE_FIT_PERCENT:
        res.success = False
        res.message = (f"the {model} model explains only {worst:.0f} % of the measured "
                       f"torque (fit below {ADEQUATE_FIT_PERCENT:.0f} %): the record shows an "
                       "effect no candidate model covers (e.g. a Hooke's joint's kinematic "
                       "excitation) or the channels do not belong together; the parameters "
                       "are not reliable")
    values = {k: v.value for k, v in pe.items()}
    try:
        i1, i2, src = _inertias(out, driveline)
        d = fitted_driveline(values, model, i1, i2)
        # the small-signal stiffness at the operating point: the static twist that carries
        # the record's mean torque (it matters for the hardening spring only)
        twist = None
        if candidate(model).hardening:
            mean_t = float(np.nanmean(table["torque"].to_numpy(dtype=float)))
            twist = np.array([d.shafts[0].static_twist(mean_t)])
        m = modal_analysis(d, operating_twist=twist)
        res.natural_frequencies = [float(x) for x in m.natural_frequencies]
        res.damping_ratios = [float(x) for x in m.damping_ratios]
        res.inertia_source = src
        fci, zci = modal_intervals(out, i1, i2, 0.0 if twist is None else float(twist[0]))
        res.natural_frequency_ci95 = [fci]
        res.damping_ratio_ci95 = [zci]
        if operating_point and not candidate(model).plain and res.success:
            res.effective_resonance = _effective_resonance(table, d)
    except IdentificationError as exc:
        note = str(out.extra.get("inertia_fit", ""))
        res.inertia_source = f"{exc}" + (f" ({note})" if note else "")
    res.data_estimate = _data_estimate(table, out, dis)
    res.reliable, res.warnings = reliability(res, out)
    return res


#: an engaged stretch shorter than this is not used by the data-based estimate, s
MIN_ENGAGED_S = 10.0
#: margin dropped at both ends of every engaged stretch (the contact transient), s
ENGAGED_MARGIN_S = 0.5


def _data_estimate(table: pd.DataFrame, out: EstimatorOutput, dis: EventStats | None
                   ) -> dict[str, Any]:
    """The data-based natural frequency (H1 with a measured load, output-only otherwise).

    A record whose shaft opens (backlash, an overrunning clutch) is not a linear system:
    the estimate then uses only the engaged stretches of at least :data:`MIN_ENGAGED_S`
    (less a margin at both ends), or says why it cannot.
    """
    from ident.spectral import h1_modal, output_only

    work = table
    note = ""
    if dis is not None and dis.share > 0.01 and "engaged_time" in out.extra:
        eng = np.asarray(out.extra["engaged"], bool)
        te = np.asarray(out.extra["engaged_time"], float)
        runs = [(te[a] + ENGAGED_MARGIN_S, te[b - 1] - ENGAGED_MARGIN_S)
                for a, b in true_runs(eng)]
        runs = [(a, b) for a, b in runs if b - a >= MIN_ENGAGED_S]
        longest = max((b - a for a, b in runs), default=0.0)
        if not runs:
            return {"error": (
                f"the shaft is disengaged {100 * dis.share:.0f} % of the time "
                f"({dis.events} events) and never stays engaged for {MIN_ENGAGED_S:g} s, so "
                "the record is not a linear system; the model natural frequency above comes "
                "from the fitted stiffness and inertias")}
        t = table["time"].to_numpy(dtype=float)
        keep = np.zeros(t.size, dtype=bool)
        for a, b in runs:
            keep |= (t >= a) & (t <= b)
        work = table.copy()
        cols = [c for c in work.columns if c != "time"]
        work.loc[~keep, cols] = np.nan
        note = (f"engaged stretches only ({len(runs)} of ≥ {MIN_ENGAGED_S:g} s, the longest "
                f"{longest:.3g} s): the shaft is disengaged {100 * dis.share:.0f} % of the time")
    try:
        est = h1_modal(work) if "load_torque" in work.columns else output_only(work)
        res: dict[str, Any] = est.to_dict()
        if note:
            res["note"] = note
        return res
    except IdentificationError as exc:
        return {"error": f"{exc}" + (f" ({note})" if note else "")}


#: a varied parameter whose standard error exceeds this share of its value is unreliable
MAX_RELATIVE_SE = 1.0


def reliability(res: FitResult, out: EstimatorOutput) -> tuple[bool, list[str]]:
    """Whether a result can be trusted, and why not: the fit failed, a varied physical
    parameter sits at a bound (no symmetric interval exists there), or its relative
    standard error exceeds :data:`MAX_RELATIVE_SE`."""
    warns: list[str] = []
    if not res.success:
        warns.append(f"the fit did not succeed: {res.message}")
    for name, pe in res.parameters.items():
        if not pe.vary or name.startswith("twist_") or name == "torque_offset":
            continue
        q = out.params[name] if name in out.params else None
        if q is not None and q.expr is None:
            span = max(abs(pe.value), 1e-12)
            for side, bound in (("lower", q.min), ("upper", q.max)):
                if np.isfinite(bound) and abs(pe.value - bound) <= 1e-6 * span + 1e-15:
                    warns.append(f"{name} = {pe.value:.6g} {pe.unit} sits at its {side} bound "
                                 f"{bound:.6g}: no symmetric interval; widen the bound or "
                                 "fix the parameter")
        if pe.stderr is None:
            warns.append(f"{name}: no standard error (not determined by the data)")
        elif pe.value != 0 and pe.stderr > MAX_RELATIVE_SE * abs(pe.value):
            warns.append(f"{name} = {pe.value:.6g} ± {pe.stderr:.3g} {pe.unit}: relative "
                         f"error {100 * pe.stderr / abs(pe.value):.0f} % (over "
                         f"{100 * MAX_RELATIVE_SE:.0f} %)")
    return not warns, warns


def modal_intervals(out: EstimatorOutput, i1: float, i2: float, twist: float = 0.0,
                    n: int = 4000) -> tuple[tuple[float, float] | None,
                                            tuple[float, float] | None]:
    """95 % intervals of the two-inertia natural frequency (Hz) and damping ratio by
    sampling the parameters' covariance (k, c, k1 jointly; I1, I2 independently; seeded).

    ``twist`` (rad) is the operating twist of a hardening spring (tangent k + k1·|y|).
    """
    p = out.params
    names = [nm for nm in ("k", "c", "k1") if nm in p]
    mean = np.array([float(p[nm].value) for nm in names])
    cov = np.zeros((len(names), len(names)))
    if out.covar is not None and out.var_names:
        pos = {v: j for j, v in enumerate(out.var_names)}
        for a, na in enumerate(names):
            for b, nb in enumerate(names):
                if na in pos and nb in pos:
                    cov[a, b] = out.covar[pos[na], pos[nb]]
    for a, na in enumerate(names):
        if cov[a, a] == 0 and p[na].vary and p[na].stderr:
            cov[a, a] = float(p[na].stderr) ** 2
    rng = np.random.default_rng(20261216)
    try:
        draws = rng.multivariate_normal(mean, cov, size=n, method="eigh")
    except (np.linalg.LinAlgError, ValueError):
        return None, None
    k = draws[:, 0]
    c = draws[:, 1] if "c" in names else np.zeros(n)
    if "k1" in names:
        k = k + draws[:, names.index("k1")] * abs(twist)
    ii = []
    for nm, val in (("I1", i1), ("I2", i2)):
        se = p[nm].stderr if nm in p and p[nm].vary and p[nm].stderr else 0.0
        ii.append(val + float(se) * rng.standard_normal(n))
    a1, a2 = ii
    ok = (k > 0) & (a1 > 0) & (a2 > 0)
    if ok.mean() < 0.5:
        return None, None
    inv_i = 1.0 / a1[ok] + 1.0 / a2[ok]
    wn = np.sqrt(k[ok] * inv_i)
    zeta = 0.5 * c[ok] * inv_i / wn
    f = wn / (2.0 * np.pi)
    fq = np.percentile(f, [2.5, 97.5])
    zq = np.percentile(zeta, [2.5, 97.5])
    return (float(fq[0]), float(fq[1])), (float(zq[0]), float(zq[1]))


def _effective_resonance(table: pd.DataFrame, d: Driveline) -> float | None:
    """Peak of the non-linear stepped-sine response at the record's mean torque and
    excitation level (load fluctuation if measured, else the torque fluctuation)."""
    from sim.frequency import stepped_sine
    from sim.modal import modal_analysis

    tq = table["torque"].to_numpy(dtype=float)
    mean = float(np.nanmean(tq))
    src = table["load_torque"] if "load_torque" in table.columns else table["torque"]
    level = float(np.nanstd(src.to_numpy(dtype=float)) * np.sqrt(2.0))
    fn = float(modal_analysis(d).natural_frequencies[0])
    f = np.geomspace(0.3 * fn, 2.0 * fn, 30)
    try:
        sw = stepped_sine(d, f, mean, level, direction="up", periods=6)
    except Exception:  # a non-linear operating point the sweep cannot settle
        return None
    return sw.peak("up", "twist_rate_amp")[0]
