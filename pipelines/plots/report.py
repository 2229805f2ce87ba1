"""The report's figures as PNG bytes (matplotlib, Agg canvas, no pyplot state).

Each function takes the numbers of :mod:`pipelines.products.report.analysis` and returns the PNG
image; :func:`png_data_uri` turns it into an ``<img src=...>`` value for a self-contained
HTML page.
"""

from __future__ import annotations

import base64
import io
import math
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ident.fatigue import Cycles
from pipelines.products.report.analysis import FleetDiagram, ModelTrace, Spectra, spans

DPI = 90
#: most points drawn per line (longer records are decimated for the picture only)
MAX_POINTS = 40_000
DISENGAGED_COLOUR = "tab:orange"
SLIPPING_COLOUR = "tab:red"


def _figure(w: float, h: float) -> Figure:
    fig = Figure(figsize=(w, h), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def to_png(fig: Figure) -> bytes:
    """The figure as PNG bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    return buf.getvalue()


def png_data_uri(png: bytes) -> str:
    """``data:image/png;base64,...`` of PNG bytes."""
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def _stride(n: int) -> slice:
    return slice(None, None, max(1, math.ceil(n / MAX_POINTS)))


def _shade(ax: Axes, time: np.ndarray, mask: np.ndarray, colour: str, label: str) -> bool:
    first = True
    for a, b in spans(time, mask):
        ax.axvspan(a, b if b > a else a + 1e-3, color=colour, alpha=0.2, lw=0,
                   label=label if first else None)
        first = False
    return not first


def time_traces(table: pd.DataFrame, trace: ModelTrace) -> bytes:
    """Torque, speeds and twist against time, overrun and slip periods shaded."""
    fig = _figure(12, 8)
    axs = fig.subplots(3, 1, sharex=True)
    t = table["time"].to_numpy(dtype=float)
    s = _stride(t.size)
    axs[0].plot(t[s], table["torque"].to_numpy(dtype=float)[s], lw=0.7, label="torque")
    if "load_torque" in table.columns:
        axs[0].plot(t[s], table["load_torque"].to_numpy(dtype=float)[s], lw=0.6, alpha=0.7,
                    label="load torque")
    ts = _stride(trace.time.size)
    if np.isfinite(trace.predicted).any():
        axs[0].plot(trace.time[ts], trace.predicted[ts], lw=0.6, ls="--", color="k",
                    label="model")
    axs[0].set_ylabel("torque (N·m)")
    for name in ("speed_in", "speed_out"):
        if name in table.columns:
            axs[1].plot(t[s], table[name].to_numpy(dtype=float)[s], lw=0.7, label=name)
    axs[1].set_ylabel("speed (rad/s)")
    axs[2].plot(trace.time[ts], trace.twist[ts], lw=0.7, color="tab:green",
                label=f"twist ({trace.source})")
    axs[2].set_ylabel("twist (rad)")
    axs[2].set_xlabel("time (s)")
    for ax in axs:
        _shade(ax, trace.time, trace.disengaged, DISENGAGED_COLOUR, "overrun / out of contact")
        _shade(ax, trace.time, trace.slipping, SLIPPING_COLOUR, "slipping")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axs[0].set_title("Time traces")
    fig.tight_layout()
    return to_png(fig)


def characteristic(trace: ModelTrace, model: str) -> bytes:
    """Measured torque against twist with the fitted static characteristic T(y, 0)."""
    fig = _figure(7, 5)
    ax = fig.subplots()
    s = _stride(trace.time.size)
    ax.plot(trace.twist[s], trace.torque[s], ".", ms=1.5, alpha=0.4, label="measured")
    if trace.curve_twist.size:
        ax.plot(trace.curve_twist, trace.curve_torque, "k-", lw=1.5,
                label=f"fitted characteristic ({model})")
    ax.set_xlabel("twist (rad)")
    ax.set_ylabel("torque (N·m)")
    ax.set_title("Torque against twist")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return to_png(fig)


def frequency_response(sp: Spectra) -> bytes:
    """Data (H1 or output-only) and model frequency responses."""
    fig = _figure(8, 5)
    ax = fig.subplots()
    if sp.error is not None or sp.frequency.size == 0:
        ax.text(0.5, 0.5, f"no data estimate:\n{sp.error}", ha="center", va="center",
                wrap=True, transform=ax.transAxes)
        ax.set_axis_off()
        return to_png(fig)
    f = sp.frequency
    fns = [x for x in (sp.model_fn, sp.data_fn) if x is not None and math.isfinite(x)]
    top = min(float(f[-1]), max([4.0 * x for x in fns] + [5.0]))
    sel = (f > 0) & (f <= top)
    ylab = "|torque / load torque|" if sp.kind == "H1" else "twist-rate PSD ((rad/s)²/Hz)"
    ax.semilogy(f[sel], np.abs(sp.data[sel]), lw=1, label=f"data ({sp.kind})")
    if sp.model is not None:
        fm = sp.model_frequency
        ms = fm <= top
        ax.semilogy(fm[ms], sp.model[ms], "k--", lw=1.2, label="fitted linear model"
                    + ("" if sp.kind == "H1" else " (scaled)"))
    if math.isfinite(sp.data_fn):
        ax.axvline(sp.data_fn, color="tab:blue", ls=":", lw=1,
                   label=f"data f_n {sp.data_fn:.3g} Hz")
    if sp.model_fn is not None:
        ax.axvline(sp.model_fn, color="k", ls=":", lw=1, label=f"model f_n {sp.model_fn:.3g} Hz")
    if sp.coherence is not None:
        ax2 = ax.twinx()
        ax2.plot(f[sel], sp.coherence[sel], color="tab:gray", lw=0.6, alpha=0.6)
        ax2.set_ylim(0, 1.05)
        ax2.set_ylabel("coherence", color="tab:gray")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel(ylab)
    ax.set_title("Frequency response: data and model")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    return to_png(fig)


def natural_frequency(fd: FleetDiagram | None, model_fn: float | None,
                      model_ci: tuple[float, float] | None, data_fn: float | None,
                      effective: float | None) -> bytes:
    """The natural frequency of model and data against the tractor-fleet band."""
    fig = _figure(8, 2.8)
    ax = fig.subplots()
    top = 0.0
    if fd is not None:
        b = fd.campbell.band
        m = fd.campbell.margin
        lo, hi = float(b.low[0]), float(b.high[0])
        ax.axvspan(lo * (1 - m), hi * (1 + m), color="tab:blue", alpha=0.1,
                   label=f"band ±{100 * m:.0f} % margin")
        ax.axvspan(lo, hi, color="tab:blue", alpha=0.3,
                   label=f"fleet band {lo:.2f}-{hi:.2f} Hz")
        top = hi * (1 + m)
    rows = [("model (linear)", model_fn, "ks"), ("model at operating point", effective, "kD"),
            ("data", data_fn, "o")]
    for y, (name, val, fmt) in enumerate(rows):
        if val is None or not math.isfinite(val):
            continue
        if name == "model (linear)" and model_ci is not None:
            ax.errorbar([val], [y], xerr=[[val - model_ci[0]], [model_ci[1] - val]], fmt=fmt,
                        capsize=4, label=f"{name}: {val:.3g} Hz")
        else:
            ax.plot([val], [y], fmt, ms=8, label=f"{name}: {val:.3g} Hz")
        top = max(top, val)
    ax.set_yticks(range(len(rows)), [r[0] for r in rows])
    ax.set_ylim(-0.7, len(rows) - 0.3)
    ax.set_xlim(0, 1.3 * top if top > 0 else 10)
    ax.set_xlabel("natural frequency (Hz)")
    ax.set_title("Natural frequency and the tractor-fleet band")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="upper right")
    else:
        ax.text(0.5, 0.5, "no natural frequency available", ha="center", va="center",
                transform=ax.transAxes)
    ax.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    return to_png(fig)


def interference(fd: FleetDiagram, title: str) -> bytes:
    """The interference (Campbell) diagram, drawn by :func:`pipelines.plots.campbell`."""
    from pipelines.plots.campbell import plot_campbell

    with tempfile.TemporaryDirectory(prefix="ptoid-report-") as tmp:
        path = Path(tmp) / "campbell.png"
        plot_campbell(fd.campbell, path, title=title, dpi=DPI)
        return path.read_bytes()


def fatigue(cycles: Cycles, bins: int = 32) -> bytes:
    """Rainflow range histogram, from-to matrix and level crossings (``ptoid fatigue``'s
    plot)."""
    from pipelines.plots.fatigue import plot_fatigue

    with tempfile.TemporaryDirectory(prefix="ptoid-report-") as tmp:
        path = Path(tmp) / "fatigue.png"
        plot_fatigue(str(path), cycles, bins)
        return path.read_bytes()
