"""``ptoid fit``/``fatigue`` leave with ``os._exit`` after their outputs (main.QUICK_EXIT):
nothing written is lost, atexit handlers run, the exit code is main()'s, a closed pipe is
quiet."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
REC = REPO / "data" / "synthetic" / "linear.blf"


def test_fit_writes_everything_runs_atexit_and_keeps_the_exit_code(tmp_path: Path) -> None:
    out, marker = tmp_path / "fit.json", tmp_path / "atexit.txt"
    code = (
        "import atexit, sys\n"
        f"atexit.register(lambda: open({str(marker)!r}, 'w').write('ran'))\n"
        f"sys.argv = ['ptoid', 'fit', {str(REC)!r}, '--json', {str(out)!r}]\n"
        "from pipelines.cli.main import entry\n"
        "entry()\n"
        "print('not reached')\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300, check=False, cwd=tmp_path)
    assert "not reached" not in proc.stdout
    assert proc.stdout.rstrip().splitlines()[-1].lstrip().startswith(
        ("linear", "backlash", "overrun", "freeplay-overrun", "slip", "hardening"))
    assert "[[Model selection]]" in proc.stdout  # the whole report came out
    d = json.loads(out.read_text())  # complete JSON
    assert d["model"] == "linear"
    assert proc.returncode == (0 if d["success"] and d["reliable"] else 1), proc.stderr
    assert marker.read_text() == "ran"


def test_a_closed_pipe_is_quiet() -> None:
    script = Path(sys.executable).with_name("ptoid")
    cmd = f"'{script}' fit '{REC}' | head -n 1"
    proc = subprocess.run(["bash", "-o", "pipefail", "-c", cmd], capture_output=True,
                          text=True, timeout=300, check=False)
    assert proc.stdout.startswith("[[Model]]")
    assert "Traceback" not in proc.stderr and "Exception ignored" not in proc.stderr, \
        proc.stderr
