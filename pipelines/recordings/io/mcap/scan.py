"""Damage-aware record scanner for MCAP files.

The ``mcap`` package's readers are correct on good files but awkward on damaged ones (a file
cut short raises before yielding anything from the seeking reader; the non-seeking reader
raises ``struct.error``; a file without a summary silently loses ``validate_crcs``). This
scanner reads the same records with the ``mcap`` record classes, always checks every CRC
the file carries, and turns every kind of damage into a :class:`ScanDamage` with the byte
offset, so that the caller can stop with a clear error or, when salvaging, skip the damaged
chunk and go on.

Two paths:

* **indexed** — the footer, summary and chunk indexes are intact: only the chunks that hold a
  wanted channel are read, in file order;
* **linear** — no summary (legal), or the footer/summary is missing or damaged (a file cut
  short): every record is read from the start; the data-section CRC is checked when present.

Messages reach the caller through handlers: ``on_channel(channel, schema)`` returns a
callable ``handler(log_time, publish_time, data, offset)`` for the channels it wants (or None);
messages of other channels are skipped without decoding.
"""

from __future__ import annotations

import io
import os
import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import BinaryIO

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, ChunkIndex, Schema, Statistics

from pipelines.recordings import budget

MAGIC = b"\x89MCAP0\r\n"
_REC = struct.Struct("<BQ")  # opcode, length
_MSG = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_CHUNK_HEAD = struct.Struct("<QQQI")  # start, end, uncompressed size, uncompressed crc
_FOOTER_LEN = 8 + 8 + 4
_FOOTER_SIZE = 9 + _FOOTER_LEN

#: ScanLog.summary_problem of a legal file written without a summary section.
NO_SUMMARY = "the file has no summary section"

Handler = Callable[[int, int, bytes, int], None]
OnChannel = Callable[[Channel, Schema | None], Handler | None]


class ScanDamage(Exception):
    """Damage met while scanning: ``offset`` is the byte where the bad record starts."""

    def __init__(self, offset: int, what: str, truncated: bool = False, fatal: bool = False):
        super().__init__(what)
        self.offset = offset
        self.what = what
        self.truncated = truncated
        self.fatal = fatal


@dataclass
class ScanLog:
    """What the scanner saw (filled in as it goes, also when it stops on damage)."""

    size: int = 0
    indexed: bool = False
    summary_problem: str = ""
    messages: int = 0
    chunks: int = 0
    damage: list[ScanDamage] = field(default_factory=list)
    truncated_at: int | None = None
    recovered_partial: int = 0
    channels: dict[int, Channel] = field(default_factory=dict)
    schemas: dict[int, Schema] = field(default_factory=dict)
    statistics: Statistics | None = None


def _read_record(stream: io.BytesIO | BinaryIO, cls: type) -> object:
    return cls.read(ReadDataStream(stream))  # type: ignore[attr-defined]


class Scanner:
    """Scan one MCAP file.

    Parameters
    ----------
    f : binary file object
        Open, seekable file.
    salvage : bool
        Skip damaged chunks and messages (recorded in :attr:`log`) instead of raising
        :class:`ScanDamage`; read what is left of a chunk cut short.
    """

    def __init__(self, f: BinaryIO, salvage: bool = False):
        self.f = f
        self.salvage = salvage
        self.log = ScanLog(size=os.fstat(f.fileno()).st_size)
        self._handlers: dict[int, Handler | None] = {}
        self._on_channel: OnChannel = lambda c, s: None
        self._chunk_indexes: list[ChunkIndex] = []
        #: Byte offset of the DataEnd record when the linear scan reached it.
        self.data_end: int | None = None

    # -- public -----------------------------------------------------------------------------
    def scan(self, on_channel: OnChannel, on_ready: Callable[[], None] | None = None
             ) -> ScanLog:
        """Read every wanted message; raises :class:`ScanDamage` unless salvaging.

        ``on_ready`` is called once the channels are known from the summary (indexed path
        only), before any chunk is read.
        """
        self._on_channel = on_channel
        self.f.seek(0)
        head = self.f.read(8)
        if head != MAGIC:
            raise ScanDamage(0, f"not an MCAP file (first bytes {head!r})", fatal=True)
        if self._read_summary():
            self.log.indexed = True
            if on_ready is not None:
                on_ready()
            self._scan_indexed()
        else:
            self._scan_linear()
        return self.log

    # -- summary ----------------------------------------------------------------------------
    def _read_summary(self) -> bool:
        log, f = self.log, self.f
        if log.size < 8 + _FOOTER_SIZE + 8:
            log.summary_problem = "file too short for a footer"
            return False
        f.seek(log.size - _FOOTER_SIZE - 8)
        tail = f.read(_FOOTER_SIZE + 8)
        opcode, length = _REC.unpack_from(tail)
        if opcode != Opcode.FOOTER or length != _FOOTER_LEN or tail[-8:] != MAGIC:
            log.summary_problem = ("no footer at the end of the file (cut short after the data"
                                   " section, or a corrupt footer)")
            return False
        summary_start, _offsets, summary_crc = struct.unpack_from("<QQI", tail, 9)
        if summary_start == 0:
            log.summary_problem = NO_SUMMARY
            return False
        footer_at = log.size - _FOOTER_SIZE - 8
        if not 8 <= summary_start <= footer_at:
            log.summary_problem = f"footer points to a summary at byte {summary_start}"
            return False
        f.seek(summary_start)
        blob = f.read(footer_at - summary_start)
        if summary_crc and zlib.crc32(tail[:9 + 16], zlib.crc32(blob)) != summary_crc:
            log.summary_problem = "summary section CRC mismatch"
            return False
        try:
            channels, schemas, indexes = self._parse_summary(blob)
        except Exception as exc:  # noqa: BLE001 - any parse failure means "no usable summary"
            log.summary_problem = f"summary section unreadable ({exc})"
            return False
        if not indexes or not channels:
            log.summary_problem = "the summary has no chunk indexes or channels"
            return False
        for ci in indexes:
            if ci.chunk_start_offset + ci.chunk_length > footer_at:
                log.summary_problem = "a chunk index points past the data section"
                return False
        log.schemas.update(schemas)
        for ch in channels.values():
            self._add_channel(ch)
        self._chunk_indexes = sorted(indexes, key=lambda c: c.chunk_start_offset)
        return True

    def _parse_summary(self, blob: bytes) -> tuple[
            dict[int, Channel], dict[int, Schema], list[ChunkIndex]]:
        channels: dict[int, Channel] = {}
        schemas: dict[int, Schema] = {}
        indexes: list[ChunkIndex] = []
        pos = 0
        while pos < len(blob):
            opcode, length = _REC.unpack_from(blob, pos)
            body = io.BytesIO(blob[pos + 9:pos + 9 + length])
            if pos + 9 + length > len(blob):
                raise ValueError(f"record at summary byte {pos} overruns the section")
            if opcode == Opcode.SCHEMA:
                s = _read_record(body, Schema)
                assert isinstance(s, Schema)
                schemas[s.id] = s
            elif opcode == Opcode.CHANNEL:
                c = _read_record(body, Channel)
                assert isinstance(c, Channel)
                channels[c.id] = c
            elif opcode == Opcode.CHUNK_INDEX:
                ci = _read_record(body, ChunkIndex)
                assert isinstance(ci, ChunkIndex)
                indexes.append(ci)
            elif opcode == Opcode.STATISTICS:
                st = _read_record(body, Statistics)
                assert isinstance(st, Statistics)
                self.log.statistics = st
            pos += 9 + length
        return channels, schemas, indexes

    # -- channels ---------------------------------------------------------------------------
    def _add_channel(self, ch: Channel) -> None:
        if ch.id in self._handlers:
            return
        self.log.channels[ch.id] = ch
        schema = self.log.schemas.get(ch.schema_id) if ch.schema_id else None
        self._handlers[ch.id] = self._on_channel(ch, schema)

    # -- indexed path -----------------------------------------------------------------------
    def _scan_indexed(self) -> None:
        wanted = {cid for cid, h in self._handlers.items() if h is not None}
        for ci in self._chunk_indexes:
            if ci.message_index_offsets and not wanted.intersection(ci.message_index_offsets):
                continue
            off = ci.chunk_start_offset
            self.f.seek(off)
            raw = self.f.read(ci.chunk_length)
            try:
                opcode, length = _REC.unpack_from(raw)
                if opcode != Opcode.CHUNK or 9 + length != ci.chunk_length:
                    raise ScanDamage(off, "the chunk index points at a record that is not the"
                                          " chunk it describes")
                self._chunk(memoryview(raw)[9:], off)
            except ScanDamage as dmg:
                self._damaged(dmg, ci)

    # -- linear path ------------------------------------------------------------------------
    def _scan_linear(self) -> None:
        f, log = self.f, self.log
        pos = 8
        f.seek(pos)
        crc = zlib.crc32(MAGIC)
        while True:
            head = f.read(9)
            if len(head) < 9:
                log.truncated_at = pos
                raise ScanDamage(pos, f"file cut short: it ends at byte {log.size} without a"
                                      " footer", truncated=True)
            opcode, length = _REC.unpack(head)
            if pos + 9 + length > log.size:
                log.truncated_at = pos
                rest = f.read()
                if opcode == Opcode.CHUNK and self.salvage:
                    self._partial_chunk(rest, pos)
                raise ScanDamage(pos, f"file cut short: the record at byte {pos} claims {length}"
                                      f" bytes but the file ends at byte {log.size} (or the"
                                      " record header is corrupt)", truncated=True)
            body = f.read(length)
            if opcode == Opcode.DATA_END:
                (want,) = struct.unpack_from("<I", body)
                if want and want != crc and not log.damage:
                    self._damaged(ScanDamage(pos, "data section CRC mismatch: a record outside"
                                                  " the chunks (schema, channel or index) is"
                                                  " corrupt"))
                self.data_end = pos
                break
            crc = zlib.crc32(body, zlib.crc32(head, crc))
            try:
                self._top_record(opcode, body, pos)
            except ScanDamage as dmg:
                self._damaged(dmg)
            if opcode == Opcode.FOOTER:
                break
            pos += 9 + length

    def _top_record(self, opcode: int, body: bytes, pos: int) -> None:
        if opcode == Opcode.CHUNK:
            self._chunk(memoryview(body), pos)
        elif opcode == Opcode.MESSAGE:
            self._message(body, 0, len(body), pos)
        elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
            self._meta(opcode, body, pos)

    def _meta(self, opcode: int, body: bytes | memoryview, pos: int) -> None:
        try:
            if opcode == Opcode.SCHEMA:
                s = _read_record(io.BytesIO(body), Schema)
                assert isinstance(s, Schema)
                self.log.schemas.setdefault(s.id, s)
            else:
                c = _read_record(io.BytesIO(body), Channel)
                assert isinstance(c, Channel)
                self._add_channel(c)
        except ScanDamage:
            raise
        except Exception as exc:  # noqa: BLE001 - struct.error, UnicodeDecodeError, ...
            raise ScanDamage(pos, f"unreadable {Opcode(opcode).name.lower()} record"
                                  f" ({exc})") from exc

    # -- chunks -----------------------------------------------------------------------------
    def _chunk(self, body: memoryview, off: int) -> None:
        """Decompress, CRC-check and walk one chunk (``body`` without opcode/length)."""
        try:
            start, end, usize, ucrc = _CHUNK_HEAD.unpack_from(body)
            (clen,) = struct.unpack_from("<I", body, 28)
            compression = bytes(body[32:32 + clen]).decode()
            (rlen,) = struct.unpack_from("<Q", body, 32 + clen)
        except (struct.error, UnicodeDecodeError) as exc:
            raise ScanDamage(off, f"chunk at byte {off}: unreadable chunk header") from exc
        data = body[40 + clen:40 + clen + rlen]
        if len(data) != rlen:
            raise ScanDamage(off, f"chunk at byte {off}: records overrun the chunk")
        what = f"chunk at byte {off} (log time {start}..{end} ns)"
        cap = budget.current()
        if usize > cap.chunk_bytes:
            raise ScanDamage(off, f"{what}: declares {usize} uncompressed bytes, more than the "
                                  f"{budget.format_size(cap.chunk_bytes)} a chunk may hold "
                                  f"under {cap.describe()} (a damaged header or a "
                                  "decompression bomb)")
        try:
            buf = _decompress(compression, bytes(data), usize)
        except Exception as exc:  # noqa: BLE001 - ZstdError, lz4 RuntimeError, ...
            raise ScanDamage(off, f"{what}: {compression or 'uncompressed'} data do not"
                                  f" decompress ({type(exc).__name__}: {exc})") from exc
        if len(buf) != usize:
            raise ScanDamage(off, f"{what}: decompressed to {len(buf)} bytes, expected {usize}")
        if ucrc and zlib.crc32(buf) != ucrc:
            raise ScanDamage(off, f"{what}: CRC mismatch (the data are corrupt)")
        self.log.chunks += 1
        self._walk(buf, off, complete=True)

    def _walk(self, buf: bytes, off: int, complete: bool) -> int:
        """Walk the records of a decompressed chunk; returns the messages handed on."""
        n = 0
        pos = 0
        size = len(buf)
        unpack_rec = _REC.unpack_from
        while pos < size:
            if pos + 9 > size:
                if complete:
                    raise ScanDamage(off, f"chunk at byte {off}: record overruns the chunk")
                break
            opcode, length = unpack_rec(buf, pos)
            stop = pos + 9 + length
            if stop > size:
                if complete:
                    raise ScanDamage(off, f"chunk at byte {off}: record overruns the chunk")
                break
            if opcode == Opcode.MESSAGE:
                n += self._message(buf, pos + 9, stop, off)
            elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
                self._meta(opcode, buf[pos + 9:stop], off)
            pos = stop
        return n

    def _message(self, buf: bytes, start: int, stop: int, off: int) -> int:
        cid, _seq, log_time, pub_time = _MSG.unpack_from(buf, start)
        try:
            handler = self._handlers[cid]
        except KeyError:
            raise ScanDamage(off, f"message of unknown channel id {cid} at/in the record at"
                                  f" byte {off}") from None
        self.log.messages += 1
        if handler is None:
            return 0
        handler(log_time, pub_time, buf[start + 22:stop], off)
        return 1

    def _partial_chunk(self, rest: bytes, off: int) -> None:
        """Salvage the complete messages of a chunk the file ends inside."""
        body = rest
        try:
            _s, _e, _usize, _ucrc = _CHUNK_HEAD.unpack_from(body)
            (clen,) = struct.unpack_from("<I", body, 28)
            compression = bytes(body[32:32 + clen]).decode()
            data = body[40 + clen:]
            if compression == "zstd":
                import zstandard

                with zstandard.ZstdDecompressor().stream_reader(bytes(data)) as r:
                    # a broken tail: at most one chunk's worth
                    buf = r.read(budget.current().chunk_bytes)
            elif compression == "":
                buf = bytes(data)
            else:
                return
        except Exception:  # noqa: BLE001 - best effort on a broken tail
            return
        try:
            self.log.recovered_partial = self._walk(buf, off, complete=False)
        except ScanDamage:
            return

    def _damaged(self, dmg: ScanDamage, ci: ChunkIndex | None = None) -> None:
        if not self.salvage:
            raise dmg
        self.log.damage.append(dmg)


# the most bytes one chunk may decompress to (writers use 1-64 MiB; 256 MiB at the default
# memory budget) is :attr:`pipelines.recordings.budget.MemoryBudget.chunk_bytes`: more is a
# damaged header or a decompression bomb, and is never allocated


def _decompress(compression: str, data: bytes, usize: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=usize)
    if compression == "lz4":
        import lz4.frame

        d = lz4.frame.LZ4FrameDecompressor()
        out = d.decompress(data, max_length=usize + 1)
        if len(out) > usize:
            raise ValueError(f"inflates to more than the {usize} bytes it declares")
        return bytes(out)
    raise ValueError(f"unknown compression {compression!r}")
