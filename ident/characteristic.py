"""Characteristic fit (equation error): the shaft torque against twist and twist rate.

The measured torque is compared sample by sample with the torque law of a candidate model
(:mod:`ident.laws`) evaluated on the reconstructed twist (:mod:`ident.twist`)::

    r_i = (T_i − T_model(y_i, ẏ_i; θ)) / σ_T,
    y_i = y_base,i + twist_offset + twist_drift·t_i + twist_scale·b_i

with σ_T the torque noise SD estimated from the record and ``b`` the speed-sensor scale basis
``∫(ω_in − ω̄_in)dt`` (:class:`ident.twist.TwistRecord`; with angles ``twist_offset``,
``twist_drift`` and ``twist_scale`` are fixed at 0). No simulation is needed and the load
need not be measured, so it works on field data.

Strategy (thresholds make finite-difference Jacobians stall, so the fit never starts cold):

1. **Start values from the data** (:func:`ident.char_start.data_start`): a trimmed linear
   regression in the loaded region gives k, c, the offset, the drift, the scale term and the
   dead band. Values given by the caller in ``params`` are used as start values instead.
2. **Global stage** (:func:`ident.char_start.grid_thresholds`): a coarse then fine grid over
   the 1-2 threshold parameters (γ0, the twist offset that places the engagement), with k and
   c solved linearly at every point, on a subsample.
3. **Annealing**: smoothed laws with widths ε = 0.3, 0.1, 0.03 of the twist scale, each
   fitted by lmfit on a subsample, then
4. **Polish**: the hard law with lmfit (``method``, default ``"least_squares"``) on at most
   ``POLISH_SAMPLES`` samples, then Gauss-Newton steps on all samples with a central-
   difference Jacobian (one residual evaluation per column and side: cheap even for 600 000
   samples), which also gives the covariance. The physical laws are continuous in every
   parameter, so the Jacobian exists almost everywhere.
5. **Covariance**: ``σ²·(JᵀJ)⁻¹`` with the residual variance, and — because equation-error
   residuals are coloured (the twist of integrated speeds carries the speed noise as a random
   walk; resampled CAN speeds are held between frames) — a batch-means (HAC) sandwich
   estimate over blocks a few correlation times long; the larger of the two standard errors
   is reported (``extra["se_inflation"]``).

Overrun clutch (``overrun``, ``freeplay-overrun``) with tooth pitch ``p``
(:func:`ident.laws.engagement_memory`): the engagement angle is tracked along the modelled
twist as the simulator does — ``p = ∞`` never moves (the paper's memory), a sprag (``p = 0``)
re-engages where the overrunning stopped, a ratchet moves in whole teeth. ``p`` is taken from
``params["pitch"]`` (or the ``pitch`` argument); if unknown, ``∞`` and ``0`` are both fitted
and the one with the lower BIC is kept (``extra["pitch_candidates"]``).

Identifiability with a speed-integrated twist (no angles), stated and enforced:

* ``k``, ``c``, ``twist_drift``, ``twist_scale``, the backlash γ0 (both flanks are seen when
  the torque reverses) and the slip torque are identifiable.
* free play + overrun with ``p = ∞`` or a finite pitch: the free play and the twist offset
  enter only as ``twist_offset − freeplay`` (a ratchet adds only the timing of whole-tooth
  moves): the free play is reported unidentifiable (NaN) with the engagement twist in
  ``extra["engagement_twist"]``; record the angles or fix ``twist_offset``.
* free play + a sprag (``p = 0``): every overrun resets the engagement to the lowest twist
  reached, and the next engagement comes the free play above it, independently of the offset
  — the free play is identifiable once at least one overrun reset happened (else reported
  unidentifiable); the offset only from the samples before the first reset.

Slip clutch: the accumulated slip shifts the twist after each slip event; the events are
detected where the torque sits on its plateau while the twist runs on
(:mod:`ident.slip_segments`), each stuck segment gets its own twist offset, solved in closed
form inside the residual (variable projection), and the law is the physical one given the
detected state (:func:`ident.laws.slip_stick_law`): stuck ``k·z + c·ẏ`` up to the breakaway
torque (no clipping), slipping ``±T_s``. ``breakaway_torque`` is the mean stuck torque at the
slip onsets when it lies significantly above the plateau, else it is tied to ``slip_torque``
(``expr``); ``twist_offset`` is the first segment's.

Unidentifiable structure is reported, never guessed: ``success=False`` with a message that
says why, and the unidentifiable parameter's value set to NaN (``extra["unidentifiable"]``).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time as _time
from typing import Any

import lmfit
import numpy as np
import pandas as pd
import scipy.sparse as sp
from scipy.signal import savgol_filter

from ident.char_start import data_start, grid_thresholds, noise_scale, normal_lstsq
from ident.drift import DEFAULT_TAU
from ident.eiv import corrected_step, torque_noise_variance, twist_error_variance
from ident.errors import IdentificationError
from ident.estimator import EstimatorOutput
from ident.laws import residual_kernel, slip_stick_law
from ident.models import Candidate, candidate
from ident.noise import correlation_time
from ident.slip_segments import (
    SlipSegmentation,
    breakaway_peaks,
    detect_slip,
    plateau_level,
    segment_offsets,
)
from ident.twist import NanPolicy, TwistRecord, TwistSource, reconstruct_twist

#: smoothing widths of the annealing stages, as fractions of the twist scale
ANNEAL = (0.3, 0.1, 0.03)
#: samples used by the global stage, the annealing and the lmfit polish (the Gauss-Newton
#: steps and the covariance use all)
GRID_SAMPLES = 10_000
ANNEAL_SAMPLES = 10_000
POLISH_SAMPLES = 20_000
#: samples of the final Gauss-Newton stage, the drift spline and the covariance (evenly
#: spaced; a 1 kHz record of 1-10 Hz driveline modes is oversampled, and every m-th sample
#: keeps the information of the band the laws describe while making the cost independent
#: of the record's rate; the intervals are those of the samples used)
FINAL_SAMPLES = 60_000
#: prior SD of the relative speed-sensor scale mismatch ``twist_scale`` (a weak Gaussian
#: prior centred on 0, one pseudo-residual): under a narrow-band excitation the scale basis
#: follows the twist itself and trades off against ``k``; the prior keeps that trade-off
#: within what a speed sensor's scale error can be, and its uncertainty goes into the
#: intervals of ``k``.
SCALE_PRIOR = 0.005


def default_parameters(model: str, n_segments: int = 1, twist_from_angles: bool = False,
                       scale_basis: bool = False) -> lmfit.Parameters:
    """The lmfit Parameters of a model, with physical names, bounds and placeholders.

    Parameters
    ----------
    model : str
        A key of :data:`ident.models.MODELS`.
    n_segments : int
        Finite segments of the record; segments after the first get ``twist_offset_<i>``.
    twist_from_angles : bool
        The twist comes from the angles: ``twist_offset``, ``twist_drift`` and
        ``twist_scale`` are fixed at 0.
    scale_basis : bool
        The record carries a speed-sensor scale basis: ``twist_scale`` is varied.
    """
    p = lmfit.Parameters()
    p.add("k", value=1.0, min=0.0)
    p.add("c", value=0.0, min=0.0)
    candidate(model).add_parameters(p)
    p.add("twist_offset", value=0.0, vary=not twist_from_angles)
    p.add("twist_drift", value=0.0, vary=not twist_from_angles)
    p.add("twist_scale", value=0.0, vary=scale_basis and not twist_from_angles)
    for i in range(1, n_segments):
        p.add(f"twist_offset_{i}", value=0.0, vary=not twist_from_angles)
    return p


def _merge(p: lmfit.Parameters, user: lmfit.Parameters | None) -> set[str]:
    """Copy the caller's values, bounds, vary flags and expressions; return the names given.

    ``pitch`` is ignored by models without an overrun clutch (so that one ``params`` can
    serve every candidate of ``model="auto"``)."""
    given: set[str] = set()
    if user is None:
        return given
    for name, up in user.items():
        if name == "pitch" and name not in p:
            continue
        if name not in p:
            raise IdentificationError(f"parameter {name!r} is not part of this model; "
                                      f"expected one of {', '.join(p)}")
        q = p[name]
        if name == "pitch":
            q.set(value=up.value, vary=False)
        else:
            q.set(value=up.value, vary=up.vary, min=up.min, max=up.max, expr=up.expr)
        given.add(name)
    return given


def _offsets(p: lmfit.Parameters | dict[str, float], n_seg: int) -> np.ndarray:
    vals = p.valuesdict() if isinstance(p, lmfit.Parameters) else p
    return np.array([vals["twist_offset"]] + [vals[f"twist_offset_{i}"]
                                              for i in range(1, n_seg)])


class _Problem:
    """Residual of one model on (a subsample of) a record."""

    def __init__(self, model: str | Candidate, rec: TwistRecord, sigma: float,
                 idx: np.ndarray | None,
                 slip: SlipSegmentation | None = None, pitch: float = math.inf,
                 smooth: tuple[np.ndarray, np.ndarray] | None = None):
        self.cand = candidate(model)
        self.model = self.cand.name
        self.code = self.cand.law_code
        self.sigma = sigma
        sl = slice(None) if idx is None else idx
        self.idx = idx
        self.t = np.ascontiguousarray(rec.time[sl])
        self.y0 = np.ascontiguousarray(rec.twist[sl])
        self.yd = np.ascontiguousarray(rec.twist_rate[sl])
        self.tq = np.ascontiguousarray(rec.torque[sl])
        self.seg = np.ascontiguousarray(rec.segment[sl])
        self.b = None if rec.scale_basis is None else np.ascontiguousarray(rec.scale_basis[sl])
        self.bd = None if rec.scale_rate is None else np.ascontiguousarray(rec.scale_rate[sl])
        zeros = np.zeros_like(self.tq)
        self.kb = zeros if self.b is None else self.b
        self.kbd = zeros if self.bd is None else self.bd
        if smooth is None:
            self.ys, self.bs = self.y0, self.kb
        else:
            self.ys = np.ascontiguousarray(smooth[0][sl])
            self.bs = np.ascontiguousarray(smooth[1][sl])
        self.r = np.empty_like(self.tq)
        self.n_seg = rec.n_segments
        self.eps = 0.0
        self.slip = slip
        self.pitch = pitch
        self.memory = self.cand.overrun and bool(np.isfinite(pitch))
        self.out = np.empty_like(self.tq)
        self.mem = np.zeros_like(self.tq)
        #: Gaussian priors (name → (mean, SD)) appended to the residual as pseudo-residuals
        self.prior: dict[str, tuple[float, float]] = {}
        #: the least-squares values before the errors-in-variables correction (the residual
        #: that model selection compares is theirs)
        self.ls_values: dict[str, float] | None = None
        if slip is not None:
            self.sseg = slip.segment[sl]
            self.stuck = ~slip.slipping[sl]
            self.sign = slip.sign[sl]
            self.n_sseg = int(slip.segment.max()) + 1

    def twist(self, v: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
        """Modelled twist (without the segment offsets) and its rate."""
        d = v["twist_drift"]
        e = v.get("twist_scale", 0.0)
        y = self.y0 + d * self.t
        yd = self.yd + d
        if e != 0.0 and self.b is not None and self.bd is not None:
            y = y + e * self.b
            yd = yd + e * self.bd
        return y, yd

    def law_twist(self, v: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
        """The twist the law sees and its rate, rad and rad/s, after :meth:`predict` with
        the same values: the modelled twist with its segment offsets, less the clutch's
        engagement memory (overrun models) or the current stuck segment's accumulated slip
        (slip)."""
        y, yd = self.twist(v)
        if self.cand.slip:
            off = segment_offsets(self.tq, y, yd, self.sseg, self.stuck, v["k"], v["c"],
                                  self.n_sseg)
            return y + off[self.sseg], yd
        y = y + _offsets(v, self.n_seg).astype(float)[self.seg]
        if self.memory:
            y = y - self.mem
        return y, yd

    def slip_offsets(self, v: dict[str, float]) -> np.ndarray:
        y, yd = self.twist(v)
        return segment_offsets(self.tq, y, yd, self.sseg, self.stuck, v["k"], v["c"],
                               self.n_sseg)

    def stuck_torque(self, p: lmfit.Parameters) -> np.ndarray:
        """The stuck law ``k·(y − s) + c·ẏ`` on every sample (slip model)."""
        v = p.valuesdict()
        y, yd = self.twist(v)
        off = segment_offsets(self.tq, y, yd, self.sseg, self.stuck, v["k"], v["c"],
                              self.n_sseg)
        return v["k"] * (y + off[self.sseg]) + v["c"] * yd

    def predict(self, p: lmfit.Parameters | dict[str, float]) -> np.ndarray:
        v = p.valuesdict() if isinstance(p, lmfit.Parameters) else p
        y, yd = self.twist(v)
        if self.cand.slip:
            off = segment_offsets(self.tq, y, yd, self.sseg, self.stuck, v["k"], v["c"],
                                  self.n_sseg)
            return slip_stick_law(y + off[self.sseg], yd, self.sign, k=v["k"], c=v["c"],
                                  slip_torque=v["slip_torque"], out=self.out)
        self._fused(v)
        return self.out

    def _fused(self, v: dict[str, float]) -> np.ndarray:
        gap = v.get(self.cand.gap, 0.0) if self.cand.gap is not None else 0.0
        b = float(v.get("torque_offset", 0.0))
        tq = self.tq if b == 0.0 else self.tq - b
        residual_kernel(self.code, float(v["k"]), float(v["c"]), float(gap),
                        float(v.get("k1", 0.0)), float(v.get("slip_torque", math.inf)),
                        float(self.eps), float(v["twist_drift"]),
                        float(v.get("twist_scale", 0.0)),
                        _offsets(v, self.n_seg).astype(float),
                        float(self.pitch) if self.memory else math.inf, self.y0, self.yd,
                        self.t, self.seg, self.kb, self.kbd, self.ys, self.bs, tq,
                        1.0 / self.sigma, self.r, self.out, self.mem)
        return self.r

    def residual(self, p: lmfit.Parameters | dict[str, float]) -> np.ndarray:
        if self.cand.slip:
            r = (self.tq - self.predict(p)) / self.sigma
        else:
            v0 = p.valuesdict() if isinstance(p, lmfit.Parameters) else p
            r = self._fused(v0)
        if not self.prior:
            return r.copy()
        # in units of the data residual's RMS: the data carry weight 1/s² (s² the residual
        # variance, ≫ 1 when the model error dominates the noise), and so must the prior,
        # or it would be negligible against a misfit (objective ≈ Σr²·(1 + z²/n))
        v = p.valuesdict() if isinstance(p, lmfit.Parameters) else p
        rms = float(np.sqrt(r @ r / max(r.size, 1)))
        return np.concatenate((r, [rms * (v[n] - m) / sd for n, (m, sd) in self.prior.items()]))


def _data_value(pname: str, start: dict[str, Any], q: lmfit.Parameter) -> float:
    """The data-based start value of a parameter (the current value if there is none)."""
    key = {"twist_drift": "drift", "twist_scale": "scale", "backlash": "gap",
           "freeplay": "gap"}.get(pname, pname)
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


def _subsample(n: int, m: int) -> np.ndarray | None:
    """Evenly spaced indices of about ``m`` of ``n`` samples (``None``: all of them)."""
    step = max(1, n // m)
    return None if step == 1 else np.arange(0, n, step)


def _minimize(prob: _Problem, p: lmfit.Parameters, method: str, max_nfev: int | None
              ) -> lmfit.minimizer.MinimizerResult:
    mini = lmfit.Minimizer(prob.residual, p)
    kws: dict[str, Any] = {}
    if max_nfev is not None:
        kws["max_nfev"] = max_nfev
    if method == "least_squares":
        kws["x_scale"] = "jac"
        kws["tr_solver"] = "lsmr"
    with np.errstate(invalid="ignore"):  # lmfit's covariance of a subsample stage
        return mini.minimize(method=method, **kws)


def _jacobian(prob: _Problem, v: dict[str, float], names: list[str], p: lmfit.Parameters,
              r0: np.ndarray) -> np.ndarray:
    """Central-difference Jacobian of the residual (one-sided at a bound)."""
    jac = np.empty((r0.size, len(names)), order="F")  # contiguous columns
    for j, n in enumerate(names):
        x = v[n]
        h = 1e-6 * max(abs(x), _SCALES.get(n, 1e-6))
        lo, hi = p[n].min, p[n].max
        w = dict(v)
        if x + h <= hi and x - h >= lo:
            w[n] = x + h
            jac[:, j] = prob.residual(w)
            w[n] = x - h
            jac[:, j] -= prob.residual(w)
            jac[:, j] /= 2 * h
        elif x + h <= hi:
            w[n] = x + h
            jac[:, j] = prob.residual(w)
            jac[:, j] -= r0
            jac[:, j] /= h
        else:
            w[n] = x - h
            jac[:, j] = r0 - prob.residual(w)
            jac[:, j] /= h
    return jac


#: absolute scales of the finite-difference steps (relative steps fail near zero)
_SCALES = {"k": 1.0, "c": 1e-2, "backlash": 1e-4, "freeplay": 1e-4, "slip_torque": 1e-2,
           "k1": 1.0, "twist_offset": 1e-4, "twist_drift": 1e-6, "twist_scale": 1e-6,
           "torque_offset": 1e-2}


def _covariance(jac: np.ndarray, r: np.ndarray, n_data: int, names: list[str],
                prior: dict[str, tuple[float, float]] | None = None
                ) -> tuple[np.ndarray | None, dict[str, Any]]:
    """Covariance of the varied parameters from the Jacobian at the solution.

    Data rows (the first ``n_data``) are scaled by the residual variance s²; each Gaussian
    prior adds its information ``1/SD²`` (``P``). The classical ``A⁻¹``
    (``A = J_dᵀJ_d/s² + P``) is compared with a batch-means sandwich
    ``A⁻¹·(Σ_b g_b g_bᵀ/s⁴ + P)·A⁻¹`` over blocks of ~4 integrated
    correlation times of the residual, ``g_b = Σ_{i∈b} J_i r_i``; each standard error is the
    larger of the two (coloured equation-error residuals make the classical one optimistic).
    """
    m = len(names)
    jd, rd = jac[:n_data], r[:n_data]
    if not m or n_data <= m:
        return None, {}
    s2 = float(rd @ rd) / (n_data - m)
    if s2 <= 0:
        return None, {}
    info_p = np.zeros((m, m))
    for j, nm in enumerate(names):
        if prior and nm in prior:
            info_p[j, j] = 1.0 / prior[nm][1] ** 2
    a = jd.T @ jd / s2 + info_p
    # a parameter the residual does not depend on (a zero column and no prior) is left
    # out: zero rows and columns, rather than no covariance for any parameter
    on = np.flatnonzero(np.diag(a) > 0)
    inv = np.zeros((m, m))
    try:
        inv[np.ix_(on, on)] = np.linalg.inv(a[np.ix_(on, on)])
    except np.linalg.LinAlgError:
        return None, {}
    if not (on.size and np.all(np.isfinite(inv)) and np.all(np.diag(inv)[on] > 0)):
        return None, {}
    tau = correlation_time(rd)
    blk = int(np.clip(round(4.0 * tau), 1, max(n_data // 20, 1)))
    nb = n_data // blk
    fac = np.ones(m)
    if nb >= 5:
        g = (jd[:nb * blk] * rd[:nb * blk, None]).reshape(nb, blk, -1).sum(axis=1)
        hac = inv @ (g.T @ g / s2**2 + info_p) @ inv
        fac[on] = np.maximum(np.sqrt(np.clip(np.diag(hac)[on], 0.0, None)
                                     / np.diag(inv)[on]), 1.0)
    cov = inv * np.outer(fac, fac)
    return cov, {"hac_block": blk, "residual_acf_time": tau,
                 "se_inflation": dict(zip(names, fac.tolist(), strict=True))}


def _gauss_newton(prob: _Problem, p: lmfit.Parameters, names: list[str], n_iter: int = 3,
                  project: Any = None, covariance: bool = True, keep_jacobian: bool = False
                  ) -> tuple[lmfit.Parameters, np.ndarray | None, dict[str, Any]]:
    """Gauss-Newton steps on all samples (bounded, step halving), covariance at the end
    (``keep_jacobian``: the final, projected Jacobian in ``info["jacobian"]``)."""
    v = p.valuesdict()
    r = prob.residual(v).copy()
    cost = float(r @ r)
    info: dict[str, Any] = {"gn_steps": 0}
    jac = np.zeros((r.size, 0))
    for it in range(n_iter + 1):
        if it == n_iter and not covariance:
            break
        jac = _jacobian(prob, v, names, p, r)
        if it == n_iter or not names:
            break
        step = normal_lstsq(jac, -r)
        improved = False
        lam = 1.0
        rel = 0.0
        for _ in range(4):
            w = dict(v)
            for j, n in enumerate(names):
                w[n] = float(np.clip(v[n] + lam * step[j], p[n].min, p[n].max))
            rw = prob.residual(w).copy()
            cw = float(rw @ rw)
            if cw < cost:
                v, r, improved = w, rw, True
                rel = abs(cost - cw) / max(cost, 1e-300)
                cost = cw
                break
            lam *= 0.5
        if not improved:
            break
        info["gn_steps"] = it + 1
        if rel < 1e-7:
            break  # a negligible step: the Jacobian at its start serves the covariance
    flat = _sprag_flat_offsets(prob, v, names) if covariance else []
    if flat:
        # the values moved along a direction the residual does not depend on: the same
        # residual, and the Jacobian at the placed values
        r = prob.residual(v).copy()
        jac = _jacobian(prob, v, names, p, r)
        info["flat_offsets"] = flat
    out = p.copy()
    for n in names:
        out[n].value = v[n]
    if not covariance:
        return out, None, info
    for j, nm in enumerate(names):
        if nm in flat:
            jac[:, j] = 0.0
    if project is not None and jac.shape[1]:
        jac = project(jac)
    cov, cinfo = _covariance(jac, r, prob.tq.size, names, prob.prior)
    info.update(cinfo)
    if keep_jacobian:
        info["jacobian"] = jac
    if cov is not None:
        for j, nm in enumerate(names):
            out[nm].stderr = float(np.sqrt(cov[j, j])) if cov[j, j] > 0 else None
    return out, cov, info


def _sprag_flat_offsets(prob: _Problem, v: dict[str, float], names: list[str]) -> list[str]:
    """Segment twist offsets a sprag's memory makes irrelevant, placed at their edge.

    A sprag (pitch 0) whose segment starts with the shaft overrunning (``u < 0`` at the
    segment's first sample) takes its engagement from the twist there: every offset below
    the engagement point gives the same residual, and a fit can run off along it (an
    offset of −1.8e5 rad was seen after a 4 ms gap). Such an offset is set to that edge
    (``u = 0``: the segment begins at engagement; the residual is the same) and its
    Jacobian column is held at zero for the covariance (not determined by the data). The
    names moved are returned; ``v`` is changed in place.
    """
    if not (prob.memory and prob.pitch == 0.0) or prob.cand.slip:
        return []
    starts = np.flatnonzero(np.r_[True, prob.seg[1:] != prob.seg[:-1]])
    drift, scale = v.get("twist_drift", 0.0), v.get("twist_scale", 0.0)
    flat = []
    for i0 in starts:
        s = int(prob.seg[i0])
        nm = "twist_offset" if s == 0 else f"twist_offset_{s}"
        if nm not in names:
            continue
        base = float(prob.ys[i0] + drift * prob.t[i0] + scale * prob.bs[i0])
        if base + v[nm] < 0.0:
            v[nm] = -base
            flat.append(nm)
    return flat


def fit_characteristic(table: pd.DataFrame, model: str, *, params: lmfit.Parameters | None = None,
                       method: str = "least_squares", nan_policy: NanPolicy = "raise",
                       twist_source: TwistSource = "auto", lowpass: float | None = None,
                       global_stage: bool = True, name: str = "signal table",
                       pitch: float | None = None,
                       drift_tau: float | None = DEFAULT_TAU,
                       cache: dict[Any, Any] | None = None,
                       skew_se: tuple[float, float] | None = None) -> EstimatorOutput:
    """Fit a candidate model's torque law to the measured torque, twist and twist rate.

    Parameters
    ----------
    table : DataFrame
        Signal table: ``time`` (s), ``torque`` (N·m), ``speed_in``/``speed_out`` (rad/s) and/or
        ``angle_in``/``angle_out`` (rad).
    model : str
        A key of :data:`ident.models.MODELS`.
    params : lmfit.Parameters, optional
        Overrides (by name: ``k`` N·m/rad, ``c`` N·m·s/rad, ``backlash``/``freeplay`` rad,
        ``slip_torque`` N·m, ``k1`` N·m/rad², ``twist_offset`` rad, ``twist_drift`` rad/s,
        ``twist_scale``, ``pitch`` rad): their values become start values (or fixed values
        with ``vary=False``), and their bounds and expressions apply. ``pitch`` (the overrun
        clutch's tooth pitch: 0 sprag, ``inf`` no memory) is always fixed.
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
    pitch : float, optional
        Overrun clutch pitch, rad (e.g. from the driveline file); overrides
        ``params["pitch"]``. Unknown: ``inf`` and ``0`` are both fitted, the lower BIC kept.
    drift_tau : float or None
        Knot spacing of the twist-offset spline (:mod:`ident.drift`), s; default
        :data:`ident.drift.DEFAULT_TAU`. ``None`` models the drift as offset + line only.
        Used with a speed-integrated twist only (angles carry no integrated noise).
    cache : dict, optional
        Shared between the candidates of one record (:func:`ident.fit`): the reconstructed
        twist and the spline basis are built once. The table must not change in between.
    skew_se : (float, float), optional
        Standard errors of the speed channels' alignment against the torque (``speed_in``,
        ``speed_out``), s, from the skew estimate (:mod:`ident.inertia`). A residual skew
        shifts the twist against the torque and reads as damping; its uncertainty is
        propagated into the covariance (linearised, with the drift spline projected out).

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
    try:
        cand = candidate(model)
    except KeyError as e:
        raise IdentificationError(e.args[0]) from None
    rkey = ("record", id(table), twist_source, nan_policy, lowpass)
    rec = cache.get(rkey) if cache is not None else None
    if rec is None:
        rec = reconstruct_twist(table, source=twist_source, nan_policy=nan_policy,
                                lowpass=lowpass, name=name)
        if (drift_tau and rec.source == "speeds" and rec.scale_basis is not None
                and params is not None and "twist_scale" in params
                and params["twist_scale"].vary):
            rec = _orthogonal_scale_basis(rec, drift_tau)
        if cache is not None:
            cache[rkey] = rec
    skey = ("sigma",) + rkey[1:]
    sigma = cache.get(skey) if cache is not None else None
    if sigma is None:
        sigma = noise_scale(rec.torque)
        span = float(np.ptp(rec.torque))
        sigma = max(sigma, 1e-6 * span, 1e-12)
        _check_signals(rec, sigma, name)
        if cache is not None:
            cache[skey] = sigma
    pitches: list[float] = [math.inf]
    if cand.overrun:
        if pitch is not None:
            pitches = [float(pitch)]
        elif params is not None and "pitch" in params:
            pitches = [float(params["pitch"].value)]
        else:
            pitches = [math.inf, 0.0]
            if (cand.gap is not None and rec.source == "speeds"
                    and not (params is not None and "twist_offset" in params
                             and not params["twist_offset"].vary)):
                # with a speed-integrated twist and p = ∞ the free play is the offset's
                # twin (the fit is the overrun candidate's, shifted): only the sprag can
                # separate them, so only the sprag is fitted
                pitches = [0.0]
    # the skew sensitivities come from the measured speeds, before any warm start
    kkey = ("skew_columns", skew_se) + rkey[1:]
    skew = cache.get(kkey) if cache is not None else None
    if skew is None:
        skew = _skew_columns(rec, _subsample(rec.torque.size, FINAL_SAMPLES), skew_se)
        if cache is not None:
            cache[kkey] = skew
    outs = [_fit_one(rec, sigma, cand, params, method, global_stage, pp, drift_tau, cache,
                     skew) for pp in pitches]
    out = min(outs, key=lambda o: o.bic)
    if len(outs) > 1:
        out.extra["pitch_candidates"] = [
            {"pitch": o.params["pitch"].value, "bic": o.bic, "chisqr": o.chisqr,
             "success": o.success, "message": o.message} for o in outs]
    out.extra["times"]["total"] = _time.perf_counter() - t_start
    return out


@dataclasses.dataclass
class _Fit:
    """What the stages of one candidate's fit share (:func:`_fit_one`)."""

    rec: TwistRecord
    sigma: float
    cand: Candidate
    pitch: float
    p: lmfit.Parameters
    given: set[str]
    threshold: float
    extra: dict[str, Any]
    unident: dict[str, str] = dataclasses.field(default_factory=dict)
    times: dict[str, float] = dataclasses.field(default_factory=dict)
    slip: SlipSegmentation | None = None
    smooth: tuple[np.ndarray, np.ndarray] | None = None
    prior: dict[str, tuple[float, float]] = dataclasses.field(default_factory=dict)
    warm: np.ndarray | None = None

    @property
    def n_all(self) -> int:
        return int(self.rec.torque.size)

    def problem(self, n: int, smooth: bool = True) -> _Problem:
        """The residual on (at most) ``n`` evenly spaced samples, with the priors."""
        prob = _Problem(self.cand, self.rec, self.sigma, _subsample(self.n_all, n), self.slip,
                        self.pitch, self.smooth if smooth else None)
        prob.prior = self.prior
        return prob


def _fit_one(rec: TwistRecord, sigma: float, cand: Candidate, params: lmfit.Parameters | None,
             method: str, global_stage: bool, pitch: float,
             drift_tau: float | None = None, cache: dict[Any, Any] | None = None,
             skew: list[tuple[float, np.ndarray, np.ndarray]] | None = None
             ) -> EstimatorOutput:
    """One model with a given clutch pitch (see :func:`fit_characteristic`); ``skew``: the
    alignment sensitivities on the final samples (:func:`_skew_columns`). The stages:
    :func:`_setup`, :func:`_warm_spline`, :func:`_start_values`, :func:`_global_stage`,
    :func:`_anneal`, :func:`_polish` and :func:`_verdict`."""
    f = _setup(rec, sigma, cand, params, pitch, drift_tau)
    _warm_spline(f, drift_tau, cache)
    _start_values(f)
    t0 = _time.perf_counter()
    _global_stage(f, global_stage)
    f.times["global"] = _time.perf_counter() - t0
    t0 = _time.perf_counter()
    nfev = _anneal(f, method)
    f.times["anneal"] = _time.perf_counter() - t0
    t0 = _time.perf_counter()
    res, full, covar, var_names = _polish(f, method, drift_tau, cache, skew)
    f.times["polish"] = _time.perf_counter() - t0
    return _verdict(f, res, full, covar, var_names, nfev + int(res.nfev))


def _setup(rec: TwistRecord, sigma: float, cand: Candidate, params: lmfit.Parameters | None,
           pitch: float, drift_tau: float | None) -> _Fit:
    """The candidate's parameters with the caller's, the vary flags of the nuisance terms,
    the contact threshold and the structure checks."""
    p = default_parameters(cand.name, rec.n_segments, rec.source == "angles",
                           rec.scale_basis is not None)
    given = _merge(p, params)
    given.discard("pitch")
    if "pitch" in p:
        p["pitch"].set(value=pitch, vary=False)
    # with the drift spline the scale basis is left out unless the caller frees it: even
    # with its slow part projected out it follows the drive-side angle fluctuation, which
    # under a narrow-band load moves with the twist itself and trades off against k; what
    # a scale mismatch adds beyond a drift is that fluctuation times the error (0.2 % of
    # it for a 0.2 % ratio error), below the tolerances of k
    if drift_tau and rec.source == "speeds" and "twist_scale" not in given:
        p["twist_scale"].set(value=0.0, vary=False)
    vary_scale = p["twist_scale"].vary and rec.scale_basis is not None
    if not vary_scale:
        p["twist_scale"].set(value=p["twist_scale"].value if rec.scale_basis is not None
                             else 0.0, vary=False)
    threshold = max(5.0 * sigma, 0.02 * float(np.max(np.abs(rec.torque))))
    extra: dict[str, Any] = {"sigma_torque": sigma, "twist_source": rec.source,
                             "segments": rec.segments, "dropped": rec.dropped,
                             "threshold": threshold}
    f = _Fit(rec, sigma, cand, pitch, p, given, threshold, extra)
    # ---- identifiability of the structure
    f.unident.update(cand.check_structure(rec.torque, threshold, p, pitch))
    for pname in f.unident:
        p[pname].set(value=0.0, vary=False)
    return f


def _warm_spline(f: _Fit, drift_tau: float | None, cache: dict[Any, Any] | None) -> None:
    """Warm start of the drift spline: the hardening spring (a smooth law that contains the
    linear one) starts from the linear candidate's twist-offset spline. On a record with a
    strong wander its start stage would otherwise work on a twist whose level drifts by
    more than the curvature shows, and settle on the wrong branch (a large offset and a low
    k). The threshold laws do not: the linear spline absorbs part of their contact events.
    """
    rec = f.rec
    if not (drift_tau and rec.source == "speeds" and cache is not None and f.cand.hardening
            and ("linear_spline", drift_tau) in cache):
        return
    from ident.drift import evaluate_spline

    warm = np.asarray(cache[("linear_spline", drift_tau)])
    try:
        off, rate = evaluate_spline(rec.time, rec.segment, drift_tau, rec.segments, warm)
    except ValueError:
        return
    f.warm = warm
    f.rec = dataclasses.replace(rec, twist=rec.twist + off, twist_rate=rec.twist_rate + rate)
    f.extra["drift_warm_start"] = "the linear candidate's spline"


#: a torque plateau at the bottom of the record within this share of max|T| of zero is taken
#: for the open shaft's level (the transducer's zero offset) by the start stage
OPEN_LEVEL_SHARE = 0.05


def _open_level(torque: np.ndarray, sigma: float) -> float:
    """The torque an open (overrunning, free-play) shaft reads, N·m: the sharpest density
    peak in the lower half of the torque (:func:`ident.slip_segments.plateau_level` on the
    mirrored torque), when it lies within :data:`OPEN_LEVEL_SHARE` of max|T| of zero; else
    0. A transducer zero offset b puts that level at b instead of 0."""
    top = float(np.max(torque))
    level = top - plateau_level(top - torque, sigma)
    span = float(np.max(np.abs(torque)))
    return level if abs(level) <= OPEN_LEVEL_SHARE * span else 0.0


def _start_values(f: _Fit) -> None:
    """Start values from the data (:func:`ident.char_start.data_start`, or the slip
    detection), the caller's where given, the better of the two on the hard law."""
    t0 = _time.perf_counter()
    rec, p, cand, extra, unident = f.rec, f.p, f.cand, f.extra, f.unident
    vary_off = p["twist_offset"].vary
    vary_drift = p["twist_drift"].vary
    vary_scale = p["twist_scale"].vary
    gap_name = cand.gap
    off0 = _offsets(p, rec.n_segments)
    if cand.slip:
        slip, k_s, c_s, d_s, e_s, soff = detect_slip(
            rec, f.sigma, vary_drift=vary_drift, drift=p["twist_drift"].value,
            vary_scale=vary_scale)
        f.slip = slip
        start: dict[str, Any] = {"k": k_s, "c": c_s, "drift": d_s, "scale": e_s,
                                 "offsets": soff, "slip_torque": slip.level}
        for i in range(rec.n_segments):  # solved inside the residual (variable projection)
            p["twist_offset" if i == 0 else f"twist_offset_{i}"].vary = False
        extra.update(slip_events=slip.n_events, slip_share=float(slip.slipping.mean()),
                     slip_intervals=slip.events, slipping=slip.slipping,
                     slip_directions=sorted({int(slip.sign[a]) for a in slip.onsets
                                             if slip.sign[a] != 0}))
        if slip.n_events == 0:
            unident["slip_torque"] = (
                "unidentifiable: the torque never sits on a plateau while the twist runs on, "
                f"so the clutch never slips; the slip torque exceeds max|T| = "
                f"{float(np.max(np.abs(rec.torque))):.4g} N·m")
            p["slip_torque"].set(value=max(np.max(np.abs(rec.torque)) * 10.0, 1.0),
                                 min=0.0, vary=False)
    else:
        sidx = _subsample(f.n_all, 200_000)
        srec = rec if sidx is None else _sub_record(rec, sidx)
        zero = _open_level(rec.torque, f.sigma) if (
            cand.opens and "torque_offset" in p and p["torque_offset"].vary
            and "torque_offset" not in f.given) else 0.0
        if zero:
            # the start stage finds the open shaft by T > threshold: measured against the
            # transducer's zero, not against 0 (a zero offset above the threshold would
            # leave the clutch engaged throughout, and the fit in the wrong basin)
            srec = dataclasses.replace(srec, torque=srec.torque - zero)
            p["torque_offset"].value = zero
            extra["open_level"] = zero
        start = data_start(cand, srec, f.threshold, off0, vary_off, p["twist_drift"].value,
                           vary_drift, gap_known=None if gap_name is None or p[gap_name].vary
                           else p[gap_name].value, vary_scale=vary_scale, pitch=f.pitch)
    extra["start"] = {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                      for k, v in start.items()}

    def set_start(pname: str, value: float) -> None:
        q = p[pname]
        if q.vary and pname not in f.given and q.expr is None and np.isfinite(value):
            lo = q.min if np.isfinite(q.min) else -np.inf
            hi = q.max if np.isfinite(q.max) else np.inf
            q.value = float(np.clip(value, lo, hi))

    set_start("k", float(start["k"]))
    set_start("c", max(float(start["c"]), 0.0))
    set_start("twist_drift", float(start["drift"]))
    set_start("twist_scale", float(start.get("scale", 0.0)))
    if not cand.slip:
        offs = np.asarray(start["offsets"])
        set_start("twist_offset", float(offs[0]))
        for i in range(1, rec.n_segments):
            set_start(f"twist_offset_{i}", float(offs[i]))
    if gap_name and gap_name not in unident:
        set_start(gap_name, float(start["gap"]))
    if cand.hardening:
        set_start("k1", float(start.get("k1", 0.0)))
    if cand.slip and "slip_torque" not in unident:
        set_start("slip_torque", float(start["slip_torque"]))
    if f.given & {n for n in p if p[n].vary}:
        # multi-start: the caller's start values against the data's, on the hard law
        probe = f.problem(ANNEAL_SAMPLES, smooth=False)
        probe.prior = {}
        data_p = p.copy()
        for pname in f.given:
            if p[pname].vary:
                data_p[pname].value = _data_value(pname, start, p[pname])
        cu, cd = (float(np.sum(probe.residual(q) ** 2)) for q in (p, data_p))
        extra["start_cost"] = {"given": cu, "data": cd}
        if np.isfinite(cd) and (cd < cu or not np.isfinite(cu)):
            f.p = data_p
    f.times["start"] = _time.perf_counter() - t0
    f.prior = {"twist_scale": (0.0, SCALE_PRIOR)} if f.p["twist_scale"].vary else {}
    f.smooth = _smoothed(rec) if cand.overrun and np.isfinite(f.pitch) else None
    extra["priors"] = f.prior


def _twist_scale(f: _Fit, idx: np.ndarray) -> float:
    """The detrended twist's SD on the samples ``idx``, rad (the grid's and the annealing's
    scale)."""
    tt = f.rec.time[idx]
    y = f.rec.twist[idx]
    return max(float(np.std(y - np.polyval(np.polyfit(tt, y, 1), tt))), 1e-9)


def _global_stage(f: _Fit, global_stage: bool) -> None:
    """The global stage on the thresholds (:func:`ident.char_start.grid_thresholds`)."""
    p, cand, rec = f.p, f.cand, f.rec
    gap_name = cand.gap
    gidx = _subsample(f.n_all, GRID_SAMPLES)
    idx = np.arange(f.n_all) if gidx is None else gidx
    yscale = _twist_scale(f, idx)
    grid_gap = bool(gap_name and p[gap_name].vary and p[gap_name].expr is None)
    grid_off = bool(cand.opens and p["twist_offset"].vary and p["twist_offset"].expr is None)
    if not (global_stage and (grid_gap or grid_off)):
        return
    best = grid_thresholds(cand, rec, idx, p[gap_name].value if gap_name else 0.0,
                           grid_gap, p["twist_offset"].value, grid_off,
                           _offsets(p, rec.n_segments), p["twist_drift"].value,
                           0.2 * yscale, p["twist_scale"].value, f.pitch,
                           None if f.smooth is None else f.smooth[0])
    f.extra["grid"] = best
    if grid_gap and gap_name:
        p[gap_name].value = best["gap"]
    if grid_off:
        p["twist_offset"].value = best["offset"]
    for pname in ("k", "c"):
        if p[pname].vary and p[pname].expr is None and best[pname] > 0:
            p[pname].value = float(np.clip(best[pname], p[pname].min, p[pname].max))


def _anneal(f: _Fit, method: str) -> int:
    """Annealing on the subsample (the laws that open): smoothed laws of decreasing width;
    returns the function evaluations."""
    nfev = 0
    schedule: list[float] = []
    if f.cand.opens:
        sub = f.problem(ANNEAL_SAMPLES)
        gidx = _subsample(f.n_all, GRID_SAMPLES)
        yscale = _twist_scale(f, np.arange(f.n_all) if gidx is None else gidx)
        gap_name = f.cand.gap
        gscale = max(f.p[gap_name].value, 0.1 * yscale) if gap_name else 0.1 * yscale
        for frac in ANNEAL:
            sub.eps = frac * gscale
            schedule.append(sub.eps)
            r = _minimize(sub, f.p, method, 200)
            nfev += r.nfev
            f.p = r.params
    f.extra["schedule"] = schedule
    return nfev


def _polish(f: _Fit, method: str, drift_tau: float | None, cache: dict[Any, Any] | None,
            skew: list[tuple[float, np.ndarray, np.ndarray]] | None
            ) -> tuple[Any, _Problem, np.ndarray | None, list[str]]:
    """The hard law: lmfit on a subsample, Gauss-Newton on the final samples (with the
    drift spline's rounds); returns lmfit's result, the final problem, the covariance and
    the varied names. ``f.p`` holds the solution."""
    psub = f.problem(POLISH_SAMPLES)
    res = _minimize(psub, f.p, method, 400)
    f.extra["nfev_polish"] = int(res.nfev)
    full = f.problem(FINAL_SAMPLES)
    var_names = [n for n in res.params if res.params[n].vary and res.params[n].expr is None]
    drift = bool(drift_tau and f.rec.source == "speeds")
    p, covar, gn = _gauss_newton(full, res.params, var_names, n_iter=2 if drift else 3,
                                 covariance=not drift)
    if drift:
        assert drift_tau is not None
        p, covar, gn = _drift_rounds(full, p, var_names, drift_tau, gn, f.extra, cache,
                                     f.rec.segments, f.warm, skew)
    p.update_constraints()
    f.extra.update(gn)
    f.p = p
    return res, full, covar, var_names


def _verdict(f: _Fit, res: Any, full: _Problem, covar: np.ndarray | None,
             var_names: list[str], nfev: int) -> EstimatorOutput:
    """Diagnostics and the verdict: the trace, the convergence and sanity checks, the
    clutch and slip statistics, the identifiability after the fit."""
    p, cand, extra, unident, slip, sigma = f.p, f.cand, f.extra, f.unident, f.slip, f.sigma
    span = float(np.ptp(f.rec.torque))
    gap_name = cand.gap
    # selection compares the least-squares fits (the errors-in-variables values do not
    # minimise the residual, by design); predicted first, so that the law's buffers
    # (memory) end at the solution
    ls = (None if full.ls_values is None else
          full.predict(full.ls_values) + full.ls_values.get("torque_offset", 0.0))
    law = full.predict(p).copy()
    pred = law + float(p["torque_offset"].value) if "torque_offset" in p else law
    resid = (full.tq - (pred if ls is None else ls)) / sigma
    ty, tyd = full.law_twist(p.valuesdict())
    extra["best_fit"] = {"time": full.t.copy(), "torque": full.tq.copy(), "model": pred.copy(),
                         "twist": np.asarray(ty, dtype=float).copy(),
                         "twist_rate": np.asarray(tyd, dtype=float).copy()}
    messages = []
    success = bool(res.success)
    if not success:
        messages.append(f"the optimiser did not converge: {res.message}")
    if covar is None and success and var_names:
        messages.append("no covariance (a parameter at a bound or not determined by the data)")
    if p["k"].vary and p["k"].value <= 0:
        success = False
        messages.append("k is not positive: the torque does not follow the twist")
    if cand.slip and slip is not None and slip.n_events:
        v = p.valuesdict()
        offs = full.slip_offsets(v)
        extra["segment_offsets"] = offs.tolist()
        p["twist_offset"].set(value=float(offs[0]), vary=False)
        _breakaway(p, full, slip, sigma, extra)
    elif cand.slip:
        p["breakaway_torque"].set(expr="slip_torque")
    if cand.opens:
        engaged = np.abs(law) > 1e-9 * max(span, 1.0)
        extra["disengaged_share"] = float(np.mean(~engaged))
        extra["engaged"] = engaged
        extra["engaged_time"] = full.t.copy()  # the sample times of the mask, s
        if cand.overrun and engaged.all() and "torque_offset" in p and \
                p["torque_offset"].vary:
            # a sprag's memory that only ratchets (never an open shaft) takes up one-sided
            # twist jumps, e.g. a slip clutch's, at no cost in parameters: slip-02's sensor
            # chain, draw 10, chose such an "overrun" with k −15 % and a torque offset of
            # −440 ± 4.6e8 N·m
            unident["torque_offset"] = (
                "unidentifiable: the overrun clutch never opened in this record (the law's "
                "torque never vanished), so the open shaft's level (the torque offset) is "
                "not determined and the clutch is not shown; the linear model describes a "
                "record without an overrun")
    if cand.overrun and full.memory:
        mem = full.mem
        resets = int(np.count_nonzero(np.abs(np.diff(mem)) > 0.0))
        moved = float(np.ptp(mem))
        extra.update(pitch=f.pitch, memory_moves=resets, memory_travel=moved)
        unident.update(cand.check_memory(p, var_names, f.pitch, moved,
                                         max(5.0 * sigma / max(p["k"].value, 1e-300), 1e-4)))
    if gap_name is not None and not cand.two_sided and gap_name in unident:
        # the engagement twist is what the record determines (twist_offset − free play)
        extra["engagement_twist"] = float(p[gap_name].value) - float(p["twist_offset"].value)
    for pname, why in unident.items():
        success = False
        messages.insert(0, why)
        p[pname].set(value=np.nan, vary=False)
        p[pname].stderr = None
    extra["unidentifiable"] = dict(unident)
    if len(resid) > 2:
        rr = resid - resid.mean()
        extra["residual_lag1"] = float(rr[1:] @ rr[:-1] / max(rr @ rr, 1e-300))
    extra["times"] = f.times
    return EstimatorOutput(
        model=cand.name, estimator="characteristic", params=p, residual=resid,
        measured={"torque": full.tq.copy()}, predicted={"torque": pred},
        n_data=int(resid.size), n_free=len(var_names) + (
            int(slip.segment.max()) + 1 if cand.slip and slip is not None else 0),
        success=success, message="; ".join(messages) if messages else str(res.message),
        nfev=int(nfev), covar=covar, var_names=var_names, extra=extra)


#: Gauss-Newton rounds of the twist-offset spline and the law parameters (each round ends
#: early once the cost or the correction stops moving). Four were too few where the spline
#: takes a large wander (tens of mrad): on three-as-two-01's truth with its sensor chain
#: drawn again (`python -m tests.ident_corpus.redraw three-as-two-01`), 4 of 21 draws had
#: k 19-35 % low with 3-5 % standard errors; with 8, k is −0.16 % on average, SD 0.58 %
#: (2026-12-24). With 20, slip-02's linear candidate absorbs the slips into the spline and
#: wins the selection, so the cap stays at 8.
DRIFT_ROUNDS = 8
#: the rounds also end once no law parameter moved by more than this share in the last one
DRIFT_PARAM_TOL = 1e-4
#: debias the law parameters for the speed-integrated twist's error (:mod:`ident.eiv`)
EIV_CORRECTION = True
#: Newton steps of the corrected score
EIV_STEPS = 3
#: a corrected step smaller than this share of every parameter ends the steps
EIV_SMALL = 1e-3
#: largest relative change of a law parameter the correction may make (beyond it the
#: residual is model error, not twist error, and the least-squares values are kept)
EIV_MAX_CHANGE = 0.2


def _gains(prob: _Problem, v: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """∂T̂/∂y and ∂T̂/∂ẏ at every sample, the clutch's engagement memory held (forward
    differences of the prediction with the twist the memory tracks left as it is; the
    stuck law's k and c for the slip model, whose segment offsets absorb a uniform shift).
    How the memory itself moves with the twist is :func:`_memory_anchor`'s."""
    if prob.cand.slip:
        assert prob.slip is not None
        stuck = prob.stuck.astype(float)
        return v["k"] * stuck, v["c"] * stuck
    base = prob.predict(v).copy()
    hy = 1e-7 * max(float(np.std(prob.y0)), 1e-6)
    hd = 1e-7 * max(float(np.std(prob.yd)), 1e-6)
    y0, ys, yd = prob.y0, prob.ys, prob.yd
    try:
        prob.y0 = y0 + hy
        gy = (prob.predict(v) - base) / hy
        prob.y0 = y0
        prob.yd = yd + hd
        gd = (prob.predict(v) - base) / hd
    finally:
        prob.y0, prob.ys, prob.yd = y0, ys, yd
    prob.predict(v)  # leave the buffers (memory) at the unperturbed solution
    return gy, gd


def _memory_anchor(prob: _Problem) -> np.ndarray | None:
    """For a sprag (pitch 0), the sample whose twist the engagement angle last took at
    every sample (−1 before the first engagement move of a segment); ``None`` for the other
    laws. A sprag re-engages where the overrunning stopped (``off = y`` there), so a twist
    correction ``s(t)`` reaches the law as ``s(t) − s(t_anchor)``, not as ``s(t)``: a
    correction that is uniform since the last overrun does nothing. Read off
    :attr:`_Problem.mem` after :meth:`_Problem.predict`."""
    if not (prob.memory and prob.pitch == 0.0):
        return None
    mem, seg = prob.mem, prob.seg
    i = np.arange(mem.size)
    start = np.r_[True, seg[1:] != seg[:-1]]
    prev = np.r_[0.0, mem[:-1]]
    prev[start] = 0.0  # the memory restarts at 0 in every segment
    last = np.maximum.accumulate(np.where(mem != prev, i, -1))
    first = np.maximum.accumulate(np.where(start, i, 0))
    return np.where(last >= first, last, -1)


#: the slip model's drift spline solved with its stuck-segment offsets profiled out
#: (:func:`_free_columns`); ``False`` holds them while the spline moves (a diagnostic)
SLIP_PROFILED_SPLINE = True


def _free_columns(prob: _Problem, v: dict[str, float]) -> sp.csr_matrix | None:
    """The columns of the nuisance offsets the slip model re-solves for any twist, for the
    drift spline's steps and projections (``free`` of :func:`ident.drift.solve_correction`);
    ``None`` for the other models.

    The prediction re-solves each stuck segment's twist offset for the current twist
    (:func:`ident.slip_segments.segment_offsets`), so a spline move reaches a stuck sample
    less its segment's mean. With the offsets held instead, the spline and the offsets
    take turns, and a long stuck segment's level settles only after many rounds: on
    slip-02's redraws a ramp of ±2 mrad across an onset was left, and the slip fit's
    residual came out above the linear shaft's. Column j: ``k/σ`` on the stuck samples
    of segment j (the offset's own column), 0 elsewhere.
    """
    if not (prob.cand.slip and SLIP_PROFILED_SPLINE) or prob.slip is None:
        return None
    stuck = np.flatnonzero(prob.stuck)
    if not stuck.size:
        return None
    return sp.csr_matrix((np.full(stuck.size, float(v["k"]) / prob.sigma),
                          (stuck, prob.sseg[stuck])),
                         shape=(prob.tq.size, prob.n_sseg))


def _spline_design(prob: _Problem, spl: Any, v: dict[str, float]
                   ) -> tuple[sp.csr_matrix, tuple[np.ndarray, np.ndarray]]:
    """The drift spline's columns of the weighted residual's Jacobian (with the sign of
    the prediction) and the gains ``(∂T̂/∂y, ∂T̂/∂ẏ)`` they were made from; a sprag's
    memory moves with the spline (:func:`_memory_anchor`)."""
    gy, gd = _gains(prob, v)
    design = spl.design(gy / prob.sigma, gd / prob.sigma)
    anchor = _memory_anchor(prob)
    if anchor is not None and np.any(anchor >= 0):
        held = anchor >= 0
        moved = spl.basis[np.where(held, anchor, 0)]
        design = (design - sp.diags(np.where(held, gy, 0.0) / prob.sigma) @ moved).tocsr()
    return design, (gy, gd)


def _drift_rounds(full: _Problem, p: lmfit.Parameters, var_names: list[str], tau: float,
                  gn: dict[str, Any], extra: dict[str, Any],
                  cache: dict[Any, Any] | None = None,
                  spans: list[tuple[float, float]] | None = None,
                  warm: np.ndarray | None = None,
                  skew: list[tuple[float, np.ndarray, np.ndarray]] | None = None
                  ) -> tuple[lmfit.Parameters, np.ndarray | None, dict[str, Any]]:
    """Alternate the twist-offset spline (:mod:`ident.drift`) and Gauss-Newton steps of the
    law parameters; the covariance at the end has the spline's column space projected out
    of the parameter Jacobian (the joint fit's covariance), and the alignment uncertainty
    of the speed channels added (``skew``: :func:`_skew_columns`)."""
    from ident.drift import DriftSpline, project_out, solve_correction

    key = ("spline", full.t.size, float(full.t[0]), float(full.t[-1]), tau)
    spl = cache.get(key) if cache is not None else None
    if spl is None:
        spl = DriftSpline(full.t, full.seg, tau, spans)
        if cache is not None:
            cache[key] = spl
    if spl.n_coef == 0:
        if EIV_CORRECTION:
            p = _eiv_correction(full, p, var_names, lambda j: j, extra)
        p, covar, gn = _gauss_newton(full, p, var_names, n_iter=0)
        p = _relevel(full, p, var_names, extra)
        extra["drift_spline"] = {"tau_s": tau, "coefficients": 0}
        return p, None, gn
    # a warm start (the linear candidate's spline, already in the twist) is part of it
    coef = np.zeros(spl.n_coef) if warm is None or warm.size != spl.n_coef else warm.copy()
    covar = None
    ystd = max(float(np.std(full.y0)), 1e-12)
    rounds = 0
    n = full.tq.size

    def cost(v: dict[str, float]) -> float:
        r = full.residual(v)
        return float(r @ r)

    best = cost(p.valuesdict())
    y0, ys, yd = full.y0, full.ys, full.yd
    for rounds in range(1, DRIFT_ROUNDS + 1):  # noqa: B007  (reported after the loop)
        v = p.valuesdict()
        r = full.residual(v)[:n]
        design, _ = _spline_design(full, spl, v)
        a = solve_correction(design, r, spl.penalty, free=_free_columns(full, v))
        # a step of the spline is kept only if it lowers the cost (halving it up to three
        # times): the linearisation is poor where a contact or a clutch memory switches
        accepted = False
        for lam in (1.0, 0.5, 0.25, 0.125):
            dy = spl.basis @ (lam * a)
            full.y0, full.ys = y0 + dy, ys + dy
            full.yd = yd + spl.rate_basis @ (lam * a)
            q, _, _ = _gauss_newton(full, p, var_names, n_iter=2, covariance=False)
            c = cost(q.valuesdict())
            if c < best:
                accepted = True
                break
        if not accepted:
            full.y0, full.ys, full.yd = y0, ys, yd
            break
        moved = max((abs(q[nm].value - p[nm].value) / max(abs(p[nm].value), 1e-300)
                     for nm in var_names if not nm.startswith("twist_")), default=0.0)
        p, coef = q, coef + lam * a
        y0, ys, yd = full.y0, full.ys, full.yd
        small = (best - c) < 1e-6 * best or \
            float(np.sqrt(np.mean(dy ** 2))) < 1e-3 * ystd or moved < DRIFT_PARAM_TOL
        best = c
        if small:
            break
    if cache is not None and full.cand.plain:
        cache[("linear_spline", tau)] = coef.copy()
    if EIV_CORRECTION:
        design, _ = _spline_design(full, spl, p.valuesdict())
        proj = functools.partial(project_out, free=_free_columns(full, p.valuesdict()))
        p = _eiv_correction(
            full, p, var_names,
            lambda j, d=design, f=proj: _project_rows(j, d, spl.penalty, f), extra)
    # the covariance at the solution, with the spline's columns projected out
    design, gains = _spline_design(full, spl, p.valuesdict())
    proj = functools.partial(project_out, free=_free_columns(full, p.valuesdict()))
    p, covar, gn = _gauss_newton(
        full, p, var_names, n_iter=0 if EIV_CORRECTION else 1,
        project=lambda j, d=design, f=proj: _project_rows(j, d, spl.penalty, f),
        keep_jacobian=bool(skew))
    jac = gn.pop("jacobian", None)
    if skew and covar is not None and jac is not None:
        covar = _add_skew_uncertainty(p, var_names, covar, jac[:n], gains, full.sigma, skew,
                                      lambda r, d=design, f=proj: f(r, d, spl.penalty),
                                      extra)
    # the spline's constant and linear parts are the offsets' and the drift's: those are
    # no longer separately determined (their values only place the spline)
    p = _relevel(full, p, var_names, extra)
    for name in p:
        if name.startswith("twist_offset") or name == "twist_drift":
            p[name].stderr = None
    corr = spl.basis @ coef
    extra["drift_spline"] = {"tau_s": tau, "coefficients": int(spl.n_coef), "rounds": rounds,
                             "rms_rad": float(np.sqrt(np.mean(corr ** 2))),
                             "peak_rad": float(np.max(np.abs(corr)))}
    extra["twist_correction"] = corr
    return p, covar, gn


def _eiv_correction(full: _Problem, p: lmfit.Parameters, names: list[str],
                    project: Any, extra: dict[str, Any]) -> lmfit.Parameters:
    """The law parameters from the corrected score (:mod:`ident.eiv`): least squares on a
    speed-integrated twist with its error SD estimated from the residual, debiased for the
    twist error; ``project`` removes the drift spline's columns from a Jacobian."""
    n = full.tq.size
    # the nuisance terms (offsets, drift, scale) are the spline's twins: only the law's
    # parameters take the corrected step
    law = [nm for nm in names if not nm.startswith("twist_")]
    if not law or n < 10 or full.cand.hardening:
        # the hardening spring's k and k1 trade off against the twist error's curvature
        # term: on the corpus the correction moved them away from the truth, so the
        # hardening fit stays least squares
        return p
    names = law
    alt = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    y0 = full.y0
    start = {nm: float(p[nm].value) for nm in names}
    full.ls_values = p.valuesdict()
    p_ls = p
    se, steps = 0.0, 0
    r_ls = full.residual(full.ls_values)[:n]
    g_ls, _ = _gains(full, full.ls_values)
    noise = torque_noise_variance(r_ls, full.seg)
    for _ in range(EIV_STEPS):
        v = p.valuesdict()
        gy, _ = _gains(full, v)
        s2e = twist_error_variance(r_ls, g_ls / full.sigma, gy / full.sigma, noise)
        if not s2e > 0:
            break
        se = math.sqrt(s2e)

        def score(d: float, v: dict[str, float] = v, p: lmfit.Parameters = p
                  ) -> tuple[np.ndarray, np.ndarray]:
            full.y0 = y0 + d * alt
            try:
                r0 = full.residual(v)
                jac = np.asarray(project(_jacobian(full, v, names, p, r0)))
                return jac.T @ r0, jac.T @ jac
            finally:
                full.y0 = y0

        step = corrected_step(score, se)
        if step is None:
            break
        q = p.copy()
        for j, nm in enumerate(names):
            q[nm].value = float(np.clip(v[nm] + step[j], q[nm].min, q[nm].max))
        p, steps = q, steps + 1
        if all(abs(step[j]) <= EIV_SMALL * max(abs(v[nm]), 1e-300)
               for j, nm in enumerate(names)):
            break  # the steps shrink by the correction's share: this one was the last
    change = {nm: (float(p[nm].value) - x0) / x0 if x0 else 0.0 for nm, x0 in start.items()}
    applied = bool(steps) and max(abs(x) for x in change.values()) <= EIV_MAX_CHANGE
    if not applied:
        p = p_ls
    full.predict(p.valuesdict())  # the buffers (memory) at the solution
    extra["errors_in_variables"] = {"twist_error_sd_rad": se, "steps": steps,
                                    "applied": applied, "relative_change": change}
    return p


def _relevel(full: _Problem, p: lmfit.Parameters, names: list[str],
             extra: dict[str, Any]) -> lmfit.Parameters:
    """The twist offsets and drift at their least-squares values for the corrected law.

    The errors-in-variables step is taken with the nuisance's columns projected out, i.e.
    with the nuisance following the law at its least-squares values; left where they were,
    a k moved by 4 % (slip-02's sensor chain, draw 1) misplaced the level of the prediction
    by 4 % of the mean torque (fit 36 % against 81 %: the fit was reported as failed). Done
    after the covariance, which stays the one at the least-squares nuisance; the slip
    model solves its offsets inside the residual.
    """
    nuisance = [nm for nm in names if nm.startswith("twist_")]
    eiv = extra.get("errors_in_variables") or {}
    if not (nuisance and eiv.get("applied") and eiv.get("steps")) or full.cand.slip:
        return p
    q, _, _ = _gauss_newton(full, p, nuisance, n_iter=2, covariance=False)  # keeps stderr
    full.predict(q.valuesdict())
    return q


def _skew_columns(rec: TwistRecord, idx: np.ndarray | None,
                  skew_se: tuple[float, float] | None
                  ) -> list[tuple[float, np.ndarray, np.ndarray]] | None:
    """``(SE s, ∂y/∂d rad/s, ∂ẏ/∂d rad/s²)`` of each speed channel's alignment d, on the
    samples ``idx``: shifting ω_in by d moves the twist by ω_in − ω̄_in and its rate by
    ω̇_in (ω_out: the opposite signs); the constant parts go to the offsets and the spline.
    ``None`` without speeds, without a skew estimate or without finite errors."""
    if (skew_se is None or rec.source != "speeds" or rec.scale_rate is None
            or not any(np.isfinite(v) and v > 0 for v in skew_se)):
        return None
    sl = slice(None) if idx is None else idx
    seg = rec.segment
    cnt = np.maximum(np.bincount(seg), 1)
    w_in = rec.scale_rate  # ω_in − ω̄_in per segment
    yd = rec.twist_rate - (np.bincount(seg, rec.twist_rate) / cnt)[seg]
    w_out = w_in - yd  # ω_out − ω̄_out
    out = []
    for se, w, sign in ((skew_se[0], w_in, 1.0), (skew_se[1], w_out, -1.0)):
        if not (np.isfinite(se) and se > 0):
            continue
        wd = np.gradient(w, rec.time)
        out.append((float(se), np.ascontiguousarray(sign * w[sl]),
                    np.ascontiguousarray(sign * wd[sl])))
    return out or None


def _add_skew_uncertainty(p: lmfit.Parameters, names: list[str], covar: np.ndarray,
                          jac: np.ndarray, gains: tuple[np.ndarray, np.ndarray],
                          sigma: float, skew: list[tuple[float, np.ndarray, np.ndarray]],
                          project: Any, extra: dict[str, Any]) -> np.ndarray:
    """The covariance plus the speed channels' alignment uncertainty, linearised:
    ``S·diag(se²)·Sᵀ`` with ``S = −(JᵀJ)⁻¹JᵀR`` the parameters' sensitivity to each skew
    (``R`` the residual's derivative, ``−(∂T̂/∂y·∂y/∂d + ∂T̂/∂ẏ·∂ẏ/∂d)/σ``, with the spline
    projected out like ``J``). The stderr of the parameters is updated."""
    gy, gd = gains
    rcols = np.column_stack([-(gy * dy + gd * dyd) / sigma for _, dy, dyd in skew])
    rcols = np.asarray(project(rcols))
    sens, *_ = np.linalg.lstsq(jac, rcols, rcond=None)
    var = np.array([se for se, _, _ in skew]) ** 2
    add = (sens * var) @ sens.T
    out = covar + add
    contrib = {}
    for j, nm in enumerate(names):
        if p[nm].stderr is not None and np.isfinite(out[j, j]) and out[j, j] > 0:
            p[nm].stderr = float(np.sqrt(out[j, j]))
            contrib[nm] = float(np.sqrt(max(add[j, j], 0.0)))
    extra["skew_uncertainty"] = contrib
    return out


def _project_rows(jac: np.ndarray, design: Any, penalty: Any, project_out: Any) -> np.ndarray:
    """Project the data rows of a Jacobian (prior pseudo-rows pass unchanged)."""
    n = design.shape[0]
    out = np.array(jac, order="F", copy=True)
    out[:n] = project_out(jac[:n], design, penalty)
    return out


def _orthogonal_scale_basis(rec: TwistRecord, tau: float) -> TwistRecord:
    """The record with the spline space projected out of the speed-scale basis.

    The basis ``∫(ω_in − ω̄_in)dt`` carries the integrated drive-speed noise, a random walk
    whose slow part the drift spline models as well; the two would trade off (and an
    alternating fit would crawl). Its least-squares spline part is removed from the basis
    (and the derivative from its rate), so that ``twist_scale`` keeps only what a scale
    mismatch adds above the spline's band: ``ε·`` the drive-side angle fluctuation.
    """
    import scipy.sparse as sps
    import scipy.sparse.linalg as spla

    from ident.drift import DriftSpline

    assert rec.scale_basis is not None and rec.scale_rate is not None
    spl = DriftSpline(rec.time, rec.segment, tau)
    if spl.n_coef == 0:
        return rec
    bb = spl.basis
    lhs = (bb.T @ bb).tocsc()
    lhs = lhs + 1e-9 * float(lhs.diagonal().mean()) * sps.identity(spl.n_coef, format="csc")
    a = np.asarray(spla.spsolve(lhs, bb.T @ rec.scale_basis), dtype=float)
    return dataclasses.replace(rec, scale_basis=rec.scale_basis - bb @ a,
                               scale_rate=rec.scale_rate - spl.rate_basis @ a)


def _smoothed(rec: TwistRecord) -> tuple[np.ndarray, np.ndarray]:
    """Twist and scale basis smoothed for the engagement memory (Savitzky-Golay, order 2,
    ~7 ms window, per segment).

    The memory follows the *lowest* twist of every overrun; on a noisy twist (recorded
    angles) the running minimum picks the most negative noise sample and places every
    re-engagement too early, biasing the free play by ~1 noise SD. A quadratic local fit is
    exact at a parabolic minimum, so it removes the noise without shifting the minimum;
    the smoothing is linear, so offset, drift and scale terms pass through unchanged.
    """
    win = max(5, 2 * round(0.007 * rec.rate) + 1)
    ys = rec.twist.copy()
    bs = np.zeros_like(ys) if rec.scale_basis is None else rec.scale_basis.copy()
    for s in range(rec.n_segments):
        m = np.flatnonzero(rec.segment == s)
        if m.size > win:
            ys[m] = savgol_filter(rec.twist[m], win, 2)
            if rec.scale_basis is not None:
                bs[m] = savgol_filter(rec.scale_basis[m], win, 2)
    return ys, bs


def _sub_record(rec: TwistRecord, idx: np.ndarray) -> TwistRecord:
    """The record on a subsample (for the start regression of long records)."""
    return TwistRecord(
        time=rec.time[idx], torque=rec.torque[idx], twist=rec.twist[idx],
        twist_rate=rec.twist_rate[idx], segment=rec.segment[idx], source=rec.source,
        rate=rec.rate, segments=rec.segments, dropped=rec.dropped,
        scale_basis=None if rec.scale_basis is None else rec.scale_basis[idx],
        scale_rate=None if rec.scale_rate is None else rec.scale_rate[idx])


def _breakaway(p: lmfit.Parameters, full: _Problem, slip: SlipSegmentation, sigma: float,
               extra: dict[str, Any]) -> None:
    """Breakaway torque from the stuck torque at the slip onsets: a value (with its standard
    error) when it lies significantly above the plateau, else tied to ``slip_torque``."""
    q = p["breakaway_torque"]
    onsets: Any = slip.onsets
    if full.idx is not None:  # the final stage runs on a subsample: its sample indices
        onsets = np.unique(np.clip(np.searchsorted(full.idx, onsets), 0, full.idx.size - 1))
    peaks = breakaway_peaks(full.stuck_torque(p), onsets)
    ts = float(p["slip_torque"].value)
    extra["breakaway_peaks"] = peaks.tolist()
    if q.expr is None and not q.vary and q.value != 1.0:
        return  # given (fixed) by the caller
    if peaks.size == 0:
        q.set(expr="slip_torque")
        return
    tb = float(np.mean(peaks))
    se = float(np.std(peaks, ddof=1) / np.sqrt(peaks.size)) if peaks.size > 1 else sigma
    se = max(se, sigma / np.sqrt(peaks.size))
    if tb - ts > max(3.0 * se, 3.0 * sigma):
        q.set(value=tb, vary=False, min=ts)
        q.stderr = se
    else:
        q.set(expr="slip_torque")
