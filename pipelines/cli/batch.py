"""``ptoid batch INPUTS… --signals MAP --out DIR [--workers N] [--scheduler ADDRESS |
--dask-local N] [--driveline CONFIG] [--model auto]``.

One report folder per recording plus ``summary.parquet``, ``summary.csv`` and
``summary.html``; resumable (unchanged recordings are skipped) and safe against kill -9.
Exit code 0 when every recording succeeded, 1 when any failed, 2 for a usage error (bad
inputs, output folder, map, scheduler) — in which case nothing was touched.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from pipelines.cli._choices import MODELS  # = ident.models.MODELS, light


def register(subparsers: Any) -> None:
    """Add the ``batch`` sub-command."""
    p = subparsers.add_parser(
        "batch", help="report many recordings (process pool or Dask), with a summary",
        description="Run the report (ingest → fit → fatigue) on many recordings: one folder "
        "each plus summary.parquet/csv/html. Re-running skips unchanged recordings.")
    p.add_argument("inputs", nargs="+", metavar="INPUT",
                   help="recording files, folders or glob patterns (quote globs)")
    p.add_argument("--signals", metavar="MAP",
                   help="channel map for every recording (default: RECORDING.signals.toml)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes (default: CPU count; 0: in this process)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on a Dask cluster, e.g. tcp://host:8786 (needs ptoid[dask])")
    g.add_argument("--dask-local", type=int, metavar="N",
                   help="start a Dask LocalCluster with N workers (needs ptoid[dask])")
    p.add_argument("--tls-ca", metavar="CA.pem",
                   help="with --scheduler tls://...: the CA that signed the cluster's "
                        "certificates")
    p.add_argument("--tls-cert", metavar="CERT.pem", help="this client's TLS certificate")
    p.add_argument("--tls-key", metavar="KEY.pem", help="this client's TLS private key")
    p.add_argument("--driveline", metavar="CONFIG", help="TOML or preset with known inertias")
    p.add_argument("--model", default="auto", choices=["auto", *MODELS])
    p.add_argument("--sn", metavar="CURVE.toml", help="S-N curve for the Miner damage")
    p.add_argument("--job", default="auto", choices=["auto", "report", "internal"],
                   help="report (HTML, figures) or internal (result.json only, faster)")
    p.add_argument("--force", action="store_true",
                   help="redo unchanged recordings too; write into a folder that holds other "
                        "files (never deleted or overwritten)")
    p.add_argument("--retry-failed", action="store_true",
                   help="redo recordings that failed before with the same file and settings")
    p.add_argument("--no-progress", action="store_true", help="no progress output")
    from pipelines.cli._budget import add_budget_option

    add_budget_option(p)
    from pipelines.cli._timezone import add_timezone_option

    add_timezone_option(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the batch; 0 if every recording succeeded, 1 otherwise."""
    from pipelines.products.batch import run_batch

    res = run_batch(args.inputs, out=args.out, signals=args.signals, workers=args.workers,
                    timezone=args.timezone,
                    scheduler=args.scheduler, dask_local=args.dask_local,
                    driveline=args.driveline, model=args.model, sn=args.sn, job=args.job,
                    force=args.force, retry_failed=args.retry_failed,
                    progress=not args.no_progress,
                    tls=(args.tls_ca, args.tls_cert, args.tls_key))
    n = len(res.summary)
    print(f"{n} recording(s): {n - len(res.failed)} ok, {len(res.failed)} failed, "
          f"{len(res.skipped)} unchanged (skipped); {res.wall_s:.1f} s"
          + (f" on {res.backend}" if res.backend else ""))
    if res.failed:
        df = res.summary
        for _, r in df[df["status"] != "ok"].iterrows():
            print(f"  error  {r['name']}: {r['error']}")
    if res.message:
        print(f"ptoid batch: error: {res.message}", file=sys.stderr)
    print(f"summary: {res.out / 'summary.html'}")
    return 0 if res.ok else 1
