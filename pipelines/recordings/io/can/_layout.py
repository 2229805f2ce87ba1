"""The scanners' output layout and byte tables, without numba.

Shared by the compiled scanners (:mod:`._scan` and the format modules) and the code that
only builds :class:`~pipelines.recordings.io.frames.FrameTable` blocks from their outputs
(:mod:`._base`, the vectorised BLF path): importing this module costs NumPy only.

Output layout (one row per frame, preallocated): ``ts`` int64 ns, ``chan`` int64 (channel
number, or a hash of the channel name with ``coff`` the byte offset of one occurrence),
``ident`` uint32, ``flags`` uint8 (bit 0 extended, 1 FD, 2 remote, 3 error, 4 bit rate
switch, 5 error state indicator), ``dlc`` uint8,
``data`` uint8 (n, 64).
"""

from __future__ import annotations

import numpy as np

F_EXT = 1
F_FD = 2
F_REMOTE = 4
F_ERROR = 8
F_BRS = 16
F_ESI = 32

#: Value of a hex digit, -1 for any other byte.
HEXVAL = np.full(256, -1, dtype=np.int8)
for _i, _c in enumerate(b"0123456789abcdef"):
    HEXVAL[_c] = _i
for _i, _c in enumerate(b"ABCDEF"):
    HEXVAL[_c] = 10 + _i

#: Lengths of the CAN FD DLC codes 0..15.
DLC2LEN = np.array([0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64], dtype=np.int64)

POW10 = np.array([10**k for k in range(19)], dtype=np.int64)


def new_outputs(n: int, width: int = 64) -> tuple[np.ndarray, ...]:
    """Preallocated scanner outputs for up to ``n`` frames (``width`` payload columns)."""
    return (np.zeros(n, np.int64), np.zeros(n, np.int64), np.zeros(n, np.int64),
            np.zeros(n, np.uint32), np.zeros(n, np.uint8), np.zeros(n, np.uint8),
            np.zeros((n, width), np.uint8))
