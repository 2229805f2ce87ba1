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

from ident.params import MODELS, EstimatorOutput, IdentificationError
from ident.result import (
    EventStats,
    FitResult,
    autocorrelation,
    fit_percent,
    parameter_estimates,
)
from ident.signal_table import validate_signal_table
from sim.driveline import Driveline, two_inertia
from sim.elements import Backlash, Element, FreePlay, Hardening, Overrun, SlipClutch

Estimator = Literal["auto", "characteristic", "dynamic"]


CHANNELS_USED = ("torque", "speed_in", "speed_out", "angle_in", "angle_out", "load_torque",
                 "drive_torque")


def trim_edges(table: pd.DataFrame) -> tuple[pd.DataFrame, int]:
    """Drop the leading and trailing rows where a used channel has not started yet (or has
    stopped): resampling never extrapolates, so channels that start a few samples apart
    leave NaN at the ends. Interior NaN runs are left to the estimators (never bridged).

    Returns the trimmed table and the number of rows removed.
    """
    cols = [c for c in CHANNELS_USED if c in table.columns]
    ok = np.all(np.isfinite(table[cols].to_numpy(dtype=float)), axis=1)
    if not ok.any():
        raise IdentificationError("no sample has every channel finite "
                                  f"({', '.join(cols)})")
    a = int(np.argmax(ok))
    b = int(ok.size - np.argmax(ok[::-1]))
    if a == 0 and b == ok.size:
        return table, 0
    out = table.iloc[a:b].reset_index(drop=True)
    out.attrs = dict(table.attrs)
    return out, int(ok.size - (b - a))


#: simplest first: on (near) ties of BIC the simpler model is preferred
SIMPLICITY = ("linear", "overrun", "hardening", "backlash", "freeplay-overrun", "slip")
#: a fit that explains less of the torque than this (NRMSE fit %) is not reported as a success
ADEQUATE_FIT_PERCENT = 70.0
#: largest reduced χ² (noise-scaled residuals) of the inertia fit that is accepted
MAX_REDUCED_CHI2 = 5.0
#: BIC differences below this are not evidence for the more complex model (Kass & Raftery)
BIC_TIE = 2.0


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


def fitted_driveline(params: Mapping[str, float], model: str, i1: float, i2: float,
                     speed: float | None = None) -> Driveline:
    """The two-inertia driveline of fitted parameters (referred values, SI)."""
    els: list[Element] = []
    if model == "backlash":
        els.append(Backlash(float(params["backlash"])))
    elif model == "overrun":
        els.append(Overrun())
    elif model == "freeplay-overrun":
        els += [FreePlay(float(params["freeplay"])), Overrun()]
    elif model == "slip":
        ts = float(params["slip_torque"])
        tb = params.get("breakaway_torque")
        els.append(SlipClutch(ts, None if tb is None else max(float(tb), ts)))
    elif model == "hardening":
        els.append(Hardening(float(params["k1"])))
    d = two_inertia(i1, i2, float(params["k"]), float(params.get("c", 0.0)),
                    elements=tuple(els), name=f"fitted-{model}")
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
            f"no value for {' and '.join(missing)}: give --driveline CONFIG with the "
            "inertias, or record load_torque (and drive_torque for I1) for the dynamic fit")
    return float(i1), float(i2), src


def _states(out: EstimatorOutput) -> tuple[EventStats | None, EventStats | None]:
    ex = out.extra
    dis = EventStats.from_mask(~np.asarray(ex["engaged"], bool)) if "engaged" in ex else None
    slip = EventStats.from_mask(np.asarray(ex["slipping"], bool)) if "slipping" in ex else None
    return dis, slip


def _run(estimator: str, table: pd.DataFrame, model: str, driveline: Driveline | None,
         params: lmfit.Parameters | None, method: str,
         start: Mapping[str, float] | None) -> EstimatorOutput:
    if estimator == "characteristic":
        from ident.characteristic import fit_characteristic

        return fit_characteristic(table, model, params=params, method=method)
    from ident.dynamic import fit_dynamic

    return fit_dynamic(table, model, driveline=driveline, params=params, method=method,
                       start=dict(start) if start else None)


def fit(table: pd.DataFrame, model: str = "auto", *, estimator: Estimator = "auto",
        driveline: Driveline | None = None, params: lmfit.Parameters | None = None,
        method: str = "least_squares", operating_point: bool = True) -> FitResult:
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
        ``auto``: characteristic fit, refined by the dynamic fit when ``load_torque`` is
        measured.
    driveline : Driveline, optional
        Known values (inertias) from a driveline file.
    params : lmfit.Parameters, optional
        Overrides: fix parameters (``vary=False``), set bounds or start values.
    method : str
        lmfit minimiser method of the least-squares polish.
    operating_point : bool
        Compute the non-linear effective resonance at the recording's operating point.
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
    table, trimmed = trim_edges(table)
    models = list(MODELS) if model == "auto" else [model]
    first = "dynamic" if estimator == "dynamic" else "characteristic"
    outs: dict[str, EstimatorOutput] = {}
    cands: list[dict[str, Any]] = []
    for m in models:
        try:
            o = _run(first, table, m, driveline, params, method, None)
        except IdentificationError as exc:
            if len(models) == 1:
                raise
            cands.append({"model": m, "success": False, "bic": None, "aic": None,
                          "message": str(exc)})
            continue
        outs[m] = o
        cands.append({"model": m, "success": o.success, "bic": o.bic, "aic": o.aic,
                      "message": o.message})
    t_sel = time.perf_counter()
    ok = {m: o for m, o in outs.items() if o.success}
    if not ok:
        if not outs:
            raise IdentificationError("no candidate model could be fitted: " + "; ".join(
                f"{c['model']}: {c['message']}" for c in cands))
        best = min(outs, key=lambda m: outs[m].bic)
    else:
        best = select_model(ok)
    out = outs[best]
    if estimator == "auto" and "load_torque" in table.columns and driveline is None:
        out = _add_inertias(table, out, best, params, method)
    t_fit = time.perf_counter()
    res = _result(table, out, best, driveline, cands if model == "auto" else [],
                  operating_point, {"select_s": t_sel - t0, "fit_s": t_fit - t0})
    res.trimmed_samples = trimmed
    return res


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
        if name.startswith("twist_") or name == "overrun":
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
    from ident.spectral import h1_modal, output_only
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
                    candidates=cands, timing_s=timing)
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
        if model == "hardening":
            mean_t = float(np.nanmean(table["torque"].to_numpy(dtype=float)))
            twist = np.array([d.shafts[0].static_twist(mean_t)])
        m = modal_analysis(d, operating_twist=twist)
        res.natural_frequencies = [float(x) for x in m.natural_frequencies]
        res.damping_ratios = [float(x) for x in m.damping_ratios]
        res.inertia_source = src
        if operating_point and model != "linear" and res.success:
            res.effective_resonance = _effective_resonance(table, d)
    except IdentificationError as exc:
        note = out.extra.get("inertia_fit", "")
        res.inertia_source = f"{exc}" + (f" (inertia fit {note})" if str(note).startswith(
            "not estimated") else "")
    try:
        est = h1_modal(table) if "load_torque" in table.columns else output_only(table)
        res.data_estimate = est.to_dict()
    except IdentificationError as exc:
        res.data_estimate = {"error": str(exc)}
    return res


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
