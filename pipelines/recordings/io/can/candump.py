"""SocketCAN ``candump -L`` logs (``.log``), as python-can's ``CanutilsLogReader`` reads them.

Line grammar::

    (1700000000.123456) can0 123#DEADBEEF R        classic, 3 hex digits: 11-bit id
    (1700000000.123456) can0 0CF00400#0102 T       more than 3 digits: 29-bit id
    (1700000000.123456) can1 123##3DEADBEEF...     CAN FD, one hex digit of FD flags
                                                   (1 BRS, 2 ESI, 4 FDF)
    (1700000000.123456) can0 123#0011223344556677_C  classic, DLC code 12 (can-utils'
                                                   len8_dlc: 8 data bytes)
    (1700000000.123456) can0 123#R8                remote frame (optional decimal dlc;
                                                   ``R8_C`` with a DLC code 9-15)
    (1700000000.123456) can0 20000080#0000...      error frame (CAN_ERR_FLAG in the id)

The trailing ``R``/``T`` (direction) is optional. Channel names stay as written (``can0``).
Differences from python-can, on purpose: an error frame keeps its channel, error-class id and
data (python-can returns an empty error message), any id with ``CAN_ERR_FLAG`` is an error
frame (python-can also requires the bus-error class bit), blank lines are skipped and every
other line that does not parse is reported with its number instead of raising ``ValueError``.
Timestamps at or after 1990 (Unix time, as ``candump -L`` writes) make the table absolute.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from numba import njit

from pipelines.recordings.io.frames import FrameTable

from . import _scan
from ._base import ScanOutputs, TextLogReader
from ._scan import (
    F_BRS,
    F_ERROR,
    F_ESI,
    F_EXT,
    F_FD,
    F_REMOTE,
    HEXVAL,
    fnv,
    parse_hex,
    parse_num,
    skip_ws,
)

#: Timestamps from this time on (1990-01-01, ns) are taken as Unix time (as python-can's BLF
#: writer decides).


@njit(cache=True)
def _parse_line(b: np.ndarray, s: int, e: int, row: int, ts: np.ndarray, chan: np.ndarray,
                coff: np.ndarray, ident: np.ndarray, flags: np.ndarray, dlc: np.ndarray,
                data: np.ndarray) -> bool:
    # timestamp "(...)"
    t1 = _scan.tok_end(b, s, e)
    if t1 - s < 3 or b[s] != 40 or b[t1 - 1] != 41:
        return False
    v, ok = parse_num(b, s + 1, t1 - 1, 9)
    if not ok:
        return False
    ts[row] = v
    # channel
    c0 = skip_ws(b, t1, e)
    c1 = _scan.tok_end(b, c0, e)
    if c1 == c0:
        return False
    chan[row] = fnv(b, c0, c1)
    coff[row] = c0
    # frame "ID#DATA"
    f0 = skip_ws(b, c1, e)
    f1 = _scan.tok_end(b, f0, e)
    h = f0
    while h < f1 and b[h] != 35:  # '#'
        h += 1
    if h == f1 or h == f0 or h - f0 > 8:
        return False
    cid, ok = parse_hex(b, f0, h)
    if not ok:
        return False
    fl = F_EXT if h - f0 > 3 else 0
    if cid & 0x20000000 and fl:
        fl |= F_ERROR
    ident[row] = cid & 0x1FFFFFFF
    p = h + 1
    token_end = f1
    if p < f1 and b[p] == 35:  # "##" CAN FD with one flag digit: 1 BRS, 2 ESI, 4 FDF
        fl |= F_FD
        if p + 1 >= f1 or HEXVAL[b[p + 1]] < 0:
            return False
        fd_flags = HEXVAL[b[p + 1]]
        if fd_flags & 1:
            fl |= F_BRS
        if fd_flags & 2:
            fl |= F_ESI
        p += 2
    elif f1 - p >= 2 and b[f1 - 2] == 95:  # "_<code>": a classic DLC code 9-15 (8 bytes)
        code = HEXVAL[b[f1 - 1]]
        if code < 9:
            return False
        f1 -= 2
        if f1 - p != 16 and not (f1 - p == 2 and (b[p] == 82 or b[p] == 114)
                                 and b[p + 1] == 56):
            return False  # only after 8 data bytes or "R8"
    n = 0
    if p < f1 and (b[p] == 82 or b[p] == 114):  # R r
        fl |= F_REMOTE
        if p + 1 < f1:
            d, ok = _scan.parse_dec(b, p + 1, f1)
            if not ok or d > 64:
                return False
            n = d
        dlc[row] = n
    else:
        if (f1 - p) % 2 or (f1 - p) > 128:
            return False
        while p < f1:
            hi = HEXVAL[b[p]]
            lo = HEXVAL[b[p + 1]]
            if hi < 0 or lo < 0:
                return False
            data[row, n] = hi * 16 + lo
            n += 1
            p += 2
        dlc[row] = n
    flags[row] = fl
    # optional direction, then nothing
    r0 = skip_ws(b, token_end, e)
    if r0 < e:
        r1 = _scan.tok_end(b, r0, e)
        if r1 - r0 != 1 or b[r0] not in (82, 84, 114, 116):  # R T r t
            return False
        if skip_ws(b, r1, e) != e:
            return False
    return True


@njit(cache=True)
def scan(b: np.ndarray, ts: np.ndarray, chan: np.ndarray, coff: np.ndarray,
         ident: np.ndarray, flags: np.ndarray, dlc: np.ndarray, data: np.ndarray,
         g_line: np.ndarray, g_off: np.ndarray) -> tuple[int, int, int]:
    """Parse a block of candump lines; returns (frames, blank lines, garbled lines)."""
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
        if s == e:
            nskip += 1
        elif _parse_line(b, s, e, n, ts, chan, coff, ident, flags, dlc, data):
            n += 1
        else:
            data[n, :] = 0
            g_line[ng] = line
            g_off[ng] = i
            ng += 1
        line += 1
        i = j + 1
    return n, nskip, ng


class CandumpReader(TextLogReader):
    """Reader of ``candump -L`` logs (see the module docstring)."""

    format_name = "candump -L"

    def _blocks(self) -> Iterator[FrameTable]:
        def run(b: np.ndarray, _line0: int, o: ScanOutputs) -> tuple[int, int, int]:
            return scan(b, o.ts, o.chan, o.coff, o.ident, o.flags, o.dlc, o.data, o.g_line,
                        o.g_off)

        for block, n, o in self._scanned_blocks(run):
            self._guess_absolute(o.ts, n)
            ts, chan, coff, ident, flags, dlc, data = o[:7]

            def name_of(key: int, row: int, _b: np.ndarray = block,
                        _c: np.ndarray = coff) -> str:
                s = int(_c[row])
                e = s
                while e < _b.size and not _scan.is_ws(int(_b[e])):
                    e += 1
                return _b[s:e].tobytes().decode("utf-8", "replace")

            idx = self._channel_index(chan[:n], name_of)
            yield self._table(n, ts, idx, ident, flags, dlc, data)
