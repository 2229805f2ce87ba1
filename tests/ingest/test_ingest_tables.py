"""Ingest of DAQ tables: synthetic round trip, timestamp problems reported, no silent drops."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pipelines.cli.main import main
from pipelines.recordings.ingest import ingest
from pipelines.recordings.signals import signal_map_from_dict

MAP = {"channels": {"torque": {"source": "torque", "unit": "N·m"},
                    "speed_in": {"source": "speed_in", "unit": "rpm", "ratio": 2.0}},
       "resample": {"rate_hz": 100.0}}


def _table(tmp_path, t, tq, sp):  # type: ignore[no-untyped-def]
    p = tmp_path / "daq.csv"
    pd.DataFrame({"time": t, "torque": tq, "speed_in": sp}).to_csv(p, index=False)
    return p


def test_table_round_trip_units_and_ratio(tmp_path) -> None:  # type: ignore[no-untyped-def]
    t = np.arange(0, 2.0, 0.01)
    p = _table(tmp_path, t, 100 + 10 * np.sin(t), np.full(t.size, 1080.0))
    res = ingest(p, signal_map_from_dict(MAP))
    tab = res.table
    np.testing.assert_allclose(tab.torque, 100 + 10 * np.sin(tab.time), atol=1e-9)
    # 1080 rev/min sensed at twice the p.t.o. speed: 540 rev/min = 56.5487 rad/s
    np.testing.assert_allclose(tab.speed_in, 540 * np.pi / 30, rtol=1e-12)


def test_timestamp_problems_are_reported(tmp_path) -> None:  # type: ignore[no-untyped-def]
    t = np.arange(0, 2.0, 0.01)
    t[50] = t[49]  # a duplicate
    t[120], t[121] = t[121], t[120]  # a non-monotonic pair
    t[150:] += 1.0  # a clock jump of 1 s
    p = _table(tmp_path, t, np.ones(t.size), np.full(t.size, 1080.0))
    res = ingest(p, signal_map_from_dict(MAP))
    ch = {c.channel: c.times for c in res.report.channels}["torque"]
    assert (ch["duplicates"], ch["non_monotonic"], ch["clock_jumps"]) == (1, 1, 1)
    text = " ".join(res.report.warnings)
    assert "duplicate" in text and "clock jump" in text
    # the 1 s gap stays NaN: never interpolated across
    gap = (res.table.time > 1.5) & (res.table.time < 2.4)
    assert res.table.loc[gap, "torque"].isna().all()
    assert not res.table.loc[gap, "valid_torque"].any()


def test_late_channel_is_nan_at_the_start(tmp_path) -> None:  # type: ignore[no-untyped-def]
    t = np.arange(0, 2.0, 0.01)
    sp = np.full(t.size, 1080.0)
    sp[:30] = np.nan  # the speed sensor starts 0.3 s late
    p = _table(tmp_path, t, np.ones(t.size), sp)
    tab = ingest(p, signal_map_from_dict(MAP)).table
    assert tab.speed_in[tab.time < 0.29].isna().all()
    assert tab.speed_in[tab.time > 0.31].notna().all()


def test_non_numeric_cell_names_column_and_line(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    p = tmp_path / "daq.csv"
    p.write_text("time,torque,speed_in\n0,1,1080\n0.01,x,1080\n0.02,1,1080\n")
    smap = tmp_path / "s.toml"
    smap.write_text('[channels.torque]\nsource = "torque"\nunit = "N·m"\n')
    assert main(["ingest", str(p), "--signals", str(smap), "--out",
                 str(tmp_path / "o.parquet")]) == 2
    err = capsys.readouterr().err
    assert "torque" in err and "line 3" in err and "Traceback" not in err


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_synthetic_table_recording_round_trip(tmp_path, suffix, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / f"run{suffix}"
    assert main(["simulate", "table1-540", "--duration", "2", "--out", str(out),
                 "--recording"]) == 0
    smap = tmp_path / f"run{suffix}.signals.toml"
    assert smap.exists()
    res = ingest(out, smap)
    assert res.table.valid_torque.mean() > 0.99
    assert abs(res.table.torque.mean()) > 1.0  # the preset's mean load is carried
