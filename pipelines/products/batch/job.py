"""The per-recording job of a batch, run on a worker (process pool or Dask).

:func:`run_job` takes a picklable :class:`JobSpec`, builds the recording's report folder in a
staging folder, writes ``manifest.json`` (content hash, settings hash, the summary row,
timings) into it as the last file and renames the folder into place
(:func:`~pipelines.products.batch.files.swap_in`). A recording that fails gets an error document in
``OUT/_batch/errors/NAME.json`` instead; a previous good report folder is left alone.

Two job kinds: ``report`` calls :func:`pipelines.products.report.make_report` (report.html,
result.json, cycles.csv, signals.parquet); ``internal`` is the minimal ingest → fit →
fatigue → ``result.json`` + ``cycles.csv`` job (no figures; what the benchmark times).

:func:`warm_worker` runs once per worker process (pool initializer, Dask worker plugin): it
imports the pipeline and runs it on a short slice of a real input, so that every numba
kernel is loaded from the on-disk cache (or compiled) before the first recording.
"""

from __future__ import annotations

import datetime as dt
import errno
import json
import os
import shutil
import socket
import sys
import time
import traceback
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pipelines.jsonable import jsonable as clean
from pipelines.products.batch.files import (
    STATE_DIR,
    BatchError,
    read_json,
    swap_in,
    write_bytes,
    write_json,
)
from pipelines.products.report.io import csv_bytes

#: bump when the job's outputs change meaning: every recording is redone
JOB_VERSION = 1
ERRORS_DIR = "errors"


@dataclass(frozen=True)
class JobSpec:
    """Everything a worker needs for one recording (plain data, picklable)."""

    recording: str
    name: str
    out: str
    signals: str
    content_hash: str
    settings_hash: str
    settings: dict[str, Any] = field(default_factory=dict)
    model: str = "auto"
    driveline: str | None = None
    sn: str | None = None
    job: str = "report"
    #: the logging PC's IANA time zone (``--timezone``; None: the map's)
    timezone: str | None = None


def report_available() -> bool:
    """Whether :mod:`pipelines.products.report` (the report job) is installed."""
    try:
        import pipelines.products.report  # noqa: F401
    except ImportError:
        return False
    return True




# --------------------------------------------------------------------------- numba kernels
def kernel_count() -> int:
    """Compiled (or cache-loaded) numba specialisations in this process's project modules.

    A difference across a job is the number of kernels the job had to load or compile: zero
    on a warm worker."""
    if "numba" not in sys.modules:
        return 0
    from numba.core.dispatcher import Dispatcher

    n = 0
    for name, mod in list(sys.modules.items()):
        if mod is None or not name.startswith(("ident", "pipelines", "sim")):
            continue
        for v in list(vars(mod).values()):
            if isinstance(v, Dispatcher):
                n += len(v.overloads)
    return n


_WARM: dict[str, Any] = {}


def warm_worker(model: str = "auto", samples: list[tuple[str, str]] | None = None,
                driveline: str | None = None, job: str = "report") -> dict[str, Any]:
    """Load every kernel the job uses, once per process; returns what it did and how long
    it took (``warm_s``). ``samples``: (recording, signals) pairs to run the pipeline on
    (the first 5 s of each), one per recording kind of the batch."""
    if _WARM:
        return dict(_WARM)
    t0 = time.perf_counter()
    k0 = kernel_count()
    errors: list[str] = []
    from pipelines.analyse import analyse_table
    from pipelines.recordings.ingest import ingest

    dl = None
    if driveline:
        try:
            from pipelines.config import load_config

            dl = load_config(driveline).driveline
        except Exception as exc:  # the job will report it
            errors.append(f"driveline: {exc}")
    for rec, sig in samples or []:
        try:
            table = ingest(rec, sig).table
            part = table[table["time"] <= float(table["time"].iloc[0]) + 5.0]
            an = analyse_table(part.reset_index(drop=True), model=model, driveline=dl)
            if an.fit_error:
                raise RuntimeError(an.fit_error)
        except Exception as exc:  # a bad sample recording must not stop the worker
            errors.append(f"{Path(rec).name}: {type(exc).__name__}: {exc}")
    if job == "report":
        try:
            import io

            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            import pipelines.products.report  # noqa: F401

            fig = Figure(figsize=(2, 2))
            FigureCanvasAgg(fig)
            fig.subplots().plot([0, 1], [0, 1])
            fig.savefig(io.BytesIO(), format="png")
        except Exception as exc:
            errors.append(f"report: {type(exc).__name__}: {exc}")
    _WARM.update({"pid": os.getpid(), "host": socket.gethostname(),
                  "warm_s": time.perf_counter() - t0, "kernels_loaded": kernel_count() - k0,
                  "samples": [Path(r).name for r, _ in samples or []], "errors": errors})
    return dict(_WARM)


def warm_info() -> dict[str, Any]:
    """This worker's warm-up record (empty if it was not warmed)."""
    return dict(_WARM)


# --------------------------------------------------------------------------- the job
def _internal_job(spec: JobSpec, folder: Path) -> tuple[dict[str, Any], dict[str, float]]:
    """ingest → fit → fatigue → result.json + cycles.csv (no figures)."""
    from pipelines.analyse import analyse_table, fatigue_summary, fit_row
    from pipelines.recordings.ingest import ingest
    from sim.errors import PtoidError

    t0 = time.perf_counter()
    dl = None
    if spec.driveline:
        from pipelines.config import load_config

        dl = load_config(spec.driveline).driveline
    ing = ingest(spec.recording, spec.signals, timezone=spec.timezone)
    table = ing.table
    if len(table) == 0 or "torque" not in table.columns:
        raise PtoidError(f"recording {spec.recording}: the map gives no torque channel")
    t1 = time.perf_counter()
    an = analyse_table(table, ing.report, recording=spec.recording, driveline=dl,
                       model=spec.model, fatigue=False)
    fit, fit_error = an.fit, an.fit_error
    t2 = time.perf_counter()
    fz = fatigue_summary(table)
    cycles, fat = fz.cycles, fz.summary
    duration = float(fat["duration_s"])
    t3 = time.perf_counter()
    row = {**fit_row(fit, file=spec.recording, model_requested=spec.model),
           "fit_error": fit_error, "duration_s": duration, "samples": int(len(table)),
           "rate_hz": ing.report.rate_hz, "cycles_total": fat["total_count"],
           "cycle_records": fat["n_cycle_records"], "max_range_Nm": fat["max_range_Nm"]}
    for key, v in fat["del"]["values_Nm"].items():
        row[f"del_{key.replace('=', '')}_Nm"] = v
    row["damage"] = None
    row["n_warnings"] = len(ing.report.warnings)
    doc = clean({"ptoid_result": 1, "recording": spec.recording, "signals": spec.signals,
                 "model_requested": spec.model, "fit": fit.to_dict() if fit else None,
                 "fit_error": fit_error, "fatigue": fat, "ingest": ing.report.to_dict(),
                 "summary": row})
    write_bytes(folder / "result.json", json.dumps(doc, indent=1, allow_nan=False).encode(),
                fsync=False)
    write_bytes(folder / "cycles.csv", csv_bytes(cycles.to_frame()), fsync=False)
    t4 = time.perf_counter()
    return clean(row), {"ingest_s": t1 - t0, "fit_s": t2 - t1, "fatigue_s": t3 - t2,
                        "write_s": t4 - t3}


def _report_job(spec: JobSpec, folder: Path) -> tuple[dict[str, Any], dict[str, float]]:
    from pipelines.products.report import make_report

    signals: Any = spec.signals
    if spec.timezone is not None:
        from pipelines.recordings.timezones import map_with_timezone

        signals = map_with_timezone(spec.signals, spec.timezone)
    res = make_report(spec.recording, signals, folder, driveline=spec.driveline,
                      model=spec.model, sn=spec.sn)
    row = dict(res.summary_row())
    timing = {}
    if res.fit is not None and res.fit.timing_s:
        timing["fit_s"] = float(res.fit.timing_s.get("fit_s", 0.0))
    return row, timing


def _relocate(folder: Path, final: Path) -> None:
    """Replace the staging path by the final one in the report's JSON/HTML text."""
    for name in ("result.json", "report.html"):
        p = folder / name
        if not p.is_file():
            continue
        text = p.read_text(encoding="utf-8")
        if str(folder) in text:
            write_bytes(p, text.replace(str(folder), str(final)).encode("utf-8"), fsync=False)


#: where a finished analysis waits when its final write failed (a full disk): the next run
#: puts it in place without analysing again
PENDING_DIR = "pending"


def _keep_finished(staging: Path, out: Path, name: str) -> Path | None:
    """Move a complete staging folder (its manifest written) aside for the next run, or
    None when there is nothing complete to keep or it cannot be moved (a rename needs no
    space)."""
    if not (staging / "manifest.json").is_file():
        return None
    dest = out / STATE_DIR / PENDING_DIR / name
    try:
        dest.parent.mkdir(parents=True, exist_ok=True)
        if dest.exists():
            shutil.rmtree(dest)
        os.replace(staging, dest)
    except OSError:
        return None
    return dest


def commit_pending(out: Path, name: str, content_hash: str, settings_hash: str,
                   recording: str) -> bool:
    """Put a finished analysis kept by a run whose final write failed in place, when it is
    of this file's content and these settings (then True; the recording needs no job)."""
    dest = out / STATE_DIR / PENDING_DIR / name
    doc = read_json(dest / "manifest.json") if dest.is_dir() else None
    if not (isinstance(doc, dict) and doc.get("content_hash") == content_hash
            and doc.get("settings_hash") == settings_hash and doc.get("file") == recording):
        if dest.exists():
            shutil.rmtree(dest, ignore_errors=True)  # stale: another file or settings
        return False
    try:
        swap_in(dest, out / name)
    except (OSError, BatchError):
        return False
    (out / STATE_DIR / ERRORS_DIR / f"{name}.json").unlink(missing_ok=True)
    return True


#: errno values of the system, not of the recording: a full disk, a quota, a read-only or
#: unwritable folder, an I/O error; such a failure is retried by the next run by itself
TRANSIENT_ERRNO = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM,
                   errno.EIO, errno.EAGAIN, errno.ENOMEM}


def is_transient(exc: BaseException) -> bool:
    """Whether a job's failure is the system's (retried by the next run) rather than the
    recording's (cached until the file or the settings change, or ``--retry-failed``).

    A refusal by the memory budget counts as the system's: the next run (perhaps with a
    larger ``--memory-budget``) tries again, and a refusal costs no more than the check."""
    from pipelines.recordings.budget import MemoryBudgetError

    seen: set[int] = set()
    e: BaseException | None = exc
    while e is not None and id(e) not in seen:
        seen.add(id(e))
        if isinstance(e, MemoryError | MemoryBudgetError) or (
                isinstance(e, OSError) and e.errno in TRANSIENT_ERRNO):
            return True
        e = e.__cause__ or e.__context__
    return False


def error_message(exc: BaseException) -> str:
    """One line: the message of our own errors, type and message of anything else."""
    from sim.errors import PtoidError

    msg = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    if isinstance(exc, PtoidError | FileNotFoundError | PermissionError):
        return msg or type(exc).__name__
    return f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__


def _fsync_tree(folder: Path) -> None:
    for p in folder.iterdir():
        if p.is_file():
            with open(p, "rb") as fh:
                os.fsync(fh.fileno())
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def run_job(spec: JobSpec) -> dict[str, Any]:
    """Process one recording; never raises for a bad recording (status ``error``).

    Returns the outcome: ``name``, ``file``, ``status``, ``error``, ``row`` (the summary
    row), ``timing`` (``job_s``: the whole job; ``analysis_s``: the pipeline itself;
    ``fit_s``; ``commit_s``: manifest, fsync and rename), ``kernels_loaded`` (numba
    kernels this job had to load: 0 on a warm worker) and ``worker`` (pid, host, warm-up).
    """
    t0 = time.perf_counter()
    if os.environ.get("PTOID_FAULT_KILL_WORKER") == spec.name:  # fault injection (tests)
        import signal  # kill -9 of this worker, as the OOM killer does it

        os.kill(os.getpid(), signal.SIGKILL)
    k0 = kernel_count()
    out = Path(spec.out)
    final = out / spec.name
    err_file = out / STATE_DIR / ERRORS_DIR / f"{spec.name}.json"
    staging = out / f".{spec.name}.{os.getpid()}-{uuid.uuid4().hex[:8]}.tmp"
    base = {"ptoid_batch": 1, "file": spec.recording, "name": spec.name,
            "content_hash": spec.content_hash, "settings_hash": spec.settings_hash,
            "settings": spec.settings, "job_version": JOB_VERSION,
            "host": socket.gethostname(), "pid": os.getpid()}
    timing: dict[str, float] = {}
    try:
        staging.mkdir(parents=True)
        ta = time.perf_counter()
        row, timing = (_report_job if spec.job == "report" else _internal_job)(spec, staging)
        timing["analysis_s"] = time.perf_counter() - ta
        tc = time.perf_counter()
        row.pop("report", None)
        _relocate(staging, final)
        doc = {**base, "status": "ok", "error": None, "row": clean(row),
               "files": sorted(p.name for p in staging.iterdir()),
               "created_utc": dt.datetime.now(dt.UTC).isoformat(), "timing": timing}
        write_bytes(staging / "manifest.json",
                    json.dumps(doc, indent=1, allow_nan=False).encode(), fsync=False)
        _fsync_tree(staging)
        if os.environ.get("PTOID_FAULT_DISK_FULL") == spec.name:  # fault injection (tests)
            raise OSError(errno.ENOSPC, "No space left on device", str(final))
        swap_in(staging, final)
        err_file.unlink(missing_ok=True)
        timing["commit_s"] = time.perf_counter() - tc
        status, error = "ok", None
    except Exception as exc:
        kept = _keep_finished(staging, out, spec.name) if is_transient(exc) else None
        if kept is None:
            shutil.rmtree(staging, ignore_errors=True)
        status, error = "error", error_message(exc)
        row = {"file": spec.recording}
        doc = {**base, "status": "error", "error": error, "error_type": type(exc).__name__,
               "traceback": traceback.format_exc(limit=8), "row": row,
               "created_utc": dt.datetime.now(dt.UTC).isoformat(),
               "transient": is_transient(exc), "kept": None if kept is None else str(kept)}
        try:
            err_file.parent.mkdir(parents=True, exist_ok=True)
            write_json(err_file, clean(doc))
        except OSError:  # the outcome still carries the error
            pass
    timing["job_s"] = time.perf_counter() - t0
    return {"name": spec.name, "file": spec.recording, "status": status, "error": error,
            "row": clean(row), "timing": timing, "kernels_loaded": kernel_count() - k0,
            "worker": warm_info() or {"pid": os.getpid(), "host": socket.gethostname()}}
