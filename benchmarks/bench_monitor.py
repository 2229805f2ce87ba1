"""Monitor CPU share at a 2 kHz CAN frame rate (issue 6: target < 25 % of one core).

A replay thread loops a synthetic recording onto a python-can ``virtual`` bus, paced to
2000 frames/s; the monitor consumes it in another thread (batches of 20 ms, decode, grid,
rainflow, alarms, spectral estimate every second over a 10 s window). The monitor thread's
CPU time (``time.thread_time`` inside that thread) over the wall time is its share of one
core. Run: ``python benchmarks/bench_monitor.py [--seconds 10] [--fps 2000]``.
"""

from __future__ import annotations

import argparse
import threading
import time
from pathlib import Path

from pipelines.live.monitor import Monitor, MonitorResult, monitor_bus, open_bus
from pipelines.live.replay import replay
from pipelines.recordings.io.can.registry import read_frames

DATA = Path(__file__).resolve().parents[1] / "data" / "synthetic"


def run(seconds: float = 10.0, fps: float = 2000.0, name: str = "slip.blf") -> dict[str, float]:
    """Feed ``fps`` frames/s for ``seconds`` and measure the monitor thread."""
    frames, _ = read_frames(DATA / name)
    span = (frames.timestamp[-1] - frames.timestamp[0]) / 1e9
    rate = fps / (len(frames) / span)  # speed factor giving fps frames per second
    tx = open_bus("virtual", "ptoid-bench")
    rx = open_bus("virtual", "ptoid-bench")
    mon = Monitor(DATA / f"{name}.signals.toml")
    stop_replay = threading.Event()
    stop_monitor = threading.Event()
    out: dict[str, object] = {}

    def consume() -> None:
        c0 = time.thread_time()
        w0 = time.perf_counter()
        res = monitor_bus(rx, mon, stop=stop_monitor, dead_after=30.0)
        out["cpu"] = time.thread_time() - c0
        out["wall"] = time.perf_counter() - w0
        out["result"] = res

    th = threading.Thread(target=consume)
    th.start()
    feeder = threading.Thread(target=lambda: out.setdefault(
        "replay", replay(DATA / name, tx, rate=rate, loop=True, stop=stop_replay)))
    feeder.start()
    time.sleep(seconds)
    stop_replay.set()
    feeder.join()
    stop_monitor.set()
    th.join()
    tx.shutdown()
    rx.shutdown()
    res = out["result"]
    assert isinstance(res, MonitorResult)
    cpu, wall = float(out["cpu"]), float(out["wall"])  # type: ignore[arg-type]
    return {"frames": res.frames, "fps": res.frames / wall, "cpu_s": cpu, "wall_s": wall,
            "cpu_share": cpu / wall, "cycles": res.total_count}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--fps", type=float, default=2000.0)
    a = ap.parse_args()
    r = run(a.seconds, a.fps)
    print(f"monitor at {r['fps']:.0f} frames/s for {r['wall_s']:.1f} s: {r['frames']:,.0f} "
          f"frames, CPU {r['cpu_s']:.2f} s = {100 * r['cpu_share']:.1f} % of one core "
          f"(target < 25 %), {r['cycles']:g} cycles counted")


if __name__ == "__main__":
    main()
