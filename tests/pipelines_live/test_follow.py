"""``ptoid monitor --follow FILE`` (issue 13 item 8): a log still being written is counted
frame by frame as a writer thread appends it in pieces cut anywhere (inside a line, inside a
BLF container); the result equals ``--from`` on the finished file; an unfinished tail is not
counted and is noted; Ctrl-C/SIGTERM and the idle timeout end it with result.json written."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import can
import numpy as np
import pytest

from pipelines.cli.main import main
from pipelines.live.follow import FollowError, follow_recording
from pipelines.live.monitor import Monitor, monitor_recording

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "data" / "synthetic"
NAMES = ("backlash.blf", "backlash.asc", "freeplay-overrun.log", "backlash.trc",
         "backlash.csv")


def _source(name: str, tmp: Path) -> Path:
    """A committed recording, or backlash.blf written as TRC / python-can CSV by python-can's
    own writers (with the same channel map)."""
    if (DATA / name).exists():
        return DATA / name
    p = tmp / "src" / name
    p.parent.mkdir(exist_ok=True)
    writer = can.TRCWriter(p) if name.endswith(".trc") else can.CSVWriter(p)
    with writer:
        for msg in can.BLFReader(DATA / "backlash.blf"):
            writer.on_message_received(msg)
    return p


def _map(name: str) -> Path:
    return DATA / (f"{name}.signals.toml" if (DATA / name).exists()
                   else "backlash.blf.signals.toml")


class Writer(threading.Thread):
    """Appends ``data`` to ``path`` in pieces of 1-``most`` bytes (seeded), flushed, with a
    pause after each: a logger writing its file."""

    def __init__(self, path: Path, data: bytes, *, seed: int = 1, most: int = 20000,
                 pause: float = 0.003) -> None:
        super().__init__(daemon=True)
        self.path, self.data, self.most, self.pause = path, data, most, pause
        self.rng = random.Random(seed)
        self.halt = threading.Event()

    def run(self) -> None:
        pos = 0
        with open(self.path, "ab") as f:
            while pos < len(self.data) and not self.halt.is_set():
                n = self.rng.randint(1, self.most)
                f.write(self.data[pos:pos + n])
                f.flush()
                pos += n
                time.sleep(self.pause)


def _follow(name: str, data: bytes, tmp: Path, **kw: object):  # type: ignore[no-untyped-def]
    dst = tmp / name
    dst.write_bytes(b"")
    w = Writer(dst, data, **kw)  # type: ignore[arg-type]
    w.start()
    mon = Monitor(_map(name))
    res = follow_recording(dst, mon, poll=0.02, idle_timeout=0.6)
    w.join()
    return res


@pytest.mark.parametrize("name", NAMES)
def test_a_growing_file_counts_as_the_finished_one(name: str, tmp_path: Path) -> None:
    src = _source(name, tmp_path)
    res = _follow(name, src.read_bytes(), tmp_path)
    ref = monitor_recording(src, Monitor(_map(name)))
    assert res.status == "idle timeout"
    assert res.frames == sum(1 for _ in can.LogReader(src))  # python-can's count
    assert res.frames == ref.frames and res.samples == ref.samples
    assert res.cycles is not None and ref.cycles is not None
    for f in ("from_value", "to_value", "count", "start_index", "end_index"):
        np.testing.assert_array_equal(getattr(res.cycles, f), getattr(ref.cycles, f))
    assert res.alarms == ref.alarms and res.warnings == ref.warnings  # nothing to note


def test_an_unfinished_line_is_held_back_and_noted(tmp_path: Path) -> None:
    name = "freeplay-overrun.log"
    raw = (DATA / name).read_bytes()
    cut = raw.index(b"\n", len(raw) // 2) + 15  # inside a line: "(1780300801.5" ...
    res = _follow(name, raw[:cut], tmp_path)
    whole = raw[:raw.rindex(b"\n", 0, cut) + 1]
    (tmp_path / "whole.log").write_bytes(whole)
    assert res.frames == sum(1 for _ in can.LogReader(tmp_path / "whole.log"))
    assert res.frames < 6805
    assert cut - len(whole) == 14
    assert f"the file ends inside a line at byte {len(whole)} (14 byte(s) without a line " \
        "end, still being written): not counted" in res.warnings


def test_a_blf_cut_inside_a_container_counts_what_is_written(tmp_path: Path) -> None:
    name = "backlash.blf"
    raw = (DATA / name).read_bytes()
    res = _follow(name, raw[:len(raw) - 3000], tmp_path)
    assert 0 < res.frames < 6804
    assert any("the file ends inside a record at byte" in w for w in res.warnings)
    # the frames of the partial container are those python-can reads from the same bytes
    (tmp_path / "cut.blf").write_bytes(raw[:len(raw) - 3000])
    assert res.frames == sum(1 for _ in can.BLFReader(tmp_path / "cut.blf"))


def test_a_garbled_line_is_an_error_with_the_result_so_far(tmp_path: Path) -> None:
    name = "freeplay-overrun.log"
    raw = (DATA / name).read_bytes()
    at = raw.index(b"\n", len(raw) // 2) + 1
    bad = raw[:at] + b"(1780300801.0) can0 this is no frame\n" + raw[at:]
    with pytest.raises(FollowError, match="unreadable line") as info:
        _follow(name, bad, tmp_path)
    assert info.value.result.status == "damaged" and info.value.result.frames > 0


def test_a_replaced_file_ends_the_follow(tmp_path: Path) -> None:
    name = "freeplay-overrun.log"
    raw = (DATA / name).read_bytes()
    dst = tmp_path / name
    dst.write_bytes(raw[:100_000])

    def rotate() -> None:
        time.sleep(0.3)
        os.replace(dst, tmp_path / "old.log")
        dst.write_bytes(raw[:50])

    threading.Thread(target=rotate, daemon=True).start()
    res = follow_recording(dst, Monitor(DATA / f"{name}.signals.toml"), poll=0.02)
    assert res.status == "file replaced"
    assert any("replaced or shrank" in w for w in res.warnings)


def test_bad_follow_options_are_one_line(tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    gz = tmp_path / "run.blf.gz"
    gz.write_bytes(b"")
    sig = str(DATA / "backlash.blf.signals.toml")
    cases = [
        (["--follow", str(gz), "--signals", sig], "a .gz file cannot be followed"),
        (["--follow", str(tmp_path / "none.blf"), "--signals", sig], "none.blf: no such file"),
        (["--from", str(DATA / "backlash.blf"), "--idle-timeout", "1"],
         "--poll and --idle-timeout go with --follow RECORDING"),
        (["--follow", str(DATA / "backlash.blf"), "--poll", "0"], "--poll: expected a "
                                                                  "positive interval"),
        (["--follow", str(DATA / "backlash.blf"), "--from", str(DATA / "backlash.blf")],
         "found --from and --follow"),
    ]
    for args, message in cases:
        assert main(["monitor", *args]) == 2, args
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1, err


@pytest.mark.skipif(not hasattr(signal, "SIGTERM"), reason="POSIX signals")
def test_sigterm_ends_the_cli_follow_with_its_result(tmp_path: Path) -> None:
    """From process start: ``ptoid monitor --follow`` on a file a writer is appending to;
    SIGTERM ends it with exit 0, result.json written, the frames so far counted."""
    name = "backlash.asc"
    raw = (DATA / name).read_bytes()
    dst = tmp_path / name
    dst.write_bytes(raw[:400])  # the header and a few lines
    out = tmp_path / "live"
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "pipelines.cli.main", "monitor", "--follow", str(dst),
         "--signals", str(DATA / f"{name}.signals.toml"), "--out", str(out), "--poll",
         "0.05"], cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True)
    w = Writer(dst, raw[400:len(raw) * 2 // 3], most=4000, pause=0.01)
    try:
        w.start()
        deadline = time.monotonic() + 30
        est = out / "estimates.jsonl"
        while time.monotonic() < deadline and not (est.exists() and est.read_text().count(
                "\n") >= 1):
            time.sleep(0.05)
        w.join()
        time.sleep(0.3)
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=20)
    finally:
        w.halt.set()
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, stderr
    assert "Traceback" not in stderr
    res = json.loads((out / "result.json").read_text())
    assert res["status"] == "interrupted"
    written = dst.read_bytes()
    whole = written[:written.rindex(b"\n") + 1]
    (tmp_path / "whole.asc").write_bytes(whole)
    assert res["frames"] == sum(1 for _ in can.LogReader(tmp_path / "whole.asc")) > 1000
    assert "backlash.asc: interrupted:" in stdout
