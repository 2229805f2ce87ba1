"""The batch summary, rebuilt from the per-recording manifests and error documents.

``summary.parquet`` / ``summary.csv``: one row per recording (``name``, ``file``,
``content_hash``, ``status``, ``error``, the report's summary row — model, ``param_*`` with
stderr and 95 % interval, natural frequencies, cycles, DEL, damage — the timings and
``outliers``). ``summary.html``: a table of the parameters and results across recordings
(name, meaning, unit, a sparkline with the 95 % intervals, median, range, outliers) and a
table of the recordings (every value with its interval); structure flags (``param_overrun``)
and nuisance parameters are not shown; it opens from disk.

Outliers: robust z-score ``0.6745·|x − median| / MAD > 3.5`` (Iglewicz and Hoaglin) over the
recordings with status ``ok`` (at least 4 values; nothing is flagged when MAD is 0).
"""

from __future__ import annotations

import base64
import html
import io
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pipelines.products.batch.files import write_bytes, write_text

Z_LIMIT = 3.5
FRONT = ("name", "file", "content_hash", "status", "error", "model", "folder")
#: columns checked for outliers besides the parameters
FIGURES = ("fn_model_hz", "fn_data_hz", "fn_effective_hz", "zeta_model", "cycles_total",
           "max_range_Nm", "del_m3_Nm", "damage")


def robust_z(x: np.ndarray) -> np.ndarray:
    """Robust z-scores ``0.6745·(x − median)/MAD`` (NaN where x is NaN; 0 if MAD is 0)."""
    x = np.asarray(x, dtype=float)
    ok = np.isfinite(x)
    z = np.full(x.shape, np.nan)
    if ok.sum() < 4:
        z[ok] = 0.0
        return z
    med = float(np.median(x[ok]))
    mad = float(np.median(np.abs(x[ok] - med)))
    z[ok] = 0.0 if mad == 0 else 0.6745 * (x[ok] - med) / mad
    return z


def checked_columns(df: pd.DataFrame) -> list[str]:
    """The parameter and figure columns the outlier check (and the page) covers."""
    params = [c for c in df.columns if c.startswith("param_") and not c.endswith(
        ("_stderr", "_ci_low", "_ci_high")) and not c.startswith("param_twist_")]
    return [c for c in params + list(FIGURES)
            if c in df.columns and pd.to_numeric(df[c], errors="coerce").notna().any()]


def build_table(records: list[dict[str, Any]]) -> pd.DataFrame:
    """The summary table from per-recording records (manifest or error document, plus
    ``name`` and ``folder``)."""
    rows = []
    for r in records:
        row = {"name": r["name"], "file": r.get("file"), "content_hash": r.get("content_hash"),
               "status": r.get("status"), "error": r.get("error"),
               "folder": r.get("folder")}
        for k, v in (r.get("row") or {}).items():
            if k not in row:
                row[k] = v
        t = r.get("timing") or {}
        row["job_s"] = t.get("job_s")
        row["analysis_s"] = t.get("analysis_s")
        row["fit_s"] = t.get("fit_s")
        rows.append(row)
    df = pd.DataFrame(rows)
    if df.empty:
        df = pd.DataFrame(columns=list(FRONT))
    cols = [c for c in FRONT if c in df.columns] + [c for c in df.columns if c not in FRONT]
    df = df[cols]
    for c in df.columns:
        if df[c].dtype == object:
            num = pd.to_numeric(df[c], errors="coerce")
            if df[c].notna().any() and num.notna().sum() == df[c].notna().sum() and \
                    not df[c].map(lambda v: isinstance(v, bool | str)).any():
                df[c] = num
    ok = (df["status"] == "ok").to_numpy() if "status" in df else np.zeros(len(df), bool)
    flags: list[list[str]] = [[] for _ in range(len(df))]
    for c in checked_columns(df):
        x = pd.to_numeric(df[c], errors="coerce").to_numpy(dtype=float)
        x = np.where(ok, x, np.nan)
        z = robust_z(x)
        for i in np.flatnonzero(np.abs(np.nan_to_num(z)) > Z_LIMIT):
            flags[int(i)].append(c)
    df["outliers"] = [",".join(f) for f in flags]
    return df


#: short label, meaning and unit of the summary's non-parameter columns
QUANTITIES: dict[str, tuple[str, str, str]] = {
    "fn_model_hz": ("f_n model", "natural frequency of the fitted model", "Hz"),
    "fn_data_hz": ("f_n data", "natural frequency from the data spectrum", "Hz"),
    "fn_effective_hz": ("f_n operating point", "resonance of the model at the operating "
                        "point", "Hz"),
    "zeta_model": ("ζ model", "damping ratio of the fitted model", ""),
    "cycles_total": ("cycles", "rainflow cycles of the torque", ""),
    "max_range_Nm": ("max range", "largest torque range", "N·m"),
    "del_m3_Nm": ("DEL m=3", "damage-equivalent load, Wöhler exponent 3", "N·m"),
    "damage": ("damage", "Miner damage", ""),
}


def quantity(col: str) -> tuple[str, str, str]:
    """``(label, meaning, unit)`` of a summary column: ``param_k`` → ``("k", "shaft
    stiffness", "N·m/rad")``, ``fn_model_hz`` → ``("f_n model", ..., "Hz")``."""
    from ident.models import PARAMETERS

    if col.startswith("param_"):
        name = col[len("param_"):]
        unit, meaning = PARAMETERS.get(name, ("", ""))
        return name, meaning, unit
    return QUANTITIES.get(col, (col, "", ""))


def shown_columns(df: pd.DataFrame) -> list[str]:
    """The columns the page shows across recordings: :func:`checked_columns` without the
    structure flags (``param_overrun``, ``param_pitch``: 0/1 and 0/∞ switches, not
    measurements), the twist-reconstruction nuisance parameters and columns that never
    vary (a fixed parameter)."""
    from pipelines.products.report.readable import FLAGS, is_nuisance

    out = []
    for c in checked_columns(df):
        name = c[len("param_"):] if c.startswith("param_") else ""
        if name and (name in FLAGS or is_nuisance(name)):
            continue
        x = pd.to_numeric(df[c], errors="coerce").to_numpy(dtype=float)
        x = x[np.isfinite(x)]
        if name and x.size and np.all(np.isin(x, (0.0, 1.0))):
            continue  # any other 0/1 flag
        out.append(c)
    return out


def _sparkline_png(df: pd.DataFrame, col: str) -> bytes:
    """A sparkline-sized plot (about 240 × 46 px) of one column across the recordings, in
    the table's row order: values with their 95 % intervals, the median dashed, outliers
    ringed red; no axes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    ok = (df["status"] == "ok").to_numpy() if "status" in df else np.ones(len(df), bool)
    x = np.arange(len(df))
    y = pd.to_numeric(df[col], errors="coerce").to_numpy(dtype=float)
    y = np.where(ok, y, np.nan)
    fig = Figure(figsize=(2.66, 0.52), dpi=90)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.02, 0.08, 0.96, 0.84))
    lo, hi = f"{col}_ci_low", f"{col}_ci_high"
    if lo in df.columns and hi in df.columns:
        yl = pd.to_numeric(df[lo], errors="coerce").to_numpy(dtype=float)
        yh = pd.to_numeric(df[hi], errors="coerce").to_numpy(dtype=float)
        for xi, a, b in zip(x, yl, yh, strict=True):
            if np.isfinite(a) and np.isfinite(b) and ok[xi]:
                ax.plot([xi, xi], [a, b], color="#9ecae1", lw=2.5, solid_capstyle="butt")
    fin = y[np.isfinite(y)]
    if fin.size:
        ax.axhline(float(np.median(fin)), color="0.6", lw=0.7, ls="--")
    ax.plot(x, y, "o", ms=3.5, color="#1f77b4")
    out = df["outliers"].fillna("").astype(str).str.split(",").map(
        lambda s: col in s).to_numpy(dtype=bool) if "outliers" in df else np.zeros(len(df), bool)
    if out.any():
        ax.plot(x[out], y[out], "o", ms=7, mfc="none", mec="#d62728", mew=1.5)
    ax.set_xlim(-0.6, max(len(df) - 0.4, 0.6))
    ax.margins(y=0.3)
    ax.set_axis_off()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    return buf.getvalue()


def _num(v: Any) -> str:
    from pipelines.products.report.html import number

    if v is None or isinstance(v, str):
        return html.escape(str(v or ""))
    try:
        x = float(v)
    except (TypeError, ValueError):
        return html.escape(str(v))
    return "" if not math.isfinite(x) and not math.isinf(x) else number(x)


def _fmt(v: Any) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float | int | np.floating | np.integer):
        return _num(float(v))
    from pipelines.products.report.html import tidy

    return html.escape(tidy(str(v)))


def _cell(r: pd.Series, col: str) -> str:
    """A value with its 95 % interval (``4097 [4072, 4122]``), or the value alone."""
    from pipelines.products.report.html import interval

    v = pd.to_numeric(pd.Series([r.get(col)]), errors="coerce").iloc[0]
    if not np.isfinite(v):
        return ""
    lo = pd.to_numeric(pd.Series([r.get(f"{col}_ci_low")]), errors="coerce").iloc[0]
    hi = pd.to_numeric(pd.Series([r.get(f"{col}_ci_high")]), errors="coerce").iloc[0]
    ci = (f" <span class='ci'>{interval(float(lo), float(hi))}</span>"
          if np.isfinite(lo) and np.isfinite(hi) else "")
    return _num(float(v)) + ci


CSS = ("body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,sans-serif;margin:2em auto;"
       "max-width:1400px;padding:0 1em;color:#222;line-height:1.35}"
       "table{border-collapse:collapse;font-size:13px;margin:.5em 0 1.2em}"
       "td,th{border:1px solid #ddd;padding:3px 7px;text-align:left;vertical-align:middle;"
       "font-variant-numeric:tabular-nums}th{background:#f4f4f4}td.num{text-align:right;"
       "white-space:nowrap}td.out{background:#fdd;font-weight:bold;text-align:right;"
       "white-space:nowrap}tr.err td{background:#fee}td.list{min-width:22em}"
       ".meta{color:#666;font-size:.9em}.ci{color:#666;font-size:.9em}"
       "td.spark{padding:0 4px}td.spark img{display:block}"
       ".scroll{overflow-x:auto;max-width:100%}")


def report_link(out: Path | None, folder: Any) -> str | None:
    """The ``href`` of a recording's report: ``./<percent-encoded folder>/report.html``,
    relative, for a folder name without path parts and only when that report exists under
    ``out`` (no ``out``: not checked). A hostile file name (``javascript:alert(1);x.blf``,
    ``a#b``, ``a?b``) is only ever a path segment."""
    from urllib.parse import quote

    name = str(folder or "")
    if not name or name in (".", "..") or "/" in name or "\\" in name:
        return None
    if out is not None and not (out / name / "report.html").is_file():
        return None
    return "./" + quote(name, safe="") + "/report.html"


def render_html(df: pd.DataFrame, *, title: str = "ptoid batch summary",
                max_plots: int = 24, out: Path | None = None) -> str:
    """The self-contained summary page (sparklines embedded as PNG data URIs).

    Two tables: the quantities across recordings (one row per parameter or result: name and
    meaning, unit, a sparkline of the values and their 95 % intervals in recording order,
    median, range, number of outliers), then the recordings (one row each: status, model,
    every quantity as value [95 % interval]; outliers red). Structure flags and nuisance
    parameters are left out (:func:`shown_columns`).
    """
    cols = shown_columns(df)
    n_ok = int((df["status"] == "ok").sum()) if len(df) else 0
    n_err = len(df) - n_ok
    okm = (df["status"] == "ok").to_numpy() if len(df) else np.zeros(0, bool)
    parts = [f"<!doctype html><html lang='en'><head><meta charset='utf-8'>"
             f"<title>{html.escape(title)}</title><style>{CSS}</style></head><body>",
             f"<h1>{html.escape(title)}</h1>",
             f"<p>{len(df)} recording(s): {n_ok} ok, {n_err} failed. Outliers: robust z-score "
             f"&gt; {Z_LIMIT} across the recordings that succeeded (red). Values in SI units "
             "with their 95 % intervals in brackets.</p>"]
    names = [str(n) for n in df["name"]] if "name" in df else []
    if n_ok and cols:
        parts.append("<h2>Parameters and results across recordings</h2>"
                     f"<p class='meta'>Sparklines: one dot per recording in the order of the "
                     f"table below ({html.escape(', '.join(names))}); bars: 95 % interval; "
                     "dashed: median; red ring: outlier.</p>")
        parts.append("<table id='quantities'><tr><th>quantity</th><th>unit</th>"
                     "<th>across recordings</th><th>median</th><th>min – max</th>"
                     "<th>outliers</th></tr>")
        for k, c in enumerate(cols):
            name, meaning, unit = quantity(c)
            x = pd.to_numeric(df[c], errors="coerce").to_numpy(dtype=float)
            x = x[okm & np.isfinite(x)]
            n_out = int(df["outliers"].fillna("").astype(str).str.split(",").map(
                lambda s, c=c: c in s).sum()) if "outliers" in df else 0
            span = f"{_num(float(x.min()))} – {_num(float(x.max()))}" if x.size else ""
            spark = ""
            if k < max_plots:
                png = base64.b64encode(_sparkline_png(df, c)).decode("ascii")
                spark = (f"<img id='fig-{html.escape(c)}' alt='{html.escape(name)} across "
                         f"recordings' src='data:image/png;base64,{png}'>")
            parts.append(
                f"<tr><td><b>{html.escape(name)}</b>"
                + (f"<br><span class='meta'>{html.escape(meaning)}</span>"
                   if meaning and meaning != name else "")
                + f"</td><td>{html.escape(unit)}</td><td class='spark'>{spark}</td>"
                f"<td class='num'>{_num(float(np.median(x))) if x.size else ''}</td>"
                f"<td class='num'>{span}</td>"
                f"<td class='num{' out' if n_out else ''}'>{n_out}</td></tr>")
        parts.append("</table>")
    head = ["recording", "status", "model"] + [
        f"{quantity(c)[0]}" + (f" ({quantity(c)[2]})" if quantity(c)[2] else "") for c in cols
    ] + ["outliers", "error"]
    parts.append("<h2>Recordings</h2><div class='scroll'><table id='recordings'><tr>"
                 + "".join(f"<th>{html.escape(h)}</th>" for h in head) + "</tr>")
    for _, r in df.iterrows():
        flagged = set(str(r.get("outliers") or "").split(","))
        cls = " class='err'" if r.get("status") != "ok" else ""
        name = _fmt(r.get("name"))
        href = report_link(out, r.get("folder")) if r.get("status") == "ok" else None
        if href is not None:
            name = f"<a href='{html.escape(href)}'>{name}</a>"
        cells = [f"<td>{name}</td>", f"<td>{_fmt(r.get('status'))}</td>",
                 f"<td>{_fmt(r.get('model'))}</td>"]
        for c in cols:
            cells.append(f"<td class={'out' if c in flagged else 'num'}>{_cell(r, c)}</td>")
        outl = ", ".join(quantity(c)[0] for c in str(r.get("outliers") or "").split(",") if c)
        cells.append(f"<td class=list>{html.escape(outl)}</td><td>{_fmt(r.get('error'))}</td>")
        parts.append(f"<tr{cls}>" + "".join(cells) + "</tr>")
    from pipelines.products.report.html import SCRIPT

    parts.append("</table></div><p id='render-check' class='meta'></p>"
                 f"<script>{SCRIPT}</script></body></html>")
    return "\n".join(parts)


def write_summary(out: Path, df: pd.DataFrame, *, html_page: bool = True) -> dict[str, Path]:
    """Write ``summary.parquet``, ``summary.csv`` and ``summary.html`` atomically."""
    files = {}
    buf = io.BytesIO()
    df.to_parquet(buf, index=False)
    files["summary.parquet"] = write_bytes(out / "summary.parquet", buf.getvalue())
    files["summary.csv"] = write_text(out / "summary.csv", df.to_csv(index=False))
    if html_page:
        files["summary.html"] = write_text(out / "summary.html", render_html(df, out=out))
    return files
