"""SAE J1939 / ISO 11783 (ISOBUS) identifiers and parameter ranges.

A 29-bit J1939 identifier is ``priority (3) | EDP (1) | DP (1) | PF (8) | PS (8) | SA (8)``.
The parameter group number (PGN) is ``EDP | DP | PF | PS`` for PDU2 formats (PF >= 240,
PS is a group extension) and ``EDP | DP | PF | 00`` for PDU1 formats (PF < 240, PS is the
destination address). A message is recognised on the bus by its PGN whatever its priority,
source address (SA) and, for PDU1, destination address.

Parameter ranges (J1939-71): for 1-, 2- and 4-byte parameters the last values of the most
significant byte are not measurements: 0xFB-0xFD "parameter specific indicator"/reserved,
0xFE "error", 0xFF "not available". For 2- and 4-bit discrete parameters, ``max - 1`` is
"error" and ``max`` "not available".
"""

from __future__ import annotations

import numpy as np

from pipelines.recordings.io.frames import FLAG_ERROR, FLAG_NOT_AVAILABLE, FLAG_VALID  # noqa: F401

#: PF values from here on are PDU2 (PS is part of the PGN).
PDU2_FIRST_PF = 240


def pgn_of_id(frame_id: int) -> int:
    """PGN of one 29-bit identifier (PDU1: destination address dropped)."""
    frame_id &= 0x1FFFFFFF
    pf = (frame_id >> 16) & 0xFF
    ps = (frame_id >> 8) & 0xFF
    return ((frame_id >> 8) & 0x30000) | (pf << 8) | (ps if pf >= PDU2_FIRST_PF else 0)


def source_address_of_id(frame_id: int) -> int:
    """Source address (low byte) of one identifier."""
    return frame_id & 0xFF


def pgns(ids: np.ndarray) -> np.ndarray:
    """PGNs of an array of 29-bit identifiers (uint32), vectorised."""
    ids = np.asarray(ids, dtype=np.uint32)
    pf = (ids >> np.uint32(16)) & np.uint32(0xFF)
    head = (ids >> np.uint32(8)) & np.uint32(0x3FF00)  # EDP, DP, PF in place
    ps = (ids >> np.uint32(8)) & np.uint32(0xFF)
    return head | np.where(pf >= PDU2_FIRST_PF, ps, np.uint32(0))


def pgn_match_mask(pgn: int) -> tuple[int, int]:
    """``(mask, value)`` such that ``ids & mask == value`` selects the frames of ``pgn``.

    PDU2 PGNs compare EDP, DP, PF and PS; PDU1 PGNs compare EDP, DP and PF only (PS is the
    destination address). Priority and source address are ignored. Two array operations per
    PGN, no PGN array.
    """
    pf = (pgn >> 8) & 0xFF
    if pf >= PDU2_FIRST_PF:
        return 0x03FFFF00, (pgn & 0x3FFFF) << 8
    return 0x03FF0000, (pgn & 0x3FF00) << 8


def source_addresses(ids: np.ndarray) -> np.ndarray:
    """Source addresses (uint8) of an array of identifiers."""
    return (np.asarray(ids, dtype=np.uint32) & np.uint32(0xFF)).astype(np.uint8)


def has_range_rule(length: int) -> bool:
    """Whether J1939 reserves the top values of an unsigned parameter of ``length`` bits."""
    return length in (2, 4) or length in (8, 16, 24, 32)


def range_flags(raw: np.ndarray, length: int) -> np.ndarray | None:
    """Per-sample flag of raw unsigned J1939 values (None when no value is flagged).

    Parameters
    ----------
    raw : ndarray of uint64
        Raw (unscaled) values.
    length : int
        Parameter length in bits. 8/16/24/32: most significant byte 0xFE → error, 0xFB-0xFD
        and 0xFF → not available; 2/4 bits: ``max - 1`` → error, ``max`` → not available.
        Other lengths carry no reserved range: None.

    Returns
    -------
    ndarray of uint8 or None
        0 valid, 1 not available, 2 error.
    """
    if length in (2, 4):
        full = (1 << length) - 1
        top = raw
        flagged = raw >= np.uint64(full - 1)
        error_value = full - 1
    elif length in (8, 16, 24, 32):
        top = raw >> np.uint64(length - 8) if length > 8 else raw
        flagged = top > np.uint64(0xFA)
        error_value = 0xFE
    else:
        return None
    if not flagged.any():
        return None
    idx = np.flatnonzero(flagged)
    flag = np.zeros(raw.shape, np.uint8)
    flag[idx] = np.where(top[idx] == np.uint64(error_value), FLAG_ERROR, FLAG_NOT_AVAILABLE)
    return flag
