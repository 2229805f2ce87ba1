"""End to end: every committed synthetic recording ingests to the simulated truth.

Each ``data/synthetic/*`` recording is ingested through its ``*.signals.toml``; the table is
compared with a fresh simulation of its driveline file (``data/synthetic/configs``), aligned on
the absolute start time. The sensors add Gaussian noise (σ stated in the truth file) and
quantise to the DBC resolution, so the RMS difference must stay within a small multiple of σ
(3×: noise, quantisation, CAN jitter and resampling together).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pipelines.config import load_config
from pipelines.recordings.ingest import ingest
from sim.simulate import simulate

DATA = Path(__file__).resolve().parents[2] / "data" / "synthetic"
RECORDINGS = sorted(p for p in DATA.iterdir() if p.name.endswith(".signals.toml"))


@pytest.mark.parametrize("smap", RECORDINGS, ids=lambda p: p.name.removesuffix(".signals.toml"))
def test_recording_ingests_to_the_truth(smap: Path) -> None:
    rec = DATA / smap.name.removesuffix(".signals.toml")
    truth = json.loads((DATA / (rec.name + ".truth.json")).read_text())
    res = ingest(rec, smap)
    tab = res.table
    assert res.report.rate_hz == pytest.approx(1000.0)
    cfg = load_config(DATA / "configs" / Path(truth["config_source"]).name)
    sim = simulate(cfg.driveline, cfg.excitation, truth["duration"], rate=10_000).frame
    t = tab.time.to_numpy() + (tab.attrs["start_time_ns"] - truth["start_ns"]) / 1e9
    noise = truth["sensors"]["noise"]
    for ch in ("torque", "speed_in", "speed_out", "load_torque"):
        if ch not in tab:
            continue
        valid = tab[f"valid_{ch}"].to_numpy()
        assert valid.mean() > 0.99, f"{ch}: too few valid samples"
        ref = np.interp(t[valid], sim.time.to_numpy(), sim[ch].to_numpy())
        rms = float(np.sqrt(np.mean((tab[ch].to_numpy()[valid] - ref) ** 2)))
        assert truth["sensors"]["noise_units"][ch] in ("N·m", "rad/s")  # SI, as compared
        sigma = noise[ch]
        assert rms < 3 * sigma + 1e-9, f"{ch}: rms {rms:.4g} vs noise {sigma:.4g}"
