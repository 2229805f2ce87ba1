"""CAN log ingest: our readers + vectorised DBC decoder vs python-can + cantools per frame.

Generates (seeded, cached under ``/tmp/ptoid_bench_can``) a 1,000,000-frame recording of a
p.t.o. rig: shaft torque and shaft speeds at 1 kHz, EEC1 (0x0CF00400) and ISOBUS rear p.t.o.
(0x0CFE4380) at 100 Hz, plus other traffic (unknown ids at 10-100 Hz), on two channels,
written by python-can's own BLF, ASC and candump writers. Then, per format, in one run:

* baseline: ``can.LogReader`` + ``cantools.Database.decode_message`` per frame (known ids);
* ours: :func:`pipelines.recordings.io.can.read_frames` +
  :class:`pipelines.recordings.io.can.dbc.CanDecoder` (and the reading alone).

Finally the peak resident memory of reading a 10,000,000-frame BLF chunk by chunk (a
subprocess, watched with psutil). Run: ``python benchmarks/bench_can.py [--quick]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
import zlib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DBC = ROOT / "data" / "dbc" / "ptoid_synthetic.dbc"
CACHE = Path(os.environ.get("PTOID_BENCH_CACHE", Path(tempfile.gettempdir()) / "ptoid_bench_can"))
T0 = 1_700_000_000.0


def traffic(n: int, seed: int = 2024) -> dict[str, np.ndarray]:
    """``n`` frames of the rig mix, in time order (timestamps s, ids, data, channel)."""
    rng = np.random.default_rng(seed)
    # (id, extended, period s, channel)
    sources = [(0x100, False, 1e-3, 0), (0x101, False, 1e-3, 0),
               (0x0CF00400, True, 1e-2, 1), (0x0CFE4380, True, 1e-2, 1),
               (0x180, False, 1e-1, 0)]
    sources += [(0x18FF0000 + 0x100 * k + 0x21, True, 1e-2 * (1 + k % 5), 1) for k in range(12)]
    rate = sum(1 / p for _i, _e, p, _c in sources)
    duration = n / rate * 1.01
    ts, ids, ext, ch = [], [], [], []
    for cid, e, period, c in sources:
        t = np.arange(0.0, duration, period) + rng.uniform(0, period)
        t += rng.normal(0, 20e-6, t.size)  # bus timing jitter
        ts.append(t)
        ids.append(np.full(t.size, cid, np.uint32))
        ext.append(np.full(t.size, e))
        ch.append(np.full(t.size, c, np.int16))
    t = np.concatenate(ts)
    order = np.argsort(t, kind="stable")[:n]
    out: dict[str, np.ndarray] = {
        "timestamp": np.round(T0 + t[order], 6), "id": np.concatenate(ids)[order],
        "ext": np.concatenate(ext)[order], "channel": np.concatenate(ch)[order]}
    data = rng.integers(0, 256, (n, 8), dtype=np.uint8)
    mux = np.asarray(out["id"] == 0x180)  # RigStatus pages 0..2 (multiplexed)
    data[mux, 0] = rng.integers(0, 3, int(mux.sum()))
    out["data"] = data
    return out


def write_python_can(path: Path, fr: dict[str, np.ndarray]) -> None:
    import can

    writer = can.Logger(str(path))
    for t, cid, e, c, d in zip(fr["timestamp"].tolist(), fr["id"].tolist(), fr["ext"].tolist(),
                               fr["channel"].tolist(), fr["data"], strict=True):
        writer.on_message_received(can.Message(timestamp=t, arbitration_id=cid,
                                               is_extended_id=e, channel=c, data=d.tobytes()))
    writer.stop()


def write_blf_fast(path: Path, n: int, seed: int = 1) -> None:
    """A large BLF of CAN_MESSAGE objects, built with NumPy (python-can's layout)."""
    import struct

    from pipelines.recordings.io.can.blf import FILE_HEADER, OBJ_BASE

    rec = np.dtype([("sig", "S4"), ("hsize", "<u2"), ("hver", "<u2"), ("osize", "<u4"),
                    ("otype", "<u4"), ("flags", "<u4"), ("client", "<u2"), ("over", "<u2"),
                    ("ts", "<u8"), ("chan", "<u2"), ("mflags", "u1"), ("dlc", "u1"),
                    ("id", "<u4"), ("data", "u1", (8,))])
    assert rec.itemsize == 48
    rng = np.random.default_rng(seed)
    with open(path, "wb") as f:
        f.write(b"\0" * 144)
        per = 2730  # ~128 KiB of objects per container
        step = 500_000
        for a in range(0, n, step):
            m = min(step, n - a)
            r = np.zeros(m, rec)
            r["sig"] = b"LOBJ"
            r["hsize"] = 32
            r["hver"] = 1
            r["osize"] = 48
            r["otype"] = 1
            r["flags"] = 2
            r["ts"] = (np.arange(a, a + m, dtype=np.uint64) * 333_333)
            r["chan"] = 1 + (np.arange(m) % 2)
            r["dlc"] = 8
            r["id"] = np.where(np.arange(m) % 3 == 0, 0x100, 0x8CF00400)
            r["data"] = rng.integers(0, 256, (m, 8), dtype=np.uint8)
            raw = r.tobytes()
            for k in range(0, len(raw), per * 48):
                comp = zlib.compress(raw[k:k + per * 48], 1)
                size = 32 + len(comp)
                f.write(OBJ_BASE.pack(b"LOBJ", 16, 1, size, 10))
                f.write(struct.pack("<H6xL4x", 2, len(raw[k:k + per * 48])))
                f.write(comp + b"\0" * (size % 4))
        end = f.tell()
        f.seek(0)
        f.write(FILE_HEADER.pack(b"LOGG", 144, 5, 0, 0, 0, 2, 6, 8, 1, end, 0, n, 0,
                                 2023, 11, 2, 14, 22, 13, 20, 0, *([0] * 8)))


def baseline(path: Path, db: object) -> tuple[float, int, int]:
    import can

    known = {m.frame_id for m in db.messages}  # type: ignore[attr-defined]
    decode = db.decode_message  # type: ignore[attr-defined]
    t = time.perf_counter()
    n = decoded = 0
    for msg in can.LogReader(str(path)):
        n += 1
        if msg.arbitration_id in known:
            decode(msg.arbitration_id, msg.data)
            decoded += 1
    return time.perf_counter() - t, n, decoded


def ours(path: Path, decoder: object | None) -> tuple[float, float, int, int]:
    from pipelines.recordings.io.can import read_frames

    best_read = best_all = np.inf
    n = samples = 0
    for _ in range(3):
        t = time.perf_counter()
        table, _report = read_frames(path)
        t_read = time.perf_counter() - t
        if decoder is not None:
            sig = decoder.decode(table)  # type: ignore[attr-defined]
            samples = sum(len(s) for s in sig.values())
        best_all = min(best_all, time.perf_counter() - t)
        best_read = min(best_read, t_read)
        n = len(table)
    return best_read, best_all, n, samples


RSS_CHILD = r"""
import resource, sys, time
from pipelines.recordings.io.can import iter_frames
t = time.perf_counter()
n = 0
for chunk in iter_frames(sys.argv[1], chunk_frames=1_000_000):
    n += len(chunk)
dt = time.perf_counter() - t
print(n, dt, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)
"""


def peak_rss(path: Path) -> tuple[int, float, int, int]:
    """(frames, seconds, peak RSS by psutil polling, ru_maxrss) of a chunked read."""
    import psutil

    proc = subprocess.Popen([sys.executable, "-c", RSS_CHILD, str(path)],
                            stdout=subprocess.PIPE, text=True)
    ps = psutil.Process(proc.pid)
    peak = 0
    while proc.poll() is None:
        try:
            peak = max(peak, ps.memory_info().rss)
        except psutil.Error:
            break
        time.sleep(0.01)
    out, _ = proc.communicate()
    n, dt, maxrss = out.split()
    return int(n), float(dt), peak, int(maxrss)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=1_000_000)
    ap.add_argument("--big", type=int, default=10_000_000, help="frames of the RSS test BLF")
    ap.add_argument("--quick", action="store_true", help="100k frames, 2M-frame RSS test")
    args = ap.parse_args(argv)
    if args.quick:
        args.frames, args.big = 100_000, 2_000_000
    import cantools

    CACHE.mkdir(parents=True, exist_ok=True)
    db = cantools.database.load_file(str(DBC))
    try:
        from pipelines.recordings.io.can.dbc import CanDecoder

        decoder: object | None = CanDecoder(str(DBC))
    except ImportError:
        decoder = None
        print("pipelines.recordings.io.can.dbc.CanDecoder not available: timing our reading alone")
    fr = None
    # warm the compiled readers (numba cache) on a small file
    small = CACHE / "warm.log"
    if not small.exists():
        write_python_can(small, traffic(1000))
    from pipelines.recordings.io.can import read_frames

    for suffix in (".blf", ".asc", ".log"):
        p = CACHE / f"warm{suffix}"
        if not p.exists():
            write_python_can(p, traffic(1000))
        read_frames(p)
    print(f"CAN ingest benchmark: {args.frames:,} frames (cache {CACHE})")
    print(f"{'format':8} {'python-can+cantools':>20} {'ours read':>10} {'ours read+decode':>17}"
          f" {'ratio':>7}")
    ratios = []
    for suffix in (".blf", ".asc", ".log"):
        path = CACHE / f"rig_{args.frames}{suffix}"
        if not path.exists():
            fr = fr if fr is not None else traffic(args.frames)
            t = time.perf_counter()
            write_python_can(path, fr)
            print(f"  (wrote {path.name} in {time.perf_counter() - t:.1f} s)")
        tb, nb, _dec = baseline(path, db)
        tr, ta, n, _samples = ours(path, decoder)
        assert n == nb, (n, nb)
        ratio = tb / ta
        ratios.append(ratio)
        print(f"{suffix:8} {nb / tb / 1e6:14.3f} M/s {n / tr / 1e6:6.2f} M/s "
              f"{n / ta / 1e6:11.2f} M/s {ratio:6.1f}x")
    big = CACHE / f"big_{args.big}.blf"
    if not big.exists():
        t = time.perf_counter()
        write_blf_fast(big, args.big)
        print(f"  (wrote {big.name} in {time.perf_counter() - t:.1f} s)")
    n, dt, peak, maxrss = peak_rss(big)
    print(f"{n:,}-frame BLF read in 1M-frame chunks: {n / dt / 1e6:.2f} M frames/s, peak RSS "
          f"{peak / 2**20:.0f} MiB (psutil), ru_maxrss {maxrss / 2**20:.0f} MiB "
          f"(target < 1024 MiB)")
    ok = all(r >= 10 for r in ratios) and maxrss < 2**30
    print("targets met" if ok else "TARGETS NOT MET (>= 10x per format, < 1 GB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
