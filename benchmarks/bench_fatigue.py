"""Benchmark: our rainflow vs the `rainflow` and `fatpack` packages on random-walk torque.

Run ``python benchmarks/bench_fatigue.py``. Prints ms per million samples (best of repeats)
for 1e6 and 1e7 samples of seeded random-walk torque. `rainflow` (pure Python) is timed on
1e6 samples only and its per-million figure is used for the 1e7 ratio. fatpack is timed
with its defaults (``find_rainflow_ranges``, k=64 classes — it quantises, we do not).
The streaming counter is fed chunks of 65 536 samples.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from ident import fatigue as F

TARGET_MS_PER_M = 20.0
CHUNK = 65_536


def best_ms(fn: Callable[[], object], repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best * 1e3


def stream(x: np.ndarray) -> F.Cycles:
    c = F.RainflowCounter()
    for k in range(0, x.size, CHUNK):
        c.process(x[k:k + CHUNK])
    return c.result()


def main() -> int:
    import fatpack
    import rainflow as rf

    rng = np.random.default_rng(12345)
    F.rainflow(np.cumsum(rng.standard_normal(1000)))  # numba warm-up (compile / load cache)
    rows = []
    rf_per_m = None
    for n in (1_000_000, 10_000_000):
        x = 1000.0 * np.cumsum(rng.standard_normal(n))  # N·m
        m = n / 1e6
        reps = 5 if n == 1_000_000 else 2
        ours = best_ms(lambda x=x: F.rainflow(x), reps) / m
        strm = best_ms(lambda x=x: stream(x), reps) / m
        fp = best_ms(lambda x=x: fatpack.find_rainflow_ranges(x), reps) / m
        if rf_per_m is None:
            rf_per_m = best_ms(lambda x=x: list(rf.extract_cycles(x)), 1) / m
        rows.append((n, ours, strm, fp, rf_per_m))
    print(f"{'samples':>10} {'ours':>8} {'stream':>8} {'fatpack':>8} {'rainflow':>9}"
          f" {'x fatpack':>9} {'x rainflow':>10} {'stream/batch':>12}   (ms per 1e6 samples)")
    ok = True
    for n, ours, strm, fp, rfm in rows:
        print(f"{n:>10.0e} {ours:8.2f} {strm:8.2f} {fp:8.2f} {rfm:9.1f} {fp / ours:9.1f}"
              f" {rfm / ours:10.0f} {strm / ours:12.2f}")
        ok &= ours <= TARGET_MS_PER_M and fp / ours >= 10 and strm / ours <= 2
    print("rainflow timed on 1e6 samples only; its per-million figure is reused for 1e7.")
    print(f"targets: <= {TARGET_MS_PER_M} ms/1e6, >= 10x fatpack, stream <= 2x batch: "
          f"{'met' if ok else 'NOT all met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
