"""Synthetic rig recordings: sensor models, CAN/MCAP/table encodings and their writers.

``make_recording(config, duration, seed=..., sensors=SensorSpec(...))`` simulates a driveline
and samples it the way a rig would; ``write_recording(rec, path)`` writes it by suffix
(``.blf .asc .log .mcap .parquet .csv``) with a ``*.truth.json`` and a ``*.signals.toml``
beside it. See ``docs/synthetic.md``.
"""

from pipelines.synthetic.recording import Recording, Stream, make_recording
from pipelines.synthetic.sensors import SensorSpec
from pipelines.synthetic.writers import write_recording

__all__ = ["Recording", "SensorSpec", "Stream", "make_recording", "write_recording"]
