"""ASAM MDF 4 CAN bus logs (``.mf4``) through asammdf's vectorised record arrays.

An optional extra: ``pip install 'ptoid[mf4]'`` (asammdf). Any layout of ASAM MDF 4.1 bus
logging is read: every channel group that holds a ``CAN_DataFrame``, ``CAN_ErrorFrame`` or
``CAN_RemoteFrame`` structure (python-can's writer: one group of each; CANedge: data frames
per bus; tools that write one group per message or per bus), classic and FD, several buses.
Each group is read in blocks of :data:`BLOCK` records (``MDF.get(..., record_offset,
record_count, raw=True)``: one NumPy record array per block, never the whole group), and the
groups are merged in time order (ties: the lower group first, as python-can's reader's
``heapq.merge``), so memory stays bounded by one block per group.

The composed channels are found by their last name part (``ID``, ``IDE``, ``DLC``,
``DataLength``, ``DataBytes``, ``BusChannel``, ``EDL``, ``BRS``, ``ESI``; ``Dir`` is not
needed): without ``IDE`` the extended flag is bit 31 of ``ID`` (as asammdf's own
``extract_bus_logging`` reads it); without ``DataLength`` the length comes from the DLC code
(FD: 12..64 bytes for 9..15; classic: at most 8); payload bytes past the length are zero.
Channels are the ``BusChannel`` numbers as strings (python-can's writer stores its 0-based
channel there); a group without ``BusChannel`` is bus ``"1"``.

Times: the header's start (``HD.abs_time``, ns) plus each record's master time (s);
``report.start_time_ns`` is the first frame's.
A header with the local-time flag set (python-can's writer) states the logging PC's wall
clock without a zone (``ReadReport.wall_clock``): it is placed in UTC by ``--timezone`` or
``[recording] timezone`` as BLF and ASC starts are, and shown as if UTC with a warning
without one. Without the flag ``abs_time`` is UTC (MDF 4.1, HD block).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from pipelines.recordings.io.frames import FrameTable, RecordingError

from . import _layout
from ._base import CanLogReader

#: Records read per group and block.
BLOCK = 200_000
#: flag bits of the FD bit rate switch and error state indicator (``_layout.F_BRS/F_ESI``)
F_BRS = getattr(_layout, "F_BRS", 16)
F_ESI = getattr(_layout, "F_ESI", 32)
#: The bus-logging structures and their frame kind.
STRUCTURES = ("CAN_DataFrame", "CAN_ErrorFrame", "CAN_RemoteFrame")


def open_mdf(path: str) -> Any:
    """``asammdf.MDF(path)``, or a one-line :class:`RecordingError` (missing extra, damage)."""
    try:
        import asammdf
    except ImportError:
        raise RecordingError(
            f"{path}: reading .mf4 needs the optional extra: pip install "
            f"'ptoid[mf4]' (asammdf)") from None
    try:
        # without its bus-logging id map (every id of the file, read at open): not needed
        return asammdf.MDF(path, process_bus_logging=False)  # type: ignore[call-arg]
    except Exception as exc:  # asammdf raises many types on damaged files
        what = f"{type(exc).__name__}: {exc}"
    _collect_quietly()  # out of the except block: the traceback no longer holds the object
    raise RecordingError(f"{path}: not a readable MF4 file ({what})")


def _collect_quietly() -> None:
    """Collect the half-built MDF object of a failed open now, with its ``__del__`` error
    silenced (asammdf's MDF4.__del__ of an object without ``_file``), instead of Python
    printing "Exception ignored in ..." under the one-line error."""
    import gc
    import sys

    hook = sys.unraisablehook
    sys.unraisablehook = lambda _u: None
    try:
        gc.collect()
    finally:
        sys.unraisablehook = hook


def start_ns(mdf: Any) -> int:
    """The header's start time, ns since the Unix epoch (see the module docstring)."""
    return int(mdf.header.abs_time)


@dataclass
class BusGroup:
    """One channel group holding a bus-logging structure."""

    group: int
    index: int  #: channel index of the structure inside the group
    kind: str  #: one of :data:`STRUCTURES`
    records: int


def bus_groups(mdf: Any) -> list[BusGroup]:
    """The CAN bus-logging channel groups of an open MDF, in file order."""
    out = []
    for g, grp in enumerate(mdf.groups):
        src = grp.channel_group.acq_source
        if src is not None and getattr(src, "bus_type", 0) not in (0, 2):  # 2: CAN
            continue
        names = [c.name for c in grp.channels]
        for kind in STRUCTURES:
            if kind in names:
                n = int(grp.channel_group.cycles_nr)
                if n:
                    out.append(BusGroup(g, names.index(kind), kind, n))
                break
    return out


def _field(rec: np.ndarray, part: str) -> np.ndarray | None:
    for name in rec.dtype.names or ():
        if name.rsplit(".", 1)[-1] == part:
            return rec[name]
    return None


def _payload(raw: np.ndarray, n: int) -> np.ndarray:
    """``DataBytes`` of a block as an (n, 64) uint8 matrix: a fixed byte array field, or a
    variable-length one (one bytes object per record)."""
    out = np.zeros((n, 64), np.uint8)
    if raw.dtype == object or raw.dtype.kind == "S":
        # VLSD bytes: one join and one scatter in C, not a per-byte loop
        items = [bytes(x)[:64] for x in raw.tolist()]
        lens = np.fromiter((len(x) for x in items), np.int64, n)
        flat = np.frombuffer(b"".join(items), np.uint8)
        col = np.arange(64)[None, :]
        out[col < lens[:, None]] = flat
        return out
    d = raw.reshape(n, -1)
    if d.dtype != np.uint8:
        d = d.astype(np.uint8)
    w = min(64, d.shape[1])
    out[:, :w] = d[:, :w]
    return out


@dataclass
class _Part:
    """Decoded columns of some records of one group."""

    ts: np.ndarray
    chan: np.ndarray
    ident: np.ndarray
    flags: np.ndarray
    dlc: np.ndarray
    data: np.ndarray

    def take(self, mask: np.ndarray) -> _Part:
        return _Part(self.ts[mask], self.chan[mask], self.ident[mask], self.flags[mask],
                     self.dlc[mask], self.data[mask])

    @staticmethod
    def concat(parts: list[_Part]) -> _Part:
        if len(parts) == 1:
            return parts[0]
        return _Part(*(np.concatenate([getattr(p, f) for p in parts])
                       for f in ("ts", "chan", "ident", "flags", "dlc", "data")))


def decode_records(rec: np.ndarray, t: np.ndarray, kind: str, start: int) -> _Part:
    """Frame columns of one block of a bus-logging structure's records (vectorised)."""
    n = int(t.size)
    ts = start + np.round(np.asarray(t, np.float64) * 1e9).astype(np.int64)
    bus = _field(rec, "BusChannel")
    chan = np.ones(n, np.int64) if bus is None else bus.astype(np.int64)
    raw_id = _field(rec, "ID")
    ident = (np.zeros(n, np.uint32) if raw_id is None else raw_id.astype(np.uint32))
    ide = _field(rec, "IDE")
    ext = ((ident >> 31) & 1).astype(bool) if ide is None else ide != 0
    ident = ident & np.uint32(0x1FFFFFFF)
    edl = _field(rec, "EDL")
    fd = np.zeros(n, bool) if edl is None else edl != 0
    flags: np.ndarray = (np.where(ext, _layout.F_EXT, 0) | np.where(fd, _layout.F_FD, 0)
                         ).astype(np.int64)
    for part, bit in (("BRS", F_BRS), ("ESI", F_ESI)):
        f = _field(rec, part)
        if f is not None:
            flags |= np.where(f != 0, bit, 0)
    if kind == "CAN_RemoteFrame":
        flags |= _layout.F_REMOTE
    elif kind == "CAN_ErrorFrame":
        flags |= _layout.F_ERROR
    code = _field(rec, "DLC")
    code = np.zeros(n, np.int64) if code is None else code.astype(np.int64)
    length = _field(rec, "DataLength")
    raw = _field(rec, "DataBytes")
    data = np.zeros((n, 64), np.uint8) if raw is None or kind == "CAN_RemoteFrame" \
        else _payload(raw, n)
    if kind == "CAN_RemoteFrame":
        dlc = np.minimum(code, 8)  # the requested length; a remote frame carries no data
    elif length is not None:
        dlc = np.minimum(length.astype(np.int64), 64)
    else:
        dlc = np.where(fd, _layout.DLC2LEN[code & 15], np.minimum(code, 8))
    dlc = np.minimum(dlc, 64)
    data[np.arange(64)[None, :] >= dlc[:, None]] = 0
    return _Part(ts, chan, ident, flags.astype(np.uint8), dlc.astype(np.uint8), data)


class GroupStream:
    """The records of one bus group, ``block`` at a time (``left``: records not yet read)."""

    def __init__(self, mdf: Any, g: BusGroup, start: int, block: int = BLOCK) -> None:
        self.mdf, self.g, self.start, self.block = mdf, g, start, block
        self.offset = 0

    @property
    def left(self) -> int:
        return self.g.records - self.offset

    def next_part(self) -> _Part | None:
        """The next block, None at the end."""
        while self.left > 0:
            count = min(self.block, self.left)
            sig = self.mdf.get(group=self.g.group, index=self.g.index,
                               record_offset=self.offset, record_count=count, raw=True)
            self.offset += count
            if len(sig.timestamps):
                return decode_records(sig.samples, sig.timestamps, self.g.kind, self.start)
        return None


def merge_groups(streams: list[GroupStream]) -> Iterator[_Part]:
    """Merge per-group streams (each in time order) into one time-ordered stream, with at
    most one block per group in memory; equal times keep the group order (as
    ``heapq.merge``). Each round emits every buffered frame earlier than the earliest
    last-buffered time of a group that has more to read."""
    buf: list[_Part | None] = [None] * len(streams)
    need = [True] * len(streams)
    while True:
        for k, s in enumerate(streams):
            if need[k]:
                nxt = s.next_part()
                if nxt is not None:
                    b = buf[k]
                    buf[k] = nxt if b is None or not b.ts.size else _Part.concat([b, nxt])
        live = [k for k, s in enumerate(streams) if s.left > 0]
        thr = min(int(buf[k].ts[-1]) for k in live) if live else None  # type: ignore[union-attr]
        taken = []
        for k, b in enumerate(buf):
            if b is None or not b.ts.size:
                continue
            if thr is None:
                taken.append(b)
                buf[k] = None
            else:
                m = b.ts < thr
                if m.all():
                    taken.append(b)
                    buf[k] = None
                elif m.any():
                    taken.append(b.take(m))
                    buf[k] = b.take(~m)
        if taken:
            out = _Part.concat(taken)
            yield out if len(taken) == 1 else out.take(np.argsort(out.ts, kind="stable"))
        if not live:
            return
        need = [k in live and (buf[k] is None or not buf[k].ts.size  # type: ignore[union-attr]
                               or int(buf[k].ts[-1]) == thr)  # type: ignore[union-attr]
                for k in range(len(streams))]


class MF4Reader(CanLogReader):
    """Reader of MF4 CAN bus logs (asammdf, vectorised)."""

    format_name = "MF4"

    def _blocks(self) -> Iterator[FrameTable]:
        mdf = open_mdf(self.path)
        try:
            groups = bus_groups(mdf)
            if not groups:
                if any(len(grp.channels) > 1 for grp in mdf.groups):
                    raise RecordingError(
                        f"{self.path}: no CAN bus logging (no CAN_DataFrame channel group): "
                        "a decoded-signal MF4 (DAQ recording) is read as a table, mapping "
                        "its channels by name; remove the channel map's dbc to read it so")
                return
            start = start_ns(mdf)
            self.report.wall_clock = bool(int(mdf.header.time_flags) & 1)  # local time
            self.absolute = True
            block = max(1, min(BLOCK, self.chunk_frames))
            streams = [GroupStream(mdf, g, start, block) for g in groups]
            for part in merge_groups(streams):
                n = int(part.ts.size)
                if self.report.start_time_ns is None:  # the first frame, as the old reader
                    self.report.start_time_ns = int(part.ts[0])
                idx = self._channel_index(part.chan, lambda key, row: str(key))
                yield self._table(n, part.ts, idx, part.ident, part.flags, part.dlc,
                                  part.data)
        except RecordingError:
            raise
        except Exception as exc:  # damage inside the data blocks
            raise RecordingError(f"{self.path}: cannot read the MF4 bus log "
                                 f"({type(exc).__name__}: {exc})") from None
        finally:
            mdf.close()
