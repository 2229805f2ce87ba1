"""``ptoid fatigue`` through pipelines.cli.main.main."""

import json

import numpy as np
import pandas as pd
import pytest

from ident import fatigue as F
from pipelines.cli.main import main


@pytest.fixture
def table(tmp_path):
    t = np.arange(4000) * 1e-3
    tq = 500 + 80 * np.cumsum(np.random.default_rng(2).standard_normal(4000))
    df = pd.DataFrame({"time": t, "torque [N·m]": tq})
    df.to_csv(tmp_path / "run.csv", index=False)
    df.to_parquet(tmp_path / "run.parquet")
    return tmp_path, tq


@pytest.mark.parametrize("name", ["run.csv", "run.parquet"])
def test_report_matches_library(table, name):
    d, tq = table
    out = d / "o.json"
    sn = d / "c.toml"
    sn.write_text('[sn_curve]\nquantity = "range"\ns_knee = 400.0\nn_knee = 2e6\nk1 = 5.0\n'
                  '[damage]\nminer = "haibach"\n')
    rc = main(["fatigue", str(d / name), "--json", str(out), "--csv", str(d / "c.csv"),
               "--plot", str(d / "f.png"), "--m", "3,5", "--sn", str(sn)])
    assert rc == 0
    rep = json.loads(out.read_text())
    # the default gate is the channel's noise gate, stated in the report
    gate = F.noise_gate(tq)
    assert rep["hysteresis_Nm"] == pytest.approx(gate.hysteresis, rel=1e-12)
    c = F.rainflow(tq, np.arange(4000) * 1e-3, hysteresis=gate.hysteresis)
    assert rep["total_count"] == c.total_count
    neq = rep["del"]["n_eq"]
    assert neq == pytest.approx(3.999, rel=1e-12)  # duration in s
    assert rep["del"]["values_Nm"]["m=3"] == pytest.approx(
        F.damage_equivalent_load(c, 3, neq), rel=1e-12)  # CSV round trip of floats is exact
    assert rep["damage"]["total"] > 0
    assert len(pd.read_csv(d / "c.csv")) == len(c)
    assert (d / "f.png").stat().st_size > 10_000


def test_recording_needs_a_channel_map(tmp_path, capsys):
    (tmp_path / "x.blf").write_bytes(b"")
    assert main(["fatigue", str(tmp_path / "x.blf"), "--json", str(tmp_path / "o.json")]) == 2
    err = capsys.readouterr().err
    assert "needs a channel map" in err and "--signals" in err and "Traceback" not in err


def test_missing_channel(table, capsys):
    d, _ = table
    assert main(["fatigue", str(d / "run.csv"), "--channel", "T_pto", "--json",
                 str(d / "o.json")]) == 2
    assert "no column 'T_pto'" in capsys.readouterr().err


def test_non_numeric_and_constant_channel(tmp_path, capsys):
    pd.DataFrame({"time": [0, 1, 2], "torque [N·m]": ["1", "x", "3"]}).to_csv(tmp_path / "a.csv")
    assert main(["fatigue", str(tmp_path / "a.csv"), "--json", str(tmp_path / "o.json")]) == 2
    assert "not numeric: row 1" in capsys.readouterr().err
    pd.DataFrame({"time": [0, 1, 2], "torque [N·m]": [5.0, 5, 5]}).to_csv(tmp_path / "b.csv")
    assert main(["fatigue", str(tmp_path / "b.csv"), "--json", str(tmp_path / "o.json")]) == 2
    assert "constant" in capsys.readouterr().err


def test_nan_channel(tmp_path, capsys):
    # an interior NaN splits the record (the default, as the report); --nan raise stops
    pd.DataFrame({"time": [0, 1, 2, 3, 4, 5], "torque [N·m]": [1.0, 4, None, 3, 1, 5]}).to_csv(
        tmp_path / "n.csv")
    assert main(["fatigue", str(tmp_path / "n.csv"), "--nan", "raise", "--json",
                 str(tmp_path / "o.json")]) == 2
    assert "NaN" in capsys.readouterr().err
    assert main(["fatigue", str(tmp_path / "n.csv"), "--json", str(tmp_path / "o.json")]) == 0
    assert "in 2 segments (NaN runs split the record)" in capsys.readouterr().out


def test_bad_sn_file(table, capsys):
    d, _ = table
    (d / "bad.toml").write_text('[sn_curve]\nquantity = "range"\n')
    assert main(["fatigue", str(d / "run.csv"), "--sn", str(d / "bad.toml"), "--json",
                 str(d / "o.json")]) == 2
    assert "missing key(s)" in capsys.readouterr().err
