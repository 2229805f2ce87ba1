"""The committed ``data/synthetic`` recordings are regression tests: their fits must match the
``*.expected.json`` stored beside them (``ptoid regress``), and the truth where the candidate
models cover the recording (every case but the Hooke's joint, which no model represents)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from pipelines.cli.main import main

DATA = Path(__file__).resolve().parents[2] / "data" / "synthetic"


def test_committed_recordings_match_their_expected_results(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    junit = tmp_path / "regress.xml"
    assert main(["regress", str(DATA), "--reference", "expected", "--junit", str(junit)]) == 0
    root = ET.parse(junit).getroot()
    cases = root.findall(".//testcase")
    assert len({c.get("classname", "") + c.get("name", "") for c in cases}) >= 12
    assert not root.findall(".//failure")
    assert "12 recording(s), 12 passed" in capsys.readouterr().out


def test_committed_recordings_match_the_truth_except_hooke(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    folder = tmp_path / "syn"
    folder.mkdir()
    for p in DATA.iterdir():
        if p.is_file() and not p.name.startswith("hooke") and not p.name.endswith(
                ".expected.json"):
            (folder / p.name).write_bytes(p.read_bytes())
    (tmp_path / "dbc").mkdir()
    dbc = DATA.parent / "dbc" / "ptoid_synthetic.dbc"
    (tmp_path / "dbc" / dbc.name).write_bytes(dbc.read_bytes())
    assert main(["regress", str(folder), "--reference", "truth"]) == 0
    assert "10 recording(s), 10 passed" in capsys.readouterr().out
