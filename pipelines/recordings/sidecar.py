"""Where a recording's own channel map lives: ``RECORDING.signals.toml`` beside it.

Every command that reads a recording (fit, fatigue, report, batch, regress) uses the map
given with ``--signals`` and otherwise this sidecar, so that ``ptoid fit x.blf`` works
wherever ``ptoid batch x.blf`` does.
"""

from __future__ import annotations

from pathlib import Path


def sidecar_map(recording: Path) -> Path | None:
    """The recording's own channel map ``RECORDING.signals.toml`` (or ``STEM.signals.toml``),
    if there is one."""
    for cand in (recording.with_name(recording.name + ".signals.toml"),
                 recording.with_name(recording.stem + ".signals.toml")):
        if cand.is_file():
            return cand
    return None
