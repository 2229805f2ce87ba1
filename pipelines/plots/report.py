"""The report's figures as PNG bytes (matplotlib, Agg canvas, no pyplot state).

Each ``*_figure`` function takes the numbers of :mod:`pipelines.products.report.analysis`
and builds the matplotlib figure; the function of the same name without ``_figure`` returns
its PNG image; :func:`png_data_uri` turns it into an ``<img src=...>`` value for a
self-contained HTML page.

Legends sit outside the axes (right of them, or below), never over the traces. Two
layout checks, run on a built figure (the tests run them on every figure of the report):
:func:`text_overlaps` (tick labels, axis labels, titles, legend and annotation texts that
overlap each other or leave the figure) and :func:`legend_covers_data` (a legend drawn over
plotted points).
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
from matplotlib.text import Text

from ident.fatigue import Cycles
from pipelines.products.report.analysis import FleetDiagram, ModelTrace, Spectra, spans

DPI = 90
#: most points drawn per line (longer records are decimated for the picture only)
MAX_POINTS = 40_000
DISENGAGED_COLOUR = "tab:orange"
SLIPPING_COLOUR = "tab:red"


def _figure(w: float, h: float) -> Figure:
    fig = Figure(figsize=(w, h), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _legend_right(ax: Axes, **kw: object) -> None:
    """A legend right of the axes (outside: it hides nothing)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
                  fontsize=8, **kw)  # type: ignore[arg-type]


# -- layout checks ----------------------------------------------------------------------------
def _texts(fig: Figure) -> list[tuple[str, Text]]:
    """Every visible, non-empty text of the figure with a name for messages."""
    out: list[tuple[str, Text]] = []
    for t in fig.texts:
        out.append(("figure text", t))
    sup = getattr(fig, "_suptitle", None)  # where matplotlib keeps it
    if isinstance(sup, Text):
        out.append(("suptitle", sup))
    for i, ax in enumerate(fig.axes):
        name = ax.get_title() or f"axes {i}"
        out += [(f"{name}: title", ax.title), (f"{name}: x label", ax.xaxis.label),
                (f"{name}: y label", ax.yaxis.label)]
        for axis, which in ((ax.xaxis, "x"), (ax.yaxis, "y")):
            lo, hi = sorted(axis.get_view_interval())
            for minor in (False, True):
                locs = axis.get_minorticklocs() if minor else axis.get_majorticklocs()
                for loc, t in zip(locs, axis.get_ticklabels(minor=minor), strict=False):
                    # matplotlib keeps labels for ticks beyond the limits; it draws none
                    span = max(hi - lo, 1e-300)
                    if lo - 1e-9 * span <= loc <= hi + 1e-9 * span:
                        out.append((f"{name}: {which} tick {t.get_text()!r}", t))
        out += [(f"{name}: text {t.get_text()!r}", t) for t in ax.texts]
        leg = ax.get_legend()
        if leg is not None:
            out += [(f"{name}: legend {t.get_text()!r}", t) for t in leg.get_texts()]
            if leg.get_title().get_text():
                out.append((f"{name}: legend title", leg.get_title()))
    return [(n, t) for n, t in out if t.get_visible() and t.get_text().strip()]


def text_overlaps(fig: Figure, pad: float = 1.0) -> list[str]:
    """Texts of ``fig`` that overlap each other or stick out of the figure.

    The figure is drawn (so the tick labels are the ones a PNG shows) and the window extent
    of every visible text is compared, shrunk by ``pad`` pixels (touching is not
    overlapping). Returns one message per problem (empty: every text readable).
    """
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    boxes = [(n, t.get_window_extent(renderer)) for n, t in _texts(fig)]
    W, H = fig.bbox.width, fig.bbox.height
    bad = []
    for n, b in boxes:
        if b.x0 < -pad or b.y0 < -pad or b.x1 > W + pad or b.y1 > H + pad:
            bad.append(f"{n} is cut off at the figure's edge")
    for i in range(len(boxes)):
        ni, bi = boxes[i]
        for j in range(i + 1, len(boxes)):
            nj, bj = boxes[j]
            if (min(bi.x1, bj.x1) - max(bi.x0, bj.x0) > pad
                    and min(bi.y1, bj.y1) - max(bi.y0, bj.y0) > pad):
                bad.append(f"{ni} overlaps {nj}")
    return bad


def legend_covers_data(fig: Figure) -> list[str]:
    """Legends drawn over plotted line points (one message per legend that hides any)."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    bad = []
    for i, ax in enumerate(fig.axes):
        leg = ax.get_legend()
        if leg is None:
            continue
        box = leg.get_window_extent(renderer)
        hidden = 0
        for line in ax.get_lines():
            xy = np.asarray(line.get_xydata(), dtype=float)
            xy = xy[np.isfinite(xy).all(axis=1)]
            if not xy.size:
                continue
            d = line.get_transform().transform(xy)
            inside_ax = ax.bbox.contains  # only points drawn inside the axes count
            hidden += sum(1 for x, y in d if box.contains(x, y) and inside_ax(x, y))
        if hidden:
            bad.append(f"{ax.get_title() or f'axes {i}'}: the legend hides {hidden} "
                       "plotted point(s)")
    return bad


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


def time_traces_figure(table: pd.DataFrame, trace: ModelTrace) -> Figure:
    """Torque, speeds and twist against time, overrun and slip periods shaded."""
    fig = _figure(12, 8)
    axs = fig.subplots(3, 1, sharex=True)
    t = table["time"].to_numpy(dtype=float)
    s = _stride(t.size)
    axs[0].plot(t[s], table["torque"].to_numpy(dtype=float)[s], lw=0.7, label="torque")
    if "load_torque" in table.columns:
        axs[0].plot(t[s], table["load_torque"].to_numpy(dtype=float)[s], lw=0.6, alpha=0.7,
                    color="tab:purple",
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
        _legend_right(ax)
    axs[0].set_title("Time traces")
    return fig


def time_traces(table: pd.DataFrame, trace: ModelTrace) -> bytes:
    """:func:`time_traces_figure` as PNG bytes."""
    return to_png(time_traces_figure(table, trace))


def characteristic_figure(trace: ModelTrace, model: str) -> Figure:
    """Measured torque against twist with the fitted static characteristic T(y, 0)."""
    fig = _figure(9, 5)
    ax = fig.subplots()
    s = _stride(trace.time.size)
    ax.plot(trace.twist[s], trace.torque[s], ".", ms=1.5, alpha=0.4, label="measured")
    if trace.curve_twist.size:
        ax.plot(trace.curve_twist, trace.curve_torque, "k-", lw=1.5,
                label=f"fitted characteristic\n({model})")
    ax.set_xlabel("twist (rad)")
    ax.set_ylabel("torque (N·m)")
    ax.set_title("Torque against twist")
    ax.grid(alpha=0.3)
    _legend_right(ax, markerscale=6)
    return fig


def characteristic(trace: ModelTrace, model: str) -> bytes:
    """:func:`characteristic_figure` as PNG bytes."""
    return to_png(characteristic_figure(trace, model))


def frequency_response_figure(sp: Spectra) -> Figure:
    """Data (H1 or output-only) and model frequency responses.

    The data curve is the display spectrum (:attr:`Spectra.display_frequency`: long
    segments, zero padded, a fine grid), the lines the identification used are marked; the
    natural frequencies are the identification's."""
    fig = _figure(10, 5)
    ax = fig.subplots()
    if sp.error is not None or sp.frequency.size == 0:
        ax.text(0.5, 0.5, "no data estimate:\n" + _wrap(str(sp.error), 70), ha="center",
                va="center", transform=ax.transAxes, fontsize=9)
        ax.set_axis_off()
        return fig
    f = sp.frequency
    fns = [x for x in (sp.model_fn, sp.data_fn) if x is not None and math.isfinite(x)]
    top = min(float(f[-1]), max([4.0 * x for x in fns] + [5.0]))
    sel = (f > 0) & (f <= top)
    ylab = "|torque / load torque|" if sp.kind == "H1" else "twist-rate PSD ((rad/s)²/Hz)"
    fd, dd = sp.display_frequency, sp.display_data
    if fd.size:
        ds = (fd > 0) & (fd <= top)
        ax.semilogy(fd[ds], np.abs(dd[ds]), lw=1, color="tab:blue",
                    label=f"data ({sp.kind}): {sp.display_segment_s:.3g} s segments,\n"
                    f"zero padded to {_hz(sp.display_resolution)} Hz")
        ax.semilogy(f[sel], np.abs(sp.data[sel]), "o", ms=3, color="tab:blue", alpha=0.6,
                    label=f"identification lines ({_hz(float(f[1] - f[0]))} Hz)")
    else:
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
    coh = sp.display_coherence if fd.size else sp.coherence
    if coh is not None:
        cf = fd if fd.size else f
        cs = (cf > 0) & (cf <= top)
        ax2 = ax.twinx()
        ax2.plot(cf[cs], coh[cs], color="tab:gray", lw=0.6, alpha=0.6, label="coherence")
        ax2.set_ylim(0, 1.05)
        ax2.set_ylabel("coherence", color="tab:gray")
    ax.set_xlim(0, top)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel(ylab)
    ax.set_title("Frequency response: data and model")
    ax.grid(alpha=0.3, which="both")
    if coh is not None:
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, loc="upper left", bbox_to_anchor=(1.12, 1.0),
                  borderaxespad=0.0, fontsize=8)
    else:
        _legend_right(ax)
    return fig


def _hz(x: float) -> str:
    return f"{x:.2g}" if math.isfinite(x) else "?"


def _wrap(text: str, width: int) -> str:
    import textwrap

    return "\n".join(textwrap.wrap(text, width)) or text


def frequency_response(sp: Spectra) -> bytes:
    """:func:`frequency_response_figure` as PNG bytes."""
    return to_png(frequency_response_figure(sp))


def natural_frequency_figure(fd: FleetDiagram | None, model_fn: float | None,
                             model_ci: tuple[float, float] | None, data_fn: float | None,
                             effective: float | None) -> Figure:
    """The natural frequency of model and data against the tractor-fleet band."""
    fig = _figure(10, 2.8)
    ax = fig.subplots()
    top = 0.0
    if fd is not None:
        b = fd.campbell.band
        m = fd.campbell.margin
        lo, hi = float(b.low[0]), float(b.high[0])
        ax.axvspan(lo * (1 - m), hi * (1 + m), color="tab:blue", alpha=0.1,
                   label=f"band ±{100 * m:.0f} % margin")
        ax.axvspan(lo, hi, color="tab:blue", alpha=0.3,
                   label=f"fleet band {lo:.2f}–{hi:.2f} Hz")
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
        _legend_right(ax)
    else:
        ax.text(0.5, 0.5, "no natural frequency available", ha="center", va="center",
                transform=ax.transAxes)
    ax.grid(alpha=0.3, axis="x")
    return fig


def natural_frequency(fd: FleetDiagram | None, model_fn: float | None,
                      model_ci: tuple[float, float] | None, data_fn: float | None,
                      effective: float | None) -> bytes:
    """:func:`natural_frequency_figure` as PNG bytes."""
    return to_png(natural_frequency_figure(fd, model_fn, model_ci, data_fn, effective))


def interference(fd: FleetDiagram, title: str) -> bytes:
    """The interference (Campbell) diagram, drawn by :func:`pipelines.plots.campbell`."""
    from pipelines.plots.campbell import plot_campbell

    with tempfile.TemporaryDirectory(prefix="ptoid-report-") as tmp:
        path = Path(tmp) / "campbell.png"
        plot_campbell(fd.campbell, path, title=title, dpi=DPI)
        return path.read_bytes()


def fatigue_figure(cycles: Cycles, bins: int = 32) -> Figure:
    """Rainflow range histogram (log count), damage by range, load spectrum, from-to matrix
    and level crossings (``ptoid fatigue``'s figure, :func:`pipelines.plots.fatigue`)."""
    from pipelines.plots.fatigue import fatigue_figure as build

    return build(cycles, bins)


def fatigue(cycles: Cycles, bins: int = 32) -> bytes:
    """:func:`fatigue_figure` as PNG bytes."""
    return to_png(fatigue_figure(cycles, bins))
