"""``ptoid fatigue``: rainflow counts, DEL and damage of a shaft-torque channel.

Usage::

    ptoid fatigue INPUT [--signals MAP] [--channel torque] [--hysteresis H]
                  [--levels K | --resolution R] [--m 3,5,8]
                  [--neq N] [--method astm|fourpoint] [--residue half|full|repeated|discard]
                  [--nan split|raise] [--sn CURVE.toml] [--json out.json] [--csv cycles.csv]
                  [--plot F.png]

INPUT is a ``.csv`` or ``.parquet`` table with a ``time`` column (s) and the torque channel
(N·m), or a CAN/MCAP recording read through its channel map (``--signals``, default the
sidecar ``RECORDING.signals.toml``; :func:`pipelines.analyse.read`). The channel's leading
and trailing NaN are left out (``trimmed_samples`` in the JSON); NaN runs inside split the
record into segments counted separately (``--nan raise`` makes them an error), as the
report does. The default hysteresis gate is the channel's own noise gate
(:func:`ident.fatigue.noise_gate`: 6 × its measured noise SD, at least twice its resolution),
stated in the output; ``--hysteresis 0`` counts every reversal.

S-N curve TOML (``--sn``)::

    [sn_curve]
    name = "PTO shaft, notched"   # optional label
    quantity = "range"            # required: "range" or "amplitude" of the torque
    s_knee = 1800.0               # required: torque at the knee, N·m
    n_knee = 2.0e6                # required: cycles at the knee
    k1 = 5.0                      # required: slope above the knee
    k2 = 9.0                      # optional: slope below the knee (omit: = k1; inf: limit)
    s_cutoff = 900.0              # optional: no damage below this torque, N·m

    [damage]                      # optional table
    miner = "haibach"             # optional: "original" | "elementary" | "haibach"; a rule
                                  # replaces the curve below the knee: not with k2, s_cutoff
    mean_stress = "goodman"       # optional: "goodman" | "gerber" | "swt"
    ultimate = 12000.0            # ultimate torque, N·m (goodman, gerber)
    symmetric = true              # optional: correct on |mean| (torsion)
"""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np
    import pandas as pd



def register(subparsers: Any) -> None:
    """Add the ``fatigue`` sub-command."""
    p = subparsers.add_parser(
        "fatigue", help="rainflow counts, DEL and damage of a torque channel",
        description="Rainflow-count a shaft-torque channel (N·m) and write a JSON report.",
    )
    from pipelines.cli._inputs import add_inputs

    add_inputs(p, dest="input", metavar="INPUT",
               what="signals table (.csv/.parquet/.mf4) or recording")
    p.add_argument("--signals", metavar="MAP",
                   help="channel map of a CAN/MCAP recording (default: RECORDING.signals.toml "
                   "beside the recording)")
    from pipelines.cli._timezone import add_timezone_option

    add_timezone_option(p)
    p.add_argument("--channel", default="torque", help="torque column, N·m (default: torque)")
    p.add_argument("--hysteresis", type=float, default=None, metavar="H",
                   help="hysteresis gate, N·m (default: the channel's noise gate, 6 x its "
                        "noise SD measured from the record; 0 counts every reversal)")
    quant = p.add_mutually_exclusive_group()
    quant.add_argument("--levels", type=int, default=None, metavar="K",
                       help="quantise into fatpack's K classes over [min, max] first "
                            "(class centres min + j*(max-min)/K; default: exact)")
    quant.add_argument("--resolution", type=float, default=None, metavar="R",
                       help="quantise into classes of width R N·m centred on j*R first "
                            "(default: exact)")
    p.add_argument("--m", default="3,5,8", metavar="M1,M2", help="Wöhler exponents for the DEL")
    p.add_argument("--neq", type=float, default=None,
                   help="equivalent cycle count for the DEL (default: duration in s, 1 Hz DEL)")
    p.add_argument("--method", choices=("astm", "fourpoint"), default="astm")
    p.add_argument("--residue", choices=("half", "full", "repeated", "discard"), default="half")
    p.add_argument("--nan", choices=("split", "raise"), default="split",
                   help="NaN runs inside the record: count the finite segments separately "
                        "(default, as the report) or stop with an error")
    p.add_argument("--bins", type=int, default=32, help="bins of histogram and matrix")
    p.add_argument("--sn", metavar="CURVE.toml", help="S-N curve for Miner damage")
    p.add_argument("--json", metavar="OUT.json", help="write the full report as JSON")
    p.add_argument("--csv", metavar="CYCLES.csv", help="write one row per cycle")
    p.add_argument("--plot", metavar="F.png", help="histogram, matrix and level crossings")
    from pipelines.cli._budget import add_budget_option

    add_budget_option(p)
    p.set_defaults(func=run)


def _channel(df: pd.DataFrame, name: str, path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    import numpy as np
    import pandas as pd

    from pipelines.fatigue_files import FatigueInputError

    if name not in df.columns:
        raise FatigueInputError(
            f"{path.name}: no column {name!r}; columns are {list(df.columns)}; "
            "choose one with --channel"
        )
    col = pd.to_numeric(df[name], errors="coerce")
    bad = col.isna() & df[name].notna()
    if bool(bad.any()):
        row = int(np.flatnonzero(bad.to_numpy())[0])
        raise FatigueInputError(
            f"{path.name}: column {name!r} is not numeric: row {row} holds "
            f"{df[name].iloc[row]!r}; torque must be numbers in N·m"
        )
    time = None
    if "time" in df.columns:
        time = pd.to_numeric(df["time"], errors="coerce").to_numpy(float)
    return col.to_numpy(float), time


def run(args: argparse.Namespace) -> int:
    """Run ``ptoid fatigue``; returns the exit code."""
    import numpy as np

    from ident import fatigue as F
    from pipelines.analyse import read
    from pipelines.cli._inputs import channel_map, recording_of
    from pipelines.fatigue_files import FatigueInputError, load_sn_curve, miner_damage_of
    from pipelines.plots.fatigue import plot_fatigue
    from pipelines.recordings.session import Session, count_mask

    inp = recording_of(args, "input")
    path = Path(str(inp))  # names it in messages
    signals = channel_map(inp, args.signals) if isinstance(inp, Session) else args.signals
    try:
        ms = [float(v) for v in str(args.m).split(",") if v.strip()]
    except ValueError:
        raise FatigueInputError(
            f"--m must be comma-separated numbers, e.g. 3,5,8; got {args.m!r}"
        ) from None
    curve, dmg = load_sn_curve(args.sn) if args.sn else (None, {})
    from pipelines.cli._timezone import with_timezone

    df, _ = read(inp, with_timezone(str(inp), signals, args.timezone), required=(),
                 uniform=False)
    torque, time = _channel(df, args.channel, path)
    keep = count_mask(df, args.channel)  # a session: one history, the files' gap rows out
    if keep is not None:
        torque, time = torque[keep], None if time is None else time[keep]
    # the channel's own start and end (NaN before it starts and after it stops on the
    # resampled grid: not gaps) are left out, as in the report; interior NaN follow --nan
    fin = np.flatnonzero(np.isfinite(torque))
    head, tail = (int(fin[0]), int(torque.size - fin[-1] - 1)) if fin.size else (0, 0)
    if head or tail:
        torque = torque[head:torque.size - tail]
        time = None if time is None else time[head:time.size - tail]
    if torque.size == 0:
        raise FatigueInputError(f"{path.name}: channel {args.channel!r} has no samples")
    if args.hysteresis is not None and not (np.isfinite(args.hysteresis)
                                            and args.hysteresis >= 0):
        raise FatigueInputError(f"--hysteresis must be a number ≥ 0 N·m; got {args.hysteresis}")
    gate = F.noise_gate(torque) if args.hysteresis is None else None
    hyst = gate.hysteresis if gate is not None else float(args.hysteresis)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", F.FatigueWarning)
            cycles = F.rainflow(torque, time, method=args.method, residue=args.residue,
                                hysteresis=hyst, nan_policy=args.nan,
                                levels=args.levels, resolution=args.resolution)
    except F.FatigueWarning as w:
        raise FatigueInputError(
            f"{path.name}: channel {args.channel!r}: {w}; check --channel"
        ) from None
    except F.SignalError as exc:
        raise FatigueInputError(f"{path.name}: channel {args.channel!r}: {exc}") from None
    except ValueError as exc:  # --levels / --resolution out of range
        raise FatigueInputError(str(exc)) from None
    duration = float(time[-1] - time[0]) if time is not None and time.size > 1 else None
    neq = args.neq if args.neq is not None else (duration if duration else float(torque.size))
    dels = np.atleast_1d(F.damage_equivalent_load(cycles, ms, neq))
    report: dict[str, Any] = {
        "input": str(path), "channel": args.channel, "unit": "N*m",
        "n_samples": int(torque.size), "duration_s": duration,
        "trimmed_samples": {"start": head, "end": tail},
        "method": args.method, "residue_policy": args.residue,
        "hysteresis_Nm": hyst, "gate": gate.to_dict() if gate is not None else None,
        "nan_policy": args.nan,
        "levels": args.levels, "resolution_Nm": args.resolution,
        "n_cycle_records": len(cycles), "total_count": cycles.total_count,
        "max_range_Nm": float(cycles.range.max()) if len(cycles) else 0.0,
        "del": {"n_eq": neq, "ranges": True,
                "values_Nm": {f"m={m:g}": float(v) for m, v in zip(ms, dels, strict=True)}},
        "residue": cycles.residue.to_dict() if cycles.residue is not None else None,
        "range_histogram": F.range_histogram(cycles, nbins=args.bins).to_dict(),
    }
    if curve is not None:
        report["damage"] = miner_damage_of(cycles, curve, dmg, str(args.sn))
    if args.json:
        from pipelines.atomic import write_text

        write_text(args.json, json.dumps(report, indent=2))
    if args.csv:
        cycles.to_frame().to_csv(args.csv, index=False)
    if args.plot:
        plot_fatigue(args.plot, cycles, args.bins)
    _print_summary(path, report, gate, hyst, segments=_segments(torque))
    return 0


def _segments(torque: np.ndarray) -> int:
    """Finite runs of the channel (NaN runs split the count into segments)."""
    import numpy as np

    fin = np.isfinite(torque)
    return int(np.count_nonzero(fin[1:] & ~fin[:-1]) + (1 if fin.size and fin[0] else 0))


def _print_summary(path: Path, report: dict[str, Any], gate: Any, hyst: float,
                   segments: int) -> None:
    """The console summary: counts, the gate and where it came from, DEL and damage."""
    dur = report["duration_s"]
    head = (f"{path.name}: {report['channel']}, {report['n_samples']:,} samples"
            + (f" over {dur:.4g} s" if dur else "")
            + (f" in {segments} segments (NaN runs split the record)" if segments > 1 else ""))
    print(head)
    print(f"  {report['total_count']:g} cycles, max range {report['max_range_Nm']:.4g} N·m")
    print("  " + (gate.describe() if gate is not None else
                  f"hysteresis gate {hyst:g} N·m (--hysteresis)"
                  + (": every reversal counted" if hyst == 0 else "")))
    dels = report["del"]["values_Nm"]
    print(f"  DEL (n_eq = {report['del']['n_eq']:g}): "
          + ", ".join(f"{k}: {v:.4g} N·m" for k, v in dels.items()))
    d = report.get("damage")
    if d is not None:
        total = d.get("total")
        life = (f", life {1.0 / total:.3g} × this record" if total else "")
        rule = f"Miner rule {d['miner']}" if d.get("miner") else "the S-N curve as stated"
        print(f"  Miner damage {total:.3g} ({rule}{life})")
    tr = report["trimmed_samples"]
    if tr["start"] or tr["end"]:
        print(f"  left out: {tr['start']} leading and {tr['end']} trailing NaN sample(s)")
