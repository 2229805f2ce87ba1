"""Replay → monitor in one process (python-can ``virtual``, SocketCAN ``vcan`` when the kernel
allows it); ``--from`` and live counts equal the batch ``ptoid fatigue`` counts."""

from __future__ import annotations

import json
import shutil
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest

from ident import fatigue as F
from pipelines.cli.main import main
from pipelines.live.monitor import (
    Monitor,
    MonitorResult,
    MonitorSettings,
    messages_to_frames,
    monitor_bus,
    monitor_recording,
    open_bus,
)
from pipelines.live.replay import iter_messages, replay
from pipelines.recordings.ingest import ingest
from pipelines.recordings.io.can.registry import read_frames
from pipelines.recordings.resample import resample
from pipelines.recordings.stream_resample import StreamResampler

DATA = Path(__file__).resolve().parents[2] / "data" / "synthetic"
RECORDINGS = ["backlash.blf", "slip.blf", "overrun.log", "slip.asc", "hooke.blf",
              "freeplay-overrun.log"]
CYCLE_FIELDS = ("from_value", "to_value", "count", "start_index", "end_index", "start_time",
                "end_time", "kind", "segment")


def _signals(name: str) -> Path:
    return DATA / f"{name}.signals.toml"


def _batch_cycles(name: str) -> F.Cycles:
    """What `ptoid fatigue REC --signals MAP` counts: the ingested torque column with its own
    noise gate (the monitor measures the same gate)."""
    table = ingest(DATA / name, _signals(name)).table
    tq = table["torque"].to_numpy(float)
    return F.rainflow(tq, table["time"].to_numpy(float), nan_policy="split",
                      hysteresis=F.noise_gate(tq).hysteresis)


def _assert_same_cycles(a: F.Cycles | None, b: F.Cycles) -> None:
    assert a is not None
    assert len(a) == len(b)
    for f in CYCLE_FIELDS:
        # exact: the same samples in the same order through the same counter
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


def _live(name: str, interface: str, channel: str, rate: float | None = None,
          settings: MonitorSettings | None = None) -> MonitorResult:
    """Replay ``name`` onto a bus in a thread while a monitor consumes it from another."""
    tx = open_bus(interface, channel)
    rx = open_bus(interface, channel)
    try:
        mon = Monitor(_signals(name), settings)
        stop = threading.Event()
        out: dict[str, MonitorResult] = {}
        th = threading.Thread(target=lambda: out.setdefault(
            "r", monitor_bus(rx, mon, channel=channel, stop=stop, dead_after=10.0)))
        th.start()
        try:
            rep = replay(DATA / name, tx, rate=rate)
        finally:
            stop.set()
            th.join(30)
        assert rep.frames == len(read_frames(DATA / name)[0])
        return out["r"]
    finally:
        tx.shutdown()
        rx.shutdown()


@pytest.mark.parametrize("name", RECORDINGS)
def test_from_recording_equals_batch_counts(name: str) -> None:
    res = monitor_recording(DATA / name, Monitor(_signals(name)))
    _assert_same_cycles(res.cycles, _batch_cycles(name))
    assert res.warnings == []
    assert res.status == "end of recording"


@pytest.mark.parametrize("chunk", [1, 7, 256, 100_000])
def test_from_recording_chunk_invariant(chunk: int) -> None:
    name = "overrun.log"
    a = monitor_recording(DATA / name, Monitor(_signals(name)), chunk_frames=chunk)
    _assert_same_cycles(a.cycles, _batch_cycles(name))
    assert a.alarms == monitor_recording(DATA / name, Monitor(_signals(name))).alarms


@pytest.mark.parametrize("name", ["slip.blf", "backlash.asc"])
def test_virtual_replay_monitor_equals_from_and_batch(name: str) -> None:
    live = _live(name, "virtual", f"ptoid-test-{name}")
    offline = monitor_recording(DATA / name, Monitor(_signals(name)))
    _assert_same_cycles(live.cycles, _batch_cycles(name))
    _assert_same_cycles(live.cycles, offline.cycles)  # type: ignore[arg-type]
    assert live.alarms == offline.alarms
    assert live.frames == offline.frames
    assert live.status == "stopped"


def test_virtual_replay_paced_keeps_counts() -> None:
    # rate 6: a 3 s record in about 0.5 s; timestamps are the recorded ones
    live = _live("overrun.log", "virtual", "ptoid-test-paced", rate=6.0)
    _assert_same_cycles(live.cycles, _batch_cycles("overrun.log"))


def test_messages_round_trip_exact_ns() -> None:
    frames, _ = read_frames(DATA / "slip.blf")
    msgs = list(iter_messages(DATA / "slip.blf", chunk_frames=1000))
    back = messages_to_frames(msgs)
    np.testing.assert_array_equal(back.timestamp, frames.timestamp - frames.timestamp[0])
    np.testing.assert_array_equal(back.arbitration_id, frames.arbitration_id)
    np.testing.assert_array_equal(back.data[:, :8], frames.data[:, :8])
    np.testing.assert_array_equal(back.dlc, frames.dlc)


def test_stream_resampler_equals_batch_resample() -> None:
    rng = np.random.default_rng(7)
    t = np.cumsum(rng.integers(700_000, 1_400_000, 3000)).astype(np.int64)
    t = np.delete(t, [100, 101, 102, 2000])  # gaps longer than max_gap
    v = rng.normal(size=t.size)
    rate, gap = 1000.0, 3e6
    t0 = int(t[0]) - 5_000_000
    n = int(np.floor((t[-1] + 7_000_000 - t0) * rate / 1e9)) + 1
    grid = t0 + np.round(np.arange(n) * (1e9 / rate)).astype(np.int64)
    want, _ = resample(t, v, grid, max_gap=gap)
    rs = StreamResampler(t0, rate, gap)
    got: list[np.ndarray] = []
    cuts = np.sort(rng.choice(t.size, 40, replace=False))
    for a, b in zip(np.r_[0, cuts], np.r_[cuts, t.size], strict=True):
        s, vals = rs.push(t[a:b], v[a:b], now=int(t[b - 1]) if b > a else None)
        assert s == sum(x.size for x in got)
        got.append(vals)
    got.append(rs.finish(n)[1])
    np.testing.assert_array_equal(np.concatenate(got), want)  # bit for bit, NaN in place


def _vcan() -> str:
    """A usable vcan interface name, or skip with the reason."""
    ip = shutil.which("ip")
    if ip is None:
        pytest.skip("no `ip` command: cannot check or create a vcan interface")
    for name in ("vcan0", "vcan1"):
        if subprocess.run([ip, "link", "show", name], capture_output=True).returncode == 0:
            break
    else:
        name = "vcan0"
        add = subprocess.run([ip, "link", "add", "dev", name, "type", "vcan"],
                             capture_output=True, text=True)
        if add.returncode != 0:
            pytest.skip(f"no vcan interface and cannot create one ({add.stderr.strip()}): "
                        "the kernel lacks the vcan module or we lack CAP_NET_ADMIN")
        subprocess.run([ip, "link", "set", "up", name], capture_output=True)
    try:
        open_bus("socketcan", name).shutdown()
    except Exception as exc:  # noqa: BLE001 - any failure means: not usable here
        pytest.skip(f"{name} exists but SocketCAN cannot open it here: {exc}")
    return name


def test_vcan_replay_monitor() -> None:
    name = _vcan()
    # SocketCAN stamps frames on arrival: replay at the recorded speed, so the grid is the
    # recording's up to the scheduling jitter; every frame must arrive and be decoded
    live = _live("linear.blf", "socketcan", name, rate=1.0)
    offline = monitor_recording(DATA / "linear.blf", Monitor(_signals("linear.blf")))
    assert live.frames == offline.frames
    assert live.cycles is not None and offline.cycles is not None
    # arrival-time jitter moves interpolated samples: counts agree within 10 %
    assert abs(live.total_count - offline.total_count) <= 0.1 * offline.total_count


def test_cli_from_writes_result_equal_to_fatigue(tmp_path: Path) -> None:
    name = "slip.blf"
    out = tmp_path / "mon"
    assert main(["monitor", "--signals", str(_signals(name)), "--from", str(DATA / name),
                 "--out", str(out), "--limit-torque", "700", "--every", "0.5"]) == 0
    res = json.loads((out / "result.json").read_text())
    lines = (out / "estimates.jsonl").read_text().splitlines()
    assert len(lines) == 6  # every 0.5 s of a 3 s record
    assert json.loads(lines[-1])["status"] == "running"
    # the monitor measures the same noise gate as ptoid fatigue (a 3 s record is shorter
    # than its gate window, so it is measured on the whole record)
    assert main(["fatigue", str(DATA / name), "--signals", str(_signals(name)), "--nan",
                 "split", "--json", str(tmp_path / "f.json")]) == 0
    batch = json.loads((tmp_path / "f.json").read_text())
    assert res["hysteresis_Nm"] == batch["hysteresis_Nm"] > 0
    assert res["total_count"] == batch["total_count"]
    assert res["n_cycle_records"] == batch["n_cycle_records"]
    assert res["alarms"]["torque_limit"] > 0
    assert res["alarms"]["slip"] > 0


def test_alarms_on_the_synthetic_cases() -> None:
    # overrun ratchet: overrun events, no slip; slip clutch: slip events, no overrun;
    # linear shaft: neither
    r = {n: monitor_recording(DATA / n, Monitor(_signals(n))).alarms
         for n in ("overrun.blf", "slip.blf", "linear.blf")}
    assert r["overrun.blf"]["overrun"] > 0 and r["overrun.blf"]["slip"] == 0
    assert r["slip.blf"]["slip"] > 0 and r["slip.blf"]["overrun"] == 0
    assert r["linear.blf"] == {"torque_limit": 0, "overrun": 0, "slip": 0}


def test_gate_is_measured_on_the_first_window_then_fixed() -> None:
    """With a gate window shorter than the record the monitor holds the first second,
    measures the noise gate on it and counts everything with that gate; --hysteresis
    (settings.hysteresis) overrides it, 0 counting every reversal."""
    name = "slip.blf"
    res = monitor_recording(DATA / name, Monitor(_signals(name),
                                                 MonitorSettings(gate_window=1.0)))
    table = ingest(DATA / name, _signals(name)).table
    tq = table["torque"].to_numpy(float)
    gate = F.noise_gate(tq[:1000])  # the first second of the 1 kHz grid
    assert res.hysteresis_Nm == pytest.approx(gate.hysteresis, rel=1e-12)
    assert res.gate_note == gate.describe()
    ref = F.rainflow(tq, table["time"].to_numpy(float), nan_policy="split",
                     hysteresis=gate.hysteresis)
    _assert_same_cycles(res.cycles, ref)
    exact = monitor_recording(DATA / name, Monitor(_signals(name),
                                                   MonitorSettings(hysteresis=0.0)))
    assert exact.total_count > 20 * res.total_count and exact.hysteresis_Nm == 0.0


@pytest.mark.parametrize("name", ["overrun.log", "backlash.blf"])
def test_from_a_file_still_being_written(tmp_path: Path, name: str) -> None:
    """Issue 13 item 8: ``--from`` on a file that ends inside a record (a logger still
    writing it) counts what is complete, says where the file ended, and writes its result."""
    raw = (DATA / name).read_bytes()
    cut = tmp_path / name
    cut.write_bytes(raw[: int(len(raw) * 0.6) + 7])  # ends inside a line / a container
    out = tmp_path / "live"
    assert main(["monitor", "--signals", str(_signals(name)), "--from", str(cut),
                 "--out", str(out)]) == 0
    res = json.loads((out / "result.json").read_text())
    assert res["samples"] > 500 and res["frames"] > 1000
    assert any("ends inside a record at byte" in w for w in res["warnings"]), res["warnings"]
