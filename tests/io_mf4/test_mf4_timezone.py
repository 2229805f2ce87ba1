"""An MF4 bus log whose header has the local-time flag (python-can's MF4Writer: the logging
PC's wall clock, no zone) is placed in UTC by the zone, as a BLF; a UTC header is not."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pipelines.recordings.ingest import ingest
from pipelines.recordings.io.can import read_frames

ROOT = Path(__file__).resolve().parents[2]
MAP = ROOT / "data" / "synthetic" / "backlash.blf.signals.toml"
BLF = ROOT / "data" / "synthetic" / "backlash.blf"

WRITE = """
import sys, can
t0 = float(sys.argv[2])
with can.LogReader(sys.argv[3]) as r:
    msgs = [m for _, m in zip(range(6000), r)]
w = can.Logger(sys.argv[1])
base = msgs[0].timestamp
for m in msgs:
    m.timestamp = t0 + (m.timestamp - base)
    w.on_message_received(m)
w.stop()
"""


@pytest.fixture(scope="module")
def berlin_mf4(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int]:
    """python-can's writer run in Europe/Berlin; the first frame at a known UTC instant."""
    if not Path("/usr/share/zoneinfo/Europe/Berlin").exists():
        pytest.skip("no tz database for Europe/Berlin on this machine")
    path = tmp_path_factory.mktemp("tz") / "berlin.mf4"
    t0 = int(time.time()) - 60  # a live log: written now (the writer's header is 'now')
    env = dict(os.environ, TZ="Europe/Berlin")
    subprocess.run([sys.executable, "-c", WRITE, str(path), str(t0), str(BLF)], env=env,
                   check=True, timeout=120)
    return path, t0 * 10**9


def test_local_time_header_is_a_wall_clock(berlin_mf4: tuple[Path, int]) -> None:
    path, t0_ns = berlin_mf4
    _, rep = read_frames(path)
    assert rep.wall_clock is True
    # the frames read as if UTC are Berlin's wall clock: UTC + 1 h or + 2 h
    shift = rep.start_time_ns - t0_ns
    assert min(abs(shift - 3600 * 10**9), abs(shift - 7200 * 10**9)) < 1000, shift  # 1 µs


def test_zone_places_the_start_in_utc(berlin_mf4: tuple[Path, int]) -> None:
    path, t0_ns = berlin_mf4
    res = ingest(path, MAP, timezone="Europe/Berlin")
    attrs = res.table.attrs
    assert attrs["clock"] == "wall clock" and attrs["timezone"] == "Europe/Berlin"
    assert abs(attrs["start_time_ns"] - t0_ns) < 2_000_000  # the grid's first sample
    bare = ingest(path, MAP)
    d = bare.table.attrs["start_time_ns"] - attrs["start_time_ns"]
    assert min(abs(d - 3600 * 10**9), abs(d - 7200 * 10**9)) < 1000, d
    assert any("wall clock" in w and "--timezone" in w for w in bare.report.warnings)


def test_utc_header_is_not_shifted(tmp_path: Path) -> None:
    from asammdf import MDF

    src = tmp_path / "local.mf4"
    subprocess.run([sys.executable, "-c", WRITE, str(src), "1780300800", str(BLF)],
                   check=True, timeout=120)
    _, rep0 = read_frames(src)
    with MDF(src) as mdf:  # the same file with a UTC header (offsets valid, zone 0)
        mdf.header.time_flags = 2
        out = Path(mdf.save(tmp_path / "utc.mf4", overwrite=True))
    _, rep = read_frames(out)
    assert rep.wall_clock is False and rep.start_time_ns == rep0.start_time_ns
    res = ingest(out, MAP, timezone="Europe/Berlin")
    assert res.table.attrs["clock"] == "epoch"
    assert abs(res.table.attrs["start_time_ns"] - rep.start_time_ns) < 2_000_000
