"""The harness of the hostile-input corpus: run ``ptoid`` from process start under a memory
budget, measure the peak RSS of the command and of each of its worker processes (the
budget is per process), and snapshot folders before and after.

* :func:`run_cli` starts ``python -m pipelines.cli.main ARGS`` with ``PTOID_MEMORY_BUDGET``
  set, through a small launcher (:data:`LAUNCHER`) that forks, execs it and waits for it with
  ``os.wait4``: the kernel's account of that child, its peak RSS including the worker
  processes it waited for (a batch's pool). Started straight from pytest, the child's
  ``ru_maxrss`` would start at pytest's own size (at ``exec`` the kernel keeps the high
  water mark of the memory the child came from: measured, a 600 MB parent made ``python -c
  pass`` report 612 MB; through the 11 MB launcher it reports 11 MB).
* :func:`snapshot` hashes every file under a folder; :func:`changed` lists what differs.
* :func:`assert_clean_error` checks a one-line message without a traceback.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "data" / "synthetic"
DBC = REPO / "data" / "dbc"
#: the budget every case runs under, and the peak no process of the command may reach
BUDGET = "1GiB"
BUDGET_MB = 1024


#: fork, exec argv[2:], wait4 it; write [exit code, peak RSS in KiB] to argv[1]
LAUNCHER = """import json, os, sys
pid = os.fork()
if pid == 0:
    os.execv(sys.argv[2], sys.argv[2:])
_, status, usage = os.wait4(pid, 0)
with open(sys.argv[1], "w") as fh:
    json.dump([os.waitstatus_to_exitcode(status), usage.ru_maxrss], fh)
"""


@dataclass
class Run:
    """A finished ``ptoid`` process."""

    args: list[str]
    rc: int
    stdout: str
    stderr: str
    peak_mb: float

    @property
    def lines(self) -> list[str]:
        """Non-empty stderr lines."""
        return [x for x in self.stderr.splitlines() if x.strip()]


def run_cli(args: list[str], tmp: Path, *, env: dict[str, str] | None = None,
            timeout: float = 120.0, argv: list[str] | None = None) -> Run:
    """Run ``ptoid ARGS`` in a fresh process (cwd ``tmp``) under :data:`BUDGET` (``argv``:
    another command instead, to test the harness)."""
    full = dict(os.environ, PYTHONDONTWRITEBYTECODE="1", PTOID_MEMORY_BUDGET=BUDGET,
                PYTHONPATH=str(REPO))
    full.pop("PTOID_MEMORY_BUDGET_SOURCE", None)
    full.update(env or {})
    with tempfile.TemporaryFile("w+") as fo, tempfile.TemporaryFile("w+") as fe, \
            tempfile.NamedTemporaryFile("r", suffix=".json") as res:
        proc = subprocess.Popen([sys.executable, "-S", "-c", LAUNCHER, res.name,
                                 *(argv or [sys.executable, "-m", "pipelines.cli.main",
                                            *args])],
                                cwd=tmp, env=full, stdout=fo, stderr=fe,
                                start_new_session=True)
        timer = threading.Timer(timeout, os.killpg, (proc.pid, signal.SIGKILL))
        timer.start()
        try:
            proc.wait()
        finally:
            timer.cancel()
        fo.seek(0)
        fe.seek(0)
        got = json.loads(res.read() or "[-9, 0]")
        run = Run(list(args), int(got[0]), fo.read(), fe.read(), got[1] / 1024)
    assert run.rc != -9 or timeout <= 0, f"{args}: killed after {timeout} s (a hang)"
    return run


def snapshot(root: Path) -> dict[str, str]:
    """SHA-256 of every file under ``root`` (relative paths), folders as ``"<dir>"``."""
    out: dict[str, str] = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        if p.is_dir():
            out[rel] = "<dir>"
        elif p.is_file():
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def changed(before: dict[str, str], after: dict[str, str]) -> list[str]:
    """Paths added, removed or changed between two snapshots."""
    return sorted(k for k in before.keys() | after.keys() if before.get(k) != after.get(k))


def assert_clean_error(run: Run, command: str, *fragments: str, rc: int = 2) -> str:
    """Exit code ``rc``, no traceback, one line ``ptoid COMMAND: error: ...`` holding every
    fragment; returns the line."""
    assert run.rc == rc, (run.rc, run.stderr[-2000:])
    assert "Traceback" not in run.stderr and "Traceback" not in run.stdout, run.stderr
    assert len(run.lines) == 1, run.lines
    line = run.lines[0]
    assert line.startswith(f"ptoid {command}: error: "), line
    for f in fragments:
        assert f in line, (f, line)
    return line


def assert_bounded(run: Run) -> None:
    """No process of the command (main or worker) reached the budget: ``ru_maxrss`` of a
    waited-for tree is the largest peak of any process in it."""
    assert run.peak_mb < BUDGET_MB, f"{run.args}: peak {run.peak_mb:.0f} MB"


def channel_map(dest: Path, name: str = "backlash.blf") -> Path:
    """A committed recording's channel map with its DBC path made absolute."""
    text = (DATA / f"{name}.signals.toml").read_text(encoding="utf-8").replace(
        "../dbc/", str(DBC) + "/")
    p = dest / "map.toml"
    p.write_text(text, encoding="utf-8")
    return p


def load_test_module(rel: str, name: str) -> ModuleType:
    """Another test folder's helper module (reused, not copied), e.g. the batch data."""
    spec = importlib.util.spec_from_file_location(name, REPO / "tests" / rel)
    assert spec is not None and spec.loader is not None
    mod = sys.modules.get(name)
    if mod is None:
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
    return mod
