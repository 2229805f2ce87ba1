"""``ptoid simulate CONFIG --duration S --out FILE``: simulate a driveline, write the frame.

CONFIG is a preset name or a TOML driveline file (:func:`pipelines.config.load_config`);
the driveline is simulated under its own ``[[excitation]]`` and the result frame
(:func:`sim.simulate.simulate`, SI units, canonical columns) is written to Parquet or CSV
chosen by the file suffix (``--csv`` forces CSV).
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path
from typing import Any

from sim.errors import ConfigError
from sim.simulate import simulate

#: output suffix -> format
FORMATS = {".parquet": "parquet", ".pq": "parquet", ".csv": "csv"}


def register(subparsers: Any) -> None:
    """Add the ``simulate`` sub-command."""
    p = subparsers.add_parser(
        "simulate",
        help="simulate a driveline (preset or TOML file) and write the result table",
        description="Simulate a driveline under its configured excitation and write the "
        "result frame (time, angles, speeds, shaft torques, measured channels; SI units).",
    )
    p.add_argument("config", metavar="CONFIG",
                   help="preset name (table1-540, table1-1000, mower-fleet, front-rear) or "
                   "path of a TOML driveline file")
    p.add_argument("--duration", type=float, required=True, metavar="S",
                   help="simulated time, s")
    p.add_argument("--out", required=True, metavar="FILE",
                   help="output file: .parquet (or .pq) or .csv")
    p.add_argument("--rate", type=float, default=1000.0, metavar="HZ",
                   help="output sample rate, Hz (default 1000)")
    p.add_argument("--dt", type=float, default=None, metavar="S",
                   help="integration step, s (default: chosen from the stiffest mode)")
    p.add_argument("--csv", action="store_true", help="write CSV whatever the suffix")
    p.set_defaults(func=run)


def _format(out: Path, force_csv: bool) -> str:
    if force_csv:
        return "csv"
    fmt = FORMATS.get(out.suffix.lower())
    if fmt is None:
        raise ConfigError(f"no write support for output format {out.suffix or '(none)'!r}; "
                          f"use one of {', '.join(FORMATS)} or --csv", field="--out")
    return fmt


def run(args: argparse.Namespace) -> int:
    """Handler of ``ptoid simulate``."""
    from pipelines.config import load_config

    out = Path(args.out)
    fmt = _format(out, args.csv)
    if not out.parent.exists():
        raise ConfigError(f"output directory {str(out.parent)!r} does not exist",
                          field="--out")
    for name in ("duration", "rate", "dt"):
        v = getattr(args, name)
        if v is not None and not (math.isfinite(v) and v > 0):
            raise ConfigError(f"must be a positive number of {'Hz' if name == 'rate' else 's'}"
                              f", found {v}", field=f"--{name}")
    cfg = load_config(args.config)
    t0 = time.perf_counter()
    res = simulate(cfg.driveline, cfg.excitation, args.duration, rate=args.rate, dt=args.dt)
    wall = time.perf_counter() - t0
    frame = res.frame
    if fmt == "parquet":
        frame.to_parquet(out, index=False)
    else:
        frame.to_csv(out, index=False)
    d = cfg.driveline
    tq = frame["torque"]
    shaft = d.shafts[d.measured_shaft].name
    print(f"{cfg.name} ({cfg.source}): {d.n} inertias, {len(cfg.excitation)} excitation "
          f"source(s), {args.duration:g} s")
    print(f"steps {res.steps}, step {res.dt:.3g} s, wall time {wall:.3f} s incl. JIT load "
          f"({res.steps / max(wall, 1e-9):.3g} steps/s)")
    print(f"torque on shaft {shaft!r}: min {tq.min():.1f}, mean {tq.mean():.1f}, "
          f"max {tq.max():.1f} N·m")
    print(f"wrote {len(frame)} rows x {frame.shape[1]} columns to {out} ({fmt})")
    return 0
