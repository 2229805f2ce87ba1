"""``ptoid regress DIR… [--update [--force]] [--junit FILE] [--tolerance name=rel…]``.

Fits every recording of the folders that has a ``*.truth.json`` or ``*.expected.json`` and
compares the parameters, the natural frequency and the fit's own verdict (success,
reliability) with the references (see :mod:`pipelines.products.regress`); prints a table,
writes JUnit XML, and exits 1 on any failure (2 when there is nothing to test).
``--update`` stores the new baseline, refusing (exit 1) the fits that fail their truth or
are not reliable unless ``--force``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any


def register(subparsers: Any) -> None:
    """Add the ``regress`` sub-command."""
    # argparse %-formats the arguments' help strings (hence "5%%" there) but prints the
    # description as written: a single "%" here
    p = subparsers.add_parser(
        "regress", help="fit recordings with known answers and check them against tolerances",
        description="Regression test of the identification on recordings with a *.truth.json "
        "or *.expected.json, fitted by the default path (no inertias given). Default "
        "tolerances: k 1%, c 5%, backlash/freeplay 5% or 0.002 rad, slip_torque and "
        "breakaway_torque 3%, I1/I2 5%, k1 10%, natural frequency fn 1%; an expected file "
        "stores its own tolerance per value. A recording whose truth has an element the fit "
        "does not model (a Hooke's joint) passes only when the fit reports itself unreliable.")
    p.add_argument("dirs", nargs="+", metavar="DIR", help="folders with the recordings")
    p.add_argument("--update", action="store_true",
                   help="write RECORDING.expected.json from the current fits (the new "
                   "baseline); a fit that fails its truth or is unreliable is refused")
    p.add_argument("--force", action="store_true",
                   help="with --update: store the refused fits too, marked as forced")
    p.add_argument("--junit", metavar="FILE", help="write JUnit XML for CI")
    p.add_argument("--tolerance", action="append", default=[], metavar="NAME=REL[:ABS]",
                   help="override a tolerance (also over the stored ones), e.g. k=0.01, "
                   "backlash=5%%:0.002, k1=0.1")
    p.add_argument("--reference", default="auto", choices=["auto", "truth", "expected"],
                   help="compare with the truth, the expected file, or (auto) the truth where "
                   "there is one and the expected file where there is one (both must hold)")
    p.add_argument("--signals", metavar="MAP",
                   help="one channel map for every recording (default: the sidecars)")
    p.add_argument("--workers", type=int, default=1, metavar="N", help="parallel fits")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the regression; 0 when everything passed (or, with --update, was stored)."""
    from pipelines.products.batch.files import write_text
    from pipelines.products.regress import (
        RegressError,
        junit_xml,
        parse_overrides,
        refusal_line,
        run_regress,
        table_text,
    )

    if args.force and not args.update:
        raise RegressError("--force only goes with --update")
    over = parse_overrides(args.tolerance)
    results = run_regress(args.dirs, overrides=over, reference=args.reference,
                          signals=args.signals, update=args.update, force=args.force,
                          workers=args.workers)
    print(table_text(results))
    if args.junit:
        write_text(Path(args.junit), junit_xml(results))
    if args.update:
        written = sum(r.stored == "written" for r in results)
        forced = [r for r in results if r.stored == "forced"]
        refused = [r for r in results if r.stored == "refused"]
        errors = [r for r in results if r.error is not None]
        for r in refused:
            print(f"ptoid regress: {refusal_line(r)}", file=sys.stderr)
        for r in forced:
            print(f"ptoid regress: forced {r.recording.name}: " + "; ".join(r.reasons()),
                  file=sys.stderr)
        for r in errors:
            print(f"ptoid regress: not stored {r.recording.name}: {r.error}", file=sys.stderr)
        print(f"wrote {written + len(forced)} *.expected.json file(s) (the new baseline)"
              + (f", {len(forced)} forced" if forced else "")
              + (f"; refused {len(refused)}" if refused else "")
              + (f"; {len(errors)} error(s)" if errors else ""))
        return 0 if not refused and not errors else 1
    return 0 if all(r.passed for r in results) else 1
