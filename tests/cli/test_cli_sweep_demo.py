"""``ptoid sweep`` and ``ptoid demo`` from the command line."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from pipelines.cli.main import main


def test_sweep_writes_csv_json_and_plot(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "sw"
    rc = main(["sweep", "--preset", "table1-540", "--n", "12", "--fmin", "2", "--fmax", "5",
               "--linear-spacing", "--mean", "500", "--amplitude", "100",
               "--csv", str(out) + ".csv", "--json", str(out) + ".json",
               "--plot", str(out) + ".png"])
    assert rc == 0
    df = pd.read_csv(str(out) + ".csv")
    assert set(df.direction) == {"up", "down"} and len(df) == 24
    # linear driveline: the peak torque amplitude sits at the grid point nearest f_n = 3.27
    up = df[df.direction == "up"]
    assert up.frequency_hz.iloc[int(up.torque_amp.to_numpy().argmax())] == pytest.approx(
        3.3636, abs=1e-3)
    data = json.loads((tmp_path / "sw.json").read_text())
    assert data["amplitude"] == 100.0 and len(data["points"]) == 24
    assert (tmp_path / "sw.png").stat().st_size > 10_000
    assert "peak torque amplitude" in capsys.readouterr().out


@pytest.mark.parametrize("argv", [
    ["sweep", "--preset", "table1-540", "--fmin", "5", "--fmax", "2"],
    ["sweep", "--preset", "nope"],
    ["sweep"],
    ["sweep", "--preset", "table1-540", "--n", "0"],
])
def test_sweep_bad_input_is_one_line(argv, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("ptoid sweep: error:") and "Traceback" not in err


def test_demo_runs_the_whole_chain(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "demo"
    assert main(["demo", "--duration", "6", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "I1 = 13.63" in text and "k = 4098" in text
    assert (out / "demo.blf").stat().st_size > 10_000
    assert (out / "report" / "report.html").exists() and (out / "report" / "result.json").exists()
    # the fitted stiffness is printed with its deviation from the truth: within 2 %
    line = next(ln for ln in text.splitlines() if "fitted k is" in ln)
    assert abs(float(line.split("fitted k is")[1].split("%")[0])) < 2.0
