"""Decoded-signal MF4: DAQ recordings as a table input (units from the file, never guessed),
and ``ptoid ingest --out signals.mf4`` read back by ptoid and by asammdf."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from mf4_files import BLF, DBC

from pipelines.cli.main import main
from pipelines.recordings.ingest import ingest, read_signal_table, recording_kind
from pipelines.recordings.io.frames import RecordingError
from sim.errors import ConfigError

SIDE = Path(str(BLF) + ".signals.toml")
RPM = 2 * np.pi / 60


def _daq(path: Path, groups: list[list[tuple[str, np.ndarray, str]]], times: list[np.ndarray],
         start: dt.datetime) -> Path:
    from asammdf import MDF, Signal

    with MDF(version="4.10") as mdf:
        mdf.header.start_time = start
        for chans, t in zip(groups, times, strict=True):
            mdf.append([Signal(v, t, name=n, unit=u) for n, v, u in chans],
                       common_timebase=True)
        mdf.save(path, overwrite=True)
    return path


def test_ingest_out_mf4_round_trip(tmp_path: Path) -> None:
    """The BLF's signal table as MF4: values exact, SI units per channel, times to 1 µs, the
    attrs back; asammdf reads the same numbers and units."""
    from asammdf import MDF

    out = tmp_path / "signals.mf4"
    assert main(["ingest", str(BLF), "--signals", str(SIDE), "--out", str(out)]) == 0
    ref = ingest(BLF, SIDE).table
    assert recording_kind(out) == "table"
    back = read_signal_table(out)
    assert list(back.columns) == list(ref.columns)
    np.testing.assert_allclose(back["time"], ref["time"], rtol=0, atol=1e-6)
    for c in ref.columns:
        np.testing.assert_array_equal(back[c].to_numpy(), ref[c].to_numpy(), err_msg=c)
    assert back.attrs["start_time_utc"] == ref.attrs["start_time_utc"]
    assert back.attrs["rate_hz"] == ref.attrs["rate_hz"] == 1000.0
    units = {"torque": "N·m", "speed_in": "rad/s", "speed_out": "rad/s", "load_torque": "N·m"}
    with MDF(out) as mdf:
        start = dt.datetime.fromisoformat(ref.attrs["start_time_utc"])
        assert mdf.header.start_time == start
        for c, u in units.items():
            sig = mdf.get(c)
            assert sig.unit == u
            np.testing.assert_array_equal(sig.samples, ref[c].to_numpy())
            np.testing.assert_allclose(sig.timestamps, ref["time"], rtol=0, atol=1e-6)
    # and through a channel map, as a DAQ file: the same table again
    smap = tmp_path / "m.toml"
    smap.write_text("[resample]\nrate_hz = 1000.0\n" + "".join(
        f'[channels.{c}]\nsource = "{c}"\n' for c in units))
    again = ingest(out, smap).table
    for c in units:
        np.testing.assert_allclose(again[c], ref[c], rtol=1e-12, atol=1e-9, err_msg=c)
    assert again.attrs["start_time_utc"] == ref.attrs["start_time_utc"]


def test_daq_mf4_with_a_map_units_honoured(tmp_path: Path) -> None:
    """Two groups at their own rates, torque in kN·m and speeds in rpm (units from the file):
    the table holds N·m and rad/s, on one grid, starting at the header's time."""
    t1 = np.arange(2000) / 1000.0
    t2 = np.arange(400) / 200.0 + 0.0005
    tq = 1.2 + 0.3 * np.sin(2 * np.pi * 3 * t1)
    w_in = 540 + 20 * np.sin(2 * np.pi * 0.5 * t2)
    start = dt.datetime(2024, 5, 6, 7, 8, 9, tzinfo=dt.UTC)
    path = _daq(tmp_path / "rig.mf4",
                [[("Torque", tq, "kN·m")], [("n_in", w_in, "rpm"), ("n_out", w_in * 0.99, "rpm")]],
                [t1, t2], start)
    assert recording_kind(path) == "table"
    smap = tmp_path / "m.toml"
    smap.write_text('[resample]\nrate_hz = 1000.0\n[channels.torque]\nsource = "Torque"\n'
                    '[channels.speed_in]\nsource = "n_in"\n'
                    '[channels.speed_out]\nsource = "n_out"\n')
    res = ingest(path, smap)
    tab = res.table
    assert tab.attrs["start_time_utc"] == start.isoformat()
    np.testing.assert_allclose(tab["torque"].to_numpy()[:2000], tq * 1000.0, rtol=1e-12)
    assert [c.unit for c in res.report.channels] == ["kN·m", "rpm", "rpm"]
    # the 200 Hz speeds on the 1 kHz grid (spline between their own samples): the
    # analytic 0.5 Hz sine in rad/s, where the grid lies inside their span
    g = tab["time"].to_numpy()
    inside = (g >= t2[0]) & (g <= t2[-1])
    truth = (540 + 20 * np.sin(2 * np.pi * 0.5 * g[inside])) * RPM
    np.testing.assert_allclose(tab["speed_in"].to_numpy()[inside], truth, rtol=1e-6)
    np.testing.assert_allclose(tab["speed_out"].to_numpy()[inside], truth * 0.99, rtol=1e-6)
    assert np.isnan(tab["speed_in"].to_numpy()[~inside]).all()  # never extrapolated


def test_daq_mf4_without_a_map(tmp_path: Path) -> None:
    t = np.arange(1000) / 1000.0
    start = dt.datetime(2024, 5, 6, 7, 8, 9, tzinfo=dt.UTC)
    one = _daq(tmp_path / "one.mf4", [[("torque", np.full(1000, 2.0), "kN·m"),
                                       ("speed_in", np.full(1000, 600.0), "rpm")]], [t], start)
    tab = read_signal_table(one)
    np.testing.assert_allclose(tab["torque"], 2000.0)
    np.testing.assert_allclose(tab["speed_in"], 600 * RPM, rtol=1e-12)
    np.testing.assert_allclose(tab["time"], t)
    bare = _daq(tmp_path / "bare.mf4", [[("torque", np.full(1000, 2.0), "")]], [t], start)
    with pytest.raises(ConfigError, match="no unit for column"):
        read_signal_table(bare)
    two = _daq(tmp_path / "two.mf4", [[("torque", np.zeros(1000), "N·m")],
                                      [("speed_in", np.zeros(10), "rpm")]], [t, t[:10]], start)
    with pytest.raises(RecordingError, match="2 channel groups"):
        read_signal_table(two)


def test_daq_mf4_missing_channel_names_close_ones(tmp_path: Path) -> None:
    t = np.arange(100) / 100.0
    path = _daq(tmp_path / "d.mf4", [[("ShaftTorque", t, "N·m")]], [t],
                dt.datetime(2024, 1, 1, tzinfo=dt.UTC))
    smap = tmp_path / "m.toml"
    smap.write_text('[channels.torque]\nsource = "ShaftTorq"\n')
    with pytest.raises(RecordingError, match=r"d\.mf4: no channel 'ShaftTorq'; channels: "
                       "ShaftTorque"):
        ingest(path, smap)


def test_ingest_out_mf4_without_absolute_start(tmp_path: Path) -> None:
    """A table without an absolute start stays relative through the MF4 (not dated 'now')."""
    df = pd.DataFrame({"time [s]": np.arange(500) / 500.0,
                       "torque [N·m]": np.sin(np.arange(500) / 10.0)})
    src = tmp_path / "t.csv"
    df.to_csv(src, index=False)
    smap = tmp_path / "m.toml"
    smap.write_text('[channels.torque]\nsource = "torque"\n')
    out = tmp_path / "o.mf4"
    assert main(["ingest", str(src), "--signals", str(smap), "--out", str(out)]) == 0
    back = read_signal_table(out, required=("torque",))
    assert back.attrs["start_time_utc"] is None
    again = ingest(out, smap)
    assert again.table.attrs["start_time_utc"] is None
    np.testing.assert_allclose(again.table["torque"], df["torque [N·m]"], rtol=0, atol=1e-12)


def test_dbc_unused_for_bus_free_mf4(tmp_path: Path) -> None:
    """A DBC in the map does not make a decoded-signal MF4 a bus log (kind by content)."""
    assert DBC.is_file()
    t = np.arange(100) / 100.0
    path = _daq(tmp_path / "d.mf4", [[("torque", t, "N·m")]], [t],
                dt.datetime(2024, 1, 1, tzinfo=dt.UTC))
    assert recording_kind(path) == "table"


def test_channels_and_init_signals_list_a_daq_mf4(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    """``ptoid channels`` lists each channel with the file's unit and its group's rate;
    ``ptoid init-signals`` proposes the map from them (the units the file states)."""
    t1, t2 = np.arange(1000) / 1000.0, np.arange(100) / 100.0
    path = _daq(tmp_path / "rig.mf4", [[("ShaftTorque", np.sin(t1), "kN·m")],
                                       [("SpeedIn", t2 * 0 + 540, "rpm"),
                                        ("SpeedOut", t2 * 0 + 535, "rpm")]],
                [t1, t2], dt.datetime(2024, 1, 1, tzinfo=dt.UTC))
    assert main(["channels", str(path)]) == 0
    out = capsys.readouterr().out
    assert "ShaftTorque" in out and "kN·m" in out and "1000.0" in out and "100.0" in out
    assert main(["init-signals", str(path)]) == 0
    text = Path(str(path) + ".signals.toml").read_text()
    assert 'source = "ShaftTorque"\nunit = "kN·m"' in text
    assert 'source = "SpeedIn"\nunit = "rpm"' in text and 'source = "SpeedOut"' in text
    res = ingest(path, Path(str(path) + ".signals.toml"))
    np.testing.assert_allclose(res.table["torque"].to_numpy()[:1000], np.sin(t1) * 1000.0,
                               rtol=1e-12)
