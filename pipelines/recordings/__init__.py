"""Recordings in: the readers of every format (:mod:`.io`: CAN logs with their DBC, MCAP,
DAQ tables), the channel map (:mod:`.signals`, :mod:`.sidecar`), units (:mod:`.units`),
resampling (:mod:`.resample`, :mod:`.stream_resample`) and the ingest step that makes the
signal table (:mod:`.ingest`); the suffix registry is :mod:`.formats`."""
