"""``ptoid regress DIR… [--update] [--junit FILE] [--tolerance name=rel…]``.

Fits every recording of the folders that has a ``*.truth.json`` or ``*.expected.json`` and
compares the parameters and natural frequency with stated tolerances (see
:mod:`pipelines.regress`); prints a table, writes JUnit XML, and exits 1 on any regression
(2 when there is nothing to test).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def register(subparsers: Any) -> None:
    """Add the ``regress`` sub-command."""
    p = subparsers.add_parser(
        "regress", help="fit recordings with known answers and check them against tolerances",
        description="Regression test of the identification on recordings with a *.truth.json "
        "or *.expected.json. Default tolerances: k 2%%, c 10%%, backlash/freeplay 10%% or "
        "0.002 rad, slip_torque 3%%, natural frequency fn 1%%.")
    p.add_argument("dirs", nargs="+", metavar="DIR", help="folders with the recordings")
    p.add_argument("--update", action="store_true",
                   help="write RECORDING.expected.json from the current fits (the new baseline)")
    p.add_argument("--junit", metavar="FILE", help="write JUnit XML for CI")
    p.add_argument("--tolerance", action="append", default=[], metavar="NAME=REL[:ABS]",
                   help="override a tolerance, e.g. k=0.02, backlash=10%%:0.002, k1=0.05")
    p.add_argument("--reference", default="auto", choices=["auto", "truth", "expected"],
                   help="compare with the truth, the expected file, or (auto) the expected "
                   "file where there is one")
    p.add_argument("--signals", metavar="MAP",
                   help="one channel map for every recording (default: the sidecars)")
    p.add_argument("--workers", type=int, default=1, metavar="N", help="parallel fits")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the regression; 0 when everything passed."""
    from pipelines.batch.files import write_text
    from pipelines.regress import junit_xml, parse_tolerances, run_regress, table_text

    tol = parse_tolerances(args.tolerance)
    results = run_regress(args.dirs, tolerances=tol, reference=args.reference,
                          signals=args.signals, update=args.update, workers=args.workers)
    print(table_text(results))
    if args.junit:
        write_text(Path(args.junit), junit_xml(results))
    if args.update:
        n = sum(r.error is None for r in results)
        print(f"wrote {n} *.expected.json file(s) (the new baseline)")
        return 0 if n == len(results) else 1
    return 0 if all(r.passed for r in results) else 1
