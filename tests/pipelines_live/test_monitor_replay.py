"""``ptoid monitor --replay RECORDING``: replay and monitor in one process on a virtual bus;
``udp_multicast`` between processes; dead-bus messages that name the interface's limits."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from ident import fatigue as F
from pipelines.cli.main import main
from pipelines.live.loopback import monitor_replay
from pipelines.live.monitor import (
    UDP_GROUP,
    UDP_GROUP_IPV4,
    Monitor,
    MonitorResult,
    dead_bus_hint,
    monitor_bus,
    monitor_recording,
    open_bus,
)
from pipelines.recordings.ingest import ingest
from pipelines.recordings.io.can.registry import read_frames
from sim.errors import PtoidError

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "data" / "synthetic"
CYCLE_FIELDS = ("from_value", "to_value", "count", "start_index", "end_index", "kind",
                "segment")
VIRTUAL_LIMIT = ("python-can's virtual bus is per process: a sender in another process is "
                 "never seen; use --replay FILE or --interface udp_multicast")


def _batch_cycles(name: str) -> F.Cycles:
    """The count `ptoid fatigue REC` makes: the ingested torque column with its own noise
    gate (the monitor measures the same gate; these records are shorter than its window)."""
    table = ingest(DATA / name, DATA / f"{name}.signals.toml").table
    tq = table["torque"].to_numpy(float)
    return F.rainflow(tq, table["time"].to_numpy(float), nan_policy="split",
                      hysteresis=F.noise_gate(tq).hysteresis)


def _same(a: F.Cycles | None, b: F.Cycles) -> None:
    assert a is not None and len(a) == len(b)
    for f in CYCLE_FIELDS:  # exact: the same samples through the same counter
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


def test_cli_replay_with_sidecar_equals_direct_count(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]
                                                     ) -> None:
    name = "backlash.blf"
    out = tmp_path / "live"
    # no --signals: the recording's sidecar backlash.blf.signals.toml is the map
    assert main(["monitor", "--replay", str(DATA / name), "--rate", "max",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    frames = len(read_frames(DATA / name)[0])
    assert f"backlash.blf replayed on a virtual bus ({frames:,} frames sent as fast as " \
        "possible" in text
    res = json.loads((out / "result.json").read_text())
    ref = _batch_cycles(name)
    assert res["status"] == "end of replay"
    assert res["frames"] == frames
    assert res["total_count"] == float(np.sum(ref.count))
    assert res["n_cycle_records"] == len(ref)
    assert res["max_range_Nm"] == float(ref.range.max())
    assert res["alarms"]["overrun"] > 0  # backlash opens: overrun-like unloaded stretches
    assert len((out / "estimates.jsonl").read_text().splitlines()) == 3  # every 1 s of 3 s


def test_cli_replay_paced_with_signals(capsys: pytest.CaptureFixture[str]) -> None:
    name = "overrun.log"
    assert main(["monitor", "--replay", str(DATA / name), "--signals",
                 str(DATA / f"{name}.signals.toml"), "--rate", "8"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "at 8× recorded speed" in lines[0]
    res = json.loads(lines[-1])  # no --out: the result as JSON on the last line
    assert res["total_count"] == float(np.sum(_batch_cycles(name).count))
    assert res["status"] == "end of replay"


@pytest.mark.parametrize("name", ["slip.blf", "freeplay-overrun.log"])
def test_monitor_replay_equals_monitor_from(name: str) -> None:
    smap = DATA / f"{name}.signals.toml"
    live, rep = monitor_replay(DATA / name, Monitor(smap), rate=None)
    offline = monitor_recording(DATA / name, Monitor(smap))
    _same(live.cycles, offline.cycles)  # type: ignore[arg-type]
    _same(live.cycles, _batch_cycles(name))
    assert live.alarms == offline.alarms
    assert live.frames == offline.frames == rep.frames
    assert live.status == "end of replay" and rep.loops == 1


def test_monitor_replay_raises_the_replays_error(tmp_path: Path) -> None:
    bad = tmp_path / "cut.log"
    text = (DATA / "overrun.log").read_text().splitlines()
    bad.write_text("\n".join(text[:200]) + "\n(1780300800.5) can0 10")  # partial last line
    with pytest.raises(Exception) as info:  # noqa: PT011 - whatever the reader raises
        monitor_replay(bad, Monitor(DATA / "overrun.log.signals.toml"), rate=None)
    assert "cut.log" in str(info.value) or "line" in str(info.value)


def test_virtual_dead_bus_names_the_per_process_limit(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["monitor", "--interface", "virtual", "--channel", "ptoid-alone",
                 "--signals", str(DATA / "slip.blf.signals.toml"), "--dead-after", "0.2",
                 "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ptoid monitor: error: virtual:ptoid-alone: dead bus: no CAN frames "
                          "for 0.2 s (no frame has arrived at all); " + VIRTUAL_LIMIT)
    assert "`ptoid replay`) is running" not in err  # the old, misleading advice


def test_dead_bus_hints_per_interface() -> None:
    assert dead_bus_hint("virtual", "x") == VIRTUAL_LIMIT
    sc = dead_bus_hint("socketcan", "can0")
    assert "ip link show can0" in sc and "--interface socketcan --channel can0" in sc
    udp = dead_bus_hint("udp_multicast", UDP_GROUP)
    assert "hop limit 1" in udp and "--interface udp_multicast`" in udp
    assert f"--channel {UDP_GROUP_IPV4} on both sides" in udp
    assert f"--interface udp_multicast --channel {UDP_GROUP_IPV4}`" in \
        dead_bus_hint("udp_multicast", UDP_GROUP_IPV4)
    assert "`ptoid replay`) is running" in dead_bus_hint(None, "x")


def test_bad_combinations(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rec = str(DATA / "slip.blf")
    assert main(["monitor", "--replay", rec, "--from", rec]) == 2
    assert "give one of --interface, --replay FILE, --from FILE or --follow FILE; found " \
        "--from and --replay" in capsys.readouterr().err
    assert main(["monitor", "--from", rec, "--rate", "2"]) == 2
    assert "--rate and --loop go with --replay RECORDING" in capsys.readouterr().err
    lone = tmp_path / "lone.blf"
    lone.write_bytes((DATA / "slip.blf").read_bytes())
    assert main(["monitor", "--replay", str(lone)]) == 2
    err = capsys.readouterr().err
    assert f"--signals: no channel map given and none beside {lone}" in err
    assert "Traceback" not in err
    assert main(["monitor", "--replay", str(tmp_path / "nope.blf")]) == 2
    assert "nope.blf: no such file" in capsys.readouterr().err
    assert main(["monitor", "--interface", "virtual", "--signals",
                 str(DATA / "slip.blf.signals.toml")]) == 2
    assert "--channel: interface virtual needs a channel" in capsys.readouterr().err


def test_replay_cli_virtual_says_who_can_hear_it(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["replay", str(DATA / "slip.blf"), "--interface", "virtual", "--channel",
                 "ptoid-nobody", "--rate", "max"]) == 0
    out = capsys.readouterr().out
    assert "python-can's virtual bus is per process" in out
    assert "ptoid monitor --replay RECORDING" in out


def test_udp_multicast_between_processes(tmp_path: Path) -> None:
    """A `ptoid replay --interface udp_multicast` process, a monitor here: every frame
    arrives (receivers stamp on arrival, so the counts are not compared). At a quarter of
    the recorded speed (about 570 frames/s): UDP loses frames when the receiver falls
    behind, which python-can (one system call per frame) does from about 4 k frames/s on an
    idle machine, and at the recorded 2.3 k frames/s on a busy one (CI's two cores)."""
    lines = (DATA / "overrun.log").read_text().splitlines()
    rec = tmp_path / "first-second.log"  # the first 1 s of the candump log: a shorter test
    t0 = float(lines[0].split(")")[0].strip("("))
    rec.write_text("\n".join(x for x in lines if float(x.split(")")[0].strip("(")) < t0 + 1)
                   + "\n")
    try:
        rx = open_bus("udp_multicast", UDP_GROUP_IPV4)
    except PtoidError as exc:
        pytest.skip(f"udp_multicast not usable here: {exc}")
    try:
        mon = Monitor(DATA / "overrun.log.signals.toml")
        stop = threading.Event()
        got: dict[str, MonitorResult] = {}
        th = threading.Thread(target=lambda: got.setdefault("r", monitor_bus(
            rx, mon, channel=UDP_GROUP_IPV4, stop=stop, dead_after=60.0)))
        th.start()
        try:
            env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
            proc = subprocess.run(
                [sys.executable, "-m", "pipelines.cli.main", "replay", str(rec),
                 "--interface", "udp_multicast", "--channel", UDP_GROUP_IPV4, "--rate", "0.25"],
                capture_output=True, text=True, cwd=ROOT, env=env, timeout=60)
        finally:
            stop.set()
            th.join(30)
        assert proc.returncode == 0, proc.stderr
        frames = len(read_frames(rec)[0])
        assert 2000 < frames < 2500 and f"{frames:,} frames" in proc.stdout
        assert got["r"].frames == frames
        assert got["r"].samples > 0
    finally:
        rx.shutdown()
