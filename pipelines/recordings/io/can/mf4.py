"""ASAM MDF 4 bus logs (``.mf4``), through python-can's ``MF4Reader`` (needs asammdf).

An optional extra: ``pip install 'ptoid[mf4]'``. python-can's reader builds one ``Message``
per frame, which is slow but adequate for the MF4 files its own writer produces (the only ones
it is documented to replay). Channels are python-can's bus numbers as stored in
``CAN_DataFrame.BusChannel`` (python-can's writer stores its 0-based channel there unchanged),
as strings.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from pipelines.recordings.io.frames import FrameTable, RecordingError

from . import _scan
from ._base import CanLogReader

#: Messages converted per block.
BLOCK = 100_000


class MF4Reader(CanLogReader):
    """Reader of MF4 CAN bus logs via python-can + asammdf."""

    format_name = "MF4"

    def _blocks(self) -> Iterator[FrameTable]:
        try:
            import asammdf  # noqa: F401
        except ImportError:
            raise RecordingError(
                f"{self.path}: reading .mf4 needs the optional extra: pip install "
                f"'ptoid[mf4]' (asammdf)") from None
        from can.io.mf4 import MF4Reader as _PyCanMF4

        try:
            reader = _PyCanMF4(self.path)
        except Exception as exc:  # asammdf raises many types on damaged files
            raise RecordingError(f"{self.path}: not a readable MF4 bus log ({exc})") from exc
        ts, chan, _coff, ident, flags, dlc, data = _scan.new_outputs(BLOCK)
        n = 0
        first = True
        try:
            for msg in reader:
                if first:
                    first = False
                    self.absolute = msg.timestamp >= 631152000
                    if self.absolute:
                        self.report.start_time_ns = round(msg.timestamp * 1e9)
                ts[n] = round(msg.timestamp * 1e9)
                c = msg.channel
                chan[n] = int(c) if isinstance(c, int) else 1
                ident[n] = msg.arbitration_id
                flags[n] = ((_scan.F_EXT if msg.is_extended_id else 0)
                            | (_scan.F_FD if msg.is_fd else 0)
                            | (_scan.F_REMOTE if msg.is_remote_frame else 0)
                            | (_scan.F_ERROR if msg.is_error_frame else 0))
                dlc[n] = msg.dlc
                k = len(msg.data)
                data[n, :] = 0
                data[n, :k] = np.frombuffer(bytes(msg.data), np.uint8)
                n += 1
                if n == BLOCK:
                    yield self._block(n, ts, chan, ident, flags, dlc, data)
                    ts, chan, _coff, ident, flags, dlc, data = _scan.new_outputs(BLOCK)
                    n = 0
        finally:
            reader.stop()
        if n:
            yield self._block(n, ts, chan, ident, flags, dlc, data)

    def _block(self, n: int, ts: np.ndarray, chan: np.ndarray, ident: np.ndarray,
               flags: np.ndarray, dlc: np.ndarray, data: np.ndarray) -> FrameTable:
        idx = self._channel_index(chan[:n], lambda key, row: str(key))
        return self._table(n, ts, idx, ident, flags, dlc, data)
