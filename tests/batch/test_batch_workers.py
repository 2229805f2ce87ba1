"""Batch workers (issue 13 item 5): a dead worker fails only the recording it held, named,
and the rest go on; a full disk is retried by the next run. (``kill -9`` of the main process,
no worker left and a rerun completing: ``tests/hostile/test_hostile_corpus.py``.)"""

from __future__ import annotations

import shutil
from pathlib import Path

import pandas as pd
import pytest

from pipelines.cli.main import main

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "data" / "synthetic"
NAMES = ("linear.blf", "overrun.blf", "slip.blf")


def _inputs(tmp: Path) -> list[str]:
    src = tmp / "in"
    src.mkdir()
    shutil.copytree(DATA.parent / "dbc", tmp / "dbc")
    for n in NAMES:
        shutil.copy(DATA / n, src / n)
        shutil.copy(DATA / f"{n}.signals.toml", src / f"{n}.signals.toml")
    return [str(src / n) for n in NAMES]


def test_a_dead_worker_fails_only_its_recording(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    # the worker analysing overrun.blf dies as the OOM killer would end it (kill -9)
    monkeypatch.setenv("PTOID_FAULT_KILL_WORKER", "overrun.blf")
    out = tmp_path / "out"
    assert main(["batch", *_inputs(tmp_path), "--out", str(out), "--model", "linear",
                 "--workers", "2", "--job", "internal"]) == 1
    capsys.readouterr()
    df = pd.read_csv(out / "summary.csv").set_index("name")
    assert df.loc["linear.blf", "status"] == "ok" and df.loc["slip.blf", "status"] == "ok"
    assert df.loc["overrun.blf", "status"] == "error"
    assert "the worker process died while analysing this recording" in \
        df.loc["overrun.blf", "error"]
    # not cached as a permanent failure: a rerun without the fault analyses it
    monkeypatch.delenv("PTOID_FAULT_KILL_WORKER")
    assert main(["batch", *[str(tmp_path / "in" / n) for n in NAMES], "--out", str(out),
                 "--model", "linear", "--workers", "1", "--job", "internal"]) == 0
    assert (pd.read_csv(out / "summary.csv")["status"] == "ok").all()


def test_a_full_disk_is_retried_by_the_next_run(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    """Issue 13 item 5: a failure of the system (a full disk at the final rename) is not
    cached as the recording's: the next run retries it without --retry-failed."""
    inputs = _inputs(tmp_path)[:2]
    out = tmp_path / "out"
    monkeypatch.setenv("PTOID_FAULT_DISK_FULL", "linear.blf")
    assert main(["batch", *inputs, "--out", str(out), "--model", "linear", "--workers", "0",
                 "--job", "internal"]) == 1
    df = pd.read_csv(out / "summary.csv").set_index("name")
    assert "No space left on device" in df.loc["linear.blf", "error"]
    kept = out / "_batch" / "pending" / "linear.blf"
    assert (kept / "manifest.json").is_file()  # the finished analysis waits for the retry
    monkeypatch.delenv("PTOID_FAULT_DISK_FULL")
    capsys.readouterr()
    assert main(["batch", *inputs, "--out", str(out), "--model", "linear", "--workers", "0",
                 "--job", "internal"]) == 0
    assert "2 ok, 0 failed, 2 unchanged" in capsys.readouterr().out  # none analysed again
    assert not kept.exists() and (out / "linear.blf" / "manifest.json").is_file()
    df = pd.read_csv(out / "summary.csv").set_index("name")
    assert (df["status"] == "ok").all()
