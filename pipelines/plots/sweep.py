"""Plots of frequency responses and speed sweeps (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402


def plot_sweeps(curves: dict[str, pd.DataFrame], path: str | Path, *,
                column: str = "twist_rate_amp",
                ylabel: str = "twist-rate amplitude φ' = ω_in − ω_out (rad/s)",
                title: str = "", logx: bool = True, logy: bool = True,
                x: str = "frequency_hz", xlabel: str = "disturbing frequency Ω (Hz)") -> Path:
    """Plot one column of several sweep tables against frequency and save a PNG.

    Parameters
    ----------
    curves : dict
        Label → sweep frame (as :attr:`sim.frequency.SweepResult.frame`); frames with a
        ``direction`` column are drawn per direction (up solid, down dashed).
    path : str or Path
        Output PNG file.
    column : str
        The frame column drawn (default ``twist_rate_amp``, rad/s); ``ylabel`` must name it.
    """
    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=110)
    for label, df in curves.items():
        if "direction" in df.columns and df.direction.nunique() > 1:
            for d, style in (("up", "-"), ("down", "--")):
                part = df[df.direction == d]
                ax.plot(part[x], part[column], style, marker=".", ms=3, label=f"{label} ({d})")
        else:
            ax.plot(df[x], df[column], "-", marker=".", ms=3, label=label)
    if logx:
        ax.set_xscale("log")
    if logy:
        ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out)
    plt.close(fig)
    return out
