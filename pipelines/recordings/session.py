"""Sessions: a logger's split files read as one recording.

``ptoid ingest|fit|fatigue|report`` take several files, or ``--session DIR|GLOB``
(:func:`open_input`). Each file is read alone through the channel map (its own reader, DBC
decoding and wall-clock zone), its samples are put on one absolute clock, and the files are
stitched in the order of their absolute start times (the order they were given in does not
matter), source by source, before the one ingest (checks, resampling onto one grid). So a
session gives the table the joined file gives.

Between consecutive files:

* a **gap** (the next file starts later than one sample interval after the last one ends) is
  reported (a warning, and ``gap_before_s`` in ``attrs["session"]``); on the grid it is NaN
  when longer than the interpolation limit, and the fit splits there as at any gap;
* an **overlap** (the next file starts before the last one ends) is an error naming both
  files and the overlap; with ``--salvage`` the later file's samples up to the earlier one's
  end are dropped (reported). Samples of two files are never interleaved.

Rainflow counting continues across the files: a session is one load history that the logger
cut into files, so the grid rows of a gap between files are left out of the count
(:func:`count_mask`) and the residue of one file meets the next file's samples, as in the
joined record. NaN runs inside a file still split the count (the project's default).

``attrs["session"]``: one entry per file in time order: ``file``, ``start_utc``,
``start_s``/``end_s`` (its samples on the table's time axis), ``first_row``/``last_row`` (grid
rows inside its span, -1 when none) and ``gap_before_s`` (negative: the overlap trimmed).
"""

from __future__ import annotations

import datetime as dt
import glob
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pipelines.recordings.formats import RECORDING_SUFFIXES
from pipelines.recordings.io.frames import ReadReport, RecordingError, SignalSeries
from sim.errors import ConfigError

if TYPE_CHECKING:
    import pandas as pd

    from pipelines.recordings.signals import SignalMap

#: a gap shorter than this many of the earlier file's median sample intervals is the
#: ordinary spacing of samples, not reported
GAP_INTERVALS = 1.5


def _is_recording(p: Path) -> bool:
    name = p.name.lower().removesuffix(".gz")
    return p.is_file() and name.endswith(RECORDING_SUFFIXES) and \
        not name.endswith((".signals.toml", ".report.json"))


def expand(recordings: list[str], session: str | None = None) -> list[Path]:
    """The files of the inputs: the recordings given, or ``session`` (a folder: every
    recording in it, not recursive; otherwise a glob pattern).

    Raises
    ------
    ConfigError
        Both or neither given, a folder or pattern without recordings, a file given twice.
    """
    if session is not None and recordings:
        raise ConfigError("give the recordings or --session DIR|GLOB, not both",
                          field="--session")
    if session is not None:
        root = Path(session)
        found = sorted(root.iterdir()) if root.is_dir() else \
            sorted(Path(x) for x in glob.glob(session))
        files = [p for p in found if _is_recording(p)]
        if not files:
            raise ConfigError(f"{session}: no recording ({', '.join(RECORDING_SUFFIXES)}) "
                              f"{'in this folder' if root.is_dir() else 'matches'}",
                              field="--session")
        return files
    if not recordings:
        raise ConfigError("no recording given", field="RECORDING")
    files = [Path(r) for r in recordings]
    seen: set[str] = set()
    for f in files:
        key = os.path.realpath(f)
        if key in seen:
            raise ConfigError(f"{f} is given twice", field="RECORDING")
        seen.add(key)
    return files


def open_input(recordings: list[str], session: str | None = None) -> Path | Session:
    """One recording (a path) or a :class:`Session` of several files."""
    files = expand(recordings, session)
    if len(files) == 1:
        return files[0]
    return Session(files, name=None if session is None else f"{session} ({len(files)} files)")


@dataclass
class _Part:
    path: Path
    series: dict[str, SignalSeries]
    rep: ReadReport
    unknown: dict[str, int]
    hints: dict[str, str]
    j19: Any
    start: int
    end: int
    interval: int
    gap_before: int | None = None


@dataclass
class Session:
    """Several files of one recording (a logger's split files).

    Parameters
    ----------
    files : list of Path
        The files, in any order (they are put in time order when read).
    name : str, optional
        How the session is named in messages (default: the first file and the count).

    Attributes
    ----------
    provenance : list of dict
        After :meth:`read_sources`: one entry per file in time order (see the module).
    """

    files: list[Path]
    name: str | None = None
    provenance: list[dict[str, Any]] = field(default_factory=list)
    _parts: list[_Part] = field(default_factory=list, repr=False)

    def __fspath__(self) -> str:
        return self.name or f"{self.files[0]} (+{len(self.files) - 1} more files)"

    def __str__(self) -> str:
        return self.__fspath__()

    def kind(self, kind_of: Callable[[Path], str]) -> str:
        """The files' common kind ("can", "mcap" or "table"), each told by ``kind_of``
        (:func:`pipelines.recordings.ingest.recording_kind`)."""
        kinds = {f: kind_of(f) for f in self.files}
        if len(set(kinds.values())) > 1:
            raise RecordingError(f"{self}: the files of a session must be of one kind; found "
                                 + ", ".join(f"{f.name}: {k}" for f, k in kinds.items()))
        return next(iter(kinds.values()))

    def sidecar(self) -> Path | None:
        """The channel map beside the first file (``FILE.signals.toml``), or beside the
        session's folder's files: the first file, by name, that has one."""
        from pipelines.recordings.sidecar import sidecar_map

        for f in sorted(self.files):
            side = sidecar_map(f)
            if side is not None:
                return Path(side)
        return None

    def read_sources(self, smap: SignalMap, salvage: bool, warnings: list[str],
                     read: Callable[..., Any], wall_clock_shift: Callable[..., int], kind: str
                     ) -> tuple[dict[str, SignalSeries], ReadReport, dict[str, int], bool,
                                dict[str, str], Any]:
        """Read every file alone and stitch the mapped sources in time order.

        ``read`` and ``wall_clock_shift`` are the ingest step's reader of one file and its
        zone shift (:func:`pipelines.recordings.ingest._read_sources`,
        ``_wall_clock_shift``: handed in, so that this module does not import the ingest
        step, which imports it). Returns what ``read`` returns for one file (series on the
        absolute UTC clock, the wall-clock zone applied per file), and appends the session's
        warnings (gaps, trimmed overlaps) to ``warnings``.

        Raises
        ------
        RecordingError
            A file without an absolute start time, files that overlap (unless ``salvage``),
            a source whose unit differs between files.
        """
        names = smap.sources
        parts: list[_Part] = []
        zone_warned = False
        for f in self.files:
            series, rep, unknown, absolute, hints, j19 = read(f, kind, smap, salvage)
            if not absolute:
                raise RecordingError(
                    f"{f}: states no absolute start time; the files of a session are put in "
                    "time order by their starts (a table needs date-times in its time column)")
            w: list[str] = []
            shift = wall_clock_shift(f, kind, smap, rep, w)
            if w and not zone_warned:
                warnings.extend(w)
                zone_warned = True
            if shift:  # one shifted array per shared time array (a message's signals)
                done: dict[int, np.ndarray] = {}
                for s in series.values():
                    key = id(s.time)
                    if key not in done:
                        done[key] = np.asarray(s.time, np.int64) - shift
                    s.time = done[key]
            times = [np.asarray(series[n].time) for n in names if n in series and
                     len(series[n])]
            if not times:
                raise RecordingError(f"{f}: none of the mapped sources has a sample")
            start = min(int(t.min()) for t in times)
            end = max(int(t.max()) for t in times)
            d = np.diff(np.sort(times[0])) if times[0].size > 1 else np.zeros(1, np.int64)
            interval = int(np.median(d)) if d.size else 0
            parts.append(_Part(f, series, rep, unknown, hints, j19, start, end, interval))
        parts.sort(key=lambda x: x.start)
        for a, b in zip(parts, parts[1:], strict=False):
            gap = b.start - a.end
            if gap <= 0:
                what = (f"{b.path.name} starts {-gap / 1e9:.6g} s before {a.path.name} ends "
                        f"(its first sample at {_utc(b.start)}, the other's last at "
                        f"{_utc(a.end)})")
                if not salvage:
                    raise RecordingError(
                        f"{self}: {what}; the files of a session must not overlap (the same "
                        "recording twice, or two loggers?), and ptoid does not interleave "
                        "them: leave one out, or --salvage drops the later file's samples up "
                        "to the earlier one's end")
                for s in b.series.values():
                    keep = np.asarray(s.time) > a.end
                    _trim(s, keep)
                times = [np.asarray(s.time) for s in b.series.values() if len(s)]
                b.start = min((int(t.min()) for t in times), default=a.end + 1)
                warnings.append(f"session: {what}: the later file's {-gap / 1e9:.6g} s "
                                "dropped (--salvage)")
            elif a.interval and gap > GAP_INTERVALS * a.interval:
                warnings.append(f"session: a gap of {gap / 1e9:.6g} s between {a.path.name} "
                                f"and {b.path.name}; the fatigue count continues across it, "
                                "the fit splits there when the grid holds NaN")
            b.gap_before = gap
        from pipelines.recordings.io.can.j1939_read import merge_info

        self._parts = parts
        return (self._stitch(parts, names), self._report(parts), _sum(parts),
                True, {k: v for p in reversed(parts) for k, v in p.hints.items()},
                merge_info([p.j19 for p in parts]))

    def _stitch(self, parts: list[_Part], names: list[str]) -> dict[str, SignalSeries]:
        """Each source's samples of every file, in the files' order; the signals of one
        message keep sharing one time array (the ingest step checks and plans it once)."""
        out: dict[str, SignalSeries] = {}
        joined: dict[tuple[int, ...], np.ndarray] = {}
        for n in names:
            have = [p.series[n] for p in parts if n in p.series]
            if not have:
                continue
            units = {s.unit for s in have if len(s)}
            if len(units) > 1:
                raise RecordingError(f"{self}: source {n!r} has different units in the "
                                     f"files: {', '.join(sorted(units))}")
            first = have[0]
            flag = None if all(s.flag is None for s in have) else np.concatenate(
                [np.zeros(len(s), np.uint8) if s.flag is None else np.asarray(s.flag)
                 for s in have])
            sa = None if all(s.source_address is None for s in have) else np.concatenate(
                [np.full(len(s), -1) if s.source_address is None else
                 np.asarray(s.source_address) for s in have]).astype(
                    np.asarray(next(s.source_address for s in have
                                    if s.source_address is not None)).dtype)
            key = tuple(id(s.time) for s in have)
            if key not in joined:
                joined[key] = np.concatenate([np.asarray(s.time, np.int64) for s in have])
            out[n] = SignalSeries(n, joined[key],
                                  np.concatenate([np.asarray(s.value, np.float64)
                                                  for s in have]),
                                  first.unit, flag, sa, first.is_state, first.choices)
        return out

    def _report(self, parts: list[_Part]) -> ReadReport:
        rep = ReadReport(source=str(self), start_time_ns=parts[0].rep.start_time_ns)
        damage = []
        for p in parts:
            r = p.rep
            rep.frames += r.frames
            rep.skipped_lines += r.skipped_lines
            rep.garbled.extend((g, f"{p.path.name}: {t}") for g, t in r.garbled)
            if r.truncated_at is not None and rep.truncated_at is None:
                rep.truncated_at = r.truncated_at
                damage.append(f"{p.path.name} ends inside a record at byte {r.truncated_at}")
            if r.damage:
                damage.append(f"{p.path.name}: {r.damage}")
        rep.damage = "; ".join(damage)
        return rep

    def annotate(self, attrs: dict[str, Any], t_start: int, rate: float, n: int) -> None:
        """Put the per-file provenance in the table's ``attrs["session"]`` (grid of ``n``
        rows at ``rate`` Hz from ``t_start`` ns)."""
        rows = []
        for p in self._parts:
            a = int(np.ceil((p.start - t_start) * rate / 1e9 - 1e-9))
            b = int(np.floor((p.end - t_start) * rate / 1e9 + 1e-9))
            a, b = max(a, 0), min(b, n - 1)
            rows.append({"file": str(p.path), "start_utc": _utc(p.start),
                         "start_s": (p.start - t_start) / 1e9, "end_s": (p.end - t_start) / 1e9,
                         "first_row": a if a <= b else -1, "last_row": b if a <= b else -1,
                         "frames": p.rep.frames,
                         "gap_before_s": None if p.gap_before is None else p.gap_before / 1e9})
        self.provenance = rows
        attrs["session"] = rows


def _trim(s: SignalSeries, keep: np.ndarray) -> None:
    s.time = np.asarray(s.time)[keep]
    s.value = np.asarray(s.value)[keep]
    if s.flag is not None:
        s.flag = np.asarray(s.flag)[keep]
    if s.source_address is not None:
        s.source_address = np.asarray(s.source_address)[keep]


def _sum(parts: list[_Part]) -> dict[str, int]:
    out: dict[str, int] = {}
    for p in parts:
        for k, v in p.unknown.items():
            out[k] = out.get(k, 0) + v
    return out


def _utc(ns: int) -> str:
    return dt.datetime.fromtimestamp(ns / 1e9, tz=dt.UTC).isoformat()


def count_mask(table: pd.DataFrame, channel: str = "torque") -> np.ndarray | None:
    """Rows of a session's table that the rainflow count reads: all but the NaN rows of
    ``channel`` between two files (so the count continues across the files); None for a
    table that is no session."""
    rows = table.attrs.get("session") if hasattr(table, "attrs") else None
    if not rows or len(rows) < 2 or channel not in table:
        return None
    v = table[channel].to_numpy(dtype=float)
    keep = np.ones(v.size, bool)
    for a, b in zip(rows, rows[1:], strict=False):
        lo = a["last_row"] + 1 if a["last_row"] >= 0 else None
        hi = b["first_row"] if b["first_row"] >= 0 else None
        if lo is None or hi is None or hi <= lo:
            continue
        seg = slice(lo, hi)
        keep[seg] = np.isfinite(v[seg])
    return keep


def file_chunks(table: pd.DataFrame, keep: np.ndarray) -> list[np.ndarray]:
    """Indices of the kept rows, cut where each file's rows begin (the chunks fed to the
    streaming rainflow counter, one per file)."""
    idx = np.flatnonzero(keep)
    rows = table.attrs.get("session") or []
    cuts = [r["first_row"] for r in rows[1:] if r["first_row"] >= 0]
    pos = np.searchsorted(idx, cuts)
    return [c for c in np.split(idx, pos) if c.size]
