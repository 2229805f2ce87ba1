"""CAN recordings: log-file readers (→ :class:`~pipelines.io.frames.FrameTable`) and DBC decoding
(:mod:`pipelines.io.can.dbc` → :class:`~pipelines.io.frames.SignalSeries`)."""
