"""``ptoid demo``: the Table 1 driveline with backlash and with an overrun clutch,
simulated and summarised (the quick-start job)."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from sim import paper
from sim.elements import Backlash, Overrun
from sim.excitation import Constant, Excitation, Harmonic
from sim.frequency import stepped_sine
from sim.modal import modal_analysis
from sim.simulate import simulate


def register(subparsers: Any) -> None:
    """Add the ``demo`` sub-command."""
    p = subparsers.add_parser("demo", help="Table 1 with backlash and overrun, summarised")
    p.add_argument("--duration", type=float, default=30.0, help="simulated time, s (30)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Simulate and summarise the demo cases."""
    base = paper.table1()
    m = modal_analysis(base)
    i1, i2 = base.inertia_vector
    s = base.shafts[0]
    print("Crolla (1978) Table 1: medium-power tractor + 2.2 m twin-drum mower, 540 rev/min")
    print(f"  referred: I1 = {i1:.2f} kg·m², I2 = {i2:.2f} kg·m², k = {s.k:.0f} N·m/rad, "
          f"c = {s.c:.0f} N·m·s/rad")
    print(f"  natural frequency {m.natural_frequencies[0]:.3f} Hz, damping ratio "
          f"{m.damping_ratios[0]:.3f}")
    fn = float(m.natural_frequencies[0])
    cases = [
        ("linear", base, 500.0),
        ("backlash γ0 = 0.05 rad", paper.table1(elements=(Backlash(0.05),)), 100.0),
        ("overrun clutch", paper.table1(elements=(Overrun(),)), 100.0),
    ]
    amp = 250.0
    freqs = np.geomspace(0.5, 10.0, 60)
    print(f"\nload T0 + {amp:g}·cos(2π·{0.8 * fn:.2f} Hz·t), engine torque T0; "
          f"{args.duration:g} s simulated; then a 60-frequency stepped sine")
    print(f"  {'case':<24s}{'T0':>6s}{'torque min':>12s}{'max':>9s}{'disengaged':>12s}"
          f"{'resonance':>11s}{'peak φ′':>9s}")
    for name, d, t0 in cases:
        exc: list[Excitation] = [Constant(t0, "drive"), Harmonic(t0, amp, 0.8 * fn)]
        r = simulate(d, exc, args.duration)
        tq = r.frame.torque.to_numpy()
        dis = float(np.mean(r.frame["engaged_pto"].to_numpy() == 0.0))
        sw = stepped_sine(d, freqs, t0, amp, direction="up")
        fp, vp = sw.peak("up", "twist_rate_amp")
        print(f"  {name:<24s}{t0:6.0f}{tq.min():12.1f}{tq.max():9.1f}{dis:11.1%}"
              f"{fp:9.2f} Hz{vp:8.3f}")
    print("\nbacklash raises the speed variation and lowers the resonance; the overrun clutch "
          "at low mean torque lowers it further (Crolla 1978, Figs. 5 and 8).")
    return 0
