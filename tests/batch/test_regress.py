"""``ptoid regress``: the truth first, stored tolerances, reliability verdicts, refusing
baselines that fail their truth.

The logic is tested with a stubbed fit (``pipelines.products.regress.fit_recording`` replaced: the
fitter is being reworked and its numbers move), plus one end-to-end case on a copy of the
linear recording.
"""

from __future__ import annotations

import json
import shutil
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path

import pytest
from _batch_data import SYN, copy_recordings

import pipelines.products.regress as regress
from pipelines.cli.main import main
from pipelines.products.regress import (
    DEFAULT_TOLERANCES,
    FitSummary,
    Reference,
    Tolerance,
    expected_reference,
    parse_overrides,
    parse_tolerances,
    run_regress,
    truth_reference,
)

LINEAR_TRUTH = {"k": 4097.5609756097565, "c": 40.0, "I1": 13.62944, "I2": 34.0736,
                "fn": 3.2651854752295137}


def _case(d: Path, name: str) -> Path:
    """A stand-in recording with the committed truth and sidecar (the fit is stubbed)."""
    d.mkdir(parents=True, exist_ok=True)
    (d / name).write_bytes(b"")
    shutil.copy2(SYN / f"{name}.truth.json", d / f"{name}.truth.json")
    shutil.copy2(SYN / f"{name}.signals.toml", d / f"{name}.signals.toml")
    return d / name


Stub = Callable[..., FitSummary]


def _stub(monkeypatch: pytest.MonkeyPatch, **by_name: FitSummary) -> None:
    """``fit_recording`` returns ``by_name[recording name]``."""
    def fake(rec: Path, ref: Reference, signals: str | None = None,
             model: str | None = None) -> FitSummary:
        return by_name[rec.name]
    monkeypatch.setattr(regress, "fit_recording", fake)


def good(**changes: float) -> FitSummary:
    """A confident linear fit that meets the linear truth (``changes`` move values)."""
    v = {**LINEAR_TRUTH, "overrun": 0.0, "twist_0": 0.01, **changes}
    return FitSummary("linear", v, True, True, "converged")


def test_names_and_tolerances() -> None:
    r = truth_reference(SYN / "backlash.blf.truth.json")
    assert r.model == "backlash" and r.expect == "reliable"
    assert set(r.values) == {"k", "c", "I1", "I2", "fn", "backlash"}
    assert r.values["backlash"] == pytest.approx(0.0261799, rel=1e-5)
    assert r.values["I1"] == pytest.approx(13.62944)
    s = truth_reference(SYN / "slip.blf.truth.json")
    assert s.values["slip_torque"] == 650.0 and s.values["breakaway_torque"] == 750.0
    assert truth_reference(SYN / "freeplay-overrun.log.truth.json").model == \
        "freeplay-overrun"
    h = truth_reference(SYN / "hooke.blf.truth.json")
    assert h.expect_unreliable and h.out_of_model == ["hooke"]
    # the issue-9 defaults
    d = DEFAULT_TOLERANCES
    assert d["k"] == Tolerance(0.01) and d["c"] == Tolerance(0.05)
    assert d["backlash"] == d["freeplay"] == Tolerance(0.05, 0.002)
    assert d["slip_torque"] == Tolerance(0.03) and d["fn"] == Tolerance(0.01)
    assert d["I1"] == d["I2"] == Tolerance(0.05) and d["k1"] == Tolerance(0.10)
    assert "pitch" not in d and "overrun" not in d
    t = parse_tolerances(["k=5%", "backlash=0.2:0.001", "natural_frequency=0.02"])
    assert t["k"] == Tolerance(0.05) and t["backlash"] == Tolerance(0.2, 0.001)
    assert t["fn"] == Tolerance(0.02) and t["c"] == DEFAULT_TOLERANCES["c"]
    assert parse_overrides(["k=2%"]) == {"k": Tolerance(0.02)}


def test_wrong_baseline_fails_and_stored_tolerances_rule(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    d = tmp_path / "rec"
    _case(d, "linear.blf")
    _stub(monkeypatch, **{"linear.blf": good()})
    # a good fit against its truth: the baseline is written with a tolerance per value
    assert main(["regress", str(d), "--update"]) == 0
    out = capsys.readouterr().out
    assert "wrote 1 *.expected.json" in out
    exp = d / "linear.blf.expected.json"
    doc = json.loads(exp.read_text())
    assert doc["ptoid_expected"] == 2 and doc["expect"] == "reliable"
    assert doc["success"] is True and doc["reliable"] is True and doc["warnings"] == []
    assert doc["forced"] is False
    assert set(doc["values"]) == {"k", "c", "I1", "I2", "fn"}
    assert doc["values"]["k"] == {"value": LINEAR_TRUTH["k"], "rel": 0.01, "abs": 0.0}
    assert doc["values"]["fn"]["rel"] == 0.01
    assert {"overrun", "twist_0"} <= set(doc["not_stored"])

    # a wrong baseline (k 5 % off) fails, with the truth fine: exit 1, JUnit failure
    doc["values"]["k"]["value"] *= 1.05
    exp.write_text(json.dumps(doc))
    junit = tmp_path / "bad.xml"
    assert main(["regress", str(d), "--junit", str(junit)]) == 1
    out = capsys.readouterr().out
    assert "REGRESSION" in out and "FAIL: k (expected)" in out
    tc = ET.parse(junit).getroot().find("testcase")
    assert tc is not None
    fail = tc.find("failure")
    assert fail is not None and "k fit 4097.56 vs expected 4302.44" in (fail.get("message") or "")
    # the stored tolerance rules: widened in the file, it passes …
    doc["values"]["k"]["rel"] = 0.06
    exp.write_text(json.dumps(doc))
    assert main(["regress", str(d), "--reference", "expected"]) == 0
    # … and --tolerance overrides the stored one
    assert main(["regress", str(d), "--reference", "expected", "--tolerance", "k=1%"]) == 1
    capsys.readouterr()
    res = run_regress([d], reference="expected")
    assert [c.tolerance for c in res[0].checks if c.name == "k"] == [Tolerance(0.06)]


def test_truth_first_then_expected(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    d = tmp_path / "rec"
    _case(d, "linear.blf")
    bad = good(k=40602.5)  # the fit is wrong, and the baseline agrees with it
    _stub(monkeypatch, **{"linear.blf": bad})
    regress.write_expected(regress.CaseResult(d / "linear.blf", [], fit=bad))
    assert expected_reference(d / "linear.blf.expected.json").values["k"] == 40602.5
    (auto,) = run_regress([d])  # default: the truth too, both must hold
    assert [r.kind for r in auto.references] == ["truth", "expected"]
    assert not auto.passed
    assert [(c.source, c.name) for c in auto.checks if not c.passed] == [("truth", "k")]
    (exp,) = run_regress([d], reference="expected")
    assert exp.passed
    (tru,) = run_regress([d], reference="truth")
    assert not tru.passed and tru.reference.kind == "truth"


def test_update_refuses_failing_fits_unless_forced(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    d = tmp_path / "rec"
    _case(d, "linear.blf")
    _case(d, "backlash.blf")
    unrel = FitSummary("backlash", {**LINEAR_TRUTH, "backlash": 0.02618}, True, False,
                       "converged", ["I1 at its bound"])
    _stub(monkeypatch, **{"linear.blf": good(k=40602.5), "backlash.blf": unrel})
    assert main(["regress", str(d), "--update"]) == 1
    cap = capsys.readouterr()
    lines = [ln for ln in cap.err.splitlines() if "refused" in ln]
    assert len(lines) == 2
    lin = next(ln for ln in lines if "linear.blf" in ln)
    assert "k fit 40602.5 vs truth 4097.56" in lin and "tolerance 1%" in lin
    bl = next(ln for ln in lines if "backlash.blf" in ln)
    assert "unreliable: I1 at its bound" in bl
    assert "refused 2" in cap.out
    assert not list(d.glob("*.expected.json"))

    assert main(["regress", str(d), "--update", "--force"]) == 0
    cap = capsys.readouterr()
    assert "2 forced" in cap.out and "forced linear.blf" in cap.err
    doc = json.loads((d / "linear.blf.expected.json").read_text())
    assert doc["expect"] == "forced" and doc["forced"] is True
    assert "k fit 40602.5 vs truth 4097.56" in doc["forced_reasons"][0]
    assert doc["values"]["k"]["value"] == 40602.5
    assert "--force" in doc["written_by"]
    doc = json.loads((d / "backlash.blf.expected.json").read_text())
    assert doc["reliable"] is False and doc["warnings"] == ["I1 at its bound"]
    # a forced baseline does not hide the truth: the default run still fails
    assert main(["regress", str(d)]) == 1
    capsys.readouterr()
    assert main(["regress", "--force", str(d)]) == 2  # --force needs --update
    capsys.readouterr()


def test_out_of_model_is_reported_unreliable(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    d = tmp_path / "rec"
    _case(d, "hooke.blf")
    unsure = FitSummary("linear", {"k": 40602.5, "c": 0.3}, False, False,
                        "the linear model explains only 21 % of the measured torque")
    _stub(monkeypatch, **{"hooke.blf": unsure})
    junit = tmp_path / "h.xml"
    assert main(["regress", str(d), "--update", "--junit", str(junit)]) == 0
    out = capsys.readouterr().out
    assert "as expected: out-of-model recording  => unreliable" in out
    assert "1 of the passes unreliable as expected" in out
    tc = ET.parse(junit).getroot().find("testcase")
    assert tc is not None and tc.find("failure") is None
    props = {p.get("name"): p.get("value") for p in tc.iter("property")}
    assert props["status"] == "unreliable"
    doc = json.loads((d / "hooke.blf.expected.json").read_text())
    assert doc["expect"] == "unreliable" and doc["values"] == {}
    assert doc["success"] is False and doc["out_of_model"] == ["hooke"]
    assert main(["regress", str(d)]) == 0
    capsys.readouterr()

    # a confident number on the Hooke record is a failure, against truth and baseline
    _stub(monkeypatch, **{"hooke.blf": good(k=40602.5)})
    assert main(["regress", str(d), "--junit", str(junit)]) == 1
    out = capsys.readouterr().out
    assert "fit reported reliable on an out-of-model recording (hooke; truth): k 40602.5 " \
        "vs truth 4097.56" in out
    assert "fit reported reliable on an out-of-model recording (hooke; expected)" in out
    tc = ET.parse(junit).getroot().find("testcase")
    assert tc is not None and tc.find("failure") is not None
    # … and --update refuses to store it
    assert main(["regress", str(d), "--update"]) == 1
    assert "refused hooke.blf: fit reported reliable" in capsys.readouterr().err


def test_end_to_end_linear(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                           capsys: pytest.CaptureFixture[str]) -> None:
    """The real fit on a copy of linear.blf, by the default path (no inertias given)."""
    import importlib

    fitmod = importlib.import_module("ident.fit")  # the module (ident.fit is the function)
    seen: list[object] = []
    real = fitmod.fit

    def spy(table, model="auto", **kw):  # type: ignore[no-untyped-def]
        seen.append(kw.get("driveline"))
        return real(table, model, **kw)

    monkeypatch.setattr(fitmod, "fit", spy)
    d = tmp_path / "syn"
    copy_recordings(d, ("linear.blf",), truth=True)
    (cr,) = run_regress([d], reference="truth")
    assert seen == [None]  # nothing of the truth handed to the fitter
    assert cr.error is None and cr.fit is not None and cr.model == "linear"
    by = {c.name: c for c in cr.checks}
    assert set(by) == {"k", "c", "I1", "I2", "fn"}
    assert by["k"].passed and by["c"].passed, [c.why() for c in cr.checks]
    assert cr.passed == (all(c.passed for c in cr.checks) and cr.fit.confident)
    # --update stores it exactly when it meets its truth
    rc = main(["regress", str(d), "--update"])
    cap = capsys.readouterr()
    exp = d / "linear.blf.expected.json"
    assert (rc == 0) == cr.passed == exp.is_file(), cap.err
    if not cr.passed:
        assert "refused linear.blf:" in cap.err


def test_regress_nothing_to_test(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["regress", str(tmp_path)]) == 2
    assert "no recording with a .truth.json" in capsys.readouterr().err
    assert main(["regress", str(tmp_path / "missing")]) == 2
    assert main(["regress", str(tmp_path), "--tolerance", "k"]) == 2
