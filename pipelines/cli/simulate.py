"""``ptoid simulate CONFIG --duration S --out FILE``: simulate a driveline, write the result.

CONFIG (or ``--preset NAME``) is a preset name or a TOML driveline file
(:func:`pipelines.config.load_config`); the driveline is simulated under its own
``[[excitation]]``. ``ptoid simulate --preset NAME --dump-config [FILE]`` writes the preset as
a TOML driveline file to edit (stdout without FILE); ``ptoid simulate FILE`` gives the same
simulation as the preset.

- ``.parquet`` / ``.csv`` (``--csv`` forces CSV): the full result frame
  (:func:`sim.simulate.simulate`, SI units, canonical columns), as before; with
  ``--recording`` instead the DAQ signal table a rig would export (noise, quantisation).
- ``.blf`` / ``.asc`` / ``.log`` / ``.mcap``: what a rig would record
  (:mod:`pipelines.synthetic`: sensor noise, DBC quantisation, per-message rates, CAN timing
  jitter, dropped frames; seeded by ``--seed``), plus ``FILE.truth.json`` (exact parameters,
  excitation, sensor settings) and ``FILE.signals.toml`` (the channel map that ingests it).
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path
from typing import Any

from sim.errors import ConfigError

#: output suffix -> format
FORMATS = {".parquet": "parquet", ".pq": "parquet", ".csv": "csv", ".blf": "blf",
           ".asc": "asc", ".log": "log", ".mcap": "mcap"}
#: formats that are always recordings
RECORDING_FORMATS = ("blf", "asc", "log", "mcap")


def register(subparsers: Any) -> None:
    """Add the ``simulate`` sub-command."""
    p = subparsers.add_parser(
        "simulate",
        help="simulate a driveline (preset or TOML file) and write the result table or a "
        "synthetic rig recording",
        description="Simulate a driveline under its configured excitation and write the "
        "result frame (time, angles, speeds, shaft torques, measured channels; SI units) to "
        ".parquet/.csv, or what a rig would record to .blf/.asc/.log (CAN, through "
        "data/dbc/ptoid_synthetic.dbc) or .mcap (JSON topics), with FILE.truth.json and "
        "FILE.signals.toml beside it.",
    )
    p.add_argument("config", metavar="CONFIG", nargs="?",
                   help="preset name (table1-540, table1-1000, mower-fleet, front-rear) or "
                   "path of a TOML driveline file")
    p.add_argument("--preset", metavar="NAME", help="built-in driveline (instead of CONFIG)")
    p.add_argument("--dump-config", nargs="?", const="-", metavar="FILE",
                   help="write the driveline (a preset's TOML, with its excitation and fleet "
                   "ranges) to FILE, or to stdout without FILE, and stop: a file to edit and "
                   "run with `ptoid simulate FILE`")
    p.add_argument("--duration", type=float, metavar="S",
                   help="simulated time, s (required unless --dump-config)")
    p.add_argument("--out", metavar="FILE",
                   help="output file: .parquet (or .pq), .csv, .blf, .asc, .log or .mcap "
                   "(required unless --dump-config)")
    p.add_argument("--rate", type=float, default=None, metavar="HZ",
                   help="output sample rate of the frame, Hz (default 1000); for recordings "
                   "the rate of the underlying simulation (default 10000)")
    p.add_argument("--dt", type=float, default=None, metavar="S",
                   help="integration step, s (default: chosen from the stiffest mode; frame "
                   "output only)")
    p.add_argument("--csv", action="store_true", help="write CSV whatever the suffix")
    g = p.add_argument_group("synthetic recordings (.blf .asc .log .mcap, or --recording)")
    g.add_argument("--recording", action="store_true",
                   help="for .parquet/.csv: write the rig's signal table (sensor models) "
                   "instead of the full simulation frame")
    g.add_argument("--seed", type=int, default=0, metavar="N",
                   help="seed of noise, jitter and dropped frames (default 0)")
    g.add_argument("--noise", type=float, default=1.0, metavar="SCALE",
                   help="factor on the default sensor noise levels (0: no noise; default 1)")
    g.add_argument("--jitter", type=float, default=100e-6, metavar="S",
                   help="CAN timing jitter, frames delayed by U[0, S) (default 1e-4 s)")
    g.add_argument("--drop", type=float, default=0.001, metavar="P",
                   help="probability that a frame is lost (default 0.001)")
    g.add_argument("--mcap-layout", choices=("both", "scalar", "block"), default="both",
                   help="MCAP rig telemetry: scalar topic per channel, block topic, or both")
    p.set_defaults(func=run)


def speed_line(duration: float, wall: float, steps: int, dt: float) -> str:
    """How fast the simulation ran, in words a user reads at once.

    Parameters
    ----------
    duration : float
        Simulated time, s.
    wall : float
        Wall time taken, s (including the one-off load of the compiled kernel).
    steps : int
        Integration steps taken.
    dt : float
        Integration step, s.

    Examples
    --------
    >>> speed_line(20.0, 0.6, 200000, 1e-4)[:40]
    'simulated 20 s in 0.60 s (33× real time,'
    """
    ratio = duration / max(wall, 1e-9)
    pace = (f"{ratio:.0f}× real time" if ratio >= 10 else f"{ratio:.2g}× real time"
            if ratio >= 1 else f"{1 / ratio:.2g}× slower than real time")
    return (f"simulated {duration:g} s in {wall:.2f} s ({pace}, kernel load included); "
            f"{steps:,} steps of {dt:.3g} s")


def _format(out: Path, force_csv: bool) -> str:
    if force_csv:
        return "csv"
    fmt = FORMATS.get(out.suffix.lower())
    if fmt is None:
        raise ConfigError(f"no write support for output format {out.suffix or '(none)'!r}; "
                          f"use one of {', '.join(FORMATS)} or --csv", field="--out")
    return fmt


def dump_text(spec: str) -> str:
    """The TOML text of a driveline to start one's own file from.

    Parameters
    ----------
    spec : str
        A preset name (its TOML with a header saying how to run it) or the path of a TOML
        driveline file (its text as it is, after checking that it loads).

    Raises
    ------
    ConfigError
        For an unknown preset or a file that does not load.
    """
    from pipelines.config import load_config
    from sim.presets import preset_names, preset_toml

    cfg = load_config(spec)  # validates a file; names the presets for an unknown name
    if spec in preset_names():
        return (f"# ptoid driveline file, written from the preset {spec!r} by\n"
                f"#   ptoid simulate --preset {spec} --dump-config FILE\n"
                "# Edit it and run: ptoid simulate FILE --duration 20 --out run.parquet\n"
                "# (SI units, or _deg/_rpm/_kNm suffixed keys; schema: docs/driveline-toml.md)"
                "\n\n" + preset_toml(spec))
    return Path(cfg.source).read_text(encoding="utf-8")


def _dump(args: argparse.Namespace, spec: str) -> int:
    given = [f"--{n}" for n in ("duration", "out", "rate", "dt") if getattr(args, n)
             is not None]
    if given:
        raise ConfigError(f"writes the driveline file and stops; {', '.join(given)} go with "
                          "the run that follows: ptoid simulate FILE --duration S --out FILE",
                          field="--dump-config")
    text = dump_text(spec)
    if args.dump_config == "-":
        print(text, end="")
        return 0
    dest = Path(args.dump_config)
    if dest.exists():
        raise ConfigError("exists; give a new file name (nothing is overwritten)",
                          source=str(dest))
    if not dest.parent.exists():
        raise ConfigError(f"output directory {str(dest.parent)!r} does not exist",
                          field="--dump-config")
    from pipelines.atomic import write_text

    write_text(dest, text)
    print(f"wrote {dest} (driveline {spec!r}); run it with: ptoid simulate {dest} "
          "--duration 20 --out run.parquet")
    return 0


def run(args: argparse.Namespace) -> int:
    """Handler of ``ptoid simulate``."""
    from pipelines.cli.modal import config_spec
    from pipelines.config import load_config
    from sim.simulate import simulate

    spec = config_spec(args)
    if args.dump_config is not None:
        return _dump(args, spec)
    for name in ("duration", "out"):
        if getattr(args, name) is None:
            raise ConfigError("is required (or --dump-config to write the driveline file)",
                              field=f"--{name}")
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
    cfg = load_config(spec)
    if fmt in RECORDING_FORMATS or args.recording:
        return _run_recording(args, cfg, out, fmt)
    if args.rate is None:
        args.rate = 1000.0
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
    print(speed_line(args.duration, wall, res.steps, res.dt))
    print(f"torque on shaft {shaft!r}: min {tq.min():.1f}, mean {tq.mean():.1f}, "
          f"max {tq.max():.1f} N·m")
    print(f"wrote {len(frame)} rows x {frame.shape[1]} columns to {out} ({fmt})")
    return 0


def _run_recording(args: argparse.Namespace, cfg: Any, out: Path, fmt: str) -> int:
    """Write a synthetic recording (:func:`pipelines.synthetic.make_recording`)."""
    from pipelines.synthetic import SensorSpec, make_recording, write_recording

    if args.dt is not None:
        raise ConfigError("applies to the frame output only, not to recordings", field="--dt")
    if args.seed < 0:
        raise ConfigError(f"must be ≥ 0, found {args.seed}", field="--seed")
    try:
        spec = SensorSpec(noise_scale=args.noise, jitter_s=args.jitter, drop=args.drop,
                          fine_rate_hz=args.rate if args.rate is not None else 10000.0)
    except ValueError as exc:
        raise ConfigError(str(exc), field="--noise/--jitter/--drop/--rate") from None
    t0 = time.perf_counter()
    rec = make_recording(cfg, args.duration, seed=args.seed, sensors=spec)
    written = write_recording(rec, out, mcap_layout=args.mcap_layout,
                              suffix=".csv" if fmt == "csv" else None)
    wall = time.perf_counter() - t0
    n_frames = sum(len(s) for s in rec.can)
    print(f"{cfg.name} ({cfg.source}): {args.duration:g} s, seed {args.seed}, "
          f"wall time {wall:.3f} s")
    if fmt in ("parquet", "csv"):
        print(f"wrote the signal table ({len(rec.table)} rows) to {out}")
    elif fmt == "mcap":
        print(f"wrote {len(rec.stream('telemetry'))} telemetry samples to {out} (mcap)")
    else:
        print(f"wrote {n_frames} CAN frames to {out} ({fmt})")
    for p in written[1:]:
        print(f"wrote {p}")
    return 0
