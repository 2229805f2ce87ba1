"""The interference (Campbell) diagram as a PNG: natural-frequency bands against p.t.o. speed
with the excitation order lines (matplotlib, Agg backend; speeds shown in rev/min)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sim.errors import ConfigError
from sim.fleet import CampbellResult
from sim.units import RAD_S_TO_RPM

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def margin_label(margin: float, mode: int, n_modes: int) -> str:
    """Legend text of the margin-widened band of mode ``mode`` (0-based).

    Parameters
    ----------
    margin : float
        Relative margin on each side of the band (0.1: ±10 %).
    mode : int
        Mode index, from 0.
    n_modes : int
        Modes drawn (the mode is named only when there are several).
    """
    which = f"mode {mode + 1}'s band" if n_modes > 1 else "the band"
    return f"±{100 * margin:.3g} % margin around {which}"


def plot_campbell(result: CampbellResult, path: str | os.PathLike[str], *,
                  title: str | None = None, dpi: int = 120) -> Path:
    """Write the interference diagram of ``result`` to ``path`` (PNG) and return the path.

    Bands are shaded per mode (the margin-widened band lighter, with its own legend entry),
    the nominal natural frequency dashed, each order line drawn as f = order·n/60, the
    operating speeds shaded and every crossing inside them marked.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(path)
    if out.suffix.lower() != ".png":
        raise ConfigError(f"no write support for plot format {out.suffix or '(none)'!r}; "
                          "give a .png file", field="--plot")
    if not out.parent.exists():
        raise ConfigError(f"output directory {str(out.parent)!r} does not exist",
                          field="--plot")
    fig = campbell_figure(result, title=title)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out


def campbell_figure(result: CampbellResult, *, title: str | None = None) -> Figure:
    """The interference diagram of ``result`` as a matplotlib Figure (see
    :func:`plot_campbell`); the legend sits right of the axes, off the lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    band = result.band
    n_top = result.max_speed * RAD_S_TO_RPM
    speed = np.linspace(0.0, result.max_speed, 200)
    fig, ax = plt.subplots(figsize=(10, 5))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    f_top = 0.0
    for m in range(band.n_modes):
        lo, hi = float(band.low[m]), float(band.high[m])
        c = colours[m % len(colours)]
        if result.margin > 0:
            ax.axhspan(lo * (1 - result.margin), hi * (1 + result.margin), color=c, alpha=0.12,
                       label=margin_label(result.margin, m, band.n_modes))
        ax.axhspan(lo, hi, color=c, alpha=0.3, label=f"mode {m + 1}: {lo:.2f}-{hi:.2f} Hz")
        ax.axhline(band.nominal.natural_frequencies[m], color=c, ls="--", lw=1)
        f_top = max(f_top, hi * (1 + result.margin))
    for i, o in enumerate(result.orders):
        ax.plot(speed * RAD_S_TO_RPM, o.frequency(speed), color="k", lw=1,
                ls=("-", "-.", ":", (0, (5, 2)))[i % 4], label=f"{o.name} ({o.order:g}/rev)")
    lo_op, hi_op = result.operating
    ax.axvspan(lo_op * RAD_S_TO_RPM, max(hi_op, lo_op * 1.002) * RAD_S_TO_RPM, color="tab:red",
               alpha=0.15, label="operating speeds")
    for c in result.flagged:
        order = result.orders[[o.name for o in result.orders].index(c.order)]
        ax.plot(c.speed * RAD_S_TO_RPM, order.frequency(c.speed), "rv", ms=8)
    ax.set_xlim(0, n_top)
    ax.set_ylim(0, 1.6 * f_top)
    ax.set_xlabel("p.t.o. speed (rev/min)")
    ax.set_ylabel("frequency (Hz)")
    ax.set_title(title or "Interference diagram: natural-frequency bands and excitation orders")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig
