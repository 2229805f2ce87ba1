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
CAN_FD_MESSAGE_64       101    dlc (1), valid (2), id (4), flags (12: remote 0x10, EDL 0x1000,
                               BRS 0x2000, ESI 0x4000)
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
from types import ModuleType
from typing import IO, Any

import numpy as np

from pipelines.recordings import budget
from pipelines.recordings.io.frames import FrameTable, RecordingError

from . import _layout
from ._base import CanLogReader
from ._layout import DLC2LEN, F_BRS, F_ERROR, F_ESI, F_EXT, F_FD, F_REMOTE

FILE_HEADER = struct.Struct("<4sLBBBBBBBBQQLL8H8H")
OBJ_BASE = struct.Struct("<4sHHLL")
CONTAINER = struct.Struct("<H6xL4x")
LOG_CONTAINER = 10
#: Largest object accepted inside a container stream.
MAX_OBJECT = 1 << 24
#: Largest top-level object (a log container) accepted.
MAX_CONTAINER = 1 << 26
#: the longest BLF file header accepted, bytes (144 in every file seen)
MAX_HEADER = 4096
#: Decompressed bytes gathered before a scan.
SCAN_BYTES = 8 << 20
#: Smallest object that yields a frame (base header 16 + v1 header 16 + 16 bytes).
MIN_FRAME_OBJECT = 48
#: Read the object stream with :func:`scan_runs` first (False: the compiled scanner only;
#: the tests compare the two).
VECTORISED = True
#: :func:`scan_runs` hands over to the compiled scanner when, after this many runs, a run
#: holds fewer objects than this on average (a stream of mixed object sizes).
SHORT_RUNS = 64
#: Bytes after an object's base and object headers that each frame type needs (as checked by
#: the compiled scanner): CAN_MESSAGE(2), CAN_ERROR_EXT, CAN_FD_MESSAGE, CAN_FD_MESSAGE_64.
_FRAME_BODY = {1: 16, 86: 16, 73: 32, 100: 84, 101: 40}
_BASE_HEADER = struct.Struct("<HHLL")  # after "LOBJ": header size, version, object size, type


_isal: Any
try:  # ISA-L's inflate (python-isal, which asammdf brings): 1.7x zlib's speed
    from isal import isal_zlib as _isal
except ImportError:  # pragma: no cover - depends on the environment
    _isal = None


# the most bytes one log container may inflate to (vendor loggers write 128 KiB; 64 MiB at
# the default memory budget) is :attr:`pipelines.recordings.budget.MemoryBudget.
# container_bytes`: more is a damaged header or a decompression bomb, and is never allocated


def inflate(payload: bytes, usize: int) -> bytes:
    """``zlib.decompress(payload)`` of a log container that declares ``usize`` uncompressed
    bytes, never producing more than that (a container that would is refused: a
    decompression bomb cannot fill memory), with ISA-L when it is installed.

    zlib stays the reference: ISA-L's output is used only when it is exactly as long as
    the container says; otherwise, and when ISA-L fails, zlib decompresses (and raises
    its own ``zlib.error``, with its message).

    Raises
    ------
    zlib.error
        The data do not decompress, or declare or hold more than the memory budget's
        container cap (:mod:`pipelines.recordings.budget`) or ``usize`` bytes.
    """
    cap = budget.current()
    if not 0 <= usize <= cap.container_bytes:
        raise zlib.error(f"declares {usize} uncompressed bytes, more than the "
                         f"{budget.format_size(cap.container_bytes)} a log container may hold "
                         f"under {cap.describe()}")
    if _isal is not None:
        try:
            d = _isal.decompressobj()
            got = d.decompress(payload, usize + 1)
        except Exception:  # noqa: BLE001 - zlib gives the error of record below
            got = None
        if got is not None and len(got) == usize:
            return bytes(got)
    dz = zlib.decompressobj()
    out = dz.decompress(payload, usize + 1)
    if len(out) > usize or dz.unconsumed_tail:
        # more than declared: inflate on without keeping it (bounded), so that a damaged
        # stream still gets zlib's own error; a stream that really holds more is refused
        total = len(out)
        tail = dz.unconsumed_tail
        while tail and total <= 8 * cap.container_bytes:
            total += len(dz.decompress(tail, 1 << 20))
            tail = dz.unconsumed_tail
        if not tail:
            dz.flush()
        raise zlib.error(f"inflates to more than the {usize} bytes it declares (a "
                         "decompression bomb?)")
    if not dz.eof:  # as zlib.decompress says it
        raise zlib.error("Error -5 while decompressing data: incomplete or truncated stream")
    return out


def _compiled() -> ModuleType:
    """The numba scanner (imported, and its cached machine code loaded, on first use)."""
    from . import _blf_compiled

    return _blf_compiled


def scan_runs(buf: bytes, pos: int, ts: np.ndarray, chan: np.ndarray, ident: np.ndarray,
              flags: np.ndarray, dlc: np.ndarray, data: np.ndarray
              ) -> tuple[int, int, int, int]:
    """Scan complete objects from ``pos`` run by run, vectorised.

    A run is a sequence of back-to-back objects with the same 16-byte base header (signature,
    header size and version, object size, type): an array view at the object size's stride,
    decoded with a few NumPy operations. Between runs the next object is looked for as the
    compiled scanner does (up to 4 padding bytes). Outputs are written from row 0 exactly as
    :func:`pipelines.recordings.io.can._blf_compiled.scan` writes them; ``data`` may have 8
    columns (classic frames) instead of 64.

    Returns
    -------
    frames, pos, status, skipped : int, int, int, int
        Status 0: every complete object was read and ``pos`` is the start of the incomplete
        rest (the compiled scanner's status 0). 1: the stream is damaged at ``pos``, or made
        of short runs, or holds an object this path does not decode the same way (an FD-64
        payload running past its object): the compiled scanner carries on from ``pos``, and
        says where the damage is. 2: a run of CAN FD frames starts at ``pos`` and ``data``
        has 8 columns: call again with 64.
    """
    size = len(buf)
    n = 0
    skipped = 0
    runs = 0
    while True:
        if pos + 16 > size:
            return n, pos, 0, skipped
        k = buf.find(b"LOBJ", pos, min(pos + 5, size - 3) + 3)
        if k < 0:
            return n, pos, 1, skipped
        pos = k
        if pos + 16 > size:
            return n, pos, 0, skipped
        hsize, hver, osize, otype = _BASE_HEADER.unpack_from(buf, pos + 4)
        if osize < 16 or osize < hsize or osize > MAX_OBJECT:
            return n, pos, 1, skipped
        if pos + osize > size:
            return n, pos, 0, skipped
        if runs >= SHORT_RUNS and n + skipped < SHORT_RUNS * runs:
            return n, pos, 1, skipped
        runs += 1
        length = _run_length(buf, pos, osize, (size - pos) // osize)
        end = pos + length * osize
        hoff = 32 if hver == 1 else 40 if hver == 2 else 0
        need = _FRAME_BODY.get(otype)
        if hoff == 0 or need is None:  # another header version or object type: skipped
            skipped += length
            pos = end
            continue
        if hoff + need > osize:  # the object is too small for its header or its type
            return n, pos, 1, skipped
        if otype in (100, 101) and data.shape[1] < 64:
            return n, pos, 2, skipped
        got = _decode_run(buf, pos, length, osize, hsize, otype, hoff,
                          (ts, chan, ident, flags, dlc, data), n)
        if not got:
            return n, pos, 1, skipped
        n += length
        pos = end


def _wide(data: np.ndarray, n: int) -> np.ndarray:
    """``data`` with 64 payload columns (its first ``n`` rows copied)."""
    if data.shape[1] >= 64:
        return data
    wide = np.zeros((data.shape[0], 64), np.uint8)
    wide[:n, :data.shape[1]] = data[:n]
    return wide


def _run_length(buf: bytes, pos: int, osize: int, rows: int) -> int:
    """Objects from ``pos`` on, at a stride of ``osize``, whose base header equals the first
    one's (at most ``rows``), compared in growing windows."""
    head = np.ndarray((rows, 2), "<u8", buffer=buf, offset=pos, strides=(osize, 8))
    first0, first1 = head[0, 0], head[0, 1]
    done = 0
    window = 256
    while done < rows:
        stop = min(rows, done + window)
        same = (head[done:stop, 0] == first0) & (head[done:stop, 1] == first1)
        if not same.all():
            return done + int(np.argmin(same))
        done = stop
        window *= 4
    return rows


def _decode_run(buf: bytes, pos: int, length: int, osize: int, hsize: int, otype: int,
                hoff: int, out: tuple[np.ndarray, ...], n: int) -> bool:
    """Decode ``length`` frames of one type from ``pos`` into rows ``n:`` of ``out``.

    False (nothing written that counts) for an FD-64 payload that would run past its object.
    """
    ts, chan, ident, flags, dlc, data = out

    def col(dtype: str, off: int) -> np.ndarray[Any, Any]:
        return np.ndarray((length,), dtype, buffer=buf, offset=pos + off, strides=(osize,))

    def window(off: int, width: int) -> np.ndarray[Any, Any]:
        return np.ndarray((length, width), np.uint8, buffer=buf, offset=pos + off,
                          strides=(osize, 1))

    p = hoff
    rows = slice(n, n + length)
    if otype == 101:
        valid = col("u1", p + 2).astype(np.int64)
        ext_off = col("u1", p + 35).astype(np.int64)
        lim = np.where(ext_off != 0, ext_off, osize) - hsize - 40
        m = np.maximum(np.minimum(np.minimum(valid, lim), 64), 0)
        width = min(64, osize - p - 40)
        top = int(m.max()) if length else 0
        if top > width:
            return False
        if top:
            keep = np.arange(top) < m[:, None]
            data[rows, :top] = np.where(keep, window(p + 40, top), 0)
        f64 = col("<u4", p + 12)
        fl = (np.where(f64 & 0x0010, F_REMOTE, 0) | np.where(f64 & 0x1000, F_FD, 0)
              | np.where(f64 & 0x2000, F_BRS, 0) | np.where(f64 & 0x4000, F_ESI, 0))
        chan[rows] = col("u1", p)
        dlc[rows] = DLC2LEN[col("u1", p + 1) & 15]
        cid = col("<u4", p + 4)
    elif otype == 73:
        cid = col("<u4", p + 16)
        fl = np.full(length, F_ERROR)
        d = col("u1", p + 10)
        chan[rows] = col("<u2", p)
        dlc[rows] = d
        keep = np.arange(8) < np.minimum(d, 8)[:, None]
        data[rows, :8] = np.where(keep, window(p + 24, 8), 0)
    else:
        cid = col("<u4", p + 4)
        fl = np.where(col("u1", p + 2) & 0x80, F_REMOTE, 0)
        chan[rows] = col("<u2", p)
        if otype == 100:
            fdf = col("u1", p + 13)
            fl |= (np.where(fdf & 1, F_FD, 0) | np.where(fdf & 2, F_BRS, 0)
                   | np.where(fdf & 4, F_ESI, 0))
            dlc[rows] = DLC2LEN[col("u1", p + 3) & 15]
            valid = np.minimum(col("u1", p + 14), 64)
            keep = np.arange(64) < valid[:, None]
            data[rows] = np.where(keep, window(p + 20, 64), 0)
        else:  # CAN_MESSAGE, CAN_MESSAGE2
            dlc[rows] = col("u1", p + 3)
            data[rows, :8] = window(p + 8, 8)
    fl = fl | np.where(cid & 0x80000000, F_EXT, 0)
    t = col("<i8", 24)
    ts[rows] = np.where(col("<u4", 16) == 1, t * 10000, t)
    ident[rows] = cid & 0x1FFFFFFF
    flags[rows] = fl
    return True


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
    #: decompressed bytes gathered before a scan (a followed file: 1, every container)
    scan_bytes = SCAN_BYTES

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
        if not FILE_HEADER.size <= int(hdr[1]) <= MAX_HEADER:
            # a header size of 0xFFFFFFFF read past the whole file and gave "0 samples"
            raise RecordingError(
                f"{self.path}: damaged BLF file header: it says the header is {int(hdr[1])} "
                f"bytes long (a BLF header is {FILE_HEADER.size} to {MAX_HEADER}; vendor "
                "tools write 144)")
        header_size = int(hdr[1])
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
        max_container = budget.current().container_bytes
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
            if sig != b"LOBJ" or osize < 32 or osize > max_container:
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
                        got = (zlib.decompressobj().decompress(part, min(usize, max_container))
                               if method == 2 else part)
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
                        got = inflate(payload, usize)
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
            if self._stream_size >= self.scan_bytes:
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
        # 8 payload columns while the frames are classic ones (64 are 8x the memory to touch)
        ts, chan, _coff, ident, flags, dlc, data = _layout.new_outputs(
            cap, width=8 if VECTORISED else 64)
        pos = 0
        kern = None
        if self._resync and b.size:
            kern = _compiled()
            k = kern.resync(b, 0)
            if k < 0:
                k = max(b.size - 15, 0)
            pos = k
            self._resync = False
        n = 0
        status = 1
        while VECTORISED:
            m, pos, status, skipped = scan_runs(buf, pos, ts[n:], chan[n:], ident[n:],
                                                flags[n:], dlc[n:], data[n:])
            n += m
            self.report.skipped_lines += skipped
            if status != 2:
                break
            data = _wide(data, n)
        if status != 0:
            data = _wide(data, n)
        while status != 0:
            kern = kern or _compiled()
            m, pos, status, skipped = kern.scan(b, pos, ts[n:], chan[n:], ident[n:],
                                                flags[n:], dlc[n:], data[n:])
            n += m
            self.report.skipped_lines += skipped
            if status == 0:
                break
            where = self._container_of(pos)
            self._damage(f"damaged object at byte {pos} of the object stream (log container "
                         f"at byte {where})")
            self.report.garbled.append((where, b[pos:pos + 16].tobytes().hex()))
            k = kern.resync(b, pos + 1)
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
