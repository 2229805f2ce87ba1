"""``ptoid regress`` over the committed synthetic recordings.

The truth comparison is asserted for the cases whose fit meets the issue-4 tolerances today
(linear, backlash, free play + overrun); every case is regressed against the
``*.expected.json`` baseline written by ``--update`` from the current fit, and a baseline
moved outside the tolerance is caught (the check can fail).
"""

from __future__ import annotations

import json
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from _batch_data import DBC, SYN

from pipelines.cli.main import main
from pipelines.regress import (
    DEFAULT_TOLERANCES,
    Tolerance,
    parse_tolerances,
    run_regress,
    truth_reference,
)

#: cases whose fit meets the truth within the default tolerances
TRUTH_PASSES = ("linear.blf", "linear.mcap", "backlash.blf", "backlash.asc",
                "freeplay-overrun.log", "freeplay-overrun.mcap")


@pytest.fixture(scope="module")
def syn(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of data/synthetic (recordings, sidecars) and data/dbc."""
    root = tmp_path_factory.mktemp("regress")
    shutil.copytree(DBC, root / "dbc")
    d = root / "synthetic"
    d.mkdir()
    for f in SYN.iterdir():
        if f.is_file():
            shutil.copy2(f, d / f.name)
    return d


def test_truth_names() -> None:
    r = truth_reference(SYN / "backlash.blf.truth.json")
    assert r.model == "backlash" and set(r.values) == {"k", "c", "fn", "backlash"}
    assert r.values["backlash"] == pytest.approx(0.0261799, rel=1e-5)
    assert r.inertias == pytest.approx((13.62944, 34.0736))
    assert truth_reference(SYN / "slip.blf.truth.json").values["slip_torque"] == 650.0
    assert truth_reference(SYN / "freeplay-overrun.log.truth.json").model == \
        "freeplay-overrun"
    t = parse_tolerances(["k=5%", "backlash=0.2:0.001", "natural_frequency=0.02"])
    assert t["k"] == Tolerance(0.05) and t["backlash"] == Tolerance(0.2, 0.001)
    assert t["fn"] == Tolerance(0.02) and t["c"] == DEFAULT_TOLERANCES["c"]


def test_regress_synthetic(syn: Path, tmp_path: Path,
                           capsys: pytest.CaptureFixture[str]) -> None:
    # --update compares with the truth and writes the baseline
    rc = main(["regress", str(syn), "--update", "--workers", "2",
               "--junit", str(tmp_path / "truth.xml")])
    out = capsys.readouterr().out
    assert rc == 0 and "wrote 12 *.expected.json" in out
    suite = ET.parse(tmp_path / "truth.xml").getroot()
    cases = {tc.get("name"): tc for tc in suite.iter("testcase")}
    assert len(cases) == len(list(SYN.glob("*.truth.json")))
    for name in TRUTH_PASSES:  # the fit meets the truth within the tolerances
        tc = cases[name]
        assert tc.find("failure") is None and tc.find("error") is None, name
        assert "k: reference" in (tc.findtext("system-out") or "")
    assert len(list(syn.glob("*.expected.json"))) == 12

    # every case against its baseline: passes, and the JUnit says so
    junit = tmp_path / "regress.xml"
    rc = main(["regress", str(syn), "--junit", str(junit), "--workers", "2"])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "12 recording(s), 12 passed, 0 failed" in out
    root = ET.parse(junit).getroot()
    assert root.get("tests") == "12" and root.get("failures") == "0"
    assert root.get("errors") == "0"

    # a baseline moved by 5 % in k is a regression (exit 1, a JUnit failure)
    one = tmp_path / "one"
    one.mkdir()
    shutil.copytree(DBC, tmp_path / "dbc")
    for suffix in ("", ".signals.toml", ".expected.json"):
        shutil.copy2(syn / f"linear.blf{suffix}", one / f"linear.blf{suffix}")
    exp = one / "linear.blf.expected.json"
    doc = json.loads(exp.read_text())
    doc["values"]["k"] *= 1.05
    exp.write_text(json.dumps(doc))
    rc = main(["regress", str(one), "--junit", str(tmp_path / "bad.xml")])
    out = capsys.readouterr().out
    assert rc == 1 and "REGRESSION" in out
    bad = ET.parse(tmp_path / "bad.xml").getroot().find("testcase")
    assert bad is not None
    fail = bad.find("failure")
    assert fail is not None and "k" in (fail.get("message") or "")
    # … and passes with a wider stated tolerance
    assert main(["regress", str(one), "--tolerance", "k=0.06"]) == 0
    capsys.readouterr()


def test_regress_truth_selected(syn: Path) -> None:
    res = run_regress([syn], reference="truth", workers=1)
    by = {r.recording.name: r for r in res}
    assert by["linear.blf"].passed and by["linear.blf"].reference.kind == "truth"
    assert {c.name for c in by["linear.blf"].checks} == {"k", "c", "fn"}


def test_regress_nothing_to_test(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["regress", str(tmp_path)]) == 2
    assert "no recording with a .truth.json" in capsys.readouterr().err
    assert main(["regress", str(tmp_path / "missing")]) == 2
    assert main(["regress", str(tmp_path), "--tolerance", "k"]) == 2
