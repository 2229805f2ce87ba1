"""One recording → signal table → fit → rainflow cycles → numbers, composed once.

Every entry point does this job: ``ptoid fit`` and ``ptoid fatigue``, the report, the batch
jobs and their warm-up, ``ptoid regress``. They all call :func:`analyse` (a recording) or
:func:`analyse_table` (an already ingested table), so the defaults live here, in one place:

* the channel map: ``--signals``, else the sidecar ``RECORDING.signals.toml`` beside the
  recording (:func:`pipelines.recordings.sidecar.sidecar_map`); a saved signal table needs none;
* the edges: leading and trailing rows where a channel has not started are dropped before
  the fit (:func:`ident.signal_table.trim_edges`); interior gaps are split, never bridged;
* the fit: :func:`ident.fit.fit` with its defaults (model ``auto``, NaN runs split);
* the fatigue count: ASTM rainflow with half-cycle residue on the whole torque channel,
  NaN runs split, damage-equivalent loads for :data:`DEFAULT_M` at ``n_eq`` = the duration
  in seconds (:func:`fatigue_summary`).
"""

from __future__ import annotations

import logging
import os
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ident.signal_table import trim_edges

if TYPE_CHECKING:
    import pandas as pd

    from ident import fatigue as F
    from ident.result import FitResult
    from pipelines.recordings.ingest import IngestReport
    from sim.driveline import Driveline

LOG = logging.getLogger("ptoid.analyse")

#: Wöhler exponents of the damage-equivalent loads reported by default
DEFAULT_M: tuple[float, ...] = (3.0, 5.0, 8.0)


@dataclass
class FatigueSummary:
    """Rainflow cycles of the torque and their summary (``summary`` is JSON-ready);
    ``gate``: the hysteresis gate the count used, with where it came from (None: a gate
    given by the caller)."""

    cycles: F.Cycles
    summary: dict[str, Any]
    warnings: list[str]
    gate: F.Gate | None = None


@dataclass
class Analysis:
    """What :func:`analyse` found for one recording.

    Attributes
    ----------
    recording : str
        The recording's path.
    table : DataFrame
        The signal table as ingested (SI units, uniform grid).
    ingest : IngestReport or None
        What the ingest did (None for a saved signal table).
    work : DataFrame
        ``table`` without its leading and trailing rows where a channel had not started:
        what the fit used.
    trimmed : (int, int)
        Rows dropped at the start and at the end.
    fit : FitResult or None
        The fit (None when not asked for or when it failed: ``fit_error`` says why).
    fit_error : str or None
        Why there is no fit.
    fatigue : FatigueSummary or None
        The torque's rainflow count (None when not asked for).
    notes : list of str
        Ingest warnings, the trimming, the fit's failure, warnings and notes, and the
        fatigue count's warnings, in that order (the report lists them).
    """

    recording: str
    table: pd.DataFrame
    ingest: IngestReport | None
    work: pd.DataFrame
    trimmed: tuple[int, int]
    fit: FitResult | None = None
    fit_error: str | None = None
    fatigue: FatigueSummary | None = None
    notes: list[str] = field(default_factory=list)


def read(recording: str | os.PathLike[str], signals: Any = None, *,
         required: tuple[str, ...] = ("torque",), uniform: bool = True
         ) -> tuple[pd.DataFrame, IngestReport | None]:
    """The signal table of a recording (with its ingest report) or of a saved table.

    ``signals`` (a path or a :class:`~pipelines.recordings.signals.SignalMap`) maps the channels;
    without it, a recording is read through its sidecar ``RECORDING.signals.toml`` and a
    CSV/Parquet signal table is read as it is (report None), checked for ``time`` and the
    ``required`` channels (on a uniform grid when ``uniform``).
    """
    from pipelines.recordings.ingest import ingest, read_signal_table, recording_kind
    from pipelines.recordings.io.frames import RecordingError
    from pipelines.recordings.session import Session
    from pipelines.recordings.sidecar import sidecar_map

    if isinstance(recording, Session):  # split files: always through a channel map
        signals = signals if signals is not None else recording.sidecar()
        if signals is None:
            from sim.errors import ConfigError

            raise ConfigError(f"{recording}: a session needs a channel map: give --signals "
                              "signals.toml or put FILE.signals.toml beside its first file",
                              field="--signals")
        res = ingest(recording, signals)
        return res.table, res.report
    p = Path(recording)
    if signals is None:
        if not p.exists():
            raise RecordingError(f"{p}: no such file")
        if recording_kind(p) == "table":
            return read_signal_table(p, required=required, uniform=uniform), None
        signals = sidecar_map(p)
        if signals is None:  # read_signal_table says what is missing
            return read_signal_table(p, required=required, uniform=uniform), None
    res = ingest(p, signals)
    return res.table, res.report


def analyse(recording: str | os.PathLike[str], signals: Any = None, *,
            driveline: Driveline | None = None, model: str = "auto", fit: bool = True,
            fatigue: bool = True, raise_fit_errors: bool = False,
            m: tuple[float, ...] = DEFAULT_M, sn: str | os.PathLike[str] | None = None,
            **fit_options: Any) -> Analysis:
    """Read, fit and count one recording with the project's defaults.

    Parameters
    ----------
    recording : path
        CAN/MCAP recording or DAQ/signal table.
    signals : path or SignalMap, optional
        The channel map; default the sidecar ``RECORDING.signals.toml`` (see :func:`read`).
    driveline : Driveline, optional
        Known inertias for the fit.
    model : str
        ``"auto"`` or one of :data:`ident.models.MODELS`.
    fit, fatigue : bool
        Which steps to run.
    raise_fit_errors : bool
        Raise a failed fit's error (``ptoid fit``) instead of recording it in
        ``fit_error`` (report, batch).
    m : tuple of float
        Wöhler exponents of the damage-equivalent loads.
    sn : path, optional
        S-N curve TOML (``ptoid fatigue --sn`` format) for the Miner damage.
    **fit_options
        Passed to :func:`ident.fit.fit` (``params``, ``estimator``, ``operating_point``...).

    Returns
    -------
    Analysis
    """
    t0 = time.perf_counter()
    if fit:  # the fit's imports overlap the reading (a forked reader; pipelines.overlap)
        from pipelines.overlap import read_while_importing

        table, report = read_while_importing(lambda: read(recording, signals))
    else:
        table, report = read(recording, signals)
    LOG.info("read %s: %d rows%s in %.2f s", recording, len(table),
             f" at {report.rate_hz:g} Hz" if report is not None else "",
             time.perf_counter() - t0)
    return analyse_table(table, report, recording=str(recording), driveline=driveline,
                         model=model, fit=fit, fatigue=fatigue,
                         raise_fit_errors=raise_fit_errors, m=m, sn=sn, **fit_options)


def analyse_table(table: pd.DataFrame, report: IngestReport | None = None, *,
                  recording: str = "signal table", driveline: Driveline | None = None,
                  model: str = "auto", fit: bool = True, fatigue: bool = True,
                  raise_fit_errors: bool = False, m: tuple[float, ...] = DEFAULT_M,
                  sn: str | os.PathLike[str] | None = None, **fit_options: Any) -> Analysis:
    """:func:`analyse` on a signal table already read (``report``: its ingest report)."""
    from ident.errors import IdentificationError
    from sim.errors import PtoidError

    notes = [f"ingest: {w}" for w in report.warnings] if report is not None else []
    work, a, b = trim_edges(table)
    if a or b:
        notes.append(f"fit on samples {a}..{len(table) - b - 1}: {a} leading and {b} trailing "
                     "sample(s) where a channel had not started dropped")
    out = Analysis(str(recording), table, report, work, (a, b), notes=notes)
    if report is not None:
        for w in report.warnings:
            LOG.debug("ingest: %s", w)
    if fit:
        from ident.fit import fit as run_fit
        from pipelines.recordings import budget

        t0 = time.perf_counter()
        try:
            mb = budget.current()
            if len(work) > mb.fit_rows:
                raise mb.refuse(recording, f"fitting {len(work):,} rows", f"{mb.fit_rows:,} "
                                "rows", "fit a shorter span or at a lower [resample] rate_hz, "
                                "or raise the budget")
            out.fit = run_fit(work, model, driveline=driveline, **fit_options)
            LOG.info("fit: %s in %.2f s (%s)", out.fit.model, time.perf_counter() - t0,
                     ", ".join(f"{k} {v:.2f} s" for k, v in out.fit.timing_s.items()))
        except (IdentificationError, PtoidError) as exc:
            if raise_fit_errors:
                raise
            out.fit_error = str(exc)
            notes.append(f"fit: {exc}")
        res = out.fit
        if res is not None:
            res.trimmed_samples += a + b  # the rows dropped here count as the fit's
            if not res.success:
                notes.append(f"fit did not converge or is unidentifiable: {res.message}")
            notes += [f"fit unreliable: {w}" for w in res.warnings if res.success]
            notes += [f"fit: {n}" for n in res.notes]
    if fatigue:
        t0 = time.perf_counter()
        out.fatigue = fatigue_summary(table, m=tuple(m),
                                      sn=None if sn is None else os.fspath(sn))
        notes += out.fatigue.warnings
        LOG.info("fatigue: %g cycles in %.2f s", out.fatigue.summary["total_count"],
                 time.perf_counter() - t0)
    return out


def fit_row(fit: FitResult | None, data_estimate: dict[str, Any] | None = None,
            **front: Any) -> dict[str, Any]:
    """The fit as one flat summary row (``ptoid batch``'s ``summary.csv``): the ``front``
    columns first, then model, estimator, success, message, fit %, ``param_<name>`` with
    its stderr and 95 % interval, and the natural frequencies (model, operating point,
    data; ``data_estimate`` default the fit's own)."""
    f = fit
    d = dict(f.data_estimate if f is not None else {}) if data_estimate is None \
        else data_estimate
    row: dict[str, Any] = dict(front)
    row.update({
        "model": f.model if f else None, "estimator": f.estimator if f else None,
        "success": bool(f.success) if f else False,
        "message": f.message if f else None,
        "fit_percent": next(iter(f.fit_percent.values()), None) if f else None})
    if f is not None:
        for name, p in f.parameters.items():
            row[f"param_{name}"] = p.value
            row[f"param_{name}_stderr"] = p.stderr
            row[f"param_{name}_ci_low"] = p.ci95[0] if p.ci95 else None
            row[f"param_{name}_ci_high"] = p.ci95[1] if p.ci95 else None
    nf = f.natural_frequencies if f else []
    zr = f.damping_ratios if f else []
    row.update({"fn_model_hz": nf[0] if nf else None, "zeta_model": zr[0] if zr else None,
                "fn_effective_hz": f.effective_resonance if f else None,
                "fn_data_hz": d.get("natural_frequency_hz"),
                "zeta_data": d.get("damping_ratio"), "data_method": d.get("method")})
    return row


def fatigue_summary(table: pd.DataFrame, *, channel: str = "torque",
                    m: tuple[float, ...] = DEFAULT_M, sn: str | None = None,
                    bins: int = 32, hysteresis: float | str = "auto") -> FatigueSummary:
    """Rainflow-count ``channel`` (ASTM, half residue, NaN runs split) with the DEL at
    ``n_eq`` = duration in s (1 Hz DEL, as ``ptoid fatigue``) and, given an S-N curve TOML
    (``ptoid fatigue --sn`` format), Miner damage.

    ``hysteresis``: the gate in N·m, or ``"auto"`` (default) for the channel's own noise
    gate (:func:`ident.fatigue.noise_gate`: 6 × its measured noise SD, at least twice its
    resolution); 0 counts every reversal.
    """
    from ident import fatigue as F
    from pipelines.fatigue_files import load_sn_curve, miner_damage_of
    from pipelines.recordings.session import count_mask, file_chunks

    torque = table[channel].to_numpy(dtype=float)
    time = table["time"].to_numpy(dtype=float)
    gate = F.noise_gate(torque) if hysteresis == "auto" else None
    h = gate.hysteresis if gate is not None else float(hysteresis)
    notes: list[str] = []
    keep = count_mask(table, channel)  # a session: one history across its files
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", F.FatigueWarning)
        if keep is None:
            cycles = F.rainflow(torque, time, method="astm", residue="half",
                                nan_policy="split", hysteresis=h)
        else:  # the streaming counter fed file by file: the residue carries across files
            counter = F.RainflowCounter("astm", "half", h, "split")
            for rows in file_chunks(table, keep):
                counter.process(torque[rows], time[rows])
            cycles = counter.result()
    notes += [f"fatigue: {w.message}" for w in caught if issubclass(w.category,
                                                                    F.FatigueWarning)]
    duration = float(time[-1] - time[0]) if time.size > 1 else 0.0
    neq = duration if duration > 0 else float(max(torque.size, 1))
    dels = np.atleast_1d(F.damage_equivalent_load(cycles, list(m), neq)) if len(cycles) \
        else np.zeros(len(m))
    out: dict[str, Any] = {
        "channel": channel, "unit": "N*m", "method": "astm", "residue_policy": "half",
        "nan_policy": "split", "n_samples": int(torque.size), "duration_s": duration,
        "hysteresis_Nm": h,
        "gate": gate.to_dict() if gate is not None else None,
        "gate_note": gate.describe() if gate is not None else f"hysteresis gate {h:g} N·m "
        "(given)",
        "n_cycle_records": len(cycles), "total_count": float(cycles.total_count),
        "max_range_Nm": float(cycles.range.max()) if len(cycles) else 0.0,
        "del": {"n_eq": neq, "ranges": True,
                "values_Nm": {f"m={mm:g}": float(v) for mm, v in zip(m, dels, strict=True)}},
        "residue": cycles.residue.to_dict() if cycles.residue is not None else None,
        "range_histogram": F.range_histogram(cycles, nbins=bins).to_dict() if len(cycles)
        else None,
        "damage": None,
    }
    if sn is not None:
        curve, dmg = load_sn_curve(sn)
        out["damage"] = miner_damage_of(cycles, curve, dmg, str(sn))
        out["sn_curve"] = str(sn)
    return FatigueSummary(cycles, out, notes, gate)
