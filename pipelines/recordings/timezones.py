"""Which clock a recording's start time is on, and placing a wall clock in UTC.

Per-format defaults (a driveline engineer's logs, as the tools write them):

=================  ==========================================================================
BLF, ASC, TRC      the logging PC's local wall clock, no zone stated (BLF's SYSTEMTIME, the
                   ASC ``date``/trigger block, PEAK's ``$STARTTIME``): placed in UTC by the
                   channel map's ``[recording] timezone`` or ``--timezone``; without a zone
                   the wall clock is shown as if it were UTC, and a warning says so
candump, CSV, MF4  Unix epoch times (UTC) as the loggers write them; a zone only says how
                   to show the start. An MF4 bus log whose header has the local-time flag
                   (python-can's writer) is a wall clock, as BLF
MCAP, tables       as the file states (MCAP log times are ns since the epoch)
=================  ==========================================================================

Times inside ptoid are always UTC (``start_time_utc``); the zone goes into the metadata
(``timezone``, ``utc_offset``) and the report shows the start in UTC and in that zone.
"""

from __future__ import annotations

import datetime as dt
import zoneinfo
from typing import Any

from sim.errors import ConfigError

#: CAN log suffixes whose start time is the logging PC's wall clock
WALL_CLOCK_SUFFIXES = (".blf", ".asc", ".trc")


def check_zone(name: str, *, field: str = "--timezone") -> str:
    """``name`` when it is an IANA time zone (``Europe/Berlin``, ``UTC``), else a one-line
    :class:`ConfigError` naming ``field``."""
    try:
        zoneinfo.ZoneInfo(str(name))
    except (zoneinfo.ZoneInfoNotFoundError, ValueError):
        raise ConfigError(f"unknown time zone {name!r}; expected an IANA name such as "
                          "\"Europe/Berlin\" or \"UTC\"", field=field) from None
    return str(name)


def map_with_timezone(signals: Any, zone: str) -> Any:
    """The channel map ``signals`` (a path or a
    :class:`~pipelines.recordings.signals.SignalMap`) with its ``[recording] timezone``
    replaced by ``zone`` (checked)."""
    import dataclasses

    from pipelines.recordings.signals import SignalMap, load_signal_map

    zone = check_zone(zone)
    smap = signals if isinstance(signals, SignalMap) else load_signal_map(signals)
    return dataclasses.replace(smap, timezone=zone)


def is_wall_clock(name: str) -> bool:
    """Whether a file name's format states its start as a wall clock without a zone."""
    return name.lower().removesuffix(".gz").endswith(WALL_CLOCK_SUFFIXES)


def wall_clock_offset_ns(wall_ns: int, zone: str) -> int:
    """The zone's UTC offset, ns, at the wall-clock time ``wall_ns`` (ns, read as if UTC)."""
    wall = dt.datetime.fromtimestamp(wall_ns / 1e9, tz=dt.UTC).replace(tzinfo=None)
    off = zoneinfo.ZoneInfo(zone).utcoffset(wall)
    return int(round(off.total_seconds() * 1e9)) if off is not None else 0


def offset_text(utc_ns: int, zone: str) -> str:
    """``+02:00``: the zone's offset from UTC at the UTC time ``utc_ns``."""
    t = dt.datetime.fromtimestamp(utc_ns / 1e9, tz=dt.UTC).astimezone(zoneinfo.ZoneInfo(zone))
    off = t.utcoffset() or dt.timedelta(0)
    sign = "-" if off < dt.timedelta(0) else "+"
    minutes = abs(int(off.total_seconds())) // 60
    return f"{sign}{minutes // 60:02d}:{minutes % 60:02d}"


def clock_metadata(name: str, kind: str, start_utc_ns: int | None, zone: str | None,
                   wall: bool | None = None) -> dict[str, str | None]:
    """The ``timezone`` metadata of a signal table (``wall``: what the file itself says of
    its clock, :attr:`~pipelines.recordings.io.frames.ReadReport.wall_clock`; None: the
    format's default).

    Returns
    -------
    dict
        ``clock``: ``"wall clock"`` (BLF/ASC/TRC), ``"epoch"`` (the file's times are UTC)
        or ``"relative"`` (no absolute start); ``timezone``: the IANA zone or None;
        ``utc_offset``: the zone's offset at the start (``"+02:00"``) or None.
    """
    if start_utc_ns is None:
        clock = "relative"
    elif kind == "can" and (is_wall_clock(name) if wall is None else wall):
        clock = "wall clock"
    else:
        clock = "epoch"
    off = offset_text(start_utc_ns, zone) if zone and start_utc_ns is not None else None
    return {"clock": clock, "timezone": zone, "utc_offset": off}


def local_text(start_utc_ns: int, zone: str) -> str:
    """``2026-07-14 14:30:05.250 Europe/Berlin (UTC+02:00)``: the start in the zone."""
    t = dt.datetime.fromtimestamp(start_utc_ns / 1e9, tz=dt.UTC).astimezone(
        zoneinfo.ZoneInfo(zone))
    ms = round(t.microsecond / 1000)
    stamp = t.strftime("%Y-%m-%d %H:%M:%S") + (f".{ms:03d}" if 0 < ms < 1000 else "")
    return f"{stamp} {zone} (UTC{offset_text(start_utc_ns, zone)})"
