"""ptoid report: the four files of a synthetic recording, their content, the page rendered in
headless Chromium, and bad input."""

from __future__ import annotations

import base64
import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipelines.cli.main import main
from pipelines.products.report import FILES, ReportError, ReportResult, make_report
from pipelines.products.report import io as W
from sim.errors import PtoidError

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "data" / "synthetic"
REC = DATA / "linear.blf"
MAP = DATA / "linear.blf.signals.toml"
CONFIG = DATA / "configs" / "linear.toml"
CHROMIUM = Path("/usr/bin/chromium")
IMG = re.compile(r'<img src="data:image/png;base64,([A-Za-z0-9+/=]+)"')


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> ReportResult:
    out = tmp_path_factory.mktemp("report") / "linear"
    return make_report(REC, MAP, out, driveline=CONFIG, model="linear")


def test_writes_the_four_files_and_no_temporaries(report: ReportResult) -> None:
    names = sorted(p.name for p in report.out_dir.iterdir())
    assert names == sorted(FILES)
    for name in FILES:
        assert report.files[name].stat().st_size > 0


def test_result_json(report: ReportResult) -> None:
    doc = json.loads(report.files["result.json"].read_text())
    assert {"recording", "model_requested", "fit", "fit_error", "fatigue", "fleet", "ingest",
            "notes", "figures", "summary", "files"} <= set(doc)
    fit = doc["fit"]
    assert fit["model"] == "linear" and fit["success"] is True
    assert {"k", "c"} <= set(fit["parameters"])
    k = fit["parameters"]["k"]
    assert k["ci95"][0] < k["value"] < k["ci95"][1]
    # Table 1 referred stiffness 4097.6 N·m/rad, natural frequency ≈ 3.27 Hz
    assert k["value"] == pytest.approx(4097.56, rel=0.02)
    assert fit["natural_frequencies_hz"][0] == pytest.approx(3.26, rel=0.03)
    fz = doc["fatigue"]
    assert fz["total_count"] > 0 and fz["max_range_Nm"] > 100
    assert set(fz["del"]["values_Nm"]) == {"m=3", "m=5", "m=8"}
    assert doc["ingest"]["samples"] == 3000 and doc["ingest"]["kind"] == "can"
    assert doc["fleet"]["band"]["modes"][0]["low_hz"] < fit["natural_frequencies_hz"][0] \
        < doc["fleet"]["band"]["modes"][0]["high_hz"]
    assert doc["summary"] == json.loads(json.dumps(report.summary_row()))


def test_cycles_csv(report: ReportResult) -> None:
    cyc = pd.read_csv(report.files["cycles.csv"])
    assert {"from", "to", "range", "mean", "amplitude", "count", "start_index",
            "end_index", "start_time", "end_time"} <= set(cyc.columns)
    assert len(cyc) == report.fatigue["n_cycle_records"]
    assert cyc["count"].sum() == pytest.approx(report.fatigue["total_count"])
    assert cyc["range"].max() == pytest.approx(report.fatigue["max_range_Nm"])


def test_signals_parquet(report: ReportResult) -> None:
    df = pd.read_parquet(report.files["signals.parquet"])
    assert {"time", "torque", "speed_in", "speed_out", "load_torque",
            "valid_torque"} <= set(df.columns)
    assert len(df) == report.ingest.samples == 3000
    assert float(np.nanmean(df["torque"])) == pytest.approx(500.0, rel=0.05)


def test_html_embeds_every_figure_and_the_key_numbers(report: ReportResult) -> None:
    page = report.files["report.html"].read_text()
    imgs = IMG.findall(page)
    assert len(imgs) == len(report.figures) == 6
    assert set(report.figures) == {"time", "characteristic", "frf", "natural-frequency",
                                   "interference", "fatigue"}
    for b64 in imgs:
        assert base64.b64decode(b64)[:8] == b"\x89PNG\r\n\x1a\n"
    # no external resources: nothing is fetched over the network or from another file
    assert not re.search(r'(src|href)="(https?:)?//', page)
    assert "<link" not in page and "<script src" not in page
    f = report.fit
    assert f is not None
    assert f"{f.value('k'):.4g}" in page
    assert "95 % interval" in page
    assert f"{f.natural_frequencies[0]:.4g}" in page
    assert f"{report.fatigue['total_count']:g}" in page
    assert f"{report.fatigue['del']['values_Nm']['m=3']:.4g}" in page
    assert "Warnings and notes" in page  # the trimmed edges and the spectrum fallback


def test_summary_row_is_flat(report: ReportResult) -> None:
    row = report.summary_row()
    assert all(v is None or isinstance(v, str | int | float | bool) for v in row.values())
    assert row["file"].endswith("linear.blf") and row["model"] == "linear"
    assert row["success"] is True
    assert row["param_k_ci_low"] < row["param_k"] < row["param_k_ci_high"]
    assert row["fn_model_hz"] == pytest.approx(3.26, rel=0.03)
    assert row["cycles_total"] > 0 and row["del_m3_Nm"] > 0
    assert row["damage"] is None  # no S-N curve given
    pd.DataFrame([row])  # one batch summary row


def test_rerun_replaces_files_atomically(report: ReportResult, tmp_path: Path) -> None:
    out = tmp_path / "again"
    shutil.copytree(report.out_dir, out)
    before = (out / "result.json").stat().st_ino
    make_report(REC, MAP, out, driveline=CONFIG, model="linear", operating_point=False)
    assert sorted(p.name for p in out.iterdir()) == sorted(FILES)
    assert (out / "result.json").stat().st_ino != before  # renamed into place


def test_atomic_write_keeps_the_old_file_on_failure(tmp_path: Path) -> None:
    p = tmp_path / "x.parquet"
    W.write_parquet(p, pd.DataFrame({"a": [1.0]}))
    bad = pd.DataFrame({"a": [object()]})
    with pytest.raises(Exception):  # noqa: B017 - pyarrow's error type varies
        W.write_parquet(p, bad)
    assert pd.read_parquet(p)["a"].tolist() == [1.0]
    assert [q.name for q in tmp_path.iterdir()] == ["x.parquet"]


def test_with_sn_curve_gives_damage(tmp_path: Path) -> None:
    sn = tmp_path / "shaft.toml"
    sn.write_text('[sn_curve]\nquantity = "range"\ns_knee = 1800.0\nn_knee = 2.0e6\n'
                  'k1 = 5.0\n')
    res = make_report(REC, MAP, tmp_path / "r", driveline=CONFIG, model="linear", sn=sn,
                      operating_point=False)
    assert res.fatigue["damage"]["total"] > 0
    assert res.summary_row()["damage"] == pytest.approx(res.fatigue["damage"]["total"])


def test_without_driveline_fit_error_still_writes_a_report(tmp_path: Path) -> None:
    """Without a driveline file the inertias may be unknown: the report is still written,
    with the reason, and the fleet band falls back to the fitted model (or is left out)."""
    res = make_report(REC, MAP, tmp_path / "r", model="linear", operating_point=False)
    assert sorted(p.name for p in res.out_dir.iterdir()) == sorted(FILES)
    doc = json.loads(res.files["result.json"].read_text())
    assert doc["fit"] is not None or doc["fit_error"]
    assert len(IMG.findall(res.files["report.html"].read_text())) == len(res.figures) >= 4


# -- headless Chromium ------------------------------------------------------------------------
def _chromium(args: list[str], profile: Path) -> subprocess.CompletedProcess[str]:
    cmd = [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
           "--no-first-run", "--disable-background-networking", "--disable-component-update",
           "--disable-sync", f"--user-data-dir={profile}", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=180, check=False)


@pytest.mark.skipif(not CHROMIUM.exists(),
                    reason="/usr/bin/chromium not installed (Debian: apt-get install -y "
                    "chromium); the rendered-page check needs it")
def test_page_renders_its_figures_in_headless_chromium(report: ReportResult,
                                                       tmp_path: Path) -> None:
    url = report.files["report.html"].resolve().as_uri()
    dom = _chromium(["--virtual-time-budget=5000", "--dump-dom", url], tmp_path / "p1")
    assert dom.returncode == 0, dom.stderr[-2000:]
    n = len(report.figures)
    assert f'data-figures-ok="{n}/{n}"' in dom.stdout, (
        "not every embedded image decoded (naturalWidth > 0): "
        + str(re.findall(r'data-figures-ok="[^"]*"', dom.stdout)))
    # the page's own layout check (html.SCRIPT): nothing wider than the window, no block
    # over another, no text cut off in a cell, no figure shrunk below 60 % (tiny labels)
    assert 'data-layout="ok"' in dom.stdout, re.findall(r'data-layout="[^"]*"', dom.stdout)
    png = tmp_path / "shot.png"
    shot = _chromium([f"--screenshot={png}", "--window-size=1280,4000", url], tmp_path / "p2")
    assert shot.returncode == 0 and png.exists(), shot.stderr[-2000:]
    import matplotlib.image as mpimg

    img = mpimg.imread(png)[..., :3]
    assert img.shape[:2] == (4000, 1280)
    grey = img.mean(axis=2)
    assert float(grey.std()) > 0.05  # not a blank page
    # the figures are there: plenty of coloured (non-grey) pixels from the plot lines/bands
    colour = (img.max(axis=2) - img.min(axis=2)) > 0.2
    assert colour.mean() > 0.01


# -- bad input --------------------------------------------------------------------------------
def test_missing_recording(tmp_path: Path) -> None:
    with pytest.raises(ReportError, match="no such file"):
        make_report(tmp_path / "nope.blf", MAP, tmp_path / "out")


def test_unreadable_recording(tmp_path: Path) -> None:
    bad = tmp_path / "garbage.blf"
    bad.write_bytes(b"this is not a BLF file\n" * 100)
    with pytest.raises(PtoidError):
        make_report(bad, MAP, tmp_path / "out")
    folder = tmp_path / "folder.blf"
    folder.mkdir()
    with pytest.raises(ReportError, match="is a folder"):
        make_report(folder, MAP, tmp_path / "out")


def test_out_dir_is_a_file(tmp_path: Path) -> None:
    f = tmp_path / "out"
    f.write_text("x")
    with pytest.raises(ReportError, match="is a file"):
        make_report(REC, MAP, f)
    assert f.read_text() == "x"


@pytest.mark.parametrize("case", ["missing", "garbage", "outfile"])
def test_cli_bad_input_one_line(case: str, tmp_path: Path,
                                capsys: pytest.CaptureFixture[str]) -> None:
    rec, out = str(REC), tmp_path / "out"
    if case == "missing":
        rec = str(tmp_path / "nope.blf")
    elif case == "garbage":
        (tmp_path / "g.blf").write_bytes(b"\x00garbage" * 64)
        rec = str(tmp_path / "g.blf")
    else:
        out.write_text("x")
    rc = main(["report", rec, "--signals", str(MAP), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("ptoid report: error: ") and err.count("\n") == 1
    assert "Traceback" not in err


def test_cli_writes_the_report(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cli"
    rc = main(["report", str(REC), "--signals", str(MAP), "--driveline", str(CONFIG),
               "--model", "linear", "--no-operating-point", "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0
    assert "model linear" in text and str(out / "report.html") in text
    assert sorted(p.name for p in out.iterdir()) == sorted(FILES)


def test_overrun_periods_are_counted_and_shaded(tmp_path: Path) -> None:
    rec = DATA / "overrun.blf"
    res = make_report(rec, DATA / "overrun.blf.signals.toml", tmp_path / "o",
                      driveline=DATA / "configs" / "overrun.toml", model="overrun",
                      operating_point=False)
    dis = res.events["disengaged"]
    assert 0.2 < dis["share"] < 0.7 and dis["events"] >= 5  # ≈ 3.27 Hz load, 3 s record
    row = res.summary_row()
    assert row["disengaged_share"] == pytest.approx(dis["share"])
    doc = json.loads(res.files["result.json"].read_text())
    assert doc["events"]["disengaged"]["events"] == dis["events"]
    assert "disengaged (overrun / out of contact)" in res.files["report.html"].read_text()
