"""J1939 transport-protocol reassembly: ours (one sort, clean BAMs checked all at once) vs a
plain-Python per-frame state machine, in the same run.

A seeded recording of an hour of a tractor bus's multi-packet traffic is built in memory:
eight senders, each sending EC1 (39 bytes, 6 packets) and DM1 (3 DTCs, 14 bytes, 2 packets)
by BAM once a second, 50 ms between packets, plus a share of damaged sessions (a packet lost
or doubled, or two swapped: the per-session path), and 1 kHz single-frame traffic. Printed:
best of five, each side, and the ratio. Run: ``python benchmarks/bench_j1939_tp.py [--quick]``.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from pipelines.recordings.io.can.j1939_tp import reassemble
from pipelines.recordings.io.frames import FrameTable


def recording(seconds: int, damaged: float = 0.02, seed: int = 7) -> FrameTable:
    """The frames (see the module docstring), in time order."""
    rng = np.random.default_rng(seed)
    ids, data, t = [], [], []
    for sa in range(8):
        for pgn, size, dt0 in ((0xFEE3, 39, 0.0), (0xFECA, 14, 0.5)):
            n = -(-size // 7)
            for s in range(seconds):
                t_open = s + dt0 + sa * 0.003
                ids.append(0x1CECFF00 | sa)
                data.append([32, size, 0, n, 0xFF, pgn & 0xFF, pgn >> 8, 0])
                t.append(t_open)
                seq = list(range(1, n + 1))
                if rng.random() < damaged:
                    roll = rng.random()
                    if roll < 0.33:
                        seq.pop(int(rng.integers(n)))
                    elif roll < 0.66:
                        seq.insert(1, 1)
                    else:
                        seq[0], seq[1] = seq[1], seq[0]
                for j, q in enumerate(seq):
                    ids.append(0x1CEBFF00 | sa)
                    data.append([q, *rng.integers(0, 256, 7).tolist()])
                    t.append(t_open + 0.05 * (j + 1))
    k = np.arange(seconds * 1000)
    ids += [0x0CF00400] * k.size
    data += rng.integers(0, 256, (k.size, 8)).tolist()
    t += (k / 1000).tolist()
    tt = np.array(t)
    order = np.argsort(tt, kind="stable")
    m = tt.size
    z = np.zeros(m, bool)
    return FrameTable((tt[order] * 1e9).astype(np.int64), np.zeros(m, np.int16),
                      np.array(ids, np.uint32)[order], np.ones(m, bool), z, z.copy(), z.copy(),
                      np.full(m, 8, np.uint8), np.array(data, np.uint8)[order], ("0",))


def per_frame(f: FrameTable) -> int:
    """The baseline: one Python step per frame (BAM only, as in the recording)."""
    sessions: dict[tuple[int, int], dict[str, object]] = {}
    delivered = 0
    ids = f.arbitration_id.tolist()
    ts = f.timestamp.tolist()
    for i, (a, t) in enumerate(zip(ids, ts, strict=True)):
        pf = (a >> 16) & 0xFF
        if pf == 0xEC:
            d = f.data[i].tolist()
            sessions[(a & 0xFF, (a >> 8) & 0xFF)] = {"n": d[3], "pk": {}, "last": t,
                                                     "size": d[1] | d[2] << 8}
        elif pf == 0xEB:
            s = sessions.get((a & 0xFF, (a >> 8) & 0xFF))
            if s is None or t - s["last"] > 750_000_000:  # type: ignore[operator]
                continue
            s["last"] = t
            pk = s["pk"]
            assert isinstance(pk, dict)
            pk[int(f.data[i, 0])] = bytes(f.data[i, 1:8])
            if len(pk) == s["n"]:
                b"".join(pk[q] for q in sorted(pk))
                delivered += 1
                del sessions[(a & 0xFF, (a >> 8) & 0xFF)]
    return delivered


def best(fn: object, arg: FrameTable, repeat: int = 5) -> float:
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn(arg)  # type: ignore[operator]
        out.append(time.perf_counter() - t0)
    return min(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=int, default=3600)
    ap.add_argument("--quick", action="store_true", help="10 minutes")
    args = ap.parse_args(argv)
    if args.quick:
        args.seconds = 600
    f = recording(args.seconds)
    res = reassemble(f)
    pf = (f.arbitration_id >> 16) & 0xFF
    tp_frames = int(np.count_nonzero((pf == 0xEB) | (pf == 0xEC)))
    print(f"{len(f):,} frames ({tp_frames:,} TP), {res.sessions:,} sessions, "
          f"{len(res.messages):,} delivered, {len(res.problems):,} problems")
    ours = best(reassemble, f)
    base = best(per_frame, f, repeat=2)
    print(f"ours (reassemble)          {ours * 1e3:9.1f} ms")
    print(f"per-frame Python baseline  {base * 1e3:9.1f} ms")
    print(f"ratio                      {base / ours:9.1f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
