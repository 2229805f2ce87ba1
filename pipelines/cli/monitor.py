"""``ptoid monitor``: live natural frequency, damping, rainflow counts, damage and alarms.

Usage::

    ptoid monitor --interface virtual|socketcan --channel NAME --signals MAP [--window 10]
                  [--every 1] [--out DIR] [--limit-torque N·m] [--sn CURVE.toml]
                  [--dead-after 5] [--from RECORDING]

Reads CAN frames from the bus (or, with ``--from``, from a file as fast as possible through
the same streaming path), shows a status line on a terminal, appends periodic estimates to
``DIR/estimates.jsonl`` and writes ``DIR/result.json`` on Ctrl-C, at the end of ``--from`` or
on a dead bus (no frames for ``--dead-after`` s: exit code 2). See docs/live.md.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sim.errors import PtoidError

if TYPE_CHECKING:
    from ident import fatigue as F
    from pipelines.live.monitor import MonitorResult


def register(subparsers: Any) -> None:
    """Add the ``monitor`` sub-command."""
    p = subparsers.add_parser(
        "monitor", help="live modal estimate, rainflow counts, damage and alarms from CAN",
        description="Decode live CAN frames and keep the rolling natural frequency and "
                    "damping, the rainflow counts and damage, and alarms.")
    p.add_argument("--interface", help="python-can interface: virtual, socketcan")
    p.add_argument("--channel", help="bus channel, e.g. vcan0")
    p.add_argument("--signals", required=True, metavar="MAP", help="channel map (signals.toml)")
    p.add_argument("--from", dest="recording", metavar="RECORDING",
                   help="run over a CAN log instead of a bus, as fast as possible")
    p.add_argument("--window", type=float, default=10.0, help="spectral window, s (default 10)")
    p.add_argument("--every", type=float, default=1.0,
                   help="interval of the periodic estimates, s of recording (default 1)")
    p.add_argument("--out", metavar="DIR", help="folder for estimates.jsonl and result.json")
    p.add_argument("--limit-torque", type=float, metavar="N·m", help="torque alarm limit, N·m")
    p.add_argument("--zero-torque", type=float, default=30.0,
                   help="|torque| below this is 'no torque' (overrun test), N·m (default 30)")
    p.add_argument("--divergence", type=float, default=0.5,
                   help="speed difference of overrun/slip, rad/s (default 0.5)")
    p.add_argument("--sn", metavar="CURVE.toml", help="S-N curve ([sn_curve] table) for damage")
    p.add_argument("--dead-after", type=float, default=5.0, metavar="S",
                   help="no frames for this long = dead bus, s (default 5)")
    p.set_defaults(func=run)


def _curve(path: str) -> F.SNCurve:
    import tomllib

    from ident import fatigue as F

    p = Path(path)
    try:
        doc = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise PtoidError(f"{p}: invalid TOML: {exc}") from None
    if "sn_curve" not in doc:
        raise PtoidError(f"{p}: missing table [sn_curve] (see docs/fatigue.md)")
    try:
        return F.SNCurve.from_dict(doc["sn_curve"], source=f"{p} [sn_curve]")
    except ValueError as exc:
        raise PtoidError(str(exc)) from None


def _summary(res: MonitorResult, where: str, path: Path | None) -> str:
    fn = (f"{res.natural_frequency_hz:.3g} Hz, ζ {res.damping_ratio:.3g}"
          if res.natural_frequency_hz is not None and res.damping_ratio is not None
          else f"none ({res.spectral_note})")
    a = res.alarms
    text = (f"{where}: {res.status}: {res.frames:,} frames, {res.samples:,} samples, "
            f"{res.total_count:g} cycles, natural frequency {fn}, alarms: "
            f"{a['torque_limit']} torque, {a['overrun']} overrun, {a['slip']} slip")
    if path is not None:
        text += f"; result {path}"
    return text


def run(args: argparse.Namespace) -> int:
    """Run ``ptoid monitor``; returns the exit code."""
    from pipelines.live.monitor import (
        DeadBusError,
        Monitor,
        MonitorOutput,
        MonitorSettings,
        attach_output,
        monitor_bus,
        monitor_recording,
        open_bus,
        status_stream,
    )

    if args.recording is None and (args.interface is None or args.channel is None):
        raise PtoidError("give --interface and --channel of the bus, or --from RECORDING")
    settings = MonitorSettings(window=args.window, every=args.every,
                               limit_torque=args.limit_torque, zero_torque=args.zero_torque,
                               divergence=args.divergence)
    curve = _curve(args.sn) if args.sn else None
    monitor = Monitor(args.signals, settings, sn_curve=curve)
    if args.recording is not None:
        src = Path(args.recording)
        if not src.is_file():
            raise PtoidError(f"{src}: no such file")
        out = MonitorOutput(args.out, status_stream())
        attach_output(monitor, out)
        res = monitor_recording(src, monitor)
        path = out.final(res)
        print(_summary(res, src.name, path))
        if args.out is None:
            print(json.dumps({k: v for k, v in res.to_dict().items() if k != "events"}))
        return 0
    bus = open_bus(args.interface, args.channel)
    out = MonitorOutput(args.out, status_stream())
    attach_output(monitor, out)
    where = f"{args.interface}:{args.channel}"
    try:
        res = monitor_bus(bus, monitor, channel=args.channel, dead_after=args.dead_after)
    except DeadBusError as exc:
        path = out.final(exc.result)  # type: ignore[attr-defined]
        print(f"ptoid monitor: error: {where}: {exc}" + (f"; result {path}" if path else ""),
              file=sys.stderr)
        return 2
    finally:
        bus.shutdown()
    path = out.final(res)
    print(_summary(res, where, path))
    return 0
