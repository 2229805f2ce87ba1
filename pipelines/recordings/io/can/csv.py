"""python-can's CSV logs (``.csv``), compiled line scanner.

Format of python-can's ``CSVWriter``: a header line (skipped, whatever it says), then
``timestamp,arbitration_id,extended,remote,error,dlc,data`` with the time in seconds (``repr``
of a float, exponent allowed), the id in hex (``0x`` optional), three 0/1 flags, the decimal
dlc and the payload in base64. The format has no channel (all frames are on ``"0"``) and no FD
flag. Blank lines are skipped; any other line that does not parse (python-can raises
``ValueError``, e.g. on a partial last line) is garbled. Times at or after 1990 (Unix time)
make the table absolute.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from numba import njit

from pipelines.recordings.io.frames import FrameTable

from . import _scan
from ._base import ScanOutputs, TextLogReader
from ._scan import F_ERROR, F_EXT, F_REMOTE, parse_hex, parse_num

B64 = np.full(256, -1, dtype=np.int8)
for _i, _c in enumerate(b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/"):
    B64[_c] = _i


@njit(cache=True)
def _flag(b: np.ndarray, s: int, e: int) -> int:
    if e - s != 1 or (b[s] != 48 and b[s] != 49):
        return -1
    return b[s] - 48


@njit(cache=True)
def _line(b: np.ndarray, s: int, e: int, row: int, ts: np.ndarray, ident: np.ndarray,
          flags: np.ndarray, dlc: np.ndarray, data: np.ndarray) -> bool:
    fs = np.empty(8, np.int64)
    fe = np.empty(8, np.int64)
    nf = 0
    i = s
    fs[0] = s
    while i < e:
        if b[i] == 44:  # ,
            if nf == 6:
                return False
            fe[nf] = i
            nf += 1
            fs[nf] = i + 1
        i += 1
    fe[nf] = e
    nf += 1
    if nf != 7:
        return False
    t, ok = parse_num(b, fs[0], fe[0], 9)
    if not ok:
        return False
    a = fs[1]
    if fe[1] - a > 2 and b[a] == 48 and (b[a + 1] == 120 or b[a + 1] == 88):
        a += 2
    cid, ok = parse_hex(b, a, fe[1])
    if not ok or cid > 0x1FFFFFFF:
        return False
    x = _flag(b, fs[2], fe[2])
    r = _flag(b, fs[3], fe[3])
    er = _flag(b, fs[4], fe[4])
    if x < 0 or r < 0 or er < 0:
        return False
    n, ok = _scan.parse_dec(b, fs[5], fe[5])
    if not ok or n > 64:
        return False
    # base64 payload
    p = fs[6]
    q = fe[6]
    if (q - p) % 4:
        return False
    k = 0
    while p < q:
        v = 0
        pad = 0
        for m in range(4):
            c = b[p + m]
            if c == 61:  # '='
                pad += 1
                d = 0
            else:
                if pad:
                    return False
                d = B64[c]
                if d < 0:
                    return False
            v = v * 64 + d
        if pad and p + 4 != q or pad > 2:
            return False
        for m in range(3 - pad):
            if k >= 64:
                return False
            data[row, k] = (v >> (16 - 8 * m)) & 255
            k += 1
        p += 4
    ts[row] = t
    ident[row] = cid
    flags[row] = (F_EXT if x else 0) | (F_REMOTE if r else 0) | (F_ERROR if er else 0)
    dlc[row] = n
    return True


@njit(cache=True)
def scan(b: np.ndarray, skip_first: bool, ts: np.ndarray, ident: np.ndarray,
         flags: np.ndarray, dlc: np.ndarray, data: np.ndarray, g_line: np.ndarray,
         g_off: np.ndarray) -> tuple[int, int, int]:
    """Parse a block of CSV lines; returns (frames, skipped lines, garbled lines)."""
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
        s = _scan.skip_ws(b, i, j)
        e = j
        while e > s and _scan.is_ws(b[e - 1]):
            e -= 1
        if (line == 0 and skip_first) or s == e:
            nskip += 1
        elif _line(b, s, e, n, ts, ident, flags, dlc, data):
            n += 1
        else:
            data[n, :] = 0
            g_line[ng] = line
            g_off[ng] = i
            ng += 1
        line += 1
        i = j + 1
    return n, nskip, ng


class CSVReader(TextLogReader):
    """Reader of python-can CSV logs (see the module docstring)."""

    format_name = "python-can CSV"

    def _blocks(self) -> Iterator[FrameTable]:
        def run(b: np.ndarray, line0: int, o: ScanOutputs) -> tuple[int, int, int]:
            return scan(b, line0 == 1, o.ts, o.ident, o.flags, o.dlc, o.data, o.g_line,
                        o.g_off)

        for _block, n, o in self._scanned_blocks(run):
            self._guess_absolute(o.ts, n)
            ts, chan, _coff, ident, flags, dlc, data = o[:7]
            idx = self._channel_index(chan[:n], lambda key, row: "0")
            yield self._table(n, ts, idx, ident, flags, dlc, data)
