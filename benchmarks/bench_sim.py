"""Simulator benchmark (``make bench``): compiled RK4 against scipy ``solve_ivp``.

Model: the Table 1 two-inertia driveline with backlash (γ0 = 0.03 rad) in series with an
overrun clutch (p = ∞), engine torque 100 N·m, machine load 100 + 250·cos(2π·2.6 Hz·t) N·m.

1. Accuracy is matched first: a reference solution (``solve_ivp`` DOP853, rtol 1e-12) on the
   first 20 s; the error of ``solve_ivp`` RK45 at rtol 1e-6 (the baseline) and of our kernel
   at several steps; our step is the largest whose error does not exceed the baseline's.
2. Then 600 s are simulated by both at those settings; steps per second and the speed ratio
   are printed, measured in the same run.
3. A 60-frequency stepped-sine sweep (up and down, Table 1) is timed on all cores.
"""

from __future__ import annotations

import math
import os
import time

import numpy as np
from scipy.integrate import solve_ivp

from sim import paper
from sim.elements import Backlash, Overrun
from sim.excitation import Constant, Harmonic, encode
from sim.frequency import stepped_sine
from sim.kernel import integrate, law, n_output_columns
from sim.model import compile_model
from sim.simulate import State, run_kernel, static_state

T0, AMP, FREQ = 100.0, 250.0, 2.6


def _setup():  # type: ignore[no-untyped-def]
    d = paper.table1(elements=(Backlash(0.03), Overrun()))
    exc = [Constant(T0, "drive"), Harmonic(T0, AMP, FREQ)]
    cm = compile_model(d)
    return d, exc, cm


def _rhs_factory(cm):  # type: ignore[no-untyped-def]
    p = cm.shafts[0]
    fl, k, c, g, k1, ts = int(p[0]), p[1], p[2], p[3], p[7], p[5]
    i1, i2 = cm.inertia
    lawf = law.py_func
    w = 2 * math.pi * FREQ

    def rhs(t: float, x: np.ndarray) -> list[float]:
        tq = lawf(fl, k, c, g, k1, ts, x[0] - x[1], x[2] - x[3], 0.0, 0.0, 0.0)[0]
        load = T0 + AMP * math.cos(w * t)
        return [x[2], x[3], (T0 - tq) / i1, (-load + tq) / i2]

    return rhs


def _ours(cm, enc, st0: State, dt: float, duration: float, rate: float):  # type: ignore[no-untyped-def]
    st = st0.copy()
    decim = max(1, round(1.0 / rate / dt))
    n = round(duration / dt)
    out = np.zeros((n // decim + 1, n_output_columns(2)))
    t = time.perf_counter()
    run_kernel(cm, enc, st, 0.0, dt, n, decim, out)
    return out, time.perf_counter() - t, n


def main() -> None:
    """Run the benchmark and print its table."""
    d, exc, cm = _setup()
    enc = encode(d, exc, 600.0)
    st0 = static_state(d, exc, cm)
    x0 = st0.x[:4].copy()
    rhs = _rhs_factory(cm)
    # warm the compiled kernels
    _ours(cm, enc, st0, 1e-3, 1.0, 100.0)
    integrate(st0.x.copy(), st0.offset.copy(), st0.mode.copy(), cm.inertia, cm.shafts,
              enc.sources, enc.tables, enc.prescribed, enc.ptables, 0.0, 1e-3, 10, 1,
              np.zeros((0, n_output_columns(2))))

    t_acc = 20.0
    rate = 100.0
    t_eval = np.arange(0, round(t_acc * rate) + 1) / rate
    ref = solve_ivp(rhs, (0, t_acc), x0, method="DOP853", rtol=1e-12, atol=1e-12,
                    t_eval=t_eval)
    scale = np.ptp(ref.y[2] - ref.y[3])

    def err(y: np.ndarray) -> float:
        return float(np.max(np.abs((y[2] - y[3]) - (ref.y[2] - ref.y[3]))) / scale)

    base = solve_ivp(rhs, (0, t_acc), x0, method="RK45", rtol=1e-6, t_eval=t_eval)
    e_base = err(base.y)
    chosen = None
    print(f"accuracy over {t_acc:g} s (max error of the twist rate / its range):")
    print(f"  solve_ivp RK45 rtol 1e-6: {e_base:.2e}")
    for dt in (5e-3, 2.5e-3, 2e-3, 1e-3, 5e-4, 2.5e-4, 1e-4, 5e-5):
        out, _w, _n = _ours(cm, enc, st0, dt, t_acc, rate)
        e = err(out[:, :4].T)
        print(f"  ptoid RK4 dt = {dt:g} s: {e:.2e}")
        if e <= e_base and chosen is None:
            chosen = dt
    dt = chosen if chosen is not None else 5e-5

    duration = 600.0
    out, wall, n = _ours(cm, enc, st0, dt, duration, 1000.0)
    t = time.perf_counter()
    general = st0.copy()
    integrate(general.x, general.offset, general.mode, cm.inertia, cm.shafts, enc.sources,
              enc.tables, enc.prescribed, enc.ptables, 0.0, 1e-4, 6_000_000, 1,
              np.zeros((0, n_output_columns(2))))
    sps_general = 6_000_000 / (time.perf_counter() - t)
    st2 = st0.copy()
    t = time.perf_counter()
    run_kernel(cm, enc, st2, 0.0, 1e-4, 6_000_000, 1, np.zeros((0, n_output_columns(2))))
    sps_two = 6_000_000 / (time.perf_counter() - t)
    t = time.perf_counter()
    sol = solve_ivp(rhs, (0, duration), x0, method="RK45", rtol=1e-6,
                    t_eval=np.arange(0, 600001) / 1000.0)
    wall_ivp = time.perf_counter() - t
    print(f"\n600 s of the backlash + overrun model at matched accuracy (dt = {dt:g} s):")
    print(f"  ptoid (two-inertia kernel): {wall:8.3f} s, {n:,} steps")
    print(f"  solve_ivp RK45 rtol 1e-6:   {wall_ivp:8.3f} s, {sol.t.size:,} outputs, "
          f"{sol.nfev:,} RHS evaluations")
    print(f"  speed ratio ptoid / solve_ivp: {wall_ivp / wall:8.1f}x")
    print(f"  integration steps per second, single thread: two-inertia kernel "
          f"{sps_two / 1e6:.1f} M/s, general chain kernel {sps_general / 1e6:.1f} M/s")

    f = np.geomspace(0.5, 10.0, 60)
    d1 = paper.table1()
    stepped_sine(d1, f[:2], 500.0, 100.0, direction="both")
    t = time.perf_counter()
    stepped_sine(d1, f, 500.0, 100.0, direction="both")
    wall_sw = time.perf_counter() - t
    t = time.perf_counter()
    stepped_sine(d1, f, 500.0, 100.0, direction="independent")
    wall_ind = time.perf_counter() - t
    print(f"\n60-frequency stepped sine, Table 1, {os.cpu_count()} cores: up+down "
          f"{wall_sw:.2f} s, independent {wall_ind:.2f} s (target < 5 s)")


if __name__ == "__main__":
    main()
