"""Vendor-style BLF files (written from the format description in :mod:`.blf_spec`) read by
ptoid's BLF reader, checked against the specification and against python-can's BLFReader
frame by frame.

python-can deviates from the specification in one place here: the DLC of a classic frame
with a DLC code 9-15 (CAN_MESSAGE, CAN_MESSAGE2, CAN_ERROR_EXT) is the code (12, 15) or the
FD length of the code (CAN_FD_MESSAGE(_64) without EDL: 32, 64), while the payload is 8
bytes; ptoid's ``dlc`` is the payload length, 8.
"""

from __future__ import annotations

import calendar
import datetime as dt
from pathlib import Path

import can
import numpy as np
import pytest

from pipelines.recordings.io.can import blf as blf_mod
from pipelines.recordings.io.can import read_frames

from . import blf_spec
from .frames import Frame, assert_python_can, assert_spec, corpus

#: a CANoe start at 14:30:05.250 on the logging PC's clock (Berlin summer time, UTC+2)
WALL = dt.datetime(2026, 7, 14, 14, 30, 5, 250000)
WALL_NS = calendar.timegm(WALL.timetuple()) * 10**9 + 250 * 10**6


def _frames(seed: int = 1) -> list[Frame]:
    return corpus(seed, 300, step_ns=10_000)


def _pycan(path: Path) -> list[can.Message]:
    with can.BLFReader(str(path)) as r:
        return list(r)


@pytest.mark.parametrize("compression", ["zlib", "none", "mixed"])
@pytest.mark.parametrize("container", [97, 4096, 1 << 17])
def test_vendor_blf_matches_spec_and_python_can(tmp_path: Path, compression: str,
                                                 container: int) -> None:
    """Every object type (1, 86, 100, 101 with and without extended data, 73), header
    versions 1 and 2, 10 µs and ns time units, skipped object types, containers with and
    without zlib and objects split across containers (97-byte containers cut every
    object)."""
    frames = _frames()
    path = blf_spec.write_blf(tmp_path / "vendor.blf", frames, WALL, container=container,
                              compression=compression, skipped_every=7)
    for vectorised in (True, False):  # the NumPy path and the compiled scanner
        blf_mod.VECTORISED = vectorised
        try:
            table, report = read_frames(path)
        finally:
            blf_mod.VECTORISED = True
        assert report.start_time_ns == WALL_NS
        assert report.skipped_lines == len(range(0, len(frames), 7))
        assert_spec(table, frames, start_ns=WALL_NS)
    assert table.is_brs.any() and table.is_esi.any() and table.is_error.any()
    messages = _pycan(path)
    assert_python_can(table, messages, deviations={"dlc"})
    # python-can's start is the same wall clock read as UTC
    assert messages[0].timestamp == pytest.approx((WALL_NS + frames[0].t_ns) / 1e9, abs=1e-6)


def test_classic_big_dlc_is_eight_bytes_in_every_object_type(tmp_path: Path) -> None:
    """A classic frame with DLC code 9-15 has 8 data bytes in CAN_MESSAGE, CAN_MESSAGE2,
    CAN_FD_MESSAGE and CAN_FD_MESSAGE_64 without EDL, and CAN_ERROR_EXT."""
    frames = []
    kinds = (1, 86, 100, 101, 73)
    for code in range(9, 16):
        for j, kind in enumerate(kinds):
            frames.append(Frame(t_ns=(len(frames) + 1) * 10_000, bus=1, ident=0x100 + code,
                                error=kind == 73, code=code, data=bytes(range(j, j + 8))))
    path = blf_spec.write_blf(tmp_path / "dlc.blf", frames, WALL,
                              kind=lambda k, f: kinds[k % len(kinds)])
    table, _ = read_frames(path)
    assert_spec(table, frames, start_ns=WALL_NS)
    assert set(table.dlc.tolist()) == {8}
    assert table.data.shape[1] == 8  # no 64-column table for classic frames
    messages = _pycan(path)
    # python-can: the code (1, 86, 73) or the FD length of the code (100, 101)
    theirs = {(k % len(kinds), m.dlc) for k, m in enumerate(messages)}
    assert (0, 15) in theirs and (2, 64) in theirs and (3, 64) in theirs
    assert all(len(m.data) == 8 for m in messages)
    assert_python_can(table, messages, deviations={"dlc"})


def test_fd_64_byte_payload_and_flags(tmp_path: Path) -> None:
    """CAN_FD_MESSAGE (100) and CAN_FD_MESSAGE_64 (101) with 64 bytes and each BRS/ESI
    combination: all 64 bytes and both flags come back (the issue's 3-byte payload)."""
    data = bytes(range(64))
    frames = [Frame(t_ns=(k + 1) * 1234, bus=2, ident=0x18DAF100 + k, ext=True, fd=True,
                    brs=bool(k & 1), esi=bool(k & 2), code=15, data=data) for k in range(8)]
    path = blf_spec.write_blf(tmp_path / "fd.blf", frames, WALL,
                              kind=lambda k, f: (100, 101)[k // 4])
    table, _ = read_frames(path)
    assert_spec(table, frames, start_ns=WALL_NS)
    assert (table.dlc == 64).all() and (table.data == np.frombuffer(data, np.uint8)).all()
    assert_python_can(table, _pycan(path))
