"""The fatigue figure of ``ptoid fatigue --plot`` and the report.

Five panels of the rainflow count of the shaft torque (N·m):

* the range histogram with a **logarithmic count axis** (a few large cycles stay visible
  beside thousands of small ones), bins from 0 to the largest range;
* the **damage share** of each range bin, Σ count·rangeᵐ per bin over the total, for the
  Wöhler exponents of the damage-equivalent loads: where the damage is, whatever the counts;
* the cumulative **load spectrum** (ranges exceeded, log count);
* the from-to matrix and the level crossings (log count, readable ticks).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from ident import fatigue as F

if TYPE_CHECKING:
    from matplotlib.axis import Axis
    from matplotlib.figure import Figure

#: Wöhler exponents of the damage-share panel
DEFAULT_M = (3.0, 5.0, 8.0)


def readable_log_ticks(axis: Axis, lo: float, hi: float) -> None:
    """Plain-number ticks on a logarithmic axis spanning ``lo`` to ``hi``: 1-2-5 steps
    within three decades, whole decades beyond, no minor labels (matplotlib's default
    labels every minor tick of a short log axis as ``2×10¹``, and they overlap)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    decades = np.log10(max(hi, lo * 1.0001) / lo) if lo > 0 else 10.0
    subs: tuple[float, ...] = (1.0, 2.0, 5.0) if decades <= 3 else (1.0,)
    if decades < 0.6:  # less than a factor 4: more steps so that two ticks are shown
        subs = (1.0, 1.5, 2.0, 3.0, 5.0, 7.0)
    axis.set_major_locator(LogLocator(base=10, subs=subs))
    axis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:,.10g}"))
    axis.set_minor_formatter(NullFormatter())


def fatigue_figure(cycles: F.Cycles, bins: int = 32,
                   m: Sequence[float] = DEFAULT_M) -> Figure:
    """The five-panel fatigue figure (see the module docstring).

    Parameters
    ----------
    cycles : Cycles
        Rainflow cycles of the torque (N·m).
    bins : int
        Range bins (equal, from 0 to the largest range) and from-to matrix bins.
    m : sequence of float
        Wöhler exponents of the damage-share panel.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 7.6), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, 6)
    ax_h = fig.add_subplot(grid[0, 0:2])
    ax_d = fig.add_subplot(grid[0, 2:4])
    ax_s = fig.add_subplot(grid[0, 4:6])
    ax_m = fig.add_subplot(grid[1, 0:3])
    ax_l = fig.add_subplot(grid[1, 3:6])

    h = F.range_histogram(cycles, nbins=bins)
    e = np.asarray(h.edges, dtype=float)
    cnt = np.asarray(h.count, dtype=float)
    pos = cnt > 0
    ax_h.bar(e[:-1][pos], cnt[pos], width=np.diff(e)[pos], align="edge", color="tab:blue",
             edgecolor="white", lw=0.4)
    ax_h.set_yscale("log")
    if pos.any():
        top = float(cnt[pos].max())
        ax_h.set_ylim(0.3, top * 2.5)
        readable_log_ticks(ax_h.yaxis, 0.3, top * 2.5)
    ax_h.set(xlabel="torque range (N·m)", ylabel="cycles (log scale)",
             title="Rainflow range histogram")

    r = np.asarray(cycles.range, dtype=float)
    c = np.asarray(cycles.count, dtype=float)
    idx = np.clip(np.searchsorted(e, r, side="left") - 1, 0, e.size - 2)
    mid = 0.5 * (e[:-1] + e[1:])
    for mm, colour in zip(m, ("tab:green", "tab:orange", "tab:red", "tab:purple"),
                          strict=False):
        w = c * np.power(np.maximum(r, 0.0), mm)
        tot = float(w.sum())
        share = np.bincount(idx, weights=w, minlength=e.size - 1) / tot if tot > 0 \
            else np.zeros(e.size - 1)
        ax_d.step(mid, 100 * share, where="mid", color=colour, lw=1.4, label=f"m = {mm:g}")
    ax_d.set(xlabel="torque range (N·m)", ylabel="share of the damage (%)",
             title="Damage by range (Σ count·rangeᵐ)")
    ax_d.set_xlim(e[0], e[-1])
    ax_d.set_ylim(bottom=0)
    ax_d.legend(fontsize=8, title="Wöhler exponent", title_fontsize=8, loc="upper left")

    order = np.argsort(r)[::-1]
    exceed = np.cumsum(c[order])
    if exceed.size:
        ax_s.step(exceed, r[order], where="post", color="tab:blue")
        ax_s.set_xscale("log")
        lo = max(float(exceed.min()), 0.5) * 0.8
        hi = float(exceed.max()) * 1.25
        ax_s.set_xlim(lo, hi)
        readable_log_ticks(ax_s.xaxis, lo, hi)
    ax_s.set(xlabel="cycles with a larger range (log scale)", ylabel="torque range (N·m)",
             title="Load spectrum (ranges exceeded)")

    mat = F.from_to_matrix(cycles, bins)
    me = mat.row_edges
    im = ax_m.pcolormesh(me, me, np.where(mat.count > 0, mat.count, np.nan).T,
                         shading="flat")
    fig.colorbar(im, ax=ax_m, label="cycles")
    ax_m.set(xlabel="from (N·m)", ylabel="to (N·m)", title="From-to matrix")
    ax_m.set_aspect("equal", adjustable="box")

    lc = mat.level_crossings()
    lcc = np.maximum(np.asarray(lc.count, dtype=float), 0.5)
    ax_l.plot(lcc, lc.level, drawstyle="steps-mid", color="tab:blue")
    ax_l.set_xscale("log")
    lo, hi = float(lcc.min()) * 0.8, float(lcc.max()) * 1.25
    ax_l.set_xlim(lo, hi)
    readable_log_ticks(ax_l.xaxis, lo, hi)
    ax_l.set(xlabel="crossings (mean of up and down, log scale)",
             ylabel="torque level (N·m)", title="Level crossings")
    for ax in (ax_h, ax_d, ax_s, ax_l):
        ax.grid(alpha=0.3, which="major")
    return fig


def plot_fatigue(path: str, cycles: F.Cycles, bins: int,
                 m: Sequence[float] = DEFAULT_M) -> None:
    """Write :func:`fatigue_figure` as one PNG."""
    fatigue_figure(cycles, bins, m).savefig(path, dpi=100)
