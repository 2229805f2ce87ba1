"""Vector Binary Logging Format (``.blf``), with a compiled object scanner.

Layout (as python-can's ``can/io/blf.py`` reads and writes it): a file header ("LOGG", header
size, ..., file size, uncompressed size, object count, start and stop time as SYSTEMTIME in
UTC), then objects, each with a base header ("LOBJ", header size, header version, object size,
object type) and padding to 4 bytes. Top-level objects are LOG_CONTAINERs (type 10: a 16-byte
container header with the compression method, 0 none or 2 zlib, then the data); decompressed
and concatenated, the containers form one stream of objects (an object may straddle two
containers). In that stream this module reads

======================  =====  ====================================================
CAN_MESSAGE             1      channel, flags (0x80 remote, 0x01 Tx), dlc, id, 8 bytes
CAN_MESSAGE2            86     same first 16 bytes
CAN_ERROR_EXT           73     error frame: channel, dlc (offset 10), id (16), data (24)
CAN_FD_MESSAGE          100    ..., fd flags (13: EDL 1, BRS 2, ESI 4), valid bytes (14), data (20)
CAN_FD_MESSAGE_64       101    dlc (1), valid (2), id (4), flags (12: remote 0x10, EDL 0x1000)
======================  =====  ====================================================

and skips every other object type by its size. Object timestamps are in 10 us when the object
header's flags are 1, else in ns; the file header's start time makes them absolute (UTC).
The id's bit 31 marks a 29-bit id. BLF channels are 1-based; they are named by the 0-based
number python-can gives (``"0"`` for BLF channel 1).

Damage, which python-can meets by looping forever (an object size of 0), raising
``zlib.error`` or stopping silently (a file cut short), is reported here: an object size below
its header or above 16 MiB, a missing "LOBJ" signature, or an object too small for its type
stops the scan with the offset; a container that does not decompress is named by its file
offset; a file that ends inside a container (or is shorter than its header says) is
truncated. With ``salvage=True`` the scanner resynchronises on the next valid object header,
skips a bad container, and decodes what the partial last container holds.
"""

from __future__ import annotations

import bisect
import calendar
import datetime
import struct
import zlib
from collections.abc import Iterator
from typing import IO

import numpy as np
from numba import njit

from pipelines.recordings.io.frames import FrameTable, RecordingError

from . import _scan
from ._base import CanLogReader
from ._scan import F_ERROR, F_EXT, F_FD, F_REMOTE

FILE_HEADER = struct.Struct("<4sLBBBBBBBBQQLL8H8H")
OBJ_BASE = struct.Struct("<4sHHLL")
CONTAINER = struct.Struct("<H6xL4x")
LOG_CONTAINER = 10
#: Largest object accepted inside a container stream.
MAX_OBJECT = 1 << 24
#: Largest top-level object (a log container) accepted.
MAX_CONTAINER = 1 << 26
#: Decompressed bytes gathered before a scan.
SCAN_BYTES = 8 << 20
#: Smallest object that yields a frame (base header 16 + v1 header 16 + 16 bytes).
MIN_FRAME_OBJECT = 48


@njit(cache=True, inline="always")
def _u16(b: np.ndarray, p: int) -> int:
    return int(np.int64(b[p]) | (np.int64(b[p + 1]) << 8))


@njit(cache=True, inline="always")
def _u32(b: np.ndarray, p: int) -> int:
    return int(np.int64(b[p]) | (np.int64(b[p + 1]) << 8) | (np.int64(b[p + 2]) << 16)
               | (np.int64(b[p + 3]) << 24))


@njit(cache=True, inline="always")
def _i64(b: np.ndarray, p: int) -> int:
    return _u32(b, p) | (_u32(b, p + 4) << 32)


@njit(cache=True, inline="always")
def _is_lobj(b: np.ndarray, k: int) -> bool:
    return b[k] == 76 and b[k + 1] == 79 and b[k + 2] == 66 and b[k + 3] == 74


@njit(cache=True)
def resync(b: np.ndarray, pos: int) -> int:
    """First plausible object header at or after ``pos`` (-1 if none)."""
    size = b.size
    for k in range(pos, size - 15):
        if _is_lobj(b, k):
            hsize = _u16(b, k + 4)
            hver = _u16(b, k + 6)
            osize = _u32(b, k + 8)
            if (hver == 1 and hsize == 32) or (hver == 2 and hsize == 40):
                if hsize <= osize <= MAX_OBJECT:
                    return k
    return -1


@njit(cache=True)
def scan(b: np.ndarray, pos: int, ts: np.ndarray, chan: np.ndarray, ident: np.ndarray,
         flags: np.ndarray, dlc: np.ndarray, data: np.ndarray
         ) -> tuple[int, int, int, int]:
    """Scan complete objects from ``pos``.

    Returns ``(frames, pos, status, skipped)``: status 0 means every complete object was read
    and ``pos`` is the start of the incomplete rest; 1 means a damaged object at ``pos``.
    """
    n = 0
    skipped = 0
    size = b.size
    while True:
        if pos + 16 > size:
            return n, pos, 0, skipped
        found = -1
        for k in range(pos, min(pos + 5, size - 3)):
            if _is_lobj(b, k):
                found = k
                break
        if found < 0:
            return n, pos, 1, skipped
        pos = found
        if pos + 16 > size:
            return n, pos, 0, skipped
        hsize = _u16(b, pos + 4)
        hver = _u16(b, pos + 6)
        osize = _u32(b, pos + 8)
        otype = _u32(b, pos + 12)
        if osize < 16 or osize < hsize or osize > MAX_OBJECT:
            return n, pos, 1, skipped
        nxt = pos + osize
        if nxt > size:
            return n, pos, 0, skipped
        p = pos + 16
        if hver == 1:
            p_end = p + 16
        elif hver == 2:
            p_end = p + 24
        else:
            skipped += 1
            pos = nxt
            continue
        if p_end > nxt:
            return n, pos, 1, skipped
        oflags = _u32(b, p)
        t = _i64(b, p + 8)
        p = p_end
        tns = t * 10000 if oflags == 1 else t
        if otype == 1 or otype == 86:  # CAN_MESSAGE, CAN_MESSAGE2
            if p + 16 > nxt:
                return n, pos, 1, skipped
            cid = _u32(b, p + 4)
            fl = F_EXT if cid & 0x80000000 else 0
            if b[p + 2] & 0x80:
                fl |= F_REMOTE
            chan[n] = _u16(b, p)
            dlc[n] = b[p + 3]
            for k in range(8):
                data[n, k] = b[p + 8 + k]
        elif otype == 73:  # CAN_ERROR_EXT
            if p + 32 > nxt:
                return n, pos, 1, skipped
            cid = _u32(b, p + 16)
            fl = F_ERROR | (F_EXT if cid & 0x80000000 else 0)
            chan[n] = _u16(b, p)
            d = b[p + 10]
            dlc[n] = d
            for k in range(min(d, 8)):
                data[n, k] = b[p + 24 + k]
        elif otype == 100:  # CAN_FD_MESSAGE
            if p + 84 > nxt:
                return n, pos, 1, skipped
            cid = _u32(b, p + 4)
            fl = F_EXT if cid & 0x80000000 else 0
            if b[p + 2] & 0x80:
                fl |= F_REMOTE
            fdf = b[p + 13]
            if fdf & 1:
                fl |= F_FD
            chan[n] = _u16(b, p)
            dlc[n] = _scan.DLC2LEN[b[p + 3] & 15]
            valid = min(b[p + 14], 64)
            for k in range(valid):
                data[n, k] = b[p + 20 + k]
        elif otype == 101:  # CAN_FD_MESSAGE_64
            if p + 40 > nxt:
                return n, pos, 1, skipped
            cid = _u32(b, p + 4)
            fl = F_EXT if cid & 0x80000000 else 0
            f64 = _u32(b, p + 12)
            if f64 & 0x0010:
                fl |= F_REMOTE
            if f64 & 0x1000:
                fl |= F_FD
            chan[n] = b[p]
            dlc[n] = _scan.DLC2LEN[b[p + 1] & 15]
            valid = b[p + 2]
            ext_off = b[p + 35]
            lim = (ext_off if ext_off else osize) - hsize - 40
            m = min(valid, lim, 64)
            for k in range(max(m, 0)):
                data[n, k] = b[p + 40 + k]
        else:
            skipped += 1
            pos = nxt
            continue
        ts[n] = tns
        ident[n] = cid & 0x1FFFFFFF
        flags[n] = fl
        n += 1
        pos = nxt


def systemtime_ns(st: tuple[int, ...]) -> int | None:
    """SYSTEMTIME (year, month, weekday, day, hour, minute, second, ms), UTC, in ns."""
    try:
        dt = datetime.datetime(st[0], st[1], st[3], st[4], st[5], st[6],
                               tzinfo=datetime.UTC)
    except ValueError:
        return None
    return (calendar.timegm(dt.utctimetuple()) * 1000 + st[7]) * 1_000_000


class BLFReader(CanLogReader):
    """Reader of Vector BLF files (see the module docstring)."""

    format_name = "BLF"

    def _blocks(self) -> Iterator[FrameTable]:
        with self._open_binary() as f:
            yield from self._read(f)

    # -- file level ------------------------------------------------------------------------
    def _read(self, f: IO[bytes]) -> Iterator[FrameTable]:
        head = f.read(FILE_HEADER.size)
        if len(head) < FILE_HEADER.size or head[:4] != b"LOGG":
            raise RecordingError(
                f"{self.path}: not a BLF file (no \"LOGG\" signature at byte 0"
                f"{'; the file is shorter than a BLF header' if len(head) < 72 else ''})")
        hdr = FILE_HEADER.unpack(head)
        header_size = max(int(hdr[1]), FILE_HEADER.size)
        self._file_size = int(hdr[10])
        self._object_count = int(hdr[12])
        start = systemtime_ns(tuple(hdr[14:22]))
        if start:
            self.absolute = True
            self.report.start_time_ns = start
        self._start = start or 0
        f.read(header_size - FILE_HEADER.size)
        self._stream: list[bytes] = []
        self._stream_size = 0
        self._tail = b""
        self._map: list[tuple[int, int]] = []  # (stream offset, container file offset)
        self._resync = False
        off = header_size
        while True:
            base = f.read(OBJ_BASE.size)
            if not base:
                break
            if len(base) < OBJ_BASE.size:
                self.report.truncated_at = off
                yield from self._flush(final=True)
                self._damage(f"file ends at byte {off + len(base)} inside an object header "
                             f"that starts at byte {off} (cut short)")
                return
            sig, _hsize, _hver, osize, otype = OBJ_BASE.unpack(base)
            if sig != b"LOBJ" or osize < 32 or osize > MAX_CONTAINER:
                what = ("no \"LOBJ\" object signature" if sig != b"LOBJ"
                        else f"impossible object size {osize}")
                yield from self._flush(final=True)
                self._damage(f"{what} at byte {off}")
                self.report.garbled.append((off, base.hex()))
                nxt = self._find_container(f, off + 1)
                if nxt is None:
                    return
                off = nxt
                self._resync = True
                continue
            body = f.read(osize - OBJ_BASE.size)
            if len(body) < osize - OBJ_BASE.size:
                end = off + OBJ_BASE.size + len(body)
                self.report.truncated_at = off
                lost = "its objects"
                if otype == LOG_CONTAINER and len(body) > CONTAINER.size:
                    method, usize = CONTAINER.unpack_from(body)
                    part = body[CONTAINER.size:]
                    try:
                        got = zlib.decompressobj().decompress(part) if method == 2 else part
                    except zlib.error:
                        got = b""
                    self._append(got, off)
                    lost = f"{usize - len(got)} of its {usize} uncompressed bytes"
                before = self.report.frames
                yield from self._flush(final=True)
                self._damage(f"file ends at byte {end} inside the log container that starts "
                             f"at byte {off} ({osize} bytes; cut short): {lost} lost, "
                             f"{self.report.frames} frames read"
                             + (f" ({self.report.frames - before} from the partial container)"
                                if self.report.frames > before else ""))
                return
            f.read(osize % 4)
            if otype == LOG_CONTAINER:
                method, usize = CONTAINER.unpack_from(body)
                payload = body[CONTAINER.size:]
                try:
                    if method == 2:
                        got = zlib.decompress(payload)
                    elif method == 0:
                        got = payload
                    else:
                        raise zlib.error(f"unknown compression method {method}")
                except zlib.error as exc:
                    yield from self._flush(final=True)
                    self._damage(f"log container at byte {off} ({osize} bytes, {usize} "
                                 f"uncompressed, up to {usize // MIN_FRAME_OBJECT} frames) "
                                 f"does not decompress ({exc}): damaged file")
                    self.report.garbled.append((off, f"log container of {osize} bytes lost"))
                    self._resync = True
                else:
                    self._append(got, off)
            else:
                self.report.skipped_lines += 1
            off += osize + osize % 4
            if self._stream_size >= SCAN_BYTES:
                yield from self._flush()
        yield from self._flush(eof=True)
        if self._file_size > off and not self.path.lower().endswith(".gz"):
            self.report.truncated_at = off
            self._damage(f"file is {off} bytes but its header says {self._file_size} "
                         f"(cut short at a container boundary)")

    def _find_container(self, f: IO[bytes], start: int) -> int | None:
        """Offset of the next plausible log container at or after ``start`` (salvage)."""
        f.seek(start)
        pos = start
        prev = b""
        while True:
            chunk = f.read(1 << 20)
            if not chunk:
                return None
            buf = prev + chunk
            k = buf.find(b"LOBJ")
            while k >= 0:
                if k + 16 <= len(buf):
                    _s, _h, _v, osize, otype = OBJ_BASE.unpack_from(buf, k)
                    if otype == LOG_CONTAINER and 32 <= osize <= MAX_CONTAINER:
                        at = pos - len(prev) + k
                        f.seek(at)
                        return at
                k = buf.find(b"LOBJ", k + 1)
            prev = buf[-16:]
            pos += len(chunk)

    # -- object stream -----------------------------------------------------------------------
    def _append(self, got: bytes, off: int) -> None:
        self._map.append((len(self._tail) + self._stream_size, off))
        self._stream.append(got)
        self._stream_size += len(got)

    def _container_of(self, pos: int) -> int:
        k = bisect.bisect_right([m[0] for m in self._map], pos) - 1
        return self._map[max(k, 0)][1] if self._map else -1

    def _flush(self, final: bool = False, eof: bool = False) -> Iterator[FrameTable]:
        """Scan the gathered stream; keep the incomplete last object unless ``final``.

        ``final`` drops it (the stream breaks: damage already described); ``eof`` reports it.
        """
        buf = self._tail + b"".join(self._stream) if self._stream else self._tail
        self._stream = []
        self._stream_size = 0
        b = np.frombuffer(buf, np.uint8)
        cap = b.size // MIN_FRAME_OBJECT + 1
        ts, chan, _coff, ident, flags, dlc, data = _scan.new_outputs(cap)
        pos = 0
        if self._resync and b.size:
            k = resync(b, 0)
            if k < 0:
                k = max(b.size - 15, 0)
            pos = k
            self._resync = False
        n = 0
        while True:
            m, pos, status, skipped = scan(b, pos, ts[n:], chan[n:], ident[n:], flags[n:],
                                           dlc[n:], data[n:])
            n += m
            self.report.skipped_lines += skipped
            if status == 0:
                break
            where = self._container_of(pos)
            self._damage(f"damaged object at byte {pos} of the object stream (log container "
                         f"at byte {where})")
            self.report.garbled.append((where, b[pos:pos + 16].tobytes().hex()))
            k = resync(b, pos + 1)
            if k < 0:
                pos = max(b.size - 15, pos + 1)
                self._resync = True
                break
            pos = k
        rest = buf[pos:]
        if final or eof:
            if eof and rest.strip(b"\0"):
                self.report.truncated_at = self._container_of(pos)
                self._damage(f"object stream ends inside an object ({len(rest)} bytes left "
                             f"of the log container at byte {self._container_of(pos)})")
            rest = b""
            self._map = []
        else:
            keep = [(s - pos, o) for s, o in self._map if s > pos]
            self._map = [(0, self._container_of(pos))] + keep
        self._tail = rest
        if n:
            start = self._start

            def name_of(key: int, row: int) -> str:
                return str(key - 1)

            idx = self._channel_index(chan[:n], name_of)
            if start:
                ts[:n] += start
            yield self._table(n, ts, idx, ident, flags, dlc, data)
