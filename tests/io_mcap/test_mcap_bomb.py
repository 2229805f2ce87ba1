"""An MCAP chunk that declares gigabytes (issue 13 item 2): refused before anything is
allocated, with a message naming the chunk; salvage reads the rest within the budget."""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "data" / "synthetic"

PROBE = r'''
import json, sys
from pipelines.recordings.io.mcap.reader import read_mcap
from pipelines.recordings.io.frames import RecordingError
def hwm():  # KiB: this process's own high water mark (ru_maxrss starts at the parent's)
    return int(next(x for x in open('/proc/self/status') if x.startswith('VmHWM')).split()[1])
base = hwm()
try:
    sig, rep = read_mcap(sys.argv[1], ["/rig/torque.value"], salvage=sys.argv[2] == "1")
    out = {"samples": len(sig["/rig/torque.value"].value), "damage": str(rep.damage)}
except RecordingError as exc:
    out = {"error": str(exc)}
out["peak_mb"] = (hwm() - base) / 1024
print(json.dumps(out))
'''


def _read(path: Path, salvage: bool) -> dict:  # type: ignore[type-arg]
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    r = subprocess.run([sys.executable, "-c", PROBE, str(path), "1" if salvage else "0"],
                       capture_output=True, text=True, cwd=REPO, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_a_chunk_declaring_gigabytes_is_refused(tmp_path: Path) -> None:
    raw = bytearray((DATA / "linear.mcap").read_bytes())
    pos, chunks = 8, []
    while pos + 9 <= len(raw):
        op, ln = raw[pos], struct.unpack_from("<Q", raw, pos + 1)[0]
        if op == 0x06:
            chunks.append(pos)
        if op == 0x0F:  # footer
            break
        pos += 9 + ln
    assert chunks
    at = chunks[len(chunks) // 2]
    struct.pack_into("<Q", raw, at + 9 + 16, 3_500_000_000)  # its uncompressed size
    p = tmp_path / "bomb.mcap"
    p.write_bytes(bytes(raw))
    got = _read(p, salvage=False)
    assert f"chunk at byte {at}" in got["error"]
    assert "declares 3500000000 uncompressed bytes" in got["error"]
    assert got["peak_mb"] < 300, got
    got = _read(p, salvage=True)
    assert got["samples"] > 1000 and got["peak_mb"] < 300, got
