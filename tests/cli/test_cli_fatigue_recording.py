"""``ptoid fatigue`` on a CAN recording through its channel map (the ingestion path)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ident import fatigue as F
from pipelines.cli.main import main
from pipelines.recordings.ingest import ingest

DATA = Path(__file__).resolve().parents[2] / "data" / "synthetic"


def test_fatigue_of_a_blf_equals_counting_the_ingested_torque(tmp_path) -> None:  # type: ignore[no-untyped-def]
    rec = DATA / "backlash.blf"
    smap = DATA / "backlash.blf.signals.toml"
    out = tmp_path / "f.json"
    assert main(["fatigue", str(rec), "--signals", str(smap), "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    tq = ingest(rec, smap).table.torque.to_numpy()
    tq = tq[np.isfinite(tq)]  # the ends where a channel has not started are NaN
    gate = F.noise_gate(tq)  # the default: the channel's own noise gate, stated
    assert data["gate"]["hysteresis"] == pytest.approx(gate.hysteresis, rel=1e-12)
    ref = F.rainflow(tq, hysteresis=gate.hysteresis)
    assert data["total_count"] == float(np.sum(ref.count))
    assert 5 <= data["total_count"] <= 20  # a 3 s record of a few load cycles
    assert data["max_range_Nm"] == float(np.max(tq) - np.min(tq))  # largest range = max − min
    assert data["n_samples"] == tq.size
