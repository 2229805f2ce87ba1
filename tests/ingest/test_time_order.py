"""Time order (issue 13 item 3): rows out of order are sorted before the rate and the gaps
are measured; a clock set back is an error (or, with salvage, the stretch before it), never
an interleave of two stretches; the report counts it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipelines.recordings.ingest import ingest
from pipelines.recordings.io.frames import RecordingError

MAP = """[table]
time_column = "time"
[channels.torque]
source = "torque"
unit = "N·m"
"""


def _write(tmp: Path, t: np.ndarray, v: np.ndarray) -> tuple[Path, Path]:
    csv = tmp / "run.csv"
    pd.DataFrame({"time": t, "torque": v}).to_csv(csv, index=False)
    smap = tmp / "run.signals.toml"
    smap.write_text(MAP, encoding="utf-8")
    return csv, smap


def _signal(n: int = 4000) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(n) / 1000.0
    return t, 300.0 * np.sin(2 * np.pi * 2.0 * t) + 100.0


def test_shuffled_rows_are_sorted_before_the_rate_is_measured(tmp_path: Path) -> None:
    t, v = _signal()
    order = np.random.default_rng(1).permutation(t.size)
    csv, smap = _write(tmp_path, t[order], v[order])
    res = ingest(csv, smap)
    assert res.report.rate_hz == pytest.approx(1000.0, rel=1e-9)
    assert res.report.samples == t.size  # was: "4 samples at 1.12 Hz"
    np.testing.assert_allclose(res.table["torque"].to_numpy(), v, atol=1e-9)
    ch = res.report.channels[0].times
    assert ch["non_monotonic"] > 1000 and ch["backward_jumps"] == 0
    assert any("put in time order" in w for w in res.report.warnings)


def test_a_clock_set_back_is_an_error_not_an_interleave(tmp_path: Path) -> None:
    t, v = _signal()
    tj = t.copy()
    tj[2000:] -= 1.0  # the logger's clock was set back 1 s at sample 2000
    csv, smap = _write(tmp_path, tj, v)
    with pytest.raises(RecordingError, match=r"the clock jumps back 0.999 s at sample 2000 "
                                             r"\(1 such jump\(s\)\).*interleave"):
        ingest(csv, smap)
    res = ingest(csv, smap, salvage=True)
    assert res.report.samples == 2000  # the stretch before the jump, on its own grid
    np.testing.assert_allclose(res.table["torque"].to_numpy(), v[:2000], atol=1e-9)
    assert res.report.channels[0].times["backward_jumps"] == 0  # of what was kept
    assert any("2000 sample(s) from there on are dropped" in w for w in res.report.warnings)


ASC = """date Mon Jun 1 08:00:00.000 am 2026
base hex  timestamps absolute
internal events logged
Begin Triggerblock Mon Jun 1 08:00:00.000 am 2026
""" + "".join(f"   {i / 1000:.6f} 1  100             Rx   d 8 {i % 256:02X} 00 00 00 00 00 00 00\n"
              for i in range(50)) + "End TriggerBlock\n"


def test_a_wall_clock_start_is_placed_by_the_maps_time_zone(tmp_path: Path) -> None:
    """Issue 12: BLF and ASC state the logging PC's wall clock without a zone. It is read
    the same on every machine (python-can reads it in this machine's zone), said to be a
    wall clock, and placed by ``[recording] timezone``."""
    import os
    import subprocess
    import sys

    from pipelines.recordings.signals import signal_map_from_dict

    dbc = Path(__file__).resolve().parents[2] / "data" / "dbc" / "ptoid_synthetic.dbc"
    p = tmp_path / "run.asc"
    p.write_text(ASC)
    m = {"dbc": [str(dbc)], "channels": {"torque": {"source": "PtoTorque.ShaftTorque",
                                                    "unit": "N·m"}}}
    res = ingest(p, signal_map_from_dict(m))
    assert res.report.start_time_utc.startswith("2026-06-01T08:00:00")
    assert any("wall clock" in w and "[recording] timezone" in w for w in res.report.warnings)
    res = ingest(p, signal_map_from_dict({**m, "recording": {"timezone": "Europe/Berlin"}}))
    assert res.report.start_time_utc.startswith("2026-06-01T06:00:00")  # CEST is UTC+2
    assert not any("wall clock" in w for w in res.report.warnings)
    probe = ("import sys; from pipelines.recordings.io.can.registry import read_frames; "
             "print(read_frames(sys.argv[1])[1].start_time_ns)")
    got = {subprocess.run([sys.executable, "-c", probe, str(p)], capture_output=True,
                          text=True, env=dict(os.environ, TZ=tz, PYTHONDONTWRITEBYTECODE="1"),
                          cwd=Path(__file__).resolve().parents[2]).stdout.strip()
           for tz in ("UTC", "America/New_York", "Asia/Tokyo")}
    assert len(got) == 1, got  # the same start on every machine
    with pytest.raises(Exception, match="unknown time zone 'Mars/Olympus'"):
        signal_map_from_dict({**m, "recording": {"timezone": "Mars/Olympus"}})
