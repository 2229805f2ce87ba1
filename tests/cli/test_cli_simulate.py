"""``ptoid simulate``: outputs, summary, and one-line errors (exit 2, no traceback)."""

from __future__ import annotations

import pandas as pd
import pytest

from pipelines.cli.main import main
from sim.presets import preset_toml


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(["simulate", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_preset_to_parquet(tmp_path, capsys):
    out = tmp_path / "run.parquet"
    code, stdout, stderr = run(capsys, "table1-540", "--duration", "1", "--out", str(out))
    assert code == 0, stderr
    frame = pd.read_parquet(out)
    assert len(frame) == 1001  # 1 s at the default 1000 Hz, both ends included
    for col in ("time", "torque", "speed_in", "speed_out", "load_torque", "torque_pto",
                "speed_tractor", "speed_mower"):
        assert col in frame.columns
    assert "steps" in stdout and "torque on shaft 'pto'" in stdout and "mean" in stdout


def test_toml_file_to_csv_by_suffix_and_flag(tmp_path, capsys):
    cfg = tmp_path / "fr.toml"
    cfg.write_text(preset_toml("front-rear"), encoding="utf-8")
    out = tmp_path / "run.csv"
    code, _, stderr = run(capsys, str(cfg), "--duration", "0.5", "--out", str(out),
                          "--rate", "200")
    assert code == 0, stderr
    frame = pd.read_csv(out)
    assert len(frame) == 101 and "torque_rear" in frame.columns
    forced = tmp_path / "run.dat"
    code, _, stderr = run(capsys, str(cfg), "--duration", "0.5", "--out", str(forced),
                          "--csv", "--rate", "200")
    assert code == 0, stderr
    assert pd.read_csv(forced).shape == frame.shape


def test_given_step(tmp_path, capsys):
    out = tmp_path / "run.parquet"
    code, stdout, stderr = run(capsys, "table1-1000", "--duration", "0.2", "--out", str(out),
                               "--dt", "1e-4")
    assert code == 0, stderr
    assert "2,000 steps of 0.0001 s" in stdout and "× real time" in stdout


def _bad_file(tmp_path, old: str, new: str) -> str:
    path = tmp_path / "bad.toml"
    path.write_text(preset_toml("table1-540").replace(old, new, 1), encoding="utf-8")
    return str(path)


BAD = [
    # (id, file edit (old, new) or None for the preset, option overrides, text in the error)
    ("negative inertia", ("inertia = 11.0", "inertia = -11.0"), {}, "inertia[1].inertia"),
    ("missing shaft", ("[[shaft]]", '[[inertia]]\nname = "gearbox"\ninertia = 1.0\n\n'
                       "[[shaft]]"), {}, "missing shaft"),
    ("unknown element", ('form = "physical"', 'form = "physical"\nclutch = { torque = 900 }'),
     {}, "shaft[0].clutch"),
    ("TOML syntax", ("ratio = 3.52", "ratio = = 3.52"), {}, "line "),
    ("dt too large", None, {"--dt": "0.5", "--rate": "2"}, "dt: step 0.5 s is too large"),
    ("rate not a multiple", None, {"--dt": "3e-4"}, "whole multiple"),
    ("negative duration", None, {"--duration": "-1"}, "--duration"),
    ("unknown suffix", None, {"--out": "run.xlsx"}, "'.xlsx'"),
]


@pytest.mark.parametrize(("edit", "options", "text"), [b[1:] for b in BAD],
                         ids=[b[0] for b in BAD])
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, edit, options, text):
    config = "table1-540" if edit is None else _bad_file(tmp_path, *edit)
    opts = {"--duration": "1", "--out": "run.parquet", **options}
    opts["--out"] = str(tmp_path / opts["--out"])
    code, _, stderr = run(capsys, config, *[x for kv in opts.items() for x in kv])
    assert code == 2
    assert "Traceback" not in stderr
    assert stderr.startswith("ptoid simulate: error: ")
    assert len(stderr.strip().splitlines()) == 1
    assert text in stderr
    assert not list(tmp_path.glob("run.*"))  # nothing written


def test_missing_file_and_unknown_preset(tmp_path, capsys):
    for spec, text in ((str(tmp_path / "nope.toml"), "no such file"),
                       ("tabel1-540", "neither a preset nor an existing file")):
        code, _, stderr = run(capsys, spec, "--duration", "1", "--out",
                              str(tmp_path / "r.parquet"))
        assert code == 2 and text in stderr and "Traceback" not in stderr


def test_missing_output_directory(tmp_path, capsys):
    code, _, stderr = run(capsys, "table1-540", "--duration", "1", "--out",
                          str(tmp_path / "no" / "dir" / "r.parquet"))
    assert code == 2 and "does not exist" in stderr


def test_duration_is_required(capsys):
    # not an argparse requirement any more (--dump-config needs neither): a one-line error
    assert main(["simulate", "table1-540", "--out", "x.parquet"]) == 2
    assert "error: --duration: is required" in capsys.readouterr().err
