"""``ptoid simulate --preset NAME --dump-config [FILE]``: the preset as a file that gives the
same simulation."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pandas as pd
import pytest

from pipelines.cli.main import main
from pipelines.config import load_config
from sim.presets import load_preset, preset_names
from sim.simulate import simulate


@pytest.mark.parametrize("name", preset_names())
def test_dumped_preset_loads_to_the_same_config_and_simulation(
        name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / f"{name}.toml"
    assert main(["simulate", "--preset", name, "--dump-config", str(path)]) == 0
    assert f"wrote {path}" in capsys.readouterr().out
    preset = load_preset(name)
    mine = load_config(str(path))
    assert mine.source == str(path)
    # every field (driveline, excitation, fleet ranges, description) equal; only the source
    # differs
    assert mine == dataclasses.replace(preset, source=str(path))
    a = simulate(preset.driveline, preset.excitation, 0.3, rate=200).frame
    b = simulate(mine.driveline, mine.excitation, 0.3, rate=200).frame
    pd.testing.assert_frame_equal(a, b, check_exact=True)  # bit for bit


def test_dump_to_stdout_equals_the_file(tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "--preset", "table1-540", "--dump-config"]) == 0
    text = capsys.readouterr().out
    path = tmp_path / "t.toml"
    assert main(["simulate", "table1-540", "--dump-config", str(path)]) == 0
    assert path.read_text(encoding="utf-8") == text
    assert text.startswith("# ptoid driveline file, written from the preset 'table1-540'")


def test_simulate_the_dumped_file_writes_the_presets_frame(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "mine.toml"
    assert main(["simulate", "--preset", "table1-1000", "--dump-config", str(path)]) == 0
    for spec, out in ((str(path), "file.parquet"), ("table1-1000", "preset.parquet")):
        assert main(["simulate", spec, "--duration", "0.2", "--rate", "500",
                     "--out", str(tmp_path / out)]) == 0
    capsys.readouterr()
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "file.parquet"),
                                  pd.read_parquet(tmp_path / "preset.parquet"),
                                  check_exact=True)


def test_dump_refuses_to_overwrite_and_run_options(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "t.toml"
    path.write_text("# mine\n", encoding="utf-8")
    assert main(["simulate", "--preset", "front-rear", "--dump-config", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}: exists; give a new file name" in err and "Traceback" not in err
    assert path.read_text(encoding="utf-8") == "# mine\n"
    assert main(["simulate", "--preset", "front-rear", "--dump-config", "--duration", "3"]) == 2
    assert "--dump-config: writes the driveline file and stops; --duration go with" in \
        capsys.readouterr().err
    assert main(["simulate", "--preset", "nope", "--dump-config"]) == 2
    assert "'nope' is neither a preset nor an existing file; presets: table1-540" in \
        capsys.readouterr().err
    assert main(["simulate", "--preset", "table1-540"]) == 2
    assert "--duration: is required (or --dump-config" in capsys.readouterr().err
