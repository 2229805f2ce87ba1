"""The report at a glance (issue 11): plain words, sensible numbers, readable figures.

The layout checks (:func:`pipelines.plots.report.text_overlaps`,
:func:`~pipelines.plots.report.legend_covers_data`) are run on every figure the report
builds, and shown to catch what they are for (matplotlib's default ticks on a short log
axis; a legend over the data)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ident import fatigue as F
from pipelines.plots import report as G
from pipelines.plots.fatigue import fatigue_figure, readable_log_ticks
from pipelines.products.report import ReportResult, make_report
from pipelines.products.report import analysis as A
from pipelines.products.report import html as H
from pipelines.products.report import readable as R

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "data" / "synthetic"
B64 = re.compile(r"data:image/png;base64,[A-Za-z0-9+/=]+")


def _text(page: str) -> str:
    """The page without its embedded images, script and tags: what a reader reads."""
    page = B64.sub("", page)
    page = re.sub(r"<script>.*?</script>", "", page, flags=re.S)
    return re.sub(r"<[^>]+>", " ", page)


@pytest.fixture(scope="module")
def overrun(tmp_path_factory: pytest.TempPathFactory) -> ReportResult:
    return make_report(DATA / "overrun.blf", DATA / "overrun.blf.signals.toml",
                       tmp_path_factory.mktemp("r") / "o",
                       driveline=DATA / "configs" / "overrun.toml", model="overrun",
                       operating_point=False)


@pytest.fixture(scope="module")
def backlash(tmp_path_factory: pytest.TempPathFactory) -> ReportResult:
    return make_report(DATA / "backlash.blf", DATA / "backlash.blf.signals.toml",
                       tmp_path_factory.mktemp("r") / "b", model="backlash",
                       operating_point=False)


# -- numbers and words ------------------------------------------------------------------------
@pytest.mark.parametrize(("x", "text"), [
    (4097.1, "4097"), (0.026175, "0.02618"), (9.2716e-05, "9.272×10⁻⁵"), (12345.6, "12,346"),
    (float("inf"), "∞"), (-0.0092, "−0.0092"), (250.00000000002754, "250"), (0.0, "0"),
    (float("nan"), "—")])
def test_number(x: float, text: str) -> None:
    assert H.number(x) == text


def test_tidy_rounds_float_noise_only() -> None:
    s = "between 0.3 and 249.99999999999977 Hz at 08:00:00.000004, wander 0.0003 %"
    assert H.tidy(s) == "between 0.3 and 250 Hz at 08:00:00.000004, wander 0.0003 %"


def test_interval_ends_differ() -> None:
    assert H.interval(4072.49, 4121.7) == "[4072, 4122]"
    lo, hi = H.interval(1.00001, 1.00003).strip("[]").split(", ")
    assert lo != hi


@pytest.mark.parametrize(("msg", "words"), [
    ("`ftol` termination condition is satisfied.", "the misfit stopped decreasing"),
    ("Both `ftol` and `xtol` termination conditions are satisfied.", "neither the parameters"),
    ("`xtol` termination condition is satisfied.", "the parameters stopped changing"),
    ("unidentifiable: the torque never reverses", "unidentifiable: the torque never reverses")])
def test_optimiser_words(msg: str, words: str) -> None:
    out = R.optimiser_words(msg)
    assert words in out and "tol" not in out


def test_overrun_report_reads_in_plain_words(overrun: ReportResult) -> None:
    page = overrun.files["report.html"].read_text()
    text = _text(page)
    assert overrun.fit is not None and overrun.fit.success and overrun.fit.reliable
    assert "Reliable" in text  # the verdict
    assert "ftol" not in text and "xtol" not in text  # the optimiser's jargon is gone
    # the structure flags in words: the clutch is there, its pitch is ∞ (memory), not "—"
    assert "overrun clutch present" in text
    assert "pitch ∞" in text and "memory clutch" in text
    params = page[page.index("<h2>Parameters"):page.index("<h2>Natural")]
    assert "<b>overrun</b>" not in params and "<b>pitch</b>" not in params
    # the nuisance parameters under their own heading, after the shaft's
    assert "Twist reconstruction" in params
    nuis = params[params.index("Twist reconstruction"):]
    assert "<b>twist_offset</b>" in nuis and "<b>torque_offset</b>" in nuis
    assert "<b>twist_offset</b>" not in params[:params.index("Twist reconstruction")]
    assert "<b>k</b>" in params[:params.index("Twist reconstruction")]
    # no float noise anywhere a reader looks
    assert not re.search(r"(?<![\w.:])\d+\.\d{6,}", text), re.findall(r"\d+\.\d{6,}", text)


def test_backlash_report_does_not_list_the_overrun_flag(backlash: ReportResult) -> None:
    page = backlash.files["report.html"].read_text()
    params = page[page.index("<h2>Parameters"):page.index("<h2>Natural")]
    assert "<b>backlash</b>" in params
    # no "overrun = 0 (fixed)": the flag is not a parameter of this model
    assert "<b>overrun</b>" not in params and "overrun clutch present" not in params
    assert "fixed" not in _text(params)
    assert "Total play 2·γ0" in params


def test_verdict_says_why_not() -> None:
    v = R.verdict(None, "no torque channel")
    assert v.level == "bad" and v.reasons == ["no torque channel"]


# -- figures: readable text, legends off the data ---------------------------------------------
def _all_figures(res: ReportResult) -> dict[str, Figure]:
    table = pd.read_parquet(res.files["signals.parquet"])
    fit = res.fit
    assert fit is not None
    trace = A.model_trace(table, fit)
    sp = A.spectra(table, A.model_driveline(fit, None))
    t = table["time"].to_numpy(dtype=float)
    cyc = F.rainflow(table["torque"].to_numpy(dtype=float), t, method="astm",
                     residue="half", nan_policy="split")
    figs = {"time": G.time_traces_figure(table, trace),
            "characteristic": G.characteristic_figure(trace, fit.model),
            "frf": G.frequency_response_figure(sp),
            "natural-frequency": G.natural_frequency_figure(None, 3.27, (3.2, 3.3), 3.1, 2.8),
            "fatigue": fatigue_figure(cyc)}
    from pipelines.plots.campbell import campbell_figure

    dl = None
    if "overrun" in res.recording:  # the fixture's driveline file gives the inertias
        from pipelines.config import load_config

        dl = load_config(DATA / "configs" / "overrun.toml").driveline
    fd = A.fleet_diagram(fit, None, dl, table)
    if not isinstance(fd, str):  # the interference diagram of the fitted model's band
        figs["campbell"] = campbell_figure(fd.campbell, title="interference diagram")
    return figs


@pytest.mark.parametrize("which", ["overrun", "backlash"])
def test_report_figures_have_no_overlapping_text_or_hidden_data(
        which: str, request: pytest.FixtureRequest) -> None:
    res = request.getfixturevalue(which)
    figs = _all_figures(res)
    assert "campbell" in figs  # the interference diagram is checked too
    for name, fig in figs.items():
        assert G.text_overlaps(fig) == [], name
        assert G.legend_covers_data(fig) == [], name


def test_fatigue_figure_counts_every_cycle_unfiltered() -> None:
    """Thousands of small reversals and a few 600 N·m cycles (the issue's case, without a
    gate): the log-count histogram shows the big ones, the damage panel puts the damage
    there, and the ticks of the short log axes do not overlap."""
    rng = np.random.default_rng(11)
    t = np.arange(20_000) / 1000.0
    x = 300 * np.sin(2 * np.pi * 3.0 * t) + rng.normal(0, 2.0, t.size)  # noise: tiny cycles
    cyc = F.rainflow(x, t, method="astm", residue="half")
    fig = fatigue_figure(cyc)
    assert G.text_overlaps(fig) == []
    ax_h = fig.axes[0]
    heights = [p.get_height() for p in ax_h.patches]
    lefts = [p.get_x() for p in ax_h.patches]
    assert ax_h.get_yscale() == "log"
    big = [h for h, x0 in zip(heights, lefts, strict=True) if x0 > 500]
    assert big and max(big) >= 30  # ≈ 60 cycles of ≈ 600 N·m: drawn, not lost by a 0 bar
    # the damage share (m = 3) sits in the top bins
    ax_d = fig.axes[1]
    xs, ys = ax_d.get_lines()[0].get_data()
    assert float(np.sum(np.asarray(ys)[np.asarray(xs) > 500])) > 90.0


def test_the_check_catches_default_log_ticks_and_a_legend_over_data() -> None:
    fig = Figure(figsize=(4, 3))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    ax.semilogx([11, 13, 16, 19], [0, 1, 2, 3])  # 2×10¹3×10¹... on a short log axis
    ax.set_xlim(11, 19)
    assert any("tick" in m for m in G.text_overlaps(fig))
    readable_log_ticks(ax.xaxis, 11, 19)
    assert G.text_overlaps(fig) == []

    fig2 = Figure(figsize=(4, 3))
    FigureCanvasAgg(fig2)
    ax2 = fig2.subplots()
    xx = np.linspace(0, 1, 200)
    ax2.plot(xx, np.ones_like(xx), label="a trace under its legend")
    ax2.set_ylim(0.9, 1.1)
    ax2.legend(loc="center")
    assert G.legend_covers_data(fig2)


@pytest.mark.skipif(not Path("/usr/bin/chromium").exists(), reason="no /usr/bin/chromium")
def test_the_page_layout_check_reports_overflow_and_overlap(tmp_path: Path) -> None:
    import subprocess

    bad = H.page("t", "m", [("S", "<table><tr><td>" + "x" * 400 + "</td></tr></table>"
                             '<p style="margin-top:-60px">over the table</p>')])
    page = tmp_path / "bad.html"
    page.write_text(bad)
    dom = subprocess.run(["/usr/bin/chromium", "--headless", "--no-sandbox", "--disable-gpu",
                          f"--user-data-dir={tmp_path / 'p'}", "--virtual-time-budget=3000",
                          "--dump-dom", page.resolve().as_uri()],
                         capture_output=True, text=True, timeout=180, check=False)
    layout = re.findall(r'data-layout="([^"]*)"', dom.stdout)
    assert layout and "wider than the window" in layout[0] and "overlaps" in layout[0]
