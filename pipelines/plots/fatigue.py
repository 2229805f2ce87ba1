"""The fatigue figure of ``ptoid fatigue --plot`` and the report: rainflow range histogram,
from-to matrix and level crossings."""

from __future__ import annotations

import numpy as np

from ident import fatigue as F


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
