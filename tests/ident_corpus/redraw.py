"""One corpus case's truth through its sensor chain drawn again: how a fit scatters.

``python -m tests.ident_corpus.redraw CASE [--seeds 21] [--first 0] [--workers 2]
[--no-speed-noise] [--auto]``

The true motion of ``CASE`` is made exactly as :mod:`.generate` makes it; then the sensor
set-up (:func:`.sensors.draw_setup`: gain, zero offsets, skew, noise levels, drops) and
every draw of the sensor chain (:func:`.sensors.make_streams`) come from seed ``s``: seed 0
continues the corpus's own Generator (the committed case's file, bit for bit), seeds
1, 2, ... start from ``[CORPUS_SEED, index, 777, s]``. Each recording is written in the
case's format, ingested with its channel map and fitted with ``ident.fit`` (default
options, the case's model forced unless ``--auto``). Printed per seed: the relative errors
of k and c against the truth times that draw's gain error, with their standard errors; at
the end, the mean error (and the standard error of that mean), the SD of the errors, the
mean stated standard error and the coverage of the 95 % intervals.

``--no-speed-noise`` sets the speed channels' noise to 1e-9 (same draws otherwise, so seed
by seed the recordings differ only in the speeds' noise). A diagnostic, not part of the
suite: it takes about 6 s per seed.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import statistics
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np
import pandas as pd

from . import generate as G
from . import sensors as sn
from .cases import CASES, CORPUS_SEED

SPEED_CHANNELS = ("eec1", "isobus", "edge")


def draw_table(index: int, seed: int, speed_noise: bool = True
               ) -> tuple[pd.DataFrame, sn.SensorSetup, dict]:
    """One draw of case ``index``'s sensor chain, written, ingested: the signal table, the
    sensor set-up and the truth (:func:`.generate.truth_parameters`)."""
    from pipelines.recordings.ingest import ingest

    case, p, e, _, truth, _, rng = G.draw_truth(index)
    tp = G.truth_parameters(case, p, e)
    if case.model == "hardening":
        tp["static_twist_rad"] = G.ref.static_twist_hardening(p["k"], e["k1"], e["T0"])
    r = rng if seed == 0 else np.random.default_rng([CORPUS_SEED, index, 777, seed])
    setup = sn.draw_setup(r, case.duration, case.gaps)
    if not speed_noise:
        for ch in SPEED_CHANNELS:
            setup.sigma[ch] = 1e-9
    out = Path(tempfile.mkdtemp(prefix="redraw-"))
    try:
        shutil.copy(G.DBC, out)
        fname, _, _ = G.write_recording(index, truth, r, setup, out)
        table = ingest(out / fname, out / f"{fname}.signals.toml").table
    finally:
        shutil.rmtree(out, ignore_errors=True)
    return table, setup, tp


def run_seed(index: int, seed: int, speed_noise: bool, auto: bool) -> dict:
    """Draw, write, ingest and fit one recording; relative errors against the truth × gain.

    ``PTOID_REDRAW_NEFF`` in the environment (``ar1`` or ``integrated``) sets the
    selection's effective sample size (``ident.fit.SELECTION_NEFF``; a diagnostic)."""
    import importlib

    import ident

    neff = os.environ.get("PTOID_REDRAW_NEFF")
    if neff:
        importlib.import_module("ident.fit").SELECTION_NEFF = neff
    table, setup, tp = draw_table(index, seed, speed_noise)
    res = ident.fit(table, model="auto" if auto else CASES[index].model)
    row: dict = {"seed": seed, "model": res.model, "gain": setup.gain,
                 "reliable": res.reliable, "warnings": list(res.warnings)}
    for name in ("k", "c"):
        pe = res.parameters[name]
        true = tp[name] * setup.gain
        row[name] = pe.value / true - 1.0
        row[f"{name}_se"] = (pe.stderr if pe.stderr is not None else math.nan) / true
        lo, hi = pe.ci95 if pe.ci95 is not None else (math.nan, math.nan)
        row[f"{name}_covered"] = bool(lo <= true <= hi)
    op = res.operating_stiffness
    if op and CASES[index].model == "hardening":
        # the tangent stiffness at the static twist of the mean load (ident.operating)
        true = (tp["k"] + tp["k1"] * abs(tp["static_twist_rad"])) * setup.gain
        row["k_op"] = op["value"] / true - 1.0
        row["k_op_se"] = (op["stderr"] if op["stderr"] is not None else math.nan) / true
        lo, hi = op["ci95"] if op["ci95"] is not None else (math.nan, math.nan)
        row["k_op_covered"] = bool(lo <= true <= hi)
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case")
    ap.add_argument("--seeds", type=int, default=21, help="seeds 0 .. N-1 (default 21)")
    ap.add_argument("--first", type=int, default=0, help="first seed (default 0)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--no-speed-noise", action="store_true")
    ap.add_argument("--auto", action="store_true", help="model selection instead of the "
                    "case's model")
    a = ap.parse_args(argv)
    names = [c.name for c in CASES]
    if a.case not in names:
        print(f"unknown case {a.case!r}; one of: {', '.join(names)}", file=sys.stderr)
        return 2
    index = names.index(a.case)
    with ProcessPoolExecutor(a.workers, mp_context=get_context("spawn")) as ex:
        rows = list(ex.map(run_seed, [index] * a.seeds, range(a.first, a.first + a.seeds),
                           [not a.no_speed_noise] * a.seeds, [a.auto] * a.seeds))
    for r in rows:
        print(f"seed {r['seed']:3d} {r['model']:10s} k {100 * r['k']:+6.2f} ± "
              f"{100 * r['k_se']:.2f} %  c {100 * r['c']:+6.2f} ± {100 * r['c_se']:.2f} %  "
              f"gain {r['gain']:.4f}" + ("" if r["reliable"] else
                                         "  UNRELIABLE: " + "; ".join(r["warnings"])))
    for r in rows:
        if "k_op" in r:
            print(f"seed {r['seed']:3d} k at the operating twist {100 * r['k_op']:+6.2f} ± "
                  f"{100 * r['k_op_se']:.2f} %")
    for name in ("k", "c", "k_op"):
        if not all(name in r for r in rows):
            continue
        v = [r[name] for r in rows]
        if len(v) < 2:
            break
        sd = statistics.stdev(v)
        v = [x for x in v if math.isfinite(x)]
        print(f"{name}: mean error {100 * statistics.mean(v):+.2f} % "
              f"(± {100 * sd / len(v) ** 0.5:.2f} %), SD {100 * sd:.2f} %, mean stated SE "
              f"{100 * statistics.mean(r[f'{name}_se'] for r in rows):.2f} %"
              + (" (nan: a fit without an interval)"
                 if any(not math.isfinite(r[f"{name}_se"]) for r in rows) else "")
              + ", 95 % intervals "
              f"cover {sum(r[f'{name}_covered'] for r in rows)}/{len(rows)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
