"""Benchmark: the multiple-shooting step without dense normal equations (issue 9, item 7).

``python benchmarks/bench_shooting.py [--lengths 120,300,600] [--fit]``

For a record of L seconds at 1 kHz with two output channels (torque and machine speed), 1 s
shooting segments (the default with a contact or clutch threshold), 2 initial states per
segment and 3 global parameters, one Levenberg-Marquardt step is computed

* **ours**: :class:`ident.lm.BlockJacobian` → :class:`ident.lm.NormalEquations` → Schur
  complement over the segments' initial states (what :func:`ident.dynamic.fit_dynamic` does);
* **baseline**: the same Jacobian assembled densely (n_res × (3 + 2·S)), ``JᵀJ`` formed and
  solved with ``numpy.linalg.solve`` (what the fit did before), in the same run.

Printed: both times, their ratio, the largest relative difference of the two steps, and the
memory each Jacobian holds. The baseline is skipped (and its memory only computed) once its
dense Jacobian would exceed ``--dense-limit-gb``. ``--fit`` also times a full linear
``fit_dynamic`` of a simulated record of each length (Table 1 driveline, random load, start
50 % off) and reports its peak RSS, each in its own process.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time

import numpy as np

from ident.lm import BlockJacobian, NormalEquations

RATE = 1000.0
N_GLOB, N_NU, N_OUT = 3, 2, 2


def block_problem(length_s: float, seed: int = 1) -> tuple[BlockJacobian, np.ndarray]:
    """A random Jacobian with the layout of the dynamic fit's: channel-major rows, each
    channel cut into 1 s segments."""
    rng = np.random.default_rng(seed)
    n = int(length_s * RATE)
    n_seg = int(length_s)
    seg_of_sample = np.minimum(np.arange(n) // int(RATE), n_seg - 1)
    rows = np.tile(seg_of_sample, N_OUT)
    jac = BlockJacobian(glob=rng.normal(size=(rows.size, N_GLOB)),
                        nuis=rng.normal(size=(rows.size, N_NU)), row_segment=rows,
                        n_seg=n_seg)
    return jac, rng.normal(size=rows.size)


def step_ours(jac: BlockJacobian, r: np.ndarray, lam: float) -> np.ndarray:
    ne = NormalEquations.from_jacobian(jac, r)
    return ne.solve(lam * ne.diagonal(), np.ones(jac.shape[1], dtype=bool))


def step_dense(jac: BlockJacobian, r: np.ndarray, lam: float) -> np.ndarray:
    j = jac.dense()
    a = j.T @ j
    g = j.T @ r
    return -np.linalg.solve(a + lam * np.diag(np.diag(a)), g)


def _peak_rss_mb() -> float:
    """This process's peak RSS, MB (``VmHWM``: unlike ``ru_maxrss`` it does not carry the
    parent's peak across ``fork``/``exec``)."""
    try:
        for line in open("/proc/self/status", encoding="ascii"):
            if line.startswith("VmHWM:"):
                return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def fit_child(length_s: float) -> None:
    """One dynamic fit (run in a child process): prints JSON with time, k, c, peak RSS."""
    import pandas as pd

    from ident.dynamic import fit_dynamic
    from sim import paper
    from sim.excitation import Constant, RandomBand
    from sim.simulate import simulate

    d = paper.table1()
    f = simulate(d, [Constant(100.0, "drive"), RandomBand(100.0, 100.0, 0.5, 10.0, seed=7)],
                 length_s, rate=RATE).frame
    rng = np.random.default_rng(7)
    tab: pd.DataFrame = f[["time", "torque", "speed_in", "speed_out", "load_torque"]].copy()
    for c, s in (("torque", 2.0), ("load_torque", 2.0), ("speed_in", 0.02),
                 ("speed_out", 0.02)):
        tab[c] = tab[c] + rng.normal(0.0, s, len(tab))
    start = {"I2": 34.0736 * 1.5, "k": 4097.56 * 0.5, "c": 40.0 * 1.5}
    t0 = time.perf_counter()
    out = fit_dynamic(tab, "linear", segment_s=1.0, start=start)
    wall = time.perf_counter() - t0
    rss = _peak_rss_mb()
    print(json.dumps({"wall_s": wall, "rss_mb": rss, "k": out.params["k"].value,
                      "c": out.params["c"].value, "success": out.success}))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lengths", default="120,300,600", help="record lengths, s")
    ap.add_argument("--dense-limit-gb", type=float, default=4.0)
    ap.add_argument("--fit", action="store_true", help="also time full dynamic fits")
    ap.add_argument("--child", type=float, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        fit_child(args.child)
        return
    lengths = [float(x) for x in args.lengths.split(",")]
    print(f"{'L s':>6} {'segments':>8} {'ours s':>8} {'dense s':>8} {'ratio':>7} "
          f"{'max rel diff':>12} {'ours MB':>8} {'dense MB':>9}")
    for length in lengths:
        jac, r = block_problem(length)
        n_res, n_var = jac.shape
        ours_mb = (jac.glob.nbytes + jac.nuis.nbytes) / 2**20
        dense_mb = n_res * n_var * 8 / 2**20
        step_ours(jac, r, 1e-3)  # warm caches
        t0 = time.perf_counter()
        a = step_ours(jac, r, 1e-3)
        t_ours = time.perf_counter() - t0
        if dense_mb / 1024 <= args.dense_limit_gb:
            t0 = time.perf_counter()
            b = step_dense(jac, r, 1e-3)
            t_dense = time.perf_counter() - t0
            diff = float(np.max(np.abs(a - b)) / np.max(np.abs(b)))
            print(f"{length:6.0f} {jac.n_seg:8d} {t_ours:8.3f} {t_dense:8.3f} "
                  f"{t_dense / t_ours:6.0f}× {diff:12.2e} {ours_mb:8.1f} {dense_mb:9.0f}")
        else:
            print(f"{length:6.0f} {jac.n_seg:8d} {t_ours:8.3f} {'skipped':>8} {'—':>7} "
                  f"{'—':>12} {ours_mb:8.1f} {dense_mb:9.0f}")
    if args.fit:
        print("\nfit_dynamic, linear, 1 s segments, start 50 % off (own process each):")
        for length in lengths:
            env = dict(os.environ)
            p = subprocess.run([sys.executable, __file__, "--child", str(length)],
                               capture_output=True, text=True, env=env, check=False)
            if p.returncode:
                print(f"{length:6.0f} s: failed: {p.stderr.strip().splitlines()[-1:]}")
                continue
            d = json.loads(p.stdout.strip().splitlines()[-1])
            print(f"{length:6.0f} s: {d['wall_s']:.1f} s, peak RSS {d['rss_mb']:.0f} MB, "
                  f"k {d['k']:.2f} (truth 4097.56), c {d['c']:.3f} (truth 40), "
                  f"success {d['success']}")


if __name__ == "__main__":
    main()
