"""Hostile inputs get one line naming the file and field (issue 13 items 7 and 8): no
traceback, no silent reinterpretation of a wrong type."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipelines.cli.main import main

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "data" / "synthetic"
MAP = (DATA / "backlash.blf.signals.toml").read_text(encoding="utf-8").replace(
    "../dbc/", str(REPO / "data" / "dbc") + "/")


@pytest.fixture
def rec(tmp_path: Path) -> Path:
    shutil.copy(DATA / "backlash.blf", tmp_path / "r.blf")
    return tmp_path / "r.blf"


def _ingest(rec: Path, text: str | bytes, capsys: pytest.CaptureFixture[str]) -> str:
    m = rec.with_name("m.toml")
    if isinstance(text, bytes):
        m.write_bytes(text)
    else:
        m.write_text(text, encoding="utf-8")
    assert main(["ingest", str(rec), "--signals", str(m), "--out",
                 str(rec.with_name("o.parquet"))]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) >= 1
    return err


@pytest.mark.parametrize(("edit", "message"), [
    (lambda t: b"\xff\xfe" + t.encode(), "m.toml: not UTF-8 text (byte 0"),
    (lambda t: t.replace("[resample]", "mcap = 5\n[resample]"),
     "mcap: expected a table [mcap], found 5"),
    (lambda t: t.replace("[resample]\nrate_hz = 1000.0", "resample = 3"),
     "resample: expected a table [resample], found 3"),
    (lambda t: t.replace("rate_hz = 1000.0", "rate_hz = 1e-9"),
     "resample.rate_hz: expected a grid rate from 0.01 Hz to 200000 Hz, found 1e-09"),
    (lambda t: t.replace("rate_hz = 1000.0", "rate_hz = 1e9"),
     "found 1e+09"),
    (lambda t: t.replace('unit = "rpm"\nratio = 1.0\n\n[channels.speed_out]',
                         'unit = "rpm"\nratio = 1.0\nstate = "false"\n\n[channels.speed_out]'),
     "channels.speed_in.state: expected true or false, found 'false'"),
    (lambda t: t.replace('unit = "rpm"\nratio = 1.0\n\n[channels.speed_out]',
                         'unit = "rpm"\nratio = 1.0\nsource_address = 3.7\n\n'
                         '[channels.speed_out]'),
     "channels.speed_in.source_address: expected a J1939 source address, an integer 0-255"),
])
def test_bad_map_values_are_one_line(rec: Path, capsys: pytest.CaptureFixture[str],
                                     edit, message: str) -> None:  # type: ignore[no-untyped-def]
    assert message in _ingest(rec, edit(MAP), capsys)


def _table(tmp: Path, name: str, time: object, torque: np.ndarray) -> Path:
    p = tmp / name
    df = pd.DataFrame({"time": time, "torque [N·m]": torque})
    if name.endswith(".parquet"):
        df.to_parquet(p)
    else:
        df.to_csv(p, index=False)
    return p


def test_time_columns_that_are_not_seconds(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    n = 3000
    tq = 300.0 * np.sin(np.arange(n) / 50.0)
    ns = _table(tmp_path, "ns.csv", np.arange(n) * 1_000_000 + 1_700_000_000 * 10**9, tq)
    assert main(["fatigue", str(ns)]) == 2
    err = capsys.readouterr().err
    assert "ns.csv: column 'time' holds values up to 1.7e+18: not seconds" in err
    assert "'time [ns]'" in err
    # declared, it reads: the same count as the seconds
    pd.DataFrame({"time [ns]": np.arange(n) * 1_000_000, "torque [N·m]": tq}).to_csv(
        tmp_path / "ns2.csv", index=False)
    pd.DataFrame({"time": np.arange(n) / 1000.0, "torque [N·m]": tq}).to_csv(
        tmp_path / "s.csv", index=False)
    for f in ("ns2.csv", "s.csv"):
        assert main(["fatigue", str(tmp_path / f), "--json", str(tmp_path / f"{f}.json")]) == 0
    capsys.readouterr()
    assert (tmp_path / "ns2.csv.json").read_text().split('"total_count"')[1][:12] == \
        (tmp_path / "s.csv.json").read_text().split('"total_count"')[1][:12]
    b = _table(tmp_path, "b.csv", np.arange(n) % 2 == 0, tq)
    assert main(["fatigue", str(b)]) == 2
    assert "column 'time' holds true/false values, not times" in capsys.readouterr().err
    td = _table(tmp_path, "td.parquet", pd.to_timedelta(np.arange(n), unit="ms"), tq)
    assert main(["fatigue", str(td)]) == 0  # a duration column is seconds from the start
    assert "over 2.999 s" in capsys.readouterr().out


def test_absurd_magnitudes_are_refused(tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    n = 3000
    t = np.arange(n) / 1000.0
    df = pd.DataFrame({"time [s]": t, "torque [N·m]": 1e300 * np.sin(t * 20),
                       "speed_in [rad/s]": 57.0 + np.sin(t), "speed_out [rad/s]": 57.0 + t * 0})
    df.to_csv(tmp_path / "huge.csv", index=False)
    assert main(["fit", str(tmp_path / "huge.csv"), "--model", "linear"]) == 2
    err = capsys.readouterr().err
    assert "channel 'torque' holds values up to 1e+300" in err and "Traceback" not in err


def test_a_scheduler_that_is_no_scheduler(rec: Path, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    m = rec.with_name("m.toml")
    m.write_text(MAP, encoding="utf-8")
    assert main(["batch", str(rec), "--signals", str(m), "--out", str(tmp_path / "b"),
                 "--scheduler", "http://x"]) == 2
    assert "--scheduler http://x: expected a Dask scheduler address" in \
        capsys.readouterr().err


def test_a_gzip_table_of_zeros_is_refused_within_the_budget(tmp_path: Path) -> None:
    """A .csv.gz of 200 MB of zeros without a line end was read whole (MemoryError on a
    bigger one): refused at the first megabyte, in bounded memory."""
    import gzip
    import json
    import os
    import subprocess
    import sys

    p = tmp_path / "zeros.csv.gz"
    with gzip.open(p, "wb", compresslevel=1) as fh:
        fh.write(b"time,torque [N\xc2\xb7m]\n0,")
        for _ in range(200):
            fh.write(b"0" * (1 << 20))
    probe = (
        "import json, sys\n"
        "from pipelines.cli.main import main\n"
        "def hwm():  # KiB: this process's own high water mark (not the parent's)\n"
        "    return int(next(x for x in open('/proc/self/status')\n"
        "                    if x.startswith('VmHWM')).split()[1])\n"
        "base = hwm()\n"
        "rc = main(['fatigue', sys.argv[1]])\n"
        "print(json.dumps({'rc': rc, 'peak_mb': (hwm() - base) / 1024}))\n")
    r = subprocess.run([sys.executable, "-c", probe, str(p)], capture_output=True, text=True,
                       cwd=REPO, env=dict(os.environ, PYTHONDONTWRITEBYTECODE="1"),
                       timeout=120)
    got = json.loads(r.stdout.strip().splitlines()[-1])
    assert got["rc"] == 2 and got["peak_mb"] < 300, got
    assert "zeros.csv.gz: line 2 is longer than 1,048,576 bytes without a line end" in r.stderr


@pytest.mark.parametrize(("args", "message"), [
    (["--scheduler", "tcp://10.0.0.5:8786", "--tls-ca", "ca.pem"],
     "go with --scheduler tls://host:port"),
    (["--tls-ca", "ca.pem"], "go with --scheduler tls://host:port"),
    (["--scheduler", "tls://10.0.0.5:8786", "--tls-ca", "nowhere.pem", "--tls-cert", "c",
      "--tls-key", "k"], "--tls-ca nowhere.pem: no such file"),
    (["--scheduler", "tls://10.0.0.5:8786", "--tls-ca", "nowhere.pem"],
     "--tls-cert is missing"),
    (["--scheduler", "tcp://"], "no host in the address"),
])
def test_scheduler_and_tls_options(rec: Path, tmp_path: Path,
                                   capsys: pytest.CaptureFixture[str], args: list[str],
                                   message: str) -> None:
    m = rec.with_name("m.toml")
    m.write_text(MAP, encoding="utf-8")
    assert main(["batch", str(rec), "--signals", str(m), "--out", str(tmp_path / "b"),
                 *args]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_a_j1939_dbc_without_its_attributes_gets_a_hint(tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str]
                                                        ) -> None:
    """Issue 12: a DBC whose EEC1 carries the generic source address 0xFE and no J1939
    attributes matches no frame of a real engine (SA 0x00); the message says that the PGN
    is on the bus, from whom, and what to change."""
    dbc = tmp_path / "eec1.dbc"
    dbc.write_text('VERSION ""\nNS_ :\nBS_:\nBU_: ECU\n'
                   f'BO_ {0x80000000 | 0x0CF004FE} EEC1: 8 ECU\n'
                   ' SG_ EngSpeed : 24|16@1+ (0.125,0) [0|8031.875] "rpm" ECU\n')
    log = tmp_path / "engine.log"
    log.write_text("".join(f"({1700000000 + i / 100:.6f}) can0 0CF00400#00000000803E0000\n"
                           for i in range(300)))
    m = tmp_path / "m.toml"
    m.write_text('dbc = ["eec1.dbc"]\n[channels.speed_in]\nsource = "EEC1.EngSpeed"\n'
                 'unit = "rpm"\n', encoding="utf-8")
    assert main(["ingest", str(log), "--signals", str(m), "--out",
                 str(tmp_path / "o.parquet")]) == 2
    err = capsys.readouterr().err
    assert "'EEC1.EngSpeed' (channel 'speed_in') has 0 sample(s)" in err
    assert "id 0x0CF004FE (PGN 61444 = 0xF004, source address 0xFE)" in err
    assert "300 frame(s) of PGN 61444, from source address 0x00 (300)" in err
    assert "j1939 = true" in err and "source_address = 0x00" in err
