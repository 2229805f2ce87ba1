"""The default hysteresis gate (issue 11 item 3): measured from the record, stated, and
counting load cycles instead of sensor noise.

References: signals with known noise SD, known quantisation and a known number of load
cycles (a sine of N periods is N rainflow cycles), and the demo recording of ``ptoid demo``
(60 load cycles in 20 s: the count is flat from 12 to 50 N·m of hysteresis).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ident import fatigue as F
from ident.fatigue.gate import MAX_GATE_SHARE, NOISE_GATE_K
from pipelines.cli.main import main


def _sine(n_periods: int = 60, fs: float = 1000.0, duration: float = 20.0,
          noise: float = 2.0, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(int(duration * fs)) / fs
    x = 200.0 + 300.0 * np.sin(2 * np.pi * n_periods / duration * t)
    return t, x + noise * np.random.default_rng(seed).standard_normal(t.size)


def test_gate_is_six_noise_sds_and_counts_the_load_cycles() -> None:
    t, x = _sine()
    g = F.noise_gate(x)
    assert g.noise_sd == pytest.approx(2.0, rel=0.05)
    assert g.hysteresis == pytest.approx(NOISE_GATE_K * g.noise_sd, rel=1e-12)
    assert g.rule == "noise" and g.resolution == 0.0
    assert "6 × the noise SD 2 N·m measured from the record" in g.describe()
    exact = F.rainflow(x, t).total_count
    gated = F.rainflow(x, t, hysteresis=g.hysteresis).total_count
    assert exact > 2000  # the noise reverses at almost every sample
    assert gated == pytest.approx(60.0, abs=1.0)


def test_gate_of_a_quantised_noise_free_channel_is_two_steps() -> None:
    t = np.arange(5000) / 1000.0
    x = np.round(300.0 * np.sin(2 * np.pi * 2.0 * t) / 0.5) * 0.5  # a 0.5 N·m DBC scale
    g = F.noise_gate(x)
    assert g.resolution == pytest.approx(0.5, rel=1e-9)
    assert g.hysteresis == pytest.approx(1.0, rel=1e-9) and g.rule == "resolution"
    assert F.rainflow(x, t, hysteresis=g.hysteresis).total_count == pytest.approx(10.0, abs=0.5)


def test_gate_is_capped_when_the_record_is_too_slow_to_show_its_noise() -> None:
    # 100 Hz samples of a 10 Hz load: the differences are signal, not noise
    t = np.arange(2000) / 100.0
    x = 100.0 * np.sin(2 * np.pi * 10.0 * t + 0.3) + 50.0 * np.sin(2 * np.pi * 3.3 * t)
    g = F.noise_gate(x)
    assert g.rule == "range"
    assert g.hysteresis == pytest.approx(MAX_GATE_SHARE * float(np.ptp(x)), rel=1e-12)
    assert "sampled too slowly" in g.describe()


def test_gate_ignores_nan_runs() -> None:
    t, x = _sine()
    y = x.copy()
    y[5000:5100] = np.nan
    y[-1] = np.nan
    assert F.noise_gate(y).noise_sd == pytest.approx(F.noise_gate(x).noise_sd, rel=0.02)
    assert F.noise_gate(np.full(10, np.nan)).hysteresis == 0.0


@pytest.fixture
def sine_csv(tmp_path: Path) -> Path:
    t, x = _sine()
    p = tmp_path / "run.csv"
    pd.DataFrame({"time": t, "torque [N·m]": x}).to_csv(p, index=False)
    return p


def test_cli_default_gate_is_stated_and_json_is_optional(sine_csv: Path,
                                                         capsys: pytest.CaptureFixture[str]
                                                         ) -> None:
    assert main(["fatigue", str(sine_csv)]) == 0
    out = capsys.readouterr().out
    assert "60.5 cycles" in out and "hysteresis gate 12" in out and "noise SD" in out
    j = sine_csv.with_suffix(".json")
    assert main(["fatigue", str(sine_csv), "--json", str(j)]) == 0
    rep = json.loads(j.read_text())
    assert rep["total_count"] == pytest.approx(60.0, abs=1.0)
    assert rep["gate"]["rule"] == "noise" and rep["hysteresis_Nm"] == rep["gate"]["hysteresis"]
    assert main(["fatigue", str(sine_csv), "--hysteresis", "0", "--json", str(j)]) == 0
    assert json.loads(j.read_text())["total_count"] > 2000
    assert main(["fatigue", str(sine_csv), "--hysteresis", "-1"]) == 2
    assert "--hysteresis must be a number ≥ 0" in capsys.readouterr().err


def test_cli_prints_damage_with_an_sn_curve(sine_csv: Path, tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    sn = tmp_path / "c.toml"
    sn.write_text('[sn_curve]\nquantity = "range"\ns_knee = 400.0\nn_knee = 2e6\nk1 = 5.0\n')
    j = tmp_path / "o.json"
    assert main(["fatigue", str(sine_csv), "--sn", str(sn), "--json", str(j)]) == 0
    total = json.loads(j.read_text())["damage"]["total"]
    assert f"Miner damage {total:.3g} (the S-N curve as stated" in capsys.readouterr().out


def test_a_miner_rule_with_a_cutoff_is_an_error(sine_csv: Path, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    sn = tmp_path / "c.toml"
    sn.write_text('[sn_curve]\nquantity = "range"\ns_knee = 400.0\nn_knee = 2e6\nk1 = 5.0\n'
                  's_cutoff = 100.0\n[damage]\nminer = "haibach"\n')
    assert main(["fatigue", str(sine_csv), "--sn", str(sn)]) == 2
    err = capsys.readouterr().err
    assert "c.toml" in err and "miner = 'haibach' replaces the curve below the knee" in err
    assert "s_cutoff = 100 would be ignored" in err and "Traceback" not in err


def test_the_demo_counts_its_load_cycles(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                         ) -> None:
    """The issue's acceptance: the demo recording's count is about 60-70 load cycles by
    default, with the gate stated (it was 3627.5 with every noise reversal)."""
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    line = next(ln for ln in text.splitlines() if "cycles, max range" in ln)
    count = float(line.split("cycles")[0])
    assert 55.0 <= count <= 70.0, line
    assert count == 60.0  # the README's figure
    assert "cycles counted with the hysteresis gate 11.5 N·m" in text and "noise SD" in text
    assert main(["fatigue", str(out / "demo.blf"), "--hysteresis", "0"]) == 0
    assert "3627.5 cycles" in capsys.readouterr().out
