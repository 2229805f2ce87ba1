"""Time zones (issue 12 item 4): a CANoe-style BLF written on a PC at UTC+2 (Berlin summer
time) gets the right UTC start with ``--timezone Europe/Berlin``; the zone goes into the
metadata and the report shows it."""

from __future__ import annotations

import calendar
import datetime as dt
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipelines.cli.main import main
from pipelines.recordings.io.can import read_frames
from pipelines.recordings.timezones import clock_metadata, local_text, wall_clock_offset_ns

from . import blf_spec
from .frames import Frame

ROOT = Path(__file__).resolve().parents[2]
SYN = ROOT / "data" / "synthetic"
#: the recording's true start, UTC, and the wall clock CANoe wrote on the PC in Berlin
UTC_START = dt.datetime(2026, 6, 1, 8, 0, 0, 250000)
BERLIN_WALL = UTC_START + dt.timedelta(hours=2)


def _ns(t: dt.datetime) -> int:
    return calendar.timegm(t.timetuple()) * 10**9 + t.microsecond * 1000


@pytest.fixture(scope="module")
def canoe_blf(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """linear.blf's frames re-written as CANoe writes a BLF: start = Berlin wall clock."""
    table, report = read_frames(SYN / "linear.blf")
    start = report.start_time_ns or 0
    frames = [Frame(t_ns=int(table.timestamp[k]) - start, bus=1,
                    ident=int(table.arbitration_id[k]), ext=bool(table.is_extended[k]),
                    code=int(table.dlc[k]), data=table.data[k, :table.dlc[k]].tobytes())
              for k in range(len(table))]
    folder = tmp_path_factory.mktemp("tz")
    rec = blf_spec.write_blf(folder / "canoe.blf", frames, BERLIN_WALL)
    smap = folder / "canoe.blf.signals.toml"
    text = (SYN / "linear.blf.signals.toml").read_text()
    smap.write_text(text.replace('"../dbc/', f'"{(ROOT / "data" / "dbc").as_posix()}/'))
    return rec, smap


def test_offset_follows_daylight_saving() -> None:
    assert wall_clock_offset_ns(_ns(dt.datetime(2026, 7, 1, 12)), "Europe/Berlin") == 2 * 3600e9
    assert wall_clock_offset_ns(_ns(dt.datetime(2026, 1, 1, 12)), "Europe/Berlin") == 3600e9
    assert wall_clock_offset_ns(_ns(dt.datetime(2026, 1, 1, 12)), "America/Chicago") == -6 * 3600e9
    assert local_text(_ns(UTC_START), "Europe/Berlin") == \
        "2026-06-01 10:00:00.250 Europe/Berlin (UTC+02:00)"
    assert clock_metadata("x.log", "can", 0, None)["clock"] == "epoch"
    assert clock_metadata("x.asc.gz", "can", 0, "UTC")["clock"] == "wall clock"
    assert clock_metadata("x.TRC", "can", 0, None)["clock"] == "wall clock"
    assert clock_metadata("x.blf", "can", None, None)["clock"] == "relative"


def test_ingest_with_timezone_gives_the_utc_start(canoe_blf: tuple[Path, Path],
                                                  tmp_path: Path) -> None:
    rec, smap = canoe_blf
    out = tmp_path / "t.parquet"
    assert main(["ingest", str(rec), "--signals", str(smap), "--out", str(out),
                 "--timezone", "Europe/Berlin"]) == 0
    rep = json.loads(out.with_name("t.report.json").read_text())
    # the header's start, placed in UTC; the table starts at its first sample (49 µs on)
    assert rep["reader"]["start_time_ns"] == _ns(UTC_START)
    assert rep["start_time_utc"] == "2026-06-01T08:00:00.250049+00:00"
    assert rep["clock"] == {"clock": "wall clock", "timezone": "Europe/Berlin",
                            "utc_offset": "+02:00"}
    assert not any("wall clock" in w for w in rep["warnings"])
    attrs = pd.read_parquet(out).attrs
    assert attrs["start_time_utc"] == rep["start_time_utc"]
    assert (attrs["timezone"], attrs["utc_offset"]) == ("Europe/Berlin", "+02:00")
    # without a zone: the wall clock, shown as if UTC, and a warning that says how to place it
    assert main(["ingest", str(rec), "--signals", str(smap), "--out", str(out)]) == 0
    rep = json.loads(out.with_name("t.report.json").read_text())
    assert rep["start_time_utc"] == "2026-06-01T10:00:00.250049+00:00"
    assert rep["clock"]["timezone"] is None
    assert any("--timezone Europe/Berlin" in w for w in rep["warnings"])


def test_timezone_option_overrides_the_map_and_bad_zone_is_one_line(
        canoe_blf: tuple[Path, Path], tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    rec, smap = canoe_blf
    m2 = tmp_path / "tokyo.signals.toml"
    m2.write_text(smap.read_text() + '\n[recording]\ntimezone = "Asia/Tokyo"\n')
    out = tmp_path / "t.parquet"
    assert main(["ingest", str(rec), "--signals", str(m2), "--out", str(out)]) == 0
    rep = json.loads(out.with_name("t.report.json").read_text())
    assert rep["start_time_utc"] == "2026-06-01T01:00:00.250049+00:00"  # 10:00 in Tokyo
    assert main(["ingest", str(rec), "--signals", str(m2), "--out", str(out),
                 "--timezone", "Europe/Berlin"]) == 0
    rep = json.loads(out.with_name("t.report.json").read_text())
    assert rep["start_time_utc"] == "2026-06-01T08:00:00.250049+00:00"
    capsys.readouterr()
    assert main(["ingest", str(rec), "--signals", str(smap), "--out", str(out),
                 "--timezone", "Mars/Olympus"]) == 2
    err = capsys.readouterr().err.strip()
    assert "unknown time zone 'Mars/Olympus'" in err and "--timezone" in err
    assert "Traceback" not in err and len(err.splitlines()) == 1


#: a valid 1x1 PNG: the figures are tested elsewhere, drawing them is 3/4 of a report's time
TINY_PNG = bytes.fromhex("89504e470d0a1a0a0000000d4948445200000001000000010806000000"
                         "1f15c4890000000d49444154789c63f8ffff3f0005fe02fea7d6a4a800"
                         "00000049454e44ae426082")


def test_report_shows_the_zone(canoe_blf: tuple[Path, Path], tmp_path: Path,
                               monkeypatch: pytest.MonkeyPatch) -> None:
    from pipelines.plots import report as figures

    monkeypatch.setattr(figures, "to_png", lambda fig: TINY_PNG)
    rec, smap = canoe_blf
    shutil.copy(smap, tmp_path / smap.name)
    out = tmp_path / "rep"
    assert main(["report", str(rec), "--signals", str(smap), "--model", "linear",
                 "--no-operating-point", "--timezone", "Europe/Berlin", "--out",
                 str(out)]) == 0
    html = (out / "report.html").read_text()
    meta = re.search(r"start [^·]*·", html)
    assert meta is not None
    assert meta.group(0).startswith("start 2026-06-01 08:00:00.250 UTC = 2026-06-01 "
                                    "10:00:00.250 Europe/Berlin (UTC+02:00)")
    result = json.loads((out / "result.json").read_text())
    assert "Europe/Berlin" in json.dumps(result)


def test_batch_places_the_start_and_redoes_another_zone(canoe_blf: tuple[Path, Path],
                                                        tmp_path: Path) -> None:
    """``ptoid batch --timezone``: the zone reaches every recording's ingest and is part of
    the settings (a result made without it is redone, an unchanged one skipped)."""
    from pipelines.products.batch import run_batch

    full, smap = canoe_blf
    table, report = read_frames(full)  # its first 0.3 s: the fit is not the point here
    keep = table.timestamp < table.timestamp[0] + 300_000_000
    start = report.start_time_ns or 0
    frames = [Frame(t_ns=int(table.timestamp[k]) - start, bus=1,
                    ident=int(table.arbitration_id[k]), ext=bool(table.is_extended[k]),
                    code=int(table.dlc[k]), data=table.data[k, :table.dlc[k]].tobytes())
              for k in np.flatnonzero(keep)]
    rec = blf_spec.write_blf(tmp_path / "short.blf", frames, BERLIN_WALL)
    out = tmp_path / "out"
    kw = dict(out=out, signals=smap, model="linear", workers=0, job="internal",
              progress=False)
    res = run_batch([rec], timezone="Europe/Berlin", **kw)  # type: ignore[arg-type]
    assert res.processed and not res.failed
    doc = json.loads(next(out.glob("*/result.json")).read_text())
    assert doc["ingest"]["start_time_utc"].startswith("2026-06-01T08:00:00.25")
    assert doc["ingest"]["clock"]["timezone"] == "Europe/Berlin"
    again = run_batch([rec], timezone="Europe/Berlin", **kw)  # type: ignore[arg-type]
    assert again.skipped and not again.processed
    other = run_batch([rec], **kw)  # type: ignore[arg-type]
    assert other.processed
    doc = json.loads(next(out.glob("*/result.json")).read_text())
    assert doc["ingest"]["start_time_utc"].startswith("2026-06-01T10:00:00.25")
