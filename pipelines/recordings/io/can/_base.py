"""Common machinery of the CAN log readers: chunking, channel names, reports, damage.

A format reader subclasses :class:`CanLogReader` and implements :meth:`CanLogReader._blocks`,
a generator of :class:`FrameTable` blocks of any size in file order. The base class re-cuts
the blocks into chunks of exactly ``chunk_frames`` frames (the last one shorter), keeps one
channel list per file (names in order of first appearance, so every chunk's ``channels`` is a
prefix of the next one's) and fills the :class:`ReadReport`.
"""

from __future__ import annotations

import gzip
import os
from collections.abc import Callable, Iterator
from typing import IO, NamedTuple, cast

import numpy as np

from pipelines.recordings.io.frames import MAX_LINE, FrameTable, ReadReport, RecordingError

from . import _layout

#: Bytes of text handed to a scanner at once (whole lines).
TEXT_BLOCK = 8 << 20
#: Characters of a garbled line kept in the report.
EXCERPT = 80


class CanLogReader:
    """Iterator over the frames of one CAN log file, chunk by chunk.

    Parameters
    ----------
    path : str or path-like
        The log file (``.gz`` for a gzip-compressed one).
    chunk_frames : int
        Frames per yielded :class:`FrameTable` (the last one may be shorter).
    salvage : bool
        False: damage (garbled lines, truncation, corrupt containers) raises
        :class:`RecordingError` naming the file and the place. True: read everything
        readable and record what was lost in :attr:`report`.

    Attributes
    ----------
    report : ReadReport
        Filled while iterating; complete once the iterator is exhausted.
    """

    #: Format name used in messages.
    format_name = "CAN log"

    def __init__(self, path: str | os.PathLike[str], *, chunk_frames: int = 1_000_000,
                 salvage: bool = False) -> None:
        if chunk_frames < 1:
            raise ValueError(f"chunk_frames must be at least 1, got {chunk_frames}")
        self.path = os.fspath(path)
        if not os.path.isfile(self.path):
            raise RecordingError(f"{self.path}: no such file")
        self.chunk_frames = int(chunk_frames)
        self.salvage = bool(salvage)
        self.report = ReadReport(source=self.path, reader=f"ptoid {self.format_name}")
        self.absolute = False
        self._names: list[str] = []
        self._index: dict[object, int] = {}
        self._iter: Iterator[FrameTable] | None = None

    # -- iteration -------------------------------------------------------------------------
    def __iter__(self) -> CanLogReader:
        return self

    def __next__(self) -> FrameTable:
        if self._iter is None:
            self._iter = self._chunks()
        return next(self._iter)

    def read_all(self) -> FrameTable:
        """Every frame of the file in one table (ignores ``chunk_frames``).

        At most :attr:`~pipelines.recordings.budget.MemoryBudget.frame_bytes` of frames:
        more is a :class:`~pipelines.recordings.budget.MemoryBudgetError` (``salvage``: the
        frames up to the limit, and the damage says where reading stopped).
        """
        from pipelines.recordings import budget

        cap = budget.current()
        parts: list[FrameTable] = []
        size = 0
        for block in self._blocks():
            size += _nbytes(block)
            if size > cap.frame_bytes:
                limit = f"{budget.format_size(cap.frame_bytes)} of frames"
                if not self.salvage:
                    raise cap.refuse(self.path, f"reading its frames whole ("
                                     f"{self.report.frames:,} so far)", limit,
                                     "read a shorter recording, or give more memory")
                self._damage(f"reading stopped after {self.report.frames - len(block):,} "
                             f"frames: the next would exceed the {limit} allowed by "
                             f"{cap.describe()}")
                self.report.frames -= len(block)
                break
            parts.append(block)
        if not parts:
            t = FrameTable.empty(source=self.path)
            t.absolute = self.absolute
            return t
        return FrameTable.concat(parts) if len(parts) > 1 else parts[0]

    def _chunks(self) -> Iterator[FrameTable]:
        n = self.chunk_frames
        pending: list[FrameTable] = []
        have = 0
        for block in self._blocks():
            if not len(block):
                continue
            pending.append(block)
            have += len(block)
            while have >= n:
                table = FrameTable.concat(pending) if len(pending) > 1 else pending[0]
                yield _rows(table, 0, n) if len(table) > n else table
                rest = _rows(table, n, len(table))
                pending = [rest] if len(rest) else []
                have = len(rest)
        if have:
            yield FrameTable.concat(pending) if len(pending) > 1 else pending[0]

    def _blocks(self) -> Iterator[FrameTable]:  # pragma: no cover - abstract
        raise NotImplementedError

    # -- helpers for the format modules ------------------------------------------------------
    def _open_binary(self) -> IO[bytes]:
        if self.path.lower().endswith(".gz"):
            return cast(IO[bytes], gzip.open(self.path, "rb"))
        return open(self.path, "rb")

    def _channel_index(self, keys: np.ndarray, name_of: Callable[[int, int], str]
                       ) -> np.ndarray:
        """Map per-frame channel keys to indices of the file's channel list.

        ``name_of(key, first_row)`` gives the normalised name of a key (called once per
        distinct key per block).
        """
        if keys.size == 0:
            return np.zeros(0, np.int16)
        uniq, first, inv = np.unique(keys, return_index=True, return_inverse=True)
        lut = np.empty(uniq.size, np.int16)
        for j in np.argsort(first, kind="stable").tolist():  # in order of first appearance
            k = int(uniq[j])
            row = int(first[j])
            idx = self._index.get(k)
            if idx is None:
                name = name_of(int(k), int(row))
                if name in self._names:
                    idx = self._names.index(name)
                else:
                    idx = len(self._names)
                    self._names.append(name)
                self._index[k] = idx
            lut[j] = idx
        return lut[inv.reshape(-1)]

    def _table(self, n: int, ts: np.ndarray, chan_idx: np.ndarray, ident: np.ndarray,
               flags: np.ndarray, dlc: np.ndarray, data: np.ndarray) -> FrameTable:
        """A block from scanner outputs (first ``n`` rows), copied to compact arrays."""
        fl = flags[:n]
        d = data[:n]
        # the classic DLC rule (ISO 11898-1): a classic frame's DLC code 9-15 (vendor tools
        # write them, some with flag bits above) means 8 data bytes; FrameTable.dlc is the
        # true payload length (FD codes are mapped to lengths by the scanners)
        ln = dlc[:n].copy()
        classic = (fl & _layout.F_FD) == 0
        np.minimum(ln, 8, out=ln, where=classic)
        width = 64 if n and (np.any(~classic) or int(ln.max()) > 8) else 8
        if d.shape[1] < width:  # a scanner that kept 8 columns
            d = np.concatenate([d, np.zeros((n, width - d.shape[1]), np.uint8)], axis=1)
        table = FrameTable(
            timestamp=ts[:n].copy(), channel=chan_idx[:n].astype(np.int16),
            arbitration_id=ident[:n].astype(np.uint32),
            is_extended=(fl & _layout.F_EXT) != 0, is_fd=(fl & _layout.F_FD) != 0,
            is_remote=(fl & _layout.F_REMOTE) != 0, is_error=(fl & _layout.F_ERROR) != 0,
            dlc=ln, data=np.ascontiguousarray(d[:, :width]),
            channels=tuple(self._names), absolute=self.absolute, source=self.path,
            is_brs=((fl & _layout.F_BRS) != 0) & ~classic,
            is_esi=((fl & _layout.F_ESI) != 0) & ~classic)
        self.report.frames += n
        return table

    def _garbled(self, where: int, excerpt: bytes, what: str, *, line: bool = True) -> None:
        """Record (salvage) or raise for one unreadable line/record."""
        text = excerpt[:EXCERPT].decode("latin-1").rstrip("\r\n")
        if not self.salvage:
            place = f"line {where}" if line else f"byte {where}"
            raise RecordingError(
                f"{self.path}, {place}: {what}: {text!r}. The file is damaged or not in "
                f"the {self.format_name} format; pass salvage=True (ptoid ingest --salvage) to "
                f"read the rest and list what was lost in the report")
        self.report.garbled.append((int(where), text))

    def _damage(self, what: str) -> None:
        """Record (salvage) or raise for damage that loses a part of the file."""
        if not self.salvage:
            raise RecordingError(
                f"{self.path}: {what}. Pass salvage=True (ptoid ingest --salvage) to read "
                f"everything readable; the report then says what was lost")
        self.report.damage = (self.report.damage + "; " if self.report.damage else "") + what


#: first timestamps at or after 1990-01-01 are taken as absolute UTC (python-can's BLF test)
UNIX_EPOCH_GUESS_NS = 631152000 * 10**9


class ScanOutputs(NamedTuple):
    """Preallocated outputs of a compiled line scanner for one text block."""

    ts: np.ndarray
    chan: np.ndarray
    coff: np.ndarray
    ident: np.ndarray
    flags: np.ndarray
    dlc: np.ndarray
    data: np.ndarray
    g_line: np.ndarray
    g_off: np.ndarray


#: ``scan(block, line0, outputs) -> (frames, skipped lines, garbled lines)``
BlockScanner = Callable[[np.ndarray, int, ScanOutputs], tuple[int, int, int]]


class TextLogReader(CanLogReader):
    """Base of the line-oriented formats: feeds blocks of whole lines to a scanner."""

    def _scanned_blocks(self, scan: BlockScanner
                        ) -> Iterator[tuple[np.ndarray, int, ScanOutputs]]:
        """Run a format's scanner over every text block: (block, frames, outputs).

        Skipped lines are counted and garbled lines reported (or raised) here, once for all
        the text formats.
        """
        for block, offset, line0, last in self._text_blocks():
            nl = line_count(block)
            ts, chan, coff, ident, flags, dlc, data = _layout.new_outputs(nl)
            out = ScanOutputs(ts, chan, coff, ident, flags, dlc, data,
                              np.zeros(nl, np.int64), np.zeros(nl, np.int64))
            n, nskip, ng = scan(block, line0, out)
            self.report.skipped_lines += nskip
            if ng:
                self._handle_garbled(block, offset, line0, last, out.g_line, out.g_off, ng)
            yield block, n, out

    def _guess_absolute(self, ts: np.ndarray, n: int) -> None:
        """Mark the times absolute when the file's first timestamp looks like Unix time
        (decided once, on the first block that holds a frame)."""
        if n and not getattr(self, "_epoch_checked", False):
            self._epoch_checked = True
            if ts[0] >= UNIX_EPOCH_GUESS_NS:
                self.absolute = True
                self.report.start_time_ns = int(ts[0])

    def _text_blocks(self) -> Iterator[tuple[np.ndarray, int, int, bool]]:
        """(bytes as uint8, byte offset of the block, number of its first line, is_last).

        Blocks end on a line end, except the last one when the file does not end with one.
        """
        from pipelines.recordings import budget

        max_line = budget.current().line_bytes
        offset = 0
        line0 = 1
        rest = b""
        with self._open_binary() as f:
            while True:
                chunk = f.read(TEXT_BLOCK)
                if not chunk:
                    if rest:
                        yield np.frombuffer(rest, np.uint8), offset, line0, True
                    return
                buf = rest + chunk if rest else chunk
                cut = buf.rfind(b"\n")
                if cut < 0:
                    if len(buf) > max_line:
                        # no line of a CAN log is this long: a binary or damaged file (the
                        # text readers would otherwise copy it over and over)
                        self._garbled(line0, buf[:80], f"line is longer than {max_line:,} "
                                      "bytes without a line end (not a text log line)")
                        if self.salvage:  # skip to the next line end
                            nl = -1
                            while nl < 0:
                                more = f.read(TEXT_BLOCK)
                                if not more:
                                    return
                                offset += len(buf)
                                buf = more
                                nl = buf.find(b"\n")
                            line0 += 1
                            offset += nl + 1
                            rest = buf[nl + 1:]
                            continue
                    rest = buf
                    continue
                block = np.frombuffer(buf, np.uint8, count=cut + 1)
                yield block, offset, line0, False
                line0 += int(np.count_nonzero(block == 10))
                offset += cut + 1
                rest = buf[cut + 1:]

    def _handle_garbled(self, block: np.ndarray, offset: int, line0: int, last: bool,
                        g_line: np.ndarray, g_off: np.ndarray, ng: int) -> None:
        for j in range(ng):
            s = int(g_off[j])
            nl = np.flatnonzero(block[s:s + MAX_LINE + 1] == 10)
            e = s + int(nl[0]) if nl.size else min(block.size, s + MAX_LINE + 1)
            if last and e == block.size and j == ng - 1:
                self.report.truncated_at = offset + s
                what = "the file ends inside this line (cut short?)"
            else:
                what = f"cannot read this line ({self.format_name} format)"
            self._garbled(line0 + int(g_line[j]), block[s:e].tobytes(), what)


def _rows(t: FrameTable, a: int, b: int) -> FrameTable:
    """Rows ``a:b`` of a table (views, no copy)."""
    return FrameTable(t.timestamp[a:b], t.channel[a:b], t.arbitration_id[a:b],
                      t.is_extended[a:b], t.is_fd[a:b], t.is_remote[a:b], t.is_error[a:b],
                      t.dlc[a:b], t.data[a:b], t.channels, t.absolute, t.source,
                      t.is_brs[a:b], t.is_esi[a:b])


def _nbytes(t: FrameTable) -> int:
    """Bytes of a frame table's columns."""
    return sum(int(getattr(a, "nbytes", 0)) for a in vars(t).values())


def line_count(block: np.ndarray) -> int:
    """Lines in a block (a last line without a line end counts)."""
    n = int(np.count_nonzero(block == 10))
    if block.size and block[-1] != 10:
        n += 1
    return n
