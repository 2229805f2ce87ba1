"""Regression tests on recordings with known answers: ``ptoid regress DIR…``.

Every recording in the folders that has a ``RECORDING.truth.json`` (written by ``ptoid
simulate`` / ``ptoid synth``) or a ``RECORDING.expected.json`` (written by ``ptoid regress
--update``) is ingested through its ``RECORDING.signals.toml`` and fitted with the
reference's model by the default path of :func:`ident.fit.fit`: nothing of the reference is
handed to the fitter (no inertias: the fit has to find ``I1``/``I2`` and the natural
frequency itself). The fitted parameters are compared with the reference, and so is the
fit's own verdict (``FitResult.success`` and ``FitResult.reliable``).

References (``--reference``): ``auto`` (default) compares with the truth whenever there is
one, and also with the expected file when there is one: both must hold. ``truth`` and
``expected`` use only that one.

Tolerances. A comparison passes when ``|fit − ref| ≤ max(rel·|ref|, abs)``. Defaults (issue
9): ``k`` 1 %, ``c`` 5 %, ``backlash`` and ``freeplay`` 5 % or 0.002 rad (whichever is
larger), ``slip_torque`` and ``breakaway_torque`` 3 %, ``I1`` and ``I2`` 5 %, ``k1`` 10 %,
natural frequency ``fn`` 1 %. Parameters without a tolerance (``overrun``, the overrun
clutch's ``pitch``, the ``twist_*`` nuisances) are neither compared nor stored. The expected
file stores the tolerance of every value it stores (the one in effect at ``--update``);
comparisons with it use the stored tolerance unless ``--tolerance`` overrides it.

Verdicts. A fit is *confident* when it succeeded and is reliable. An in-model case passes
when the fit is confident and every value is within its tolerance. A case whose truth has an
element the fit has no model of (a Hooke's joint) is *out of model*: it passes only when the
fit is still reported unsuccessful or unreliable (a confident number on it is the failure
"fit reported reliable on an out-of-model recording"); ``--update`` stores it as
``"expect": "unreliable"`` without parameter numbers.

``--update`` refuses to store a fit that fails its truth or is not confident (one line per
case naming the parameter, fit vs truth) unless ``force``; a forced file says
``"expect": "forced"`` with the reasons, and later comparisons with it check the values but
not the reliability.

Truth names (``*.truth.json``): ``driveline.two_inertia`` gives ``k``, ``c``, ``I1``, ``I2``
and ``natural_frequency_hz`` (→ ``fn``); the measured shaft's ``elements`` give
``backlash.gap_referred`` (→ ``backlash``, the half-width γ0), ``freeplay.gap_referred`` (→
``freeplay``), ``slip.torque_referred`` / ``breakaway_referred`` (→ ``slip_torque`` /
``breakaway_torque``), ``hardening.k1`` (→ ``k1``) and the model (element set).
"""

from __future__ import annotations

import datetime as dt
import json
import math
import os
import time
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ident.models import MODELLED_KINDS, candidate_for
from pipelines.products.batch.files import write_text
from sim.errors import PtoidError

TRUTH = ".truth.json"
EXPECTED = ".expected.json"
EXPECTED_FORMAT = 2


class RegressError(PtoidError):
    """Nothing to test, or a bad option (one-line message)."""


@dataclass(frozen=True)
class Tolerance:
    """Pass when ``|fit − ref| ≤ max(rel·|ref|, abs)``."""

    rel: float
    abs: float = 0.0

    def limit(self, ref: float) -> float:
        """The allowed absolute deviation from ``ref``."""
        return max(self.rel * abs(ref), self.abs)

    def text(self) -> str:
        """``2%`` or ``10% or 0.002``."""
        s = f"{100 * self.rel:g}%"
        return f"{s} or {self.abs:g}" if self.abs else s

    def to_dict(self) -> dict[str, float]:
        """The stored form (``rel`` a fraction)."""
        return {"rel": self.rel, "abs": self.abs}


DEFAULT_TOLERANCES: dict[str, Tolerance] = {
    "k": Tolerance(0.01),
    "c": Tolerance(0.05),
    "backlash": Tolerance(0.05, 0.002),
    "freeplay": Tolerance(0.05, 0.002),
    "slip_torque": Tolerance(0.03),
    "breakaway_torque": Tolerance(0.03),
    "I1": Tolerance(0.05),
    "I2": Tolerance(0.05),
    "k1": Tolerance(0.10),
    "fn": Tolerance(0.01),
}
ALIASES = {"natural_frequency": "fn", "natural_frequency_hz": "fn", "free_play": "freeplay",
           "slip": "slip_torque", "breakaway": "breakaway_torque", "stiffness": "k",
           "damping": "c"}


def parse_overrides(items: Iterable[str]) -> dict[str, Tolerance]:
    """Only the tolerances given: ``name=rel`` or ``name=rel:abs`` (rel as a fraction, or
    with ``%``)."""
    tol: dict[str, Tolerance] = {}
    for item in items:
        name, sep, val = item.partition("=")
        name = ALIASES.get(name.strip(), name.strip())
        if not sep or not name:
            raise RegressError(f"--tolerance: expected NAME=REL or NAME=REL:ABS, e.g. k=0.01 "
                               f"or backlash=5%:0.002, found {item!r}")
        rel_s, _, abs_s = val.partition(":")
        try:
            rel = (float(rel_s.strip().rstrip("%")) / 100 if rel_s.strip().endswith("%")
                   else float(rel_s))
            ab = float(abs_s) if abs_s.strip() else 0.0
        except ValueError:
            raise RegressError(f"--tolerance: not a number in {item!r}") from None
        if rel < 0 or ab < 0 or not (math.isfinite(rel) and math.isfinite(ab)):
            raise RegressError(f"--tolerance: tolerances are non-negative, found {item!r}")
        tol[name] = Tolerance(rel, ab)
    return tol


def parse_tolerances(items: Iterable[str]) -> dict[str, Tolerance]:
    """The defaults with the given overrides (see :func:`parse_overrides`)."""
    return {**DEFAULT_TOLERANCES, **parse_overrides(items)}


# --------------------------------------------------------------------------- references
@dataclass
class Reference:
    """What one recording should give.

    ``expect``: ``reliable`` (the fit must be confident), ``unreliable`` (out of model: the
    fit must not be confident; no values are compared), ``forced`` (a baseline stored with
    ``--force``: values compared, the reliability not) or ``legacy`` (an expected file of
    format 1, which recorded no reliability: values compared only).
    """

    recording: Path
    kind: str  # "truth" or "expected"
    source: Path
    model: str
    values: dict[str, float]
    tolerances: dict[str, Tolerance] = field(default_factory=dict)
    expect: str = "reliable"
    out_of_model: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def expect_unreliable(self) -> bool:
        """An out-of-model case: a confident fit is the failure."""
        return self.expect == "unreliable"


def truth_reference(path: Path) -> Reference:
    """The reference of a ``*.truth.json`` (names above)."""
    doc = json.loads(path.read_text(encoding="utf-8"))
    rec = path.with_name(path.name[: -len(TRUTH)])
    dl = doc.get("driveline") or {}
    ti = dl.get("two_inertia") or {}
    shafts = dl.get("shafts") or []
    measured = dl.get("measured_shaft")
    shaft: dict[str, Any] = next(
        (s for s in shafts if s.get("name") == measured), shafts[0] if shafts else {}
    )
    el = shaft.get("elements") or {}
    values: dict[str, float] = {}
    for name in ("k", "c", "I1", "I2"):
        if ti.get(name) is not None:
            values[name] = float(ti[name])
    if ti.get("natural_frequency_hz") is not None:
        values["fn"] = float(ti["natural_frequency_hz"])

    def ref(e: dict[str, Any], *keys: str) -> float | None:
        for k in keys:
            if e.get(k) is not None:
                return float(e[k])
        return None

    cand = candidate_for(el)
    model = cand.name
    for name, (kind, keys) in cand.truth_keys.items():
        v = ref(el[kind], *keys)
        if v is not None:
            values[name] = v
    other = sorted(set(el) - MODELLED_KINDS)
    notes: list[str] = []
    expect = "reliable"
    if other:
        expect = "unreliable"
        notes.append(f"out of model: element(s) {', '.join(other)} not modelled by the fit "
                     f"(fitted as {model}); the fit must report itself unreliable")
    return Reference(rec, "truth", path, model, values, expect=expect, out_of_model=other,
                     notes=notes)


def _number(v: Any) -> float:
    return float(v)  # non-finite values are stored as strings ("inf"): float() reads them


def expected_reference(path: Path) -> Reference:
    """The reference of a ``*.expected.json`` written by ``--update`` (format 1 or 2)."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        rec = path.with_name(path.name[: -len(EXPECTED)])
        values: dict[str, float] = {}
        tols: dict[str, Tolerance] = {}
        for k, v in (doc.get("values") or {}).items():
            if v is None:
                continue
            if isinstance(v, dict):  # format 2: {"value", "rel", "abs"}
                values[k] = _number(v["value"])
                if v.get("rel") is not None:
                    tols[k] = Tolerance(float(v["rel"]), float(v.get("abs") or 0.0))
            else:  # format 1: a bare number, the default tolerance
                values[k] = _number(v)
        fmt = int(doc.get("ptoid_expected", 1))
        notes = list(doc.get("notes", []))
        if fmt < 2:
            expect = "legacy"
            notes.append("legacy baseline (no tolerances or reliability stored): regenerate "
                         "it with ptoid regress --update")
        else:
            expect = str(doc.get("expect", "reliable"))
            if expect not in ("reliable", "unreliable", "forced"):
                raise ValueError(f"unknown expect {expect!r}")
        return Reference(rec, "expected", path, str(doc["model"]), values, tols, expect,
                         list(doc.get("out_of_model", [])), notes)
    except (KeyError, TypeError, ValueError) as exc:
        raise RegressError(f"{path}: not a ptoid expected file ({exc})") from None


def find_cases(dirs: Iterable[str | os.PathLike[str]], reference: str = "auto"
               ) -> list[tuple[Path, Reference | None, Reference | None]]:
    """(recording, truth, expected) for every recording of ``dirs`` with a reference."""
    dirs = list(dirs)
    cases: dict[Path, list[Reference | None]] = {}
    for d in dirs:
        p = Path(d)
        if not p.is_dir():
            raise RegressError(f"{p}: not a folder" if p.exists() else f"{p}: no such folder")
        try:
            names = sorted(os.listdir(p))
        except OSError as exc:
            raise RegressError(f"cannot read folder {p}: {exc.strerror or exc}") from None
        for n in names:
            f = p / n
            if n.endswith(TRUTH):
                cases.setdefault(f.with_name(n[: -len(TRUTH)]), [None, None])[0] = \
                    truth_reference(f)
            elif n.endswith(EXPECTED):
                cases.setdefault(f.with_name(n[: -len(EXPECTED)]), [None, None])[1] = \
                    expected_reference(f)
    out = []
    for rec, (t, e) in sorted(cases.items()):
        if reference == "truth" and t is None or reference == "expected" and e is None:
            continue
        out.append((rec, t, e))
    if not out:
        raise RegressError(f"no recording with a {TRUTH} or {EXPECTED} in "
                           f"{', '.join(map(str, dirs))}" + (
                               f" (--reference {reference})" if reference != "auto" else ""))
    return out


# --------------------------------------------------------------------------- the run
@dataclass
class Check:
    """One parameter of one recording against one reference."""

    name: str
    reference: float
    fitted: float | None
    tolerance: Tolerance
    source: str = "truth"  # the reference's kind

    @property
    def error(self) -> float | None:
        """Relative error (absolute when the reference is 0)."""
        if self.fitted is None or not math.isfinite(self.fitted):
            return None
        d = self.fitted - self.reference
        return d / abs(self.reference) if self.reference else d

    @property
    def passed(self) -> bool:
        """Within the tolerance (both infinite and equal counts as within)."""
        if self.fitted is None or math.isnan(self.fitted) or math.isnan(self.reference):
            return False
        if math.isinf(self.fitted) or math.isinf(self.reference):
            return self.fitted == self.reference
        return abs(self.fitted - self.reference) <= self.tolerance.limit(self.reference)

    def error_text(self) -> str:
        """``+2.50%`` (``+0.001`` against a zero reference; ``—`` when not fitted)."""
        e = self.error
        if e is None:
            return "—"
        return f"{100 * e:+.2f}%" if self.reference else f"{e:+.3g}"

    def why(self) -> str:
        """One phrase: ``k fit 4200 vs truth 4097.56 (+2.50%, tolerance 1%)``."""
        if self.fitted is None:
            return f"{self.name} not reported by the fit (truth {self.reference:.6g})" \
                if self.source == "truth" else \
                f"{self.name} not reported by the fit ({self.source} {self.reference:.6g})"
        return (f"{self.name} fit {self.fitted:.6g} vs {self.source} {self.reference:.6g} "
                f"({self.error_text()}, tolerance {self.tolerance.text()})")


@dataclass
class FitSummary:
    """What regress keeps of a :class:`ident.result.FitResult`."""

    model: str
    values: dict[str, float]
    success: bool
    reliable: bool
    message: str = ""
    warnings: list[str] = field(default_factory=list)

    @property
    def confident(self) -> bool:
        """Succeeded and reliable."""
        return self.success and self.reliable

    def verdict(self) -> str:
        """``unsuccessful: …`` / ``unreliable: …`` / ``reliable``."""
        if not self.success:
            return f"unsuccessful: {self.message}" if self.message else "unsuccessful"
        if not self.reliable:
            return "unreliable: " + ("; ".join(self.warnings) or "(no reason given)")
        return "reliable"


@dataclass
class CaseResult:
    """One recording's fit against its references."""

    recording: Path
    references: list[Reference]
    checks: list[Check] = field(default_factory=list)
    error: str | None = None
    fit: FitSummary | None = None
    failures: list[str] = field(default_factory=list)
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)
    #: after --update: "written", "forced", "refused" or None (not stored: an error)
    stored: str | None = None

    @property
    def reference(self) -> Reference:
        """The first reference (the truth when there is one)."""
        return self.references[0]

    @property
    def model(self) -> str | None:
        """The fitted model."""
        return self.fit.model if self.fit else None

    @property
    def fitted(self) -> dict[str, float]:
        """The fitted values (``fn`` included)."""
        return self.fit.values if self.fit else {}

    @property
    def passed(self) -> bool:
        """No error, no failed verdict, every check within tolerance."""
        return self.error is None and not self.failures and all(c.passed for c in self.checks)

    @property
    def unreliable(self) -> bool:
        """The fit is not confident (unsuccessful or unreliable)."""
        return self.fit is not None and not self.fit.confident

    @property
    def status(self) -> str:
        """``ok``, ``unreliable`` (passed: an out-of-model case the fit knows it cannot
        represent, or a forced baseline), ``FAIL`` or ``ERROR``."""
        if self.error is not None:
            return "ERROR"
        if not self.passed:
            return "FAIL"
        return "unreliable" if self.unreliable else "ok"

    def reasons(self) -> list[str]:
        """Every reason of a failure, one phrase each."""
        return list(self.failures) + [c.why() for c in self.checks if not c.passed]


def _summary(res: Any) -> FitSummary:
    values = {k: float(p.value) for k, p in res.parameters.items()}
    if res.natural_frequencies:
        values["fn"] = float(res.natural_frequencies[0])
    return FitSummary(str(res.model), values, bool(res.success),
                      bool(getattr(res, "reliable", True)), str(res.message or ""),
                      [str(w) for w in getattr(res, "warnings", []) or []])


def fit_recording(rec: Path, ref: Reference, signals: str | None = None,
                  model: str | None = None) -> FitSummary:
    """Ingest and fit one recording with the reference's model by the default path (no
    inertias or other values of the reference are given to the fitter)."""
    from pipelines.analyse import analyse
    from pipelines.products.batch.inputs import sidecar_map

    smap = signals or sidecar_map(rec)
    if smap is None:
        raise RegressError(f"no channel map for {rec.name}: put {rec.name}.signals.toml next "
                           "to it or give --signals")
    if not rec.is_file():
        raise RegressError(f"{rec}: the recording of {ref.source.name} is missing")
    an = analyse(rec, smap, model=model or ref.model, fatigue=False, raise_fit_errors=True,
                 operating_point=False)
    assert an.fit is not None
    return _summary(an.fit)


def tolerance_for(name: str, ref: Reference, overrides: Mapping[str, Tolerance],
                  defaults: Mapping[str, Tolerance]) -> Tolerance | None:
    """``--tolerance`` over the stored tolerance over the defaults."""
    return overrides.get(name) or ref.tolerances.get(name) or defaults.get(name)


def judge(cr: CaseResult, overrides: Mapping[str, Tolerance],
          defaults: Mapping[str, Tolerance]) -> None:
    """Fill ``cr.checks`` and ``cr.failures`` from ``cr.fit`` and the references."""
    fit = cr.fit
    assert fit is not None
    oom = next((r for r in cr.references if r.expect_unreliable), None)
    for ref in cr.references:
        if oom is not None and ref.expect == "legacy":
            # a format-1 baseline stored numbers for a recording the fit cannot represent
            cr.notes.append(f"{ref.source.name}: legacy values not compared (out-of-model "
                            f"recording: {', '.join(oom.out_of_model) or 'see the truth'})")
            continue
        if ref.expect_unreliable:
            if fit.confident:
                what = ", ".join(ref.out_of_model) or "out of model"
                nums = "; ".join(f"{n} {fit.values[n]:.6g} vs {ref.kind} {v:.6g}"
                                 for n, v in ref.values.items() if n in fit.values)
                cr.failures.append(f"fit reported reliable on an out-of-model recording "
                                   f"({what}; {ref.kind})" + (f": {nums}" if nums else ""))
            continue
        if ref.model != fit.model:
            cr.failures.append(f"model {fit.model} vs {ref.kind} {ref.model}")
        if ref.expect == "reliable" and not fit.confident:
            cr.failures.append(f"fit {fit.verdict()} ({ref.kind} expects a reliable fit)")
        for name, v in ref.values.items():
            tol = tolerance_for(name, ref, overrides, defaults)
            if tol is not None:
                cr.checks.append(Check(name, v, fit.values.get(name), tol, ref.kind))


def run_case(rec: Path, refs: list[Reference], overrides: Mapping[str, Tolerance],
             defaults: Mapping[str, Tolerance], signals: str | None = None) -> CaseResult:
    """Fit one recording and compare it with ``refs``."""
    from ident.errors import IdentificationError

    t0 = time.perf_counter()
    cr = CaseResult(rec, refs, notes=[n for r in refs for n in r.notes])
    try:
        cr.fit = fit_recording(rec, refs[0], signals)
    except IdentificationError as exc:
        from pipelines.products.batch.job import error_message

        if any(r.expect_unreliable for r in refs):
            # the fitter refusing an out-of-model record is the right answer
            cr.fit = FitSummary(refs[0].model, {}, False, False, error_message(exc))
        else:
            cr.error = error_message(exc)
    except Exception as exc:  # a failing fit is a failed case, not a crash
        from pipelines.products.batch.job import error_message

        cr.error = error_message(exc)
    if cr.fit is not None:
        judge(cr, overrides, defaults)
        if not cr.fit.confident:
            cr.notes.append(f"fit {cr.fit.verdict()}")
    cr.seconds = time.perf_counter() - t0
    return cr


def expected_document(cr: CaseResult, tolerances: Mapping[str, Tolerance],
                      forced: list[str] | None = None) -> dict[str, Any]:
    """The ``*.expected.json`` of a case's current fit (see the module doc)."""
    fit = cr.fit
    assert fit is not None
    out_of_model = sorted({e for r in cr.references for e in r.out_of_model})
    oom = any(r.expect_unreliable for r in cr.references)
    if forced:
        expect = "forced"
    elif oom:
        expect = "unreliable"
    else:
        expect = "reliable"
    values: dict[str, Any] = {}
    not_stored: list[str] = []
    if expect != "unreliable":
        for k, v in fit.values.items():
            tol = tolerances.get(k)
            if tol is None:
                not_stored.append(k)
                continue
            values[k] = {"value": v if math.isfinite(v) else str(v), **tol.to_dict()}
    else:
        not_stored = sorted(fit.values)
    truth = next((r for r in cr.references if r.kind == "truth"), None)
    return {"ptoid_expected": EXPECTED_FORMAT, "recording": cr.recording.name,
            "model": fit.model, "expect": expect, "success": fit.success,
            "reliable": fit.reliable, "message": fit.message, "warnings": fit.warnings,
            "forced": bool(forced), "forced_reasons": list(forced or []),
            "out_of_model": out_of_model, "values": values,
            "tolerance_rule": "|fit - value| <= max(rel*|value|, abs)",
            "not_stored": sorted(not_stored),
            "truth": truth.source.name if truth else None,
            "notes": [n for r in cr.references for n in r.notes if r.kind == "truth"],
            "written_utc": dt.datetime.now(dt.UTC).isoformat(),
            "written_by": "ptoid regress --update" + (" --force" if forced else "")}


def write_expected(cr: CaseResult, tolerances: Mapping[str, Tolerance] | None = None,
                   forced: list[str] | None = None) -> Path:
    """Write ``RECORDING.expected.json`` from a case's current fit."""
    doc = expected_document(cr, tolerances if tolerances is not None else DEFAULT_TOLERANCES,
                            forced)
    path = cr.recording.with_name(cr.recording.name + EXPECTED)
    write_text(path, json.dumps(doc, indent=1, allow_nan=False))
    return path


def refusal_line(cr: CaseResult) -> str:
    """The one-line refusal of ``--update`` for a case that fails."""
    return (f"refused {cr.recording.name}: " + "; ".join(cr.reasons())
            + " (not stored; --force stores it marked as forced)")


def run_regress(dirs: Iterable[str | os.PathLike[str]], *,
                tolerances: Mapping[str, Tolerance] | None = None,
                overrides: Mapping[str, Tolerance] | None = None, reference: str = "auto",
                signals: str | None = None, update: bool = False, force: bool = False,
                workers: int = 1) -> list[CaseResult]:
    """Fit every case of ``dirs`` and compare it with its references.

    ``tolerances``: the defaults (for the truth, and for expected values without a stored
    tolerance; default :data:`DEFAULT_TOLERANCES`); ``overrides``: tolerances that win over
    the stored ones too (``--tolerance``). ``reference``: ``auto`` (the truth where there
    is one, and the expected file where there is one: both must hold), ``truth`` or
    ``expected``. ``update``: compare with the truth only (where there is one) and write
    each case's ``*.expected.json`` when the case passes, or whatever it gives with
    ``force``; ``CaseResult.stored`` says what happened.
    """
    if reference not in ("auto", "truth", "expected"):
        raise RegressError(f"unknown reference {reference!r}; choose auto, truth or expected")
    if update and reference == "expected":
        raise RegressError("--update compares with the truth (where there is one); "
                           "--reference expected cannot be used with it")
    defaults = dict(tolerances if tolerances is not None else DEFAULT_TOLERANCES)
    over = dict(overrides or {})
    jobs: list[tuple[Path, list[Reference]]] = []
    for rec, t, e in find_cases(list(dirs), reference):
        if update:
            # the truth when there is one; else the old baseline gives the model and, for an
            # out-of-model case, the verdict expected (its values are not compared)
            if t is not None:
                refs = [t]
            else:
                assert e is not None
                refs = [Reference(e.recording, "expected", e.source, e.model, {}, {},
                                  "unreliable" if e.expect_unreliable else "reliable",
                                  e.out_of_model, e.notes)]
        elif reference == "truth":
            refs = [t] if t else []
        elif reference == "expected":
            refs = [e] if e else []
        else:
            refs = [r for r in (t, e) if r is not None]
        jobs.append((rec, refs))
    if workers > 1 and len(jobs) > 1:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(min(workers, len(jobs)),
                                 mp_context=mp.get_context("spawn")) as ex:
            n = len(jobs)
            results = list(ex.map(run_case, [j[0] for j in jobs], [j[1] for j in jobs],
                                  [over] * n, [defaults] * n, [signals] * n))
    else:
        results = [run_case(rec, refs, over, defaults, signals) for rec, refs in jobs]
    for cr in results:
        if len(cr.references) > 1 and cr.references[0].model != cr.references[1].model:
            cr.notes.append(f"the truth's model {cr.references[0].model} and the expected "
                            f"file's {cr.references[1].model} differ")
    if update:
        store = {**defaults, **over}
        for cr in results:
            if cr.fit is None:
                continue
            if cr.passed:
                write_expected(cr, store)
                cr.stored = "written"
            elif force:
                write_expected(cr, store, forced=cr.reasons())
                cr.stored = "forced"
            else:
                cr.stored = "refused"
    return results


# --------------------------------------------------------------------------- output
def _verdict_text(cr: CaseResult) -> str:
    f = cr.fit
    if f is None:
        return ""
    if f.confident:
        return "fit reliable"
    if any(r.expect_unreliable for r in cr.references):
        return f"fit {f.verdict()} — as expected: out-of-model recording"
    return f"fit {f.verdict()}"


def table_text(results: list[CaseResult]) -> str:
    """The readable table: one line per check, a verdict line per case, a line per error."""
    head = (f"{'recording':<24s} {'ref':<14s} {'model':<16s} {'param':<16s} {'reference':>12s} "
            f"{'fitted':>12s} {'error':>9s} {'tolerance':>12s}  status")
    lines = [head, "-" * len(head)]
    for cr in results:
        name = cr.recording.name
        if cr.error is not None:
            lines.append(f"{name:<24s} {cr.reference.kind:<14s} {cr.reference.model:<16s} "
                         f"ERROR: {cr.error}")
            continue
        for c in cr.checks:
            fitted = f"{c.fitted:12.6g}" if c.fitted is not None else f"{'—':>12s}"
            lines.append(f"{name:<24s} {c.source:<14s} {str(cr.model):<16s} "
                         f"{c.name:<16s} {c.reference:12.6g} {fitted} {c.error_text():>9s} "
                         f"{c.tolerance.text():>12s}  {'ok' if c.passed else 'REGRESSION'}")
        kinds = "+".join(r.kind for r in cr.references)
        verdict = _verdict_text(cr)
        for why in cr.failures:
            lines.append(f"{name:<24s} {kinds:<14s} {str(cr.model):<16s} FAIL: {why}")
        status = cr.status
        line = f"{name:<24s} {kinds:<14s} {str(cr.model):<16s} {verdict}"
        if not cr.checks and not cr.failures and status == "ok":
            line += " (no parameter with a tolerance)"
        bad = [f"{c.name} ({c.source})" for c in cr.checks if not c.passed]
        if status == "FAIL":
            status += ": " + ", ".join(bad + (["verdict"] if cr.failures else []))
        lines.append(f"{line}  => {status}" + (f" [stored: {cr.stored}]" if cr.stored else ""))
    n_fail = sum(not r.passed for r in results)
    n_unrel = sum(r.passed and r.unreliable for r in results)
    lines.append(f"{len(results)} recording(s), {len(results) - n_fail} passed, "
                 f"{n_fail} failed" + (f"; {n_unrel} of the passes unreliable as expected"
                                       if n_unrel else ""))
    return "\n".join(lines)


def junit_xml(results: list[CaseResult], suite: str = "ptoid.regress") -> str:
    """JUnit XML: one ``testcase`` per recording (a ``status`` property: ok, unreliable,
    FAIL, ERROR), a ``failure`` listing the reasons, an ``error`` when the fit failed."""
    fails = sum(1 for r in results if r.error is None and not r.passed)
    errs = sum(1 for r in results if r.error is not None)
    ts = ET.Element("testsuite", name=suite, tests=str(len(results)), failures=str(fails),
                    errors=str(errs), skipped="0",
                    time=f"{sum(r.seconds for r in results):.3f}",
                    timestamp=dt.datetime.now(dt.UTC).isoformat(timespec="seconds"))
    for r in results:
        tc = ET.SubElement(ts, "testcase", classname=f"{suite}.{r.recording.parent.name}",
                           name=r.recording.name, time=f"{r.seconds:.3f}")
        props = ET.SubElement(tc, "properties")
        ET.SubElement(props, "property", name="status", value=r.status)
        if r.fit is not None:
            ET.SubElement(props, "property", name="fit", value=r.fit.verdict())
        detail = [f"status: {r.status}"]
        detail += [f"reference: {ref.source.name} ({ref.kind}), model {ref.model}, expect "
                   f"{ref.expect}" for ref in r.references]
        if r.fit is not None:
            detail.append(_verdict_text(r))
        detail += [f"note: {n}" for n in r.notes]
        detail += [f"{c.name}: {c.source} {c.reference:.6g}, fitted "
                   f"{c.fitted if c.fitted is None else format(c.fitted, '.6g')}, "
                   f"tolerance {c.tolerance.text()}: {'ok' if c.passed else 'REGRESSION'}"
                   for c in r.checks]
        detail += [f"FAIL: {f}" for f in r.failures]
        if r.error is not None:
            ET.SubElement(tc, "error", message=r.error, type="FitError").text = \
                "\n".join(detail)
        elif not r.passed:
            ET.SubElement(tc, "failure", message="; ".join(r.reasons()),
                          type="Regression").text = "\n".join(detail)
        ET.SubElement(tc, "system-out").text = "\n".join(detail)
    ET.indent(ts)
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(ts, encoding="unicode")
