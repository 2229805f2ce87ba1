"""Batch workers (issue 13 item 5): a dead worker fails only the recording it held, named,
and the rest go on; after ``kill -9`` of the main process no worker is left, and a rerun
completes."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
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
    # the worker analysing overrun.blf dies as the OOM killer would end it (exit 137)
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


def _children(pid: int) -> list[int]:
    kids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            kids.append(int(d.name))
    return kids


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc (Linux)")
def test_kill_9_of_the_main_process_leaves_no_worker(tmp_path: Path) -> None:
    inputs = _inputs(tmp_path)
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    proc = subprocess.Popen([sys.executable, "-m", "pipelines.cli.main", "batch", *inputs,
                             "--out", str(out), "--model", "auto", "--workers", "2"],
                            cwd=REPO, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        workers: list[int] = []
        while time.monotonic() < deadline and len(workers) < 2:
            time.sleep(0.2)
            workers = [k for k in _children(proc.pid) if _alive(k)]
            workers = [k for k in workers if b"multiprocessing" in
                       Path(f"/proc/{k}/cmdline").read_bytes()] if workers else []
        assert len(workers) >= 1, "the pool never started"
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline and any(_alive(w) for w in workers):
            time.sleep(0.2)
        assert not [w for w in workers if _alive(w)], "workers outlived the batch"
    finally:
        if proc.poll() is None:
            proc.kill()
    # the rerun takes the lock the kernel released, sweeps the staging folders, completes
    assert main(["batch", *inputs, "--out", str(out), "--model", "linear", "--workers", "1",
                 "--job", "internal"]) == 0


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
