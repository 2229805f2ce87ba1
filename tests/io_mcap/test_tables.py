"""CSV / Parquet tables: seconds and date-time time columns, units in headers, bad cells,
missing columns."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pipelines.recordings.io.frames import RecordingError
from pipelines.recordings.io.table import read_table, table_contents


@pytest.fixture
def frame() -> pd.DataFrame:
    rng = np.random.default_rng(7)
    n = 500
    return pd.DataFrame({"time": np.arange(n) * 1e-3,
                         "torque [N·m]": 400 + 20 * rng.standard_normal(n),
                         "speed_in": 57 + rng.standard_normal(n)})


@pytest.mark.parametrize("name", ["t.csv", "t.csv.gz", "t.parquet"])
def test_seconds_time_column(tmp_path, frame, name):
    p = tmp_path / name
    if name.endswith(".parquet"):
        frame.to_parquet(p)
    else:
        frame.to_csv(p, index=False)
    sig, rep = read_table(p, ["torque", "speed_in"])
    np.testing.assert_array_equal(sig["torque"].time, np.arange(500) * 1_000_000)
    # CSV writes floats with repr (round trip exact); Parquet stores float64
    np.testing.assert_array_equal(sig["torque"].value, frame["torque [N·m]"].to_numpy())
    np.testing.assert_array_equal(sig["speed_in"].value, frame["speed_in"].to_numpy())
    assert sig["torque"].unit == "N·m" and sig["speed_in"].unit == ""
    assert rep.frames == 500 and rep.start_time_ns is None
    all_cols, _ = read_table(p)  # default: every column but time, by header
    assert set(all_cols) == {"torque [N·m]", "speed_in"}


@pytest.mark.parametrize("tz", [None, "UTC", "Europe/Helsinki"])
@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_datetime_time_column(tmp_path, frame, tz, fmt):
    start = pd.Timestamp("2024-05-01 12:00:00")
    ts = pd.date_range(start, periods=len(frame), freq="1ms", tz=tz)
    df = frame.assign(time=ts)
    p = tmp_path / f"dt.{fmt}"
    (df.to_parquet(p) if fmt == "parquet" else df.to_csv(p, index=False))
    sig, rep = read_table(p, ["torque"])
    start_utc = (start.tz_localize(tz).tz_convert("UTC") if tz else start.tz_localize("UTC"))
    expect0 = start_utc.value  # ns since the epoch; naive = UTC
    assert rep.start_time_ns == expect0
    np.testing.assert_array_equal(sig["torque"].time, expect0 + np.arange(500) * 1_000_000)


def test_semicolon_separated_with_blank_line(tmp_path):
    p = tmp_path / "semi.csv"
    p.write_text("time;torque\n0.0;1.5\n\n0.5;2.5\n")
    sig, rep = read_table(p)
    assert sig["torque"].value.tolist() == [1.5, 2.5]
    assert sig["torque"].time.tolist() == [0, 500_000_000]
    assert rep.skipped_lines == 1


def test_bad_cell_names_file_column_line(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("time,torque,speed\n0.0,1.0,2\n0.001,oops,3\n0.002,,4\n0.003,4.0,5\n")
    with pytest.raises(RecordingError, match=r"bad\.csv: column 'torque', line 3: 'oops' is not"
                                             r" a number"):
        read_table(p, ["torque"])
    sig, rep = read_table(p, ["torque", "speed"], salvage=True)
    v = sig["torque"].value
    assert v[0] == 1.0 and np.isnan(v[1]) and np.isnan(v[2]) and v[3] == 4.0
    flag = sig["torque"].flag
    assert flag is not None and flag.tolist() == [0, 2, 1, 0]  # 2 = bad cell, 1 = empty cell
    assert rep.garbled == [(3, "torque: 'oops'")]
    assert sig["speed"].flag is None


def test_decimal_comma_hint(tmp_path):
    p = tmp_path / "comma.csv"
    p.write_text('time;torque\n0;"1,5"\n')
    with pytest.raises(RecordingError, match="decimal comma"):
        read_table(p)


def test_bad_time_cell(tmp_path):
    p = tmp_path / "badtime.csv"
    p.write_text("time,torque\n0.0,1\nnever,2\n0.2,3\n0.3,4\n")
    with pytest.raises(RecordingError, match=r"time column 'time', line 3: 'never'"):
        read_table(p)
    sig, rep = read_table(p, salvage=True)
    assert sig["torque"].value.tolist() == [1.0, 3.0, 4.0]
    assert rep.frames == 3 and rep.garbled[0][0] == 3


def test_bad_parquet_cell_names_row(tmp_path):
    p = tmp_path / "bad.parquet"
    pd.DataFrame({"time": [0.0, 0.1, 0.2], "torque": ["1.0", "2.0", "x"]}).to_parquet(p)
    with pytest.raises(RecordingError, match=r"bad\.parquet: column 'torque', row 3: 'x'"):
        read_table(p)


def test_missing_columns_list_alternatives(tmp_path, frame):
    p = tmp_path / "m.csv"
    frame.to_csv(p, index=False)
    with pytest.raises(RecordingError, match=r"m\.csv: no column 'torq'; columns: "
                                             r"torque \[N·m\]"):
        read_table(p, ["torq"])
    with pytest.raises(RecordingError, match=r"no time column 'Time'; columns: time"):
        read_table(p, time_column="Time")
    with pytest.raises(RecordingError, match="no such file"):
        read_table(tmp_path / "absent.csv")


def test_table_contents(tmp_path, frame):
    p = tmp_path / "c.csv"
    frame.assign(note="x").to_csv(p, index=False)
    df = table_contents(p).set_index("column")
    assert df.loc["time", "kind"] == "time"
    assert (df.loc["torque [N·m]", "name"], df.loc["torque [N·m]", "unit"]) == ("torque", "N·m")
    assert df.loc["note", "kind"] == "text" and df.loc["speed_in", "kind"] == "numeric"
    assert df.loc["speed_in", "rate_hz"] == pytest.approx(1000.0)
