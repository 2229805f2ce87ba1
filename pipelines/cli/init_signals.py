"""``ptoid init-signals [--kind can|mcap|table] [--out signals.toml]``: a commented map."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from sim.errors import ConfigError


def register(subparsers: Any) -> None:
    """Add the ``init-signals`` sub-command."""
    p = subparsers.add_parser("init-signals", help="write a commented signals.toml template")
    p.add_argument("--kind", choices=("can", "mcap", "table"), default="can",
                   help="recording kind the template is for")
    p.add_argument("--out", default="signals.toml", metavar="FILE")
    p.add_argument("--force", action="store_true", help="overwrite an existing file")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the template."""
    from pipelines.recordings.signals import template

    out = Path(args.out)
    if out.exists() and not args.force:
        raise ConfigError("exists already (use --force to overwrite)", source=str(out))
    out.write_text(template(args.kind), encoding="utf-8")
    print(f"wrote {out}: edit the sources (see `ptoid channels RECORDING`) and units")
    return 0
