"""The identification result: a declared object with ``to_dict()`` and a readable report."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from ident.estimator import EstimatorOutput
from ident.models import candidate, unit_of

if TYPE_CHECKING:
    import pandas as pd

Z95 = 1.959963984540054


@dataclass
class ParameterEstimate:
    """One fitted parameter (SI units, referred to the reference shaft).

    ``ci95`` is value ± 1.96·stderr (the linearised 95 % interval); ``None`` when the
    parameter was fixed or its standard error could not be estimated.
    """

    name: str
    value: float
    stderr: float | None
    ci95: tuple[float, float] | None
    unit: str
    vary: bool

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {"value": self.value, "stderr": self.stderr,
                "ci95": list(self.ci95) if self.ci95 else None, "unit": self.unit,
                "vary": self.vary}


def parameter_estimates(out: EstimatorOutput) -> dict[str, ParameterEstimate]:
    """Estimates with 95 % intervals from an estimator's lmfit parameters."""
    res = {}
    for name, p in out.params.items():
        se = (None if not p.vary or p.stderr is None or not np.isfinite(p.stderr)
              else float(p.stderr))
        ci = (float(p.value) - Z95 * se, float(p.value) + Z95 * se) if se is not None else None
        res[name] = ParameterEstimate(name, float(p.value), se, ci, unit_of(name),
                                      bool(p.vary))
    return res


def fit_percent(y: np.ndarray, yhat: np.ndarray) -> float:
    """NRMSE fit 100·(1 − ‖y − ŷ‖/‖y − ȳ‖), percent (NaN samples ignored)."""
    ok = np.isfinite(y) & np.isfinite(yhat)
    y, yhat = y[ok], yhat[ok]
    den = float(np.linalg.norm(y - y.mean()))
    return float(100.0 * (1.0 - np.linalg.norm(y - yhat) / den)) if den > 0 else float("nan")


def autocorrelation(r: np.ndarray, lags: int = 20) -> np.ndarray:
    """Sample autocorrelation of a residual at lags 1..``lags``."""
    r = np.asarray(r, dtype=float)
    r = r[np.isfinite(r)] - np.nanmean(r)
    den = float(np.dot(r, r))
    if den == 0 or r.size <= lags:
        return np.full(lags, np.nan)
    return np.array([float(np.dot(r[:-k], r[k:]) / den) for k in range(1, lags + 1)])


@dataclass
class EventStats:
    """Share of time and number of events of a state (disengaged, slipping)."""

    share: float
    events: int

    def to_dict(self) -> dict[str, float | int]:
        """JSON-ready form."""
        return {"share": self.share, "events": self.events}

    @classmethod
    def from_mask(cls, mask: np.ndarray) -> EventStats:
        """Statistics of a boolean state mask (events = entries into the state)."""
        m = np.asarray(mask, dtype=bool)
        if m.size == 0:
            return cls(float("nan"), 0)
        entries = int(np.count_nonzero(m[1:] & ~m[:-1]) + (1 if m[0] else 0))
        return cls(float(np.mean(m)), entries)


@dataclass
class FitResult:
    """Identification of one recording against one model.

    Attributes
    ----------
    model : str
        The element set (``linear``, ``backlash``, ``overrun``, ``freeplay-overrun``,
        ``slip``, ``hardening``).
    estimator : str
        ``characteristic`` (equation error) or ``dynamic`` (output error).
    parameters : dict of str → ParameterEstimate
        Values, standard errors, 95 % intervals and units.
    success : bool
        Converged and passed the identifiability checks.
    message : str
        Why not, or the optimiser's message.
    fit_percent : dict of str → float
        NRMSE fit per fitted channel, percent.
    aic, bic : float
        Information criteria (lmfit's definitions).
    residual_acf : ndarray
        Autocorrelation of the first channel's residual at lags 1-20.
    disengaged, slipping : EventStats or None
        Overrun/contact and slip statistics of the fitted model on the record.
    natural_frequencies, damping_ratios : list of float
        Linear small-signal modes of the fitted model (Hz; empty without inertias).
    inertia_source : str
        Where the inertias came from (``fit``, ``driveline``, or why there are none).
    effective_resonance : float or None
        Resonance of the non-linear fitted model at the recording's operating point
        (stepped sine at the mean torque and excitation level), Hz.
    data_estimate : dict
        The data-based natural frequency and damping (H1 or output-only).
    candidates : list of dict
        Every model tried (model, success, BIC, AIC, message) when ``model="auto"``.
    """

    model: str
    estimator: str
    parameters: dict[str, ParameterEstimate]
    success: bool
    message: str
    fit_percent: dict[str, float]
    aic: float
    bic: float
    n_data: int
    residual_acf: np.ndarray
    disengaged: EventStats | None = None
    slipping: EventStats | None = None
    natural_frequencies: list[float] = field(default_factory=list)
    damping_ratios: list[float] = field(default_factory=list)
    inertia_source: str = ""
    effective_resonance: float | None = None
    data_estimate: dict[str, Any] = field(default_factory=dict)
    candidates: list[dict[str, Any]] = field(default_factory=list)
    timing_s: dict[str, float] = field(default_factory=dict)
    trimmed_samples: int = 0
    #: False when the fit failed, a varied parameter sits at a bound, or a varied
    #: parameter's relative standard error exceeds 100 % (the reasons are in ``warnings``)
    reliable: bool = True
    warnings: list[str] = field(default_factory=list)
    #: time spans (s) of the NaN runs at which the record was split into segments
    dropped_spans: list[tuple[float, float]] = field(default_factory=list)
    #: 95 % intervals of the natural frequencies (Hz) and damping ratios, in mode order
    #: (``None`` where an interval could not be computed)
    natural_frequency_ci95: list[tuple[float, float] | None] = field(default_factory=list)
    damping_ratio_ci95: list[tuple[float, float] | None] = field(default_factory=list)
    #: what the fit did to the record on its own (gaps split, skew corrected, ...)
    notes: list[str] = field(default_factory=list)
    #: hardening spring only: the tangent stiffness at the static twist of the mean torque
    #: (:func:`ident.operating.operating_stiffness`: ``value``, ``stderr``, ``ci95`` N·m/rad,
    #: ``twist_rad``, ``mean_torque_Nm``), which the transducer's zero does not move
    operating_stiffness: dict[str, Any] = field(default_factory=dict)
    #: the fit on its own samples (characteristic estimator; empty otherwise): ``time`` s,
    #: measured ``torque`` and ``model`` torque N·m, and the ``twist`` (rad) and
    #: ``twist_rate`` (rad/s) the law saw — skew corrected, with the drift spline, the
    #: segment offsets and the clutch's memory or the accumulated slip taken out. Not in
    #: :meth:`to_dict` (tens of thousands of samples).
    best_fit: dict[str, np.ndarray] = field(default_factory=dict, repr=False)

    def value(self, name: str) -> float:
        """A parameter's value (SI)."""
        return self.parameters[name].value

    def law(self, twist: np.ndarray, twist_rate: np.ndarray | None = None) -> np.ndarray:
        """The fitted torque law T(y, ẏ), N·m, at twists ``twist`` (rad, in the law's own
        coordinates as in :attr:`best_fit`) and rates ``twist_rate`` (rad/s; default 0: the
        static characteristic). The fitted torque offset is included; for the slip model
        the stuck law clipped at ±slip torque."""
        from ident.laws import torque_law

        y = np.asarray(twist, dtype=float)
        yd = np.zeros_like(y) if twist_rate is None else np.asarray(twist_rate, dtype=float)
        p = {k: v.value for k, v in self.parameters.items()}

        def get(name: str, default: float) -> float:
            v = p.get(name, default)
            return float(v) if v is not None and math.isfinite(v) else default

        ts = get("slip_torque", math.inf)
        slip = candidate(self.model).slip
        out = torque_law("linear" if slip else self.model, y, yd, k=get("k", math.nan),
                         c=get("c", 0.0), backlash=get("backlash", 0.0),
                         freeplay=get("freeplay", 0.0), k1=get("k1", 0.0))
        if slip:
            out = np.clip(out, -ts, ts)
        return out + get("torque_offset", 0.0)

    def eval(self, table: pd.DataFrame, offsets: Literal["estimate", "fit"] = "estimate"
             ) -> dict[str, np.ndarray]:
        """The fitted model's torque on a signal table (as lmfit's ``ModelResult.eval``).

        The twist is reconstructed from ``table`` as the estimators do
        (:func:`ident.twist.reconstruct_twist`; NaN rows left out, every run of them
        starting a segment) and shifted by the fitted ``twist_drift`` (rad/s). The constant
        of each segment's integrated twist is, with ``offsets``:

        * ``"estimate"`` (default; for a table of another recording, whose twist level no
          speed integration knows): the least-squares offset of the segment under the
          fitted law (closed form for a linear law, a bounded search otherwise);
        * ``"fit"``: the fitted ``twist_offset``, ``twist_offset_<i>`` (the fitted table).

        What the static law cannot carry over to another table is left out: the drift
        spline and the skew correction of a characteristic fit, and the overrun clutch's
        engagement moves (the clutch is evaluated with its engagement fixed, the paper's
        memory). The slip model takes its stick/slip states from the record, as the fit
        does, with each stuck segment's offset solved for the fitted k and c. On the
        fitted samples :attr:`best_fit` has all of it.

        Parameters
        ----------
        table : DataFrame
            Signal table (``time`` s, ``torque`` N·m, ``speed_in``/``speed_out`` rad/s or
            ``angle_in``/``angle_out`` rad).
        offsets : {"estimate", "fit"}
            Where each segment's twist offset comes from.

        Returns
        -------
        dict of str → ndarray
            ``time`` s, measured ``torque`` and ``model`` torque N·m, ``twist`` rad,
            ``twist_rate`` rad/s (the keys of :attr:`best_fit`), and the ``segment`` of
            every sample (int).
        """
        from ident.twist import reconstruct_twist

        if offsets not in ("estimate", "fit"):
            raise ValueError(f"offsets must be 'estimate' or 'fit', found {offsets!r}")
        if "k" not in self.parameters or not math.isfinite(self.value("k")):
            raise ValueError("this fit has no finite stiffness k to evaluate")
        rec = reconstruct_twist(table, nan_policy="omit", name="eval")
        drift = self._finite("twist_drift", 0.0)
        yd = rec.twist_rate + drift
        base = rec.twist + drift * rec.time
        cand = candidate(self.model)
        if offsets == "fit" or cand.slip:
            offs = np.array([self._finite("twist_offset" if i == 0 else f"twist_offset_{i}",
                                          0.0) for i in range(rec.n_segments)])
        else:
            offs = np.array([self._best_offset(base[rec.segment == i], yd[rec.segment == i],
                                               rec.torque[rec.segment == i])
                             for i in range(rec.n_segments)])
        if cand.slip:
            return self._eval_slip(rec, base, yd)
        y = base + offs[rec.segment] if rec.n_segments else base
        return {"time": rec.time, "torque": rec.torque, "model": self.law(y, yd), "twist": y,
                "twist_rate": yd, "segment": rec.segment}

    def _eval_slip(self, rec: Any, base: np.ndarray, yd: np.ndarray) -> dict[str, np.ndarray]:
        """The slip model on a record: its stick/slip states detected from the record
        (:func:`ident.slip_segments.detect_slip`, as the fit does) and every stuck segment's
        twist offset solved for the fitted k and c."""
        from ident.char_start import noise_scale
        from ident.laws import slip_stick_law
        from ident.slip_segments import detect_slip, segment_offsets

        k, c = self.value("k"), self._finite("c", 0.0)
        sigma = max(float(noise_scale(rec.torque)), 1e-12)
        sl = detect_slip(rec, sigma)[0]
        stuck = ~sl.slipping
        n_seg = int(sl.segment.max()) + 1 if sl.segment.size else 0
        tq = rec.torque - self._finite("torque_offset", 0.0)
        off = segment_offsets(tq, base, yd, sl.segment, stuck, k, c, n_seg)
        y = base + off[sl.segment]
        model = slip_stick_law(y, yd, sl.sign, k=k, c=c,
                               slip_torque=self._finite("slip_torque", math.inf))
        return {"time": rec.time, "torque": rec.torque,
                "model": model + self._finite("torque_offset", 0.0), "twist": y,
                "twist_rate": yd, "segment": rec.segment}

    def _finite(self, name: str, default: float) -> float:
        pe = self.parameters.get(name)
        return float(pe.value) if pe is not None and math.isfinite(pe.value) else default

    def _best_offset(self, y: np.ndarray, yd: np.ndarray, torque: np.ndarray) -> float:
        """The twist offset (rad) that best fits ``torque`` with the fitted law (least
        squares: the linear solution, then a bounded scalar search for a switching law)."""
        if y.size == 0:
            return 0.0
        k, c = self.value("k"), self._finite("c", 0.0)
        off0 = float(np.mean((torque - self._finite("torque_offset", 0.0) - c * yd) / k - y))
        cand = candidate(self.model)
        if cand.plain or (cand.hardening and self._finite("k1", 0.0) == 0.0):
            return off0
        from scipy.optimize import minimize_scalar

        span = max(float(np.ptp(y)), abs(float(np.ptp(torque)) / k), 1e-6)

        def cost(o: float) -> float:
            return float(np.mean((torque - self.law(y + o, yd)) ** 2))

        r = minimize_scalar(cost, bounds=(off0 - 2 * span, off0 + 2 * span), method="bounded")
        best = float(r.x)
        return best if cost(best) <= cost(off0) else off0

    def plot(self, ax: Any = None, max_points: int = 20_000) -> Any:
        """The torque–twist characteristic: the measured torque against the twist the law
        saw (:attr:`best_fit`, at most ``max_points`` of them) and the fitted static law.
        Returns the matplotlib Axes (a new figure's when ``ax`` is None)."""
        if not self.best_fit:
            raise ValueError("this fit has no characteristic trace (best_fit is empty: the "
                             "dynamic estimator fits the time response)")
        if ax is None:
            from matplotlib.figure import Figure

            ax = Figure(figsize=(6.0, 4.0)).subplots()
        y, tq = self.best_fit["twist"], self.best_fit["torque"]
        step = max(1, y.size // max_points)
        ax.plot(y[::step], tq[::step], ".", ms=1.5, alpha=0.4, color="tab:blue",
                label="measured")
        grid = np.linspace(float(np.min(y)), float(np.max(y)), 400)
        ax.plot(grid, self.law(grid), color="tab:red", lw=1.5, label=f"{self.model} law, ẏ = 0")
        ax.set_xlabel("twist y (rad)")
        ax.set_ylabel("torque T (N·m)")
        ax.set_title(f"{self.model}: torque against twist")
        ax.legend(loc="best", fontsize=8)
        return ax

    def _repr_html_(self) -> str:
        """A notebook's view: the model, its verdict, the parameters with their 95 %
        intervals and the natural frequency."""
        from html import escape

        def num(v: float | None) -> str:
            return "—" if v is None or not math.isfinite(v) else f"{v:.6g}"

        verdict = ("reliable" if self.success and self.reliable
                   else "unreliable" if self.success else "not successful")
        rows = "".join(
            f"<tr><td>{escape(n)}</td><td>{num(p.value)}</td><td>{num(p.stderr)}</td>"
            f"<td>{'[' + num(p.ci95[0]) + ', ' + num(p.ci95[1]) + ']' if p.ci95 else '—'}</td>"
            f"<td>{escape(p.unit)}</td><td>{'' if p.vary else 'fixed'}</td></tr>"
            for n, p in self.parameters.items())
        fn = ""
        if self.natural_frequencies:
            ci = self.natural_frequency_ci95[0] if self.natural_frequency_ci95 else None
            fn = (f"<p>natural frequency {num(self.natural_frequencies[0])} Hz"
                  + (f", 95 %: [{num(ci[0])}, {num(ci[1])}]" if ci else "") + "</p>")
        if self.operating_stiffness:
            fn += f"<p>{escape(_operating_line(self.operating_stiffness).strip())}</p>"
        warn = "".join(f"<li>{escape(w)}</li>" for w in self.warnings)
        return (f"<div><b>ptoid fit: {escape(self.model)}</b> ({escape(self.estimator)}, "
                f"{verdict}; fit {num(next(iter(self.fit_percent.values()), None))} %)"
                "<table><tr><th>parameter</th><th>value</th><th>stderr</th><th>95 %</th>"
                f"<th>unit</th><th></th></tr>{rows}</table>{fn}"
                + (f"<ul>{warn}</ul>" if warn else "") + "</div>")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (NaN → None)."""
        def clean(x: Any) -> Any:
            if isinstance(x, float) and not math.isfinite(x):
                return None
            if isinstance(x, dict):
                return {k: clean(v) for k, v in x.items()}
            if isinstance(x, list | tuple):
                return [clean(v) for v in x]
            if isinstance(x, np.ndarray):
                return clean(x.tolist())
            if isinstance(x, np.floating | np.integer):
                return clean(x.item())
            return x

        return clean({
            "model": self.model, "estimator": self.estimator, "success": self.success,
            "message": self.message,
            "parameters": {k: v.to_dict() for k, v in self.parameters.items()},
            "total_play": (2 * self.parameters["backlash"].value
                           if "backlash" in self.parameters else None),
            "fit_percent": self.fit_percent, "aic": self.aic, "bic": self.bic,
            "n_data": self.n_data, "residual_acf": self.residual_acf,
            "disengaged": self.disengaged.to_dict() if self.disengaged else None,
            "slipping": self.slipping.to_dict() if self.slipping else None,
            "natural_frequencies_hz": self.natural_frequencies,
            "damping_ratios": self.damping_ratios, "inertia_source": self.inertia_source,
            "effective_resonance_hz": self.effective_resonance,
            "data_estimate": self.data_estimate, "candidates": self.candidates,
            "timing_s": self.timing_s, "trimmed_samples": self.trimmed_samples,
            "reliable": self.reliable, "warnings": self.warnings,
            "dropped_spans": [list(s) for s in self.dropped_spans],
            "natural_frequency_ci95": [list(c) if c else None
                                       for c in self.natural_frequency_ci95],
            "damping_ratio_ci95": [list(c) if c else None for c in self.damping_ratio_ci95],
            "notes": self.notes,
            "operating_stiffness": self.operating_stiffness or None,
        })

    def report(self) -> str:
        """A readable summary in the manner of lmfit's ``fit_report``."""
        flag = ("" if self.success and self.reliable else
                "   ** UNRELIABLE **" if self.success else
                "   ** NOT CONVERGED / UNIDENTIFIABLE **")
        lines = [f"[[Model]] {self.model} ({self.estimator} fit){flag}"]
        if self.message and not self.success:
            lines.append(f"    {self.message}")
        if self.warnings:
            lines.append("[[Warnings]]")
            lines += [f"    {w}" for w in self.warnings]
        if self.notes:
            lines.append("[[Record]]")
            lines += [f"    {n}" for n in self.notes]
        lines.append("[[Fit statistics]]")
        lines.append(f"    data points = {self.n_data}")
        for ch, fp in self.fit_percent.items():
            lines.append(f"    fit {ch:<10s} = {fp:.2f} %")
        lines.append(f"    AIC = {self.aic:.2f}   BIC = {self.bic:.2f}")
        if self.residual_acf.size and np.isfinite(self.residual_acf[0]):
            lines.append(f"    residual autocorrelation lag 1 = {self.residual_acf[0]:.3f}")
        lines.append("[[Parameters]]")
        for p in self.parameters.values():
            if p.name == "overrun":  # a 0/1 structure flag of the model, not a parameter
                if p.value:
                    lines.append("    overrun clutch present")
                continue
            if not p.vary:
                value = "∞" if p.value == np.inf else f"{p.value:.6g}"
                lines.append(f"    {p.name:<17s} = {value:>12s} {p.unit:<10s} (fixed)")
                continue
            if p.stderr is not None and p.ci95 is not None:
                rel = f" ({100 * p.stderr / abs(p.value):.2f}%)" if p.value else ""
                lines.append(f"    {p.name:<17s} = {p.value:12.6g} +/- {p.stderr:.3g}{rel} "
                             f"{p.unit:<10s} 95%: [{p.ci95[0]:.6g}, {p.ci95[1]:.6g}]")
            else:
                lines.append(f"    {p.name:<17s} = {p.value:12.6g} {p.unit:<10s} "
                             "(stderr not estimated)")
        if "backlash" in self.parameters:
            lines.append(f"    total play 2·γ0     = {2 * self.parameters['backlash'].value:.6g} "
                         "rad")
        if self.operating_stiffness:
            lines.append(_operating_line(self.operating_stiffness))
        for name, st in (("disengaged", self.disengaged), ("slipping", self.slipping)):
            if st is not None:
                lines.append(f"[[{name.capitalize()}]] {st.share:.1%} of the time, "
                             f"{st.events} event(s)")
        lines.append("[[Natural frequencies]]")
        if self.natural_frequencies:
            for i, (f, z) in enumerate(zip(self.natural_frequencies, self.damping_ratios,
                                           strict=True)):
                fci = (self.natural_frequency_ci95[i]
                       if i < len(self.natural_frequency_ci95) else None)
                zci = self.damping_ratio_ci95[i] if i < len(self.damping_ratio_ci95) else None
                ftxt = f" 95%: [{fci[0]:.5g}, {fci[1]:.5g}]" if fci else ""
                ztxt = f" 95%: [{zci[0]:.3g}, {zci[1]:.3g}]" if zci else ""
                lines.append(f"    model (linear, in contact): {f:.5g} Hz{ftxt}, damping "
                             f"ratio {z:.3g}{ztxt}  [inertias: {self.inertia_source}]")
        else:
            lines.append(f"    model: not available ({self.inertia_source})")
        if self.effective_resonance is not None:
            lines.append(f"    model at the operating point (non-linear sweep): "
                         f"{self.effective_resonance:.4g} Hz")
        if self.data_estimate:
            d = self.data_estimate
            if "natural_frequency_hz" in d:
                lines.append(f"    data ({d['method']}): {d['natural_frequency_hz']:.4g} Hz, "
                             f"damping ratio {d['damping_ratio']:.3g}")
            elif "error" in d:
                lines.append(f"    data: not available ({d['error']})")
        if self.candidates:
            lines.append("[[Model selection]] (BIC on the effective sample size; lower is "
                         "better)")
            for c in sorted(self.candidates,
                            key=lambda c: (not c["success"],
                                           c.get("bic_eff", c.get("bic")) or np.inf)):
                # an unsuccessful candidate has no effective-sample BIC to compare with
                b = c.get("bic_eff", c.get("bic")) if c["success"] else None
                bic = f"{b:.2f}" if b is not None else "—"
                why = c.get("why") or ("ok" if c["success"] else c.get("message", "failed"))
                lines.append(f"    {c['model']:<17s} BIC {bic:>12s}  {why}")
        return "\n".join(lines)


def _operating_line(op: dict[str, Any]) -> str:
    """The report's line of the hardening spring's operating-point stiffness."""
    v, se, ci = op["value"], op.get("stderr"), op.get("ci95")
    unc = (f" +/- {se:.3g} ({100 * se / v:.2f}%) N·m/rad 95%: [{ci[0]:.6g}, {ci[1]:.6g}]"
           if se is not None and ci is not None else " N·m/rad (stderr not estimated)")
    return (f"    k at the operating twist = {v:.6g}{unc}  (tangent k + k1·|z| at z = "
            f"{op['twist_rad']:.4g} rad, the static twist of the mean torque "
            f"{op['mean_torque_Nm']:.4g} N·m; the transducer's zero does not move it)")
