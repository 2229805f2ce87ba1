"""Benchmark: ``ptoid fit`` on long recordings (1, 3 and 10 minutes at 1 kHz), issue 9 item 7.

Recording: ``ptoid simulate data/synthetic/configs/backlash.toml --duration D --out run.blf``
(default sensors: 1 kHz telemetry, noise, jitter, dropped frames) in a temporary folder.
For every length:

* ``ptoid fit run.blf --signals run.blf.signals.toml`` and ``ptoid fit run.blf`` (default
  options: model auto) as separate processes, timed from process start to exit (the median
  of ``--repeat`` runs: this machine's speed varies by ±30 % from minute to minute), with
  the peak RSS of the process (``os.wait4`` rusage, as ``/usr/bin/time -v``) and, from one
  more run with a 20 ms ``/proc`` sampler (which slows the fit itself, so it is not timed),
  the peak summed PSS of its process tree (the fit forks candidate workers), each run once
  first to warm the numba cache; the fitted model, ``k`` and the natural frequency come from
  ``--json``;
* the same ``--signals`` fit alternated with ``PTOID_OVERLAP=0`` (the recording read before
  the fit's imports instead of beside them, :mod:`pipelines.overlap`) and with
  ``PTOID_SCIPY_DOCS=1`` (SciPy rewrites its docstrings at import,
  :mod:`pipelines.cli._scipy_docs`), as ratios;
* the in-process ``ident.fit(table)`` on the ingested table, with ``res.timing_s`` (imports,
  ingest and fit one after the other, to say where the time goes);
* ``ptoid --help`` start-up time (once).

Every process run has a timeout (``--timeout``, default 900 s), reported as ``TIMEOUT``.
Targets (issue 9): default fit of 10 min < 6 s, peak memory < 1024 MB. Usage::

    python benchmarks/bench_fit_long.py [--quick] [--lengths 1,3,10] [--timeout 900]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "data" / "synthetic" / "configs" / "backlash.toml"
BIN = Path(sys.executable).parent
PTOID = str(BIN / "ptoid")
TARGET_S = 6.0
TARGET_MB = 1024.0


@dataclass
class Run:
    """One process: wall time, peak memory, exit status and the tail of its stderr.

    ``rss_mb`` is the peak RSS of the process itself (its rusage); ``tree_mb`` the peak of
    the summed proportional set size (PSS, shared pages split between the sharers) of the
    process and every process it started (``ident.fit`` forks workers for the
    candidates), sampled every 20 ms, which is what the recording costs the machine.
    """

    wall: float
    rss_mb: float
    rc: int | None  # None: timed out
    err: str = ""
    tree_mb: float = float("nan")

    @property
    def status(self) -> str:
        return "TIMEOUT" if self.rc is None else ("ok" if self.rc == 0 else f"exit {self.rc}")


def _tree_pss_mb(sid: int) -> float:
    """Summed PSS of the processes of session ``sid``, MB (Linux ``/proc``; NaN elsewhere)."""
    total, seen = 0.0, False
    try:
        pids = [d for d in os.listdir("/proc") if d.isdigit()]
    except OSError:
        return float("nan")
    for d in pids:
        try:
            with open(f"/proc/{d}/stat", "rb") as fh:
                fields = fh.read().rsplit(b")", 1)[1].split()
            if int(fields[3]) != sid:  # the session id (field 6 of stat)
                continue
            with open(f"/proc/{d}/smaps_rollup", "rb") as fh:
                for line in fh:
                    if line.startswith(b"Pss:"):
                        total += float(line.split()[1]) / 1024.0
                        seen = True
                        break
        except (OSError, ValueError, IndexError):
            continue
    return total if seen else float("nan")


def timed(cmd: list[str], timeout: float, cwd: Path,
          env: dict[str, str] | None = None, sample: bool = False) -> Run:
    """Run ``cmd`` (``env``: added to the environment); wall time from the fork, peak RSS
    from the process's own rusage and, with ``sample``, the peak PSS of its process tree
    from ``/proc`` samples every 20 ms.

    The sampling is not free: reading ``smaps_rollup`` walks the page tables of a 500 MB
    process and holds its memory map lock, 50 times a second, on one of the machine's two
    cores. It slowed the 10-minute fit by about 1 s (6.2-6.4 s sampled against 5.2-5.4 s
    alternated without it, 2026-12-24), so the timed runs are not sampled and the tree's
    memory comes from a separate run (:func:`repeated`).
    """
    errf = tempfile.TemporaryFile()
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.DEVNULL, stderr=errf,
                         start_new_session=True, env={**os.environ, **(env or {})})
    rc: int | None = None
    tree = float("nan")
    while True:
        m = _tree_pss_mb(p.pid) if sample else float("nan")
        if m == m:
            tree = m if tree != tree else max(tree, m)
        pid, status, ru = os.wait4(p.pid, os.WNOHANG)
        if pid:
            wall = time.perf_counter() - t0
            rc = os.waitstatus_to_exitcode(status)
            p.returncode = rc
            break
        if time.perf_counter() - t0 > timeout:
            os.killpg(p.pid, signal.SIGKILL)
            _, status, ru = os.wait4(p.pid, 0)
            p.returncode = -9
            wall = time.perf_counter() - t0
            break
        time.sleep(0.02)
    errf.seek(0)
    tail = errf.read().decode("utf-8", "replace").strip().splitlines()
    return Run(wall, ru.ru_maxrss / 1024.0, rc, tail[-1] if tail else "", tree)


def repeated(cmd: list[str], timeout: float, cwd: Path, n: int
             ) -> tuple[Run, list[float], float]:
    """``n`` unsampled runs of ``cmd`` and one more with the memory sampler
    (:func:`timed`): the run of median wall time (its memory: the largest RSS of all runs
    and the sampled run's tree PSS), every unsampled wall time and the sampled run's wall
    time. Stops at the first failure."""
    runs = []
    for _ in range(max(n, 1)):
        r = timed(cmd, timeout, cwd)
        runs.append(r)
        if r.rc != 0:
            return r, [x.wall for x in runs], float("nan")
    mem = timed(cmd, timeout, cwd, sample=True)
    walls = sorted(x.wall for x in runs)
    med = sorted(runs, key=lambda x: x.wall)[len(runs) // 2]
    med.rss_mb = max([x.rss_mb for x in runs] + [mem.rss_mb])
    med.tree_mb = mem.tree_mb if mem.rc == 0 else float("nan")
    return med, walls, mem.wall


def fit_summary(path: Path) -> tuple[str, float, float]:
    """(model, k, first natural frequency) from a ``ptoid fit --json`` file."""
    try:
        d = json.loads(path.read_text())
    except (OSError, ValueError):
        return "—", float("nan"), float("nan")
    k = (d.get("parameters") or {}).get("k", {}).get("value")
    fns = d.get("natural_frequencies_hz") or []
    return (str(d.get("model")), float(k) if k is not None else float("nan"),
            float(fns[0]) if fns and fns[0] is not None else float("nan"))


def in_process(rec: Path, timeout: float) -> dict[str, Any]:
    """Ingest and ``ident.fit`` in this process (a child, to keep the memory apart)."""
    code = (
        "import json,sys,time\n"
        "t0=time.perf_counter()\n"
        "from pipelines.recordings.ingest import ingest\n"
        "from ident.fit import fit\n"
        "t1=time.perf_counter()\n"
        f"tab=ingest({str(rec)!r}, {str(rec) + '.signals.toml'!r}).table\n"
        "t2=time.perf_counter()\n"
        "res=fit(tab)\n"
        "t3=time.perf_counter()\n"
        "print(json.dumps({'import_s':t1-t0,'ingest_s':t2-t1,'fit_s':t3-t2,"
        "'rows':len(tab),'model':res.model,'timing':res.timing_s}))\n")
    try:
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           cwd=rec.parent, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"error": f"TIMEOUT after {timeout:g} s"}
    if p.returncode != 0:
        return {"error": (p.stderr.strip().splitlines() or ["?"])[-1]}
    out: dict[str, Any] = json.loads(p.stdout.strip().splitlines()[-1])
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="only the 1-minute recording")
    ap.add_argument("--lengths", default="1,3,10", help="recording lengths, minutes")
    ap.add_argument("--timeout", type=float, default=900.0, help="per process run, s")
    ap.add_argument("--repeat", type=int, default=3,
                    help="timed runs of every fit (the median is reported; default 3)")
    ap.add_argument("--keep", metavar="DIR", help="work in DIR and keep the recordings")
    ap.add_argument("--warm", choices=["each", "first"], default="each",
                    help="warm-up run before every timed fit, or only at the first length "
                    "(the numba cache is then warm for the longer ones)")
    args = ap.parse_args(argv)
    lengths = [1.0] if args.quick else [float(x) for x in args.lengths.split(",")]

    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="ptoid-fitlong-"))
    work.mkdir(parents=True, exist_ok=True)
    h = timed([PTOID, "--help"], 120, work)
    h2 = timed([PTOID, "--help"], 120, work)
    print(f"ptoid --help start-up: {min(h.wall, h2.wall):.2f} s (peak RSS {h2.rss_mb:.0f} MB)")

    rows = []
    for i, minutes in enumerate(lengths):
        dur = 60.0 * minutes
        rec = work / f"run{minutes:g}min" / "run.blf"
        rec.parent.mkdir(exist_ok=True)
        if not (rec.is_file() and Path(str(rec) + ".signals.toml").is_file()):
            s = timed([PTOID, "simulate", str(CONFIG), "--duration", f"{dur:g}", "--out",
                       str(rec)], args.timeout, rec.parent)
            print(f"[{minutes:g} min] simulate: {s.wall:.1f} s, {s.status} {s.err if s.rc else ''}",
                  flush=True)
            if s.rc != 0:
                rows.append((minutes, "simulate", s, ("—", float("nan"), float("nan")),
                             float("nan")))
                continue
        forms = {"--signals": ["--signals", str(rec) + ".signals.toml"], "sidecar": []}
        for label, extra in forms.items():
            js = rec.parent / f"fit-{label.strip('-')}.json"
            cmd = [PTOID, "fit", str(rec), *extra, "--json", str(js)]
            if i == 0 or args.warm == "each":
                warm = timed(cmd, args.timeout, rec.parent)  # warms the numba cache
            else:
                warm = Run(float("nan"), float("nan"), 0)
            if warm.rc is None or warm.rc != 0:
                run, summ = warm, ("—", float("nan"), float("nan"))
                cold = float("nan")
                print(f"[{minutes:g} min] fit {label}: {warm.status} after {warm.wall:.0f} s "
                      f"(warm-up run) {warm.err}", flush=True)
            else:
                js.unlink(missing_ok=True)
                cold = warm.wall
                run, walls, sampled = repeated(cmd, args.timeout, rec.parent, args.repeat)
                summ = fit_summary(js)
                print(f"[{minutes:g} min] fit {label}: {run.wall:.1f} s (median of "
                      f"{len(walls)}: " + ", ".join(f"{w:.1f}" for w in walls) + " s), "
                      f"RSS {run.rss_mb:.0f} MB, tree PSS {run.tree_mb:.0f} MB (from a "
                      f"separate run with the memory sampler: {sampled:.1f} s), "
                      f"{run.status} (cold run {warm.wall:.1f} s) {run.err if run.rc else ''}",
                      flush=True)
            rows.append((minutes, f"fit {label}", run, summ, cold))
        # each start-up measure against the same command without it, alternated run by run
        # (this machine's speed drifts from minute to minute)
        cmd = [PTOID, "fit", str(rec), *forms["--signals"]]
        for what, env in (("the overlapped read", {"PTOID_OVERLAP": "0"}),
                          ("SciPy's docstrings kept", {"PTOID_SCIPY_DOCS": "1"})):
            pairs = [(timed(cmd, args.timeout, rec.parent, env).wall,
                      timed(cmd, args.timeout, rec.parent).wall) for _ in range(args.repeat)]
            off = sorted(a for a, _ in pairs)[len(pairs) // 2]
            on = sorted(b for _, b in pairs)[len(pairs) // 2]
            flag = ", ".join(f"{k}={v}" for k, v in env.items())
            print(f"[{minutes:g} min] fit --signals alternated: {on:.1f} s with {what}, "
                  f"{off:.1f} s without ({flag}), medians of {len(pairs)}: {off / on:.2f}x",
                  flush=True)
        ip = in_process(rec, args.timeout)
        if "error" in ip:
            print(f"[{minutes:g} min] in-process ident.fit: {ip['error']}")
        else:
            tm = ip["timing"]
            print(f"[{minutes:g} min] in-process: import {ip['import_s']:.2f} s, ingest "
                  f"{ip['ingest_s']:.2f} s ({ip['rows']} rows), ident.fit {ip['fit_s']:.2f} s "
                  f"[model {ip['model']}; timing_s: "
                  + ", ".join(f"{k} {v:.2f}" for k, v in dict(tm).items()) + "]", flush=True)

    print()
    head = (f"{'length':>7s} {'run':<14s} {'wall s':>8s} {'cold s':>8s} {'s/min':>7s} "
            f"{'RSS MB':>8s} {'tree MB':>8s} "
            f"{'status':<8s} {'model':<17s} {'k':>10s} {'fn Hz':>7s}")
    print(head)
    print("-" * len(head))
    for minutes, label, r, (model, k, fn), cold in rows:
        print(f"{minutes:6g}m {label:<14s} {r.wall:8.1f} {cold:8.1f} {r.wall / minutes:7.2f} "
              f"{r.rss_mb:8.0f} {r.tree_mb:8.0f} {r.status:<8s} {model:<17s} {k:10.6g} {fn:7.4g}")
    # scaling: time and memory per minute between the shortest and the longest length
    for label in ("fit --signals", "fit sidecar"):
        ok = [(m, r) for m, lab, r, _, _ in rows if lab == label and r.rc == 0]
        if len(ok) >= 2:
            (m0, r0), (m1, r1) = ok[0], ok[-1]
            print(f"scaling {label}: {m1 / m0:g}× longer → {r1.wall / r0.wall:.2f}× time, "
                  f"{r1.rss_mb / r0.rss_mb:.2f}× peak RSS (linear would be {m1 / m0:g}×)")
    ten = [(lab, r) for m, lab, r, _, _ in rows if m == 10.0 and lab.startswith("fit")]
    for lab, r in ten:
        if r.rc not in (0, None):
            print(f"default fit of 10 min ({lab}): refused ({r.status}): {r.err}")
            continue
        t = "TIMEOUT" if r.rc is None else f"{r.wall:.1f} s"
        print(f"default fit of 10 min ({lab}): {t} (target < {TARGET_S:g} s: "
              f"{'ok' if r.rc == 0 and r.wall < TARGET_S else 'MISSED'}), peak memory "
              f"of the process tree {r.tree_mb:.0f} MB PSS (largest process {r.rss_mb:.0f} "
              f"MB RSS; target < {TARGET_MB:g} MB: "
              f"{'ok' if r.rc == 0 and r.tree_mb < TARGET_MB else 'MISSED'})")
    if not args.keep:
        import shutil

        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
