"""PEAK ``.trc`` logs (versions 1.0, 1.1, 1.2, 1.3, 2.0, 2.1), compiled line scanner.

PEAK's "TRC file format" specification is the model: the header (``;$FILEVERSION``,
``;$STARTTIME`` in days since 1899-12-30, ``;$COLUMNS``) selects the layout; ``;`` lines are
comments. Frame lines::

    v1.0    1)      1841  0001  8  00 01 02 03 04 05 06 07       (id FFFFFFFF: bus info)
            2)      1842  0008  4  ERROR 00 19 08 08             (an error frame)
    v1.1    1)      1841.0  Rx  0001  8  00 01 ...               (Warng: skipped, Error: error)
    v1.2    1)      1841.000  1  Rx  0001  8  00 01 ...          (bus column)
    v1.3    1)      1841.000 1  Rx  0001  -  8  00 01 ...        (and a reserved column)
    v2.x    1      1841.000 DT  1 0001     Rx -  8    00 01 ...  (columns from ;$COLUMNS)

Offsets are in ms. In 2.x, DT (data), RR (remote request), FD, FB (FD with BRS), FE (FD with
ESI) and BI (FD with BRS and ESI) are frames, ER an error frame; ST, EC and EV lines are no
frames and are skipped. python-can reads FE as BRS+ESI and BI as ESI only, skips error lines
(its 1.0 reader raises on them) and reads 1.2 files as 1.0. Error frames have id 0 and no
payload (the bytes after them describe the error). An id of more than 4 hex digits is 29-bit.
A classic frame's DLC code 9-15 (the 1.x length, the 2.1 ``L`` column of a DT line) means 8
data bytes. Bus numbers are 1-based; unlike python-can (which returns the 1-based number) they
are named by the 0-based number, as for BLF and ASC. ``dlc`` is the number of bytes
(python-can returns the DLC code of 2.x FD frames). A line whose number of data bytes does not
match its length is garbled.
"""

from __future__ import annotations

from collections.abc import Iterator
from decimal import Decimal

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
    parse_hex,
    parse_num,
    skip_ws,
    tok_end,
)

MAXTOK = 80
KW_ERROR = np.frombuffer(b"error", np.uint8).copy()
#: Column order of the ``cols`` array given to the scanner.
COLS = "NOTBIdLlD"


@njit(cache=True)
def _bytes(b: np.ndarray, ts_: np.ndarray, te_: np.ndarray, k0: int, nt: int, count: int,
           data: np.ndarray, row: int) -> bool:
    """Tokens ``k0..nt`` are exactly ``count`` hex bytes."""
    if nt - k0 != count:
        return False
    for k in range(count):
        s = ts_[k0 + k]
        if te_[k0 + k] - s != 2:
            return False
        hi = HEXVAL[b[s]]
        lo = HEXVAL[b[s + 1]]
        if hi < 0 or lo < 0:
            return False
        data[row, k] = hi * 16 + lo
    return True


@njit(cache=True)
def _is_word(b: np.ndarray, s: int, kw: np.ndarray) -> bool:
    """The bytes from ``s`` are the lower-case word ``kw`` in any case."""
    for k in range(kw.size):
        if _scan.lower(b[s + k]) != kw[k]:
            return False
    return True


@njit(cache=True)
def _error_row(row: int, t: int, bus: int, ts: np.ndarray, chan: np.ndarray,
               ident: np.ndarray, flags: np.ndarray, dlc: np.ndarray) -> int:
    """Write an error frame (no id, no payload) as row ``row``; 1 (one row written)."""
    ts[row] = t
    chan[row] = bus
    ident[row] = 0
    flags[row] = F_ERROR
    dlc[row] = 0
    return 1


@njit(cache=True)
def _line(b: np.ndarray, s: int, e: int, version: int, cols: np.ndarray, ts_: np.ndarray,
          te_: np.ndarray, row: int, ts: np.ndarray, chan: np.ndarray, ident: np.ndarray,
          flags: np.ndarray, dlc: np.ndarray, data: np.ndarray) -> int:
    nt = 0
    i = s
    while i < e and nt < MAXTOK:
        i = skip_ws(b, i, e)
        if i >= e:
            break
        j = tok_end(b, i, e)
        ts_[nt] = i
        te_[nt] = j
        nt += 1
        i = j
    if i < e:
        return -1
    if version < 20:
        # "N)" message number
        if nt < 3 or b[te_[0] - 1] != 41:
            return -1
        _n, ok = _scan.parse_dec(b, ts_[0], te_[0] - 1)
        if not ok:
            return -1
        t, ok = parse_num(b, ts_[1], te_[1], 6)
        if not ok:
            return -1
        k = 2
        bus = 1
        if version >= 12:  # 1.2 and 1.3: the bus
            if nt < 4:
                return -1
            bus, ok = _scan.parse_dec(b, ts_[2], te_[2])
            if not ok:
                return -1
            k = 3
        fl = 0
        if version >= 11:
            d = ts_[k]
            w = te_[k] - d
            if w == 5 and _is_word(b, d, KW_ERROR):  # an error frame
                return _error_row(row, t, bus, ts, chan, ident, flags, dlc)
            if w != 2 or not ((b[d] == 82 and b[d + 1] == 120)
                              or (b[d] == 84 and b[d + 1] == 120)):
                return 0  # not Rx/Tx: a warning ("Warng ... BUSLIGHT") or another event
            k += 1
        if nt <= k + 1:
            return -1
        cid, ok = parse_hex(b, ts_[k], te_[k])
        if not ok:
            return -1
        if version == 10 and cid == 0xFFFFFFFF:
            return 0  # bus information
        ext = te_[k] - ts_[k] > 4
        k += 1
        if version == 13:
            k += 1  # reserved "-"
        if nt <= k:
            return -1
        n, ok = _scan.parse_dec(b, ts_[k], te_[k])
        if not ok or n > 15:
            return -1
        n = min(n, 8)  # a classic DLC code 9-15: 8 data bytes
        k += 1
        fl = F_EXT if ext else 0
        if version == 10 and nt > k and te_[k] - ts_[k] == 5 and _is_word(b, ts_[k], KW_ERROR):
            fl = F_ERROR  # 1.0: "<id> <dlc> ERROR <error bytes>"
            cid = 0
            n = 0
        elif nt == k + 1 and te_[k] - ts_[k] == 3 and b[ts_[k]] == 82 and b[ts_[k] + 1] == 84:
            fl |= F_REMOTE  # RTR
        elif not _bytes(b, ts_, te_, k, nt, n, data, row):
            return -1
    else:
        iN, iO, iT, iB, iI, idr, iL, il, iD = cols  # noqa: F841
        if nt <= max(iO, iT):
            return -1
        t, ok = parse_num(b, ts_[iO], te_[iO], 6)
        if not ok:
            return -1
        p = ts_[iT]
        if te_[iT] - p != 2:
            return -1
        c0 = b[p]
        c1 = b[p + 1]
        bus = 1
        bus_ok = iB < 0
        if iB >= 0 and nt > iB:
            bus, bus_ok = _scan.parse_dec(b, ts_[iB], te_[iB])
            if not bus_ok:
                bus = 1  # an error frame of every bus ("-")
        # types (PEAK's TRC spec): DT data, RR remote request, FD CAN FD, FB FD with BRS,
        # FE FD with ESI, BI FD with BRS and ESI, ER error frame; ST, EC, EV are no frames
        if c0 == 68 and c1 == 84:  # DT
            fl = 0
        elif c0 == 82 and c1 == 82:  # RR
            fl = F_REMOTE
        elif c0 == 70 and c1 == 68:  # FD
            fl = F_FD
        elif c0 == 70 and c1 == 66:  # FB
            fl = F_FD | F_BRS
        elif c0 == 70 and c1 == 69:  # FE
            fl = F_FD | F_ESI
        elif c0 == 66 and c1 == 73:  # BI
            fl = F_FD | F_BRS | F_ESI
        elif c0 == 69 and c1 == 82:  # ER: the columns after the type describe the error
            return _error_row(row, t, bus, ts, chan, ident, flags, dlc)
        elif 65 <= c0 <= 90 and 65 <= c1 <= 90:
            return 0  # ST, EC, EV ...: not a frame
        else:
            return -1
        last = max(iO, iT, iB, iI, iL, il)
        if nt <= last:
            return -1
        if not bus_ok:
            return -1
        cid, ok = parse_hex(b, ts_[iI], te_[iI])
        if not ok:
            return -1
        if te_[iI] - ts_[iI] > 4:
            fl |= F_EXT
        if il >= 0:
            n, ok = _scan.parse_dec(b, ts_[il], te_[il])
        else:
            n, ok = _scan.parse_dec(b, ts_[iL], te_[iL])
            if ok and n <= 15:
                n = _scan.DLC2LEN[n] if fl & F_FD else min(n, 8)
        if not ok or n > 64:
            return -1
        if not (fl & F_REMOTE) and n:
            if iD < 0 or not _bytes(b, ts_, te_, iD, nt, n, data, row):
                return -1
    ts[row] = t
    chan[row] = bus
    ident[row] = cid & 0x1FFFFFFF
    flags[row] = fl
    dlc[row] = n
    return 1


@njit(cache=True)
def scan(b: np.ndarray, version: int, cols: np.ndarray, ts: np.ndarray, chan: np.ndarray,
         ident: np.ndarray, flags: np.ndarray, dlc: np.ndarray, data: np.ndarray,
         g_line: np.ndarray, g_off: np.ndarray) -> tuple[int, int, int]:
    """Parse a block of TRC lines; returns (frames, skipped lines, garbled lines)."""
    ts_ = np.zeros(MAXTOK, np.int64)
    te_ = np.zeros(MAXTOK, np.int64)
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
        if s == e or b[s] == 59:  # ';'
            res = 0
        else:
            res = _line(b, s, e, version, cols, ts_, te_, n, ts, chan, ident, flags, dlc,
                        data)
        if res == 1:
            n += 1
        else:
            data[n, :] = 0
            if res == 0:
                nskip += 1
            else:
                g_line[ng] = line
                g_off[ng] = i
                ng += 1
        line += 1
        i = j + 1
    return n, nskip, ng


class TRCReader(TextLogReader):
    """Reader of PEAK TRC logs (see the module docstring)."""

    format_name = "TRC"

    def _header(self) -> tuple[int, np.ndarray]:
        version = 10
        cols = np.full(len(COLS), -1, np.int64)
        with self._open_binary() as f:
            for raw in f:
                line = raw.decode("latin-1").strip()
                if not line.startswith(";"):
                    break
                key, _, value = line.partition("=")
                value = value.strip().rstrip(";").strip()  # PEAK's 1.2 example ends in ";"
                if key == ";$FILEVERSION":
                    version = {"1.1": 11, "1.2": 12, "1.3": 13, "2.0": 20, "2.1": 20}.get(
                        value, 10)
                elif key == ";$STARTTIME":
                    try:
                        days = Decimal(value)
                    except ArithmeticError:
                        continue
                    epoch_days = Decimal(25569)  # 1899-12-30 .. 1970-01-01
                    ns = int(((days - epoch_days) * 86400 * 10**9).to_integral_value())
                    if days:
                        self.absolute = True
                        self.report.start_time_ns = ns
                elif key == ";$COLUMNS":
                    names = [c.strip() for c in value.split(",")]
                    for k, c in enumerate(COLS):
                        if c in names:
                            cols[k] = names.index(c)
        if version >= 20 and (cols[1] < 0 or cols[2] < 0 or cols[4] < 0
                              or (cols[6] < 0 and cols[7] < 0)):
            self._damage("TRC 2.x header without a usable ;$COLUMNS line (needs O, T, I and "
                         "L or l)")
        if version < 11:
            self.absolute = False
            self.report.start_time_ns = None
        return version, cols

    def _blocks(self) -> Iterator[FrameTable]:
        version, cols = self._header()
        start = self.report.start_time_ns or 0
        def run(b: np.ndarray, _line0: int, o: ScanOutputs) -> tuple[int, int, int]:
            return scan(b, version, cols, o.ts, o.chan, o.ident, o.flags, o.dlc, o.data,
                        o.g_line, o.g_off)

        for _block, n, o in self._scanned_blocks(run):
            ts, chan, _coff, ident, flags, dlc, data = o[:7]
            if start:
                ts[:n] += start
            idx = self._channel_index(chan[:n], lambda key, row: str(key - 1))
            yield self._table(n, ts, idx, ident, flags, dlc, data)
