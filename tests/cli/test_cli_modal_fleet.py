"""``ptoid modal`` and ``ptoid fleet``: exit codes, JSON content, PNG output, one-line errors."""

from __future__ import annotations

import json

import pytest

from pipelines.cli.main import main
from sim.presets import preset_toml


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_modal_json_table1_540(capsys):
    code, out, err = run(capsys, "modal", "--preset", "table1-540", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["driveline"] == "table1-540"
    assert d["natural_frequencies_hz"] == [pytest.approx(3.27, abs=0.005)]
    assert d["damping_ratios"] == [pytest.approx(0.100, abs=0.0005)]
    assert d["inertias"] == {"tractor": pytest.approx(13.63, abs=0.005),
                             "mower": pytest.approx(34.07, abs=0.005)}
    assert d["stiffness"]["pto"] == pytest.approx(4098, abs=0.5)
    assert d["damping"]["pto"] == pytest.approx(40.0)


def test_modal_table_front_rear_from_toml(tmp_path, capsys):
    cfg = tmp_path / "fr.toml"
    cfg.write_text(preset_toml("front-rear"), encoding="utf-8")
    code, out, err = run(capsys, "modal", str(cfg))
    assert code == 0, err
    assert "2 mode(s)" in out and "k = " in out and "c = " in out and "I = " in out
    rows = [ln.split() for ln in out.splitlines() if ln.strip()[:1] in ("1", "2")
            and len(ln.split()) >= 4]
    assert [float(r[1]) for r in rows] == [pytest.approx(2.05, abs=0.005),
                                          pytest.approx(4.42, abs=0.005)]


def test_modal_fixed_option(capsys):
    code, out, err = run(capsys, "modal", "--preset", "table1-540", "--fixed", "tractor",
                         "--json")
    assert code == 0, err
    assert json.loads(out)["natural_frequencies_hz"] == [pytest.approx(1.745, abs=0.001)]


def test_fleet_default_preset_json(capsys):
    code, out, err = run(capsys, "fleet", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["driveline"] == "mower-fleet"
    (mode,) = d["band"]["modes"]
    assert (mode["low_hz"], mode["high_hz"]) == (pytest.approx(1.9, abs=0.05),
                                                 pytest.approx(6.2, abs=0.05))
    hooke = [c for c in d["crossings"] if c["order"].startswith("Hooke")]
    assert hooke[0]["speed_rpm"] == pytest.approx(98.0, abs=1.0)
    assert d["operating_rpm"] == [pytest.approx(486.0), pytest.approx(594.0)]
    assert d["flagged"] == []


def test_fleet_engine_inertia_only_and_plot(tmp_path, capsys):
    png = tmp_path / "campbell.png"
    code, out, err = run(capsys, "fleet", "--preset", "mower-fleet", "--stiffness", "4100",
                         "--engine-inertia", "0.5,2", "--orders", "hooke,blades:3@1.76,firing:4",
                         "--speed-rpm", "100,130", "--plot", str(png))
    assert code == 0, err
    assert "2.69-4.45 Hz" in out
    assert "IN OPERATING RANGE" in out and "wrote" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["modal"], "no driveline given"),
        (["modal", "no-such-preset"], "neither a preset nor an existing file"),
        (["modal", "--preset", "table1-540", "x.toml"], "not both"),
        (["fleet", "--stiffness", "a,b"], "--stiffness"),
        (["fleet", "--engine-inertia", "2,0.5"], "--engine-inertia"),
        (["fleet", "--orders", "blades:x"], "--orders"),
        (["fleet", "--margin", "1.5"], "--margin"),
        (["fleet", "--plot", "out.jpg"], "give a .png file"),
        (["fleet", "--plot", "/no/such/dir/out.png"], "does not exist"),
    ],
)
def test_bad_input_one_line_error(capsys, argv, needle):
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], err
    assert lines[0].startswith(f"ptoid {argv[0]}: error:")


def test_bad_toml_value_names_field(tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(preset_toml("table1-540").replace("inertia = 11.0", "inertia = -11.0"),
                   encoding="utf-8")
    code, _out, err = run(capsys, "modal", str(cfg))
    assert code == 2 and "Traceback" not in err and "inertia" in err
    assert len(err.strip().splitlines()) == 1
