"""Vendor-style ASC files (written as CANoe writes them, :mod:`.asc_spec`) read by ptoid's
ASC reader, checked against the specification and python-can's ASCReader frame by frame.

python-can's deviations from the specification, asserted as such:

- a classic ``d`` line with a DLC code 9-15 gets ``dlc`` 12-64 with 8 bytes (ours: 8);
- every ``CANFD`` line is a CAN FD frame, also a classic frame logged on an FD channel
  (EDL clear in the flags column), and a ``CANFD`` line of data length 0 is a remote frame,
  also a data frame with DLC 0 (ours: the flags column says);
- ``timestamps relative`` is ignored (each time is the time since the previous event);
- a German date with a month name it does not know (``Mrz``) raises when its absolute
  mode reads the date; its 12 h parsing depends on this machine's locale;
- it reads the file in this machine's encoding: a CANoe file in cp1252 with ``Mär`` raises
  ``UnicodeDecodeError`` on a UTF-8 machine (ours: UTF-8, else cp1252).
"""

from __future__ import annotations

import calendar
import datetime as dt
from pathlib import Path

import can
import numpy as np
import pytest

from pipelines.recordings.io.can import read_frames
from pipelines.recordings.io.can.asc_date import parse_asc_date
from pipelines.recordings.io.frames import RecordingError

from . import asc_spec
from .frames import Frame, assert_python_can, assert_spec, corpus

WALL = dt.datetime(2026, 7, 14, 14, 30, 5, 250000)


def _ns(wall: dt.datetime) -> int:
    return calendar.timegm(wall.timetuple()) * 10**9 + wall.microsecond * 1000


def _pycan(path: Path) -> list[can.Message]:
    with can.ASCReader(str(path)) as r:
        return list(r)


def _classic_only(seed: int) -> list[Frame]:
    return corpus(seed, 150, fd=False)


@pytest.mark.parametrize("base", [16, 10])
@pytest.mark.parametrize("blocks", [1, 3])
def test_classic_lines(tmp_path: Path, base: int, blocks: int) -> None:
    """Classic ``d``/``r``/ErrorFrame lines, hex and dec, one or several trigger blocks,
    statistics events between the frames."""
    frames = _classic_only(2)
    path = asc_spec.write_asc(tmp_path / "c.asc", frames, WALL, base=base, canfd="none",
                              trigger_blocks=blocks)
    table, report = read_frames(path)
    assert report.start_time_ns == _ns(WALL)
    assert_spec(table, frames, start_ns=_ns(WALL), error_payload=False)
    assert_python_can(table, _pycan(path), deviations={"dlc"}, error_ids=False)


@pytest.mark.parametrize("base", [16, 10])
@pytest.mark.parametrize("names", [False, True])
def test_canfd_lines(tmp_path: Path, base: int, names: bool) -> None:
    """FD frames in the CANFD syntax (with and without symbolic names), classic frames in
    the classic syntax: python-can agrees on everything but the classic DLC 9-15 and the
    FD frames with DLC 0 (remote, it says)."""
    frames = corpus(3, 200)
    path = asc_spec.write_asc(tmp_path / "fd.asc", frames, WALL, base=base, names=names)
    table, _ = read_frames(path)
    assert_spec(table, frames, start_ns=_ns(WALL), error_payload=False)
    assert table.is_brs.any() and table.is_esi.any() and (table.dlc == 64).any()
    assert_python_can(table, _pycan(path), deviations={"dlc", "is_remote"}, error_ids=False)


def test_canfd_channel_logs_classic_frames_in_canfd_syntax(tmp_path: Path) -> None:
    """On a CAN FD channel CANoe writes classic frames (and remote frames) as CANFD lines
    with EDL clear: they stay classic frames, remote only with the RTR flag."""
    frames = corpus(4, 200)
    path = asc_spec.write_asc(tmp_path / "all.asc", frames, WALL, canfd="all")
    table, _ = read_frames(path)
    assert_spec(table, frames, start_ns=_ns(WALL), error_payload=False)
    messages = _pycan(path)
    assert_python_can(table, messages, deviations={"is_fd", "is_remote"},
                      error_ids=False)
    zero = [k for k, f in enumerate(frames) if not f.remote and not f.error and not f.data]
    assert zero and all(messages[k].is_remote_frame for k in zero)  # python-can: remote
    assert not table.is_remote[zero].any()


def test_relative_timestamps(tmp_path: Path) -> None:
    """``timestamps relative``: each time is the delta to the previous event; python-can
    reads the deltas as times."""
    frames = corpus(5, 150)
    path = asc_spec.write_asc(tmp_path / "rel.asc", frames, WALL, relative=True,
                              trigger_blocks=2)
    table, _ = read_frames(path)
    assert_spec(table, frames, start_ns=_ns(WALL), error_payload=False)
    messages = _pycan(path)
    deltas = np.array([m.timestamp for m in messages])
    np.testing.assert_allclose(deltas, np.diff([0] + [f.t_ns for f in frames]) / 1e9,
                               atol=1e-7)
    for m, t in zip(messages, np.cumsum(deltas), strict=True):
        m.timestamp = float(t)
    assert_python_can(table, messages, deviations={"dlc", "is_remote"}, error_ids=False)


DATES = [("en", 12, True), ("en", 12, False), ("en", 24, True), ("en", 24, False),
         ("de", 24, True), ("de", 24, False), ("de-win", 24, True), ("de", 12, True)]


@pytest.mark.parametrize(("locale", "clock", "ms"), DATES)
@pytest.mark.parametrize("wall", [WALL, dt.datetime(2026, 3, 2, 0, 5, 9, 7000),
                                  dt.datetime(2025, 12, 31, 12, 59, 59, 999000)])
def test_dates_in_every_locale(tmp_path: Path, locale: str, clock: int, ms: bool,
                               wall: dt.datetime) -> None:
    """English and German names, 12/24 h, with and without ms: the wall clock as written,
    the same on every machine (midnight and noon in 12 h: 12:05 am, 12:59 pm)."""
    frames = _classic_only(6)[:20]
    enc = "cp1252" if locale != "en" else "ascii"
    path = asc_spec.write_asc(tmp_path / "d.asc", frames, wall, locale=locale, clock=clock,
                              ms=ms, canfd="none")
    if locale != "en":  # CANoe writes the PC's code page; a UTF-8 file reads the same
        text = path.read_text("latin-1")
        path.write_bytes(text.encode(enc))
    table, report = read_frames(path)
    expect = wall if ms else wall.replace(microsecond=0)
    assert report.start_time_ns == _ns(expect)
    assert_spec(table, frames, start_ns=_ns(expect), error_payload=False)
    utf8 = tmp_path / "u.asc"
    utf8.write_text(path.read_bytes().decode(enc), encoding="utf-8")
    assert read_frames(utf8)[1].start_time_ns == _ns(expect)
    # python-can reads text in this machine's encoding (its ASCReader does not pass an
    # encoding on): a cp1252 'Mär' fails on a UTF-8 machine, so it reads the UTF-8 copy
    if "ä" in text_of(path, enc):
        with pytest.raises(UnicodeDecodeError):
            _pycan(path)
    assert_python_can(table, _pycan(utf8), deviations={"dlc"}, error_ids=False)


def text_of(path: Path, enc: str) -> str:
    return path.read_bytes().decode(enc)


def test_python_can_misses_windows_german_months() -> None:
    """python-can's absolute mode cannot read 'Mrz' (German Windows' March)."""
    text = asc_spec.asc_date(dt.datetime(2026, 3, 4, 9, 5), "de-win", 24)
    assert "Mrz" in text
    with pytest.raises(ValueError):
        can.ASCReader._datetime_to_timestamp(text.split(" ", 1)[1])
    assert parse_asc_date(text) == dt.datetime(2026, 3, 4, 9, 5)


def test_unreadable_date_is_named(tmp_path: Path) -> None:
    frames = _classic_only(7)[:5]
    path = asc_spec.write_asc(tmp_path / "bad.asc", frames, WALL, canfd="none")
    text = path.read_text().replace(asc_spec.asc_date(WALL), "Tue Foo 14 14:30:05 2026")
    path.write_text(text)
    # the trigger block's date (line 5) is read first
    with pytest.raises(RecordingError, match=r"bad\.asc, line 5: an ASC date that is not "
                                             r"understood.*'Tue Foo 14"):
        read_frames(path)
    table, report = read_frames(path, salvage=True)
    assert len(table) == 5 and report.start_time_ns is None and not table.absolute
    assert [g[0] for g in report.garbled] == [5, 1]


def test_spec_frames_cover_every_dlc() -> None:
    """The corpus holds every classic and FD DLC code (a test that cannot miss them)."""
    frames = corpus(3, 0)
    assert {f.code for f in frames if not f.fd and not f.remote and not f.error} == set(range(16))
    assert {f.code for f in frames if f.fd} == set(range(16))
    assert {(f.brs, f.esi) for f in frames if f.fd} == {(a, b) for a in (0, 1) for b in (0, 1)}
