"""ASC files written as CANoe/CANalyzer write them (Vector's "ASCII logging format"), not
with python-can's writer.

Header: ``date <weekday> <month> <day> <time> <year>`` in the logging PC's locale (English or
German names, 12 h with ``am/pm`` or 24 h, with or without milliseconds), ``base hex|dec
timestamps absolute|relative``, ``[no] internal events logged``, a version comment; then one
or more ``Begin Triggerblock <date>`` ... ``End TriggerBlock`` blocks. Frame lines::

    <t> <ch>  <id>[x]  Rx|Tx  d <dlc> <bytes>  Length = <ns> BitCount = <n> ID = <id>[x]
    <t> <ch>  <id>[x]  Rx|Tx  r [<dlc>]
    <t> <ch>  ErrorFrame
    <t> CANFD <ch> Rx|Tx <id>[x] [<name>] <brs> <esi> <dlc> <len> <bytes> <duration>
        <length> <flags> <crc> <btr arb> <btr data> <btr ext arb> <btr ext data>

Ids, DLCs and data bytes are in the header's base; the CANFD data length is decimal, its
flags are hex (0x10 remote, 0x1000 EDL: a CAN FD frame, 0x2000 BRS, 0x4000 ESI).
``timestamps relative``: each time is the time since the previous event.
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path

from .frames import Frame

EN_DAYS = ("Mon", "Tue", "Wed", "Thu", "Fri", "Sat", "Sun")
DE_DAYS = ("Mo", "Di", "Mi", "Do", "Fr", "Sa", "So")
EN_MONTHS = ("Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov",
             "Dec")
DE_MONTHS = ("Jan", "Feb", "Mär", "Apr", "Mai", "Jun", "Jul", "Aug", "Sep", "Okt", "Nov",
             "Dez")
#: German Windows' own short month names (März as "Mrz")
DE_WIN_MONTHS = DE_MONTHS[:2] + ("Mrz",) + DE_MONTHS[3:]


def asc_date(t: dt.datetime, locale: str = "en", clock: int = 12, ms: bool = True) -> str:
    """A CANoe date as the ``date`` line and the trigger block write it.

    ``locale``: ``"en"``, ``"de"`` or ``"de-win"``; ``clock``: 12 (``am/pm``) or 24.
    """
    days = EN_DAYS if locale == "en" else DE_DAYS
    months = {"en": EN_MONTHS, "de": DE_MONTHS, "de-win": DE_WIN_MONTHS}[locale]
    if clock == 12:
        hh = t.hour % 12 or 12
        clk = f"{hh:02d}:{t.minute:02d}:{t.second:02d}"
    else:
        clk = f"{t.hour:02d}:{t.minute:02d}:{t.second:02d}"
    if ms:
        clk += f".{t.microsecond // 1000:03d}"
    if clock == 12:
        clk += " am" if t.hour < 12 else " pm"
    return f"{days[t.weekday()]} {months[t.month - 1]} {t.day} {clk} {t.year}"


def _num(v: int, base: int, width: int = 0) -> str:
    return (f"{v:0{width}X}" if width else f"{v:X}") if base == 16 else str(v)


def line(f: Frame, t_text: str, base: int, *, canfd: bool, name: str = "") -> str:
    """One frame line (``canfd``: the CANFD syntax, else the classic one)."""
    ident = _num(f.ident, base) + ("x" if f.ext else "")
    d = f.data
    if f.error:
        return f"{t_text} {f.bus}  ErrorFrame" if not canfd else \
            f"{t_text} CANFD {f.bus:>3} Rx   ErrorFrame  0 0 0 0 0 0 0 0 0"
    if canfd:
        flags = ((0x10 if f.remote else 0) | (0x1000 if f.fd else 0)
                 | (0x2000 if f.brs else 0) | (0x4000 if f.esi else 0))
        length = 0 if f.remote else len(d)
        body = " ".join(_num(b, base, 2) for b in d) if not f.remote else ""
        nm = f"  {name:>32}" if name else ""
        return (f"{t_text} CANFD {f.bus:>3} Rx   {ident:>9}{nm} {int(f.brs)} {int(f.esi)} "
                f"{_num(f.code, base)} {length:>2} {body}{' ' if body else ''}  130000   "
                f"{140 + 8 * length} {flags:>8x} {0x1A2B3C:>8x} 46500250 4b000150 20000000 "
                "0")
    if f.remote:
        return f"{t_text} {f.bus}  {ident:<15} Rx   r {_num(f.code, base)}"
    body = " ".join(_num(b, base, 2) for b in d)
    return (f"{t_text} {f.bus}  {ident:<15} Rx   d {_num(f.code, base)} {body}  "
            f"Length = 228000 BitCount = 119 ID = {f.ident}{'x' if f.ext else ''}")


def write_asc(path: Path, frames: list[Frame], start: dt.datetime, *, base: int = 16,
              relative: bool = False, locale: str = "en", clock: int = 12, ms: bool = True,
              trigger_blocks: int = 1, canfd: str = "fd", names: bool = False,
              internal_events: bool = True) -> Path:
    """An ASC file of ``frames`` starting at the wall clock ``start``.

    ``canfd``: ``"fd"`` writes FD frames in the CANFD syntax and classic ones in the classic
    syntax, ``"all"`` writes every data and remote frame in the CANFD syntax (a CAN FD
    channel), ``"none"`` only classic lines (no FD frames allowed). ``trigger_blocks``: the
    frames are spread over this many ``Begin Triggerblock`` blocks (times run on).
    """
    stamp = asc_date(start, locale, clock, ms)
    out = [f"date {stamp}",
           f"base {'hex' if base == 16 else 'dec'}  timestamps "
           f"{'relative' if relative else 'absolute'}",
           "internal events logged" if internal_events else "no internal events logged",
           "// version 17.0.0"]
    per = -(-len(frames) // trigger_blocks)
    prev = 0
    for b in range(trigger_blocks):
        part = frames[b * per:(b + 1) * per]
        when = start if b == 0 else start + dt.timedelta(microseconds=part[0].t_ns // 1000
                                                         if part else 0)
        out.append(f"Begin Triggerblock {asc_date(when, locale, clock, ms)}")
        if b == 0:
            out.append(f"{0:>11.6f} Start of measurement")
        for k, f in enumerate(part):
            t = (f.t_ns - prev) if relative else f.t_ns
            prev = f.t_ns
            syntax = canfd == "all" or (canfd == "fd" and f.fd)
            if f.fd and canfd == "none":
                raise ValueError("an FD frame in a file without CANFD lines")
            out.append(line(f, f"{t / 1e9:>11.6f}", base, canfd=syntax and not f.error,
                            name=f"Msg{k}" if names and k % 2 else ""))
            if k % 50 == 7:
                out.append(f"{t / 1e9 if not relative else 0:>11.6f} 1 Statistic: D 12 R 0 "
                           "XD 0 XR 0 E 0 O 0 B 0.10%")
        out.append("End TriggerBlock")
    path.write_text("\n".join(out) + "\n", encoding="latin-1" if locale != "en" else "ascii")
    return path
