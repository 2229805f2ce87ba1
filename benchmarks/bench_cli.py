"""Benchmark: the ``ptoid`` command from process start (issue 10 item 5).

Every figure is a separate process timed from its start to its exit, on this machine, in
one run (the median of ``--repeat`` runs; the machine's speed varies by ±30 % from minute
to minute):

* ``ptoid --help`` (target < 0.3 s);
* ``ptoid modal --preset table1-540 --json`` (target < 1.5 s);
* ``ptoid ingest run.blf --signals run.blf.signals.toml --out table.parquet`` on the
  1.36 M-frame BLF of ``ptoid simulate data/synthetic/configs/backlash.toml --duration
  600`` (python-can's BLF writer; torque, load torque, both speeds at 1 kHz, EEC1 and the
  ISOBUS p.t.o. speed at 100 Hz), against the usual stack doing the same job in a script
  of its own (the baseline below): python-can's ``BLFReader``, cantools'
  ``decode_message`` per frame of the mapped messages, rpm → rad/s, ``np.interp`` onto the
  same 1 kHz grid, the same Parquet file. Target: ≥ 10× the baseline. The DBC's decoding
  plans are cached after the first run (``~/.cache/ptoid/dbc``, see
  :mod:`pipelines.recordings.io.can.dbc`), as numba caches its machine code: the figure is
  that of the runs after the first; one more row gives the first run on a machine (an
  empty ``PTOID_CACHE_DIR``, so cantools parses the DBC).

Usage::

    python benchmarks/bench_cli.py [--repeat 5] [--keep DIR]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "data" / "synthetic" / "configs" / "backlash.toml"
DBC = ROOT / "data" / "dbc" / "ptoid_synthetic.dbc"
PTOID = str(Path(sys.executable).parent / "ptoid")

#: the usual stack: what a test engineer's script does with python-can and cantools
BASELINE = r'''
import math, sys
import can, cantools, numpy as np, pandas as pd
rec, dbc, out = sys.argv[1:4]
db = cantools.database.load_file(dbc)
want = {"PtoTorque": {"ShaftTorque": "torque", "LoadTorque": "load_torque"},
        "PtoSpeed": {"SpeedIn": "speed_in", "SpeedOut": "speed_out"}}
ids = {db.get_message_by_name(m).frame_id: m for m in want}
series = {c: ([], []) for sig in want.values() for c in sig.values()}
for msg in can.BLFReader(rec):
    name = ids.get(msg.arbitration_id)
    if name is None:
        continue
    vals = db.decode_message(msg.arbitration_id, msg.data, decode_choices=False)
    for sig, col in want[name].items():
        series[col][0].append(msg.timestamp)
        series[col][1].append(float(vals[sig]))
t0 = max(s[0][0] for s in series.values())
t1 = min(s[0][-1] for s in series.values())
grid = np.arange(t0, t1, 1e-3)
table = {"time": grid - t0}
for col, (t, v) in series.items():
    v = np.asarray(v)
    if col.startswith("speed"):
        v = v * math.pi / 30.0
    table[col] = np.interp(grid, np.asarray(t), v)
pd.DataFrame(table).to_parquet(out)
'''


def timed(cmd: list[str], cwd: Path, env: dict[str, str] | None = None) -> float:
    """Wall time of one process, s (it must succeed)."""
    t0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, check=False, env=env)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"failed ({p.returncode}): {' '.join(cmd)}\n{p.stderr[-2000:]}")
    return wall


def median_of(cmd: list[str], cwd: Path, n: int) -> tuple[float, list[float]]:
    walls = [timed(cmd, cwd) for _ in range(max(n, 1))]
    return statistics.median(walls), walls


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="runs per figure (median)")
    ap.add_argument("--baseline-repeat", type=int, default=1,
                    help="runs of the (slow) baseline script")
    ap.add_argument("--keep", metavar="DIR", help="work in DIR and keep the recording")
    args = ap.parse_args(argv)
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="ptoid-cli-"))
    work.mkdir(parents=True, exist_ok=True)
    rec = work / "run.blf"
    if not (rec.is_file() and Path(str(rec) + ".signals.toml").is_file()):
        t = timed([PTOID, "simulate", str(CONFIG), "--duration", "600", "--out", str(rec)],
                  work)
        print(f"recording: ptoid simulate 600 s → {rec} in {t:.0f} s", flush=True)
    print(f"recording: {rec.stat().st_size / 1e6:.1f} MB")

    rows = []
    timed([PTOID, "--help"], work)  # the first run loads the page cache
    h, hw = median_of([PTOID, "--help"], work, args.repeat)
    rows.append(("ptoid --help", h, hw, 0.3))
    timed([PTOID, "modal", "--preset", "table1-540", "--json"], work)
    m, mw = median_of([PTOID, "modal", "--preset", "table1-540", "--json"], work, args.repeat)
    rows.append(("ptoid modal --preset table1-540 --json", m, mw, 1.5))
    ing = [PTOID, "ingest", str(rec), "--signals", str(rec) + ".signals.toml",
           "--out", str(work / "ptoid.parquet")]
    timed(ing, work)  # warms the DBC plan cache (and numba's, should a path need it)
    i, iw = median_of(ing, work, args.repeat)
    rows.append(("ptoid ingest (1.36 M frames)", i, iw, None))
    cold = []
    for _ in range(max(args.repeat, 1)):  # every run with an empty plan cache
        empty = tempfile.mkdtemp(prefix="cold-cache-", dir=work)
        cold.append(timed(ing, work, {**os.environ, "PTOID_CACHE_DIR": empty}))
        shutil.rmtree(empty, ignore_errors=True)
    c = statistics.median(cold)
    rows.append(("ptoid ingest, DBC not cached (1st run)", c, cold, None))
    base = [sys.executable, "-c", BASELINE, str(rec), str(DBC), str(work / "base.parquet")]
    b, bw = median_of(base, work, args.baseline_repeat)
    rows.append(("python-can + cantools script", b, bw, None))

    print()
    print(f"{'command (process start to exit)':<42s} {'median s':>9s}  runs")
    for name, med, walls, target in rows:
        tgt = "" if target is None else (
            f"  target < {target:g} s: {'ok' if med < target else 'MISSED'}")
        print(f"{name:<42s} {med:9.2f}  " + ", ".join(f"{w:.2f}" for w in walls) + tgt)
    ratio = b / i
    print(f"ptoid ingest end to end: {ratio:.1f}× the python-can + cantools script "
          f"(target ≥ 10×: {'ok' if ratio >= 10 else 'MISSED'}); the first run on a machine "
          f"(DBC not cached): {b / c:.1f}×")
    import pandas as pd

    a = pd.read_parquet(work / "ptoid.parquet")
    bb = pd.read_parquet(work / "base.parquet")
    print(f"tables: ptoid {len(a)} rows × {a.shape[1]}, baseline {len(bb)} rows × {bb.shape[1]}")
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
