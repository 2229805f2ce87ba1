"""Vector ASCII logs (``.asc``), compiled line scanner; python-can's ``ASCReader`` is the model.

Header lines (before the first event): ``date <weekday> <month> <day> <time> <year>``,
``base hex|dec  timestamps absolute|relative``, ``[no] internal events logged``, then
``Begin Triggerblock <date>``. Frame lines::

    0.012345 1  18FEF100x       Rx   d 8 01 02 03 04 05 06 07 08  [Length = ... ID = ...]
    0.012345 2  123             Tx   r 4
    0.012345 1  ErrorFrame
    0.012345 CANFD   1 Rx  18FEF100x  [name]  1 0 d 12 01 02 ... 0 0 3000 0 0 0 0 0
    0.012345 CANFD   1 Rx  ErrorFrame ...

Ids and data are in the header's base; an id ending in ``x`` is 29-bit. Channels are 1-based
and named by python-can's 0-based number. ``timestamps relative`` (each time relative to the
previous event) is summed up here; python-can ignores it. Negative timestamps are kept (python-
can drops the line). Comments (``//``), header and trigger-block lines and events that are no
frames (``Start of measurement``, ``1 Statistic: ...``, ``CAN 1 Status: ...``, ``J1939TP``...)
are counted as skipped; a line that looks like a frame but does not parse (bad id, missing
bytes, a line cut short) or fits no known form is garbled (python-can skips it silently).

The times are relative to the first trigger block's date (else the ``date`` line), which makes
the table absolute. ASC dates carry no time zone: they are the logging PC's wall clock, read
locale-independently by :mod:`.asc_date` and kept as written (ingest's time zone places them
in UTC). A date that is not understood is an error naming its line (``salvage``: the times
stay relative).

``CANFD`` lines: the ``<flags>`` column (hex, after the data, the duration and the length)
decides: 0x1000 (EDL) a CAN FD frame, 0x10 a remote frame; a classic frame logged on an FD
channel has EDL clear and is a classic frame (python-can marks every CANFD line as FD and a
data length of 0 as remote). BRS and ESI are the columns after the id (or symbolic name).
Lines without the flags column are read as python-can reads them.
"""

from __future__ import annotations

import calendar
import re
from collections.abc import Iterator

import numpy as np
from numba import njit

from pipelines.recordings.io.frames import FrameTable

from . import _scan
from ._base import ScanOutputs, TextLogReader
from ._scan import F_BRS, F_ERROR, F_ESI, F_EXT, F_FD, F_REMOTE, parse_num, skip_ws, tok_end
from .asc_date import EXPECTED, parse_asc_date

KW_CANFD = np.frombuffer(b"canfd", np.uint8).copy()
KW_ERROR = np.frombuffer(b"errorframe", np.uint8).copy()
KW_RX = np.frombuffer(b"rx", np.uint8).copy()
KW_TX = np.frombuffer(b"tx", np.uint8).copy()
#: First words of header/structure lines that are skipped.
KW_DATE = np.frombuffer(b"date", np.uint8).copy()
KW_BASE = np.frombuffer(b"base", np.uint8).copy()
KW_INTERNAL = np.frombuffer(b"internal", np.uint8).copy()
KW_NO = np.frombuffer(b"no", np.uint8).copy()
KW_BEGIN = np.frombuffer(b"begin", np.uint8).copy()
KW_END = np.frombuffer(b"end", np.uint8).copy()

_HEADER_SCAN = 1 << 16


@njit(cache=True)
def _num(b: np.ndarray, s: int, e: int, base: int) -> tuple[int, bool]:
    if base == 16:
        return _scan.parse_hex(b, s, e)
    return _scan.parse_dec(b, s, e)


@njit(cache=True)
def _ident(b: np.ndarray, s: int, e: int, base: int) -> tuple[int, int, bool]:
    """(id, flags, ok) from an id token with an optional trailing x (29-bit)."""
    fl = 0
    if e - s > 1 and (b[e - 1] == 120 or b[e - 1] == 88):
        fl = F_EXT
        e -= 1
    v, ok = _num(b, s, e, base)
    if ok and v > 0x1FFFFFFF:
        ok = False
    return v, fl, ok


@njit(cache=True)
def _data(b: np.ndarray, i: int, e: int, count: int, base: int, data: np.ndarray,
          row: int) -> int:
    """Read ``count`` byte tokens from ``i`` into ``data[row]``: the index after the last
    one, -1 when they are not there."""
    for k in range(count):
        s = skip_ws(b, i, e)
        t = tok_end(b, s, e)
        if t == s:
            return -1
        v, ok = _num(b, s, t, base)
        if not ok or v > 255:
            return -1
        data[row, k] = v
        i = t
    return i


@njit(cache=True)
def _classic(b: np.ndarray, s: int, e: int, base: int, row: int, ident: np.ndarray,
             flags: np.ndarray, dlc: np.ndarray, data: np.ndarray) -> int:
    """After ``<ts> <channel>``: 1 frame, 0 skipped event, -1 garbled."""
    a0 = skip_ws(b, s, e)
    a1 = tok_end(b, a0, e)
    if a1 == a0:
        return -1
    if a1 - a0 >= 10 and _scan.tok_eq_ci(b, a0, a0 + 10, KW_ERROR):
        flags[row] = F_ERROR
        ident[row] = 0
        dlc[row] = 0
        return 1
    cid, fl, idok = _ident(b, a0, a1, base)
    d0 = skip_ws(b, a1, e)
    d1 = tok_end(b, d0, e)
    if not (_scan.tok_eq_ci(b, d0, d1, KW_RX) or _scan.tok_eq_ci(b, d0, d1, KW_TX)):
        return -1 if idok else 0  # an id without direction: cut short; else an event
    if not idok:
        return -1
    k0 = skip_ws(b, d1, e)
    k1 = tok_end(b, k0, e)
    if k1 - k0 != 1:
        return -1
    kind = _scan.lower(b[k0])
    l0 = skip_ws(b, k1, e)
    l1 = tok_end(b, l0, e)
    ident[row] = cid
    if kind == 114:  # r
        n = 0
        if l1 > l0:
            v, ok = _scan.parse_dec(b, l0, l1)
            if ok:
                n, ok = _num(b, l0, l1, base)
                if not ok:
                    return -1
        flags[row] = fl | F_REMOTE
        dlc[row] = min(n, 255)
        return 1
    if kind != 100:  # d
        return -1
    code, ok = _num(b, l0, l1, base)
    if not ok:
        return -1
    # a classic frame carries at most 8 bytes whatever its DLC field says (codes 9-15 and
    # vendor values such as 0x40, python-can reads them so): its first 8 bytes are read
    n = _scan.DLC2LEN[min(code, 15)]
    if _data(b, l1, e, min(8, n), base, data, row) < 0:
        return -1
    flags[row] = fl
    dlc[row] = n
    return 1


@njit(cache=True)
def _fd(b: np.ndarray, s: int, e: int, base: int, row: int, chan: np.ndarray,
        ident: np.ndarray, flags: np.ndarray, dlc: np.ndarray, data: np.ndarray) -> int:
    """After ``<ts> CANFD``: 1 frame, -1 garbled."""
    c0 = skip_ws(b, s, e)
    c1 = tok_end(b, c0, e)
    ch, ok = _scan.parse_dec(b, c0, c1)
    if not ok:
        return -1
    chan[row] = ch
    d0 = skip_ws(b, c1, e)
    d1 = tok_end(b, d0, e)
    if not (_scan.tok_eq_ci(b, d0, d1, KW_RX) or _scan.tok_eq_ci(b, d0, d1, KW_TX)):
        return -1
    a0 = skip_ws(b, d1, e)
    a1 = tok_end(b, a0, e)
    if a1 - a0 >= 10 and _scan.tok_eq_ci(b, a0, a0 + 10, KW_ERROR):
        flags[row] = F_ERROR | F_FD
        ident[row] = 0
        dlc[row] = 0
        return 1
    cid, fl, ok = _ident(b, a0, a1, base)
    if not ok:
        return -1
    # optional symbolic name: the token after the id is BRS when it is all digits
    t0 = skip_ws(b, a1, e)
    t1 = tok_end(b, t0, e)
    brs, isdig = _scan.parse_dec(b, t0, t1)
    if not isdig:
        t0 = skip_ws(b, t1, e)
        t1 = tok_end(b, t0, e)
        brs, isdig = _scan.parse_dec(b, t0, t1)
        if not isdig:
            return -1
    e0 = skip_ws(b, t1, e)  # esi
    e1 = tok_end(b, e0, e)
    esi, ok = _scan.parse_dec(b, e0, e1)
    if not ok:
        return -1
    k0 = skip_ws(b, e1, e)  # dlc
    k1 = tok_end(b, k0, e)
    code, ok = _num(b, k0, k1, base)
    if not ok:
        return -1
    n0 = skip_ws(b, k1, e)  # data length (decimal)
    n1 = tok_end(b, n0, e)
    length, ok = _scan.parse_dec(b, n0, n1)
    if not ok or length > 64:
        return -1
    ident[row] = cid
    p = _data(b, n1, e, length, base, data, row)
    if p < 0:
        return -1
    # <duration> <length> <flags (hex)>: EDL 0x1000 says a CAN FD frame (a classic frame on
    # an FD channel has it clear), 0x10 a remote frame; lines without the flags column are
    # read as python-can reads them (FD; data length 0 a remote frame)
    for _k in range(2):
        p = tok_end(b, skip_ws(b, p, e), e)
    f0 = skip_ws(b, p, e)
    f1 = tok_end(b, f0, e)
    vflags, has_flags = _scan.parse_hex(b, f0, f1)
    if has_flags:
        fd = (vflags & 0x1000) != 0
        remote = (vflags & 0x10) != 0
    else:
        fd = True
        remote = length == 0
    if fd:
        fl |= F_FD
        if brs == 1:
            fl |= F_BRS
        if esi == 1:
            fl |= F_ESI
    if remote:
        flags[row] = fl | F_REMOTE
        dlc[row] = min(code, 255)
        return 1
    flags[row] = fl
    dlc[row] = length
    return 1


@njit(cache=True)
def scan(b: np.ndarray, base: int, relative: bool, last_t: int, ts: np.ndarray,
         chan: np.ndarray, ident: np.ndarray, flags: np.ndarray, dlc: np.ndarray,
         data: np.ndarray, g_line: np.ndarray, g_off: np.ndarray
         ) -> tuple[int, int, int, int]:
    """Parse a block of ASC lines; returns (frames, skipped lines, garbled lines, last time)."""
    n = 0
    ng = 0
    nskip = 0
    line = 0
    i = 0
    size = b.size
    while i < size:
        j = i
        while j < size and b[j] != 10:
            j += 1
        s = skip_ws(b, i, j)
        e = j
        while e > s and _scan.is_ws(b[e - 1]):
            e -= 1
        res = 0
        if s == e or (e - s >= 2 and b[s] == 47 and b[s + 1] == 47):
            res = 0
        elif (48 <= b[s] <= 57) or b[s] == 45 or b[s] == 46 or b[s] == 43:
            t1 = tok_end(b, s, e)
            t, ok = parse_num(b, s, t1, 9)
            if not ok:
                res = -1
            else:
                if relative:
                    t += last_t
                last_t = t
                c0 = skip_ws(b, t1, e)
                c1 = tok_end(b, c0, e)
                if c1 == c0:
                    res = -1
                elif _scan.tok_eq_ci(b, c0, c1, KW_CANFD):
                    res = _fd(b, c1, e, base, n, chan, ident, flags, dlc, data)
                else:
                    ch, isch = _scan.parse_dec(b, c0, c1)
                    if isch:
                        chan[n] = ch
                        res = _classic(b, c1, e, base, n, ident, flags, dlc, data)
                    else:
                        res = 0  # an event: "Start of measurement", "CAN 1 Status" ...
                if res == 1:
                    ts[n] = t
        else:
            w1 = s
            while w1 < e and not _scan.is_ws(b[w1]):
                w1 += 1
            if (_scan.tok_eq_ci(b, s, w1, KW_DATE) or _scan.tok_eq_ci(b, s, w1, KW_BASE)
                    or _scan.tok_eq_ci(b, s, w1, KW_INTERNAL)
                    or _scan.tok_eq_ci(b, s, w1, KW_NO)
                    or _scan.tok_eq_ci(b, s, w1, KW_BEGIN)
                    or _scan.tok_eq_ci(b, s, w1, KW_END)):
                res = 0
            else:
                res = -1
        if res == 1:
            n += 1
        elif res == 0:
            nskip += 1
            data[n, :] = 0
        else:
            data[n, :] = 0
            g_line[ng] = line
            g_off[ng] = i
            ng += 1
        line += 1
        i = j + 1
    return n, nskip, ng, last_t


class ASCReader(TextLogReader):
    """Reader of Vector ASC logs (see the module docstring)."""

    format_name = "ASC"

    def _header(self) -> tuple[int, bool]:
        """(base, relative) from the header; sets the absolute start time."""
        with self._open_binary() as f:
            raw_head = f.read(_HEADER_SCAN)
        try:  # CANoe writes the PC's code page (German month names in cp1252)
            head = raw_head.decode("utf-8")
        except UnicodeDecodeError:
            head = raw_head.decode("cp1252", "replace")
        base = 16
        relative = False
        dates: list[tuple[int, str]] = []
        for number, raw in enumerate(head.splitlines(), 1):
            line = raw.strip()
            if m := re.match(r"date\s+(?P<d>.+)", line, re.IGNORECASE):
                dates.append((number, m.group("d")))
            elif m := re.match(r"base\s+(?P<b>hex|dec)(?:\s+timestamps\s+(?P<t>absolute|"
                               r"relative))?", line, re.IGNORECASE):
                base = 10 if m.group("b").lower() == "dec" else 16
                relative = (m.group("t") or "").lower() == "relative"
            elif m := re.match(r"begin\s+triggerblock(?:\s+(?P<d>.+))?", line, re.IGNORECASE):
                if m.group("d"):
                    dates.insert(0, (number, m.group("d")))
                break
            elif re.match(r"^[-+.\d]", line):
                break
        # the first trigger block's date, else the date line: the logging PC's wall clock,
        # zone not stated; kept as that wall clock (shown as if UTC; ingest's time zone
        # places it), the same on every machine
        for number, text in dates:
            wall = parse_asc_date(text)
            if wall is None:
                self._garbled(number, text.encode("utf-8"), "an ASC date that is not "
                              f"understood (expected {EXPECTED}, English or German names)")
                continue  # salvage: the next date, or times relative to the start
            seconds = calendar.timegm(wall.timetuple())
            self.absolute = True
            self.report.start_time_ns = seconds * 10**9 + wall.microsecond * 1000
            break
        return base, relative

    def _blocks(self) -> Iterator[FrameTable]:
        base, relative = self._header()
        start = self.report.start_time_ns or 0
        state = [0]  # the last absolute time, carried from block to block

        def run(b: np.ndarray, _line0: int, o: ScanOutputs) -> tuple[int, int, int]:
            n, nskip, ng, state[0] = scan(b, base, relative, state[0], o.ts, o.chan, o.ident,
                                          o.flags, o.dlc, o.data, o.g_line, o.g_off)
            return n, nskip, ng

        for _block, n, o in self._scanned_blocks(run):
            ts, chan, _coff, ident, flags, dlc, data = o[:7]
            if start:
                ts[:n] += start
            idx = self._channel_index(chan[:n], lambda key, row: str(key - 1))
            yield self._table(n, ts, idx, ident, flags, dlc, data)
