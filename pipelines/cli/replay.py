"""``ptoid replay``: play a CAN log onto a python-can bus with its recorded timing.

Usage::

    ptoid replay RECORDING --interface socketcan|udp_multicast|virtual --channel NAME
                 [--rate 1.0|max] [--loop] [--absolute-times]

``--rate`` is a speed factor (2 = twice as fast as recorded) or ``max`` (as fast as the bus
takes the frames). Ctrl-C stops the replay. A monitor in another process needs SocketCAN or
``udp_multicast`` (python-can's ``virtual`` bus is per process: use ``ptoid monitor --replay
RECORDING`` instead). See docs/live.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from sim.errors import PtoidError


def _rate(text: str) -> float | None:
    if text.lower() == "max":
        return None
    try:
        r = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a speed factor > 0 or 'max'; got {text!r}") from None
    if not r > 0:
        raise argparse.ArgumentTypeError(f"expected a speed factor > 0 or 'max'; got {text!r}")
    return r


def register(subparsers: Any) -> None:
    """Add the ``replay`` sub-command."""
    p = subparsers.add_parser(
        "replay", help="play a CAN log onto a CAN bus with its recorded timing",
        description="Send the frames of a CAN log (.blf .asc .log .trc .csv .mf4) to a "
                    "python-can bus, paced by their recorded times.")
    p.add_argument("recording", metavar="RECORDING")
    p.add_argument("--interface",
                   help="python-can interface: socketcan, udp_multicast (reaches other "
                   "processes), virtual (this process only); default: --bus-config or "
                   "python-can's CAN_INTERFACE / configuration file")
    p.add_argument("--channel",
                   help="bus channel, e.g. vcan0 (udp_multicast: a multicast group, default "
                   "python-can's)")
    p.add_argument("--rate", type=_rate, default=1.0, metavar="1.0|max",
                   help="speed factor, or max (default 1.0: recorded speed)")
    p.add_argument("--loop", action="store_true", help="start again at the end (Ctrl-C stops)")
    p.add_argument("--absolute-times", action="store_true",
                   help="send the file's own timestamps (default: s since the first frame)")
    from pipelines.cli._bus import add_bus_options

    add_bus_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``ptoid replay``; returns the exit code."""
    from pipelines.live.monitor import default_channel, open_bus
    from pipelines.live.replay import replay

    path = Path(args.recording)
    if not path.is_file():
        raise PtoidError(f"{path}: no such file")
    from pipelines.cli._bus import bus_setup

    setup = bus_setup(args)
    if setup.interface is None:
        raise PtoidError("--interface: give the python-can interface (socketcan, "
                         "udp_multicast, virtual), or set it in --bus-config FILE or "
                         "python-can's CAN_INTERFACE")
    args.interface = setup.interface
    channel = setup.channel if setup.channel is not None else default_channel(args.interface)
    if channel is None:
        raise PtoidError(f"--channel: interface {args.interface} needs a channel (e.g. vcan0)")
    bus = open_bus(args.interface, channel, **setup.kwargs)
    try:
        try:
            rep = replay(path, bus, rate=args.rate, loop=args.loop,
                         relative=not args.absolute_times)
        except KeyboardInterrupt:
            print(f"{path.name}: replay interrupted", file=sys.stderr)
            return 130
    finally:
        bus.shutdown()
    print(f"{path.name}: {rep.frames:,} frames, {rep.recorded_s:.3f} s recorded in "
          f"{rep.wall_s:.3f} s on {args.interface}:{channel}"
          + (f" ({rep.loops} passes)" if rep.loops > 1 else ""))
    if args.interface == "virtual":
        print("note: python-can's virtual bus is per process: only receivers in this process "
              "saw the frames; to monitor a replay use `ptoid monitor --replay RECORDING`, "
              "or --interface udp_multicast / socketcan between processes")
    else:
        if args.rate is None:
            print(f"note: {args.interface} receivers stamp frames on arrival: with --rate max "
                  "a monitor sees the record compressed in time (frequencies and rates scale)")
        if args.interface == "udp_multicast" and (args.rate is None or args.rate > 1):
            print("note: udp_multicast is UDP: a receiver that falls behind loses frames "
                  "without notice (python-can reads one frame per system call; a few thousand "
                  "frames/s are safe): replay at the recorded speed for a monitor")
    return 0
