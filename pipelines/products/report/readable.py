"""Plain words for the report: the fit's verdict, the optimiser's message, and the
parameters grouped by what they mean.

A reader of a report wants to know whether the numbers can be used, and which numbers are
the shaft's. This module says it from the fit's own fields (:class:`ident.result.FitResult`
``success``, ``reliable``, ``warnings``, ``message``; :data:`ident.models.PARAMETERS` for
what a parameter is); it decides nothing the fit did not.

Parameter groups:

* **shaft** — the physical parameters of the fitted element set (k, c, backlash, free play,
  slip torque, hardening, inertias);
* **twist reconstruction** — nuisance parameters that place the speed-integrated twist and
  the transducer's zero (``twist_offset``, ``twist_offset_<i>``, ``twist_drift``,
  ``twist_scale``, ``torque_offset``): needed by the fit, not properties of the shaft;
* **structure** — flags that say which elements the model has (``overrun``, ``pitch``):
  written as a sentence, never as a fitted number. A flag is listed only where it belongs
  (``overrun = 0`` is not a parameter of the backlash model).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

from ident.result import FitResult, ParameterEstimate

#: the nuisance parameters of the twist reconstruction (and the transducer zero)
NUISANCE = ("twist_offset", "twist_drift", "twist_scale", "torque_offset")
#: structure flags: which elements the model has, not fitted numbers
FLAGS = ("overrun", "pitch")

TWIST_EXPLAINED = (
    "Nuisance parameters: they line the speed-integrated twist up with the torque "
    "(twist_offset the twist at the start, one per segment after a gap; twist_drift a "
    "speed-sensor mismatch; twist_scale the drive-side speed sensor's scale error) and zero "
    "the torque transducer (torque_offset). They are not properties of the shaft; their "
    "intervals say nothing about k, c or the elements.")

#: lmfit / MINPACK / scipy termination messages → what they mean to the reader
_OPTIMISER = (
    (re.compile(r"both .?ftol.? and .?xtol.?", re.I),
     "the optimiser converged: neither the parameters nor the misfit changed any more"),
    (re.compile(r".?ftol.? termination", re.I),
     "the optimiser converged: the misfit stopped decreasing"),
    (re.compile(r".?xtol.? termination", re.I),
     "the optimiser converged: the parameters stopped changing"),
    (re.compile(r".?gtol.? termination", re.I),
     "the optimiser converged: the misfit is flat around the result"),
    (re.compile(r"maximum number of function evaluations|max_?nfev|too many", re.I),
     "the optimiser stopped at its iteration limit before it converged"),
    (re.compile(r"fit succeeded", re.I), "the optimiser converged"),
)


def optimiser_words(message: str) -> str:
    """An optimiser's termination message in plain words (other text unchanged).

    ``"`ftol` termination condition is satisfied."`` → ``"the optimiser converged: the
    misfit stopped decreasing"``; messages the fit wrote itself (``unidentifiable: ...``)
    are kept.
    """
    parts = [p.strip() for p in str(message).split(";") if p.strip()]
    out = []
    for p in parts:
        for pat, words in _OPTIMISER:
            if pat.search(p):
                out.append(words)
                break
        else:
            out.append(p)
    return "; ".join(dict.fromkeys(out))


@dataclass
class Verdict:
    """Whether the fit's numbers can be used, in plain words.

    Attributes
    ----------
    level : {"ok", "warn", "bad"}
        Reliable; converged but not reliable; failed.
    headline : str
        One sentence.
    reasons : list of str
        Why not (the fit's warnings or its message, in plain words); empty when reliable.
    """

    level: str
    headline: str
    reasons: list[str]


def verdict(fit: FitResult | None, fit_error: str | None = None) -> Verdict:
    """The fit's verdict from ``success``, ``reliable``, ``warnings`` and ``message``."""
    if fit is None:
        return Verdict("bad", "No fit: the recording could not be identified.",
                       [optimiser_words(fit_error or "unknown reason")])
    fp = ", ".join(f"{ch} {v:.1f} %" for ch, v in fit.fit_percent.items()
                   if math.isfinite(v))
    explained = f" The model reproduces the measured {fp} (NRMSE fit)." if fp else ""
    if not fit.success:
        return Verdict("bad", f"Not usable: the {fit.model} fit failed.{explained}",
                       [optimiser_words(fit.message)] + list(fit.warnings))
    if not fit.reliable:
        return Verdict("warn", "Converged, but not reliable: read the values with care."
                       + explained, list(fit.warnings) or [optimiser_words(fit.message)])
    return Verdict("ok", "Reliable: the fit converged, no fitted parameter sits at a bound "
                   "and every one is known to better than ±100 %." + explained, [])


@dataclass
class ParameterRow:
    """One row of a parameter table (SI units; ``note`` in plain words)."""

    name: str
    meaning: str
    value: float
    unit: str
    stderr: float | None
    ci95: tuple[float, float] | None
    note: str

    @property
    def relative_stderr(self) -> float | None:
        """Standard error relative to the value (None without one, or for a zero value)."""
        if self.stderr is None or not self.value or not math.isfinite(self.value):
            return None
        return abs(self.stderr / self.value)


def _meaning(name: str) -> str:
    from ident.models import PARAMETERS

    base = "twist_offset" if name.startswith("twist_offset_") else name
    text = PARAMETERS.get(base, ("", ""))[1]
    if name.startswith("twist_offset_"):
        text = f"twist offset of segment {name.rsplit('_', 1)[1]} (after a gap)"
    return text


def _row(p: ParameterEstimate) -> ParameterRow:
    note = ("" if p.ci95 is not None else "fixed (not fitted)" if not p.vary
            else "no interval (not estimated)")
    if not math.isfinite(p.value) and p.vary:
        note = "not identifiable from this record"
    return ParameterRow(p.name, _meaning(p.name), p.value, p.unit, p.stderr, p.ci95, note)


def is_nuisance(name: str) -> bool:
    """A parameter of the twist reconstruction (or the transducer zero)."""
    return name in NUISANCE or name.startswith("twist_offset_")


def parameter_groups(fit: FitResult) -> tuple[list[ParameterRow], list[ParameterRow]]:
    """The fit's parameters as (shaft, twist reconstruction) rows; flags left out (see
    :func:`structure`). A nuisance parameter fixed at 0 (``twist_scale`` without a scale
    basis, the offsets of a fit on angles) is left out too: it was not part of the fit."""
    shaft: list[ParameterRow] = []
    twist: list[ParameterRow] = []
    for p in fit.parameters.values():
        if p.name in FLAGS:
            continue
        if is_nuisance(p.name):
            if not p.vary and p.value == 0.0:
                continue
            twist.append(_row(p))
        else:
            shaft.append(_row(p))
    return shaft, twist


def _pitch_words(pitch: float | None) -> str:
    if pitch is None or (isinstance(pitch, float) and math.isnan(pitch)):
        return ""
    if math.isinf(pitch):
        return ("pitch ∞: the engagement angle never moves (the paper's memory clutch)")
    if pitch == 0:
        return "pitch 0: a sprag, re-engaging wherever the overrunning stopped"
    return f"pitch {pitch:.4g} rad: a ratchet, re-engaging in whole teeth"


def structure(fit: FitResult) -> str:
    """The fitted element set in one sentence, with the structure flags in words
    (``overrun clutch present; pitch ∞: ...``); plain text."""
    from ident.models import candidate

    try:
        cand = candidate(fit.model)
        words = [f"{fit.model}: {cand.description}"]
        has_overrun = bool(cand.overrun)
    except (KeyError, ValueError):
        words = [fit.model]
        has_overrun = False
    ov = fit.parameters.get("overrun")
    if has_overrun or (ov is not None and ov.value == 1.0):
        words.append("overrun clutch present (the shaft carries drive torque only; it "
                     "overruns when the machine drives the tractor)")
        pp = fit.parameters.get("pitch")
        pw = _pitch_words(_pitch_value(pp))
        if pw:
            words.append(pw)
    return "; ".join(words)


def _pitch_value(p: ParameterEstimate | None) -> float | None:
    if p is None:
        return None
    v: Any = p.value
    if v is None:  # an infinite pitch after a JSON round trip
        return math.inf
    return float(v)
