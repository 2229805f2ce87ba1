"""``--timezone ZONE``: the logging PC's time zone, for every command that reads a recording
(``ingest``, ``fit``, ``report``, ``fatigue``, ``batch``).

BLF, ASC and TRC state their start as the logging PC's wall clock without a zone; the option
places it in UTC (as ``[recording] timezone`` in the channel map does, which it overrides) and
the report shows the start in that zone (:mod:`pipelines.recordings.timezones`). No imports
beyond the standard library at registration.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from sim.errors import ConfigError


def add_timezone_option(p: argparse.ArgumentParser) -> None:
    """Add ``--timezone``."""
    p.add_argument("--timezone", metavar="ZONE",
                   help="IANA time zone of the logging PC (e.g. Europe/Berlin): places a "
                        "BLF/ASC/TRC start, which is its wall clock, in UTC (overrides the "
                        "map's [recording] timezone); the report shows the start in it")


def with_timezone(recording: str | Path, signals: Any, timezone: str | None) -> Any:
    """``signals`` (a map path, a SignalMap or None: the sidecar) with ``timezone`` applied.

    Returns ``signals`` unchanged without a zone; else the loaded
    :class:`~pipelines.recordings.signals.SignalMap` with its ``timezone`` replaced.

    Raises
    ------
    ConfigError
        An unknown zone, or a recording read without a channel map (a signal table states
        its own times: there is nothing to place).
    """
    if timezone is None:
        return signals
    from pipelines.recordings.timezones import check_zone, map_with_timezone

    check_zone(timezone)
    if signals is None:
        from pipelines.recordings.sidecar import sidecar_map

        signals = sidecar_map(Path(recording))
        if signals is None:
            raise ConfigError(f"{recording} is read without a channel map, and its times are "
                              "what it states: --timezone places the wall clock of a CAN log "
                              "read through a map (give --signals)", field="--timezone")
    return map_with_timezone(signals, timezone)
