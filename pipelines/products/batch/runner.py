"""``run_batch``: many recordings → one report folder each, a summary, resumable.

Order of a run: check the output folder and take its lock; list the inputs; sweep what a
killed run left (``*.tmp``); hash every recording's content and the settings; skip those
whose manifest (or error document) matches both; submit the rest to the executor; as each
finishes, show progress; finally rebuild the summary from the per-recording files — so the
summary of a resumed run is the same as that of an uninterrupted one.
"""

from __future__ import annotations

import os
import sys
import time
from concurrent.futures import Future, as_completed
from concurrent.futures import ThreadPoolExecutor as _Threads
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import pandas as pd

from pipelines.products.batch.executors import open_backend
from pipelines.products.batch.files import (
    STATE_DIR,
    TOP_FILES,
    BatchError,
    claim,
    file_hash,
    read_json,
    record_written,
    run_lock,
    sweep,
    text_hash,
)
from pipelines.products.batch.inputs import discover, folder_names, sidecar_map
from pipelines.products.batch.job import (
    ERRORS_DIR,
    JOB_VERSION,
    JobSpec,
    commit_pending,
    report_available,
    run_job,
)
from pipelines.products.batch.progress import Progress
from pipelines.products.batch.summary import build_table, write_summary


@dataclass
class BatchResult:
    """What a batch did.

    ``summary``: the summary table (one row per input recording); ``processed``, ``skipped``,
    ``failed``: names; ``outcomes``: what each job of this run returned (timings, worker,
    numba kernels loaded); ``warm``: the workers' warm-up records; ``wall_s``: the run's
    wall time (``jobs_s``: from the first submission to the last result).
    """

    out: Path
    summary: pd.DataFrame
    processed: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)
    outcomes: list[dict[str, Any]] = field(default_factory=list)
    warm: list[dict[str, Any]] = field(default_factory=list)
    backend: str = ""
    wall_s: float = 0.0
    jobs_s: float = 0.0
    swept: int = 0
    message: str | None = None

    @property
    def ok(self) -> bool:
        """Every recording succeeded."""
        return not self.failed


def _lost(s: JobSpec, error: str) -> dict[str, Any]:
    return {"name": s.name, "file": s.recording, "status": "error", "error": error,
            "row": {}, "timing": {}}


def _alone(s: JobSpec, warm_args: tuple[Any, ...]) -> dict[str, Any]:
    """Run one job in a fresh one-worker process pool (after a worker died)."""
    with open_backend(workers=1, warm_args=warm_args, max_workers_needed=1) as be:
        try:
            return dict(be.executor.submit(run_job, s).result())
        except BrokenProcessPool:
            return _lost(s, "the worker process died while analysing this recording (killed "
                            "by the system, e.g. out of memory, or crashed); the other "
                            "recordings went on")
        except Exception as exc:  # noqa: BLE001 - reported as this recording's error
            return _lost(s, f"worker failed: {type(exc).__name__}: {exc}")


def _prepare_out(out: Path) -> Path:
    if out.exists() and not out.is_dir():
        raise BatchError(f"output folder {out} is a file, not a folder; give another --out")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise BatchError(f"output folder {out}: a parent is a file, not a folder") from None
    except OSError as exc:
        raise BatchError(f"cannot create output folder {out}: {exc.strerror or exc}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise BatchError(f"output folder {out} is not writable")
    return out.resolve()


#: file hashes of the maps, DBCs, drivelines and S-N curves of the current run (cleared by
#: every run_batch: a long-lived process sees files edited between runs)
_HASHES: dict[str, str] = {}


def _hash_cached(path: str) -> str:
    if path not in _HASHES:
        _HASHES[path] = file_hash(path)
    return _HASHES[path]


def _map_fingerprint(path: Path) -> dict[str, Any]:
    """Hash of the map and of the DBC files it names (a changed DBC redoes the batch)."""
    from pipelines.recordings.signals import load_signal_map

    smap = load_signal_map(path)
    dbcs = sorted({*smap.dbc, *(d for v in smap.dbc_per_bus.values() for d in v)})
    return {"signals": _hash_cached(str(path)),
            "dbc": {Path(d).name: _hash_cached(d) if Path(d).is_file() else "missing"
                    for d in dbcs}}


def _settings(model: str, driveline: str | None, sn: str | None, job: str
              ) -> dict[str, Any]:
    s: dict[str, Any] = {"job": job, "job_version": JOB_VERSION, "model": model}
    if driveline:
        p = Path(driveline)
        s["driveline"] = _hash_cached(str(p)) if p.is_file() else f"preset:{driveline}"
    if sn:
        s["sn"] = _hash_cached(sn)
    return s


def _samples(specs: list[JobSpec]) -> list[tuple[str, str]]:
    """The smallest recording of each kind (suffix): what the workers warm up on."""
    best: dict[str, tuple[int, JobSpec]] = {}
    for s in specs:
        suf = Path(s.recording).suffix.lower()
        size = Path(s.recording).stat().st_size
        if suf not in best or size < best[suf][0]:
            best[suf] = (size, s)
    return [(s.recording, s.signals) for _, s in sorted(best.values(), key=lambda x: x[0])][:3]


def _record(out: Path, name: str) -> dict[str, Any] | None:
    m = read_json(out / name / "manifest.json")
    if isinstance(m, dict) and m.get("status") == "ok":
        return m
    return None


def _error_doc(out: Path, name: str) -> dict[str, Any] | None:
    e = read_json(out / STATE_DIR / ERRORS_DIR / f"{name}.json")
    return e if isinstance(e, dict) else None


def _matches(doc: dict[str, Any] | None, spec: JobSpec) -> bool:
    """Whether a manifest / error document is of this file content and these settings."""
    return (doc is not None and doc.get("content_hash") == spec.content_hash
            and doc.get("settings_hash") == spec.settings_hash
            and doc.get("file") == spec.recording)


def run_batch(inputs: list[str] | list[Path], *, out: str | os.PathLike[str],
              signals: str | os.PathLike[str] | None = None, workers: int | None = None,
              scheduler: str | None = None, dask_local: int | None = None,
              driveline: str | None = None, model: str = "auto", sn: str | None = None,
              job: str = "auto", force: bool = False, retry_failed: bool = False,
              progress: bool = True, stream: TextIO | None = None,
              html: bool = True,
              tls: tuple[str | None, str | None, str | None] = (None, None, None),
              timezone: str | None = None) -> BatchResult:
    """Process recordings into ``out``: one report folder each plus the summary.

    Parameters
    ----------
    inputs : list of path or glob
        Recordings, folders (their recordings) and glob patterns.
    out : path
        Output folder (created).
    signals : path, optional
        One channel map for every recording; default: each recording's sidecar
        ``RECORDING.signals.toml``.
    workers : int, optional
        Local process-pool size (default: the CPU count; 0: in this process).
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://host:8786``): run there (``out`` and the
        recordings must be on storage every worker sees, under the same paths).
    dask_local : int, optional
        Start a Dask ``LocalCluster`` with this many worker processes.
    tls : (str, str, str)
        ``--tls-ca``, ``--tls-cert``, ``--tls-key`` for a ``tls://`` scheduler (PEM files;
        encryption then required).
    driveline, model, sn :
        As ``ptoid report`` (``--driveline``, ``--model``, ``--sn``).
    timezone : str, optional
        IANA zone of the logging PC (``--timezone``): overrides every map's ``[recording]
        timezone``; part of the settings (a result of another zone is redone).
    job : {"auto", "report", "internal"}
        ``report``: :func:`pipelines.products.report.make_report`; ``internal``: ingest → fit →
        fatigue → result.json without figures; ``auto``: report if available.
    force : bool
        Redo every recording, even unchanged ones.
    retry_failed : bool
        Redo recordings whose previous attempt failed with the same content and settings
        (by default a deterministic failure is not retried).
    progress : bool
        Show the progress bar (on ``stream``, default stderr).

    Raises
    ------
    BatchError
        Bad inputs, output folder, map or scheduler — before any recording is touched.
    """
    _HASHES.clear()  # hashes hold for one run: a map or DBC edited in between counts
    t_start = time.perf_counter()
    stream = stream if stream is not None else sys.stderr
    out_p = _prepare_out(Path(out))
    if job == "auto":
        job = "report" if report_available() else "internal"
    if job not in ("report", "internal"):
        raise BatchError(f"unknown job {job!r}; choose auto, report or internal")
    if job == "report" and not report_available():
        raise BatchError("the report job needs pipelines.products.report, which is not installed")
    if workers is not None and workers < 0:
        raise BatchError("--workers must be 0 (in this process) or more")
    from ident.models import MODELS

    if model != "auto" and model not in MODELS:
        raise BatchError(f"unknown model {model!r}; choose auto or one of {', '.join(MODELS)}")
    if driveline:
        from pipelines.config import load_config

        load_config(driveline)  # a bad driveline file is a usage error, before any work
    if scheduler or any(tls):  # usage errors before any recording is touched
        from pipelines.products.batch.executors import check_scheduler_address, tls_security

        if any(tls) and not scheduler:
            raise BatchError("--tls-ca/--tls-cert/--tls-key go with --scheduler "
                             "tls://host:port")
        assert scheduler is not None
        check_scheduler_address(scheduler)
        tls_security(scheduler, tls)
    paths = discover(list(inputs), exclude=out_p)
    sig_fp: dict[str, dict[str, Any]] = {}
    fixed_map = None
    if signals is not None:
        fixed_map = Path(signals).resolve()
        if not fixed_map.is_file():
            raise BatchError(f"signals map {signals}: no such file")
        sig_fp[str(fixed_map)] = _map_fingerprint(fixed_map)  # ConfigError: usage error
    base_settings = _settings(model, driveline, sn, job)
    if timezone is not None:  # part of the settings: a result of another zone is redone
        from pipelines.recordings.timezones import check_zone

        base_settings["timezone"] = check_zone(timezone)
    names = folder_names(paths)

    claim(out_p, adopt=force)  # a folder of a user's files: refused before any write
    with run_lock(out_p):
        swept = sweep(out_p)
        (out_p / STATE_DIR / ERRORS_DIR).mkdir(parents=True, exist_ok=True)
        specs: list[JobSpec] = []
        early: dict[str, dict[str, Any]] = {}  # failed before a job could run
        skipped: list[str] = []

        def hash_one(p: Path) -> tuple[Path, str | BaseException]:
            try:
                return p, file_hash(p)
            except OSError as exc:
                return p, exc

        with _Threads(max_workers=4) as pool:
            hashes = dict(pool.map(hash_one, paths))
        for p in paths:
            name = names[p]
            h = hashes[p]
            if isinstance(h, BaseException):
                early[name] = {"name": name, "file": str(p), "status": "error",
                               "error": f"cannot read {p}: {getattr(h, 'strerror', h) or h}"}
                continue
            smap = fixed_map or sidecar_map(p)
            if smap is None:
                early[name] = {"name": name, "file": str(p), "content_hash": h,
                               "status": "error",
                               "error": f"no channel map for {p.name}: give --signals MAP or "
                                        f"put {p.name}.signals.toml next to it"}
                continue
            if str(smap) not in sig_fp:
                try:
                    sig_fp[str(smap)] = _map_fingerprint(smap)
                except Exception as exc:  # a broken sidecar fails that recording only
                    early[name] = {"name": name, "file": str(p), "content_hash": h,
                                   "status": "error", "error": str(exc)}
                    continue
            settings = {**base_settings, "map": sig_fp[str(smap)]}
            sh = text_hash(settings)
            spec = JobSpec(str(p), name, str(out_p), str(smap), h, sh, settings, model,
                           driveline, sn, job, timezone)
            if commit_pending(out_p, name, h, sh, str(p)):
                skipped.append(name)  # finished before; only its final write had failed
                continue
            if not force:
                m = _record(out_p, name)
                e = _error_doc(out_p, name)
                if _matches(m, spec) and not (_matches(e, spec) and e is not None and m is not None
                                              and e.get("created_utc", "") >
                                              m.get("created_utc", "")):
                    skipped.append(name)
                    continue
                if _matches(e, spec) and not retry_failed and not (e or {}).get("transient"):
                    skipped.append(name)  # a disk that was full is no reason to skip
                    continue
            specs.append(spec)

        prog = Progress(len(paths), skipped=len(skipped) + len(early), stream=stream,
                        enabled=progress)
        result = BatchResult(out_p, pd.DataFrame(), skipped=skipped, swept=len(swept))
        for name, doc in early.items():
            result.failed.append(name)
            if progress:
                stream.write(f"failed: {name}: {doc['error']}\n")
        live: dict[str, dict[str, Any]] = {}
        t_jobs = time.perf_counter()
        if specs:
            warm_args = (model, _samples(specs), driveline, job)
            with open_backend(workers=workers, scheduler=scheduler, dask_local=dask_local,
                              tls=tls,
                              warm_args=warm_args, max_workers_needed=len(specs)) as be:
                result.backend = be.description
                result.warm = list(be.warm)
                prog.start()
                futs: dict[Future[Any], JobSpec] = {be.executor.submit(run_job, s): s
                                                    for s in specs}
                broken: list[JobSpec] = []  # in the pool when a worker process died
                try:
                    for f in as_completed(futs):
                        s = futs[f]
                        try:
                            o = f.result()
                        except BrokenProcessPool:
                            broken.append(s)
                            continue
                        except Exception as exc:  # worker lost: not persisted, retried later
                            o = _lost(s, f"worker failed: {type(exc).__name__}: {exc}")
                            live[s.name] = {**o, "content_hash": s.content_hash}
                        result.outcomes.append(o)
                        result.processed.append(s.name)
                        prog.update(o["status"] == "ok", s.name, o.get("error"))
                    # a dead worker (the OOM killer, a crash) breaks the whole pool: every
                    # recording it held is run again alone, in a fresh one-worker pool, so
                    # that only the one that kills its worker fails, and is named
                    for s in broken:
                        o = _alone(s, warm_args)
                        if o["status"] != "ok":
                            live[s.name] = {**o, "content_hash": s.content_hash}
                        result.outcomes.append(o)
                        result.processed.append(s.name)
                        prog.update(o["status"] == "ok", s.name, o.get("error"))
                finally:
                    prog.close()
            if not result.warm:
                seen = {}
                for o in result.outcomes:
                    w = o.get("worker") or {}
                    if w.get("pid") is not None:
                        seen[(w.get("host"), w["pid"])] = w
                result.warm = list(seen.values())
        result.jobs_s = time.perf_counter() - t_jobs

        # the summary, from what is on disk (plus what never got a file)
        records = []
        for p in paths:
            name = names[p]
            if name in early:
                records.append(early[name])
                continue
            if name in live:
                records.append(live[name])
                continue
            m, e = _record(out_p, name), _error_doc(out_p, name)
            if e is not None and (m is None or e.get("created_utc", "") >
                                  m.get("created_utc", "")):
                records.append(e)
            elif m is not None:
                records.append({**m, "folder": name})
            else:
                records.append({"name": name, "file": str(p), "status": "error",
                                "error": "no result (the job did not finish)"})
        df = build_table(records)
        result.summary = df
        result.failed = [str(n) for n in df.loc[df["status"] != "ok", "name"]]
        if len(df) and not (df["status"] == "ok").any() and fixed_map is not None:
            errs = df["error"].dropna().astype(str).tolist()
            result.message = (f"the signals map {signals} matched none of the {len(df)} "
                              f"recording(s); first error: {errs[0] if errs else '?'}")
            # the summary of an earlier good run is kept: nothing is lost
            if not (out_p / "summary.parquet").exists():
                write_summary(out_p, df, html_page=html)
                record_written(out_p, list(TOP_FILES))
        else:
            write_summary(out_p, df, html_page=html)
            record_written(out_p, list(TOP_FILES))
    result.wall_s = time.perf_counter() - t_start
    return result
