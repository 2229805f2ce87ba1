"""``FitResult.report()`` lists parameters, not the model's structure flag."""

from __future__ import annotations

from pathlib import Path

from ident.fit import fit
from pipelines.recordings.ingest import ingest

DATA = Path(__file__).resolve().parents[2] / "data" / "synthetic"


def _report(name: str, model: str) -> str:
    table = ingest(DATA / f"{name}.blf", DATA / f"{name}.blf.signals.toml").table
    return fit(table, model, operating_point=False).report()


def test_backlash_report_has_no_overrun_flag() -> None:
    text = _report("backlash", "backlash")
    assert "overrun" not in text
    assert "backlash " in text and "total play" in text


def test_overrun_report_says_the_clutch_is_there_and_pitch_is_infinite() -> None:
    text = _report("overrun", "overrun")
    lines = text.splitlines()
    assert "    overrun clutch present" in lines
    assert not any(x.strip().startswith("overrun ") and "=" in x for x in lines)
    pitch = next(x for x in lines if x.strip().startswith("pitch"))
    assert "∞" in pitch and "inf" not in pitch
