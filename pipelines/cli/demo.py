"""``ptoid demo`` (the README's ``make demo``): the whole chain on the Table 1 driveline.

Simulates the Table 1 tractor and 2.2 m mower with backlash and an overrun clutch into a BLF
with the shipped DBC (sensor noise, quantisation, jitter, dropped frames), ingests it, fits,
counts the torque cycles and writes the report to ``./ptoid-demo/``; prints the key numbers,
the truth beside the fit, and the report's path.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path
from typing import Any

#: the demo driveline: Table 1 (own values and ratios, 540 rev/min) with 0.02 rad of
#: backlash in series with an overrun clutch; governed engine torque and a fluctuating load
DEMO = {
    "name": "demo-table1-backlash-overrun",
    "description": "Crolla (1978) Table 1 with backlash (γ0 = 0.02 rad) and an overrun clutch",
    "speed_rpm": 540.0, "drive": "tractor", "measured_shaft": "pto",
    "inertia": [{"name": "tractor", "inertia": 1.1, "ratio": 3.52},
                {"name": "mower", "inertia": 11.0, "ratio": 1.76}],
    "shaft": [{"name": "pto", "segments": [{"k": 8000.0, "c": 80.0}, {"k": 8400.0, "c": 80.0}],
               "backlash": {"gap": 0.02}, "overrun": {"pitch": "inf"}}],
    "excitation": [
        {"type": "constant", "role": "drive", "target": "tractor", "torque": 200.0},
        {"type": "harmonic", "role": "load", "target": "mower", "mean": 200.0,
         "amplitude": 200.0, "frequency": 2.9},
        {"type": "random", "role": "load", "target": "mower", "mean": 0.0, "rms": 60.0,
         "f_lo": 0.5, "f_hi": 15.0, "seed": 7},
    ],
}


def register(subparsers: Any) -> None:
    """Add the ``demo`` sub-command."""
    p = subparsers.add_parser("demo", help="the whole chain on Table 1 with backlash and "
                              "overrun: simulate → BLF → ingest → fit → count → report")
    p.add_argument("--duration", type=float, default=20.0, help="recording length, s (20)")
    p.add_argument("--out", default="ptoid-demo", help="output folder (./ptoid-demo)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the demo and print the key numbers."""
    from pipelines.products.report import make_report
    from pipelines.synthetic.recording import make_recording
    from pipelines.synthetic.writers import write_recording
    from sim.config import config_from_dict

    t0 = time.perf_counter()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cfg = config_from_dict(DEMO, source="ptoid demo")
    d = cfg.driveline
    i1, i2 = d.inertia_vector
    s = d.shafts[0]
    fn = math.sqrt(s.k * (i1 + i2) / (i1 * i2)) / (2 * math.pi)
    print("Crolla (1978) Table 1: medium-power tractor + 2.2 m twin-drum mower, 540 rev/min")
    print(f"  truth (referred): I1 = {i1:.2f} kg·m², I2 = {i2:.2f} kg·m², k = {s.k:.0f} "
          f"N·m/rad, c = {s.c:.0f} N·m·s/rad, backlash γ0 = 0.02 rad + overrun clutch; "
          f"f_n = {fn:.3f} Hz")
    rec = make_recording(cfg, args.duration, seed=1, name="demo")
    blf = out / "demo.blf"
    write_recording(rec, blf)
    print(f"  simulated {args.duration:g} s and wrote {blf} ({blf.stat().st_size / 1e3:.0f} kB, "
          f"{len(rec.frames()):,} CAN frames through data/dbc/ptoid_synthetic.dbc)")
    res = make_report(blf, Path(str(blf) + ".signals.toml"), out / "report", driveline=d)
    print(res.key_numbers())
    if res.fatigue.get("gate_note"):
        print(f"  cycles counted with the {res.fatigue['gate_note']}")
    if res.fit is not None and "k" in res.fit.parameters:
        k_fit = res.fit.value("k")
        print(f"  fitted k is {100 * (k_fit / s.k - 1):+.2f} % from the truth; backlash in "
              "series with an overrun clutch is seen as the clutch's engagement (the BLF "
              "carries speeds, not absolute angles, so the play's position is an offset)")
    print(f"done in {time.perf_counter() - t0:.1f} s; open {res.files['report.html']}")
    return 0 if res.ok else 1
