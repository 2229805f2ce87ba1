"""Compiled helpers shared by the text-log scanners (numba, on raw bytes).

Every scanner walks a block of whole lines (``uint8`` array) once, without Python objects:
tokens are ``(start, stop)`` byte ranges, numbers are parsed in place. The helpers here are
small ``inline`` functions; the format modules hold the line grammars.

The output layout shared by the scanners (one row per frame, preallocated to the number of
lines) and the byte tables live in :mod:`._layout` (no numba there); they are re-exported here.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._layout import (  # noqa: F401  (re-exported: the format modules use them)
    DLC2LEN,
    F_BRS,
    F_ERROR,
    F_ESI,
    F_EXT,
    F_FD,
    F_REMOTE,
    HEXVAL,
    POW10,
    new_outputs,
)


@njit(cache=True, inline="always")
def is_ws(c: int) -> bool:
    return c == 32 or c == 9 or c == 13 or c == 10 or c == 11 or c == 12


@njit(cache=True, inline="always")
def skip_ws(b: np.ndarray, i: int, end: int) -> int:
    while i < end and is_ws(b[i]):
        i += 1
    return i


@njit(cache=True, inline="always")
def tok_end(b: np.ndarray, i: int, end: int) -> int:
    while i < end and not is_ws(b[i]):
        i += 1
    return i


@njit(cache=True, inline="always")
def lower(c: int) -> int:
    if 65 <= c <= 90:
        return c + 32
    return c


@njit(cache=True)
def tok_eq_ci(b: np.ndarray, s: int, e: int, kw: np.ndarray) -> bool:
    """Token ``b[s:e]`` equals the lower-case keyword ``kw`` (ASCII, case-insensitive)."""
    if e - s != kw.size:
        return False
    for k in range(kw.size):
        if lower(b[s + k]) != kw[k]:
            return False
    return True


@njit(cache=True)
def parse_hex(b: np.ndarray, s: int, e: int) -> tuple[int, bool]:
    """Unsigned hex number (1-16 digits) in ``b[s:e]``."""
    if e <= s or e - s > 16:
        return 0, False
    v = 0
    for k in range(s, e):
        d = HEXVAL[b[k]]
        if d < 0:
            return 0, False
        v = v * 16 + d
    return v, True


@njit(cache=True)
def parse_dec(b: np.ndarray, s: int, e: int) -> tuple[int, bool]:
    """Unsigned decimal integer (1-18 digits) in ``b[s:e]``."""
    if e <= s or e - s > 18:
        return 0, False
    v = 0
    for k in range(s, e):
        c = b[k]
        if c < 48 or c > 57:
            return 0, False
        v = v * 10 + (c - 48)
    return v, True


@njit(cache=True)
def parse_num(b: np.ndarray, s: int, e: int, exp10: int) -> tuple[int, bool]:
    """A decimal number ``b[s:e]`` (sign, fraction, exponent) times ``10**exp10``, as int64.

    Exact: the digits are kept as an integer mantissa (up to 18 significant digits), so
    ``"1.234567"`` with ``exp10=9`` gives exactly ``1234567000`` (ns). Rounds half away from
    zero below the last unit.
    """
    if e <= s:
        return 0, False
    i = s
    neg = False
    if b[i] == 45 or b[i] == 43:  # - +
        neg = b[i] == 45
        i += 1
    mant = 0
    nd = 0
    scale = 0
    seen = False
    while i < e and 48 <= b[i] <= 57:
        seen = True
        if nd < 18:
            mant = mant * 10 + (b[i] - 48)
            if mant:
                nd += 1
        else:
            scale += 1
        i += 1
    if i < e and b[i] == 46:  # .
        i += 1
        while i < e and 48 <= b[i] <= 57:
            seen = True
            if nd < 18:
                mant = mant * 10 + (b[i] - 48)
                if mant:
                    nd += 1
                scale -= 1
            i += 1
    if not seen:
        return 0, False
    if i < e and (b[i] == 101 or b[i] == 69):  # e E
        i += 1
        eneg = False
        if i < e and (b[i] == 45 or b[i] == 43):
            eneg = b[i] == 45
            i += 1
        ev = 0
        es = i
        while i < e and 48 <= b[i] <= 57 and i - es < 4:
            ev = ev * 10 + (b[i] - 48)
            i += 1
        if i == es:
            return 0, False
        scale += -ev if eneg else ev
    if i != e:
        return 0, False
    p = scale + exp10
    if p >= 0:
        if p > 18:
            return 0, False
        v = mant * POW10[p]
        if mant and v // POW10[p] != mant:
            return 0, False
    else:
        if -p > 18:
            v = 0
        else:
            q = POW10[-p]
            v = (mant + q // 2) // q
    return (-v if neg else v), True


@njit(cache=True, inline="always")
def fnv(b: np.ndarray, s: int, e: int) -> np.int64:
    """64-bit FNV-1a hash of ``b[s:e]`` (as int64), keys candump's channel names."""
    h = np.uint64(14695981039346656037)
    for k in range(s, e):
        h = (h ^ np.uint64(b[k])) * np.uint64(1099511628211)
    return np.int64(h)
