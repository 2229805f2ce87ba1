"""Files of the fatigue job: the S-N curve TOML and the fatigue figure (shared by
``ptoid fatigue``, the report and the batch)."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from ident import fatigue as F
from sim.errors import PtoidError


class FatigueInputError(PtoidError, ValueError):
    """The input file, channel or S-N curve of ``ptoid fatigue`` is unusable."""


def load_sn_curve(path: str) -> tuple[F.SNCurve, dict[str, Any]]:
    """Read an S-N curve TOML (``[sn_curve]``, optional ``[damage]``; docs/fatigue.md)."""
    p = Path(path)
    try:
        doc = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise FatigueInputError(f"{p}: invalid TOML: {exc}") from None
    if "sn_curve" not in doc:
        raise FatigueInputError(f"{p}: missing table [sn_curve] (see docs/fatigue.md)")
    try:
        curve = F.SNCurve.from_dict(doc["sn_curve"], source=f"{p} [sn_curve]")
    except ValueError as exc:
        raise FatigueInputError(str(exc)) from None
    dmg = dict(doc.get("damage", {}))
    unknown = set(dmg) - {"miner", "mean_stress", "ultimate", "symmetric"}
    if unknown:
        raise FatigueInputError(f"{p} [damage]: unknown key(s) {sorted(unknown)}")
    try:  # a Miner rule and the curve's own branch below the knee contradict each other
        curve.cycles_to_failure([curve.s_knee], dmg.get("miner"))
    except ValueError as exc:
        raise FatigueInputError(f"{p}: {exc}") from None
    return curve, dmg


def miner_damage_of(cycles: F.Cycles, curve: F.SNCurve, options: dict[str, Any],
                    source: str) -> dict[str, Any]:
    """Miner damage of ``cycles`` on an S-N curve read by :func:`load_sn_curve` (its
    ``[damage]`` ``options``), JSON-ready; a curve the cycles cannot use raises
    :class:`FatigueInputError` naming ``source``."""
    try:
        d = F.miner_damage(cycles, curve, miner=options.get("miner"),
                           mean_stress=options.get("mean_stress"),
                           ultimate=options.get("ultimate"),
                           symmetric=bool(options.get("symmetric", False)))
    except ValueError as exc:
        raise FatigueInputError(f"{source}: {exc}") from None
    return d.to_dict()  # type: ignore[no-any-return]
