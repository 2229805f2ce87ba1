"""The hostile-input corpus (issue 13 item 9): every case runs ``ptoid`` from process start
under a 1 GiB memory budget and asserts its exit code, a one-line message without a
traceback, the peak RSS of the command and of each worker under the budget (a budget is
per process), and that nothing outside the
command's own outputs changed (every file of the case folder hashed before and after).

Bombs (BLF zlib, a BLF container over the budget's cap, MCAP zstd, .csv.gz, .asc.gz, a line
without end, a grid over the budget), wrong types in the channel map, unsorted and jumping
clocks, and the batch cases (script and fragment names, foreign files in --out, kill -9 of
the main process, a worker killed, a full disk) with files made in the test, small.
The in-process tests of each behaviour stay where they are (tests/io_can/test_bombs.py,
tests/ingest/test_hostile_inputs.py, tests/batch/...); this corpus runs the command a user
runs, as a user runs it.
"""

from __future__ import annotations

import gzip
import json
import re
import shutil
import signal
import struct
import subprocess
import sys
import time
import zlib
from collections.abc import Callable
from pathlib import Path
from urllib.parse import unquote

import numpy as np
import pandas as pd
import pytest
from _hostile_harness import (
    BUDGET,
    DATA,
    REPO,
    assert_bounded,
    assert_clean_error,
    changed,
    channel_map,
    load_test_module,
    run_cli,
    snapshot,
)

MIB = 1 << 20
bombs = load_test_module("io_can/test_bombs.py", "_io_can_bombs")  # its zlib zeros stream
batch_data = load_test_module("batch/_batch_data.py", "_batch_data")  # recordings + sidecars


def test_the_harness_measures_the_childs_own_peak(tmp_path: Path) -> None:
    """The peak is the child's (a 300 MB allocation reads as 300 MB and more), not this
    process's, whatever pytest holds."""
    alloc = "b = bytearray(300 << 20)\nfor i in range(0, len(b), 4096): b[i] = 1"
    run = run_cli([], tmp_path, argv=[sys.executable, "-S", "-c", alloc])
    assert run.rc == 0 and 300 < run.peak_mb < 400, run.peak_mb
    run = run_cli([], tmp_path, argv=[sys.executable, "-S", "-c", "raise SystemExit(3)"])
    assert run.rc == 3 and run.peak_mb < 100, run.peak_mb


# -- bombs and budget: each is refused in one line, nothing written ------------------------
def _blf(tmp: Path, name: str, payload: bytes, usize: int) -> Path:
    from pipelines.recordings.io.can.blf import FILE_HEADER, OBJ_BASE

    body = struct.pack("<H6xL4x", 2, usize) + payload
    size = OBJ_BASE.size + len(body)
    cont = OBJ_BASE.pack(b"LOBJ", 16, 1, size, 10) + body + b"\0" * (size % 4)
    head = FILE_HEADER.pack(b"LOGG", 144, 5, 0, 0, 0, 2, 6, 8, 1, 144 + len(cont), 0, 1, 0,
                            *([0] * 16))
    p = tmp / name
    p.write_bytes(head + b"\0" * (144 - FILE_HEADER.size) + cont)
    return p


def blf_zlib_bomb(tmp: Path) -> tuple[list[str], list[str]]:
    """256 MiB of zeros in a 0.25 MB container that declares 128 KiB."""
    p = _blf(tmp, "bomb.blf", bombs._zeros_stream(256 << 20), 131072)
    return (["ingest", p.name, "--signals", str(channel_map(tmp)), "--out", "o.parquet"],
            ["bomb.blf", "log container at byte 144", "decompression bomb"])


def blf_over_the_budget(tmp: Path) -> tuple[list[str], list[str]]:
    """A container honest about its 40 MiB: over the 32 MiB a 1 GiB budget allows."""
    p = _blf(tmp, "big.blf", zlib.compress(b"\0" * (40 * MIB), 1), 40 * MIB)
    return (["ingest", p.name, "--signals", str(channel_map(tmp)), "--out", "o.parquet"],
            ["big.blf", "declares 41943040 uncompressed bytes, more than the 32 MiB a log "
             "container may hold under the memory budget of 1 GiB (from PTOID_MEMORY_BUDGET)"])


def mcap_zstd_bomb(tmp: Path) -> tuple[list[str], list[str]]:
    """A zstd chunk of linear.mcap declaring 3.5 GB."""
    raw = bytearray((DATA / "linear.mcap").read_bytes())
    pos, chunks = 8, []
    while pos + 9 <= len(raw) and raw[pos] != 0x0F:  # records up to the footer
        if raw[pos] == 0x06:
            chunks.append(pos)
        pos += 9 + struct.unpack_from("<Q", raw, pos + 1)[0]
    at = chunks[len(chunks) // 2]
    struct.pack_into("<Q", raw, at + 9 + 16, 3_500_000_000)
    (tmp / "bomb.mcap").write_bytes(bytes(raw))
    m = tmp / "map.toml"
    m.write_text((DATA / "linear.mcap.signals.toml").read_text(encoding="utf-8"),
                 encoding="utf-8")
    return (["ingest", "bomb.mcap", "--signals", str(m), "--out", "o.parquet"],
            ["bomb.mcap", f"chunk at byte {at}", "declares 3500000000 uncompressed bytes"])


def _gz_zeros(p: Path, head: bytes, n: int) -> None:
    with gzip.open(p, "wb", compresslevel=1) as fh:
        fh.write(head)
        for _ in range(n // MIB):
            fh.write(b"0" * MIB)


def csv_gz_bomb(tmp: Path) -> tuple[list[str], list[str]]:
    _gz_zeros(tmp / "zeros.csv.gz", "time,torque [N·m]\n0,".encode(), 64 * MIB)
    return (["fatigue", "zeros.csv.gz"],
            ["zeros.csv.gz: line 2 is longer than 1,048,576 bytes without a line end"])


def asc_gz_bomb(tmp: Path) -> tuple[list[str], list[str]]:
    head = (DATA / "backlash.asc").read_bytes()[:400]
    head = head[:head.rindex(b"\n") + 1]
    _gz_zeros(tmp / "zeros.asc.gz", head, 64 * MIB)
    lines = head.count(b"\n")
    return (["ingest", "zeros.asc.gz", "--signals", str(channel_map(tmp, "backlash.asc")),
             "--out", "o.parquet"],
            ["zeros.asc.gz", f"line {lines + 1}: line is longer than 1,048,576 bytes without "
             "a line end"])


def long_line(tmp: Path) -> tuple[list[str], list[str]]:
    good = b"(1700000000.000000) can0 123#0011223344556677\n"
    (tmp / "long.log").write_bytes(good * 3 + b"0" * (32 * MIB) + b"\n" + good * 2)
    return (["ingest", "long.log", "--signals", str(channel_map(tmp, "freeplay-overrun.log")),
             "--out", "o.parquet"], ["long.log, line 4", "without a line end"])


def grid_over_the_budget(tmp: Path) -> tuple[list[str], list[str]]:
    """Three channels whose clock runs 10 000 s at 1 kHz: a 10 M-sample grid."""
    t = [0.0, 0.001, 0.002, 10_000.0]
    pd.DataFrame({"time [s]": t, "torque [N·m]": [1.0, 2, 3, 4], "speed_in [rad/s]": [50.0] * 4,
                  "speed_out [rad/s]": [50.0] * 4}).to_csv(tmp / "long.csv", index=False)
    (tmp / "long.toml").write_text(
        '[resample]\nrate_hz = 1000.0\nmax_gap_s = 1e9\n'
        + "".join(f'[channels.{c}]\nsource = "{c} [{u}]"\nunit = "{u}"\n' for c, u in
                  (("torque", "N·m"), ("speed_in", "rad/s"), ("speed_out", "rad/s"))),
        encoding="utf-8")
    return (["ingest", "long.csv", "--signals", "long.toml", "--out", "o.parquet"],
            ["long.csv: a grid of 10,000,001 samples of 3 channel(s)", "would exceed the "
             "4,793,490 samples allowed by the memory budget of 1 GiB"])


def _backlash_with_map(tmp: Path, edit: Callable[[str], str | bytes]
                       ) -> tuple[list[str], list[str]]:
    shutil.copy(DATA / "backlash.blf", tmp / "r.blf")
    text = channel_map(tmp).read_text(encoding="utf-8")
    new = edit(text)
    m = tmp / "m.toml"
    if isinstance(new, bytes):
        m.write_bytes(new)
    else:
        m.write_text(new, encoding="utf-8")
    (tmp / "map.toml").unlink()
    return ["ingest", "r.blf", "--signals", "m.toml", "--out", "o.parquet"], []


def state_as_text(tmp: Path) -> tuple[list[str], list[str]]:
    args, _ = _backlash_with_map(tmp, lambda t: t.replace(
        'ratio = 1.0\n\n[channels.speed_out]', 'ratio = 1.0\nstate = "false"\n\n'
        '[channels.speed_out]'))
    return args, ["m.toml", "channels.speed_in.state: expected true or false, found 'false'"]


def map_not_utf8(tmp: Path) -> tuple[list[str], list[str]]:
    args, _ = _backlash_with_map(tmp, lambda t: b"\xff\xfe" + t.encode())
    return args, ["m.toml: not UTF-8 text (byte 0"]


def _clock(tmp: Path, t: np.ndarray, v: np.ndarray) -> None:
    pd.DataFrame({"time": t, "torque": v}).to_csv(tmp / "run.csv", index=False)
    (tmp / "run.csv.signals.toml").write_text(
        '[table]\ntime_column = "time"\n[channels.torque]\nsource = "torque"\nunit = "N·m"\n',
        encoding="utf-8")


def _signal(n: int = 4000) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(n) / 1000.0
    return t, 300.0 * np.sin(2 * np.pi * 2.0 * t) + 100.0


def clock_set_back(tmp: Path) -> tuple[list[str], list[str]]:
    t, v = _signal()
    t[2000:] -= 1.0
    _clock(tmp, t, v)
    return (["ingest", "run.csv", "--out", "o.parquet"],
            ["run.csv", "the clock jumps back 0.999 s at sample 2000"])


REFUSED = [blf_zlib_bomb, blf_over_the_budget, mcap_zstd_bomb, csv_gz_bomb, asc_gz_bomb,
           long_line, grid_over_the_budget, state_as_text, map_not_utf8, clock_set_back]


@pytest.mark.parametrize("case", REFUSED, ids=[c.__name__ for c in REFUSED])
def test_refused_in_one_line_within_the_budget(case: Callable[[Path], tuple[list[str],
                                                                              list[str]]],
                                               tmp_path: Path) -> None:
    args, fragments = case(tmp_path)
    before = snapshot(tmp_path)
    run = run_cli(args, tmp_path)
    assert_clean_error(run, args[0], *fragments)
    assert_bounded(run)
    assert changed(before, snapshot(tmp_path)) == []  # no partial output, input untouched


def test_unsorted_and_salvaged_clocks(tmp_path: Path) -> None:
    """Shuffled rows ingest as the sorted record (was: 4 samples at 1.12 Hz); a clock set
    back gives, with --salvage, the stretch before it; only the outputs are new."""
    t, v = _signal()
    order = np.random.default_rng(1).permutation(t.size)
    _clock(tmp_path, t[order], v[order])
    before = snapshot(tmp_path)
    run = run_cli(["ingest", "run.csv", "--out", "o.parquet"], tmp_path)
    assert run.rc == 0 and "Traceback" not in run.stderr, run.stderr
    assert_bounded(run)
    assert changed(before, snapshot(tmp_path)) == ["o.parquet", "o.report.json"]
    table = pd.read_parquet(tmp_path / "o.parquet")
    assert len(table) == 4000
    np.testing.assert_allclose(table["torque"].to_numpy(), v, atol=1e-9)
    clock_set_back(tmp_path)
    run = run_cli(["ingest", "run.csv", "--out", "s.parquet", "--salvage"], tmp_path)
    assert run.rc == 0 and "Traceback" not in run.stderr, run.stderr
    assert len(pd.read_parquet(tmp_path / "s.parquet")) == 2000


# -- batch: its own files only ------------------------------------------------------------
def _batch_inputs(tmp: Path, names: tuple[str, ...], as_names: tuple[str, ...] | None = None
                  ) -> list[str]:
    src = tmp / "in"
    batch_data.copy_recordings(src, names)  # with sidecars; tmp/dbc gets the DBC files
    for old, new in zip(names, as_names or names, strict=True):
        if old != new:
            (src / old).rename(src / new)
            (src / f"{old}.signals.toml").rename(src / f"{new}.signals.toml")
    return [str(src / n) for n in (as_names or names)]


#: ptoid's own temporary names (a staging folder of a worker that was killed: swept by the
#: next run)
STAGING = re.compile(r"^\..+\.\d+-[0-9a-f]{8}\.tmp$")


def _owned(rel: str, names: list[str]) -> bool:
    """A path batch may write: its state, its summaries, the recordings' report folders and
    its own temporary names."""
    parts = rel.split("/")
    if parts[0] != "out":
        return False
    return len(parts) == 1 or parts[1] in ("_batch", "summary.csv", "summary.parquet",
                                           "summary.html") or parts[1] in names \
        or STAGING.match(parts[1]) is not None


def _assert_only_owned(before: dict[str, str], after: dict[str, str], names: list[str]
                       ) -> None:
    foreign = [k for k in changed(before, after) if not _owned(k, names)]
    assert foreign == [], foreign
    gone = [k for k in before if k not in after]  # nothing that was there is gone
    assert gone == [], gone


def test_script_and_fragment_names(tmp_path: Path) -> None:
    """One recording named with a script scheme, a fragment and a query: its report link is
    relative, percent-encoded and leads to the report (the names of the issue, in one)."""
    names = ("javascript:alert(1);a#b?c.blf",)
    inputs = _batch_inputs(tmp_path, ("linear.blf",), names)
    (tmp_path / "out").mkdir()
    before = snapshot(tmp_path)
    run = run_cli(["batch", *inputs, "--out", "out", "--model", "linear", "--workers", "0"],
                  tmp_path)
    assert run.rc == 0 and "Traceback" not in run.stderr, run.stderr
    assert_bounded(run)
    _assert_only_owned(before, snapshot(tmp_path), list(names))
    page = (tmp_path / "out" / "summary.html").read_text(encoding="utf-8")
    hrefs = re.findall(r"href='([^']*)'", page)
    assert len(hrefs) == 1 and "javascript:" not in " ".join(hrefs).lower()
    for h in hrefs:
        assert h.startswith("./") and "#" not in h and "?" not in h
        assert (tmp_path / "out" / unquote(h[2:])).is_file(), h


def test_foreign_files_in_out_are_refused_untouched(tmp_path: Path) -> None:
    inputs = _batch_inputs(tmp_path, ("linear.blf",))
    out = tmp_path / "out"
    (out / "hooke.blf").mkdir(parents=True)
    (out / "summary.csv").write_text("my own summary\n")
    (out / "linear.blf").write_bytes(b"my own recording")
    (out / "hooke.blf" / "notes.txt").write_text("notes")
    (out / ".draft.tmp").write_text("draft")
    before = snapshot(tmp_path)
    run = run_cli(["batch", *inputs, "--out", "out", "--model", "linear"], tmp_path)
    assert_clean_error(run, "batch", "holds files a ptoid batch did not write", "summary.csv")
    assert_bounded(run)
    assert changed(before, snapshot(tmp_path)) == []


def _pids_of_children(pid: int) -> list[int]:
    kids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                kids.append(int(d.name))
    return kids


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc (Linux)")
def test_kill_9_of_the_main_process(tmp_path: Path) -> None:
    """No worker outlives the batch; a rerun completes; a user's file in --out survives."""
    inputs = _batch_inputs(tmp_path, ("slip.blf",))
    out = tmp_path / "out"
    out.mkdir()
    (tmp_path / "in" / "notes.txt").write_text("a user's notes beside the recordings")
    before = snapshot(tmp_path)
    env = dict(PYTHONDONTWRITEBYTECODE="1", PTOID_MEMORY_BUDGET=BUDGET, PYTHONPATH=str(REPO))
    import os

    proc = subprocess.Popen([sys.executable, "-m", "pipelines.cli.main", "batch", *inputs,
                             "--out", "out", "--model", "auto", "--workers", "2"],
                            cwd=tmp_path, env={**os.environ, **env},
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        workers: list[int] = []
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not workers:
            time.sleep(0.1)
            workers = [k for k in _pids_of_children(proc.pid)
                       if b"multiprocessing" in Path(f"/proc/{k}/cmdline").read_bytes()]
        assert workers, "the pool never started"
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline and any(_alive(w) for w in workers):
            time.sleep(0.1)
        assert not [w for w in workers if _alive(w)], "workers outlived the batch"
    finally:
        if proc.poll() is None:
            proc.kill()
    _assert_only_owned(before, snapshot(tmp_path), ["slip.blf"])
    rerun = run_cli(["batch", *inputs, "--out", "out", "--model", "linear", "--workers", "0",
                     "--job", "internal"], tmp_path)
    assert rerun.rc == 0 and "Traceback" not in rerun.stderr, rerun.stderr
    assert_bounded(rerun)
    _assert_only_owned(before, snapshot(tmp_path), ["slip.blf"])
    df = pd.read_csv(out / "summary.csv")
    assert list(df["name"]) == ["slip.blf"] and (df["status"] == "ok").all()
    assert not list(out.glob(".*.tmp"))  # the killed run's staging folders are swept
    assert (tmp_path / "in" / "notes.txt").is_file()


def test_a_full_disk_and_a_killed_worker_fail_alone(tmp_path: Path) -> None:
    """A recording's final rename meets a full disk, then the worker of the next one dies as
    the OOM killer ends it (kill -9): each fails alone, named, marked for the next run to
    retry (the finished analysis kept in _batch/pending); nothing else is touched. That the
    rerun then completes is tests/batch/test_batch_workers.py's (in-process, the same
    faults). The kill comes second: the pool that breaks is then the last one started."""
    inputs = _batch_inputs(tmp_path, ("overrun.blf", "slip.blf"))
    (tmp_path / "out").mkdir()
    before = snapshot(tmp_path)
    run = run_cli(["batch", *inputs, "--out", "out", "--model", "linear", "--workers", "1",
                   "--job", "internal"], tmp_path,
                  env={"PTOID_FAULT_DISK_FULL": "overrun.blf",
                       "PTOID_FAULT_KILL_WORKER": "slip.blf"})
    assert run.rc == 1 and "Traceback" not in run.stderr, run.stderr
    assert_bounded(run)
    _assert_only_owned(before, snapshot(tmp_path), ["overrun.blf", "slip.blf"])
    out = tmp_path / "out"
    df = pd.read_csv(out / "summary.csv").set_index("name")
    assert "the worker process died while analysing this recording" in \
        df.loc["slip.blf", "error"]
    assert "No space left on device" in df.loc["overrun.blf", "error"]
    assert (out / "_batch" / "pending" / "overrun.blf" / "manifest.json").is_file()
    assert not (out / "overrun.blf").exists() and not (out / "slip.blf").exists()
    disk = json.loads((out / "_batch" / "errors" / "overrun.blf.json").read_text())
    assert disk["transient"] is True  # the next run retries it without --retry-failed
