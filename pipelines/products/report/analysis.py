"""The numbers behind the report's figures, computed from the signal table and a fit.

Reusable building blocks (the batch summary and other reports call them too):

* :func:`model_trace` – the fitted model replayed on the record: twist (with the fitted
  offset and drift), predicted torque, and the masks of the overrun (out-of-contact) and
  slipping periods.
* :func:`spectra` – the data frequency response (H1 ``load_torque → torque``, or the
  output-only twist-rate spectrum) and the fitted linear model's response on the same lines.
* :func:`fleet_diagram` – the tractor-fleet band and the interference diagram at the
  recording's speed.

Reading, trimming, fitting and the fatigue count are :mod:`pipelines.analyse`'s (one
composition for every entry point).

Units are SI throughout (N·m, rad, rad/s, Hz, s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from ident.errors import IdentificationError
from ident.fit import fitted_driveline
from ident.models import candidate
from ident.result import FitResult
from sim.config import DrivelineConfig
from sim.driveline import Driveline
from sim.errors import PtoidError
from sim.fleet import CampbellResult, FleetBand, Order, campbell, fleet_band, hooke_order

#: relative half-width of the default engine-inertia range of the fleet band (±50 %)
DEFAULT_ENGINE_SPREAD = 0.5


def channels(table: pd.DataFrame) -> list[str]:
    """The signal channels of a table (no ``time``, no ``valid_*`` flags)."""
    return [c for c in table.columns if c != "time" and not str(c).startswith("valid_")]


# -- the fitted model on the record ---------------------------------------------------------
@dataclass
class ModelTrace:
    """The fitted model replayed on the record (samples of the finite segments).

    Attributes
    ----------
    time, torque : ndarray
        Sample times (s) and measured torque (N·m).
    twist : ndarray
        Twist with the fitted offset(s) and drift, rad (NaN without a fit).
    predicted : ndarray
        Model torque T(y, ẏ), N·m (NaN without a fit).
    disengaged, slipping : ndarray of bool
        Out of contact (overrun clutch overrunning, backlash dead band: model torque exactly
        0 with the hard law), and slipping (slip model: measured |T| within 4 noise SDs of
        the fitted slip torque while the twist moves).
    curve_twist, curve_torque : ndarray
        The fitted static characteristic T(y, ẏ = 0) over the twist range of the record.
    """

    time: np.ndarray
    torque: np.ndarray
    twist: np.ndarray
    predicted: np.ndarray
    disengaged: np.ndarray
    slipping: np.ndarray
    curve_twist: np.ndarray = field(default_factory=lambda: np.empty(0))
    curve_torque: np.ndarray = field(default_factory=lambda: np.empty(0))
    source: str = "speeds"


def _value(fit: FitResult, name: str, default: float) -> float:
    p = fit.parameters.get(name)
    if p is None or not math.isfinite(p.value):
        return default
    return float(p.value)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    m = np.concatenate(([0], np.asarray(mask, dtype=np.int8), [0]))
    d = np.diff(m)
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(),
                    strict=True))


def spans(time: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    """Start and end times (s) of the runs of True in ``mask``."""
    t = np.asarray(time, dtype=float)
    return [(float(t[a]), float(t[b - 1])) for a, b in _runs(mask)]


def model_trace(table: pd.DataFrame, fit: FitResult | None) -> ModelTrace:
    """Twist, model torque and state masks of the fitted model on the record.

    A characteristic fit brings its own trace (:attr:`ident.result.FitResult.best_fit`: the
    twist the law saw, with the drift spline, skew, offsets and clutch memory, and the
    model torque): it is drawn as it is, and the static curve is :meth:`FitResult.law`.

    The twist is reconstructed as the estimators do (:func:`ident.twist.reconstruct_twist`,
    NaN runs split into segments) and shifted by the fitted ``twist_offset[_i]`` and
    ``twist_drift``; a fit without offsets (the dynamic fit keeps its initial twists to
    itself) gets the least-squares offset of each segment under the fitted law. Without a
    fit (or for a failed one) the masks are all False and the model columns NaN.
    """
    from ident.twist import reconstruct_twist

    if fit is not None and fit.best_fit and "k" in fit.parameters:
        return _trace_of_fit(table, fit)
    if fit is None or "k" not in fit.parameters or not math.isfinite(fit.value("k")):
        rec = reconstruct_twist(table, nan_policy="omit", name="report")
        n = rec.time.size
        nan = np.full(n, np.nan)
        none = np.zeros(n, dtype=bool)
        return ModelTrace(rec.time, rec.torque, rec.twist, nan, none, none, source=rec.source)
    # e.g. the dynamic fit, whose initial twists are not in the result: the fit evaluates
    # itself on the table, with the least-squares offset of every segment
    has_offsets = "twist_offset" in fit.parameters and math.isfinite(fit.value("twist_offset"))
    ev = fit.eval(table, offsets="fit" if has_offsets else "estimate")
    return _trace(table, fit, ev)


def _trace_of_fit(table: pd.DataFrame, fit: FitResult) -> ModelTrace:
    """:func:`model_trace` from the fit's own evaluation (no law re-implemented here)."""
    return _trace(table, fit, fit.best_fit)


def _trace(table: pd.DataFrame, fit: FitResult, ev: dict[str, np.ndarray]) -> ModelTrace:
    """The trace of an evaluation of the fit (:attr:`FitResult.best_fit` or
    :meth:`FitResult.eval`), with the state masks and the static curve."""
    t, tq, y, pred = ev["time"], ev["torque"], ev["twist"], ev["model"]
    n = t.size
    none = np.zeros(n, dtype=bool)
    span = float(np.ptp(tq)) if n else 1.0
    off = _value(fit, "torque_offset", 0.0)
    cand = candidate(fit.model)
    dis = (np.abs(pred - off) <= 1e-9 * max(span, 1.0)) if cand.opens else none
    slip = none
    ts = _value(fit, "slip_torque", math.inf)
    if cand.slip and math.isfinite(ts):
        from ident.char_start import noise_scale

        sigma = float(noise_scale(tq))
        slip = np.abs(tq) >= ts - 4.0 * max(sigma, 1e-9)
    lo, hi = (float(np.nanmin(y)), float(np.nanmax(y))) if n else (-1.0, 1.0)
    pad = 0.05 * (hi - lo if hi > lo else 1.0)
    cy = np.linspace(lo - pad, hi + pad, 400)
    source = "angles" if {"angle_in", "angle_out"} <= set(table.columns) else "speeds"
    return ModelTrace(t, tq, y, pred, dis, slip, cy, fit.law(cy), source)


# -- frequency responses ----------------------------------------------------------------------
def inertias(fit: FitResult, driveline: Driveline | None) -> tuple[float, float] | None:
    """The referred inertias I1, I2 (kg·m²) of the fitted model, or None when unknown."""
    i1 = fit.parameters.get("I1")
    i2 = fit.parameters.get("I2")
    v1 = i1.value if i1 is not None and math.isfinite(i1.value) else None
    v2 = i2.value if i2 is not None and math.isfinite(i2.value) else None
    if driveline is not None:
        iv = driveline.inertia_vector
        j = driveline.measured_shaft
        v1 = float(iv[j]) if v1 is None or not (i1 is not None and i1.vary) else v1
        v2 = float(iv[j + 1]) if v2 is None else v2
    if v1 is None or v2 is None:
        return None
    return float(v1), float(v2)


def model_driveline(fit: FitResult, driveline: Driveline | None) -> Driveline | None:
    """The fitted two-inertia driveline (linear in contact), or None without inertias."""
    ii = inertias(fit, driveline)
    if ii is None or "k" not in fit.parameters or not math.isfinite(fit.value("k")):
        return None
    values = {k: v.value for k, v in fit.parameters.items() if math.isfinite(v.value)}
    try:
        return fitted_driveline(values, "linear", ii[0], ii[1])
    except (PtoidError, ValueError, KeyError):
        return None


@dataclass
class Spectra:
    """Data and model frequency responses on the data's spectral lines (Hz).

    ``kind`` is ``"H1"`` (``data`` = complex ``torque/load_torque``, ``model`` the linear
    model's torque per N·m of load) or ``"output-only"`` (``data`` the twist-rate PSD,
    ``model`` the model's twist-rate response squared under a white load, scaled to the data
    at the model's peak). ``model`` is None without a model; ``error`` says why the data
    estimate failed; ``fallback`` why H1 was replaced by the output-only spectrum (a load
    at a single frequency excites too few coherent lines for H1).
    """

    kind: str
    frequency: np.ndarray
    data: np.ndarray
    model: np.ndarray | None
    coherence: np.ndarray | None
    data_fn: float
    model_fn: float | None
    error: str | None = None
    model_frequency: np.ndarray = field(default_factory=lambda: np.empty(0))
    fallback: str | None = None
    data_zeta: float = float("nan")
    #: the data spectrum for display (:func:`display_spectrum`: longer Welch segments, zero
    #: padded to a fine grid); the identification's own lines are ``frequency``/``data``
    display_frequency: np.ndarray = field(default_factory=lambda: np.empty(0))
    display_data: np.ndarray = field(default_factory=lambda: np.empty(0))
    display_coherence: np.ndarray | None = None
    #: grid spacing of the display spectrum (Hz) and its Welch segment length (s)
    display_resolution: float = float("nan")
    display_segment_s: float = float("nan")


def _raw_spectrum(table: pd.DataFrame) -> Any:
    """The twist-rate (else torque) Welch PSD without a modal estimate (NaN f_n)."""
    from scipy import signal

    from ident.spectral import SpectralEstimate, finite_block

    cols = ["speed_in", "speed_out"] if {"speed_in", "speed_out"} <= set(table.columns) \
        else ["torque"]
    try:
        block = finite_block(table, cols)
    except IdentificationError:
        return None
    y = block[0] - block[1] if len(block) == 2 else block[0]
    if y.size < 16:
        return None
    fs = float(table.attrs.get("rate_hz") or 1.0 / np.median(np.diff(table["time"])))
    # two averages at most: the finest lines a short record allows (no modal fit on them)
    nps = max(min(y.size, 256), y.size // 2)
    f, p = signal.welch(signal.detrend(y), fs=fs, nperseg=nps)
    return SpectralEstimate("output-only", float("nan"), float("nan"), f, p, None,
                            float(f[1] - f[0]))


#: the display spectrum's Welch segments aim at this native resolution (Hz) ...
DISPLAY_NATIVE_HZ = 0.1
#: ... and are zero padded to a grid at least this fine (Hz)
DISPLAY_GRID_HZ = 0.02


def display_spectrum(table: pd.DataFrame, kind: str
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, float, float]:
    """The data spectrum for the report's figure, on a fine grid.

    The identification (:mod:`ident.spectral`) averages eight short segments: a robust
    estimate with a few lines per hertz on a short record. For the eye, this one takes
    segments as long as the record allows (half of it, or ``1/DISPLAY_NATIVE_HZ`` s, with
    50 % overlap, Hann window) and zero pads each to a grid of ``DISPLAY_GRID_HZ`` or finer.
    The same signals as the identification: ``load_torque → torque`` (H1) or the twist rate
    (else the torque) for the output-only spectrum. Nothing identified comes from it.

    Returns
    -------
    frequency (Hz), data (complex H1 or PSD), coherence (H1 only, else None), grid spacing
    (Hz) and segment length (s); empty arrays when the table has no usable block.
    """
    from scipy import signal

    from ident.spectral import finite_block

    empty = (np.empty(0), np.empty(0), None, float("nan"), float("nan"))
    cols = (["load_torque", "torque"] if kind == "H1" else
            ["speed_in", "speed_out"] if {"speed_in", "speed_out"} <= set(table.columns)
            else ["torque"])
    if not set(cols) <= set(table.columns) or len(table) < 16:
        return empty
    try:
        block = finite_block(table, cols)
    except IdentificationError:
        return empty
    n = block[0].size
    if n < 16:
        return empty
    t = table["time"].to_numpy(dtype=float)
    fs = float(table.attrs.get("rate_hz") or 1.0 / float(np.median(np.diff(t))))
    nps = int(min(max(n // 2, min(n, 256)), max(256, round(fs / DISPLAY_NATIVE_HZ)), n))
    nfft = int(min(2 ** 22, max(nps, 2 ** math.ceil(math.log2(fs / DISPLAY_GRID_HZ)))))
    kw: dict[str, Any] = {"fs": fs, "nperseg": nps, "nfft": nfft, "window": "hann"}
    if kind == "H1":
        x = block[0] - block[0].mean()
        y = block[1] - block[1].mean()
        f, pxy = signal.csd(x, y, **kw)
        _, pxx = signal.welch(x, **kw)
        _, coh = signal.coherence(x, y, **kw)
        return f, pxy / np.where(pxx > 0, pxx, np.inf), coh, fs / nfft, nps / fs
    y = block[0] - block[1] if len(block) == 2 else block[0]
    f, p = signal.welch(signal.detrend(y), **kw)
    return f, p, None, fs / nfft, nps / fs


def spectra(table: pd.DataFrame, model: Driveline | None) -> Spectra:
    """The data estimate (as :func:`ident.fit.fit` chose it) and the model response."""
    from ident.spectral import h1_modal, output_only
    from sim.frequency import linear_response

    h1_error = None
    try:
        est = h1_modal(table) if "load_torque" in table.columns else output_only(table)
    except (IdentificationError, ValueError) as exc:
        if "load_torque" not in table.columns:
            return Spectra("none", np.empty(0), np.empty(0), None, None, float("nan"), None,
                           str(exc))
        h1_error = f"H1: {exc}"
        try:  # a load at one frequency excites too few lines for H1: the output spectrum
            est = output_only(table)
        except (IdentificationError, ValueError) as exc2:
            h1_error = f"{h1_error}; output-only: {exc2}"
            est = _raw_spectrum(table)
            if est is None:
                return Spectra("none", np.empty(0), np.empty(0), None, None, float("nan"),
                               None, h1_error)
    f = np.asarray(est.frequency, dtype=float)
    dfq, dd, dcoh, dres, dseg = display_spectrum(table, est.method)
    resp: np.ndarray | None = None
    fm = np.empty(0)
    mfn: float | None = None
    if model is not None and f.size > 1:
        from sim.modal import modal_analysis

        mfn = float(modal_analysis(model).natural_frequencies[0])
        # the model on a fine grid (the data's lines may be coarse for a short record)
        fm = np.linspace(max(float(f[1]) / 2, 1e-3), float(f[-1]), 2000)
        lr = linear_response(model, fm)
        if est.method == "H1":
            resp = np.abs(lr.torque)
        else:
            tw = np.abs(2j * np.pi * fm * lr.twist) ** 2
            # scaled to the data's largest line (of the display spectrum when there is one)
            sf, data = (dfq, np.abs(dd)) if dfq.size > 1 else (f, np.abs(est.response))
            inside = (sf > 0) & (sf <= float(fm[-1]))
            j = int(np.flatnonzero(inside)[np.argmax(data[inside])]) if inside.any() else 1
            at = float(np.interp(sf[j], fm, tw))
            resp = tw * (data[j] / at) if at > 0 else tw
    return Spectra(est.method, f, np.asarray(est.response), resp,
                   None if est.coherence is None else np.asarray(est.coherence),
                   float(est.natural_frequency), mfn, model_frequency=fm, fallback=h1_error,
                   data_zeta=float(est.damping_ratio), display_frequency=dfq,
                   display_data=dd, display_coherence=dcoh, display_resolution=dres,
                   display_segment_s=dseg)


# -- fleet band and interference diagram ------------------------------------------------------
def operating_speed(table: pd.DataFrame) -> tuple[float, float] | None:
    """The recording's p.t.o. speed range, rad/s: 1st-99th percentile of the mean of
    ``speed_in`` and ``speed_out`` (±5 % when the speed is constant); None without speeds."""
    cols = [c for c in ("speed_out", "speed_in") if c in table.columns]
    if not cols:
        return None
    x = table[cols].to_numpy(dtype=float)
    ok = np.isfinite(x)
    n = ok.sum(axis=1)
    # the mean of the finite speeds of each row; rows with none (a gap in both) left out,
    # as np.nanmean would, without its "Mean of empty slice" warning
    v = np.where(ok, x, 0.0).sum(axis=1)[n > 0] / n[n > 0]
    if v.size == 0 or float(np.median(v)) <= 0:
        return None
    lo, hi = (float(x) for x in np.percentile(v, [1, 99]))
    mid = 0.5 * (lo + hi)
    if hi - lo < 0.1 * mid:
        lo, hi = 0.95 * mid, 1.05 * mid
    return (max(lo, 1e-3), hi)


@dataclass
class FleetDiagram:
    """Fleet band, interference diagram and where the band came from."""

    campbell: CampbellResult
    source: str
    note: str


def fleet_diagram(fit: FitResult | None, config: DrivelineConfig | None,
                  driveline: Driveline | None, table: pd.DataFrame,
                  margin: float = 0.1) -> FleetDiagram | str:
    """The fleet band and interference diagram, or a string saying why there is none.

    With a driveline file that has a ``[fleet]`` table, the band is that file's (exactly as
    ``ptoid fleet CONFIG``). Otherwise the band is built around the *fitted* two-inertia
    model: the drive-side (tractor) inertia I1 varied by ±50 % (:data:`DEFAULT_ENGINE_SPREAD`),
    stiffness and machine inertia as fitted. Orders: a Hooke's joint (2 per p.t.o.
    revolution) and, when the driveline file gives the engine ratio, a four-cylinder
    four-stroke engine's firing (2 per engine revolution). The operating speeds are the
    recording's (:func:`operating_speed`).
    """
    op = operating_speed(table)
    if op is None:
        return "no speed channels: the recording's operating speed is unknown"
    orders: list[Order] = [hooke_order()]
    band: FleetBand
    if config is not None and config.fleet:
        from sim.fleet import parse_orders

        d = config.driveline
        fl = config.fleet
        engine = fl.get("engine", d.inertias[d.drive].name)
        band = fleet_band(d, engine_inertia=fl.get("engine_inertia"),
                          engine_ratio=fl.get("engine_ratio"), stiffness=fl.get("k"),
                          engine=engine, shaft=fl.get("shaft"))
        orders = parse_orders("hooke,firing:4", d, engine)
        src = f"[fleet] table of {config.source}"
        note = "band from the driveline file's [fleet] table"
    else:
        if fit is None:
            return "no fit: no model to build a fleet band around"
        md = model_driveline(fit, driveline)
        if md is None:
            return f"no inertias for the fitted model ({fit.inertia_source or 'unknown'})"
        i1 = float(md.inertias[0].inertia)
        s = DEFAULT_ENGINE_SPREAD
        band = fleet_band(md, engine_inertia=(i1 * (1 - s), i1 * (1 + s)), engine=0, shaft=0)
        if driveline is not None:
            from sim.fleet import firing_order

            ratio = float(driveline.inertias[driveline.drive].ratio)
            if ratio > 0 and ratio != 1.0:
                orders.append(firing_order(4, ratio))
        src = "fitted model, drive-side inertia ±50 %"
        note = (f"no [fleet] table: band around the fitted model with the drive-side "
                f"inertia I1 = {i1:.3g} kg·m² varied by ±{100 * s:.0f} %")
    res = campbell(band, orders, op, margin=margin)
    return FleetDiagram(res, src, note)


# -- fatigue ----------------------------------------------------------------------------------
