"""MCAP recordings (JSON, protobuf, ROS 2) → :class:`~pipelines.recordings.io.frames.SignalSeries`.

:func:`read_mcap` reads sources ``"/topic.field.path"``; :func:`mcap_contents` lists what a
file holds; :class:`JsonDecoderFactory` is the JSON decoder the ``mcap`` package lacks.
Writers for tests and synthetic recordings are in :mod:`pipelines.recordings.io.mcap_write`.
The block convention (arrays of samples per message) is documented in ``docs/mcap.md``.
"""

from .decoders import JsonDecoderFactory
from .reader import mcap_contents, read_mcap

__all__ = ["JsonDecoderFactory", "mcap_contents", "read_mcap"]
