"""The console and the plots say the same, correct thing (issue 11, item 8 of "Why")."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import pytest

from pipelines.cli.main import main
from pipelines.cli.simulate import speed_line

DATA = Path(__file__).resolve().parents[2] / "data" / "synthetic"


def _keep_figures(monkeypatch: pytest.MonkeyPatch) -> list[Any]:
    """Figures the plot functions close, kept for inspection."""
    kept: list[Any] = []
    monkeypatch.setattr(plt, "close", lambda fig=None: kept.append(fig))
    return kept


def test_regress_help_shows_single_percent(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["regress", "--help"])
    out = " ".join(capsys.readouterr().out.split())  # as wrapped at any width
    assert "%%" not in out
    assert "k 1%, c 5%" in out and "backlash=5%:0.002" in out


def test_speed_line_reads_as_real_time() -> None:
    assert speed_line(20.0, 0.6, 200_000, 1e-4) == (
        "simulated 20 s in 0.60 s (33× real time, kernel load included); "
        "200,000 steps of 0.0001 s")
    assert "2.5× slower than real time" in speed_line(2.0, 5.0, 2000, 1e-3)
    assert "steps/s" not in speed_line(1.0, 0.1, 1000, 1e-3)


def test_sweep_console_and_plot_name_the_same_quantity(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    kept = _keep_figures(monkeypatch)
    png = tmp_path / "sweep.png"
    assert main(["sweep", "--preset", "table1-540", "--n", "3", "--periods", "3",
                 "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert png.is_file()
    ax = kept[-1].axes[0]
    assert ax.get_ylabel() == "twist-rate amplitude φ' = ω_in − ω_out (rad/s)"
    assert "machine speed" not in ax.get_ylabel()
    # the console's peak is the largest plotted value
    peak = max(max(line.get_ydata()) for line in ax.get_lines())
    line = next(x for x in out.splitlines() if x.strip().startswith("up"))
    assert "peak twist-rate amplitude φ'" in line
    assert float(line.split("φ'")[1].split("rad/s")[0]) == pytest.approx(peak, rel=1e-3)


def test_fleet_plot_margin_band_has_a_legend_entry(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    kept = _keep_figures(monkeypatch)
    assert main(["fleet", "--preset", "mower-fleet", "--margin", "0.15",
                 "--plot", str(tmp_path / "fleet.png")]) == 0
    capsys.readouterr()
    labels = [t.get_text() for t in kept[-1].axes[0].get_legend().get_texts()]
    assert "±15 % margin around the band" in labels
    assert "mode 1: 1.88-6.22 Hz" in labels


def test_fleet_plot_without_margin_has_no_margin_entry(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    kept = _keep_figures(monkeypatch)
    assert main(["fleet", "--preset", "mower-fleet", "--margin", "0",
                 "--plot", str(tmp_path / "fleet.png")]) == 0
    capsys.readouterr()
    labels = [t.get_text() for t in kept[-1].axes[0].get_legend().get_texts()]
    assert not any("margin" in x for x in labels)
