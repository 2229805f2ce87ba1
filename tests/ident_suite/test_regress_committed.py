"""The committed ``data/synthetic`` recordings are regression tests: ``ptoid regress
data/synthetic`` (default ``--reference auto``: the truth and the ``*.expected.json`` beside
each recording, both must hold) must pass, fitted by the default path (the fit finds the
inertias itself). The Hooke's joint recordings are out of model: they pass only while the
fit reports itself unreliable, and the JUnit says so.

Until the reworked fitter reports ``I1``/``I2`` and the natural frequency, and the baselines
are regenerated with ``ptoid regress data/synthetic --update``, this fails: it says what the
fits get wrong.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from pipelines.cli.main import main

DATA = Path(__file__).resolve().parents[2] / "data" / "synthetic"


def test_committed_recordings_match_truth_and_baseline(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    junit = tmp_path / "regress.xml"
    rc = main(["regress", str(DATA), "--junit", str(junit), "--workers", "2"])
    out = capsys.readouterr().out
    root = ET.parse(junit).getroot()
    cases = root.findall(".//testcase")
    assert len({c.get("classname", "") + c.get("name", "") for c in cases}) >= 12
    status = {c.get("name"): {p.get("name"): p.get("value") for p in c.iter("property")}
              ["status"] for c in cases}
    assert status["hooke.blf"] == status["hooke.mcap"] == "unreliable", out
    assert rc == 0, out
    assert not root.findall(".//failure")
    assert "12 recording(s), 12 passed, 0 failed" in out
