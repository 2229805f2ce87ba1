"""The batch summary page: a table of the quantities across recordings with units, intervals
and sparklines; no 0/1 flags or nuisance parameters; laid out cleanly in headless Chromium."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from pipelines.products.batch.summary import build_table, render_html, shown_columns

CHROMIUM = Path("/usr/bin/chromium")


def _records() -> list[dict]:
    rng = np.random.default_rng(6)
    recs = []
    for i, k in enumerate([4097.0, 4104.6, 4095.3, 4102.8, 41841.0, 4101.9]):
        se = 12.0 + rng.uniform(0, 5)
        row = {"model": "overrun" if i % 2 else "linear", "param_k": k,
               "param_k_ci_low": k - 1.96 * se, "param_k_ci_high": k + 1.96 * se,
               "param_c": 40.0 + rng.normal(0, 0.2), "param_overrun": float(i % 2),
               "param_pitch": float("inf") if i % 2 else None,
               "param_twist_scale": 0.0, "param_twist_offset": 0.02 * i,
               "param_torque_offset": 0.05, "fn_model_hz": 3.27 + 0.01 * i,
               "cycles_total": 60.0 + i, "max_range_Nm": 600.0 + 3 * i}
        recs.append({"name": f"run{i}.blf", "file": f"run{i}.blf", "status": "ok",
                     "content_hash": "h", "folder": f"run{i}.blf", "row": row})
    recs.append({"name": "cut.blf", "file": "cut.blf", "status": "error",
                 "error": "cut short at byte 1234.0000000001"})
    return recs


def test_summary_is_a_table_with_units_intervals_and_no_flags() -> None:
    df = build_table(_records())
    cols = shown_columns(df)
    assert "param_k" in cols and "param_c" in cols and "fn_model_hz" in cols
    assert not {"param_overrun", "param_pitch", "param_twist_offset", "param_twist_scale",
                "param_torque_offset"} & set(cols)
    page = render_html(df)
    quant = page[page.index("id='quantities'"):page.index("</table>")]
    assert "N·m/rad" in quant and "shaft stiffness" in quant and "Hz" in quant
    assert "param_" not in re.sub(r"id='fig-[^']*'", "", quant)  # readable names only
    # one sparkline per shown quantity, small
    imgs = re.findall(r"<img id='fig-([^']+)'", page)
    assert imgs == cols
    rec = page[page.index("id='recordings'"):]
    assert "k (N·m/rad)" in rec
    assert re.search(r"4097 <span class='ci'>\[40\d\d, 41\d\d\]</span>", rec)  # value [95 %]
    assert "class=out" in rec  # the stiff outlier, marked
    assert "1234.0000000001" not in page and "overrun" in rec  # the model, not the flag


@pytest.mark.skipif(not CHROMIUM.exists(), reason="/usr/bin/chromium not installed")
def test_summary_page_layout_in_headless_chromium(tmp_path: Path) -> None:
    page = tmp_path / "summary.html"
    page.write_text(render_html(build_table(_records())))
    cmd = [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
           "--disable-background-networking", "--disable-component-update",
           f"--user-data-dir={tmp_path / 'p'}", "--window-size=1280,2000",
           "--virtual-time-budget=5000", "--dump-dom", page.resolve().as_uri()]
    dom = subprocess.run(cmd, capture_output=True, text=True, timeout=180, check=False)
    assert dom.returncode == 0, dom.stderr[-2000:]
    n = len(shown_columns(build_table(_records())))
    assert f'data-figures-ok="{n}/{n}"' in dom.stdout
    assert 'data-layout="ok"' in dom.stdout, re.findall(r'data-layout="[^"]*"', dom.stdout)
