"""``ptoid fleet``: natural-frequency band over a tractor fleet and the interference diagram.

::

    ptoid fleet [--preset mower-fleet | CONFIG] [--engine-inertia 0.5,2] [--stiffness 2000,8000]
                [--engine-ratio 3.52] [--speed-rpm 540] [--orders hooke,blades:3@1.76,firing:4]
                [--margin 0.1] [--json] [--plot FILE.png]

Ranges default to the configuration's ``[fleet]`` table (the ``mower-fleet`` preset when no
driveline is given). Orders: ``hooke`` (2 per p.t.o. revolution), ``blades:N[@RATIO]`` (N per
revolution of a part at RATIO × p.t.o. speed, default the last inertia's ratio),
``firing:Z[@RATIO]`` (a four-stroke Z-cylinder engine, Z/2 per engine revolution, default the
engine's ratio) or a plain number of cycles per p.t.o. revolution.
"""

from __future__ import annotations

import argparse
import json
import math
from typing import TYPE_CHECKING, Any

from sim.errors import ConfigError
from sim.units import RAD_S_TO_RPM

if TYPE_CHECKING:
    from sim.driveline import Driveline
    from sim.fleet import CampbellResult

DEFAULT_PRESET = "mower-fleet"
DEFAULT_ORDERS = "hooke,firing:4"


def register(subparsers: Any) -> None:
    """Add the ``fleet`` sub-command."""
    p = subparsers.add_parser(
        "fleet",
        help="natural-frequency band over a tractor fleet and the interference diagram",
        description="Natural-frequency range of a machine over ranges of tractor engine "
        "inertia, engine ratio and shaft stiffness, against excitation orders (Hooke's "
        "joints, blades or tines, engine firing); flags order lines entering a band at "
        "operating speed.",
    )
    p.add_argument("config", nargs="?", metavar="CONFIG",
                   help="path of a TOML driveline file (or a preset name)")
    p.add_argument("--preset", metavar="NAME",
                   help=f"built-in driveline (default {DEFAULT_PRESET} when no CONFIG)")
    p.add_argument("--engine-inertia", metavar="LO,HI",
                   help="own engine inertia range, kg·m² (one value or LO,HI)")
    p.add_argument("--engine-ratio", metavar="LO,HI",
                   help="engine / p.t.o. speed ratio (one value or LO,HI)")
    p.add_argument("--stiffness", metavar="LO,HI",
                   help="referred shaft stiffness range, N·m/rad (one value or LO,HI)")
    p.add_argument("--points", type=int, default=5, metavar="N",
                   help="grid points per range, ends included (default 5)")
    p.add_argument("--speed-rpm", metavar="RPM[,RPM]",
                   help="operating p.t.o. speed, rev/min, or a range LO,HI (default the "
                   "driveline's speed)")
    p.add_argument("--speed-band", type=float, default=0.1, metavar="FRACTION",
                   help="a single operating speed stands for ± this fraction (default 0.1)")
    p.add_argument("--orders", default=DEFAULT_ORDERS, metavar="LIST",
                   help="comma list of hooke, blades:N[@RATIO], firing:Z[@RATIO] or numbers "
                   f"(default {DEFAULT_ORDERS})")
    p.add_argument("--margin", type=float, default=0.1, metavar="FRACTION",
                   help="widen every band by ± this fraction (default 0.1)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument("--plot", metavar="FILE.png", help="write the interference diagram")
    p.set_defaults(func=run)


def parse_range(text: str | None, option: str) -> tuple[float, float] | None:
    """``"0.5,2"`` → (0.5, 2.0); ``"4100"`` → (4100, 4100); None stays None."""
    if text is None:
        return None
    parts = [t.strip() for t in str(text).split(",") if t.strip()]
    try:
        vals = [float(t) for t in parts]
    except ValueError:
        raise ConfigError(f"expected one number or LO,HI, found {text!r}",
                          field=option) from None
    if len(vals) == 1:
        vals = vals * 2
    if len(vals) != 2:
        raise ConfigError(f"expected one number or LO,HI, found {text!r}", field=option)
    lo, hi = vals
    if not (math.isfinite(lo) and math.isfinite(hi) and lo > 0 and hi >= lo):
        raise ConfigError(f"expected positive numbers with LO ≤ HI, found {text!r}",
                          field=option)
    return (lo, hi)


def _speed_range(args: argparse.Namespace, driveline: Driveline) -> tuple[float, float]:
    if not (0 <= args.speed_band < 1):
        raise ConfigError(f"must lie in [0, 1), found {args.speed_band}", field="--speed-band")
    if args.speed_rpm is None:
        v = driveline.speed * RAD_S_TO_RPM
        lo, hi = v, v
    else:
        r = parse_range(args.speed_rpm, "--speed-rpm")
        assert r is not None
        lo, hi = r
    if lo == hi:
        lo, hi = lo * (1 - args.speed_band), hi * (1 + args.speed_band)
    return (lo / RAD_S_TO_RPM, hi / RAD_S_TO_RPM)


def format_table(name: str, res: CampbellResult) -> str:
    """The human-readable report (speeds in rev/min)."""
    b = res.band
    g = b.grid
    lines = [f"{name}: fleet band over {len(g)} tractor(s), engine {b.engine!r}, "
             f"shaft {b.shaft!r}"]
    lines.append(f"  engine inertia {g.engine_inertia.min():g}-{g.engine_inertia.max():g} "
                 f"kg·m², ratio {g.engine_ratio.min():g}-{g.engine_ratio.max():g}, "
                 f"stiffness {g.stiffness.min():g}-{g.stiffness.max():g} N·m/rad")
    for m in range(b.n_modes):
        lines.append(f"  mode {m + 1}: f_n {b.low[m]:.2f}-{b.high[m]:.2f} Hz "
                     f"(nominal {b.nominal.natural_frequencies[m]:.2f} Hz)")
    lo, hi = res.operating
    lines.append(f"operating p.t.o. speed {lo * RAD_S_TO_RPM:.0f}-{hi * RAD_S_TO_RPM:.0f} rev/min, "
                 f"margin ±{100 * res.margin:.0f} %")
    lines.append("  order                      /rev  mode  nominal   in band (rev/min)   status")
    for c in res.crossings:
        status = ("IN OPERATING RANGE" if c.in_operating_range
                  else "start-up only" if c.below_operating_range else "above operating")
        lines.append(f"  {c.order:<25s} {c.order_value:6.3g}  {c.mode:4d}  "
                     f"{c.speed * RAD_S_TO_RPM:7.1f}   {c.speed_low * RAD_S_TO_RPM:7.1f}-"
                     f"{c.speed_high * RAD_S_TO_RPM:7.1f}"
                     f"   {status}")
    n = len(res.flagged)
    lines.append(f"{n} crossing(s) inside the operating speed range" if n
                 else "no order line enters a band at operating speed")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Handler of ``ptoid fleet``."""
    from pipelines.config import load_config
    from sim.fleet import campbell, fleet_band, parse_orders

    if args.preset and args.config:
        raise ConfigError(f"give either --preset or CONFIG, not both (found --preset "
                          f"{args.preset!r} and {args.config!r})", field="--preset")
    if not (0 <= args.margin < 1):
        raise ConfigError(f"must lie in [0, 1), found {args.margin}", field="--margin")
    cfg = load_config(args.preset or args.config or DEFAULT_PRESET)
    d = cfg.driveline
    fl = cfg.fleet
    engine = fl.get("engine", d.inertias[d.drive].name)
    ie = parse_range(args.engine_inertia, "--engine-inertia") or fl.get("engine_inertia")
    ne = parse_range(args.engine_ratio, "--engine-ratio") or fl.get("engine_ratio")
    ks = parse_range(args.stiffness, "--stiffness") or fl.get("k")
    band = fleet_band(d, engine_inertia=ie, engine_ratio=ne, stiffness=ks, engine=engine,
                      shaft=fl.get("shaft"), points=args.points)
    orders = parse_orders(args.orders, d, engine)
    res = campbell(band, orders, _speed_range(args, d), margin=args.margin)
    if args.plot:
        from pipelines.plots.campbell import plot_campbell

        plot_campbell(res, args.plot, title=f"{cfg.name}: interference diagram")
    if args.json:
        out: dict[str, Any] = {"driveline": cfg.name, "source": cfg.source, **res.to_dict()}
        out["operating_rpm"] = [v * RAD_S_TO_RPM for v in res.operating]
        for c in out["crossings"] + out["flagged"]:
            for key in ("speed", "speed_low", "speed_high"):
                c[f"{key}_rpm"] = c[key] * RAD_S_TO_RPM
        if args.plot:
            out["plot"] = str(args.plot)
        print(json.dumps(out, indent=2))
    else:
        print(format_table(f"{cfg.name} ({cfg.source})", res))
        if args.plot:
            print(f"wrote {args.plot}")
    return 0
