"""The committed set of synthetic recordings (``data/synthetic/``), regenerated bit for bit.

Every case is a driveline file of ``data/synthetic/configs/`` recorded for a few seconds
with a fixed seed into one or two formats; ``write_dataset(out_dir)`` rewrites them all
(``ptoid synth data/synthetic``). Nothing depends on the wall clock: fixed seeds, the fixed
start time :data:`~pipelines.synthetic.recording.START_TIME`, fixed writer settings.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from pipelines.config import load_config
from pipelines.synthetic.recording import make_recording
from pipelines.synthetic.sensors import SensorSpec
from pipelines.synthetic.writers import write_recording

__all__ = ["CASES", "CONFIG_DIR", "Case", "write_case", "write_dataset"]

#: Driveline files of the committed cases.
CONFIG_DIR = Path(__file__).resolve().parents[2] / "data" / "synthetic" / "configs"


@dataclass(frozen=True)
class Case:
    """One committed recording: driveline file, length, seed, formats, sensor settings."""

    name: str
    duration: float
    seed: int
    formats: tuple[str, ...]
    sensors: SensorSpec = field(default_factory=SensorSpec)


CASES: tuple[Case, ...] = (
    Case("linear", 3.0, 1, (".blf", ".mcap")),
    Case("backlash", 3.0, 2, (".asc", ".blf")),
    # the rear p.t.o. message from source address 0xF0 instead of the DBC's 0x80:
    # a reader must match J1939 messages by PGN
    Case("overrun", 3.0, 3, (".log", ".blf"), SensorSpec(source_addresses={"RearPTO": 0xF0})),
    Case("freeplay-overrun", 3.0, 4, (".mcap", ".log")),
    Case("slip", 3.0, 5, (".blf", ".asc")),
    Case("hooke", 3.0, 6, (".mcap", ".blf")),
)


def write_case(case: Case, out_dir: Path, config_dir: Path = CONFIG_DIR,
               formats: tuple[str, ...] | None = None) -> list[Path]:
    """Record one case into ``out_dir`` (``<name><suffix>`` and its sidecars)."""
    cfg = load_config(config_dir / f"{case.name}.toml")
    rec = make_recording(cfg, case.duration, seed=case.seed, sensors=case.sensors,
                         name=case.name)
    written: list[Path] = []
    for suffix in formats or case.formats:
        written += write_recording(rec, out_dir / f"{case.name}{suffix}")
    return written


def write_dataset(out_dir: str | Path, config_dir: str | Path = CONFIG_DIR,
                  names: tuple[str, ...] = ()) -> list[Path]:
    """Regenerate the committed recordings (all, or the cases named) into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    known = {c.name for c in CASES}
    unknown = set(names) - known
    if unknown:
        raise ValueError(f"unknown case(s) {sorted(unknown)}; cases: {', '.join(sorted(known))}")
    written: list[Path] = []
    for case in CASES:
        if not names or case.name in names:
            written += write_case(case, out, Path(config_dir))
    return written
