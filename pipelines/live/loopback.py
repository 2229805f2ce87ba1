"""Replay and monitor in one process: ``ptoid monitor --replay RECORDING``.

python-can's ``virtual`` interface connects buses inside one process only: a
``ptoid replay --interface virtual`` in one shell and a ``ptoid monitor --interface virtual``
in another never meet. :func:`monitor_replay` runs both ends here: a replay thread plays the
recording onto a private virtual channel with its recorded timing (or as fast as possible),
and the monitor consumes the same channel through the live path (:func:`monitor_bus`:
batches of python-can messages, the bus clock, the dead-bus test). The virtual bus keeps the
replayed timestamps (``preserve_timestamps=True``), so the counts equal those of
``ptoid monitor --from`` and of ``ptoid fatigue --nan split`` on the same file.
"""

from __future__ import annotations

import itertools
import os
import threading
from pathlib import Path

from pipelines.live.monitor import Monitor, MonitorResult, monitor_bus, open_bus
from pipelines.live.replay import ReplayReport, replay

_channels = itertools.count()


def monitor_replay(path: str | os.PathLike[str], monitor: Monitor, *,
                   rate: float | None = 1.0, loop: bool = False, dead_after: float = 5.0,
                   channel: str | None = None) -> tuple[MonitorResult, ReplayReport]:
    """Replay ``path`` onto a virtual bus in a thread and monitor it from this one.

    Parameters
    ----------
    path : str or path-like
        CAN log (any format of :mod:`pipelines.recordings.io.can`).
    monitor : Monitor
        The monitor (its output callbacks attached).
    rate : float or None
        Replay speed factor (1.0: recorded speed); None: as fast as possible (the timestamps
        are the recorded ones either way).
    loop : bool
        Replay again at the end until Ctrl-C.
    dead_after : float
        No frame for this long = dead bus, s (a replay that stalls).
    channel : str, optional
        Virtual channel name (default: one of its own per call).

    Returns
    -------
    (MonitorResult, ReplayReport)
        The final result (status ``"end of replay"``, or ``"interrupted"`` on Ctrl-C) and
        what the replay sent.

    Raises
    ------
    DeadBusError
        As :func:`monitor_bus`; an error of the replay (a damaged file) is raised here.
    """
    name = channel or f"ptoid-replay-{os.getpid()}-{next(_channels)}"
    rx = open_bus("virtual", name)  # the receiver first: no frame is sent before it listens
    tx = open_bus("virtual", name)
    stop = threading.Event()  # set: the monitor drains what is queued and ends
    halt = threading.Event()  # set: the replay ends (Ctrl-C or an error of the monitor)
    sent: dict[str, ReplayReport] = {}
    failed: list[BaseException] = []

    def play() -> None:
        try:
            sent["report"] = replay(Path(path), tx, rate=rate, loop=loop, stop=halt)
        except BaseException as exc:  # noqa: BLE001 - handed to the caller's thread
            failed.append(exc)
        finally:
            stop.set()

    th = threading.Thread(target=play, name="ptoid-replay", daemon=True)
    th.start()
    try:
        res = monitor_bus(rx, monitor, channel=name, dead_after=dead_after, stop=stop,
                          hint="the replay sent nothing for that long (a stalled replay?)")
    finally:
        halt.set()
        th.join()
        tx.shutdown()
        rx.shutdown()
    if failed:
        raise failed[0]
    if res.status == "stopped":
        res.status = "end of replay"
    return res, sent.get("report", ReplayReport())


__all__ = ("monitor_replay",)
