"""``ptoid ingest`` as a process: it leaves with a quick exit (main.QUICK_EXIT) after writing
the table and the report whole, and starts OpenBLAS on one thread without leaving
``OPENBLAS_NUM_THREADS`` behind."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd

DATA = Path(__file__).resolve().parents[2] / "data" / "synthetic"


def _map(tmp_path: Path) -> Path:
    smap = tmp_path / "m.signals.toml"
    smap.write_text((DATA / "backlash.blf.signals.toml").read_text().replace(
        "../dbc/", str(DATA.parent / "dbc") + "/"))
    return smap


def _run(tmp_path: Path, env: dict[str, str]) -> tuple[subprocess.CompletedProcess[str], Path]:
    out, marker = tmp_path / "t.parquet", tmp_path / "atexit.txt"
    code = (
        "import atexit, os, sys\n"
        f"atexit.register(lambda: open({str(marker)!r}, 'w').write("
        "os.environ.get('OPENBLAS_NUM_THREADS', '-')))\n"
        f"sys.argv = ['ptoid', 'ingest', {str(DATA / 'backlash.blf')!r}, '--signals', "
        f"{str(_map(tmp_path))!r}, '--out', {str(out)!r}]\n"
        "from pipelines.cli.main import entry\n"
        "entry()\n"
        "print('not reached')\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300, check=False, cwd=tmp_path, env=env)
    return proc, marker


def test_quick_exit_writes_everything(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    proc, marker = _run(tmp_path, env)
    assert proc.returncode == 0, proc.stderr
    assert "not reached" not in proc.stdout and proc.stdout.rstrip().endswith(".report.json")
    assert len(pd.read_parquet(tmp_path / "t.parquet")) == 3000  # 3 s at 1 kHz
    assert json.loads((tmp_path / "t.report.json").read_text())["rate_hz"] == 1000.0
    assert marker.read_text() == "-"  # atexit ran; the variable was put back


def test_the_users_blas_threads_are_kept(tmp_path: Path) -> None:
    proc, marker = _run(tmp_path, {**os.environ, "OPENBLAS_NUM_THREADS": "2"})
    assert proc.returncode == 0, proc.stderr
    assert marker.read_text() == "2"
