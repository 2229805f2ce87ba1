"""CAN logs: one reader per file format behind one registry, and DBC decoding.

``read_frames(path)`` / ``iter_frames(path)`` (from
:mod:`pipelines.recordings.io.can.registry`) read any python-can log format (``.blf .asc
.log .trc .csv .mf4``, text formats also ``.gz``) into
:class:`pipelines.recordings.io.frames.FrameTable` columns, with a
:class:`~pipelines.recordings.io.frames.ReadReport`.
"""

from __future__ import annotations

from pipelines.recordings.io.can.registry import (
    SUPPORTED_SUFFIXES,
    iter_frames,
    open_frames,
    read_frames,
)

__all__ = ["SUPPORTED_SUFFIXES", "iter_frames", "open_frames", "read_frames"]
