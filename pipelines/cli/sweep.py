"""``ptoid sweep``: non-linear frequency response by stepped sine (Figs. 5, 8, 11, 13).

The machine load is ``T0 + T·cos(2π f t)`` and the engine torque ``T0``; each frequency is
simulated to steady state and the amplitudes of machine speed, twist rate, shaft torque and
twist are reported (the console's peaks and the plot show the twist-rate amplitude φ',
half the peak-to-peak of ω_in − ω_out), sweeping up, down, both (in parallel) or every
frequency independently.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

from pipelines.cli.modal import config_spec
from sim.errors import ConfigError

#: what the console's "peak twist-rate amplitude" and the plot's y axis show: the column
#: ``twist_rate_amp`` of :class:`sim.frequency.SweepResult`, half the peak-to-peak of
#: ω_in − ω_out (the machine speed relative to the governed engine, φ' of eq. 14)
TWIST_RATE_LABEL = "twist-rate amplitude φ' = ω_in − ω_out (rad/s)"


def register(subparsers: Any) -> None:
    """Add the ``sweep`` sub-command."""
    p = subparsers.add_parser(
        "sweep", help="non-linear frequency response by stepped sine",
        description="Stepped-sine frequency response of a driveline under a harmonic "
        "machine load T0 + T·cos(2πft) with engine torque T0.")
    p.add_argument("config", nargs="?", metavar="CONFIG", help="TOML driveline file or preset")
    p.add_argument("--preset", metavar="NAME", help="built-in driveline (e.g. table1-540)")
    p.add_argument("--fmin", type=float, default=0.5, help="lowest frequency, Hz (0.5)")
    p.add_argument("--fmax", type=float, default=10.0, help="highest frequency, Hz (10)")
    p.add_argument("--n", type=int, default=60, help="number of frequencies (60)")
    p.add_argument("--linear-spacing", action="store_true",
                   help="space frequencies linearly (default: logarithmically)")
    p.add_argument("--mean", type=float, default=500.0, help="mean torque T0, N·m (500)")
    p.add_argument("--amplitude", type=float, default=100.0,
                   help="load amplitude T, N·m (100)")
    p.add_argument("--direction", default="both",
                   choices=["up", "down", "both", "independent"], help="sweep direction")
    p.add_argument("--periods", type=int, default=10, help="periods measured per frequency")
    p.add_argument("--settle", type=float, default=None,
                   help="settling time per frequency, s (default: 6 time constants)")
    p.add_argument("--csv", metavar="FILE", help="write the sweep table as CSV")
    p.add_argument("--json", metavar="FILE", help="write the sweep as JSON ('-' for stdout)")
    p.add_argument("--plot", metavar="FILE.png", help="plot the response")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the sweep and write or print its results."""
    import numpy as np

    from pipelines.config import load_config
    from sim.frequency import linear_response, stepped_sine

    cfg = load_config(config_spec(args))
    if not (0 < args.fmin < args.fmax) or not math.isfinite(args.fmax):
        raise ConfigError(f"need 0 < fmin < fmax, found {args.fmin} and {args.fmax}",
                          field="--fmin/--fmax")
    if args.n < 1:
        raise ConfigError(f"need at least one frequency, found {args.n}", field="--n")
    f = (np.linspace(args.fmin, args.fmax, args.n) if args.linear_spacing
         else np.geomspace(args.fmin, args.fmax, args.n))
    t = time.perf_counter()
    res = stepped_sine(cfg.driveline, f, args.mean, args.amplitude, direction=args.direction,
                       periods=args.periods, settle=args.settle)
    wall = time.perf_counter() - t
    lin = linear_response(cfg.driveline, f)
    df = res.frame
    print(f"{cfg.name}: {f.size} frequencies {args.fmin:g}–{args.fmax:g} Hz, "
          f"T0 = {args.mean:g} N·m, T = {args.amplitude:g} N·m, {args.direction}: "
          f"{wall:.2f} s")
    for d in df.direction.unique():
        fp, vp = res.peak(d, "twist_rate_amp")
        ft, vt = res.peak(d, "torque_amp")
        print(f"  {d:<12s} peak twist-rate amplitude φ' {vp:8.4g} rad/s at {fp:6.3f} Hz; "
              f"peak torque amplitude {vt:8.4g} N·m at {ft:6.3f} Hz")
    ilin = int(np.argmax(np.abs(lin.torque)))
    print(f"  linear model peak torque amplitude {args.amplitude * abs(lin.torque[ilin]):8.4g}"
          f" N·m at {f[ilin]:6.3f} Hz")
    if args.csv:
        df.to_csv(args.csv, index=False)
    if args.json:
        text = json.dumps(res.to_dict(), indent=1)
        if args.json == "-":
            print(text)
        else:
            Path(args.json).write_text(text)
    if args.plot:
        from pipelines.plots.sweep import plot_sweeps

        plot_sweeps({cfg.name: df}, args.plot, title=f"{cfg.name}: stepped sine",
                    column="twist_rate_amp", ylabel=TWIST_RATE_LABEL,
                    logx=not args.linear_spacing)
    return 0
