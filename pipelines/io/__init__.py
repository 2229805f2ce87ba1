"""Recording formats: CAN logs (with DBC decoding), MCAP, plain tables → signals.

The hand-offs between the modules of this package are two small declared types of
:mod:`pipelines.io.frames`: :class:`FrameTable` (raw CAN frames, columnar) and
:class:`SignalSeries` (one decoded signal: its own sample times and values, before
resampling). :mod:`pipelines.ingest` turns signals into the canonical signal table.
"""
from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pandas as pd


def read_signal_table(path: str | os.PathLike[str], signals: Any = None,
                      required: tuple[str, ...] = (), uniform: bool = False) -> pd.DataFrame:
    """A signal table from a recording plus channel map, or from a saved table.

    See :func:`pipelines.ingest.read_signal_table` (imported lazily: the ingest step uses
    the readers of this package). This entry checks only ``time`` and ``required``; the
    caller checks its own channel.
    """
    from pipelines.ingest import read_signal_table as _read

    return _read(path, signals, required=required, uniform=uniform)
