"""``ptoid modal (--preset NAME | CONFIG) [--json]``: natural frequencies and damping ratios.

The driveline (a preset or a TOML file, :func:`pipelines.config.load_config`) is linearised
in contact and analysed by :func:`sim.modal.modal_analysis`; the table lists every mode's
natural frequency (Hz), damped frequency, damping ratio and mode shape, and the referred
inertias, stiffnesses and dampings it was computed from.
"""

from __future__ import annotations

import argparse
import json
from typing import TYPE_CHECKING, Any

from sim.errors import ConfigError

if TYPE_CHECKING:
    from sim.modal import ModalResult


def register(subparsers: Any) -> None:
    """Add the ``modal`` sub-command."""
    p = subparsers.add_parser(
        "modal",
        help="natural frequencies, damping ratios and mode shapes of a driveline",
        description="Linear modal analysis of a driveline (non-linear elements linearised in "
        "contact; the rigid-body mode excluded).",
    )
    p.add_argument("config", nargs="?", metavar="CONFIG",
                   help="path of a TOML driveline file (or a preset name)")
    p.add_argument("--preset", metavar="NAME",
                   help="built-in driveline: table1-540, table1-1000, mower-fleet, front-rear")
    p.add_argument("--fixed", metavar="INERTIA", action="append", default=[],
                   help="treat this inertia as held at constant speed (repeatable)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=run)


def config_spec(args: argparse.Namespace) -> str:
    """The preset name or file from ``--preset`` / CONFIG (exactly one of them)."""
    if args.preset and args.config:
        raise ConfigError(f"give either --preset or CONFIG, not both (found --preset "
                          f"{args.preset!r} and {args.config!r})", field="--preset")
    spec = args.preset or args.config
    if not spec:
        raise ConfigError("no driveline given: use --preset NAME or a TOML file path",
                          field="CONFIG")
    return str(spec)


def format_table(name: str, r: ModalResult) -> str:
    """The human-readable report."""
    lines = [f"{name}: {r.n_modes} mode(s)"
             + (f", fixed: {', '.join(r.fixed)}" if r.fixed else "")]
    lines.append("referred to the reference shaft:")
    for n, v in zip(r.inertia_names, r.inertias, strict=True):
        lines.append(f"  inertia {n:<12s} I = {v:10.4g} kg·m²")
    for n, k, c in zip(r.shaft_names, r.stiffness, r.damping, strict=True):
        lines.append(f"  shaft   {n:<12s} k = {k:10.4g} N·m/rad   c = {c:8.4g} N·m·s/rad")
    shapes = "  ".join(f"{n:>9s}" for n in r.inertia_names)
    lines.append(f"  mode   f_n (Hz)   f_d (Hz)   damping   shape: {shapes}")
    for m in range(r.n_modes):
        sh = "  ".join(f"{v:9.4f}" for v in r.mode_shapes[:, m])
        lines.append(f"  {m + 1:4d}  {r.natural_frequencies[m]:9.4f}  "
                     f"{r.damped_natural_frequencies[m]:9.4f}  {r.damping_ratios[m]:8.4f}"
                     f"          {sh}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Handler of ``ptoid modal``."""
    from pipelines.config import load_config
    from sim.modal import modal_analysis

    spec = config_spec(args)
    cfg = load_config(spec)
    r = modal_analysis(cfg.driveline, fixed=args.fixed)
    if args.json:
        out: dict[str, Any] = {"driveline": cfg.name, "source": cfg.source, **r.to_dict()}
        print(json.dumps(out, indent=2))
    else:
        print(format_table(f"{cfg.name} ({cfg.source})", r))
    return 0
