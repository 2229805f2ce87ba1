"""``ptoid synth DIR``: regenerate the committed synthetic recordings bit for bit.

Writes every case of :data:`pipelines.synthetic.dataset.CASES` (driveline files from
``data/synthetic/configs/``) into DIR with its ``.truth.json`` and ``.signals.toml``.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from sim.errors import ConfigError


def register(subparsers: Any) -> None:
    """Add the ``synth`` sub-command."""
    p = subparsers.add_parser(
        "synth",
        help="regenerate the synthetic recordings of data/synthetic (fixed seeds)",
        description="Regenerate the committed synthetic recordings (linear, backlash, "
        "overrun, free play + overrun, slip clutch, Hooke's joint; BLF, ASC, candump, MCAP) "
        "with their truth and channel-map sidecars, bit for bit.",
    )
    p.add_argument("out", metavar="DIR", help="output directory (e.g. data/synthetic)")
    p.add_argument("--configs", metavar="DIR", default=None,
                   help="directory of the case driveline files (default data/synthetic/configs)")
    p.add_argument("--case", action="append", default=[], metavar="NAME",
                   help="only this case (repeatable)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Handler of ``ptoid synth``."""
    from pipelines.synthetic.dataset import CONFIG_DIR, write_dataset

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{str(out)!r} is not a directory", field="DIR")
    try:
        written = write_dataset(out, Path(args.configs) if args.configs else CONFIG_DIR,
                                tuple(args.case))
    except ValueError as exc:
        raise ConfigError(str(exc), field="--case") from None
    total = 0
    for p in written:
        size = p.stat().st_size
        total += size
        print(f"{p}  {size:,} bytes")
    print(f"{len(written)} files, {total:,} bytes")
    return 0
