"""The committed synthetic recordings (``data/synthetic``) for the regression tests: ingested
once per session with their channel maps, edges trimmed as ``ident.fit`` does, with the truth
written beside each file (``<file>.truth.json``)."""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path
from typing import Any

import pandas as pd

SYNTHETIC = Path(__file__).resolve().parents[2] / "data" / "synthetic"


def recordings(exclude: tuple[str, ...] = ("hooke",)) -> list[str]:
    """File names of the committed recordings (not their sidecars), minus ``exclude`` cases."""
    out = []
    for f in sorted(SYNTHETIC.iterdir()):
        if not f.is_file() or f.name.endswith((".toml", ".json")):
            continue
        if not (SYNTHETIC / (f.name + ".truth.json")).exists():
            continue
        if f.name.split(".")[0] in exclude:
            continue
        out.append(f.name)
    return out


@lru_cache(maxsize=32)
def table(name: str) -> pd.DataFrame:
    """The ingested signal table of a recording (cached; do not modify)."""
    from pipelines.recordings.ingest import ingest

    path = SYNTHETIC / name
    return ingest(str(path), str(path) + ".signals.toml").table


@lru_cache(maxsize=32)
def truth(name: str) -> dict[str, Any]:
    """The truth file of a recording."""
    return dict(json.loads((SYNTHETIC / (name + ".truth.json")).read_text()))


def case(name: str) -> str:
    """The element set (case) of a recording, e.g. ``freeplay-overrun``."""
    return name.split(".")[0]
