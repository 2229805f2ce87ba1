"""The recording types ptoid reads, by file suffix: the one registry (no imports).

:func:`pipelines.recordings.ingest.recording_kind` tells them apart (``.gz`` looked through;
a python-can CSV log by its header); ``ptoid batch`` finds recordings in folders by these
suffixes.
"""

from __future__ import annotations

#: CAN logs (python-can formats; frames decoded through the DBC of the channel map); an
#: ``.mf4`` without CAN bus logging holds decoded signals and is a table, told by its channel
#: groups (:func:`pipelines.recordings.io.mf4_signals.is_bus_log`)
CAN_SUFFIXES = (".blf", ".asc", ".log", ".trc", ".mf4")
#: DAQ tables / saved signal tables
TABLE_SUFFIXES = (".csv", ".parquet", ".pq")
#: MCAP files (decoded signals)
MCAP_SUFFIXES = (".mcap",)
#: every recording type
RECORDING_SUFFIXES = CAN_SUFFIXES + MCAP_SUFFIXES + TABLE_SUFFIXES
