"""``ptoid monitor``: live natural frequency, damping, rainflow counts, damage and alarms.

Usage::

    ptoid monitor --interface virtual|socketcan|udp_multicast --channel NAME --signals MAP
                  [--window 10] [--every 1] [--out DIR] [--limit-torque N·m]
                  [--sn CURVE.toml] [--dead-after 5]
    ptoid monitor --replay RECORDING [--rate 1.0|max] [--loop] [--signals MAP] [...]
    ptoid monitor --from RECORDING [--signals MAP] [...]
    ptoid monitor --follow RECORDING [--poll 0.2] [--idle-timeout S] [--signals MAP] [...]

Reads CAN frames from the bus; with ``--replay`` replays a CAN log onto a virtual bus of
this process with its recorded timing and monitors that bus (python-can's ``virtual`` bus is
per process: a ``ptoid replay --interface virtual`` in another shell is never seen; between
processes use ``udp_multicast`` or SocketCAN); with ``--from`` runs the file through the same
streaming path as fast as possible; with ``--follow`` tails a log that a logger is still
writing (``.blf .asc .log .trc .csv``), counting each complete frame as it is written, until
Ctrl-C, SIGTERM or ``--idle-timeout`` s without growth. ``--signals`` defaults to the
recording's sidecar ``RECORDING.signals.toml`` with ``--replay``/``--from``/``--follow``.
Shows a status line on a terminal,
appends periodic estimates to ``DIR/estimates.jsonl`` and writes ``DIR/result.json`` on
Ctrl-C, at the end of the recording or on a dead bus (no frames for ``--dead-after`` s:
exit code 2, the message names the interface's limits). See docs/live.md.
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
    p.add_argument("--interface",
                   help="python-can interface: socketcan, udp_multicast (between processes), "
                   "virtual (this process only: see --replay)")
    p.add_argument("--channel",
                   help="bus channel, e.g. vcan0 (udp_multicast: a multicast group, default "
                   "python-can's)")
    p.add_argument("--signals", metavar="MAP",
                   help="channel map (signals.toml); default with --replay/--from: the "
                   "recording's RECORDING.signals.toml (also with --follow)")
    p.add_argument("--from", dest="recording", metavar="RECORDING",
                   help="run over a CAN log instead of a bus, as fast as possible")
    p.add_argument("--follow", metavar="RECORDING",
                   help="tail a CAN log that is still being written (.blf .asc .log .trc "
                   ".csv): each complete frame is counted as it is written; ends on Ctrl-C, "
                   "SIGTERM or --idle-timeout, and writes result.json like --from")
    p.add_argument("--poll", type=float, default=0.2, metavar="S",
                   help="with --follow: interval between looks at the file, s (default 0.2)")
    p.add_argument("--idle-timeout", type=float, default=None, metavar="S",
                   help="with --follow: end when the file has not grown for S s (default: "
                   "follow until Ctrl-C or SIGTERM)")
    p.add_argument("--replay", metavar="RECORDING",
                   help="replay a CAN log onto a virtual bus of this process with its "
                   "recorded timing and monitor it (replay and monitor in one command)")
    p.add_argument("--rate", type=_rate, default=1.0, metavar="1.0|max",
                   help="with --replay: speed factor, or max (default 1.0: recorded speed)")
    p.add_argument("--loop", action="store_true",
                   help="with --replay: start again at the end (Ctrl-C stops)")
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
    p.add_argument("--hysteresis", type=float, default=None, metavar="H",
                   help="hysteresis gate of the rainflow count, N·m (default: the torque's "
                        "noise gate, 6 x its noise SD measured on the first 10 s; 0 counts "
                        "every reversal)")
    p.add_argument("--dead-after", type=float, default=5.0, metavar="S",
                   help="no frames for this long = dead bus, s (default 5)")
    from pipelines.cli._bus import add_bus_options

    add_bus_options(p)
    p.set_defaults(func=run)


def _rate(text: str) -> float | None:
    from pipelines.cli.replay import _rate as rate

    return rate(text)


def _signals(args: argparse.Namespace) -> str | Path:
    """The channel map: ``--signals``, else the sidecar of the --replay/--from recording."""
    if args.signals is not None:
        return str(args.signals)
    rec = args.replay or args.recording or args.follow
    if rec is None:
        raise PtoidError("--signals: give the channel map (signals.toml) of the bus")
    from pipelines.recordings.sidecar import sidecar_map

    found = sidecar_map(Path(rec))
    if found is None:
        raise PtoidError(f"--signals: no channel map given and none beside {rec} (looked for "
                         f"{Path(rec).name}.signals.toml and {Path(rec).stem}.signals.toml)")
    return found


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
    if res.gate_note:
        text += f"\n  cycles counted with the {res.gate_note}" if res.gate_note.startswith(
            "hysteresis gate ") else f"\n  {res.gate_note}"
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
        dead_bus_hint,
        default_channel,
        monitor_bus,
        monitor_recording,
        open_bus,
        status_stream,
    )

    sources = [n for n, v in (("--from", args.recording), ("--replay", args.replay),
                              ("--follow", args.follow), ("--interface", args.interface))
               if v is not None]
    if len(sources) > 1:
        raise PtoidError(f"give one of --interface, --replay FILE, --from FILE or --follow "
                         f"FILE; found {' and '.join(sources)}")
    if not sources:
        raise PtoidError("give --interface and --channel of the bus, --replay RECORDING "
                         "(replay and monitor here), --from RECORDING or --follow RECORDING")
    if args.replay is None and (args.rate != 1.0 or args.loop):
        raise PtoidError("--rate and --loop go with --replay RECORDING")
    if args.follow is None and (args.poll != 0.2 or args.idle_timeout is not None):
        raise PtoidError("--poll and --idle-timeout go with --follow RECORDING")
    rec = args.replay or args.recording or args.follow
    if rec is not None and not Path(rec).is_file():
        raise PtoidError(f"{rec}: no such file")
    settings = MonitorSettings(window=args.window, every=args.every,
                               limit_torque=args.limit_torque, zero_torque=args.zero_torque,
                               divergence=args.divergence, hysteresis=args.hysteresis)
    curve = _curve(args.sn) if args.sn else None
    monitor = Monitor(_signals(args), settings, sn_curve=curve)
    if args.recording is not None:
        src = Path(args.recording)
        out = MonitorOutput(args.out, status_stream())
        attach_output(monitor, out)
        res = monitor_recording(src, monitor)
        path = out.final(res)
        print(_summary(res, src.name, path))
        if args.out is None:
            print(json.dumps({k: v for k, v in res.to_dict().items() if k != "events"}))
        return 0
    if args.replay is not None:
        return _run_replay(args, monitor)
    if args.follow is not None:
        return _run_follow(args, monitor)
    from pipelines.cli._bus import bus_setup

    setup = bus_setup(args)
    channel = setup.channel if setup.channel is not None else default_channel(args.interface)
    if channel is None:
        raise PtoidError(f"--channel: interface {args.interface} needs a channel (e.g. vcan0)")
    bus = open_bus(args.interface, channel, **setup.kwargs)
    out = MonitorOutput(args.out, status_stream())
    attach_output(monitor, out)
    where = f"{args.interface}:{channel}"
    try:
        res = monitor_bus(bus, monitor, channel=channel, dead_after=args.dead_after,
                          hint=dead_bus_hint(args.interface, channel) + "; "
                          + setup.bitrate_note())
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


def _run_replay(args: argparse.Namespace, monitor: Any) -> int:
    """``--replay``: replay thread and monitor on one virtual bus of this process."""
    from pipelines.live.loopback import monitor_replay
    from pipelines.live.monitor import DeadBusError, MonitorOutput, attach_output, status_stream

    src = Path(args.replay)
    out = MonitorOutput(args.out, status_stream())
    attach_output(monitor, out)
    where = f"{src.name} replayed on a virtual bus"
    try:
        res, rep = monitor_replay(src, monitor, rate=args.rate, loop=args.loop,
                                  dead_after=args.dead_after)
    except DeadBusError as exc:
        path = out.final(exc.result)  # type: ignore[attr-defined]
        print(f"ptoid monitor: error: {where}: {exc}" + (f"; result {path}" if path else ""),
              file=sys.stderr)
        return 2
    path = out.final(res)
    pace = "as fast as possible" if args.rate is None else f"at {args.rate:g}× recorded speed"
    print(f"{where} ({rep.frames:,} frames sent {pace}, {rep.recorded_s:.3f} s recorded in "
          f"{rep.wall_s:.3f} s)")
    print(_summary(res, src.name, path))
    if args.out is None:
        print(json.dumps({k: v for k, v in res.to_dict().items() if k != "events"}))
    return 0


def _run_follow(args: argparse.Namespace, monitor: Any) -> int:
    """``--follow``: tail the log until Ctrl-C, SIGTERM or the idle timeout."""
    import signal
    import threading

    from pipelines.live.follow import FollowError, follow_recording
    from pipelines.live.monitor import MonitorOutput, attach_output, status_stream

    src = Path(args.follow)
    out = MonitorOutput(args.out, status_stream())
    attach_output(monitor, out)
    stop = threading.Event()

    def _stop(signum: int, frame: object) -> None:
        stop.set()

    handlers = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        res = follow_recording(src, monitor, stop=stop, poll=args.poll,
                               idle_timeout=args.idle_timeout)
    except FollowError as exc:
        path = out.final(exc.result)
        print(f"ptoid monitor: error: {exc}" + (f"; result {path}" if path else ""),
              file=sys.stderr)
        return 2
    finally:
        for s, h in handlers.items():
            signal.signal(s, h)
    path = out.final(res)
    print(_summary(res, src.name, path))
    for w in res.warnings:
        print(f"  note: {w}")
    if args.out is None:
        print(json.dumps({k: v for k, v in res.to_dict().items() if k != "events"}))
    return 0
