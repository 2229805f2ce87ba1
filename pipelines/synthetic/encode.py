"""Vectorised DBC encoding of many frames of one message (the inverse of a DBC decoder).

Integer signals of non-multiplexed messages of up to 8 bytes — every J1939 message and the
rig telemetry of the synthetic DBC — are packed with NumPy: raw = round((value − offset) /
scale), two's complement masked to the signal length, shifted into a 64-bit word that is
little-endian for Intel signals (shift = start bit) and big-endian for Motorola signals
(shift = 64 − (8·byte + 7 − bit) − length, with the DBC's start bit = 8·byte + bit of the
most significant bit). Anything else (floats, multiplexing, CAN FD lengths) falls back to
:meth:`cantools.database.can.Message.encode` per frame. Bits that no given signal covers
are 1 (J1939's "not available"), as cantools does with ``padding=True``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["encode_frames", "is_vectorisable", "raw_values"]


def is_vectorisable(message: Any) -> bool:
    """True when :func:`encode_frames` packs ``message`` with NumPy (else per frame)."""
    return (message.length <= 8 and not message.is_multiplexed()
            and not any(s.is_float for s in message.signals))


def raw_values(signal: Any, values: np.ndarray) -> np.ndarray:
    """Raw integers of physical values (rounded, saturated at the bit range), int64."""
    raw = np.round((np.asarray(values, dtype=np.float64) - signal.offset) / signal.scale)
    n = signal.length
    lo, hi = (-(2 ** (n - 1)), 2 ** (n - 1) - 1) if signal.is_signed else (0, 2**n - 1)
    return np.clip(raw, lo, hi).astype(np.int64)


def encode_frames(message: Any, values: Mapping[str, np.ndarray], n: int) -> np.ndarray:
    """Payloads of ``n`` frames of one DBC message.

    Parameters
    ----------
    message : cantools.database.can.Message
        The message.
    values : mapping
        Physical values (the DBC unit) per signal name, arrays of length ``n``; signals
        not given are sent as all ones ("not available").
    n : int
        Number of frames.

    Returns
    -------
    ndarray of uint8, shape (n, message.length)
    """
    unknown = set(values) - {s.name for s in message.signals}
    if unknown:
        raise KeyError(f"message {message.name!r} has no signal(s) {sorted(unknown)}; it has "
                       f"{[s.name for s in message.signals]}")
    if is_vectorisable(message):
        data = np.full((n, 8), 0xFF, dtype=np.uint8)
        for s in message.signals:
            if s.name not in values:
                continue
            mask = np.uint64((1 << s.length) - 1)
            raw = raw_values(s, values[s.name]).astype(np.uint64) & mask  # two's complement
            if s.byte_order == "little_endian":
                shift, order = s.start, "<u8"
            else:
                shift, order = 64 - (8 * (s.start // 8) + 7 - s.start % 8) - s.length, ">u8"
            sh = np.uint64(shift)
            m_bytes = np.array([mask << sh], dtype=np.uint64).astype(order).view(np.uint8)
            v_bytes = (raw << sh).astype(order).view(np.uint8).reshape(n, 8)
            data = (data & ~m_bytes) | v_bytes
        return np.ascontiguousarray(data[:, : message.length])
    out = np.empty((n, message.length), dtype=np.uint8)
    cols = {k: np.asarray(v, dtype=np.float64) for k, v in values.items()}
    for i in range(n):  # per frame: only for layouts the vector path does not cover
        sig: dict[str, float] = {}
        for s in message.signals:
            if s.name in cols:
                if not np.isnan(cols[s.name][i]):  # NaN: not on this multiplexer page
                    sig[s.name] = float(cols[s.name][i])
            elif not message.is_multiplexed():
                sig[s.name] = float((2**s.length - 1 if not s.is_signed else -1) * s.scale
                                    + s.offset)
        out[i] = np.frombuffer(message.encode(sig, scaling=True, padding=True, strict=False),
                               dtype=np.uint8)
    return out
