"""Files of the fatigue job: the S-N curve TOML and the fatigue figure (shared by
``ptoid fatigue``, the report and the batch)."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import numpy as np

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


def plot_fatigue(path: str, cycles: F.Cycles, bins: int) -> None:
    """Write the range histogram, from-to matrix and level crossings as one PNG."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 4))
    FigureCanvasAgg(fig)
    ax1, ax2, ax3 = fig.subplots(1, 3)
    h = F.range_histogram(cycles, nbins=bins)
    ax1.bar(h.edges[:-1], h.count, width=np.diff(h.edges), align="edge")
    ax1.set(xlabel="torque range (N·m)", ylabel="cycles", title="Rainflow range histogram")
    m = F.from_to_matrix(cycles, bins)
    e = m.row_edges
    im = ax2.pcolormesh(e, e, np.where(m.count > 0, m.count, np.nan).T, shading="flat")
    fig.colorbar(im, ax=ax2, label="cycles")
    ax2.set(xlabel="from (N·m)", ylabel="to (N·m)", title="From-to matrix")
    lc = m.level_crossings()
    ax3.semilogx(np.maximum(lc.count, 0.5), lc.level, drawstyle="steps-mid")
    ax3.set(xlabel="crossings (mean up/down)", ylabel="torque level (N·m)",
            title="Level crossings")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
