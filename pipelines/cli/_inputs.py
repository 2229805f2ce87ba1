"""The recording inputs of ``ingest``, ``fit``, ``fatigue`` and ``report``: one file, several
files of one session, or ``--session DIR|GLOB`` (:mod:`pipelines.recordings.session`).

No imports beyond the standard library at registration.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sim.errors import ConfigError

if TYPE_CHECKING:
    from pipelines.recordings.session import Session


def add_inputs(p: argparse.ArgumentParser, dest: str = "recording",
               metavar: str = "RECORDING", what: str = "CAN/MCAP/MF4 recording or table"
               ) -> None:
    """Add the positional recording(s) and ``--session``."""
    p.add_argument(dest, metavar=metavar, nargs="*",
                   help=f"{what}; several files are one session (a logger's split files), "
                   "stitched in the order of their start times")
    p.add_argument("--session", metavar="DIR|GLOB",
                   help="a session: every recording in folder DIR, or the files matching GLOB "
                   "(quote it), read as one recording in time order; gaps and overlaps "
                   "between files are reported")


def recording_of(args: argparse.Namespace, dest: str = "recording") -> Path | Session:
    """The input: a path, or a :class:`~pipelines.recordings.session.Session`."""
    from pipelines.recordings.session import open_input

    return open_input([str(x) for x in getattr(args, dest) or []],
                      getattr(args, "session", None))


def channel_map(inp: Path | Session, signals: Any, *, required: bool = True) -> Any:
    """``signals`` if given, else the sidecar map (a session's: beside its files); a
    one-line error when ``required`` and there is none."""
    if signals is not None:
        return signals
    from pipelines.recordings.session import Session
    from pipelines.recordings.sidecar import sidecar_map

    found = inp.sidecar() if isinstance(inp, Session) else sidecar_map(Path(inp))
    if found is None and required:
        first = inp.files[0] if isinstance(inp, Session) else Path(inp)
        raise ConfigError(f"{inp}: no channel map: give --signals signals.toml or put "
                          f"{first.name}.signals.toml beside it (see `ptoid init-signals`)",
                          field="--signals")
    return found
