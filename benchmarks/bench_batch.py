"""Benchmark of ``ptoid batch``: 100 one-minute synthetic recordings with 1 and 2 workers.

Targets (issue 6): speed-up from 1 to 2 workers ≥ 1.8×; per-recording overhead of the batch
< 0.2 s. The job times its own work (ingest, fit, fatigue, result files: ``analysis_s``; the
fit alone: ``fit_s``); the overhead is the wall time per recording that the job's work does
not explain: ``wall·workers/N − mean(analysis_s)`` (hashing, scheduling, pickling, staging,
manifest, fsync, rename, summary, progress, worker start and warm-up amortised).

The recordings are generated once and cached (``--cache``, default
``/tmp/ptoid-bench-batch``). Usage::

    python benchmarks/bench_batch.py [--n 100] [--duration 60] [--workers 1,2]
                                     [--job internal|report] [--model linear]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ("linear.toml", "backlash.toml")


def generate(cache: Path, n: int, duration: float) -> list[Path]:
    """``n`` recordings of ``duration`` s (BLF, alternating linear / backlash drivelines,
    one seed each), with sidecars; reused when already there."""
    from pipelines.config import load_config
    from pipelines.synthetic.recording import make_recording
    from pipelines.synthetic.writers import write_recording

    folder = cache / f"rec-{n}x{duration:g}s"
    stamp = folder / "complete.json"
    files = [folder / f"rec{i:03d}.blf" for i in range(n)]
    if stamp.is_file() and all(f.is_file() for f in files):
        return files
    folder.mkdir(parents=True, exist_ok=True)
    cfgs = [load_config(ROOT / "data" / "synthetic" / "configs" / c) for c in CONFIGS]
    t0 = time.perf_counter()
    for i, f in enumerate(files):
        if f.is_file() and (f.with_name(f.name + ".signals.toml")).is_file():
            continue
        rec = make_recording(cfgs[i % len(cfgs)], duration, seed=i + 1, name=f.stem)
        write_recording(rec, f)
        print(f"  generated {f.name} ({i + 1}/{n}, {time.perf_counter() - t0:.0f} s)",
              file=sys.stderr)
    stamp.write_text(json.dumps({"n": n, "duration": duration}))
    return files


def run(files: list[Path], out: Path, workers: int, job: str, model: str) -> dict[str, float]:
    """One batch from scratch; its figures."""
    from pipelines.products.batch import run_batch

    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    res = run_batch([files[0].parent], out=out, workers=workers, job=job, model=model,
                    force=True, progress=False)
    wall = time.perf_counter() - t0
    n = len(res.outcomes)
    assert n == len(files), (n, len(files))
    fails = [o for o in res.outcomes if o["status"] != "ok"]
    an = [o["timing"].get("analysis_s", 0.0) for o in res.outcomes]
    fit = [o["timing"].get("fit_s", 0.0) for o in res.outcomes]
    job_s = [o["timing"].get("job_s", 0.0) for o in res.outcomes]
    commit = [o["timing"].get("commit_s", 0.0) for o in res.outcomes]
    kernels = sum(int(o.get("kernels_loaded", 0)) for o in res.outcomes)
    warm = [w.get("warm_s", float("nan")) for w in res.warm]
    return {"workers": workers, "n": n, "failed": len(fails), "wall_s": wall,
            "jobs_s": res.jobs_s, "analysis_mean_s": statistics.fmean(an),
            "fit_mean_s": statistics.fmean(fit), "job_mean_s": statistics.fmean(job_s),
            "commit_mean_s": statistics.fmean(commit),
            "overhead_s": wall * workers / n - statistics.fmean(an),
            "overhead_excl_fit_s": wall * workers / n - statistics.fmean(fit),
            "kernels_loaded_by_jobs": kernels,
            "warm_s": max(warm) if warm else float("nan"),
            "first_vs_median": (job_s[0] / statistics.median(job_s)) if job_s else 1.0}


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the figures; exit 1 if a target is missed."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--job", default="internal", choices=["internal", "report"])
    ap.add_argument("--model", default="linear")
    ap.add_argument("--cache", default=os.environ.get("PTOID_BENCH_CACHE",
                                                      "/tmp/ptoid-bench-batch"))
    ap.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    a = ap.parse_args(argv)
    cache = Path(a.cache)
    t0 = time.perf_counter()
    files = generate(cache, a.n, a.duration)
    print(f"{len(files)} recordings of {a.duration:g} s ready ({time.perf_counter() - t0:.1f} s)")
    rows = []
    for w in [int(x) for x in a.workers.split(",")]:
        r = run(files, cache / f"out-w{w}", w, a.job, a.model)
        rows.append(r)
        print(f"workers={w}: wall {r['wall_s']:.1f} s ({r['n'] / r['wall_s']:.2f} rec/s), "
              f"per recording: job {r['job_mean_s']:.3f} s = analysis "
              f"{r['analysis_mean_s']:.3f} s (fit {r['fit_mean_s']:.3f} s) + commit "
              f"{r['commit_mean_s']:.3f} s; batch overhead {r['overhead_s']:.3f} s/rec; "
              f"warm-up {r['warm_s']:.2f} s/worker; kernels loaded by jobs "
              f"{r['kernels_loaded_by_jobs']}; failed {r['failed']}")
    ok = True
    if len(rows) >= 2:
        sp = rows[0]["wall_s"] * rows[1]["workers"] / rows[0]["workers"] / rows[1]["wall_s"]
        sp = rows[0]["wall_s"] / rows[1]["wall_s"]
        print(f"speed-up {rows[0]['workers']} → {rows[1]['workers']} workers: {sp:.2f}× "
              f"(target ≥ 1.8×: {'met' if sp >= 1.8 else 'MISSED'})")
        ok &= sp >= 1.8
    ov = rows[0]["overhead_s"]
    print(f"per-recording batch overhead (1 worker, excluding the job's own work): "
          f"{ov:.3f} s (target < 0.2 s: {'met' if ov < 0.2 else 'MISSED'}); "
          f"excluding only the fit: {rows[0]['overhead_excl_fit_s']:.3f} s")
    ok &= ov < 0.2
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
