"""``make_report``: ingest → fit → fatigue of one recording, written as a report folder.

Files in ``out_dir`` (each written atomically: temporary name, then rename):

``signals.parquet``
    The canonical signal table as ingested (``time`` s, channels in SI, ``valid_*`` flags);
    ``ptoid fit signals.parquet`` re-fits it without the channel map.
``cycles.csv``
    One row per rainflow cycle of the shaft torque (``from``, ``to``, ``range``, ``mean``,
    ``amplitude`` N·m, ``count``, indices, times, ...).
``report.html``
    The readable report: key numbers and every figure embedded; opens from disk.
``result.json``
    Fit, fatigue, fleet and ingest results. Written last: its presence means the report is
    complete.
"""

from __future__ import annotations

import datetime as dt
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ident.errors import IdentificationError
from ident.result import FitResult
from pipelines.analyse import DEFAULT_M
from pipelines.jsonable import jsonable
from pipelines.plots import report as G
from pipelines.products.report import analysis as A
from pipelines.products.report import diagnostics as D
from pipelines.products.report import html as H
from pipelines.products.report import io as W
from pipelines.products.report import readable as R
from pipelines.recordings.ingest import IngestReport, ingest
from sim.config import DrivelineConfig
from sim.driveline import Driveline
from sim.errors import PtoidError
from sim.units import RAD_S_TO_RPM

FILES = ("report.html", "result.json", "cycles.csv", "signals.parquet")
DrivelineSpec = str | os.PathLike[str] | DrivelineConfig | Driveline | None


class ReportError(PtoidError):
    """The report cannot be made (unreadable recording, unusable output folder)."""




@dataclass
class ReportResult:
    """What :func:`make_report` produced.

    Attributes
    ----------
    recording : str
        The recording's path.
    out_dir : Path
        The report folder.
    files : dict of str → Path
        ``report.html``, ``result.json``, ``cycles.csv``, ``signals.parquet``.
    ingest : IngestReport
        What the ingest step did.
    fit : FitResult or None
        The identification (None when it failed; see ``fit_error``).
    fit_error : str or None
        Why there is no fit.
    fatigue : dict
        The fatigue summary (as in ``result.json``).
    fleet : dict or None
        The fleet band and interference diagram (as in ``result.json``).
    notes : list of str
        Ingest warnings and everything the report had to leave out or assume.
    model_requested : str
        The ``model`` argument.
    figures : list of str
        Ids of the embedded figures.
    """

    recording: str
    out_dir: Path
    files: dict[str, Path]
    ingest: IngestReport
    fit: FitResult | None
    fit_error: str | None
    fatigue: dict[str, Any]
    fleet: dict[str, Any] | None
    notes: list[str] = field(default_factory=list)
    model_requested: str = "auto"
    figures: list[str] = field(default_factory=list)
    data_estimate: dict[str, Any] = field(default_factory=dict)
    events: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """The fit converged and passed its identifiability checks."""
        return self.fit is not None and self.fit.success

    def summary_row(self) -> dict[str, Any]:
        """One flat row for a batch summary (scalars only; missing values are None).

        Columns: ``file``, ``report``, ``model_requested``, ``model``, ``estimator``,
        ``success``, ``fit_error``, ``message``, ``fit_percent`` (first fitted channel),
        ``param_<name>``, ``param_<name>_stderr``, ``param_<name>_ci_low``,
        ``param_<name>_ci_high`` for every fitted parameter (SI units), ``fn_model_hz``,
        ``zeta_model``, ``fn_effective_hz``, ``fn_data_hz``, ``zeta_data``,
        ``data_method``, ``disengaged_share``, ``disengaged_events``, ``slipping_share``,
        ``slipping_events``, ``duration_s``, ``samples``, ``rate_hz``, ``cycles_total``,
        ``cycle_records``, ``max_range_Nm``, ``del_m<m>_Nm`` per Wöhler exponent,
        ``damage`` (None without an S-N curve), ``fleet_low_hz``, ``fleet_high_hz``,
        ``fleet_flagged``, ``n_warnings``.
        """
        from pipelines.analyse import fit_row

        row = fit_row(self.fit, self.data_estimate, file=self.recording,
                      report=str(self.files.get("report.html", "")),
                      model_requested=self.model_requested)
        row["fit_error"] = self.fit_error
        row.update({
            "disengaged_share": self.events.get("disengaged", {}).get("share"),
            "disengaged_events": self.events.get("disengaged", {}).get("events"),
            "slipping_share": self.events.get("slipping", {}).get("share"),
            "slipping_events": self.events.get("slipping", {}).get("events"),
            "duration_s": self.fatigue.get("duration_s"), "samples": self.ingest.samples,
            "rate_hz": self.ingest.rate_hz,
            "cycles_total": self.fatigue.get("total_count"),
            "cycle_records": self.fatigue.get("n_cycle_records"),
            "max_range_Nm": self.fatigue.get("max_range_Nm"),
        })
        for key, v in self.fatigue.get("del", {}).get("values_Nm", {}).items():
            row[f"del_{key.replace('=', '')}_Nm"] = v
        dmg = self.fatigue.get("damage")
        row["damage"] = dmg.get("total") if dmg else None
        band = (self.fleet or {}).get("band", {}).get("modes", [])
        row["fleet_low_hz"] = band[0]["low_hz"] if band else None
        row["fleet_high_hz"] = band[0]["high_hz"] if band else None
        row["fleet_flagged"] = len(self.fleet["flagged"]) if self.fleet else None
        row["n_warnings"] = len(self.notes)
        return {k: jsonable(v) for k, v in row.items()}

    def key_numbers(self) -> str:
        """A few readable lines: model, parameters, natural frequencies, cycles, DEL."""
        f = self.fit
        state = ("" if f is None else "NOT converged" if not f.success
                 else "converged" if f.reliable else "converged, UNRELIABLE")
        lines = [f"{Path(self.recording).name}: "
                 + (f"model {f.model} ({f.estimator}), {state}" if f
                    else f"no fit ({self.fit_error})")]
        if f is not None:
            ps = []
            for p in f.parameters.values():
                if p.name.startswith("twist_") or not p.vary:
                    continue
                ci = f" [{p.ci95[0]:.4g}, {p.ci95[1]:.4g}]" if p.ci95 else ""
                ps.append(f"{p.name} = {p.value:.4g}{ci} {p.unit}".rstrip())
            lines.append("  " + "; ".join(ps))
            fn = f"{f.natural_frequencies[0]:.3g} Hz" if f.natural_frequencies else "—"
            dfn = self.data_estimate.get("natural_frequency_hz")
            lines.append(f"  natural frequency: model {fn}, data "
                         + (f"{dfn:.3g} Hz" if isinstance(dfn, float) else "—"))
        fz = self.fatigue
        dels = ", ".join(f"{k}: {v:.4g} N·m" for k, v in fz["del"]["values_Nm"].items())
        lines.append(f"  {fz['total_count']:g} cycles, max range {fz['max_range_Nm']:.4g} N·m, "
                     f"DEL {dels}" + (f", damage {fz['damage']['total']:.3g}"
                                      if fz.get("damage") else ""))
        lines.append(f"  report: {self.files['report.html']}")
        return "\n".join(lines)


def _prepare_out(out_dir: str | os.PathLike[str]) -> Path:
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ReportError(f"output folder {out} is a file, not a folder; give another --out")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise ReportError(f"output folder {out}: a parent is a file, not a folder") from None
    except OSError as exc:
        raise ReportError(f"cannot create output folder {out}: {exc.strerror or exc}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise ReportError(f"output folder {out} is not writable")
    return out


def _config(spec: DrivelineSpec) -> tuple[DrivelineConfig | None, Driveline | None]:
    if spec is None:
        return None, None
    if isinstance(spec, DrivelineConfig):
        return spec, spec.driveline
    if isinstance(spec, Driveline):
        return None, spec
    from pipelines.config import load_config

    cfg = load_config(spec)
    return cfg, cfg.driveline


def _read(recording: str | os.PathLike[str], signals: Any) -> Any:
    from pipelines.recordings.session import Session

    if isinstance(recording, Session):  # split files (pipelines.recordings.session)
        return ingest(recording, signals)
    p = Path(recording)
    if not p.exists():
        raise ReportError(f"recording {p}: no such file")
    if p.is_dir():
        raise ReportError(f"recording {p} is a folder, expected a recording file")
    try:
        with open(p, "rb") as fh:
            fh.read(1)
    except OSError as exc:
        raise ReportError(f"recording {p}: cannot read: {exc.strerror or exc}") from None
    try:
        return ingest(p, signals)
    except PtoidError:
        raise
    except (OSError, ValueError, EOFError) as exc:
        raise ReportError(f"recording {p}: cannot read ({type(exc).__name__}: {exc})"
                          ) from None


def make_report(recording: str | os.PathLike[str], signals: Any,
                out_dir: str | os.PathLike[str], *, driveline: DrivelineSpec = None,
                model: str = "auto", sn: str | os.PathLike[str] | None = None,
                m: tuple[float, ...] = DEFAULT_M, operating_point: bool = True
                ) -> ReportResult:
    """Ingest, fit and count one recording and write its report folder.

    Parameters
    ----------
    recording : path
        CAN/MCAP recording or DAQ table.
    signals : path or SignalMap
        The channel map (``signals.toml``).
    out_dir : path
        Report folder (created; existing report files are replaced atomically).
    driveline : path, preset name, DrivelineConfig or Driveline, optional
        Known inertias for the fit and, if it has a ``[fleet]`` table, the fleet band.
    model : str
        ``"auto"`` (BIC selection) or one model of :data:`ident.models.MODELS`.
    sn : path, optional
        S-N curve TOML (``ptoid fatigue --sn`` format) for the Miner damage.
    m : tuple of float
        Wöhler exponents of the damage-equivalent loads.
    operating_point : bool
        Compute the non-linear effective resonance (a stepped-sine sweep).

    Returns
    -------
    ReportResult

    Raises
    ------
    ReportError, PtoidError
        Unreadable recording or map, unusable output folder or driveline file (one-line
        messages). A failed *fit* does not raise: the report is written with the reason.
    """
    from pipelines.analyse import analyse_table

    out = _prepare_out(out_dir)
    cfg, dl = _config(driveline)
    ing = _read(recording, signals)
    table: pd.DataFrame = ing.table
    if len(table) == 0 or "torque" not in table.columns:
        raise ReportError(f"recording {recording}: the map gives no torque channel; "
                          "map 'torque' in the signals file")
    an = analyse_table(table, ing.report, recording=str(recording), driveline=dl,
                       model=model, m=tuple(m), sn=sn, operating_point=operating_point)
    work, fit, fit_error, notes = an.work, an.fit, an.fit_error, an.notes
    assert an.fatigue is not None
    fz = an.fatigue

    figs: list[tuple[str, str, bytes]] = []  # (id, caption, png)
    try:
        trace = A.model_trace(work, fit)
    except (IdentificationError, PtoidError) as exc:
        notes.append(f"twist: {exc}")
        tt = work["time"].to_numpy(dtype=float)
        nn = np.full(tt.size, np.nan)
        none = np.zeros(tt.size, dtype=bool)
        trace = A.ModelTrace(tt, work["torque"].to_numpy(dtype=float), nn, nn, none, none)
    figs.append(("time", "Time traces: torque, speeds, twist; overrun (out of contact) and "
                 "slip periods of the fitted model shaded", G.time_traces(table, trace)))
    if np.isfinite(trace.twist).any():
        figs.append(("characteristic", "Torque against twist with the fitted static "
                     "characteristic T(y, ẏ = 0)", G.characteristic(trace,
                                                                     fit.model if fit else "")))
    events = _events(fit, trace)
    md = A.model_driveline(fit, dl) if fit is not None else None
    sp = A.spectra(work, md)
    if sp.error:
        notes.append(f"data frequency response: {sp.error}")
    if sp.fallback:
        notes.append("data frequency response: the output-only spectrum is shown ("
                     f"{sp.fallback})")
    figs.append(("frf", "Frequency response: data ("
                 + ("H1 load torque → shaft torque" if sp.kind == "H1"
                    else "output-only twist-rate spectrum") + ") and the fitted linear model",
                 G.frequency_response(sp)))
    try:
        fd_or = A.fleet_diagram(fit, cfg, dl, work)
    except PtoidError as exc:
        fd_or = f"fleet band: {exc}"
    fd = fd_or if isinstance(fd_or, A.FleetDiagram) else None
    if fd is None:
        notes.append(f"fleet band / interference diagram not drawn: {fd_or}")
    model_fn = fit.natural_frequencies[0] if fit and fit.natural_frequencies else None
    data_est = dict(fit.data_estimate) if fit is not None else {}
    if "natural_frequency_hz" not in data_est and not sp.error and math.isfinite(sp.data_fn):
        # the fit's estimate failed (or there is no fit): the report's spectrum's estimate
        data_est = {"method": sp.kind, "natural_frequency_hz": sp.data_fn,
                    "damping_ratio": sp.data_zeta,
                    "note": "from the report's spectrum" + (
                        f"; the fit's estimate failed: {fit.data_estimate['error']}"
                        if fit is not None and "error" in fit.data_estimate else "")}
    dfn = data_est.get("natural_frequency_hz")
    figs.append(("natural-frequency", "Natural frequency: fitted model (95 % interval from "
                 "k, c and the inertias), model at the operating point and data, against the "
                 "tractor-fleet band",
                 G.natural_frequency(fd, model_fn, _fn_interval(fit, model_fn),
                                     dfn if isinstance(dfn, float) else None,
                                     fit.effective_resonance if fit else None)))
    if fd is not None:
        figs.append(("interference", f"Interference diagram at the recording's speed "
                     f"({fd.source})", G.interference(
                         fd, f"{Path(recording).name}: interference diagram")))
    if len(fz.cycles):
        figs.append(("fatigue", "Rainflow range histogram, from-to matrix and level "
                     "crossings of the shaft torque", G.fatigue(fz.cycles)))
    else:
        notes.append("fatigue: no cycles counted (constant torque)")

    res = ReportResult(recording=str(recording), out_dir=out,
                       files={n: out / n for n in FILES}, ingest=ing.report, fit=fit,
                       fit_error=fit_error, fatigue=fz.summary,
                       fleet=_fleet_dict(fd), notes=notes, model_requested=model,
                       figures=[f[0] for f in figs], data_estimate=dict(data_est),
                       events=events)
    doc = jsonable({
        "ptoid_report": 1, "created_utc": dt.datetime.now(dt.UTC).isoformat(),
        "recording": str(recording), "signals": str(getattr(signals, "source", signals)),
        "driveline": None if driveline is None else (
            cfg.source if cfg else getattr(dl, "name", str(driveline))),
        "model_requested": model,
        "fit": fit.to_dict() if fit else None, "fit_error": fit_error,
        "fatigue": fz.summary, "fleet": res.fleet, "ingest": ing.report.to_dict(),
        "events": events, "notes": notes, "figures": res.figures,
        "summary": res.summary_row(),
        "files": list(FILES),
    })
    W.write_parquet(out / "signals.parquet", table)
    W.write_csv(out / "cycles.csv", fz.cycles.to_frame())
    W.write_text(out / "report.html", _html(res, figs, cfg, dl, sp))
    W.write_text(out / "result.json", json.dumps(doc, indent=1, allow_nan=False))
    return res


def _events(fit: FitResult | None, trace: A.ModelTrace) -> dict[str, dict[str, Any]]:
    """Overrun and slip statistics: the fit's own, else the fitted model replayed on the
    record by the report (:func:`analysis.model_trace`), for models with those states."""
    from ident.models import candidate
    from ident.result import EventStats

    out: dict[str, dict[str, Any]] = {}
    if fit is None:
        return out
    cand = candidate(fit.model)
    for name, st, mask, has in (
            ("disengaged", fit.disengaged, trace.disengaged, cand.opens),
            ("slipping", fit.slipping, trace.slipping, cand.slip)):
        if st is not None:
            out[name] = {**st.to_dict(), "source": fit.estimator}
        elif has and mask.size:
            out[name] = {**EventStats.from_mask(mask).to_dict(), "source": "report"}
    return out


def _fn_interval(fit: FitResult | None, fn: float | None) -> tuple[float, float] | None:
    """95 % interval of the model natural frequency: the fit's own (k, c and the inertias
    sampled), else from that of k alone (f ∝ √k)."""
    if fit is not None and fit.natural_frequency_ci95 and fit.natural_frequency_ci95[0]:
        return fit.natural_frequency_ci95[0]
    if fit is None or fn is None or "k" not in fit.parameters:
        return None
    p = fit.parameters["k"]
    if p.ci95 is None or p.value <= 0:
        return None
    lo, hi = max(p.ci95[0], 0.0), p.ci95[1]
    return (fn * math.sqrt(lo / p.value), fn * math.sqrt(hi / p.value))


def _fleet_dict(fd: A.FleetDiagram | None) -> dict[str, Any] | None:
    if fd is None:
        return None
    d = fd.campbell.to_dict()
    d["source"] = fd.source
    d["note"] = fd.note
    d["operating_rpm"] = [v * RAD_S_TO_RPM for v in fd.campbell.operating]
    return d


# -- the HTML page ----------------------------------------------------------------------------
def _when(iso: str) -> str:
    """An ISO time stamp as ``YYYY-MM-DD HH:MM:SS UTC`` (milliseconds only when not 0)."""
    try:
        t = dt.datetime.fromisoformat(str(iso)).astimezone(dt.UTC)
    except ValueError:
        return H.tidy(str(iso))
    ms = round(t.microsecond / 1000)
    return t.strftime("%Y-%m-%d %H:%M:%S") + (f".{ms:03d}" if 0 < ms < 1000 else "") + " UTC"


def _zone(ir: Any) -> str:
    """`` = 2026-07-14 14:30:05.250 Europe/Berlin (UTC+02:00)`` when the recording's zone is
    known; for a wall-clock start (BLF/ASC/TRC) without one, that it is shown as if UTC."""
    clock = getattr(ir, "clock", None) or {}
    zone = clock.get("timezone")
    if zone:
        from pipelines.recordings.timezones import local_text

        t = dt.datetime.fromisoformat(str(ir.start_time_utc))
        return f" = {local_text(round(t.timestamp() * 1e3) * 1_000_000, zone)}"
    if clock.get("clock") == "wall clock":
        return " (the logger's wall clock, time zone unknown: shown as if UTC)"
    return ""


def _gate_words(fz: dict[str, Any]) -> str:
    """`` (hysteresis gate 12 N·m)`` when the fatigue summary states one."""
    gate = _gate(fz)
    return "" if gate is None else f" (hysteresis gate {H.number(gate)} N·m)"


def _gate(fz: dict[str, Any]) -> float | None:
    """The hysteresis gate (N·m) of the fatigue count, when the summary states one (read
    defensively: older summaries have none)."""
    gate = fz.get("hysteresis_Nm", fz.get("hysteresis"))
    if not isinstance(gate, int | float) or isinstance(gate, bool):
        return None
    return float(gate)


def _param_table(rows: list[R.ParameterRow]) -> str:
    """A parameter table: name and meaning, value, unit, ± relative standard error, 95 %
    interval (or why there is none)."""
    out = []
    for r in rows:
        rel = r.relative_stderr
        out.append([H.Raw(f"<b>{H.esc(r.name)}</b><br><span class=\"meta\">"
                          f"{H.esc(r.meaning)}</span>"), r.value, r.unit,
                    H.Raw(f"±{H.number(100 * rel, 2)} %" if rel is not None else "—", "num"),
                    H.Raw(H.interval(*r.ci95), "num") if r.ci95 else r.note])
    return H.table(["parameter", "value", "unit", "± std. error", "95 % interval"], out)


def _html(res: ReportResult, figs: list[tuple[str, str, bytes]], cfg: DrivelineConfig | None,
          dl: Driveline | None, sp: A.Spectra) -> str:
    f = res.fit
    byid = {i: (c, p) for i, c, p in figs}

    def fig(i: str) -> str:
        if i not in byid:
            return ""
        c, p = byid[i]
        return H.figure(p, i, c)

    ir = res.ingest
    meta = (f"recording <code>{H.esc(res.recording)}</code> · {H.esc(ir.kind)} · "
            f"{ir.samples:,} samples at {ir.rate_hz:g} Hz"
            + (f" · start {H.esc(_when(ir.start_time_utc))}{H.esc(_zone(ir))}"
               if ir.start_time_utc else "")
            + (f" · driveline {H.esc(cfg.source if cfg else dl.name if dl else '')}"
               if dl is not None else "")
            + f" · generated {dt.datetime.now(dt.UTC).strftime('%Y-%m-%d %H:%M UTC')}")
    sections: list[tuple[str, str]] = []

    # summary: the verdict in plain words, then the key numbers
    v = R.verdict(f, res.fit_error)
    summ = (f'<div class="verdict {v.level}-v"><p><span class="{v.level}">'
            f"{H.esc(v.headline.split(':')[0])}</span>"
            f"{H.esc(v.headline[len(v.headline.split(':')[0]):])}</p>"
            + ("<ul>" + "".join(f"<li>{H.esc(H.tidy(r))}</li>" for r in v.reasons)
               + "</ul>" if v.reasons else "") + "</div>")
    if f is not None:
        summ += (f"<p>Model <b>{H.esc(f.model)}</b> ({H.esc(f.estimator)} fit, "
                 f"requested {H.esc(res.model_requested)}); BIC {H.number(f.bic, 5)}, "
                 f"{f.n_data:,} data points.</p>")
    fz = res.fatigue
    dels = ", ".join(f"{H.esc(k)}: {v:.4g} N·m" for k, v in fz["del"]["values_Nm"].items())
    gate = _gate_words(fz)
    summ += (f"<p>Fatigue: <b>{fz['total_count']:g}</b> cycles{gate}, max range "
             f"<b>{fz['max_range_Nm']:.4g} N·m</b>; DEL (n_eq = {H.number(fz['del']['n_eq'])}) "
             f"{dels}" + (f"; Miner damage <b>{fz['damage']['total']:.4g}</b>"
                          if fz.get("damage") else "; damage: no S-N curve given") + ".</p>")
    sections.append(("Summary", summ))

    if f is not None:
        shaft, twist = R.parameter_groups(f)
        body = f"<p>Element set: {H.esc(R.structure(f))}.</p>" + _param_table(shaft)
        if "backlash" in f.parameters:
            g0 = f.parameters["backlash"]
            body += (f"<p class=\"meta\">Total play 2·γ0 = {H.number(2 * g0.value)} rad"
                     + (f" {H.interval(2 * g0.ci95[0], 2 * g0.ci95[1])}" if g0.ci95 else "")
                     + ".</p>")
        op = f.operating_stiffness
        if op:
            ci = op.get("ci95")
            body += (f"<p class=\"meta\">Stiffness at the operating twist k + k1·|z| = "
                     f"{H.number(op['value'])} N·m/rad"
                     + (f" {H.interval(ci[0], ci[1])}" if ci else "")
                     + f" at z = {H.number(op['twist_rad'])} rad, the static twist of the "
                     f"mean torque {H.number(op['mean_torque_Nm'])} N·m: what the record "
                     "determines (the torque transducer's zero does not move it; k, the "
                     "stiffness at zero twist, it does).</p>")
        if twist:
            body += ("<h3>Twist reconstruction (nuisance parameters)</h3>"
                     f"<p class=\"meta\">{H.esc(R.TWIST_EXPLAINED)}</p>" + _param_table(twist))
        sections.append(("Parameters (95 % intervals)", body))
    nrows: list[list[Any]] = []
    if f is not None and f.natural_frequencies:
        fci = _fn_interval(f, f.natural_frequencies[0])
        nrows.append([f"model (linear, in contact; inertias: {f.inertia_source})",
                      f.natural_frequencies[0], f.damping_ratios[0],
                      f"[{fci[0]:.4g}, {fci[1]:.4g}]" if fci else "—"])
    elif f is not None:
        nrows.append([f"model: not available ({f.inertia_source})", None, None, ""])
    if f is not None and f.effective_resonance is not None:
        nrows.append(["model at the operating point (non-linear sweep)",
                      f.effective_resonance, None, ""])
    d = res.data_estimate
    if "natural_frequency_hz" in d:
        nrows.append([f"data ({d.get('method')})", d.get("natural_frequency_hz"),
                      d.get("damping_ratio"), ""])
    elif "error" in d:
        nrows.append([f"data: not available ({d['error']})", None, None, ""])
    fl = res.fleet
    if fl:
        for mode in fl["band"]["modes"]:
            nrows.append([f"fleet band mode {mode['mode']} ({fl['source']})",
                          H.Raw(f"{mode['low_hz']:.3g}–{mode['high_hz']:.3g}"), None, ""])
    body = H.table(["natural frequency", "Hz", "damping ratio", "95 % interval (Hz)"], nrows)
    if fl:
        lo, hi = fl["operating_rpm"]
        flagged = fl["flagged"]
        body += (f"<p>Operating p.t.o. speed {lo:.0f}–{hi:.0f} rev/min; "
                 + (f'<span class="bad">{len(flagged)} order crossing(s) inside it</span>: '
                    + ", ".join(H.esc(f"{c['order']} (mode {c['mode']}, "
                                      f"{c['speed'] * RAD_S_TO_RPM:.0f} rev/min)") for c in flagged)
                    if flagged else "no excitation order enters the band at operating speed")
                 + f". <span class=\"meta\">{H.esc(fl['note'])}</span></p>")
    body += fig("natural-frequency") + fig("interference") + fig("frf")
    sections.append(("Natural frequencies: model and data", body))

    ev = []
    for name, label in (("disengaged", "disengaged (overrun / out of contact)"),
                        ("slipping", "slipping")):
        st = res.events.get(name)
        if st is not None:
            share = st["share"]
            ev.append([label, f"{100 * share:.1f} %" if math.isfinite(share) else "—",
                       st["events"], "fit" if st["source"] != "report"
                       else "fitted model replayed on the record"])
    body = (H.table(["state", "share of time", "events", "from"], ev) if ev
            else "<p>No overrun or slip states in the fitted model.</p>")
    sections.append(("Events", body + fig("time") + fig("characteristic")))

    gate_nm = _gate(fz)
    frows = [["cycles (total count)", fz["total_count"]],
             *([["hysteresis gate (N·m)", gate_nm]] if gate_nm is not None else []),
             ["cycle records", fz["n_cycle_records"]],
             ["max range (N·m)", fz["max_range_Nm"]],
             *[[f"DEL {k} (N·m, n_eq = {H.number(fz['del']['n_eq'])})", v]
               for k, v in fz["del"]["values_Nm"].items()],
             ["Miner damage", fz["damage"]["total"] if fz.get("damage") else None]]
    sections.append(("Fatigue (rainflow, ASTM, half residue)",
                     H.table(["quantity", "value"], frows)
                     + (f'<p class="meta">{H.esc(H.tidy(str(fz["gate_note"])))}.</p>'
                        if fz.get("gate_note") else "") + fig("fatigue")))

    if f is not None and f.candidates:
        crow = [[c["model"] + (" (selected)" if c["model"] == f.model else ""),
                 c.get("bic_eff", c.get("bic")),
                 H.Raw(H.esc(H.tidy(R.optimiser_words(
                    c.get("why") or ("ok" if c["success"] else c.get("message", "failed"))))),
                    "why")]
                for c in sorted(f.candidates, key=lambda c: (
                    not c["success"], c.get("bic_eff", c.get("bic")) or float("inf")))]
        sections.append(("Model selection (BIC on the effective sample size, lower is "
                         "better)", H.table(["model", "BIC", "why"], crow)))

    chrows = [[c.channel, c.source, c.unit, c.times.get("samples"),
               f"{100 * c.valid_share:.1f} %"] for c in ir.channels]
    body = H.table(["channel", "source", "unit", "samples", "valid"], chrows)
    if ir.session:  # split files read as one recording
        srows = [[Path(x["file"]).name, x.get("start_utc"), x.get("start_s"), x.get("end_s"),
                  x.get("frames"), x.get("gap_before_s")] for x in ir.session]
        body += ("<h3>Files of the session</h3>"
                 + H.table(["file", "start (UTC)", "from (s)", "to (s)", "frames",
                            "gap before (s; negative: overlap trimmed)"], srows))
    body += D.j1939_html(ir.j1939)
    if res.notes:
        body += ('<h3>Warnings and notes</h3><ul class="warn">'
                 + "".join(f"<li>{H.esc(H.tidy(n))}</li>" for n in res.notes) + "</ul>")
    else:
        body += "<p>No ingest warnings.</p>"
    body += ("<p class=\"meta\">Files: "
             + ", ".join(f'<a href="{n}">{n}</a>' for n in FILES) + "</p>")
    sections.append(("Ingest", body))
    return H.page(f"ptoid report: {Path(res.recording).name}", meta, sections)
