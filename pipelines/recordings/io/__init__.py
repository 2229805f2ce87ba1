"""Recording formats: CAN logs (with DBC decoding), MCAP, plain tables → signals.

The hand-offs between the modules of this package are two small declared types of
:mod:`pipelines.recordings.io.frames`: :class:`FrameTable` (raw CAN frames, columnar) and
:class:`SignalSeries` (one decoded signal: its own sample times and values, before
resampling). :mod:`pipelines.recordings.ingest` turns signals into the canonical signal table.
"""
from __future__ import annotations
