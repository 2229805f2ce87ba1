"""Any other CAN log python-can reads: its ``LogReader``, with its reader plugins.

python-can finds readers by file suffix: its own (``.db`` SQLite, ...) and those that
installed packages register under the entry-point group ``can.io.message_reader`` (readers
of compressed or encrypted logger files). A suffix that no ptoid reader knows is read through
``can.LogReader`` when python-can knows it (:func:`python_can_suffixes`); the read report
names the reader (``python-can SqliteReader (can.io.sqlite)``).

This path is python-can's speed: the messages come one by one as Python objects and are
gathered into :class:`~pipelines.recordings.io.frames.FrameTable` blocks of
:data:`BLOCK` frames (ptoid's own readers are 10-20x faster). Channels are named as python-can
gives them (an integer as its number, a name as it is). An exception of the reader stops the
file with a message naming it (``salvage``: the frames before it are kept).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np

from pipelines.recordings.io.frames import FrameTable, RecordingError

from . import _layout
from ._base import UNIX_EPOCH_GUESS_NS, CanLogReader

#: frames gathered per block
BLOCK = 1 << 16


def python_can_suffixes() -> dict[str, str]:
    """Lower-case suffix -> ``module.Class`` of every reader python-can has (its own and
    its plugins'), without importing the plugins' modules."""
    from can._entry_points import read_entry_points  # python-can's own entry-point reader
    from can.io.player import MESSAGE_READERS

    out = {k.lower(): f"{v.__module__}.{v.__qualname__}" for k, v in MESSAGE_READERS.items()}
    for ep in read_entry_points("can.io.message_reader"):
        out.setdefault(ep.key.lower(), f"{ep.module_name}.{ep.class_name}")
    return out


class PythonCanReader(CanLogReader):
    """A CAN log read through ``can.LogReader`` (see the module docstring)."""

    format_name = "python-can"

    def _blocks(self) -> Iterator[FrameTable]:
        import can

        try:
            reader = can.LogReader(self.path)
        except Exception as exc:  # noqa: BLE001 - a plugin may raise anything
            raise RecordingError(f"{self.path}: python-can's reader for this file could not "
                                 f"open it: {type(exc).__name__}: {exc}") from None
        cls = type(reader)
        self.report.reader = f"python-can {cls.__name__} ({cls.__module__})"
        batch: list[Any] = []
        try:
            with reader:
                it = iter(reader)
                while True:
                    try:
                        msg = next(it)
                    except StopIteration:
                        break
                    except Exception as exc:  # noqa: BLE001 - a plugin may raise anything
                        if batch:
                            yield self._block(batch)
                            batch = []
                        self._damage(f"python-can's {cls.__name__} stopped after "
                                     f"{self.report.frames:,} frames: {type(exc).__name__}: "
                                     f"{exc}")
                        return
                    batch.append(msg)
                    if len(batch) >= BLOCK:
                        yield self._block(batch)
                        batch = []
        finally:
            reader.stop()
        if batch:
            yield self._block(batch)

    def _block(self, msgs: list[Any]) -> FrameTable:
        n = len(msgs)
        ts = np.fromiter((round(m.timestamp * 1e9) for m in msgs), np.int64, n)
        ident = np.fromiter((m.arbitration_id for m in msgs), np.uint32, n)
        flags = np.fromiter(
            (_layout.F_EXT * m.is_extended_id | _layout.F_FD * m.is_fd
             | _layout.F_REMOTE * m.is_remote_frame | _layout.F_ERROR * m.is_error_frame
             | _layout.F_BRS * m.bitrate_switch | _layout.F_ESI * m.error_state_indicator
             for m in msgs), np.uint8, n)
        # the payload length; a remote frame's requested length
        dlc = np.fromiter((m.dlc if m.is_remote_frame else len(m.data) for m in msgs),
                          np.uint8, n)
        width = 64 if int(dlc.max(initial=0)) > 8 or np.any(flags & _layout.F_FD) else 8
        data = np.zeros((n, width), np.uint8)
        for k, m in enumerate(msgs):
            if not m.is_remote_frame and m.data:
                data[k, :len(m.data)] = np.frombuffer(bytes(m.data), np.uint8)
        if not getattr(self, "_epoch_checked", False):
            self._epoch_checked = True
            if ts[0] >= UNIX_EPOCH_GUESS_NS:
                self.absolute = True
                self.report.start_time_ns = int(ts[0])
        names = [str(m.channel) if m.channel is not None else "0" for m in msgs]
        if not hasattr(self, "_codes"):
            self._codes: dict[str, int] = {}
        # one key per name for the whole file (the base class keeps the index per key)
        keys = np.array([self._codes.setdefault(c, len(self._codes)) for c in names],
                        np.int64)

        def name_of(key: int, row: int) -> str:
            return names[row]

        idx = self._channel_index(keys, name_of)
        return self._table(n, ts, idx, ident, flags, dlc, data)
