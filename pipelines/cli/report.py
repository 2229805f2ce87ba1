"""``ptoid report RECORDING [--signals MAP] [--driveline CONFIG] [--model auto] --out DIR``.

Runs ingest → fit → fatigue on one recording and writes ``DIR/report.html`` (self-contained,
opens from disk), ``result.json``, ``cycles.csv`` and ``signals.parquet``
(:func:`pipelines.products.report.make_report`). Prints the key numbers and the report's path. Exit
code 0 when the fit converged, 1 when the report was written but the fit failed or did not
converge, 2 on bad input (one-line message).
"""

from __future__ import annotations

import argparse
from typing import Any

from pipelines.cli._choices import MODELS  # = ident.models.MODELS, light
from sim.errors import ConfigError


def register(subparsers: Any) -> None:
    """Add the ``report`` sub-command."""
    p = subparsers.add_parser(
        "report", help="HTML report of one recording: ingest, fit, fatigue, figures",
        description="Ingest, fit and rainflow-count one recording and write a self-contained "
        "report folder: report.html, result.json, cycles.csv, signals.parquet.")
    from pipelines.cli._inputs import add_inputs

    add_inputs(p, what="CAN/MCAP/MF4 recording or DAQ table")
    p.add_argument("--signals", metavar="MAP",
                   help="channel map (default: RECORDING.signals.toml beside the recording)")
    from pipelines.cli._timezone import add_timezone_option

    add_timezone_option(p)
    p.add_argument("--driveline", metavar="CONFIG",
                   help="TOML driveline file or preset: known inertias and the [fleet] band")
    p.add_argument("--model", default="auto", choices=["auto", *MODELS])
    p.add_argument("--sn", metavar="CURVE.toml", help="S-N curve for the Miner damage "
                   "(ptoid fatigue --sn format)")
    p.add_argument("--m", default="3,5,8", metavar="M1,M2", help="Wöhler exponents of the DEL")
    p.add_argument("--no-operating-point", action="store_true",
                   help="skip the non-linear sweep at the operating point")
    p.add_argument("--out", required=True, metavar="DIR", help="report folder (created)")
    from pipelines.cli._budget import add_budget_option

    add_budget_option(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Handler of ``ptoid report``."""
    from pipelines.cli._scipy_docs import keep_scipy_docstrings

    keep_scipy_docstrings()  # before lmfit imports scipy.stats (0.5 s)
    from pipelines.products.report import make_report

    try:
        ms = tuple(float(v) for v in str(args.m).split(",") if v.strip())
    except ValueError:
        raise ConfigError(f"expected comma-separated numbers, e.g. 3,5,8; found {args.m!r}",
                          field="--m") from None
    if not ms:
        raise ConfigError("no Wöhler exponent given", field="--m")
    from pipelines.cli._inputs import channel_map, recording_of

    inp = recording_of(args)
    signals = channel_map(inp, args.signals)
    from pipelines.cli._timezone import with_timezone

    signals = with_timezone(str(inp), signals, args.timezone)
    res = make_report(inp, signals, args.out, driveline=args.driveline,
                      model=args.model, sn=args.sn, m=ms,
                      operating_point=not args.no_operating_point)
    print(res.key_numbers())
    return 0 if res.ok else 1
