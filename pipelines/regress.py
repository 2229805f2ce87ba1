"""Regression tests on recordings with known answers: ``ptoid regress DIR…``.

Every recording in the folders that has a ``RECORDING.truth.json`` (written by ``ptoid
simulate`` / ``ptoid synth``) or a ``RECORDING.expected.json`` (written by ``ptoid regress
--update`` from the current results) is ingested through its ``RECORDING.signals.toml`` and
fitted with the reference's model and inertias; the fitted parameters and natural frequency
are compared with the reference within stated tolerances.

Default tolerances (issue 4): ``k`` 2 %, ``c`` 10 %, ``backlash`` and ``freeplay`` 10 % or
0.002 rad (whichever is larger), ``slip_torque`` 3 %, natural frequency ``fn`` 1 %. A
comparison passes when ``|fit − ref| ≤ max(rel·|ref|, abs)``.

Truth names (``*.truth.json``): ``driveline.two_inertia`` gives ``k``, ``c``, ``I1``, ``I2``
and ``natural_frequency_hz`` (→ ``fn``); the measured shaft's ``elements`` give
``backlash.gap_referred`` (→ ``backlash``, the half-width γ0), ``freeplay.gap_referred`` (→
``freeplay``), ``slip.torque_referred`` (→ ``slip_torque``), ``hardening.k1`` (→ ``k1``) and
the model (element set). Elements the fit has no model of (a Hooke joint) are fitted as
``linear`` and noted.
"""

from __future__ import annotations

import datetime as dt
import json
import math
import os
import time
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pipelines.batch.files import write_text
from sim.errors import PtoidError

TRUTH = ".truth.json"
EXPECTED = ".expected.json"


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


DEFAULT_TOLERANCES: dict[str, Tolerance] = {
    "k": Tolerance(0.02),
    "c": Tolerance(0.10),
    "backlash": Tolerance(0.10, 0.002),
    "freeplay": Tolerance(0.10, 0.002),
    "slip_torque": Tolerance(0.03),
    "fn": Tolerance(0.01),
}
ALIASES = {"natural_frequency": "fn", "natural_frequency_hz": "fn", "free_play": "freeplay",
           "slip": "slip_torque", "stiffness": "k", "damping": "c"}


def parse_tolerances(items: Iterable[str]) -> dict[str, Tolerance]:
    """``name=rel`` or ``name=rel:abs`` (rel as a fraction, or with ``%``) over the
    defaults."""
    tol = dict(DEFAULT_TOLERANCES)
    for item in items:
        name, sep, val = item.partition("=")
        name = ALIASES.get(name.strip(), name.strip())
        if not sep or not name:
            raise RegressError(f"--tolerance: expected NAME=REL or NAME=REL:ABS, e.g. k=0.02 "
                               f"or backlash=10%:0.002, found {item!r}")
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


# --------------------------------------------------------------------------- references
@dataclass
class Reference:
    """What one recording should give."""

    recording: Path
    kind: str  # "truth" or "expected"
    source: Path
    model: str
    values: dict[str, float]
    inertias: tuple[float, float] | None = None
    notes: list[str] = field(default_factory=list)


def truth_reference(path: Path) -> Reference:
    """The reference of a ``*.truth.json`` (names above)."""
    doc = json.loads(path.read_text(encoding="utf-8"))
    rec = path.with_name(path.name[: -len(TRUTH)])
    dl = doc.get("driveline") or {}
    ti = dl.get("two_inertia") or {}
    shafts = dl.get("shafts") or []
    measured = dl.get("measured_shaft")
    shaft = next((s for s in shafts if s.get("name") == measured), shafts[0] if shafts else {})
    el = shaft.get("elements") or {}
    values: dict[str, float] = {}
    for name in ("k", "c"):
        if ti.get(name) is not None:
            values[name] = float(ti[name])
    if ti.get("natural_frequency_hz") is not None:
        values["fn"] = float(ti["natural_frequency_hz"])
    notes: list[str] = []

    def ref(e: dict[str, Any], *keys: str) -> float | None:
        for k in keys:
            if e.get(k) is not None:
                return float(e[k])
        return None

    model = "linear"
    if "freeplay" in el:
        model = "freeplay-overrun"
        v = ref(el["freeplay"], "gap_referred", "gap")
        if v is not None:
            values["freeplay"] = v
    elif "backlash" in el:
        model = "backlash"
        v = ref(el["backlash"], "gap_referred", "gap")
        if v is not None:
            values["backlash"] = v
    elif "slip" in el:
        model = "slip"
        v = ref(el["slip"], "torque_referred", "torque")
        if v is not None:
            values["slip_torque"] = v
    elif "overrun" in el:
        model = "overrun"
    elif "hardening" in el:
        model = "hardening"
        v = ref(el["hardening"], "k1_referred", "k1")
        if v is not None:
            values["k1"] = v
    other = sorted(set(el) - {"freeplay", "backlash", "slip", "overrun", "hardening"})
    if other:
        notes.append(f"element(s) {', '.join(other)} not modelled by the fit: fitted as "
                     f"{model}")
    inertias = ((float(ti["I1"]), float(ti["I2"])) if ti.get("I1") and ti.get("I2") else None)
    return Reference(rec, "truth", path, model, values, inertias, notes)


def expected_reference(path: Path) -> Reference:
    """The reference of a ``*.expected.json`` written by ``--update``."""
    doc = json.loads(path.read_text(encoding="utf-8"))
    rec = path.with_name(path.name[: -len(EXPECTED)])
    inert = doc.get("inertias")
    return Reference(rec, "expected", path, str(doc["model"]),
                     {k: float(v) for k, v in doc["values"].items() if v is not None},
                     (float(inert[0]), float(inert[1])) if inert else None,
                     list(doc.get("notes", [])))


def find_cases(dirs: Iterable[str | os.PathLike[str]], reference: str = "auto"
               ) -> list[tuple[Path, Reference | None, Reference | None]]:
    """(recording, truth, expected) for every recording of ``dirs`` with a reference."""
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
    """One parameter of one recording."""

    name: str
    reference: float
    fitted: float | None
    tolerance: Tolerance

    @property
    def error(self) -> float | None:
        """Relative error (absolute when the reference is 0)."""
        if self.fitted is None or not math.isfinite(self.fitted):
            return None
        d = self.fitted - self.reference
        return d / abs(self.reference) if self.reference else d

    @property
    def passed(self) -> bool:
        """Within the tolerance."""
        if self.fitted is None or not math.isfinite(self.fitted):
            return False
        return abs(self.fitted - self.reference) <= self.tolerance.limit(self.reference)


@dataclass
class CaseResult:
    """One recording's fit against its reference."""

    recording: Path
    reference: Reference
    checks: list[Check] = field(default_factory=list)
    error: str | None = None
    model: str | None = None
    fitted: dict[str, float] = field(default_factory=dict)
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        """No error and every check within tolerance."""
        return self.error is None and all(c.passed for c in self.checks)


def fit_recording(rec: Path, ref: Reference, signals: str | None = None,
                  model: str | None = None) -> tuple[str, dict[str, float], list[str]]:
    """Ingest and fit one recording as the reference says; (model, values incl. fn, notes)."""
    from ident.fit import fit
    from pipelines.batch.inputs import sidecar_map
    from pipelines.batch.job import trim_edges
    from pipelines.ingest import ingest
    from sim.driveline import two_inertia

    smap = signals or sidecar_map(rec)
    if smap is None:
        raise RegressError(f"no channel map for {rec.name}: put {rec.name}.signals.toml next "
                           "to it or give --signals")
    if not rec.is_file():
        raise RegressError(f"{rec}: the recording of {ref.source.name} is missing")
    table = trim_edges(ingest(rec, smap).table)
    m = model or ref.model
    dl = None
    if ref.inertias is not None:
        dl = two_inertia(ref.inertias[0], ref.inertias[1], ref.values.get("k", 1.0),
                         ref.values.get("c", 0.0))
    res = fit(table, m, driveline=dl, operating_point=False)
    notes = [] if res.success else [f"fit not converged: {res.message}"]
    values = {k: float(p.value) for k, p in res.parameters.items()}
    if res.natural_frequencies:
        values["fn"] = float(res.natural_frequencies[0])
    return res.model, values, notes


def run_case(rec: Path, ref: Reference, tolerances: dict[str, Tolerance],
             signals: str | None = None) -> CaseResult:
    """Fit one recording and compare with ``ref``."""
    t0 = time.perf_counter()
    cr = CaseResult(rec, ref, notes=list(ref.notes))
    try:
        cr.model, cr.fitted, notes = fit_recording(rec, ref, signals)
        cr.notes += notes
    except Exception as exc:  # a failing fit is a failed case, not a crash
        from pipelines.batch.job import error_message

        cr.error = error_message(exc)
    else:
        for name, v in ref.values.items():
            tol = tolerances.get(name)
            if tol is not None:
                cr.checks.append(Check(name, v, cr.fitted.get(name), tol))
    cr.seconds = time.perf_counter() - t0
    return cr


def write_expected(cr: CaseResult) -> Path:
    """``RECORDING.expected.json`` from a case's current fit."""
    # non-finite values (an overrun clutch's infinite pitch) as strings: float() reads them
    keep = {k: (v if math.isfinite(v) else str(v)) for k, v in cr.fitted.items()
            if not k.startswith("twist_")}
    doc = {"ptoid_expected": 1, "recording": cr.recording.name, "model": cr.model,
           "values": keep,
           "inertias": list(cr.reference.inertias) if cr.reference.inertias else None,
           "notes": cr.reference.notes,
           "written_utc": dt.datetime.now(dt.UTC).isoformat(),
           "written_by": "ptoid regress --update"}
    path = cr.recording.with_name(cr.recording.name + EXPECTED)
    write_text(path, json.dumps(doc, indent=1, allow_nan=False))
    return path


def run_regress(dirs: Iterable[str | os.PathLike[str]], *, tolerances: dict[str, Tolerance]
                | None = None, reference: str = "auto", signals: str | None = None,
                update: bool = False, workers: int = 1) -> list[CaseResult]:
    """Fit every case of ``dirs`` and compare it with its reference (``auto``: the
    ``*.expected.json`` when there is one, else the truth). ``update``: write each case's
    ``*.expected.json`` from the current fit after comparing."""
    if reference not in ("auto", "truth", "expected"):
        raise RegressError(f"unknown reference {reference!r}; choose auto, truth or expected")
    tol = tolerances if tolerances is not None else dict(DEFAULT_TOLERANCES)
    cases = find_cases(list(dirs), "truth" if update and reference == "auto" else reference)
    jobs = []
    for rec, t, e in cases:
        if update:
            ref = t or e
        elif reference == "truth":
            ref = t
        elif reference == "expected":
            ref = e
        else:
            ref = e or t
        assert ref is not None
        jobs.append((rec, ref))
    if workers > 1 and len(jobs) > 1:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(min(workers, len(jobs)),
                                 mp_context=mp.get_context("spawn")) as ex:
            results = list(ex.map(run_case, [j[0] for j in jobs], [j[1] for j in jobs],
                                  [tol] * len(jobs), [signals] * len(jobs)))
    else:
        results = [run_case(rec, ref, tol, signals) for rec, ref in jobs]
    if update:
        for cr in results:
            if cr.error is None:
                write_expected(cr)
    return results


# --------------------------------------------------------------------------- output
def table_text(results: list[CaseResult]) -> str:
    """The readable table: one line per check, a line per error."""
    head = (f"{'recording':<26s} {'ref':<8s} {'model':<16s} {'param':<12s} {'reference':>12s} "
            f"{'fitted':>12s} {'error':>9s} {'tolerance':>12s}  status")
    lines = [head, "-" * len(head)]
    for cr in results:
        name = cr.recording.name
        if cr.error is not None:
            lines.append(f"{name:<26s} {cr.reference.kind:<8s} {cr.reference.model:<16s} "
                         f"ERROR: {cr.error}")
            continue
        for c in cr.checks:
            err = f"{100 * c.error:+.2f}%" if c.error is not None and c.reference else (
                f"{c.error:+.3g}" if c.error is not None else "—")
            fitted = f"{c.fitted:12.6g}" if c.fitted is not None else f"{'—':>12s}"
            lines.append(f"{name:<26s} {cr.reference.kind:<8s} {str(cr.model):<16s} "
                         f"{c.name:<12s} {c.reference:12.6g} {fitted} {err:>9s} "
                         f"{c.tolerance.text():>12s}  {'ok' if c.passed else 'REGRESSION'}")
        if not cr.checks:
            lines.append(f"{name:<26s} {cr.reference.kind:<8s} {str(cr.model):<16s} "
                         "(no parameter with a tolerance)")
    n_fail = sum(not r.passed for r in results)
    lines.append(f"{len(results)} recording(s), {len(results) - n_fail} passed, "
                 f"{n_fail} failed")
    return "\n".join(lines)


def junit_xml(results: list[CaseResult], suite: str = "ptoid.regress") -> str:
    """JUnit XML: one ``testcase`` per recording, a ``failure`` listing the parameters
    outside their tolerance, an ``error`` when the fit failed."""
    fails = sum(1 for r in results if r.error is None and not r.passed)
    errs = sum(1 for r in results if r.error is not None)
    ts = ET.Element("testsuite", name=suite, tests=str(len(results)), failures=str(fails),
                    errors=str(errs), skipped="0",
                    time=f"{sum(r.seconds for r in results):.3f}",
                    timestamp=dt.datetime.now(dt.UTC).isoformat(timespec="seconds"))
    for r in results:
        tc = ET.SubElement(ts, "testcase", classname=f"{suite}.{r.recording.parent.name}",
                           name=r.recording.name, time=f"{r.seconds:.3f}")
        detail = [f"reference: {r.reference.source.name} ({r.reference.kind}), model "
                  f"{r.reference.model}"] + [f"note: {n}" for n in r.notes]
        detail += [f"{c.name}: reference {c.reference:.6g}, fitted "
                   f"{c.fitted if c.fitted is None else format(c.fitted, '.6g')}, "
                   f"tolerance {c.tolerance.text()}: {'ok' if c.passed else 'REGRESSION'}"
                   for c in r.checks]
        if r.error is not None:
            ET.SubElement(tc, "error", message=r.error, type="FitError").text = \
                "\n".join(detail)
        elif not r.passed:
            bad = [c.name for c in r.checks if not c.passed]
            ET.SubElement(tc, "failure", message=f"outside tolerance: {', '.join(bad)}",
                          type="Regression").text = "\n".join(detail)
        ET.SubElement(tc, "system-out").text = "\n".join(detail)
    ET.indent(ts)
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(ts, encoding="unicode")
