"""The ingest step: a recording plus a channel map → the canonical signal table.

CAN logs (BLF, ASC, candump, TRC, python-can CSV, MF4) are read into a
:class:`~pipelines.recordings.io.frames.FrameTable` and decoded with the map's DBC(s); MCAP
files and CSV/Parquet DAQ exports give their signals directly. Each mapped source is
converted to SI, referred to the reference shaft, checked for timestamp problems and
resampled (gap-aware, anti-aliased) onto one uniform grid. Everything that happened goes into the
:class:`IngestReport`.
"""

from __future__ import annotations

import datetime as dt
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pipelines.recordings import budget
from pipelines.recordings.formats import CAN_SUFFIXES, MCAP_SUFFIXES, TABLE_SUFFIXES
from pipelines.recordings.io.frames import (
    FLAG_ERROR,
    FLAG_NOT_AVAILABLE,
    ReadReport,
    RecordingError,
    SignalSeries,
)
from pipelines.recordings.resample import (
    LinearPlan,
    TimeCheck,
    anti_alias,
    check_times,
    clean_order,
    linear_plan,
    resample,
)
from pipelines.recordings.session import Session
from pipelines.recordings.signals import SignalMap, load_signal_map
from pipelines.recordings.units import plausibility
from sim.errors import ConfigError

if TYPE_CHECKING:  # pandas is imported when a table is asked for (0.3 s): not by `ptoid ingest`
    import pandas as pd

    from pipelines.recordings.io.can.dbc import CanDecoder
    from pipelines.recordings.io.can.j1939_read import J1939Info

#: default longest interpolated gap, in median source intervals
GAP_INTERVALS = 3.0


def recording_kind(path: str | os.PathLike[str]) -> str:
    """"can", "mcap" or "table" from the file name (``.gz`` looked through); python-can
    CSV logs are told from DAQ tables by their header."""
    p = Path(path)
    name = p.name.lower()
    if name.endswith(".gz"):
        name = name[:-3]
    suffix = Path(name).suffix
    if suffix == ".mf4" and p.is_file():  # bus logging or decoded signals: by its groups
        from pipelines.recordings.io.mf4_signals import is_bus_log

        return "can" if is_bus_log(p) else "table"
    if suffix in CAN_SUFFIXES:
        return "can"
    if suffix in MCAP_SUFFIXES:
        return "mcap"
    if suffix == ".csv":
        try:
            import gzip

            opener = gzip.open if p.name.lower().endswith(".gz") else open
            with opener(p, "rt", encoding="utf-8", errors="replace") as fh:  # type: ignore[operator]
                head = fh.readline().strip().lower()
        except OSError:
            head = ""
        if head.startswith("timestamp,arbitration_id"):
            return "can"
        return "table"
    if suffix in TABLE_SUFFIXES:
        return "table"
    from pipelines.recordings.io.can.pycan import python_can_suffixes

    theirs = python_can_suffixes()
    if suffix in theirs:  # python-can's own reader, or a plugin's
        return "can"
    extra = sorted(set(theirs) - set(CAN_SUFFIXES) - {".csv"})
    raise RecordingError(
        f"No read support for unknown log format {suffix or p.name!r} (file {p}); supported: "
        f"{', '.join(CAN_SUFFIXES + MCAP_SUFFIXES + TABLE_SUFFIXES)} (also .gz)"
        + (f"; through python-can: {', '.join(extra)}" if extra else "")
        + " (python-can reader plugins add more)")


@dataclass
class ChannelReport:
    """What happened to one mapped channel."""

    channel: str
    source: str
    unit: str
    factor: float
    times: dict[str, float | int]
    valid_share: float
    not_available: int = 0
    errors: int = 0
    source_addresses: list[int] = field(default_factory=list)
    #: N·m at the engine that 100 % of a percent torque was taken as (map or EC1)
    reference_torque_Nm: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {"channel": self.channel, "source": self.source, "unit": self.unit,
                "factor_to_si": self.factor, **self.times, "valid_share": self.valid_share,
                "not_available": self.not_available, "errors": self.errors,
                "source_addresses": self.source_addresses,
                **({"reference_torque_Nm": self.reference_torque_Nm}
                   if self.reference_torque_Nm is not None else {})}


@dataclass
class IngestReport:
    """The ingest report: reader counts, per-channel checks, the grid."""

    source: str
    kind: str
    reader: ReadReport
    channels: list[ChannelReport]
    rate_hz: float
    samples: int
    start_time_utc: str | None
    unknown: dict[str, int] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    #: J1939 layer (CAN): ``transport`` sessions and problems, ``dm1`` active faults (times
    #: in s of the table), ``reference_torque_Nm`` per sender (EC1); empty when none
    j1939: dict[str, Any] = field(default_factory=dict)
    #: the start's clock (:func:`pipelines.recordings.timezones.clock_metadata`): ``clock``
    #: ("wall clock", "epoch", "relative"), ``timezone`` (IANA name or None), ``utc_offset``
    clock: dict[str, Any] = field(default_factory=dict)
    #: split files read as one recording (:class:`~pipelines.recordings.session.Session`):
    #: one entry per file in time order (``file``, ``start_utc``, ``start_s``/``end_s`` on
    #: the table's time axis, ``frames``, ``gap_before_s``); empty for one file
    session: list[dict[str, Any]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {"source": self.source, "kind": self.kind, "reader": self.reader.to_dict(),
                "rate_hz": self.rate_hz, "samples": self.samples,
                "start_time_utc": self.start_time_utc, "clock": dict(self.clock),
                "channels": [c.to_dict() for c in self.channels], "unknown": self.unknown,
                "warnings": list(self.warnings),
                **({"j1939": self.j1939} if self.j1939 else {}),
                **({"session": list(self.session)} if self.session else {})}

    def summary(self) -> str:
        """A few readable lines."""
        r = self.reader
        lines = [f"{self.source}: {self.kind}, {r.frames:,} frames/messages read, "
                 f"{self.samples:,} samples at {self.rate_hz:g} Hz"
                 + (f", start {self.start_time_utc}" if self.start_time_utc else "")
                 + (f" ({self.clock['timezone']}, UTC{self.clock['utc_offset']})"
                    if self.clock.get("timezone") else "")]
        if r.reader.startswith("python-can"):
            lines.append(f"  read with {r.reader} through can.LogReader (no ptoid reader for "
                         "this format: python-can's speed)")
        if r.garbled:
            lines.append(f"  {len(r.garbled)} garbled line(s)/record(s), first at "
                         f"{r.garbled[0][0]}: {r.garbled[0][1]!r}")
        if r.truncated_at is not None:
            lines.append(f"  file ends inside a record at byte {r.truncated_at}")
        if r.damage:
            lines.append(f"  damage: {r.damage}")
        for c in self.channels:
            t = c.times
            lines.append(
                f"  {c.channel:<12s} ← {c.source:<28s} {t['samples']:>9,} samples "
                f"{t['rate_hz']:9.2f} Hz, valid {c.valid_share:6.1%}"
                + (f", {t['non_monotonic']} non-monotonic" if t["non_monotonic"] else "")
                + (f", {t['duplicates']} duplicate times" if t["duplicates"] else "")
                + (f", {t['clock_jumps']} clock jumps" if t["clock_jumps"] else "")
                + (f", {c.not_available} not available" if c.not_available else "")
                + (f", {c.errors} error values" if c.errors else "")
                + (f", 100 % = {c.reference_torque_Nm:g} N·m" if c.reference_torque_Nm else ""))
        if self.unknown:
            n = sum(self.unknown.values())
            lines.append(f"  {n:,} frames of {len(self.unknown)} id(s) not in the DBC")
        if self.j1939:
            from pipelines.recordings.io.can.j1939_read import j1939_summary

            lines.extend(j1939_summary(self.j1939))
        lines.extend(f"  warning: {w}" for w in self.warnings)
        return "\n".join(lines)


@dataclass
class IngestResult:
    """The signal table and its report.

    Attributes
    ----------
    columns : dict of str to numpy.ndarray
        The table's columns in order: ``time``, then each channel and its ``valid_`` flag.
    attrs : dict
        ``source``, ``rate_hz``, ``start_time_utc``, ``start_time_ns``.
    report : IngestReport
        What happened.
    """

    columns: dict[str, np.ndarray]
    attrs: dict[str, Any]
    report: IngestReport
    _table: Any = field(default=None, init=False, repr=False, compare=False)

    @property
    def table(self) -> pd.DataFrame:
        """The signal table as a DataFrame (built on first use; ``attrs`` as above)."""
        if self._table is None:
            import pandas as pd

            table = pd.DataFrame(self.columns)
            table.attrs.update(self.attrs)
            self._table = table
        return self._table


def _wall_clock_shift(p: Path, kind: str, smap: SignalMap, rep: ReadReport,
                      warnings: list[str]) -> int:
    """ns to subtract from a BLF/ASC/TRC recording's absolute times to make them UTC: their
    start is the logging PC's wall clock. With ``[recording] timezone`` (or ``--timezone``)
    the zone's offset at the start; without, 0 and a warning (the wall clock is shown as if
    UTC). See :mod:`pipelines.recordings.timezones`."""
    from pipelines.recordings.timezones import is_wall_clock, wall_clock_offset_ns

    name = p.name.lower().removesuffix(".gz")
    wall = is_wall_clock(name) if rep.wall_clock is None else rep.wall_clock
    if kind != "can" or not wall or rep.start_time_ns is None:
        return 0
    if smap.timezone is None:
        warnings.append(f"{p.name}: the start time is the logging PC's wall clock ("
                        f"{name.rsplit('.', 1)[1].upper()} states no time zone); it is shown "
                        "as if UTC: give --timezone Europe/Berlin or [recording] timezone = "
                        "\"Europe/Berlin\" (the logger's) in the channel map to place it")
        return 0
    shift = wall_clock_offset_ns(int(rep.start_time_ns), smap.timezone)
    rep.start_time_ns = int(rep.start_time_ns) - shift
    return shift


def _pgn_hints(dec: CanDecoder, names: list[str], series: dict[str, SignalSeries],
               frames: Any, info: Any) -> dict[str, str]:
    """For each source with fewer than two samples: its DBC message and id (PGN), the frames
    of the recording that carry that PGN by source address, and the fix
    (:func:`pipelines.recordings.io.can.j1939_read.empty_source_hint`)."""
    from pipelines.recordings.io.can.j1939_read import empty_source_hint

    hints: dict[str, str] = {}
    for name in names:
        s = series.get(name)
        if s is None or len(s) < 2:
            hint = empty_source_hint(dec, name, frames, info)
            if hint:
                hints[name] = hint
    return hints


def _read_sources(path: Path, kind: str, smap: SignalMap, salvage: bool
                  ) -> tuple[dict[str, SignalSeries], ReadReport, dict[str, int], bool,
                             dict[str, str], J1939Info | None]:
    names = smap.sources
    if kind == "can":
        from pipelines.recordings.io.can.dbc import CanDecoder
        from pipelines.recordings.io.can.registry import read_frames

        if not smap.dbc and not smap.dbc_per_bus:
            raise ConfigError("a CAN recording needs a DBC: give dbc = [...] in the channel "
                              "map or --dbc FILE", field="dbc", source=smap.source)
        frames, rep = read_frames(path, salvage=salvage)
        dbc: Any = dict(smap.dbc_per_bus) if smap.dbc_per_bus else list(smap.dbc)
        if smap.dbc_per_bus and smap.dbc:
            dbc = {**{b: list(v) for b, v in smap.dbc_per_bus.items()}, "*": list(smap.dbc)}
        from pipelines.recordings.io.can.j1939_read import decode_j1939

        dec = CanDecoder(dbc, j1939=smap.j1939_match())
        series, info = decode_j1939(dec, frames, names)
        unk = dec.unknown_counts(frames)
        unknown = {f"{b}:0x{int(i):X}": int(c) for b, i, c in
                   zip(unk["bus"], unk["arbitration_id"].tolist(), unk["count"].tolist(),
                       strict=True)}
        return series, rep, unknown, bool(frames.absolute), _pgn_hints(dec, names, series,
                                                                       frames, info), info
    if kind == "mcap":
        from pipelines.recordings.io.mcap import read_mcap

        series, rep = read_mcap(path, names, time_source=smap.time_source, salvage=salvage)
        # MCAP log and publish times are ns since the Unix epoch by the format's convention
        return series, rep, {}, True, {}, None
    if path.name.lower().endswith(".mf4"):  # decoded signals (DAQ), units from the file
        from pipelines.recordings.io.mf4_signals import read_mf4_signals

        series, rep = read_mf4_signals(path, names, salvage=salvage)
        return series, rep, {}, rep.start_time_ns is not None, {}, None
    from pipelines.recordings.io.table import read_table

    series, rep = read_table(path, names, time_column=smap.time_column, salvage=salvage,
                             time_unit=smap.time_unit)
    return series, rep, {}, rep.start_time_ns is not None, {}, None


#: the most samples of one ingest's grid (per channel: 8 bytes of value and 1 of flag; 24
#: hours at 1 kHz are 86 M)
MAX_GRID_SAMPLES = 200_000_000


def ingest(path: str | os.PathLike[str], signals: SignalMap | str | os.PathLike[str], *,
           salvage: bool = False, rate_hz: float | None = None,
           timezone: str | None = None) -> IngestResult:
    """Read a recording through a channel map into the canonical signal table.

    Parameters
    ----------
    path : str or path-like
        The recording.
    signals : SignalMap or path
        The channel map (``signals.toml``).
    salvage : bool
        Return what is readable from a damaged file (the report says what was lost) instead
        of raising.
    rate_hz : float, optional
        Output rate, Hz (overrides the map's ``[resample] rate_hz``).
    timezone : str, optional
        IANA zone of the logging PC's clock (overrides the map's ``[recording] timezone``):
        places a BLF/ASC/TRC wall-clock start in UTC; for every format it goes into the
        metadata and the report shows the start in it.

    Returns
    -------
    IngestResult
        ``table``: ``time`` (s from the start), the mapped channels in SI units and
        ``valid_<channel>`` flags; ``table.attrs`` holds ``start_time_utc``, ``source`` and
        ``rate_hz``. ``report``: the :class:`IngestReport`.
    """
    p = Path(path)
    if not p.exists() and not isinstance(path, Session):
        raise RecordingError(f"{p}: no such file")
    smap = signals if isinstance(signals, SignalMap) else load_signal_map(signals)
    if timezone is not None:
        import dataclasses

        from pipelines.recordings.timezones import check_zone

        smap = dataclasses.replace(smap, timezone=check_zone(timezone))
    warnings: list[str] = []
    if isinstance(path, Session):  # split files: each read alone, stitched in time order
        kind, shift_ns = path.kind(recording_kind), 0
        series, rep, unknown, absolute, hints, j19 = path.read_sources(
            smap, salvage, warnings, _read_sources, _wall_clock_shift, kind)
    else:
        kind = recording_kind(p)
        series, rep, unknown, absolute, hints, j19 = _read_sources(p, kind, smap, salvage)
        shift_ns = _wall_clock_shift(p, kind, smap, rep, warnings)
    prepared: list[_Prepared] = []
    references: dict[str, float] = {}  # percent torques: the reference used, N·m
    # the channels of one CAN message share their time array, hence its checks
    checked: list[tuple[np.ndarray, TimeCheck]] = []
    for ch in smap.channels.values():
        if ch.source not in series:
            raise ConfigError(f"the reader returned no source {ch.source!r}",
                              field=f"channels.{ch.name}.source", source=smap.source)
        s = series[ch.source]
        t, v = np.asarray(s.time, dtype=np.int64), np.asarray(s.value, dtype=float)
        if shift_ns:
            t = t - shift_ns
        flag = s.flag
        sas: list[int] = []
        if s.source_address is not None and len(s):
            sa = np.asarray(s.source_address)
            sas = sorted(int(x) for x in np.unique(sa))
            if ch.source_address is not None:
                keep = sa == ch.source_address
                if not np.any(keep):
                    raise ConfigError(
                        f"source address {ch.source_address} never sends {ch.source!r}; "
                        f"senders seen: {', '.join(f'0x{x:02X}' for x in sas)}",
                        field=f"channels.{ch.name}.source_address", source=smap.source)
                t, v = t[keep], v[keep]
                flag = None if flag is None else np.asarray(flag)[keep]
            elif len(sas) > 1:
                raise ConfigError(
                    f"{ch.source!r} comes from several J1939 senders "
                    f"({', '.join(f'0x{x:02X}' for x in sas)}); pick one with "
                    "source_address = ...", field=f"channels.{ch.name}.source_address",
                    source=smap.source)
        if t.size < 2:
            raise RecordingError(f"{p}: source {ch.source!r} (channel {ch.name!r}) has "
                                 f"{t.size} sample(s); at least two are needed"
                                 + hints.get(ch.source, ""))
        ref = None
        if ch.is_percent(s.unit) and ch.quantity == "torque":  # J1939 percent torque
            from pipelines.recordings.io.can.j1939_read import reference_torque_for

            ref, note = reference_torque_for(ch, sas if ch.source_address is None
                                             else [ch.source_address], j19, smap.source)
            if note:
                warnings.append(note)
            references[ch.name] = ch.reference_torque or ref
        factor = ch.si_factor(s.unit, reference_torque=ref)
        checks = next((c for tc, c in checked if tc is t), None)
        if checks is None:
            checks = check_times(t)
            checked.append((t, checks))
        if checks.backward_jumps:
            at, by = checks.first_backward_at, checks.first_backward_ns / 1e9
            where = (f"{ch.name} ({ch.source!r}): the clock jumps back {by:.6g} s at sample "
                     f"{at} ({checks.backward_jumps} such jump(s))")
            if not salvage:
                raise RecordingError(
                    f"{p}: {where}; sorting would interleave the stretches before and after "
                    "it, and ptoid does not guess which clock is right: cut the recording "
                    "there, or --salvage keeps the samples before the first jump")
            warnings.append(f"{where}: the {t.size - at} sample(s) from there on are dropped "
                            "(--salvage)")
            t, v = t[:at], v[:at]
            flag = None if flag is None else np.asarray(flag)[:at]
            checks = check_times(t)
        if checks.non_monotonic or checks.duplicates:
            warnings.append(f"{ch.name}: {checks.non_monotonic} non-monotonic step(s) and "
                            f"{checks.duplicates} duplicate timestamp(s) in {ch.source!r}; "
                            "samples put in time order, the first of equal times kept")
        if checks.clock_jumps:
            warnings.append(f"{ch.name}: {checks.clock_jumps} clock jump(s) (steps over 20 "
                            f"median intervals, longest {checks.longest_gap_ns / 1e9:.3f} s); "
                            "the gaps stay NaN")
        t, v = clean_order(t, v * factor, checks)
        odd = plausibility(ch.name, v, ch.unit or s.unit or "")
        if odd:
            warnings.append(odd)
        na = int(np.count_nonzero(np.asarray(flag) == FLAG_NOT_AVAILABLE)) if flag is not None \
            else 0
        er = int(np.count_nonzero(np.asarray(flag) == FLAG_ERROR)) if flag is not None else 0
        prepared.append(_Prepared(ch, s, t, v, checks, factor, na, er, sas))
    torque_like = [x for x in prepared if x.channel.name == "torque"] or prepared
    rate = rate_hz or smap.rate_hz or torque_like[0].checks.rate_hz
    if not (rate and np.isfinite(rate) and rate > 0):
        raise RecordingError(f"{p}: cannot tell the sample rate; set [resample] rate_hz")
    t_start = min(int(x.t[0]) for x in prepared)
    t_end = max(int(x.t[-1]) for x in prepared)
    n = int(np.floor((t_end - t_start) * rate / 1e9)) + 1
    cap = budget.current()
    most = min(MAX_GRID_SAMPLES, cap.grid_samples(len(prepared)))
    if n > most:
        raise cap.refuse(p, f"a grid of {n:,} samples of {len(prepared)} channel(s) "
                         f"({(t_end - t_start) / 1e9:.6g} s at {rate:g} Hz)",
                         f"{most:,} samples", "lower [resample] rate_hz, or split the "
                         "recording")
    grid = t_start + np.round(np.arange(n) * (1e9 / rate)).astype(np.int64)
    cols: dict[str, np.ndarray] = {"time": (grid - t_start) / 1e9}
    reports = []
    # the channels of one message share their time array, hence their interpolation plan
    plans: list[tuple[np.ndarray, float, LinearPlan]] = []
    for x in prepared:
        ch, s, t, v, checks, factor = x.channel, x.series, x.t, x.v, x.checks, x.factor
        gap = (smap.max_gap_s * 1e9 if smap.max_gap_s is not None
               else GAP_INTERVALS * max(checks.median_interval_ns, 1e9 / rate))
        state = ch.state or s.is_state
        if not state:
            v = anti_alias(t, v, rate, gap)
        # a channel slower than the grid (a 50-200 Hz speed message on a 1 kHz grid) is
        # put on it with a cubic spline: straight lines would low-pass its oscillations
        slow = checks.median_interval_ns > 1.5e9 / rate
        plan = None
        if not state:
            plan = next((p for tp, gp, p in plans if tp is t and gp == gap), None)
            if plan is None:
                plan = linear_plan(t, grid, gap)
                plans.append((t, gap, plan))
        vals, valid = resample(t, v, grid, max_gap=gap, state=state,
                               cubic=slow and smap.interpolation == "cubic", plan=plan)
        cols[ch.name] = vals
        cols[f"valid_{ch.name}"] = valid
        reports.append(ChannelReport(ch.name, ch.source, ch.unit or s.unit, factor,
                                     checks.to_dict(), float(np.mean(valid)),
                                     x.n_not_available, x.n_error, x.source_addresses))
    start_abs = None
    if absolute or rep.start_time_ns is not None:
        start_abs = dt.datetime.fromtimestamp(t_start / 1e9, tz=dt.UTC).isoformat()
    from pipelines.recordings.timezones import clock_metadata

    clock = clock_metadata(p.name, kind, int(t_start) if start_abs else None, smap.timezone,
                           wall=rep.wall_clock)
    attrs = {"source": str(p), "rate_hz": float(rate), "start_time_utc": start_abs,
             "start_time_ns": int(t_start), "timezone": clock["timezone"],
             "utc_offset": clock["utc_offset"], "clock": clock["clock"]}
    for c in reports:
        c.reference_torque_Nm = references.get(c.channel)
    report = IngestReport(str(p), kind, rep, reports, float(rate), n, start_abs, unknown,
                          warnings, clock=clock)
    if j19:
        from pipelines.recordings.io.can.j1939_read import j1939_warnings

        report.j1939 = j19.to_dict(t_start + shift_ns)
        report.warnings.extend(j1939_warnings(report.j1939))
    if isinstance(path, Session):
        path.annotate(attrs, t_start, float(rate), n)
        report.session = list(path.provenance)
    return IngestResult(cols, attrs, report)


@dataclass
class _Prepared:
    """One mapped channel between reading and resampling: its source series, the samples
    (int64 ns, SI values, in time order), the timing checks, the SI factor, the counts of
    J1939 "not available" and "error" values, the J1939 senders seen."""

    channel: Any
    series: SignalSeries
    t: np.ndarray
    v: np.ndarray
    checks: Any
    factor: float
    n_not_available: int
    n_error: int
    source_addresses: list[int]


def read_signal_table(path: str | os.PathLike[str],
                      signals: SignalMap | str | os.PathLike[str] | None = None,
                      required: tuple[str, ...] = ("torque",),
                      uniform: bool = True) -> pd.DataFrame:
    """A signal table from a recording (with a channel map) or a saved table.

    Without ``signals``, a recording is ingested through its sidecar map
    ``RECORDING.signals.toml`` (:mod:`pipelines.recordings.sidecar`) when there is one; otherwise
    ``path`` must be a CSV/Parquet signal table with ``time`` and the ``required`` channels
    already (as ``ptoid ingest`` writes; ``uniform=False`` accepts any increasing time
    column); with it, the recording is ingested.
    """
    import pandas as pd

    from ident.signal_table import validate_signal_table
    from pipelines.recordings.sidecar import sidecar_map

    p = Path(path)
    if signals is not None:
        return ingest(p, signals).table
    if not p.exists():
        raise RecordingError(f"{p}: no such file")
    kind = recording_kind(p)
    if kind != "table":
        side = sidecar_map(p)
        if side is not None:
            return ingest(p, side).table
        raise ConfigError(f"{p}: reading a {kind.upper()} recording needs a channel map: "
                          f"give --signals signals.toml or put {p.name}.signals.toml beside "
                          "it (see `ptoid init-signals`)", field="--signals")
    name = p.name.lower()
    if name.endswith(".mf4"):  # decoded signals: a table ptoid wrote, or one DAQ group
        from pipelines.recordings.io.mf4_signals import mf4_table

        df = table_in_si(mf4_table(p), p)
        validate_signal_table(df, required=required, source=str(p), uniform=uniform)
        return df
    try:
        from pipelines.recordings.io.table import check_parquet_table, check_text_table

        if not name.endswith((".parquet", ".pq")):
            check_text_table(str(p))
        else:
            check_parquet_table(str(p))
        df = pd.read_parquet(p) if name.endswith((".parquet", ".pq")) else pd.read_csv(p)
    except RecordingError:
        raise
    except Exception as exc:  # pandas/pyarrow raise many types for a bad file
        raise RecordingError(f"{p}: cannot read the table ({type(exc).__name__}: {exc})"
                             ) from None
    df = table_in_si(df, p)
    validate_signal_table(df, required=required, source=str(p), uniform=uniform)
    return df


def table_in_si(df: pd.DataFrame, path: Path) -> pd.DataFrame:
    """A CSV/Parquet signal table read without a channel map, in SI: units are never
    guessed. A table ``ptoid ingest`` wrote (Parquet with its ``attrs``) is SI already;
    otherwise every canonical column states its unit in its header, ``torque [N·m]``,
    ``speed_in [rpm]``, ``time [s]`` (converted here, the header renamed to the bare name).
    A canonical column without one is an error that lists what was found; values that do
    not fit their unit are warned about (``df.attrs["warnings"]``, and the log).

    Raises
    ------
    ConfigError
        Canonical columns without a unit, or a unit that measures something else.
    """
    import logging

    import pandas as pd

    from pipelines.recordings.io.table import TIME_UNITS, split_unit
    from pipelines.recordings.units import CHANNEL_QUANTITY, si_factor

    if "rate_hz" in df.attrs and "source" in df.attrs:
        return df  # written by ptoid ingest: SI with its provenance
    rename: dict[str, str] = {}
    scale: dict[str, float] = {}
    no_unit: list[str] = []
    for c in map(str, df.columns):
        bare, unit = split_unit(c)
        if bare == "time":
            units = {"": 1.0, "sec": 1.0, "seconds": 1.0, **TIME_UNITS}
            if unit not in units:
                raise ConfigError(f"column {c!r}: expected a time in s, ms, us or ns "
                                  f"(found {unit!r})", source=str(path))
            col = df[c]
            if pd.api.types.is_bool_dtype(col):
                raise ConfigError(f"column {c!r} holds true/false values, not times",
                                  source=str(path))
            if pd.api.types.is_timedelta64_dtype(col):
                df = df.assign(**{c: col.dt.total_seconds()})
            elif not unit and pd.api.types.is_numeric_dtype(col) and len(col) and \
                    float(np.nanmax(np.abs(col.to_numpy(dtype=float)))) > 1e11:
                raise ConfigError(
                    f"column {c!r} holds values up to {float(col.abs().max()):.4g}: not "
                    "seconds (over 3 000 years); integer nanoseconds? name the unit in the "
                    "header: 'time [ns]'", source=str(path))
            elif units[unit] != 1.0:
                df = df.assign(**{c: col.to_numpy(dtype=float) * units[unit]})
            rename[c] = "time"
        elif bare in CHANNEL_QUANTITY:
            if not unit:
                no_unit.append(c)
                continue
            scale[bare] = si_factor(unit, CHANNEL_QUANTITY[bare], where=f"column {c!r}")
            rename[c] = bare
    if no_unit:
        raise ConfigError(
            f"no unit for column(s) {', '.join(no_unit)} (columns found: "
            f"{', '.join(map(str, df.columns))}); ptoid never guesses units: name them in the "
            "header, e.g. 'torque [N·m]', 'speed_in [rpm]', 'speed_out [rad/s]', or map the "
            "columns with --signals signals.toml (unit = ...)", source=str(path))
    out = df.rename(columns=rename)
    warns = []
    for bare, f in scale.items():
        if not pd.api.types.is_numeric_dtype(out[bare]):
            continue  # text cells: the table's validation names the first one
        if f != 1.0:
            out[bare] = out[bare].astype(float) * f
        unit = next(c for c, b in rename.items() if b == bare)
        odd = plausibility(bare, out[bare].to_numpy(dtype=float), unit)
        if odd:
            warns.append(f"{path.name}: {odd}")
            logging.getLogger("ptoid.ingest").warning("%s: %s", path.name, odd)
    if warns:
        out.attrs["warnings"] = warns
    return out
