"""Decoded-signal MF4 (DAQ recordings, ``ptoid ingest --out signals.mf4``) through asammdf.

An MF4 without CAN bus logging is a table input: every channel of every channel group, with
the unit the file gives it (``Channel.unit``, never guessed) and its own group's time base.

* :func:`read_mf4_signals` gives mapped channels as :class:`SignalSeries` (the ingest path with
  a channel map; a source is a channel name, or ``NAME@GROUP`` where a name is in several
  groups); times are ns since the Unix epoch: the header's start (``HD.abs_time``) plus the
  group's master time.
* :func:`mf4_table` gives the signal table of a file read without a map: a file ptoid wrote
  (its header comment holds the table's ``attrs``) as it was written; another file's
  channels of one group as ``"name [unit]"`` columns, which
  :func:`pipelines.recordings.ingest.table_in_si` converts to SI or refuses.
* :func:`write_signals_mf4` writes a signal table: one channel group, master ``time`` (s from
  the start, float64), each channel with its SI unit, the ``valid_`` flags as 0/1 channels,
  the header's start at the table's start and the ``attrs`` as JSON in the header comment
  (with ``source``, ``rate_hz`` and ``start_time_utc`` also as common properties, which
  asammdf's GUI and CANape show).
"""

from __future__ import annotations

import difflib
import json
import os
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any
from xml.sax.saxutils import escape

import numpy as np

from .can.mf4 import bus_groups, open_mdf
from .frames import ReadReport, RecordingError, SignalSeries

if TYPE_CHECKING:
    import pandas as pd

#: Marker of the header comment ptoid writes (the table's attrs follow as JSON)
MARK = "ptoid signal table"


def is_bus_log(path: str | os.PathLike[str]) -> bool:
    """Whether an MF4 file holds CAN bus logging (else it is a decoded-signal table)."""
    mdf = open_mdf(os.fspath(path))
    try:
        return bool(bus_groups(mdf))
    finally:
        mdf.close()


def _channels(mdf: Any) -> dict[str, list[tuple[int, int]]]:
    """Channel name → [(group, index)] over the groups that are not bus logging, without
    the masters."""
    bus = {g.group for g in bus_groups(mdf)}
    out: dict[str, list[tuple[int, int]]] = {}
    for g, grp in enumerate(mdf.groups):
        if g in bus:
            continue
        master = mdf.masters_db.get(g)
        for i, ch in enumerate(grp.channels):
            if i != master:
                out.setdefault(ch.name, []).append((g, i))
    return out


def _locate(path: str, name: str, chans: dict[str, list[tuple[int, int]]]) -> tuple[int, int]:
    where = chans.get(name)
    if where is None and "@" in name:
        bare, _, grp = name.rpartition("@")
        if grp.isdigit():
            where = [w for w in chans.get(bare, []) if w[0] == int(grp)] or None
    if where is None:
        close = difflib.get_close_matches(name, list(chans), n=5, cutoff=0.4)
        rest = [c for c in chans if c not in close][:30]
        raise RecordingError(f"{path}: no channel {name!r}; channels: "
                             f"{', '.join(close + rest)}")
    if len(where) > 1:
        raise RecordingError(
            f"{path}: channel {name!r} is in groups {', '.join(str(g) for g, _ in where)}; "
            f"name the one meant as '{name}@GROUP', e.g. '{name}@{where[0][0]}'")
    return where[0]


def _series(path: str, mdf: Any, name: str, g: int, i: int, start: int) -> SignalSeries:
    sig = mdf.get(group=g, index=i)
    v = np.asarray(sig.samples)
    if v.dtype.kind not in "biuf" or v.ndim != 1:
        raise RecordingError(f"{path}: channel {name!r} (group {g}) holds {v.dtype} values, "
                             "not numbers")
    val = v.astype(np.float64)
    flag = None
    if sig.invalidation_bits is not None and np.any(sig.invalidation_bits):
        bad = np.asarray(sig.invalidation_bits, bool)
        val[bad] = np.nan
        flag = bad.astype(np.uint8)
    t = start + np.round(np.asarray(sig.timestamps, np.float64) * 1e9).astype(np.int64)
    return SignalSeries(name, t, val, str(sig.unit or ""), flag)


def read_mf4_signals(path: str | os.PathLike[str], columns: list[str], *,
                     salvage: bool = False) -> tuple[dict[str, SignalSeries], ReadReport]:
    """Mapped channels of a decoded-signal MF4.

    Parameters
    ----------
    path : path-like
        The file.
    columns : list of str
        Channel names (``NAME@GROUP`` for a name in several groups).
    salvage : bool
        Unused: asammdf reads a file whole or not at all (kept for the readers' signature).

    Returns
    -------
    signals : dict of str to SignalSeries
        Time int64 ns since the Unix epoch, values float64 in the channel's unit (asammdf's
        conversion applied), invalid samples NaN with flag 1.
    report : ReadReport
        ``frames``: samples read over the channels; ``start_time_ns``: the header's start
        (None for a table ptoid wrote from a recording without an absolute start).
    """
    p = os.fspath(path)
    mdf = open_mdf(p)
    try:
        if bus_groups(mdf):
            raise RecordingError(f"{p}: a CAN bus log (CAN_DataFrame groups), not decoded "
                                 "signals: give the channel map a dbc")
        chans = _channels(mdf)
        attrs = _attrs(mdf)
        # a table ptoid wrote from a recording without an absolute start: the file's zero
        absolute = attrs is None or bool(attrs.get("start_time_utc"))
        start = (int(mdf.header.abs_time) if absolute
                 else int((attrs or {}).get("start_time_ns", 0)))
        out = {c: _series(p, mdf, c, *_locate(p, c, chans), start) for c in columns}
    finally:
        mdf.close()
    rep = ReadReport(source=p, frames=sum(len(s) for s in out.values()),
                     start_time_ns=start if absolute else None)
    return out, rep


def _attrs(mdf: Any) -> dict[str, Any] | None:
    """The attrs ptoid wrote in the header comment, None for another file."""
    text = str(mdf.header.comment or "")
    at = text.find(MARK)
    if at < 0:
        return None
    try:
        s = text.index("{", at)
        import html

        attrs, _ = json.JSONDecoder().raw_decode(html.unescape(text[s:]))
    except ValueError:
        return None
    return attrs if isinstance(attrs, dict) else None


def mf4_table(path: str | os.PathLike[str]) -> pd.DataFrame:
    """The signal table of a decoded-signal MF4 read without a channel map.

    A file ptoid wrote: its columns in order, ``attrs`` restored (SI, as written). Another
    file: ``time`` (s from the header's start) and the channels of the one group that holds
    every channel, as ``"name [unit]"`` columns (``table_in_si`` converts them).

    Raises
    ------
    RecordingError
        A bus log, or channels in several groups (different time bases: map them with
        ``--signals`` to resample them onto one grid).
    """
    import pandas as pd

    p = os.fspath(path)
    mdf = open_mdf(p)
    try:
        if bus_groups(mdf):
            raise RecordingError(f"{p}: a CAN bus log: reading it needs a channel map with "
                                 "a dbc (--signals signals.toml)")
        attrs = _attrs(mdf)
        chans = _channels(mdf)
        groups = sorted({g for w in chans.values() for g, _ in w})
        if len(groups) != 1:
            raise RecordingError(
                f"{p}: channels in {len(groups)} channel groups with their own time bases; "
                "map the ones needed with --signals signals.toml (source = \"NAME\"), which "
                "resamples them onto one grid")
        g = groups[0]
        master = mdf.masters_db.get(g)
        cols: dict[str, np.ndarray] = {}
        for i, ch in enumerate(mdf.groups[g].channels):
            if i == master:
                continue
            sig = mdf.get(group=g, index=i)
            if "time" not in cols:
                cols["time"] = np.asarray(sig.timestamps, np.float64)
            v = np.asarray(sig.samples)
            if attrs is not None and ch.name.startswith("valid_"):
                v = v.astype(bool)
            unit = str(sig.unit or "")
            head = ch.name if attrs is not None or not unit else f"{ch.name} [{unit}]"
            cols[head] = v
    finally:
        mdf.close()
    df = pd.DataFrame(cols)
    if attrs is not None:
        df.attrs.update(attrs)
    return df


def write_signals_mf4(columns: Mapping[str, np.ndarray], attrs: Mapping[str, Any],
                      path: str | os.PathLike[str]) -> None:
    """Write a signal table (``time`` in s and the channels in SI) as an MF4 file.

    Parameters
    ----------
    columns : mapping of str to numpy.ndarray
        ``time`` (s from the start) first, then the channels and their ``valid_`` flags.
    attrs : mapping
        The table's attributes (JSON-serialisable): ``source``, ``rate_hz``,
        ``start_time_utc``, ``start_time_ns``...
    path : path-like
        The file (written directly, whatever its suffix; the caller renames a temporary
        one).
    """
    import datetime as dt

    from asammdf import MDF, Signal

    from pipelines.recordings.units import CHANNEL_QUANTITY, SI_UNIT

    t = np.asarray(columns["time"], np.float64)
    sigs = []
    for name, arr in columns.items():
        if name == "time":
            continue
        v = np.asarray(arr)
        if v.dtype == np.bool_:
            v = v.astype(np.uint8)
        unit = SI_UNIT[CHANNEL_QUANTITY[name]] if name in CHANNEL_QUANTITY else ""
        sigs.append(Signal(v, t, name=name, unit=unit,
                           comment=f"{name}, SI ({unit})" if unit else name))
    text = json.dumps(dict(attrs), default=str)
    props = "".join(f'<e name="{k}">{escape(str(attrs[k]))}</e>'
                    for k in ("source", "rate_hz", "start_time_utc") if attrs.get(k) is not None)
    mdf = MDF(version="4.10")
    try:
        if attrs.get("start_time_utc"):
            mdf.header.start_time = dt.datetime.fromtimestamp(0, tz=dt.UTC)
            mdf.header.abs_time = int(attrs["start_time_ns"])
        mdf.header.comment = (f"<HDcomment><TX>{MARK} {escape(text)}</TX>"
                              f"<common_properties>{props}</common_properties></HDcomment>")
        if sigs:
            mdf.append(sigs, comment="ptoid signal table", common_timebase=True)
        # into an open file: asammdf would replace another suffix (a temporary name's)
        with open(os.fspath(path), "wb") as fh:
            mdf.save(fh, overwrite=True)
    finally:
        mdf.close()


def mf4_contents(path: str | os.PathLike[str]) -> pd.DataFrame:
    """The channels of a decoded-signal MF4, as :func:`pipelines.recordings.io.table.
    table_contents` lists a table's columns: ``column`` (the source name to map: the
    channel's, ``NAME@GROUP`` for a name in several groups), ``name``, ``unit``, ``kind``
    ("numeric" or "text"), ``count`` and ``rate_hz`` (its group's median spacing), plus
    ``group``."""
    import pandas as pd

    p = os.fspath(path)
    mdf = open_mdf(p)
    rows = []
    try:
        for name, where in _channels(mdf).items():
            for g, i in where:
                sig = mdf.get(group=g, index=i)
                t = np.asarray(sig.timestamps, np.float64)
                d = np.diff(t)
                rate = 1.0 / float(np.median(d)) if d.size and np.median(d) > 0 else np.nan
                v = np.asarray(sig.samples)
                rows.append({"column": name if len(where) == 1 else f"{name}@{g}",
                             "name": name if len(where) == 1 else f"{name}@{g}",
                             "unit": str(sig.unit or ""),
                             "kind": "numeric" if v.dtype.kind in "biuf" and v.ndim == 1
                             else "text", "count": int(v.shape[0]), "rate_hz": rate,
                             "group": g})
    finally:
        mdf.close()
    return pd.DataFrame(rows, columns=["column", "name", "unit", "kind", "count", "rate_hz",
                                       "group"])
