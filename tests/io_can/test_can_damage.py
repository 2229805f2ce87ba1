"""Every bad-input case: a clear error, or with salvage the readable part and a report that
says exactly what was lost."""

from __future__ import annotations

import re
import struct
import zlib
from pathlib import Path

import can
import numpy as np
import pytest
from conftest import random_messages, write_log

from pipelines.recordings.io.can import read_frames
from pipelines.recordings.io.can.blf import FILE_HEADER, OBJ_BASE
from pipelines.recordings.io.frames import FrameTable, RecordingError


def _blf(tmp_path: Path, n: int = 6000, name: str = "rec.blf") -> tuple[Path, FrameTable]:
    path = write_log(tmp_path / name, random_messages(n, seed=5))
    return path, read_frames(path)[0]


def _containers(raw: bytes) -> list[tuple[int, int]]:
    """(offset, size) of the top-level objects."""
    off = struct.unpack_from("<L", raw, 4)[0]
    out = []
    while off < len(raw):
        _s, _h, _v, size, _t = OBJ_BASE.unpack_from(raw, off)
        out.append((off, size))
        off += size + size % 4
    return out


def _is_prefix_subsequence(part: FrameTable, full: FrameTable) -> bool:
    """``part``'s frames appear in ``full`` in the same order (greedy match of rows)."""
    j = 0
    w = part.data.shape[1]
    for k in range(len(part)):
        while j < len(full) and not (full.timestamp[j] == part.timestamp[k]
                                     and full.arbitration_id[j] == part.arbitration_id[k]
                                     and np.array_equal(full.data[j, :w], part.data[k])):
            j += 1
        if j == len(full):
            return False
        j += 1
    return True


def test_blf_cut_short(tmp_path: Path) -> None:
    path, full = _blf(tmp_path)
    raw = path.read_bytes()
    conts = _containers(raw)
    off, size = conts[len(conts) // 2]
    cut = off + size // 2
    short = tmp_path / "short.blf"
    short.write_bytes(raw[:cut])
    with pytest.raises(RecordingError, match=rf"short.blf: file ends at byte {cut} inside the "
                                             rf"log container that starts at byte {off}"):
        read_frames(short)
    table, report = read_frames(short, salvage=True)
    assert report.truncated_at == off and "cut short" in report.damage
    assert 0 < len(table) < len(full)
    # everything before the damaged container, plus what its first half holds, in order
    np.testing.assert_array_equal(table.timestamp, full.timestamp[:len(table)])
    before = read_frames(_write(tmp_path / "before.blf", raw[:off]), salvage=True)[0]
    assert len(table) > len(before)


def _write(path: Path, raw: bytes) -> Path:
    path.write_bytes(raw)
    return path


def test_blf_cut_at_container_boundary(tmp_path: Path) -> None:
    """The header's file size tells a clean cut between two containers."""
    path, full = _blf(tmp_path)
    raw = path.read_bytes()
    off, _ = _containers(raw)[2]
    short = _write(tmp_path / "b.blf", raw[:off])
    with pytest.raises(RecordingError, match=rf"file is {off} bytes but its header says "
                                             rf"{len(raw)}"):
        read_frames(short)
    table, report = read_frames(short, salvage=True)
    assert report.truncated_at == off
    np.testing.assert_array_equal(table.timestamp, full.timestamp[:len(table)])


def test_blf_flipped_byte(tmp_path: Path) -> None:
    path, full = _blf(tmp_path)
    raw = bytearray(path.read_bytes())
    conts = _containers(bytes(raw))
    off, size = conts[1]
    raw[off + 32 + size // 3] ^= 0x5A
    bad = _write(tmp_path / "flip.blf", bytes(raw))
    with pytest.raises(RecordingError, match=rf"log container at byte {off} .* does not "
                                             r"decompress"):
        read_frames(bad)
    table, report = read_frames(bad, salvage=True)
    assert f"log container at byte {off}" in report.damage
    assert report.garbled and report.garbled[0][0] == off
    assert _is_prefix_subsequence(table, full)
    # lost: that container's frames (about 128 KiB / 48 B... for this mix) plus straddlers
    _m, usize = struct.unpack_from("<H6xL4x", raw, off + 16)
    lost = len(full) - len(table)
    assert 0 < lost <= usize // 48 + 2
    # python-can raises zlib.error on the same file
    with pytest.raises(zlib.error):
        list(can.LogReader(str(bad)))


def _blf_with_objects(tmp_path: Path, objects: bytes, name: str) -> Path:
    """A BLF file of one uncompressed container holding ``objects``."""
    body = struct.pack("<H6xL4x", 0, len(objects)) + objects
    size = OBJ_BASE.size + len(body)
    cont = OBJ_BASE.pack(b"LOBJ", 16, 1, size, 10) + body + b"\0" * (size % 4)
    head = FILE_HEADER.pack(b"LOGG", 144, 5, 0, 0, 0, 2, 6, 8, 1, 144 + len(cont), 0, 3, 0,
                            *([0] * 16))
    return _write(tmp_path / name, head + b"\0" * (144 - FILE_HEADER.size) + cont)


def _can_obj(ts: int, can_id: int, payload: bytes, size: int | None = None) -> bytes:
    data = struct.pack("<HBBL8s", 1, 0, len(payload), can_id, payload)
    return (OBJ_BASE.pack(b"LOBJ", 32, 1, 48 if size is None else size, 1)
            + struct.pack("<LHHQ", 2, 0, 0, ts) + data)


def test_blf_zero_size_object(tmp_path: Path) -> None:
    """python-can loops forever on an object of size 0; here it is damage at its offset."""
    objs = _can_obj(1000, 0x100, b"\x01") + _can_obj(2000, 0x101, b"\x02", size=0) \
        + _can_obj(3000, 0x102, b"\x03")
    path = _blf_with_objects(tmp_path, objs, "zero.blf")
    with pytest.raises(RecordingError, match=r"damaged object at byte 48 of the object stream "
                                             r"\(log container at byte 144\)"):
        read_frames(path)
    table, report = read_frames(path, salvage=True)
    assert table.arbitration_id.tolist() == [0x100, 0x102]
    assert table.timestamp.tolist() == [1000, 3000] and not table.absolute
    assert report.garbled == [(144, objs[48:64].hex())] and "damaged object" in report.damage


def test_blf_oversized_object_and_unknown_types(tmp_path: Path) -> None:
    unknown = OBJ_BASE.pack(b"LOBJ", 32, 1, 40, 999) + struct.pack("<LHHQ", 2, 0, 0, 5) + b"x" * 8
    objs = _can_obj(1000, 0x100, b"\x01") + unknown + _can_obj(2000, 0x7FF, b"\x02",
                                                              size=1 << 30)
    path = _blf_with_objects(tmp_path, objs, "big.blf")
    with pytest.raises(RecordingError, match="damaged object at byte 88"):
        read_frames(path)
    table, report = read_frames(path, salvage=True)
    assert table.arbitration_id.tolist() == [0x100] and report.skipped_lines == 1


def test_not_a_blf(tmp_path: Path) -> None:
    path = _write(tmp_path / "x.blf", b"hello world, not a blf" * 10)
    with pytest.raises(RecordingError, match='not a BLF file'):
        read_frames(path)


GARBAGE = {
    ".log": ("(1700000000.000100) can0 123#0102\n", "(1700000000.000200) can0 12G#01\n"),
    ".asc": ("   0.000100 1  123             Rx   d 2 01 02\n",
             "   0.000200 1  123             Rx   d 8 01 02\n"),
    ".csv": ("1700000000.0001,0x123,0,0,0,2,AQI=\n", "1700000000.0002,0x123,0,0,0,2,A@I=\n"),
    ".trc": ("      1         0.100 DT  1 0123     Rx -  2    01 02\n",
             "      2         0.200 DT  1 0123     Rx -  3    01 02\n"),
}
HEADERS = {
    ".log": "",
    ".asc": "date Tue Nov 14 22:13:20.500 2023\nbase hex  timestamps absolute\n"
            "internal events logged\nBegin Triggerblock Tue Nov 14 22:13:20.500 2023\n",
    ".csv": "timestamp,arbitration_id,extended,remote,error,dlc,data\n",
    ".trc": ";$FILEVERSION=2.1\n;$STARTTIME=45244.5\n;$COLUMNS=N,O,T,B,I,d,R,L,D\n",
}


@pytest.mark.parametrize("suffix", sorted(GARBAGE))
def test_text_garbage_lines(tmp_path: Path, suffix: str) -> None:
    good, bad = GARBAGE[suffix]
    head = HEADERS[suffix]
    hl = head.count("\n")
    text = head + good * 3 + bad + good + "§$%&/ random junk\n" + good
    path = _write(tmp_path / f"g{suffix}", text.encode("latin-1"))
    with pytest.raises(RecordingError, match=rf"g{suffix}, line {hl + 4}: cannot read this "
                                             rf"line \(.* format\): '{re.escape(bad[:20])}"):
        read_frames(path)
    table, report = read_frames(path, salvage=True)
    assert len(table) == 5 and report.frames == 5
    assert [g[0] for g in report.garbled] == [hl + 4, hl + 6]
    assert report.garbled[0][1] == bad.rstrip("\n") and "junk" in report.garbled[1][1]
    assert report.truncated_at is None


@pytest.mark.parametrize("suffix", sorted(GARBAGE))
def test_text_partial_last_line(tmp_path: Path, suffix: str) -> None:
    good, _ = GARBAGE[suffix]
    head = HEADERS[suffix]
    body = (head + good * 4).encode()
    cut = len(body) - len(good) + len(good) // 2 + 1
    path = _write(tmp_path / f"p{suffix}", body[:cut])
    with pytest.raises(RecordingError, match=rf"line {head.count(chr(10)) + 4}: the file ends "
                                             r"inside this line"):
        read_frames(path)
    table, report = read_frames(path, salvage=True)
    assert len(table) == 3 and report.truncated_at == len(body) - len(good)
    assert len(report.garbled) == 1


def test_candump_python_can_raises_on_partial_line(tmp_path: Path) -> None:
    """The reference: python-can's candump reader raises ValueError on a cut line."""
    path = write_log(tmp_path / "r.log", random_messages(50, seed=2, names=("can0",)))
    with open(path, "a") as f:
        f.write("(1800000000.000000) can0")  # cut before the frame
    with pytest.raises(ValueError):
        list(can.LogReader(str(path)))
    table, report = read_frames(path, salvage=True)
    assert len(table) == 50 and report.truncated_at == path.stat().st_size - 24


def test_report_to_dict(tmp_path: Path) -> None:
    good, bad = GARBAGE[".log"]
    path = _write(tmp_path / "d.log", (good + bad).encode())
    _t, report = read_frames(path, salvage=True)
    d = report.to_dict()
    assert d["garbled_count"] == 1 and d["frames"] == 1 and d["garbled"] == [[2, bad.strip()]]
