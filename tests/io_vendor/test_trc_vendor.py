"""PEAK TRC files of versions 1.0-2.1 (written after PEAK's specification, :mod:`.trc_spec`)
read by ptoid's TRC reader, checked against the specification and python-can's TRCReader.

python-can's deviations from the specification, asserted as such:

- FE (an FD frame with ESI) is read as BRS and ESI, BI (BRS and ESI) as ESI only;
- the 2.x ``dlc`` of an FD frame is the DLC code (2.0 converts its length to one);
- error frames (1.x ``Error``, 2.x ``ER``) are skipped, and a 1.0 ``ERROR`` line raises;
- version 1.2 is not known and read with the 1.0 layout (the bus column taken for the id);
- a classic frame with DLC code 9-15 in a 1.x file is dropped (it looks for 9-15 bytes).
"""

from __future__ import annotations

import calendar
import datetime as dt
from pathlib import Path

import can
import pytest

from pipelines.recordings.io.can import read_frames

from . import trc_spec
from .frames import Frame, assert_python_can, assert_spec, corpus

WALL = dt.datetime(2026, 7, 14, 14, 30, 5, 250000)
WALL_NS = calendar.timegm(WALL.timetuple()) * 10**9 + 250 * 10**6


def _pycan(path: Path) -> list[can.Message]:
    with can.TRCReader(str(path)) as r:
        return list(r)


def _frames(version: str, seed: int, **kw: object) -> list[Frame]:
    return corpus(seed, 150, fd=version >= "2.0", step_ns=trc_spec.RESOLUTION[version],
                  buses=1 if version in ("1.0", "1.1", "2.0") else 2, **kw)  # type: ignore[arg-type]


@pytest.mark.parametrize("version", trc_spec.VERSIONS)
def test_every_version_matches_spec(tmp_path: Path, version: str) -> None:
    """Every layout: classic DLC 9-15, remote and error frames, FD types with BRS/ESI,
    status, warning and event lines skipped."""
    frames = _frames(version, 11)
    path = trc_spec.write_trc(tmp_path / "v.trc", frames, version, WALL)
    table, report = read_frames(path)
    if version == "1.0":  # no start time in 1.0
        assert report.start_time_ns is None and not table.absolute
        start = 0
    else:
        assert abs(report.start_time_ns - WALL_NS) < 10_000  # 10 decimals of a day: 8.6 µs
        start = report.start_time_ns
    assert_spec(table, frames, start_ns=start, error_payload=False)
    assert table.is_error.any() and report.skipped_lines > 0
    if version >= "2.0":
        assert table.is_brs.any() and table.is_esi.any() and (table.dlc == 64).any()


DEVIATIONS = {"1.1": set(), "1.3": set(), "2.0": {"dlc", "is_brs"},
              "2.1": {"dlc", "is_brs"}}


@pytest.mark.parametrize("version", sorted(DEVIATIONS))
def test_python_can_agrees_where_it_reads(tmp_path: Path, version: str) -> None:
    frames = _frames(version, 12, big_dlc=False)
    path = trc_spec.write_trc(tmp_path / "v.trc", frames, version, WALL)
    table, _ = read_frames(path)
    frames_only = table.select(~table.is_error)
    messages = _pycan(path)
    assert len(messages) == len(frames_only) < len(table)  # python-can skips error frames
    assert_python_can(frames_only, messages, deviations=DEVIATIONS[version],
                      channel=lambda c: str(int(c) - 1))  # type: ignore[call-overload]
    if version >= "2.0":  # FE and BI, as python-can reads them
        kinds = {(f.brs, f.esi): (m.bitrate_switch, m.error_state_indicator)
                 for f, m in zip([f for f in frames if not f.error], messages, strict=True)
                 if f.fd}
        assert kinds[(False, True)] == (True, True) and kinds[(True, True)] == (False, True)


def test_python_can_on_1_0_and_1_2(tmp_path: Path) -> None:
    """1.0 without error lines agrees; with one python-can raises; 1.2 it misreads."""
    frames = _frames("1.0", 13, error=False, big_dlc=False)
    path = trc_spec.write_trc(tmp_path / "a.trc", frames, "1.0", WALL)
    table, _ = read_frames(path)
    assert_python_can(table, _pycan(path), channel=lambda c: str(int(c) - 1))  # type: ignore[call-overload]
    bad = trc_spec.write_trc(tmp_path / "b.trc", _frames("1.0", 13), "1.0", WALL)
    with pytest.raises(ValueError):
        _pycan(bad)
    frames = _frames("1.2", 14, error=False, big_dlc=False)
    path = trc_spec.write_trc(tmp_path / "c.trc", frames, "1.2", WALL)
    table, _ = read_frames(path)
    assert_spec(table, frames, start_ns=table.timestamp[0] - frames[0].t_ns)
    try:
        theirs = _pycan(path)
    except (ValueError, IndexError):
        return  # or it cannot read the file at all
    assert [m.arbitration_id for m in theirs] != table.arbitration_id.tolist()


def test_classic_big_dlc_in_1x(tmp_path: Path) -> None:
    """A 1.3 frame with DLC code 12 and 8 bytes is 8 bytes; python-can drops it."""
    frames = [Frame(t_ns=1000 * (k + 1), bus=1, ident=0x100 + k, code=9 + k % 7,
                    data=bytes(range(k, k + 8))) for k in range(7)]
    path = trc_spec.write_trc(tmp_path / "d.trc", frames, "1.3", WALL, events=False)
    table, _ = read_frames(path)
    assert_spec(table, frames, start_ns=table.timestamp[0] - 1000)
    assert (table.dlc == 8).all()
    assert _pycan(path) == []
