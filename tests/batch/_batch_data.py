"""Test data: copies of committed synthetic recordings (with their sidecars and the DBC folder,
so the maps' relative DBC paths hold) and a corrupt recording."""

from __future__ import annotations

import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SYN = ROOT / "data" / "synthetic"
DBC = ROOT / "data" / "dbc"
GOOD = ("linear.blf", "linear.mcap", "backlash.blf", "freeplay-overrun.log")


def copy_recordings(dest: Path, names: tuple[str, ...] = GOOD, *, truth: bool = False
                    ) -> list[Path]:
    """Copy recordings with their ``.signals.toml`` (and ``.truth.json``) into ``dest``;
    ``dest/../dbc`` gets the DBC files."""
    dest.mkdir(parents=True, exist_ok=True)
    if not (dest.parent / "dbc").exists():
        shutil.copytree(DBC, dest.parent / "dbc")
    out = []
    for n in names:
        shutil.copy2(SYN / n, dest / n)
        shutil.copy2(SYN / f"{n}.signals.toml", dest / f"{n}.signals.toml")
        if truth:
            shutil.copy2(SYN / f"{n}.truth.json", dest / f"{n}.truth.json")
        out.append(dest / n)
    return out


def add_corrupt(dest: Path, name: str = "corrupt.blf") -> Path:
    """A BLF cut short (the ingest refuses it without --salvage)."""
    p = dest / name
    p.write_bytes((SYN / "backlash.blf").read_bytes()[:5000])
    shutil.copy2(SYN / "backlash.blf.signals.toml", dest / f"{name}.signals.toml")
    return p


