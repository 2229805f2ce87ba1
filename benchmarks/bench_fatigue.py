"""Benchmark: our rainflow vs the `rainflow` and `fatpack` packages on random-walk torque.

Run ``python benchmarks/bench_fatigue.py``. Prints ms per million samples (best of repeats)
for 1e6 and 1e7 samples of seeded random-walk torque, in three like-for-like comparisons:

(a) exact vs exact. Ours counts exact sample values (the default). fatpack always quantises,
    so it gets two stand-ins: ``find_rainflow_ranges(y, k=2**16)`` (65 537 classes: within
    (max - min)/65 536 of exact) and fatpack's own cycle finder on *our* exact reversals
    (``find_rainflow_cycles`` + its residue pass; it accepts any reversal sequence; the time
    of our turning-point detection is included).
(b) quantised vs quantised: ours with ``levels=64`` (fatpack's classes, bit-identical
    reversals) vs fatpack's default ``find_rainflow_ranges(y)`` (k=64); ours both with our
    default policy (ASTM, half-cycle residue) and with fatpack's (four-point, repeated).
(c) the `rainflow` package (pure Python, exact; timed on 1e6 samples only, its per-million
    figure reused for 1e7) and the streaming counter (chunks of 65 536) vs batch, exact and
    with ``resolution`` = the levels=64 class width.

The machine may be shared: every figure is the best of several repeats.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from ident import fatigue as F

TARGET_MS_PER_M = 20.0
CHUNK = 65_536
K_FATPACK = 64
K_FINE = 2**16


def best_ms(fn: Callable[[], object], repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best * 1e3


def stream(x: np.ndarray, resolution: float | None = None, origin: float = 0.0) -> F.Cycles:
    c = F.RainflowCounter(resolution=resolution, origin=origin)
    for k in range(0, x.size, CHUNK):
        c.process(x[k:k + CHUNK])
    return c.result()


def fatpack_on_reversals(x: np.ndarray) -> np.ndarray:
    """fatpack's cycle finder and residue pass on our exact reversals."""
    import fatpack

    rev = F.turning_points(x).value
    cyc, res = fatpack.find_rainflow_cycles(rev)
    cyc2, _ = fatpack.find_rainflow_cycles(fatpack.concatenate_reversals(res, res))
    return np.abs(np.diff(np.concatenate((cyc, cyc2)), axis=1)).ravel()


def main() -> int:
    import fatpack
    import rainflow as rf

    rng = np.random.default_rng(12345)
    w = np.cumsum(rng.standard_normal(1000))
    for kw in ({}, {"levels": 8}, {"levels": 8, "method": "fourpoint", "residue": "repeated"}):
        F.rainflow(w, **kw)  # type: ignore[arg-type]  # numba warm-up (compile / load cache)
    stream(w, 1.0)
    rf_per_m = np.nan
    rows = []
    for n in (1_000_000, 10_000_000):
        x = 1000.0 * np.cumsum(rng.standard_normal(n))  # N·m
        m = n / 1e6
        reps = 9 if n == 1_000_000 else 3
        slow = 3 if n == 1_000_000 else 1  # the pure-Python fatpack cycle finder on exact data
        res64 = (x.max() - x.min()) / K_FATPACK
        r: dict[str, float] = {"n": n}
        r["exact"] = best_ms(lambda x=x: F.rainflow(x), reps) / m
        r["fp_fine"] = best_ms(lambda x=x: fatpack.find_rainflow_ranges(x, k=K_FINE), slow) / m
        r["fp_rev"] = best_ms(lambda x=x: fatpack_on_reversals(x), slow) / m
        r["q"] = best_ms(lambda x=x: F.rainflow(x, levels=K_FATPACK), reps) / m
        r["q4"] = best_ms(lambda x=x: F.rainflow(x, levels=K_FATPACK, method="fourpoint",
                                                 residue="repeated"), reps) / m
        r["fp"] = best_ms(lambda x=x: fatpack.find_rainflow_ranges(x), reps) / m
        r["stream"] = best_ms(lambda x=x: stream(x), reps) / m
        r["qstream"] = best_ms(lambda x=x, s=res64: stream(x, s, float(x.min())), reps) / m
        if n == 1_000_000:
            rf_per_m = best_ms(lambda x=x: list(rf.extract_cycles(x)), 1) / m
        r["rf"] = rf_per_m
        r["cyc_exact"] = F.rainflow(x).total_count / m
        r["cyc_fine"] = fatpack.find_rainflow_ranges(x, k=K_FINE).size / m
        r["cyc_q"] = F.rainflow(x, levels=K_FATPACK, method="fourpoint",
                                residue="repeated").total_count / m
        r["cyc_fp"] = fatpack.find_rainflow_ranges(x).size / m
        rows.append(r)

    print("ms per 1e6 samples (best of repeats); ratios = other / ours")
    print("\n(a) exact vs exact")
    print(f"{'samples':>8} {'ours':>7} {'fp k=2^16':>10} {'fp on our rev':>14} {'x k=2^16':>9}"
          f" {'x on rev':>9} {'cycles/1e6 ours':>16} {'fp k=2^16':>10}")
    for r in rows:
        print(f"{r['n']:>8.0e} {r['exact']:7.2f} {r['fp_fine']:10.1f} {r['fp_rev']:14.1f}"
              f" {r['fp_fine'] / r['exact']:9.1f} {r['fp_rev'] / r['exact']:9.1f}"
              f" {r['cyc_exact']:16.0f} {r['cyc_fine']:10.0f}")
    print("\n(b) quantised vs quantised, 64 classes (fatpack k=64)")
    print(f"{'samples':>8} {'ours':>7} {'ours 4pt+rep':>13} {'fatpack':>8} {'x fatpack':>10}"
          f" {'x (4pt+rep)':>12} {'cycles/1e6 ours':>16} {'fatpack':>8}")
    for r in rows:
        print(f"{r['n']:>8.0e} {r['q']:7.2f} {r['q4']:13.2f} {r['fp']:8.2f}"
              f" {r['fp'] / r['q']:10.1f} {r['fp'] / r['q4']:12.1f}"
              f" {r['cyc_q']:16.0f} {r['cyc_fp']:8.0f}")
    print("\n(c) rainflow package (exact) and streaming (chunks of 65 536)")
    print(f"{'samples':>8} {'rainflow':>9} {'x rainflow':>11} {'stream':>7} {'stream/batch':>13}"
          f" {'q stream':>9} {'q stream/batch':>15}")
    for r in rows:
        print(f"{r['n']:>8.0e} {r['rf']:9.1f} {r['rf'] / r['exact']:11.0f} {r['stream']:7.2f}"
              f" {r['stream'] / r['exact']:13.2f} {r['qstream']:9.2f}"
              f" {r['qstream'] / r['q']:15.2f}")
    print("rainflow timed on 1e6 samples only; its per-million figure is reused for 1e7.")
    ok = all(r["exact"] <= TARGET_MS_PER_M and r["stream"] / r["exact"] <= 2
             and r["fp"] / r["q"] >= 10 for r in rows)
    print(f"targets: <= {TARGET_MS_PER_M} ms/1e6 exact, stream <= 2x batch, "
          f">= 10x fatpack (quantised vs quantised): {'met' if ok else 'NOT all met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
