"""Bounded memory on hostile CAN files (issue 13 item 2): a BLF container that inflates far
beyond what it declares, and text logs with a line that never ends; each read in a fresh
process whose peak RSS is measured."""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
import zlib
from pathlib import Path

from pipelines.recordings.io.can.blf import FILE_HEADER, OBJ_BASE

REPO = Path(__file__).resolve().parents[2]
#: what the reading may add to the interpreter's own footprint
BUDGET_MB = 300

PROBE = r'''
import json, sys
from pipelines.recordings.io.can.registry import read_frames
from pipelines.recordings.io.frames import RecordingError
def hwm():  # KiB: this process's own high water mark (ru_maxrss starts at the parent's)
    return int(next(x for x in open('/proc/self/status') if x.startswith('VmHWM')).split()[1])
base = hwm()
try:
    frames, rep = read_frames(sys.argv[1], salvage=sys.argv[2] == "1")
    out = {"frames": len(frames), "damage": rep.damage, "garbled": len(rep.garbled)}
except RecordingError as exc:
    out = {"error": str(exc)}
out["peak_mb"] = (hwm() - base) / 1024
print(json.dumps(out))
'''


def _read(path: Path, salvage: bool = False) -> dict:  # type: ignore[type-arg]
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    r = subprocess.run([sys.executable, "-c", PROBE, str(path), "1" if salvage else "0"],
                       capture_output=True, text=True, cwd=REPO, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def _zeros_stream(n: int) -> bytes:
    c = zlib.compressobj(9)
    block = b"\0" * (1 << 20)
    parts = [c.compress(block) for _ in range(n >> 20)]
    return b"".join(parts) + c.flush()


def test_a_blf_container_bomb_is_refused_within_the_budget(tmp_path: Path) -> None:
    payload = _zeros_stream(512 << 20)  # 512 MiB of zeros, declared as 128 KiB
    body = struct.pack("<H6xL4x", 2, 131072) + payload
    size = OBJ_BASE.size + len(body)
    cont = OBJ_BASE.pack(b"LOBJ", 16, 1, size, 10) + body + b"\0" * (size % 4)
    head = FILE_HEADER.pack(b"LOGG", 144, 5, 0, 0, 0, 2, 6, 8, 1, 144 + len(cont), 0, 1, 0,
                            *([0] * 16))
    p = tmp_path / "bomb.blf"
    p.write_bytes(head + b"\0" * (144 - FILE_HEADER.size) + cont)
    got = _read(p)
    assert "decompression bomb" in got["error"] and "bomb.blf" in got["error"]
    assert got["peak_mb"] < BUDGET_MB, got
    got = _read(p, salvage=True)
    assert got["frames"] == 0 and "decompression bomb" in got["damage"]
    assert got["peak_mb"] < BUDGET_MB, got


def test_a_line_without_end_is_refused_within_the_budget(tmp_path: Path) -> None:
    good = "(1700000000.000000) can0 123#0011223344556677\n"
    p = tmp_path / "long.log"
    with open(p, "w") as fh:
        fh.write(good * 3)
        fh.write("0" * (200 << 20))  # 200 MB and no line end (was 2 min 51 s, quadratic)
        fh.write("\n" + good * 2)
    got = _read(p)
    assert "line 4" in got["error"] and "without a line end" in got["error"]
    assert got["peak_mb"] < BUDGET_MB, got
    got = _read(p, salvage=True)
    assert got["frames"] == 5 and got["garbled"] == 1
    assert got["peak_mb"] < BUDGET_MB, got


def test_an_impossible_blf_header_size_is_a_header_error(tmp_path: Path) -> None:
    """Issue 13 item 9: a header size of 0xFFFFFFFF gave "0 sample(s)"."""
    from pipelines.recordings.io.can.registry import read_frames
    from pipelines.recordings.io.frames import RecordingError

    src = REPO / "data" / "synthetic" / "backlash.blf"
    raw = bytearray(src.read_bytes())
    struct.pack_into("<L", raw, 4, 0xFFFFFFFF)
    p = tmp_path / "hdr.blf"
    p.write_bytes(bytes(raw))
    import pytest

    with pytest.raises(RecordingError, match="damaged BLF file header: it says the header "
                                             "is 4294967295 bytes long"):
        read_frames(p)
    assert len(read_frames(src)[0]) > 1000  # the intact file reads
