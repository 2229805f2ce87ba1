"""The BLF reader's two paths give the same frames, reports and errors.

:func:`pipelines.recordings.io.can.blf.scan_runs` (vectorised, run by run, no numba) reads
an ordinary file; the compiled scanner takes over where it stops (damage, short runs). Every
file here is read three ways: the compiled scanner only, the default, and the vectorised path
for every run however short; frames, reports and error messages must be equal.
"""

from __future__ import annotations

import struct
import subprocess
import sys
import zlib
from pathlib import Path

import can
import numpy as np
import pytest
from conftest import random_messages, write_log

from pipelines.recordings.io.can import blf, read_frames
from pipelines.recordings.io.can.blf import FILE_HEADER, OBJ_BASE
from pipelines.recordings.io.frames import FrameTable, RecordingError

COLUMNS = ("timestamp", "channel", "arbitration_id", "is_extended", "is_fd", "is_remote",
           "is_error", "dlc", "data")
MODES = {"compiled": (False, blf.SHORT_RUNS), "default": (True, blf.SHORT_RUNS),
         "vectorised": (True, 1 << 40)}


def _read(path: Path, salvage: bool, mode: str, monkeypatch: pytest.MonkeyPatch
          ) -> tuple[str, FrameTable | None, dict[str, object] | None]:
    vec, short = MODES[mode]
    monkeypatch.setattr(blf, "VECTORISED", vec)
    monkeypatch.setattr(blf, "SHORT_RUNS", short)
    try:
        table, report = read_frames(path, salvage=salvage)
    except RecordingError as exc:
        return str(exc), None, None
    return "", table, report.to_dict()


def assert_same_three_ways(path: Path, monkeypatch: pytest.MonkeyPatch) -> int:
    """Read ``path`` (strict and salvage) each way; return the frames read with salvage."""
    frames = 0
    for salvage in (False, True):
        ref = _read(path, salvage, "compiled", monkeypatch)
        for mode in ("default", "vectorised"):
            got = _read(path, salvage, mode, monkeypatch)
            assert got[0] == ref[0], (mode, salvage)
            assert got[2] == ref[2], (mode, salvage)
            if ref[1] is None:
                assert got[1] is None
                continue
            assert got[1] is not None
            for c in COLUMNS:
                a, b = getattr(got[1], c), getattr(ref[1], c)
                assert a.dtype == b.dtype and np.array_equal(a, b), (mode, salvage, c)
            assert got[1].channels == ref[1].channels and got[1].absolute == ref[1].absolute
            if salvage:
                frames = len(ref[1])
    return frames


def _write(path: Path, raw: bytes) -> Path:
    path.write_bytes(raw)
    return path


def _blf_with_objects(tmp_path: Path, objects: bytes, name: str, *,
                      compress: bool = False) -> Path:
    """A BLF file of one container holding ``objects``."""
    payload = zlib.compress(objects) if compress else objects
    body = struct.pack("<H6xL4x", 2 if compress else 0, len(objects)) + payload
    size = OBJ_BASE.size + len(body)
    cont = OBJ_BASE.pack(b"LOBJ", 16, 1, size, 10) + body + b"\0" * (size % 4)
    head = FILE_HEADER.pack(b"LOGG", 144, 5, 0, 0, 0, 2, 6, 8, 1, 144 + len(cont), 0, 3, 0,
                            *([0] * 16))
    return _write(tmp_path / name, head + b"\0" * (144 - FILE_HEADER.size) + cont)


def _obj(otype: int, body: bytes, ts: int, *, hver: int = 1, oflags: int = 2,
         pad: int = 0) -> bytes:
    """One object: base header, v1/v2 object header, ``body``, ``pad`` zero bytes after."""
    head = (struct.pack("<LHHQ", oflags, 0, 0, ts) if hver == 1
            else struct.pack("<LHHQQ", oflags, 0, 0, ts, 0))
    hsize = 16 + len(head)
    size = hsize + len(body)
    return OBJ_BASE.pack(b"LOBJ", hsize, hver, size, otype) + head + body + b"\0" * pad


def _can(can_id: int, payload: bytes, *, chan: int = 1, flags: int = 0, otype: int = 1,
         extra: bytes = b"") -> bytes:
    return struct.pack("<HBBL8s", chan, flags, len(payload), can_id, payload) + extra


def _err(can_id: int, payload: bytes, chan: int = 2) -> bytes:
    return (struct.pack("<HHLBBBBL", chan, 0, 0, 0, 0, len(payload), 0, can_id)
            + payload.ljust(8, b"\0"))


def _fd(can_id: int, payload: bytes, *, dlc_code: int, fdf: int = 1, chan: int = 1) -> bytes:
    return (struct.pack("<HBBLLBBBB", chan, 0, dlc_code, can_id, 0, 0, fdf, len(payload), 0)
            + struct.pack("<L", 0) + payload.ljust(64, b"\0"))


def _fd64(can_id: int, payload: bytes, *, dlc_code: int, f64: int = 0x1000, chan: int = 1,
          ext_off: int = 0) -> bytes:
    head = struct.pack("<BBBBLLL", chan, dlc_code, len(payload), 0, can_id, 0, f64)
    head = head + b"\0" * (35 - len(head)) + bytes([ext_off]) + b"\0" * 4
    return head + payload


def _mixed_objects(rng: np.random.Generator, n: int) -> bytes:
    """Every frame type, both header versions, 10 us and ns times, padding, unknown types."""
    out = []
    t = 1000
    for _ in range(n):
        t += int(rng.integers(1, 500))
        k = int(rng.integers(0, 9))
        cid = int(rng.integers(0, 1 << 11)) | (0x80000000 if rng.random() < 0.5 else 0)
        pay = bytes(rng.integers(0, 256, int(rng.integers(0, 9)), np.uint8))
        hver = 1 if rng.random() < 0.7 else 2
        oflags = 1 if rng.random() < 0.5 else 2
        pad = int(rng.integers(0, 4)) if rng.random() < 0.2 else 0
        if k <= 2:
            body = _can(cid, pay, flags=0x80 if rng.random() < 0.1 else 0)
            otype = 1
        elif k == 3:
            body = _can(cid, pay, extra=b"\0" * 8)
            otype = 86
        elif k == 4:
            body = _err(cid, pay)
            otype = 73
        elif k == 5:
            code = int(rng.integers(0, 16))
            body = _fd(cid, bytes(rng.integers(0, 256, int(rng.integers(0, 65)), np.uint8)),
                       dlc_code=code, fdf=int(rng.integers(0, 8)))
            otype = 100
        elif k == 6:
            code = int(rng.integers(0, 16))
            body = _fd64(cid, bytes(rng.integers(0, 256, int(rng.integers(0, 65)), np.uint8)),
                         dlc_code=code, f64=int(rng.choice([0, 0x10, 0x1000, 0x1010])))
            otype = 101
        elif k == 7:
            body = b"text" * int(rng.integers(1, 5))
            otype = 65  # APP_TEXT: skipped
        else:
            body = _can(cid, pay)
            otype = 1
            hver = 3  # unknown header version: skipped
        out.append(_obj(otype, body, t, hver=hver, oflags=oflags, pad=pad))
    return b"".join(out)


# --------------------------------------------------------------------------- python-can files


@pytest.mark.parametrize("kind", ["classic", "mixed", "fd", "errors", "small-containers"])
def test_python_can_files(tmp_path: Path, kind: str, monkeypatch: pytest.MonkeyPatch) -> None:
    if kind == "classic":
        msgs = random_messages(20000, seed=1, fd=False, remote=False, error=False)
    elif kind == "mixed":
        msgs = random_messages(6000, seed=2)
    elif kind == "fd":
        msgs = [m for m in random_messages(6000, seed=3, error=False, remote=False) if m.is_fd]
    else:
        msgs = random_messages(6000, seed=4, fd=False)
    path = tmp_path / f"{kind}.blf"
    if kind == "small-containers":
        w = can.BLFWriter(str(path), compression_level=6, max_container_size=1000)
        for m in msgs:
            w.on_message_received(m)
        w.stop()
    else:
        write_log(path, msgs)
    assert assert_same_three_ways(path, monkeypatch) == len(msgs)


def test_chunks_across_scan_blocks(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Small scan blocks: objects straddle the blocks, runs start at the kept tail."""
    path = write_log(tmp_path / "r.blf", random_messages(8000, seed=6, fd=False, error=False))
    monkeypatch.setattr(blf, "SCAN_BYTES", 5000)
    assert assert_same_three_ways(path, monkeypatch) == 8000


# --------------------------------------------------------------------------- crafted streams


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_object_kind(tmp_path: Path, seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(seed)
    path = _blf_with_objects(tmp_path, _mixed_objects(rng, 3000), "mix.blf",
                             compress=bool(seed % 2))
    assert assert_same_three_ways(path, monkeypatch) > 1000


def test_long_runs_of_each_kind(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Runs of hundreds of objects of one kind, then another (the vectorised case)."""
    rng = np.random.default_rng(7)
    parts = []
    t = 0
    for k in range(12):
        for _ in range(300):
            t += 100
            cid = int(rng.integers(0, 1 << 29)) | 0x80000000
            pay = bytes(rng.integers(0, 256, 8, np.uint8))
            if k % 4 == 0:
                parts.append(_obj(1, _can(cid, pay), t))
            elif k % 4 == 1:
                parts.append(_obj(86, _can(cid, pay, extra=b"\0" * 8), t, hver=2, oflags=1))
            elif k % 4 == 2:
                parts.append(_obj(100, _fd(cid, pay * 8, dlc_code=15), t))
            else:
                parts.append(_obj(101, _fd64(cid, pay * 3, dlc_code=12), t))
    path = _blf_with_objects(tmp_path, b"".join(parts), "runs.blf", compress=True)
    assert assert_same_three_ways(path, monkeypatch) == 3600


def test_fd64_payload_past_its_object(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """An FD-64 object whose valid-bytes count runs past its end: the compiled scanner's way."""
    objs = b"".join(_obj(101, _fd64(0x123, b"\x05" * 8, dlc_code=8), 10 * (i + 1))
                    for i in range(50))
    bad = bytearray(objs)
    bad[32 + 2] = 60  # valid bytes of the first object: 60 of the 8 it holds,
    bad[32 + 35] = 200  # and an extension offset that does not stop them
    path = _blf_with_objects(tmp_path, bytes(bad), "fd64.blf")
    assert assert_same_three_ways(path, monkeypatch) == 50


@pytest.mark.parametrize("what", ["zero-size", "huge-size", "garbage", "small-for-type",
                                  "cut", "bad-hsize", "lobj-in-payload"])
def test_damaged_streams(tmp_path: Path, what: str, monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(11)
    objs = [_obj(1, _can(0x100 + i, bytes(rng.integers(0, 256, 8, np.uint8))), 100 * i)
            for i in range(400)]
    k = 250
    if what == "zero-size":
        objs[k] = objs[k][:8] + struct.pack("<L", 0) + objs[k][12:]
    elif what == "huge-size":
        objs[k] = objs[k][:8] + struct.pack("<L", 1 << 30) + objs[k][12:]
    elif what == "garbage":
        objs[k] = b"\x99" * 48
    elif what == "small-for-type":
        objs[k] = OBJ_BASE.pack(b"LOBJ", 32, 1, 40, 1) + objs[k][16:40]
    elif what == "bad-hsize":
        objs[k] = objs[k][:4] + struct.pack("<H", 200) + objs[k][6:]
    elif what == "lobj-in-payload":
        objs[k] = objs[k][:40] + b"LOBJ\x20\x00\x01\x00"
    raw = b"".join(objs)
    if what == "cut":
        raw = raw[:len(raw) - 20]
    path = _blf_with_objects(tmp_path, raw, f"{what}.blf", compress=True)
    assert assert_same_three_ways(path, monkeypatch) >= k - 1


def test_ordinary_file_reads_without_numba(tmp_path: Path) -> None:
    path = write_log(tmp_path / "r.blf", random_messages(3000, seed=8, fd=False, remote=False,
                                                          error=False))
    code = ("import sys\n"
            "from pipelines.recordings.io.can import read_frames\n"
            f"t, r = read_frames({str(path)!r})\n"
            "assert len(t) == 3000, len(t)\n"
            "print('numba' in sys.modules)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "False"


def test_inflate_is_zlib(monkeypatch: pytest.MonkeyPatch) -> None:
    """ISA-L (when installed) returns zlib's bytes, or zlib raises its own error."""
    rng = np.random.default_rng(3)
    data = bytes(rng.integers(0, 256, 20000, np.uint8)) + bytes(range(256)) * 200
    packed = zlib.compress(data, 6)
    cases = [packed, packed + b"trailing", packed[: len(packed) // 2], b"", b"\x78\x9c"]
    for _ in range(200):
        bad = bytearray(packed)
        bad[int(rng.integers(0, len(bad)))] ^= 1 << int(rng.integers(0, 8))
        cases.append(bytes(bad))
    for isal in (blf._isal, None):
        monkeypatch.setattr(blf, "_isal", isal)
        for payload in cases:
            try:
                want: object = zlib.decompress(payload)
            except zlib.error as exc:
                want = str(exc)
            try:
                got: object = blf.inflate(payload, len(data))
            except zlib.error as exc:
                got = str(exc)
            assert got == want


def test_same_frames_without_isal(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = write_log(tmp_path / "r.blf", random_messages(5000, seed=9))
    a, ra = read_frames(path)
    monkeypatch.setattr(blf, "_isal", None)
    b, rb = read_frames(path)
    assert ra.to_dict() == rb.to_dict()
    for c in COLUMNS:
        assert np.array_equal(getattr(a, c), getattr(b, c)), c


def test_classic_frames_with_a_dlc_above_8(tmp_path: Path, monkeypatch: pytest.MonkeyPatch
                                           ) -> None:
    """A classic frame whose DLC byte says 12 (vendor tools write codes 9-15) carries 8 data
    bytes (ISO 11898-1): every path gives dlc 8, its 8 bytes, and an 8-column table."""
    objs = []
    for i in range(600):
        body = bytearray(_can(0x100 + i % 7, bytes([i % 256] * 8)))
        if i == 300:
            body[3] = 12
        objs.append(_obj(1, bytes(body), 100 * (i + 1)))
    path = _blf_with_objects(tmp_path, b"".join(objs), "dlc12.blf", compress=True)
    assert assert_same_three_ways(path, monkeypatch) == 600
    table, _ = read_frames(path)
    assert table.data.shape == (600, 8) and int(table.dlc.max()) == 8
    assert int(table.dlc[300]) == 8 and table.data[300].tolist() == [300 % 256] * 8


def test_asc_classic_lines_with_a_dlc_above_8_agree_with_python_can(tmp_path: Path) -> None:
    """Issue 12: ``d C`` and a vendor's ``d 40`` with 64 bytes on a classic line, and ids
    with a trailing x, read as python-can reads them (ids, flags, payload bytes), with the
    classic DLC rule: 8 data bytes."""
    import can

    row = " ".join(f"{i:02X}" for i in range(64))
    lines = ["date Mon Jun 1 08:00:00.000 am 2026", "base hex  timestamps absolute",
             "internal events logged", "Begin Triggerblock Mon Jun 1 08:00:00.000 am 2026",
             "   0.000000 1  123x            Rx   d 8 00 01 02 03 04 05 06 07",
             "   0.001000 1  18FEF100x       Rx   d 8 10 11 12 13 14 15 16 17",
             "   0.002000 1  101             Rx   d C 30 31 32 33 34 35 36 37",
             f"   0.003000 1  123x  Rx   d 40 {row}", "End TriggerBlock"]
    p = tmp_path / "vendor.asc"
    p.write_text("\n".join(lines) + "\n")
    table, _ = read_frames(p)
    ref = list(can.ASCReader(str(p)))
    assert len(table) == len(ref) == 4
    for i, m in enumerate(ref):
        assert int(table.arbitration_id[i]) == m.arbitration_id
        assert bool(table.is_extended[i]) == m.is_extended_id and not table.is_fd[i]
        n = int(table.dlc[i])
        assert n == len(m.data) == 8
        assert bytes(table.data[i][:n]) == bytes(m.data)
