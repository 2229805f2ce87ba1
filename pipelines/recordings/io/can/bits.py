"""Vectorised extraction of DBC bit fields from a payload matrix.

A signal is read for all frames of one message at once, the way asammdf's
``bus_logging_utils.extract_signal`` does it: take the bytes that hold the field, view them as
one little- or big-endian unsigned integer, shift, mask, then sign-extend or reinterpret as an
IEEE float. Here the view is always a 64-bit word (the 8 bytes from a window start, zero padded
past the end of the payload), so the signals of a classic CAN message share one little-endian
and one big-endian word; a field that spans 9 bytes (a 64-bit signal not aligned on a byte)
takes one more byte.

Bit numbering follows the DBC convention as cantools stores it in ``Signal.start``:

* Intel (``little_endian``): ``start`` is the least significant bit; bit ``k`` is bit
  ``k % 8`` of byte ``k // 8``; the field grows towards higher bytes.
* Motorola (``big_endian``): ``start`` is the *most* significant bit, numbered the same way
  (bit ``k % 8`` of byte ``k // 8``); the field grows towards lower bits of that byte, then
  continues at bit 7 of the next byte ("sawtooth"). On the linear MSB-first position
  ``p = 8 * (start // 8) + 7 - start % 8`` (cantools' ``utils.start_bit``), the field occupies
  ``p .. p + length - 1``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_U64 = np.dtype("<u8")
_U64_BE = np.dtype(">u8")


@dataclass(frozen=True)
class BitField:
    """Where a signal sits in the payload and how its bits are interpreted.

    Attributes
    ----------
    start : int
        DBC start bit (cantools ``Signal.start``): LSB for Intel, MSB for Motorola.
    length : int
        Number of bits, 1-64 (16, 32 or 64 for floats).
    big_endian : bool
        Motorola byte order.
    signed : bool
        Two's complement integer.
    is_float : bool
        IEEE 754 float (binary16/32/64 by ``length``).
    """

    start: int
    length: int
    big_endian: bool = False
    signed: bool = False
    is_float: bool = False

    def __post_init__(self) -> None:
        if not 1 <= self.length <= 64:
            raise ValueError(f"bit field length must be 1-64, got {self.length}")
        if self.is_float and self.length not in (16, 32, 64):
            raise ValueError(f"float signals are 16, 32 or 64 bits long, got {self.length}")
        if self.start < 0:
            raise ValueError(f"start bit must be >= 0, got {self.start}")

    @property
    def msb_position(self) -> int:
        """Linear MSB-first position of the field's first bit (Motorola only)."""
        return 8 * (self.start // 8) + 7 - self.start % 8

    @property
    def first_byte(self) -> int:
        """Index of the first payload byte the field touches."""
        return self.start // 8

    @property
    def last_byte(self) -> int:
        """Index of the last payload byte the field touches."""
        if self.big_endian:
            return (self.msb_position + self.length - 1) // 8
        return (self.start + self.length - 1) // 8

    @property
    def bytes_needed(self) -> int:
        """Payload length (bytes) a frame must have for the field to be present."""
        return self.last_byte + 1


class PayloadWords:
    """64-bit words of a payload matrix, built once per window and reused by every signal.

    Parameters
    ----------
    data : ndarray of uint8, shape (n, width)
        Payload bytes of the frames of one message (zero padded).
    """

    def __init__(self, data: np.ndarray):
        if data.ndim != 2 or data.dtype != np.uint8:
            raise ValueError("payload must be a 2-D uint8 array")
        if data.shape[1] < 8:
            data = np.pad(data, ((0, 0), (0, 8 - data.shape[1])))
        self.data = data
        self.n = data.shape[0]
        self.width = data.shape[1]
        self._words: dict[tuple[int, bool], np.ndarray] = {}

    def window_start(self, field: BitField) -> int:
        """First byte of the 8-byte window that holds ``field`` (shared where possible)."""
        return max(0, min(field.first_byte, self.width - 8))

    def word(self, first: int, big_endian: bool) -> np.ndarray:
        """Bytes ``first .. first + 7`` of every frame as one uint64 (native byte order)."""
        key = (first, big_endian)
        w = self._words.get(key)
        if w is None:
            block = self.data[:, first:first + 8]
            if block.shape[1] < 8:
                block = np.pad(block, ((0, 0), (0, 8 - block.shape[1])))
            block = np.ascontiguousarray(block)
            w = block.view(_U64_BE if big_endian else _U64).reshape(self.n)
            if w.dtype.byteorder not in ("=", "|"):
                w = w.astype(np.uint64)
            self._words[key] = w
        return w

    def byte(self, index: int) -> np.ndarray:
        """Byte ``index`` of every frame as uint64 (zeros past the payload width)."""
        if index >= self.width:
            return np.zeros(self.n, np.uint64)
        return self.data[:, index].astype(np.uint64)

    @staticmethod
    def _top_aligned(field: BitField, ws: int) -> bool:
        """Whether the field ends at the top of its word (the shift leaves nothing above it)."""
        if field.big_endian:
            return field.msb_position == 8 * ws
        return field.start - 8 * ws + field.length == 64

    def number(self, field: BitField) -> np.ndarray:
        """The field as a number: uint64 (unsigned), int64 (signed) or float64 (floats).

        For integers in one word this is two shifts: left until the field's MSB is bit 63,
        then right by ``64 - length`` (arithmetic for signed fields, which sign-extends).
        Floats and 9-byte fields go through :meth:`raw` and :func:`raw_to_number`.
        """
        ws = self.window_start(field)
        length = field.length
        if field.big_endian:
            left = field.msb_position - 8 * ws
        else:
            left = 64 - (field.start - 8 * ws) - length
        if field.is_float or left < 0 or left + length > 64:  # float, or 9 bytes
            return raw_to_number(self.raw(field), field)
        word = self.word(ws, field.big_endian)
        right = 64 - length
        x = word << np.uint64(left) if left else word
        if field.signed:
            x = x.view(np.int64)
            if right:
                if left:
                    np.right_shift(x, np.int64(right), out=x)
                else:
                    x = x >> np.int64(right)
        elif right:
            if left:
                np.right_shift(x, np.uint64(right), out=x)
            else:
                x = x >> np.uint64(right)
        return x

    def raw(self, field: BitField) -> np.ndarray:
        """The field's bits as unsigned integers (uint64), right aligned."""
        length = field.length
        ws = self.window_start(field)
        if field.big_endian:
            offset = field.msb_position - 8 * ws
            word = self.word(ws, True)
            if offset + length <= 64:
                out = word >> np.uint64(64 - offset - length)
            else:  # 9 bytes: the field ends in byte ws + 8
                r = 72 - offset - length
                out = (word << np.uint64(8 - r)) | (self.byte(ws + 8) >> np.uint64(r))
        else:
            shift = field.start - 8 * ws
            word = self.word(ws, False)
            out = word >> np.uint64(shift)
            if shift + length > 64:
                out = out | (self.byte(ws + 8) << np.uint64(64 - shift))
        if length < 64 and not self._top_aligned(field, ws):
            out = out & np.uint64((1 << length) - 1)
        return out


def raw_to_number(raw: np.ndarray, field: BitField) -> np.ndarray:
    """Interpret right-aligned raw bits: unsigned, sign-extended int64, or IEEE float64.

    Parameters
    ----------
    raw : ndarray of uint64
        Output of :meth:`PayloadWords.raw`.
    field : BitField
        The layout the bits came from.

    Returns
    -------
    ndarray
        uint64 (unsigned), int64 (signed) or float64 (floats).
    """
    if field.is_float:
        if field.length == 64:
            return raw.view(np.float64)
        bits, small = ((np.uint32, np.float32) if field.length == 32
                       else (np.uint16, np.float16))
        with np.errstate(invalid="ignore"):  # signalling NaNs stay NaN
            return raw.astype(bits).view(small).astype(np.float64)
    if field.signed:
        if field.length == 64:
            return raw.view(np.int64)
        sign = np.int64(1 << (field.length - 1))
        return (raw.astype(np.int64) ^ sign) - sign
    return raw
