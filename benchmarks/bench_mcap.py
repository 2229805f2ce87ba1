"""Benchmark: ``read_mcap`` vs a naive ``iter_decoded_messages`` + Python loop.

Run ``python benchmarks/bench_mcap.py [--samples N] [--scalar-samples M]``. The recording holds
the samples of a 1,000,000-frame CAN log: torque, drive-side and machine-side speed at 1 kHz
each (1,000,000 samples in all, ~333 s), written four ways:

* JSON blocks — three topics, 100 samples per message with ``rate_hz`` (the block convention);
* JSON blocks with ``t_ns`` offsets (one int per sample as well);
* protobuf blocks (``ptoid.SampleBlock``, ``t_ns`` offsets);
* JSON scalars — one sample per message (``--scalar-samples``, default 300,000, to keep the run
  short; the rate per sample is what is compared).

Each file is read by :func:`pipelines.recordings.io.mcap.read_mcap` and by the baseline a user would
write first: ``mcap.reader.make_reader(..., decoder_factories=[...])``,
``iter_decoded_messages(topics)`` and a Python loop appending every sample's time and value to
lists. Both are checked to give the same samples. Times: best of repeats, wall clock, file
in the page cache. Target: at least 1 million samples/s for the block files.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from collections.abc import Callable
from functools import partial
from typing import Any, Literal

import numpy as np

from pipelines.recordings.io.mcap import JsonDecoderFactory, read_mcap
from pipelines.recordings.io.mcap_write import (
    blocks,
    protobuf_types,
    scalars,
    write_mcap_json,
    write_mcap_protobuf,
)

TARGET = 1e6  # samples/s
T0 = 1_700_000_000_000_000_000
CHANNELS = ("torque", "speed_in", "speed_out")


def best_s(fn: Callable[[], Any], repeats: int) -> tuple[float, Any]:
    best, out = np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def baseline(path: str, sources: list[str]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The naive reader: decoded messages and a Python loop over every sample."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory as ProtobufFactory

    by_topic: dict[str, list[tuple[str, str]]] = {}
    for s in sources:
        topic, fld = s.split(".", 1)
        by_topic.setdefault(topic, []).append((s, fld))
    acc: dict[str, tuple[list[int], list[float]]] = {s: ([], []) for s in sources}
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True,
                             decoder_factories=[JsonDecoderFactory(), ProtobufFactory()])
        for _schema, channel, message, msg in reader.iter_decoded_messages(
                topics=list(by_topic), log_time_order=False):
            for src, fld in by_topic[channel.topic]:
                times, values = acc[src]
                get = msg.get if isinstance(msg, dict) else lambda k, m=msg: getattr(m, k)
                v: Any = get(fld)
                if isinstance(v, (int, float)):
                    times.append(message.log_time)
                    values.append(float(v))
                    continue
                t_ns: Any = get("t_ns") or None
                rate: Any = get("rate_hz") or None
                for k, x in enumerate(v):
                    off = t_ns[k] if t_ns is not None else round(k * 1e9 / rate)
                    times.append(message.log_time + int(off))
                    values.append(float(x))
    return {s: (np.array(t, dtype=np.int64), np.array(v)) for s, (t, v) in acc.items()}


def _data(n_total: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    rng = np.random.default_rng(2024)
    n = -(-n_total // len(CHANNELS))
    t = T0 + np.arange(n, dtype=np.int64) * 1_000_000
    return t, {"torque": 400 + 40 * rng.standard_normal(n),
               "speed_in": 57 + rng.standard_normal(n),
               "speed_out": 57 + rng.standard_normal(n)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=1_000_000,
                    help="samples in the block files (all channels)")
    ap.add_argument("--scalar-samples", type=int, default=300_000,
                    help="samples in the one-sample-per-message file")
    ap.add_argument("--block", type=int, default=100, help="samples per block message")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)

    cases: list[tuple[str, str, list[str], int, int]] = []
    with tempfile.TemporaryDirectory() as tmp:
        t, cols = _data(args.samples)
        P = protobuf_types()
        timings: list[tuple[str, Literal["rate", "t_ns"]]] = [
            ("JSON blocks (rate_hz)", "rate"), ("JSON blocks (t_ns)", "t_ns")]
        for name, timing in timings:
            p = os.path.join(tmp, f"blocks_{timing}.mcap")
            write_mcap_json(p, {f"/rig/{c}": blocks(t, {"samples": v}, args.block, timing=timing,
                                                    rate_hz=1000.0) for c, v in cols.items()})
            cases.append((name, p, [f"/rig/{c}.samples" for c in CHANNELS],
                          len(CHANNELS) * -(-t.size // args.block), len(CHANNELS) * t.size))
        p = os.path.join(tmp, "blocks_pb.mcap")
        write_mcap_protobuf(p, {f"/rig/{c}": (P["SampleBlock"], [
            (m[0], P["SampleBlock"](t0_ns=m[-1]["t0_ns"], t_ns=m[-1]["t_ns"],
                                    samples=m[-1]["samples"]))
            for m in blocks(t, {"samples": v}, args.block, timing="t_ns")])
            for c, v in cols.items()})
        cases.append(("protobuf blocks (t_ns)", p, [f"/rig/{c}.samples" for c in CHANNELS],
                      len(CHANNELS) * -(-t.size // args.block), len(CHANNELS) * t.size))
        ts, scols = _data(args.scalar_samples)
        p = os.path.join(tmp, "scalars.mcap")
        write_mcap_json(p, {f"/rig/{c}": scalars(ts, {"value": v}) for c, v in scols.items()})
        cases.append(("JSON scalars", p, [f"/rig/{c}.value" for c in CHANNELS],
                      len(CHANNELS) * ts.size, len(CHANNELS) * ts.size))

        print(f"{'file':<24} {'MB':>6} {'messages':>9} {'samples':>9} {'read_mcap':>10}"
              f" {'M samp/s':>9} {'baseline':>9} {'M samp/s':>9} {'speed-up':>8}")
        ok = True
        for name, p, srcs, n_msg, n_samp in cases:
            reps = args.repeats if "blocks" in name else 1
            ours_s, (sig, _rep) = best_s(partial(read_mcap, p, srcs), reps)
            base_s, ref = best_s(partial(baseline, p, srcs), 1)
            for s in srcs:
                if not (np.array_equal(sig[s].time, ref[s][0])
                        and np.array_equal(sig[s].value, ref[s][1])):
                    raise SystemExit(f"{name}: read_mcap and the baseline differ on {s}")
            got = sum(len(sig[s]) for s in srcs)
            assert got == n_samp, (got, n_samp)
            rate, brate = n_samp / ours_s, n_samp / base_s
            if "blocks" in name:
                ok &= rate >= TARGET
            print(f"{name:<24} {os.path.getsize(p) / 1e6:6.1f} {n_msg:9d} {n_samp:9d}"
                  f" {ours_s:9.3f}s {rate / 1e6:9.2f} {base_s:8.3f}s {brate / 1e6:9.2f}"
                  f" {base_s / ours_s:7.1f}x")
    print(f"target: >= {TARGET / 1e6:.0f} M samples/s for the block files: "
          f"{'met' if ok else 'NOT met'}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
