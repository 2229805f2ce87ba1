"""Benchmark: ptoid's MF4 bus-log ingest vs asammdf's own ``extract_bus_logging``.

Run ``python benchmarks/bench_mf4.py [--frames N]`` (default 1,000,000). The file is the
synthetic ``data/synthetic/backlash.blf``'s frames repeated end to end up to N frames, written
by asammdf as ASAM MDF 4.1 bus logging (one ``CAN_DataFrame`` group with every composed
channel, the ``full`` layout of ``tests/io_mf4/mf4_files.py``). Both sides turn the file into
the decoded signals of every message of ``data/dbc/ptoid_synthetic.dbc``:

* ptoid: :func:`pipelines.recordings.io.can.read_frames` (asammdf's record arrays, block by
  block) and :class:`pipelines.recordings.io.can.dbc.CanDecoder` (vectorised);
* baseline: ``MDF(path).extract_bus_logging({"CAN": [(dbc, 0)]})`` and ``get`` of every
  signal from the result (asammdf's reader and its numpy decoder).

The decoded values are checked equal (the test ``tests/io_mf4/test_mf4_bus.py`` asserts the
same on a smaller file). Times: best of repeats, wall clock, file in the page cache; the
figure is the ratio baseline / ptoid measured in the same run.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "io_mf4"))

from mf4_files import BLF, DBC, write_bus_mf4  # noqa: E402

from pipelines.recordings.io.can import read_frames  # noqa: E402
from pipelines.recordings.io.can.dbc import CanDecoder  # noqa: E402
from pipelines.recordings.io.frames import FrameTable  # noqa: E402


def best_s(fn: Callable[[], Any], repeats: int) -> tuple[float, Any]:
    best, out = np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def tiled(frames: int) -> FrameTable:
    """The BLF's frames repeated end to end (each copy 1 ms after the last)."""
    one, _ = read_frames(BLF)
    span = int(one.timestamp[-1] - one.timestamp[0]) + 1_000_000
    k = -(-frames // len(one))
    idx = np.tile(np.arange(len(one)), k)[:frames]
    rep = np.repeat(np.arange(k, dtype=np.int64), len(one))[:frames]
    t = one.select(idx)
    t.timestamp = t.timestamp + rep * span
    return t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=1_000_000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    import cantools
    from asammdf import MDF

    db = cantools.database.load_file(str(DBC))
    frames = tiled(args.frames)
    present = set(frames.arbitration_id.tolist())
    sigs = [(m.name, s.name) for m in db.messages if m.frame_id in present
            or (m.frame_id & 0x1FFFFFFF) in present for s in m.signals]
    bare = [s for _m, s in sigs]
    names = [f"{m}.{s}" for m, s in sigs if bare.count(s) == 1]
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "bus.mf4"
        write_bus_mf4(path, frames, "full")
        size = path.stat().st_size

        def ours() -> dict[str, np.ndarray]:
            table, _ = read_frames(path)
            series = CanDecoder([DBC]).decode(table, names)
            return {n: series[n].value for n in names}

        def theirs() -> dict[str, np.ndarray]:
            with MDF(path) as mdf:
                ext = mdf.extract_bus_logging({"CAN": [(DBC, 0)]})
                # (it leaves out a signal whose every value is invalid: J1939 "n/a")
                out = {}
                for n in names:
                    bare = n.split(".", 1)[1]
                    if bare in ext.channels_db:
                        v = ext.get(bare).samples
                        # a value table's text: the raw numbers are the values
                        out[n] = ext.get(bare, raw=True).samples if v.dtype.kind in "SUO" \
                            else v
                ext.close()
            return out

        t_ours, a = best_s(ours, args.repeats)
        t_theirs, b = best_s(theirs, args.repeats)
    for n in b:
        np.testing.assert_allclose(a[n], b[n], rtol=1e-12, atol=0, err_msg=n)
    print(f"MF4 bus log: {args.frames:,} frames ({size / 2**20:.1f} MiB), {len(names)} signals "
          f"decoded ({len(b)} compared: asammdf leaves out all-invalid ones)")
    print(f"  ptoid read_frames + CanDecoder : {t_ours:7.3f} s "
          f"({args.frames / t_ours / 1e6:.2f} M frames/s)")
    print(f"  asammdf extract_bus_logging    : {t_theirs:7.3f} s "
          f"({args.frames / t_theirs / 1e6:.2f} M frames/s)")
    print(f"  ratio (asammdf / ptoid)        : {t_theirs / t_ours:.1f}x; decoded values equal")


if __name__ == "__main__":
    main()
