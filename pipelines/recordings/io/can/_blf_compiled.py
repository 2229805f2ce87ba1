"""The compiled (numba) BLF object scanner: the general path of :mod:`.blf`.

:func:`scan` walks any object stream byte by byte (padding, unknown object types, damage);
:func:`resync` finds the next plausible object header (salvage). The BLF reader runs them
only where its vectorised path (:func:`pipelines.recordings.io.can.blf.scan_runs`) stops, so
an ordinary file is read without importing numba; the two paths give identical outputs
(``tests/io_can/test_blf_paths.py``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._layout import DLC2LEN, F_BRS, F_ERROR, F_ESI, F_EXT, F_FD, F_REMOTE

#: Largest object accepted inside a container stream (as :data:`.blf.MAX_OBJECT`).
MAX_OBJECT = 1 << 24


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
            if fdf & 2:
                fl |= F_BRS
            if fdf & 4:
                fl |= F_ESI
            chan[n] = _u16(b, p)
            dlc[n] = DLC2LEN[b[p + 3] & 15]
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
            if f64 & 0x2000:
                fl |= F_BRS
            if f64 & 0x4000:
                fl |= F_ESI
            chan[n] = b[p]
            dlc[n] = DLC2LEN[b[p + 1] & 15]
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
