"""Plain tables (DAQ exports): CSV (also ``.csv.gz``) and Parquet → :class:`SignalSeries`.

One row per sample time, a time column and one column per channel. The time column is either
seconds (numbers) or date-times (ISO strings in CSV, ``datetime64`` in Parquet; timezone-aware
values are converted to UTC, naive ones are taken as UTC). A header may carry a unit as
``"torque [N·m]"`` or ``"torque (N·m)"``: the column can then be asked for by its full header
or its bare name (``"torque"``), and the unit goes to :attr:`SignalSeries.unit`.

Times: seconds → ns on the file's own clock (``ReadReport.start_time_ns`` None); date-times →
absolute ns since the Unix epoch (UTC), with ``ReadReport.start_time_ns`` the first row's.
"""

from __future__ import annotations

import difflib
import gzip
import os
import re

import numpy as np
import pandas as pd

from .frames import MAX_LINE, ReadReport, RecordingError, SignalSeries

_UNIT = re.compile(r"^(.*?)\s*[\[(]([^\])]*)[\])]\s*$")
_DECIMAL_COMMA = re.compile(r"^\s*-?\d+,\d+\s*$")


def _is_parquet(path: str) -> bool:
    return path.lower().endswith((".parquet", ".pq"))


def check_text_table(path: str) -> None:
    """Refuse a CSV (or ``.csv.gz``) that no driveline table is, or that the memory budget
    cannot hold: more text than :attr:`~pipelines.recordings.budget.MemoryBudget.
    text_table_bytes`, or a line longer than its ``line_bytes`` (a ``.gz`` of zeros, a
    binary file). One streaming pass in 8 MiB blocks, memory bounded.

    Raises
    ------
    RecordingError
        Naming the file and the line, or the size reached.
    """
    from pipelines.recordings import budget

    cap = budget.current()
    max_text, max_line = cap.text_table_bytes, cap.line_bytes
    opener = gzip.open if path.lower().endswith(".gz") else open
    total = line = longest_open = 0
    try:
        with opener(path, "rb") as f:
            while True:
                block = f.read(8 << 20)
                if not block:
                    return
                total += len(block)
                if total > max_text:
                    raise cap.refuse(path, "its CSV text (decompressed; pandas needs about 7x "
                                     "the text in memory)",
                                     f"{budget.format_size(max_text)} of text",
                                     "export the table as Parquet") from None
                start = 0
                while True:
                    nl = block.find(b"\n", start)
                    seg = (nl if nl >= 0 else len(block)) - start
                    if longest_open + seg > max_line:
                        raise RecordingError(
                            f"{path}: line {line + 1} is longer than {max_line:,} bytes "
                            "without a line end: not a CSV table (damaged, or binary?)")
                    if nl < 0:
                        longest_open += seg
                        break
                    longest_open = 0
                    line += 1
                    start = nl + 1
    except (OSError, EOFError, gzip.BadGzipFile) as exc:
        raise RecordingError(f"{path}: cannot read the table ({exc})") from exc


def check_parquet_table(path: str) -> None:
    """Refuse a Parquet file whose columns would not fit the memory budget once
    decompressed (its metadata says how large they are: nothing is read).

    Raises
    ------
    MemoryBudgetError
        Naming the file, its uncompressed size and the limit.
    """
    import pyarrow.parquet as pq

    from pipelines.recordings import budget

    try:
        meta = pq.ParquetFile(path).metadata
    except (OSError, ValueError) as exc:
        raise RecordingError(f"{path}: cannot read the table ({exc})") from exc
    size = sum(meta.row_group(i).total_byte_size for i in range(meta.num_row_groups))
    cap = budget.current()
    if size > cap.parquet_bytes:
        raise cap.refuse(path, f"its columns, {budget.format_size(size)} once decompressed "
                         f"({meta.num_rows:,} rows),",
                         f"{budget.format_size(cap.parquet_bytes)} of table")


def _sep(path: str) -> str:
    opener = gzip.open if path.lower().endswith(".gz") else open
    with opener(path, "rt", encoding="utf-8", errors="replace") as f:
        first = f.readline(MAX_LINE + 1)  # the format's bound (check_text_table ran first)
    counts = {s: first.count(s) for s in (",", ";", "\t")}
    return max(counts, key=lambda s: counts[s]) if any(counts.values()) else ","


def _load(path: str) -> tuple[pd.DataFrame, str, int]:
    """(frame, what a row is called, blank lines dropped); CSV rows keep their line number
    (header = line 1) as index."""
    if not _is_parquet(path) and os.path.exists(path):
        check_text_table(path)
    try:
        if _is_parquet(path):
            check_parquet_table(path)
            df = pd.read_parquet(path)
            df.index = pd.RangeIndex(1, len(df) + 1)
            return df, "row", 0
        df = pd.read_csv(path, sep=_sep(path), dtype=str, keep_default_na=False,
                         skip_blank_lines=False, skipinitialspace=True)
    except FileNotFoundError as exc:
        raise RecordingError(f"{path}: no such file") from exc
    except (OSError, ValueError, pd.errors.ParserError) as exc:
        raise RecordingError(f"{path}: cannot read the table ({exc})") from exc
    df.index = pd.RangeIndex(2, len(df) + 2)
    blank = (df == "").all(axis=1)
    return df[~blank], "line", int(blank.sum())


def split_unit(header: str) -> tuple[str, str]:
    """``("torque", "N·m")`` of a ``"torque [N·m]"`` (or ``"torque (N·m)"``) header, the
    header and ``""`` without a unit."""
    m = _UNIT.match(header)
    if m and m.group(1):
        return m.group(1), m.group(2).strip()
    return header, ""


def _names(columns: list[str]) -> dict[str, tuple[str, str]]:
    """Requested name → (header, unit): every header, and the bare name of "name [unit]"."""
    out: dict[str, tuple[str, str]] = {}
    for c in columns:
        m = _UNIT.match(c)
        if m and m.group(1):
            out.setdefault(m.group(1), (c, m.group(2).strip()))
            out[c] = (c, m.group(2).strip())
        else:
            out[c] = (c, "")
    return out


def _missing(path: str, what: str, name: str, available: list[str]) -> RecordingError:
    close = difflib.get_close_matches(name, available, n=5, cutoff=0.4)
    rest = [a for a in available if a not in close]
    return RecordingError(f"{path}: no {what} {name!r}; columns: {', '.join(close + rest)}")


def _first(mask: pd.Series) -> int:
    """Index label (line/row number) of the first true cell."""
    return int(mask.index[int(np.argmax(mask.to_numpy()))])


def _is_text(s: pd.Series) -> bool:
    return s.dtype == object or pd.api.types.is_string_dtype(s)


def _bad_cells(raw: pd.Series, parsed: pd.Series) -> pd.Series:
    """Cells that are present but did not parse."""
    if _is_text(raw):
        present = raw.notna() & (raw.astype(str).str.strip() != "")
    else:
        present = raw.notna()
    return present & parsed.isna()


#: time units of a numeric time column → seconds per unit
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
#: a numeric time column in seconds above this is not seconds (3 000 years)
MAX_SECONDS = 1e11


def _times(path: str, df: pd.DataFrame, col: str, row: str, salvage: bool,
           report: ReadReport, time_unit: str | None = None
           ) -> tuple[np.ndarray, np.ndarray, bool]:
    """(time ns per row, rows kept mask, absolute); ``time_unit`` of a numeric column
    (:data:`TIME_UNITS`; default seconds, and integers too large for seconds refused)."""
    raw = df[col]
    absolute = False
    ts: pd.Series
    if pd.api.types.is_bool_dtype(raw):
        raise RecordingError(f"{path}: time column {col!r} holds true/false values, not "
                             "times; expected seconds or date-times")
    if pd.api.types.is_timedelta64_dtype(raw):
        ns = raw.to_numpy(dtype="timedelta64[ns]").astype(np.int64)
        return ns.copy(), np.ones(ns.size, dtype=bool), False
    if pd.api.types.is_integer_dtype(raw) and time_unit is not None:
        if time_unit not in TIME_UNITS:
            raise RecordingError(f"{path}: time_unit {time_unit!r}: expected one of "
                                 f"{', '.join(TIME_UNITS)}")
        v = raw.to_numpy(dtype=np.int64)
        per = {"s": 10**9, "ms": 10**6, "us": 10**3, "ns": 1}[time_unit]
        return v * per, np.ones(v.size, dtype=bool), abs(int(v.max())) * per > 10**17
    if pd.api.types.is_numeric_dtype(raw) and time_unit is None and raw.size and \
            float(np.nanmax(np.abs(raw.to_numpy(dtype=float)))) > MAX_SECONDS:
        raise RecordingError(
            f"{path}: time column {col!r} holds values up to "
            f"{float(np.nanmax(np.abs(raw.to_numpy(dtype=float)))):.4g}: not seconds (that is "
            "over 3 000 years); integer nanoseconds since the epoch? declare the unit: "
            "[table] time_unit = \"ns\" (or ms, us) in the channel map")
    if pd.api.types.is_datetime64_any_dtype(raw):
        ts = pd.to_datetime(raw, utc=True)
        absolute = True
    elif pd.api.types.is_numeric_dtype(raw):
        ts = raw.astype(float)
    else:
        num = pd.to_numeric(raw.str.strip(), errors="coerce")
        if num.notna().sum() >= max(1, (raw.str.strip() != "").sum() // 2):
            ts = num
        else:
            try:
                ts = pd.to_datetime(raw.str.strip(), utc=True, errors="coerce", format="ISO8601")
            except (ValueError, TypeError):
                ts = pd.to_datetime(raw.str.strip(), utc=True, errors="coerce")
            absolute = True
    bad = ts.isna()
    if bad.any():
        i = _first(bad)
        cell = str(raw.loc[i])
        kind = "a date-time" if absolute else "a time in seconds"
        msg = (f"{path}: time column {col!r}, {row} {i}: {cell!r} is not {kind}"
               f" ({int(bad.sum())} such {row}(s))")
        if not salvage:
            raise RecordingError(msg + "; salvage=True drops those rows")
        report.garbled.extend((int(k), f"{col}: {str(raw.loc[k])!r}")
                              for k in bad[bad].index[:1000])
    keep = ~bad.to_numpy()
    if absolute:
        idx = pd.DatetimeIndex(ts[keep]).tz_convert("UTC").tz_localize(None)
        t = idx.as_unit("ns").asi8.copy()
    else:
        scale = 1e9 * TIME_UNITS.get(time_unit or "s", 1.0)
        t = np.rint(ts[keep].to_numpy(dtype=float) * scale).astype(np.int64)
    return t, keep, absolute


def read_table(path: str | os.PathLike[str], columns: list[str] | None = None, *,
               time_column: str = "time", salvage: bool = False,
               time_unit: str | None = None) -> tuple[dict[str, SignalSeries], ReadReport]:
    """Read channels from a CSV (``.csv``, ``.csv.gz``; ``,`` ``;`` or tab separated) or
    Parquet table.

    Parameters
    ----------
    path : path-like
        The table.
    columns : list of str, optional
        Channels to read (headers, or bare names of ``"name [unit]"`` headers); default all
        but the time column.
    time_column : str
        The time column: seconds (numbers), date-times (naive = UTC) or durations.
    time_unit : {"s", "ms", "us", "ns"}, optional
        The unit of a numeric time column (default seconds; an integer column too large
        for seconds is refused rather than read as seconds).
    salvage : bool
        Instead of raising, drop rows without a readable time and turn non-numeric cells into
        NaN (flag 2); every such cell is listed in ``report.garbled`` as (line/row, excerpt).

    Returns
    -------
    signals : dict of str to SignalSeries
        Keyed by the requested name; time int64 ns (absolute UTC for date-times, else from the
        file's zero), value float64; empty cells are NaN with flag 1.
    report : ReadReport
        ``frames`` = rows read, ``skipped_lines`` = blank lines, ``start_time_ns`` = the first
        row's absolute time when the time column holds date-times.

    Raises
    ------
    RecordingError
        A missing column (the message lists the columns, close matches first), a time or a
        cell that is not a number (naming the file, column and line/row).
    """
    p = os.fspath(path)
    df, row, blanks = _load(p)
    report = ReadReport(source=p, skipped_lines=blanks)
    names = _names([str(c) for c in df.columns])
    if time_column not in names:
        raise _missing(p, "time column", time_column, [str(c) for c in df.columns])
    tcol = names[time_column][0]
    wanted = columns if columns is not None else [str(c) for c in df.columns if c != tcol]
    for c in wanted:
        if c not in names:
            raise _missing(p, "column", c, [str(c) for c in df.columns])
    t, keep, absolute = _times(p, df, tcol, row, salvage, report, time_unit)
    out: dict[str, SignalSeries] = {}
    for c in wanted:
        header, unit = names[c]
        raw = df[header][keep]
        if pd.api.types.is_bool_dtype(raw) or pd.api.types.is_numeric_dtype(raw):
            val = raw.astype(float)
        else:
            val = pd.to_numeric(raw.astype(str).str.strip(), errors="coerce")
        bad = _bad_cells(raw, val)
        flag = np.where(val.isna().to_numpy(), 1, 0).astype(np.uint8)
        if bad.any():
            i = _first(bad)
            cell = str(raw.loc[i])
            hint = " (decimal comma? export with '.' as decimal mark)" if _DECIMAL_COMMA.match(
                cell) else ""
            if not salvage:
                raise RecordingError(
                    f"{p}: column {header!r}, {row} {i}: {cell!r} is not a number{hint}"
                    f" ({int(bad.sum())} such cell(s)); salvage=True reads them as NaN")
            report.garbled.extend((int(k), f"{header}: {str(raw.loc[k])!r}")
                                  for k in bad[bad].index[:1000])
            flag[bad.to_numpy()] = 2
        out[c] = SignalSeries(c, t.copy(), val.to_numpy(dtype=np.float64), unit,
                              flag if flag.any() else None)
    report.frames = int(keep.sum())
    report.garbled.sort()
    if absolute and t.size:
        report.start_time_ns = int(t[0])
    return out, report


def table_contents(path: str | os.PathLike[str], time_column: str = "time") -> pd.DataFrame:
    """The columns of a table: ``column``, ``name`` (bare), ``unit``, ``kind`` ("time",
    "numeric" or "text"), ``count`` (non-empty cells), ``rate_hz`` (rows per second of the
    time column, median spacing; NaN when it has none)."""
    p = os.fspath(path)
    df, _row, _b = _load(p)
    names = _names([str(c) for c in df.columns])
    tcol = names.get(time_column, ("", ""))[0]
    rate = float("nan")
    if tcol:
        try:
            t, _k, _a = _times(p, df, tcol, "row", True, ReadReport(p))
            d = np.diff(t)
            if d.size and np.median(d) > 0:
                rate = 1e9 / float(np.median(d))
        except RecordingError:
            pass
    rows = []
    for c in df.columns:
        c = str(c)
        m = _UNIT.match(c)
        raw = df[c]
        if _is_text(raw):
            present = raw.astype(str).str.strip() != ""
            num = pd.to_numeric(raw[present].astype(str).str.strip(), errors="coerce")
            numeric = bool(num.notna().all()) and bool(present.any())
            count = int(present.sum())
        else:
            numeric = pd.api.types.is_numeric_dtype(raw)
            count = int(raw.notna().sum())
        rows.append({"column": c, "name": m.group(1) if m and m.group(1) else c,
                     "unit": m.group(2).strip() if m and m.group(1) else "",
                     "kind": "time" if c == tcol else ("numeric" if numeric else "text"),
                     "count": count, "rate_hz": rate})
    return pd.DataFrame(rows, columns=["column", "name", "unit", "kind", "count", "rate_hz"])
