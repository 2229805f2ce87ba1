"""``ptoid ingest``, ``ptoid channels`` and ``ptoid init-signals`` from the command line."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd
import pytest

from pipelines.cli.main import main

DATA = Path(__file__).resolve().parents[2] / "data" / "synthetic"


def _copy(tmp_path: Path, name: str) -> tuple[Path, Path]:
    rec = tmp_path / name
    shutil.copy(DATA / name, rec)
    text = (DATA / f"{name}.signals.toml").read_text().replace(
        "../dbc/", str(DATA.parent / "dbc") + "/")
    smap = tmp_path / f"{name}.signals.toml"
    smap.write_text(text)
    return rec, smap


def test_ingest_writes_table_and_report(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    rec, smap = _copy(tmp_path, "backlash.blf")
    out = tmp_path / "sig.parquet"
    assert main(["ingest", str(rec), "--signals", str(smap), "--out", str(out)]) == 0
    df = pd.read_parquet(out)
    assert {"time", "torque", "speed_in", "speed_out", "load_torque"} <= set(df.columns)
    assert df.time.diff().dropna().round(9).nunique() == 1  # uniform 1 kHz grid
    rep = json.loads((tmp_path / "sig.report.json").read_text())
    assert rep["reader"]["frames"] > 6000 and rep["rate_hz"] == 1000.0
    assert rep["start_time_utc"].startswith("2026-06-01T08:00:00")
    assert "PtoTorque.ShaftTorque" in capsys.readouterr().out


def test_unknown_signal_names_alternatives(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    rec, smap = _copy(tmp_path, "backlash.blf")
    smap.write_text(smap.read_text().replace("PtoTorque.ShaftTorque", "PtoTorque.ShaftTorq"))
    assert main(["ingest", str(rec), "--signals", str(smap), "--out",
                 str(tmp_path / "o.parquet")]) == 2
    err = capsys.readouterr().err
    assert "ShaftTorq" in err and "ShaftTorque" in err and "Traceback" not in err
    assert not (tmp_path / "o.parquet").exists()


def test_unit_that_does_not_convert(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    rec, smap = _copy(tmp_path, "backlash.blf")
    smap.write_text(smap.read_text().replace('unit = "N.m"', 'unit = "rpm"', 1))
    assert main(["ingest", str(rec), "--signals", str(smap), "--out",
                 str(tmp_path / "o.parquet")]) == 2
    err = capsys.readouterr().err
    assert "channels.torque.unit" in err and "measures speed" in err


@pytest.mark.parametrize("cut", [0.5, 0.97])
def test_truncated_blf_errors_or_salvages(tmp_path, capsys, cut) -> None:  # type: ignore[no-untyped-def]
    rec, smap = _copy(tmp_path, "backlash.blf")
    data = rec.read_bytes()
    rec.write_bytes(data[: int(len(data) * cut)])
    out = tmp_path / "o.parquet"
    assert main(["ingest", str(rec), "--signals", str(smap), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert str(rec.name) in err and "Traceback" not in err
    assert main(["ingest", str(rec), "--signals", str(smap), "--out", str(out),
                 "--salvage"]) == 0
    rep = json.loads((tmp_path / "o.report.json").read_text())
    reader = rep["reader"]
    assert reader["truncated_at"] is not None or reader["damage"]
    assert 0 < reader["frames"] < 6804


def test_channels_lists_signals_and_unknown_ids(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["channels", str(DATA / "backlash.blf"), "--dbc",
                 str(DATA.parent / "dbc" / "ptoid_synthetic.dbc")]) == 0
    out = capsys.readouterr().out
    assert "PtoTorque.ShaftTorque" in out and "EEC1.EngSpeed" in out


def test_channels_of_mcap_and_init_signals(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["channels", str(DATA / "linear.mcap")]) == 0
    assert "/rig/torque" in capsys.readouterr().out
    out = tmp_path / "signals.toml"
    assert main(["init-signals", "--kind", "mcap", "--out", str(out)]) == 0
    assert "[channels.torque]" in out.read_text()
    assert main(["init-signals", "--out", str(out)]) == 2  # exists: refuses to overwrite
    assert "--force" in capsys.readouterr().err


def test_missing_recording(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    _rec, smap = _copy(tmp_path, "backlash.blf")
    assert main(["ingest", str(tmp_path / "nope.blf"), "--signals", str(smap), "--out",
                 str(tmp_path / "o.parquet")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_ingest_finds_the_sidecar_map(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    """Without --signals, RECORDING.signals.toml beside the recording is the map (as for
    fit, fatigue, report and batch); without either, the error says both ways."""
    rec, smap = _copy(tmp_path, "backlash.blf")
    a, b = tmp_path / "a.parquet", tmp_path / "b.parquet"
    assert main(["ingest", str(rec), "--out", str(a)]) == 0
    assert main(["ingest", str(rec), "--signals", str(smap), "--out", str(b)]) == 0
    pd.testing.assert_frame_equal(pd.read_parquet(a), pd.read_parquet(b))
    smap.unlink()
    capsys.readouterr()
    assert main(["ingest", str(rec), "--out", str(a)]) == 2
    err = capsys.readouterr().err
    assert "no channel map" in err and "--signals" in err and "backlash.blf.signals.toml" in err


def test_fatigue_of_a_recording_leaves_out_the_channel_edges(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """linear.blf's torque ends one grid point before the grid (NaN there): ptoid fatigue
    counts the rest with the default --nan raise, says so, and agrees with the report's
    count (pipelines.analyse.fatigue_summary on the same table)."""
    from pipelines.analyse import fatigue_summary, read

    rec, _ = _copy(tmp_path, "linear.blf")
    out = tmp_path / "f.json"
    assert main(["fatigue", str(rec), "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["trimmed_samples"] == {"start": 0, "end": 1}
    table, _rep = read(rec)
    ref = fatigue_summary(table).summary
    assert d["total_count"] == ref["total_count"] and d["n_cycle_records"] == \
        ref["n_cycle_records"]
    assert d["del"]["values_Nm"] == pytest.approx(ref["del"]["values_Nm"], rel=1e-3)
