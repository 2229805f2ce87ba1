"""Benchmark: the dynamic (output-error) fit against a straightforward scipy baseline.

Run ``python benchmarks/bench_dynamic.py``. Recording: the Table 1 driveline with a
hardening spring (k1 = 20 000 N·m/rad²), 60 s at 1 kHz, constant engine torque and a
0.5-10 Hz random load (mean 100, rms 100 N·m), seeded noise of 2 N·m on the torques and
0.02 rad/s on the speeds. ``speed_in`` is prescribed and ``load_torque`` applied, so the free
parameters are I2, k, c and k1 (4), from start values 50 % off.

* **ours**: :func:`ident.dynamic.fit_dynamic` (compiled RK4 kernel, 5 s shooting segments with
  fitted initial states, structured finite-difference Jacobian, bounded LM).
* **baseline**: ``scipy.optimize.least_squares`` (trf, 2-point Jacobian) around
  ``scipy.integrate.solve_ivp`` (RK45, rtol 1e-6, atol 1e-9) with a Python right-hand side of
  the same model and the same inputs (interpolated), single shooting over the record with the
  initial twist fitted too, the same data and start. If its projected run time exceeds
  ``BASELINE_BUDGET_S`` it is not run to convergence: a few residual evaluations are timed and
  multiplied by the number of evaluations it needs (≥ (p + 1) per iteration, times the
  iterations our fit needed), and the result is printed as an extrapolation.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp
from scipy.optimize import least_squares

from ident.dynamic import fit_dynamic
from sim import paper
from sim.elements import Hardening
from sim.excitation import Constant, Excitation, RandomBand
from sim.simulate import simulate

TRUTH = {"I2": 34.0736, "k": 4097.56, "c": 40.0, "k1": 20000.0}
DURATION = 60.0
TARGET_S = 20.0
TARGET_RATIO = 20.0
BASELINE_BUDGET_S = 300.0


def recording(seed: int = 7) -> pd.DataFrame:
    d = paper.table1(elements=(Hardening(TRUTH["k1"]),))
    exc: list[Excitation] = [Constant(100.0, "drive"),
                             RandomBand(100.0, 100.0, 0.5, 10.0, seed=seed)]
    f = simulate(d, exc, DURATION, rate=1000.0).frame
    rng = np.random.default_rng(seed)
    tab = f[["time", "torque", "speed_in", "speed_out", "load_torque"]].copy()
    for c, s in (("torque", 2.0), ("load_torque", 2.0), ("speed_in", 0.02), ("speed_out", 0.02)):
        tab[c] = tab[c] + rng.normal(0.0, s, len(tab))
    return tab


def start_values() -> dict[str, float]:
    return {n: v * (1.5 if i % 2 == 0 else 0.5) for i, (n, v) in enumerate(TRUTH.items())}


class Baseline:
    """solve_ivp(RK45) inside least_squares, single shooting (see module doc)."""

    def __init__(self, tab: pd.DataFrame) -> None:
        self.t = tab["time"].to_numpy()
        self.w1 = tab["speed_in"].to_numpy()
        self.load = tab["load_torque"].to_numpy()
        self.tq = tab["torque"].to_numpy()
        self.w2 = tab["speed_out"].to_numpy()
        self.st = 2.0  # noise levels (known here; ours estimates them)
        self.sw = 0.02
        self.nfev = 0

    def simulate(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        i2, k, c, k1, y0 = p
        t, w1, load = self.t, self.w1, self.load
        rate = 1.0 / (t[1] - t[0])
        last = t.size - 2

        def rhs(tt: float, x: np.ndarray) -> list[float]:
            # linear interpolation of the uniformly sampled inputs, O(1)
            z = tt * rate
            i = min(max(int(z), 0), last)
            fr = z - i
            y, w2 = x
            yd = w1[i] + fr * (w1[i + 1] - w1[i]) - w2
            tr = k * y + 0.5 * k1 * y * abs(y) + c * yd
            return [yd, (tr - (load[i] + fr * (load[i + 1] - load[i]))) / i2]

        sol = solve_ivp(rhs, (t[0], t[-1]), [y0, self.w2[0]], method="RK45", t_eval=t,
                        rtol=1e-6, atol=1e-9)
        y, w2 = sol.y
        yd = w1[: y.size] - w2
        return k * y + 0.5 * k1 * y * np.abs(y) + c * yd, w2

    def residual(self, p: np.ndarray) -> np.ndarray:
        self.nfev += 1
        tq, w2 = self.simulate(p)
        n = self.t.size
        if tq.size < n:  # integration failed: a large residual
            return np.full(2 * n, 1e3)
        return np.concatenate([(self.tq - tq) / self.st, (self.w2 - w2) / self.sw])


def errors(values: dict[str, float]) -> dict[str, float]:
    return {n: 100.0 * (values[n] / TRUTH[n] - 1.0) for n in TRUTH}


def main() -> None:
    """Run the benchmark (``--full-baseline`` runs the baseline to convergence however long)."""
    import argparse

    global BASELINE_BUDGET_S
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full-baseline", action="store_true",
                    help="run the baseline to convergence (about 10 minutes)")
    if ap.parse_args().full_baseline:
        BASELINE_BUDGET_S = float("inf")
    tab = recording()
    start = start_values()
    # warm-up (numba compilation is cached on disk; exclude it from the timing anyway)
    fit_dynamic(tab.iloc[:3001], "hardening", start=start)
    t0 = time.perf_counter()
    out = fit_dynamic(tab, "hardening", start=start)
    ours_s = time.perf_counter() - t0
    ours = {n: out.params[n].value for n in TRUTH}
    e_ours = errors(ours)
    print(f"ours: {ours_s:.2f} s, success={out.success}, {out.nfev} residual evaluations, "
          f"{out.extra['nfev_simulations']} simulations of {DURATION:.0f} s")
    print("  errors %: " + ", ".join(f"{n} {e:+.3f}" for n, e in e_ours.items()))

    base = Baseline(tab)
    k0 = start["k"]
    p0 = np.array([start["I2"], k0, start["c"], start["k1"],
                   float(tab["torque"].iloc[:50].mean()) / k0])
    t1 = time.perf_counter()
    for _ in range(2):
        base.residual(p0)
    per_eval = (time.perf_counter() - t1) / 2
    iters = max(out.extra.get("iterations", 10), 5)
    projected = per_eval * iters * (p0.size + 1)
    print(f"baseline: {per_eval:.2f} s per residual evaluation (one solve_ivp over "
          f"{DURATION:.0f} s)")
    if projected <= BASELINE_BUDGET_S:
        t2 = time.perf_counter()
        res = least_squares(base.residual, p0, method="trf", x_scale="jac",
                            bounds=([1e-3, 1.0, 0.0, 0.0, -1.0], [np.inf] * 4 + [1.0]))
        base_s = time.perf_counter() - t2
        vals = dict(zip(TRUTH, res.x[:4], strict=False))
        e_base = errors(vals)
        print(f"baseline: {base_s:.1f} s to convergence ({res.nfev} evaluations + Jacobians, "
              f"status {res.status})")
        print("  errors %: " + ", ".join(f"{n} {e:+.3f}" for n, e in e_base.items()))
        label = "measured"
    else:
        base_s = projected
        print(f"baseline: not run to convergence; extrapolated {base_s:.0f} s = "
              f"{per_eval:.2f} s × {iters} iterations (ours) × {p0.size + 1} evaluations per "
              "iteration (forward-difference Jacobian + step); its accuracy is not measured")
        label = "extrapolated"
    ratio = base_s / ours_s
    ok_t = ours_s < TARGET_S
    ok_r = ratio >= TARGET_RATIO
    print(f"dynamic fit 60 s @ 1 kHz, 4 free parameters: ours {ours_s:.2f} s "
          f"(target < {TARGET_S:.0f} s: {'ok' if ok_t else 'MISSED'}), baseline {base_s:.1f} s "
          f"({label}), ratio {ratio:.0f}× (target ≥ {TARGET_RATIO:.0f}×: "
          f"{'ok' if ok_r else 'MISSED'})")
    worst = max(abs(e) for e in e_ours.values())
    print(f"accuracy: ours worst |error| {worst:.3f} %")
    if not math.isfinite(ratio):
        raise SystemExit(1)


if __name__ == "__main__":
    main()
