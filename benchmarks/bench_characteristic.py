"""Characteristic-fit benchmark (``make bench``): 10 minutes at 1 kHz (600 000 samples).

Record: the Table 1 driveline (k = 4097.6 N·m/rad, c = 40 N·m·s/rad) with backlash
γ0 = 0.03 rad, zero mean torque and a band-limited random load (0.5-8 Hz, 150 N·m RMS), so
the dead band is crossed thousands of times; a second record has free play 0.05 rad in series
with an overrun clutch (mean 100 N·m), fitted with the angles as the twist origin. Sensor
effects: torque noise 0.5 % of range, speed noise 0.002 rad/s, ``speed_in`` reading 0.2 %
high (a drift of ≈ −0.113 rad/s in the integrated twist).

Compared side by side, on the same data, in the same run:

* ``ident.characteristic.fit_characteristic`` (data start values, grid on the thresholds,
  annealed smoothed laws on a subsample, hard-law lmfit polish on a 40 000-sample subsample,
  then Gauss-Newton steps on all samples through a fused compiled residual, whose
  finite-difference Jacobian also gives the covariance);
* the baseline: ``scipy.optimize.least_squares`` on the hard law written in numpy, default
  2-point finite differences, from naive start values (k = 1000 N·m/rad, c = 10 N·m·s/rad,
  γ0 = 0.01 rad, offset and drift 0), all samples.

The free play + overrun record is fitted with the clutch pitch known (``∞``, from the
driveline) and unknown (``∞`` and ``0`` both fitted, the lower BIC kept: about twice the time).

Times exclude the simulation and include the twist reconstruction; best of 3. Run:
``python benchmarks/bench_characteristic.py``.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from ident.characteristic import fit_characteristic
from sim import paper
from sim.elements import Backlash, FreePlay, Overrun
from sim.excitation import Constant, RandomBand
from sim.simulate import simulate

K, C, GAP, FREEPLAY = 4097.5609756097565, 40.0, 0.03, 0.05
DURATION = 600.0


def make_record(elements: tuple, mean: float, angles: bool, seed: int = 3) -> pd.DataFrame:
    """The noisy 10-minute signal table."""
    d = paper.table1(elements=elements)
    f = simulate(d, [Constant(mean, "drive"), RandomBand(mean, 150.0, 0.5, 8.0, seed=seed)],
                 DURATION).frame
    rng = np.random.default_rng(seed)
    tq = f["torque"].to_numpy()
    n = tq.size
    tab = pd.DataFrame({
        "time": f["time"].to_numpy(),
        "torque": tq + 0.005 * np.ptp(tq) * rng.standard_normal(n),
        "speed_in": f["speed_in"].to_numpy() * 1.002 + 0.002 * rng.standard_normal(n),
        "speed_out": f["speed_out"].to_numpy() + 0.002 * rng.standard_normal(n),
    })
    if angles:
        tab["angle_in"] = f["angle_in"].to_numpy()
        tab["angle_out"] = f["angle_out"].to_numpy()
    return tab


def baseline_backlash(tab: pd.DataFrame) -> tuple[np.ndarray, float, int, bool]:
    """scipy least_squares on the hard backlash law, FD Jacobian, naive start."""
    t0 = time.perf_counter()
    t = tab["time"].to_numpy()
    dt = t[1] - t[0]
    wd = tab["speed_in"].to_numpy() - tab["speed_out"].to_numpy()
    y0 = np.concatenate(([0.0], np.cumsum(0.5 * dt * (wd[1:] + wd[:-1]))))
    tq = tab["torque"].to_numpy()

    def law(x: np.ndarray) -> np.ndarray:
        k, c, g, off, d = x
        y = y0 + off + d * t
        yd = wd + d
        tc = k * (np.maximum(y - g, 0.0) + np.minimum(y + g, 0.0))
        td = c * yd
        pos = np.where(tc + td <= 0.0, 0.0, tc + np.minimum(tc, td))
        neg = np.where(tc + td >= 0.0, 0.0, tc + np.maximum(tc, td))
        return np.where(y > g, pos, np.where(y < -g, neg, 0.0))

    x0 = np.array([1000.0, 10.0, 0.01, 0.0, 0.0])
    r = least_squares(lambda x: tq - law(x), x0,
                      bounds=([0, 0, 0, -np.inf, -np.inf], [np.inf] * 5))
    return r.x, time.perf_counter() - t0, int(r.nfev), bool(r.success)


def _errors(k: float, c: float, g: float, gtrue: float) -> str:
    return (f"k {100 * (k / K - 1):+.2f} %, c {100 * (c / C - 1):+.2f} %, "
            f"gap {1000 * (g - gtrue):+.2f} mrad ({100 * (g / gtrue - 1):+.1f} %)")


def main() -> None:
    """Run the benchmark and print the figures."""
    print(f"characteristic fit, {DURATION:.0f} s at 1 kHz "
          f"({int(DURATION * 1000)} samples)")
    tab = make_record((Backlash(GAP),), 0.0, angles=False)
    fit_characteristic(tab.iloc[:20_000], "backlash")  # warm the numba cache
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        out = fit_characteristic(tab, "backlash")
        best = min(best, time.perf_counter() - t0)
    v = out.params
    print(f"  ident, backlash:          {best:6.2f} s  success={out.success}  "
          + _errors(v["k"].value, v["c"].value, v["backlash"].value, GAP)
          + f"  stages {', '.join(f'{k} {s:.2f}' for k, s in out.extra['times'].items())}")
    x, tb, nfev, ok = baseline_backlash(tab)
    print(f"  baseline (scipy, FD, naive start): {tb:6.2f} s  success={ok}  nfev={nfev}  "
          + _errors(x[0], x[1], x[2], GAP))
    print(f"  speed-up {tb / best:.0f}x")
    tab2 = make_record((FreePlay(FREEPLAY), Overrun()), 100.0, angles=True)
    for label, pitch in (("pitch known", math.inf), ("pitch unknown", None)):
        t2 = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            out2 = fit_characteristic(tab2, "freeplay-overrun", pitch=pitch)
            t2 = min(t2, time.perf_counter() - t0)
        v = out2.params
        print(f"  ident, freeplay-overrun ({label}): {t2:6.2f} s  success={out2.success}  "
              + _errors(v["k"].value, v["c"].value, v["freeplay"].value, FREEPLAY))

if __name__ == "__main__":
    main()
