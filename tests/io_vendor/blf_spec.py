"""BLF files written from the format description (not with python-can's writer).

The layouts are those of Vector's ``binlog_objects.h`` as documented by Toby Lorenz'
``vector_blf`` library: a 144-byte file header ("LOGG", SYSTEMTIME start and stop: the
logging PC's wall clock), top-level LOG_CONTAINER objects (type 10, compression 0 = none or
2 = zlib, 16-byte container header), each padded by ``object size % 4`` bytes, whose payloads
concatenate to one stream of objects: an object may straddle two containers. In the stream:

======================  ====  ==========================================================
CAN_MESSAGE             1     channel H, flags B (0x01 Tx, 0x80 RTR), dlc B, id L, data 8
CAN_MESSAGE2            86    as CAN_MESSAGE, then frame length L, bit count B, 3 reserved
CAN_ERROR_EXT           73    channel H, length H, flags L, ecc B, position B, dlc B, res B,
                              frame length L, id L, flags ext H, res H, data 8
CAN_FD_MESSAGE          100   channel H, flags B, dlc B, id L, frame length L, arb bit count
                              B, FD flags B (EDL 1, BRS 2, ESI 4), valid bytes B, res B,
                              res L, data 64, res L
CAN_FD_MESSAGE_64       101   channel B, dlc B, valid bytes B, tx count B, id L, frame length
                              L, flags L (RTR 0x10, EDL 0x1000, BRS 0x2000, ESI 0x4000), btr
                              arb L, btr data L, brs offset L, crc del offset L, bit count H,
                              dir B, ext data offset B, crc L, data (valid bytes), ext data
======================  ====  ==========================================================

Object headers: version 1 (flags L: 1 = 10 µs, 2 = 1 ns units; client index H; object
version H; timestamp Q) or version 2 (flags L, timestamp status B, res B, object version H,
timestamp Q, original timestamp Q). An id's bit 31 marks a 29-bit id.
"""

from __future__ import annotations

import datetime as dt
import struct
import zlib
from collections.abc import Callable
from pathlib import Path

from .frames import Frame

CAN_MESSAGE = 1
LOG_CONTAINER = 10
CAN_ERROR_EXT = 73
CAN_MESSAGE2 = 86
APP_TEXT = 65  # an object type the readers skip
CAN_FD_MESSAGE = 100
CAN_FD_MESSAGE_64 = 101
EXT = 0x80000000


def systemtime(t: dt.datetime) -> tuple[int, ...]:
    """SYSTEMTIME fields (year, month, day of week 0=Sunday, day, h, min, s, ms)."""
    return (t.year, t.month, (t.weekday() + 1) % 7, t.day, t.hour, t.minute, t.second,
            t.microsecond // 1000)


def _id(f: Frame) -> int:
    return f.ident | (EXT if f.ext else 0)


def body(f: Frame, otype: int, *, ext_data: bool = False, hsize: int = 32) -> bytes:
    """The object body (after the object header of ``hsize`` bytes) of a frame as object
    type ``otype``."""
    if otype in (CAN_MESSAGE, CAN_MESSAGE2):
        flags = 0x80 if f.remote else 0
        b = struct.pack("<HBBL8s", f.bus, flags, f.code, _id(f), f.data.ljust(8, b"\0"))
        if otype == CAN_MESSAGE2:
            b += struct.pack("<LB3x", 0, 0)
        return b
    if otype == CAN_ERROR_EXT:
        return struct.pack("<HHLBBBxLLH2x8s", f.bus, 0, 0, 0, 0, f.code, 0, _id(f), 0,
                           f.data.ljust(8, b"\0"))
    if otype == CAN_FD_MESSAGE:
        fd_flags = (1 if f.fd else 0) | (2 if f.brs else 0) | (4 if f.esi else 0)
        return struct.pack("<HBBLLBBBBL64sL", f.bus, 0x80 if f.remote else 0, f.code, _id(f),
                           0, 0, fd_flags, len(f.data), 0, 0, f.data.ljust(64, b"\0"), 0)
    if otype == CAN_FD_MESSAGE_64:
        flags = ((0x10 if f.remote else 0) | (0x1000 if f.fd else 0)
                 | (0x2000 if f.brs else 0) | (0x4000 if f.esi else 0))
        ext_off = hsize + 40 + len(f.data) if ext_data else 0  # from the object's start
        head = struct.pack("<BBBBLLLLLLLHBBL", f.bus, f.code, len(f.data), 0, _id(f), 0,
                           flags, 0, 0, 0, 0, 0, 0, ext_off, 0)
        return head + f.data + (struct.pack("<LL", 0x11111111, 0x22222222) if ext_data else b"")
    raise ValueError(otype)


def obj(otype: int, payload: bytes, t_ns: int, *, version: int = 1) -> bytes:
    """One object: base header, header v1/v2, payload, ``size % 4`` padding.

    Times are written in 10 µs units (flags 1) when ``t_ns`` is a multiple of 10 µs, else
    in ns (flags 2), as CANoe mixes them.
    """
    ten = t_ns % 10_000 == 0
    flags = 1 if ten else 2
    stamp = t_ns // 10_000 if ten else t_ns
    if version == 1:
        hdr = struct.pack("<LHHQ", flags, 0, 0, stamp)
    else:
        hdr = struct.pack("<LBxHQQ", flags, 0, 0, stamp, 0)
    hsize = 16 + len(hdr)
    size = hsize + len(payload)
    return (struct.pack("<4sHHLL", b"LOBJ", hsize, version, size, otype) + hdr + payload
            + b"\0" * (size % 4))


def default_kind(k: int, f: Frame) -> int:
    """The object type a CANoe-like logger uses for frame number ``k``: classic frames as
    CAN_MESSAGE, CAN_MESSAGE2 and (on FD channels) CAN_FD_MESSAGE(_64) in turn, FD frames as
    either FD type, error frames as CAN_ERROR_EXT."""
    if f.error:
        return CAN_ERROR_EXT
    if f.fd:
        return (CAN_FD_MESSAGE, CAN_FD_MESSAGE_64)[k % 2]
    return (CAN_MESSAGE, CAN_MESSAGE2, CAN_FD_MESSAGE, CAN_FD_MESSAGE_64)[k % 4]


def stream(frames: list[Frame], kind: Callable[[int, Frame], int] = default_kind, *,
           skipped_every: int = 0) -> tuple[bytes, int]:
    """The object stream of ``frames`` (and, every ``skipped_every`` frames, an object of a
    type the readers skip) and the number of objects."""
    parts = []
    count = 0
    for k, f in enumerate(frames):
        otype = kind(k, f)
        version = 2 if k % 5 == 4 else 1
        ext = otype == CAN_FD_MESSAGE_64 and k % 3 == 0
        parts.append(obj(otype, body(f, otype, ext_data=ext, hsize=24 + 8 * version),
                         f.t_ns, version=version))
        count += 1
        if skipped_every and k % skipped_every == 0:
            parts.append(obj(APP_TEXT, struct.pack("<LLL", 0, 5, 0) + b"hello\0\0\0", f.t_ns))
            count += 1
    return b"".join(parts), count


def containers(data: bytes, size: int, compression: str) -> bytes:
    """``data`` cut into log containers of ``size`` uncompressed bytes (cuts fall inside
    objects). ``compression``: ``"zlib"``, ``"none"`` or ``"mixed"`` (alternating)."""
    out = []
    for k, a in enumerate(range(0, len(data), size)):
        chunk = data[a:a + size]
        z = compression == "zlib" or (compression == "mixed" and k % 2 == 0)
        payload = zlib.compress(chunk, 6) if z else chunk
        osize = 32 + len(payload)
        out.append(struct.pack("<4sHHLL", b"LOBJ", 16, 1, osize, LOG_CONTAINER)
                   + struct.pack("<H6xL4x", 2 if z else 0, len(chunk)) + payload
                   + b"\0" * (osize % 4))
    return b"".join(out)


def write_blf(path: Path, frames: list[Frame], start: dt.datetime, *,
              kind: Callable[[int, Frame], int] = default_kind, container: int = 4096,
              compression: str = "zlib", skipped_every: int = 0) -> Path:
    """A BLF file of ``frames`` whose header start is the wall clock ``start`` (naive)."""
    objs, count = stream(frames, kind, skipped_every=skipped_every)
    body_ = containers(objs, container, compression)
    stop = start + dt.timedelta(microseconds=(frames[-1].t_ns // 1000) if frames else 0)
    header = struct.pack("<4sLBBBBBBBBQQLL8H8H", b"LOGG", 144, 2, 17, 0, 1, 4, 7, 1, 0,
                         144 + len(body_), 144 + len(objs), count, 0, *systemtime(start),
                         *systemtime(stop))
    path.write_bytes(header.ljust(144, b"\0") + body_)
    return path
