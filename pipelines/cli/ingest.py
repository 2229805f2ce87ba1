"""``ptoid ingest RECORDING [--signals MAP] --out signals.parquet``: recording → signal table."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

from sim.errors import ConfigError


def register(subparsers: Any) -> None:
    """Add the ``ingest`` sub-command."""
    p = subparsers.add_parser(
        "ingest", help="read a CAN/MCAP/table recording into the canonical signal table",
        description="Decode a recording through a channel map (signals.toml), convert to SI, "
        "refer to the p.t.o. shaft and resample onto a uniform grid; writes the table and "
        "an ingest report.")
    from pipelines.cli._inputs import add_inputs

    add_inputs(p)
    p.add_argument("--signals", metavar="MAP",
                   help="channel map (default: RECORDING.signals.toml beside the recording)")
    p.add_argument("--dbc", action="append", default=[], metavar="FILE",
                   help="DBC file (repeatable; replaces the map's dbc list)")
    p.add_argument("--out", required=True, metavar="FILE",
                   help="signal table: .parquet, .csv or .mf4 (SI units and metadata, "
                   "for asammdf GUI, CANape, nCode)")
    p.add_argument("--report", metavar="FILE.json",
                   help="ingest report (default: OUT with .report.json)")
    p.add_argument("--rate", type=float, default=None, help="output rate, Hz")
    from pipelines.cli._timezone import add_timezone_option

    add_timezone_option(p)
    p.add_argument("--salvage", action="store_true",
                   help="read what is readable from a damaged file (the report says what "
                   "was lost)")
    from pipelines.cli._budget import add_budget_option

    add_budget_option(p)
    p.set_defaults(func=run)


def write_table(res: Any, out: Path) -> None:
    """Write a signal table by suffix, atomically (temporary name, then rename).

    ``res`` is an :class:`~pipelines.recordings.ingest.IngestResult` (Parquet is then written
    from its columns with pyarrow, without importing pandas: the same file) or a DataFrame.
    """
    suffix = out.suffix.lower()
    if suffix not in (".parquet", ".csv", ".mf4"):
        raise ConfigError(f"output must end in .parquet, .csv or .mf4, found {out.name!r}",
                          field="--out")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    columns = getattr(res, "columns", None)
    if suffix == ".mf4":  # SI units per channel, attrs in the header (asammdf)
        from pipelines.recordings.io.mf4_signals import write_signals_mf4

        if isinstance(columns, dict):
            write_signals_mf4(columns, res.attrs, tmp)
        else:
            df = getattr(res, "table", res)
            write_signals_mf4({str(c): df[c].to_numpy() for c in df.columns}, df.attrs, tmp)
    elif suffix == ".parquet" and isinstance(columns, dict):
        from pipelines.recordings.table_file import write_parquet

        write_parquet(columns, res.attrs, tmp)
    else:
        df = getattr(res, "table", res)
        if suffix == ".parquet":
            df.to_parquet(tmp, index=False)
        else:
            # a CSV carries no metadata: its headers state the SI units, so that reading it
            # back (without a map) needs no guess
            from pipelines.recordings.units import CHANNEL_QUANTITY, SI_UNIT

            heads = {c: (f"{c} [s]" if c == "time" else f"{c} [{SI_UNIT[CHANNEL_QUANTITY[c]]}]"
                         if c in CHANNEL_QUANTITY else c) for c in map(str, df.columns)}
            df.rename(columns=heads).to_csv(tmp, index=False)
    tmp.replace(out)


def _import_numpy_with_one_blas_thread() -> None:
    """Import NumPy with OpenBLAS started on one thread, unless NumPy is loaded already or
    the user chose ``OPENBLAS_NUM_THREADS``.

    Ingesting does no threaded linear algebra (interpolation, medians, at most a sosfiltfilt
    or a banded spline solve), and starting OpenBLAS's thread pool is 60 ms of the command's
    second. OpenBLAS reads the variable once, when NumPy loads it; the environment is put
    back right after, so nothing started later (a subprocess, another command) inherits it.
    """
    if "numpy" in sys.modules or "OPENBLAS_NUM_THREADS" in os.environ:
        return
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    try:
        import numpy  # noqa: F401
    finally:
        del os.environ["OPENBLAS_NUM_THREADS"]


def run(args: argparse.Namespace) -> int:
    """Ingest and write."""
    _import_numpy_with_one_blas_thread()
    from pipelines.cli._inputs import channel_map, recording_of
    from pipelines.recordings.ingest import ingest
    from pipelines.recordings.signals import load_signal_map

    inp = recording_of(args)
    smap = load_signal_map(channel_map(inp, args.signals))
    if args.dbc:
        smap = smap.with_dbc(args.dbc)
    res = ingest(inp, smap, salvage=args.salvage, rate_hz=args.rate,
                 timezone=args.timezone)
    out = Path(args.out)
    write_table(res, out)
    rep = Path(args.report) if args.report else out.with_name(out.stem + ".report.json")
    doc = res.report.to_dict()
    session = res.attrs.get("session")
    if session:  # the files of a session, in time order, with the gaps between them
        doc["session"] = session
    rep.write_text(json.dumps(doc, indent=1, default=str))
    print(res.report.summary())
    for r in session or []:
        gap = r["gap_before_s"]
        print(f"  session file {Path(r['file']).name}: {r['start_s']:.6f}-{r['end_s']:.6f} s, "
              f"{r['frames']:,} frames/messages"
              + (f", {gap:+.6f} s after the previous one" if gap is not None else ""))
    print(f"wrote {out} and {rep}")
    return 0
