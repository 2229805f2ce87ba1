"""The batch summary, rebuilt from the per-recording manifests and error documents.

``summary.parquet`` / ``summary.csv``: one row per recording (``name``, ``file``,
``content_hash``, ``status``, ``error``, the report's summary row — model, ``param_*`` with
stderr and 95 % interval, natural frequencies, cycles, DEL, damage — the timings and
``outliers``). ``summary.html``: the parameters and natural frequencies across recordings as
embedded plots (95 % intervals as error bars), outliers marked, and the table; it opens from
disk.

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


def _plot_png(df: pd.DataFrame, col: str) -> bytes:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    ok = df["status"] == "ok"
    x = np.arange(len(df))
    y = pd.to_numeric(df[col], errors="coerce").where(ok).to_numpy(dtype=float)
    fig = Figure(figsize=(max(4.0, min(12.0, 0.25 * len(df) + 3)), 2.6))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    lo, hi = f"{col}_ci_low", f"{col}_ci_high"
    if lo in df.columns and hi in df.columns:
        yl = pd.to_numeric(df[lo], errors="coerce").to_numpy(dtype=float)
        yh = pd.to_numeric(df[hi], errors="coerce").to_numpy(dtype=float)
        err = np.vstack([np.clip(y - yl, 0, None), np.clip(yh - y, 0, None)])
        err = np.where(np.isfinite(err), err, 0.0)
        ax.errorbar(x, y, yerr=err, fmt="o", ms=4, color="#1f77b4", ecolor="#9ecae1",
                    label="value, 95 % interval")
    else:
        ax.plot(x, y, "o", ms=4, color="#1f77b4", label="value")
    out = df["outliers"].str.split(",").map(lambda s: col in s).to_numpy(dtype=bool)
    if out.any():
        ax.plot(x[out], y[out], "o", ms=9, mfc="none", mec="#d62728", mew=2,
                label="outlier (robust z > 3.5)")
    fin = y[np.isfinite(y)]
    if fin.size:
        ax.axhline(float(np.median(fin)), color="0.5", lw=0.8, ls="--", label="median")
    ax.set_title(col, fontsize=10)
    ax.set_xticks(x)
    ax.set_xticklabels([str(n) for n in df["name"]], rotation=70, fontsize=7,
                       ha="right")
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    return buf.getvalue()


def _fmt(v: Any) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    if isinstance(v, float):
        return f"{v:.5g}"
    return html.escape(str(v))


def render_html(df: pd.DataFrame, *, title: str = "ptoid batch summary",
                max_plots: int = 12) -> str:
    """The self-contained summary page (plots embedded as PNG data URIs)."""
    cols = checked_columns(df)
    n_ok = int((df["status"] == "ok").sum()) if len(df) else 0
    n_err = len(df) - n_ok
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}"
             "</title><style>body{font-family:sans-serif;margin:1.5em}table{border-collapse:"
             "collapse;font-size:12px}td,th{border:1px solid #ccc;padding:2px 6px}"
             "td.out{background:#fdd;font-weight:bold}tr.err td{background:#fee}"
             "img{display:block;margin:.5em 0}</style></head><body>",
             f"<h1>{html.escape(title)}</h1>",
             f"<p>{len(df)} recording(s): {n_ok} ok, {n_err} failed. Outliers: robust z-score "
             f"&gt; {Z_LIMIT} across the recordings that succeeded (red).</p>"]
    if n_ok:
        parts.append("<h2>Parameters and natural frequencies across recordings</h2>")
        for c in cols[:max_plots]:
            png = base64.b64encode(_plot_png(df, c)).decode("ascii")
            parts.append(f"<figure id='fig-{html.escape(c)}'><img alt='{html.escape(c)}' "
                         f"src='data:image/png;base64,{png}'></figure>")
    show = [c for c in ("name", "status", "model") if c in df.columns] + cols + \
        [c for c in ("outliers", "error") if c in df.columns]
    parts.append("<h2>Recordings</h2><table><tr>" +
                 "".join(f"<th>{html.escape(c)}</th>" for c in show) + "</tr>")
    for _, r in df.iterrows():
        flagged = set(str(r.get("outliers") or "").split(","))
        cls = " class='err'" if r.get("status") != "ok" else ""
        cells = []
        for c in show:
            v = r.get(c)
            if c == "name" and r.get("status") == "ok" and r.get("folder"):
                link = html.escape(f"{r['folder']}/report.html")
                cells.append(f"<td><a href='{link}'>{_fmt(v)}</a></td>")
            else:
                cells.append(f"<td{' class=out' if c in flagged else ''}>{_fmt(v)}</td>")
        parts.append(f"<tr{cls}>" + "".join(cells) + "</tr>")
    parts.append("</table></body></html>")
    return "\n".join(parts)


def write_summary(out: Path, df: pd.DataFrame, *, html_page: bool = True) -> dict[str, Path]:
    """Write ``summary.parquet``, ``summary.csv`` and ``summary.html`` atomically."""
    files = {}
    buf = io.BytesIO()
    df.to_parquet(buf, index=False)
    files["summary.parquet"] = write_bytes(out / "summary.parquet", buf.getvalue())
    files["summary.csv"] = write_text(out / "summary.csv", df.to_csv(index=False))
    if html_page:
        files["summary.html"] = write_text(out / "summary.html", render_html(df))
    return files
