"""End to end: ``ptoid batch`` with a corrupt file among good ones, resume, kill -9 then resume,
a Dask LocalCluster, bad inputs."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from _batch_data import GOOD, ROOT, copy_recordings

from pipelines.cli.main import main
from pipelines.products.batch import run_batch
from pipelines.products.batch.progress import Progress
from pipelines.products.batch.summary import build_table, render_html, robust_z

PY = sys.executable


def _tmp_files(out: Path) -> list[Path]:
    return [p for p in out.rglob("*") if p.name.endswith(".tmp")]


def test_corrupt_among_good_then_resume(recs: Path, tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    dl = str(ROOT / "data/synthetic/configs/linear.toml")
    rc = main(["batch", str(recs), "--out", str(out), "--model", "linear", "--workers", "2",
               "--driveline", dl])
    assert rc == 1
    df = pd.read_parquet(out / "summary.parquet")
    assert sorted(df["name"]) == sorted([*GOOD, "corrupt.blf"])
    st = dict(zip(df["name"], df["status"], strict=True))
    assert st.pop("corrupt.blf") == "error" and set(st.values()) == {"ok"}
    err = str(df.set_index("name").loc["corrupt.blf", "error"])
    assert "cut short" in err or "ends at byte" in err
    csv = pd.read_csv(out / "summary.csv")
    assert list(csv["name"]) == list(df["name"])
    ok = df[df["status"] == "ok"]
    for name in ok["name"]:  # one report folder each, complete
        for f in ("report.html", "result.json", "cycles.csv", "signals.parquet",
                  "manifest.json"):
            assert (out / name / f).is_file(), (name, f)
        man = json.loads((out / name / "manifest.json").read_text())
        assert man["content_hash"].startswith("sha256:") and man["status"] == "ok"
        assert ".tmp" not in (out / name / "result.json").read_text()
    assert not (out / "corrupt.blf").exists()
    # parameters with intervals, natural frequencies, cycles and DEL in the summary
    for col in ("content_hash", "model", "param_k", "param_k_ci_low", "param_k_ci_high",
                "fn_model_hz", "fn_data_hz", "cycles_total", "del_m3_Nm", "outliers"):
        assert col in df.columns, col
    assert (ok["param_k"] > 0).all() and ok["fn_model_hz"].between(2, 5).all()
    page = (out / "summary.html").read_text()
    assert "data:image/png;base64," in page and "corrupt.blf" in page
    assert not _tmp_files(out)
    capsys.readouterr()

    # resume: nothing changed, nothing is redone, the summary is the same
    before = {n: (out / n / "manifest.json").stat().st_mtime_ns for n in ok["name"]}
    res = run_batch([recs], out=out, model="linear", workers=2, driveline=dl,
                    progress=False)
    assert res.processed == [] and len(res.skipped) == len(GOOD) + 1
    assert not res.ok and res.failed == ["corrupt.blf"]
    assert {n: (out / n / "manifest.json").stat().st_mtime_ns for n in ok["name"]} == before
    df2 = pd.read_parquet(out / "summary.parquet")
    pd.testing.assert_frame_equal(df.drop(columns=["outliers"]), df2.drop(columns=["outliers"]))

    # a changed recording (and only it) is redone; a changed setting redoes all
    os.utime(recs / "linear.blf")  # touched, same content: still skipped
    res = run_batch([recs], out=out, model="linear", workers=0, driveline=dl,
                    progress=False)
    assert res.processed == []
    (recs / "corrupt.blf").write_bytes((ROOT / "data/synthetic/backlash.blf").read_bytes())
    res = run_batch([recs], out=out, model="linear", workers=0, driveline=dl,
                    progress=False)
    assert res.processed == ["corrupt.blf"] and res.ok
    assert (out / "corrupt.blf" / "report.html").is_file()
    assert not (out / "_batch" / "errors" / "corrupt.blf.json").exists()


def _finished(out: Path) -> list[str]:
    """Report folders in place (not the hidden staging folders of running jobs)."""
    return sorted(p.parent.name for p in out.glob("*/manifest.json")
                  if not p.parent.name.startswith("."))


def _batch_cmd(inputs: Path, out: Path, *extra: str) -> list[str]:
    return [PY, "-m", "pipelines.cli.main", "batch", str(inputs), "--out", str(out),
            "--model", "linear", "--job", "internal", *extra]


def test_kill9_then_resume(tmp_path: Path) -> None:
    rec = tmp_path / "rec"
    names = ("linear.blf", "linear.mcap", "backlash.blf", "freeplay-overrun.log",
             "overrun.log", "slip.blf")
    copy_recordings(rec, names)
    out = tmp_path / "out"
    proc = subprocess.Popen(_batch_cmd(rec, out, "--workers", "1"), cwd=ROOT,
                            start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    t0 = time.monotonic()
    try:
        while not _finished(out):
            assert proc.poll() is None, "the batch ended before the first result"
            assert time.monotonic() - t0 < 90, "no result after 90 s"
            time.sleep(0.02)
        os.killpg(proc.pid, signal.SIGKILL)  # the batch and its workers, mid-run
    finally:
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    done = _finished(out)
    assert 1 <= len(done) < len(names)
    for n in done:  # what finished is complete
        json.loads((out / n / "manifest.json").read_text())
        json.loads((out / n / "result.json").read_text())

    r = subprocess.run(_batch_cmd(rec, out, "--workers", "2"), cwd=ROOT, capture_output=True,
                       text=True, timeout=180)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"{len(done)} unchanged (skipped)" in r.stdout
    df = pd.read_parquet(out / "summary.parquet")
    assert sorted(df["name"]) == sorted(names) and (df["status"] == "ok").all()
    assert not _tmp_files(out), _tmp_files(out)
    for n in names:
        assert (out / n / "manifest.json").is_file() and (out / n / "result.json").is_file()


def test_dask_local_cluster(tmp_path: Path) -> None:
    pytest.importorskip("distributed", reason="dask.distributed not installed "
                                              "(pip install 'ptoid[dask]')")
    rec = tmp_path / "rec"
    copy_recordings(rec, ("linear.blf", "linear.mcap", "backlash.blf"))
    out = tmp_path / "out"
    res = run_batch([rec / "*.blf", rec / "linear.mcap"], out=out, dask_local=2,
                    model="linear", job="internal", progress=False)
    assert res.ok and "LocalCluster" in res.backend
    assert sorted(res.processed) == ["backlash.blf", "linear.blf", "linear.mcap"]
    assert len(res.warm) == 2 and all(w["warm_s"] > 0 for w in res.warm)
    # warm workers: no recording loaded or compiled a numba kernel
    assert [o["kernels_loaded"] for o in res.outcomes] == [0, 0, 0]
    pids = {o["worker"]["pid"] for o in res.outcomes}
    assert pids <= {w["pid"] for w in res.warm} and os.getpid() not in pids
    df = pd.read_parquet(out / "summary.parquet")
    assert (df["status"] == "ok").all() and df["param_k"].notna().all()


def test_warm_pool_pays_no_compilation(tmp_path: Path) -> None:
    rec = tmp_path / "rec"
    copy_recordings(rec, ("linear.blf", "backlash.blf"))
    res = run_batch([rec], out=tmp_path / "out", workers=1, model="linear", job="internal",
                    progress=False)
    assert res.ok
    assert [o["kernels_loaded"] for o in res.outcomes] == [0, 0]
    assert res.warm and res.warm[0]["warm_s"] > 0 and res.warm[0]["kernels_loaded"] > 0


def test_bad_inputs(recs: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                    capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    assert main(["batch", str(recs / "linear.blf"), "--out", str(out), "--model", "linear",
                 "--workers", "0", "--job", "internal"]) == 0
    summary = (out / "summary.parquet").read_bytes()
    manifest = (out / "linear.blf" / "manifest.json").read_bytes()
    capsys.readouterr()

    # output folder that is a file
    f = tmp_path / "afile"
    f.write_text("keep me")
    assert main(["batch", str(recs), "--out", str(f), "--workers", "0"]) == 2
    assert "is a file" in capsys.readouterr().err and f.read_text() == "keep me"

    # unreadable folder (root reads anything: make the listing fail the way it would)
    locked = tmp_path / "locked"
    locked.mkdir()
    (locked / "x.blf").write_bytes(b"")
    locked.chmod(0)
    if os.geteuid() == 0:
        import pipelines.products.batch.inputs as inp

        real = inp.os.scandir

        def deny(path: object) -> object:
            if Path(str(path)) == locked:
                raise PermissionError(13, "Permission denied", str(path))
            return real(path)  # type: ignore[call-overload]

        monkeypatch.setattr(inp.os, "scandir", deny)
    try:
        assert main(["batch", str(recs), str(locked), "--out", str(out), "--workers",
                     "0"]) == 2
    finally:
        locked.chmod(0o755)
    e = capsys.readouterr().err
    assert "cannot read folder" in e and str(locked) in e

    # a glob that matches nothing, a missing file
    assert main(["batch", str(tmp_path / "nothing*.blf"), "--out", str(out)]) == 2
    assert "matches no recording" in capsys.readouterr().err
    monkeypatch.undo()

    # a signals map that matches no recording: every one fails with the map's error
    bad = tmp_path / "bad.signals.toml"
    bad.write_text('dbc = ["%s"]\n[channels.torque]\nsource = "NoSuch.Signal"\n'
                   '[channels.speed_in]\nsource = "NoSuch.In"\n[channels.speed_out]\n'
                   'source = "NoSuch.Out"\n' % (ROOT / "data/dbc/ptoid_synthetic.dbc"))
    rc = main(["batch", str(recs / "linear.blf"), str(recs / "backlash.blf"), "--signals",
               str(bad), "--out", str(out), "--workers", "0", "--model", "linear",
               "--job", "internal"])
    cap = capsys.readouterr()
    assert rc == 1 and "matched none of the 2 recording(s)" in cap.err
    assert "NoSuch" in cap.err
    # nothing lost: the earlier result and summary are untouched
    assert (out / "summary.parquet").read_bytes() == summary
    assert (out / "linear.blf" / "manifest.json").read_bytes() == manifest
    # an invalid map file is a usage error before anything runs
    bad.write_text("this is [not toml")
    assert main(["batch", str(recs), "--signals", str(bad), "--out", str(out)]) == 2
    assert "invalid TOML" in capsys.readouterr().err
    assert not _tmp_files(out)


def test_dask_missing_message(recs: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                              capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)  # import fails
    rc = main(["batch", str(recs / "linear.blf"), "--out", str(tmp_path / "o"),
               "--dask-local", "1", "--job", "internal", "--model", "linear"])
    assert rc == 2 and "pip install 'ptoid[dask]'" in capsys.readouterr().err


def test_outliers_and_progress() -> None:
    x = np.array([4100.0, 4090, 4110, 4095, 4105, 9000, np.nan])
    z = robust_z(x)
    assert abs(z[5]) > 3.5 and np.all(np.abs(z[:5]) < 3.5) and np.isnan(z[6])
    recs = [{"name": f"r{i}", "file": f"r{i}", "status": "ok", "content_hash": "h",
             "row": {"param_k": v, "param_k_ci_low": v - 5, "param_k_ci_high": v + 5,
                     "fn_model_hz": 3.26}} for i, v in enumerate(x[:6])]
    recs.append({"name": "bad", "file": "bad", "status": "error", "error": "boom"})
    df = build_table(recs)
    assert df.loc[5, "outliers"] == "param_k" and (df.loc[:4, "outliers"] == "").all()
    page = render_html(df)
    assert "class=out" in page and "data:image/png;base64," in page and "boom" in page

    import io

    s = io.StringIO()
    p = Progress(4, skipped=1, stream=s, tty=False, interval=0)
    p.start()
    p.update(True, "a")
    p.update(False, "b", "broken")
    p.update(True, "c")
    text = s.getvalue()
    assert "failed: b: broken" in text and "4/4 done, 1 failed, 1 skipped" in text
    assert "rec/s" in text and "ETA" in text and "\r" not in text
