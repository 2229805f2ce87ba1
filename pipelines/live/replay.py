"""Replay a CAN log onto a python-can bus with its recorded timing.

The log is read chunk by chunk (:func:`pipelines.recordings.io.can.registry.iter_frames`) and each
chunk's rows become ``can.Message`` objects only as they are sent, so memory stays bounded
whatever the file size. Pacing follows python-can's ``MessageSync``: a frame goes out when
the wall clock has advanced by the recorded time since the first frame, divided by ``rate``;
pauses longer than ``skip`` seconds are cut to ``skip``; ``rate=None`` sends as fast as the
bus takes the frames. (``MessageSync`` itself has no speed factor, hence the own pacing.)

Timestamps: each message carries its recorded time in seconds since the recording's first
frame (or, with ``relative=False``, the file's own times: UTC epoch seconds when it states a
start). A ``virtual`` bus opened with ``preserve_timestamps=True`` hands that
time to the receivers; SocketCAN stamps frames on arrival.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from pipelines.recordings.io.frames import FrameTable

#: frames per chunk read from the file
CHUNK_FRAMES = 4096
#: pauses in the recording longer than this are cut to it, s (MessageSync's ``skip``)
SKIP = 60.0


@dataclass
class ReplayReport:
    """What a replay sent.

    Attributes
    ----------
    frames : int
        Frames sent.
    loops : int
        Passes over the file completed.
    recorded_s : float
        Recorded time span replayed, s (all passes).
    wall_s : float
        Wall time taken, s.
    """

    frames: int = 0
    loops: int = 0
    recorded_s: float = 0.0
    wall_s: float = 0.0

    def to_dict(self) -> dict[str, float | int]:
        """JSON-ready form."""
        return {"frames": self.frames, "loops": self.loops, "recorded_s": self.recorded_s,
                "wall_s": self.wall_s}


def chunk_messages(frames: FrameTable, origin_ns: int = 0) -> Iterator[Any]:
    """``can.Message`` objects of a frame chunk, one at a time.

    Timestamps are ``(timestamp − origin_ns)`` in s: with the recording's first frame as
    origin they convert back to the same integer nanoseconds (a float of epoch seconds
    holds only about 0.2 µs).
    """
    import can

    ts = ((frames.timestamp - np.int64(origin_ns)) / 1e9).tolist()
    ids = frames.arbitration_id.tolist()
    ext = frames.is_extended.tolist()
    fd = frames.is_fd.tolist()
    rtr = frames.is_remote.tolist()
    err = frames.is_error.tolist()
    brs = frames.is_brs.tolist()
    esi = frames.is_esi.tolist()
    dlc = frames.dlc.tolist()
    data = frames.data
    for i in range(len(frames)):
        n = dlc[i]
        yield can.Message(timestamp=ts[i], arbitration_id=ids[i], is_extended_id=ext[i],
                          is_remote_frame=rtr[i], is_error_frame=err[i], is_fd=fd[i],
                          bitrate_switch=brs[i], error_state_indicator=esi[i],
                          dlc=n, data=data[i, :n].tobytes(), check=False)


def iter_messages(path: str | os.PathLike[str], *, chunk_frames: int = CHUNK_FRAMES,
                  relative: bool = True) -> Iterator[Any]:
    """The frames of a CAN log as ``can.Message`` objects, read lazily chunk by chunk.

    ``relative=True``: timestamps in s since the first frame (exact to the nanosecond);
    else the file's own times (absolute UTC epoch seconds when the file states a start).
    """
    from pipelines.recordings.io.can.registry import iter_frames

    origin: int | None = None if relative else 0
    for chunk in iter_frames(path, chunk_frames=chunk_frames):
        if origin is None and len(chunk):
            origin = int(chunk.timestamp[0])
        yield from chunk_messages(chunk, origin or 0)


def replay(path: str | os.PathLike[str], bus: Any, *, rate: float | None = 1.0,
           loop: bool = False, skip: float = SKIP, stop: threading.Event | None = None,
           relative: bool = True, chunk_frames: int = CHUNK_FRAMES) -> ReplayReport:
    """Send the frames of ``path`` to ``bus`` with their recorded spacing.

    Parameters
    ----------
    path : str or path-like
        CAN log (any format of :mod:`pipelines.recordings.io.can`).
    bus : can.BusABC
        Open python-can bus.
    rate : float or None
        Speed factor (2.0: twice as fast as recorded); None: as fast as possible.
    loop : bool
        Start again at the end of the file (until ``stop`` is set or Ctrl-C); the recorded
        times of every pass are shifted to follow the previous pass.
    skip : float
        Pauses in the recording longer than this are cut to it, s.
    stop : threading.Event, optional
        Ends the replay when set.
    relative : bool
        Message timestamps in s since the recording's first frame (default: exact to the
        nanosecond at the receiver); False: the file's times (epoch seconds for files with an
        absolute start, rounded to about 0.2 µs by the float).

    Returns
    -------
    ReplayReport
    """
    if rate is not None and not (rate > 0 and np.isfinite(rate)):
        raise ValueError(f"rate must be a speed factor > 0 or None (as fast as possible); "
                         f"got {rate}")
    rep = ReplayReport()
    wall0 = time.perf_counter()
    shift = 0.0  # recorded time removed by cut pauses, s
    t_first: float | None = None  # first recorded time (after loop offsets), s
    t_last: float | None = None  # previous recorded time (after loop offsets), s
    while True:
        sent_this_pass = 0
        offset: float | None = None  # loop passes follow each other 1 ms apart
        for msg in iter_messages(path, chunk_frames=chunk_frames, relative=relative):
            if stop is not None and stop.is_set():
                break
            if offset is None:
                offset = 0.0 if t_last is None else t_last + 1e-3 - msg.timestamp
            t = msg.timestamp + offset
            if t_first is None:
                t_first = t
            if t_last is not None and t - t_last > skip:
                shift += t - t_last - skip
            if rate is not None:
                due = wall0 + (t - shift - t_first) / rate
                wait = due - time.perf_counter()
                if wait > 0.002:
                    time.sleep(wait - 0.001)
                while time.perf_counter() < due:  # the last millisecond: stay on time
                    time.sleep(0)
            msg.timestamp = t
            bus.send(msg)
            t_last = t
            rep.frames += 1
            sent_this_pass += 1
        else:
            rep.loops += 1
            if loop and sent_this_pass:
                continue
        break
    if t_first is not None and t_last is not None:
        rep.recorded_s = t_last - t_first
    rep.wall_s = time.perf_counter() - wall0
    return rep
