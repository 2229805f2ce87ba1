"""``candump -L`` logs as can-utils writes them (``lib.c: sprint_canframe``), not with
python-can's writer.

Each line is ``(<s>.<µs>) <interface> <frame>``; the frame is ``<id>#<data>`` with a 3-digit
id for 11-bit and an 8-digit id for 29-bit frames (an error frame: CAN_ERR_FLAG 0x20000000
in its 8-digit id, 8 data bytes), ``<id>#R[<dlc>]`` for a remote frame, ``<id>##<flags><data>``
for CAN FD (one hex digit: 1 BRS, 2 ESI, 4 FDF, which kernels since 5.14 set), and
``<id>#<8 bytes>_<code>`` (or ``R8_<code>``) for a classic frame whose DLC code is 9-15
(``len8_dlc``, candump ``-8``). Upper-case hex, no separators (``-L`` never prints dots).
"""

from __future__ import annotations

from pathlib import Path

from .frames import Frame

CAN_ERR_FLAG = 0x20000000
CAN_ERR_BUSERROR = 0x80


def frame_text(f: Frame, *, fdf: bool = True, raw_dlc: bool = True) -> str:
    """The ``<id>#...`` token of one frame."""
    if f.error:
        return f"{CAN_ERR_FLAG | f.ident:08X}#" + f.data.hex().upper()
    ident = f"{f.ident:08X}" if f.ext else f"{f.ident:03X}"
    code = f"_{f.code:X}" if raw_dlc and not f.fd and f.code > 8 else ""
    if f.remote:
        return f"{ident}#R" + (f"{f.length}" if f.length else "") + (code if f.length == 8
                                                                       else "")
    if f.fd:
        flags = (1 if f.brs else 0) | (2 if f.esi else 0) | (4 if fdf else 0)
        return f"{ident}##{flags:X}" + f.data.hex().upper()
    return f"{ident}#" + f.data.hex().upper() + code


def write_candump(path: Path, frames: list[Frame], start_ns: int, *, fdf: bool = True,
                  raw_dlc: bool = True) -> Path:
    """A ``candump -L`` log; bus ``k`` is interface ``can<k-1>``."""
    lines = []
    for f in frames:
        t = start_ns + f.t_ns
        lines.append(f"({t // 10**9:010d}.{t % 10**9 // 1000:06d}) can{f.bus - 1} "
                     + frame_text(f, fdf=fdf, raw_dlc=raw_dlc))
    path.write_text("\n".join(lines) + "\n", encoding="ascii")
    return path


def bus_errors(frames: list[Frame]) -> list[Frame]:
    """The frames with each error frame made a bus error as the kernel reports it (class
    CAN_ERR_BUSERROR, 8 data bytes), which python-can also reads as an error frame."""
    out = []
    for f in frames:
        if f.error:
            f = Frame(t_ns=f.t_ns, bus=f.bus, ident=CAN_ERR_BUSERROR, ext=True, error=True,
                      code=8, data=bytes([0, 0, 0x88, 0, 0, 0, 0, 0]))
        out.append(f)
    return out
