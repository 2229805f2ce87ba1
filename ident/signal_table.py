"""The signal table: the one hand-off between ingestion, identification and fatigue.

A pandas DataFrame on a uniform time grid: ``time`` in seconds from the start, and canonical
channels in SI units referred to the reference shaft: ``torque`` (N·m, positive when the
tractor drives the machine), ``speed_in``/``speed_out`` (rad/s), optional ``angle_in``,
``angle_out`` (rad), ``load_torque``, ``drive_torque`` (N·m). Optional boolean columns
``valid_<channel>`` say which grid values rest on real samples. ``DataFrame.attrs`` carries
metadata (``start_time_utc``, ``source``, ``rate_hz``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from sim.errors import PtoidError

CHANNELS = ("torque", "speed_in", "speed_out", "angle_in", "angle_out", "load_torque",
            "drive_torque")


class SignalTableError(PtoidError, ValueError):
    """A signal table misses a channel or is not on a uniform grid."""


def trim_edges(table: pd.DataFrame) -> tuple[pd.DataFrame, int, int]:
    """Drop the leading and trailing rows where a channel of :data:`CHANNELS` is NaN.

    Channels start and stop at slightly different times on a bus, and resampling never
    extrapolates, so the first and last grid points are often NaN in one of them. Interior
    NaN runs are kept (the estimators split there and report them).

    Returns
    -------
    (DataFrame, int, int)
        The trimmed table (``table`` itself when nothing is dropped, or when no row has
        every channel finite) and the numbers of rows dropped at the start and at the end.
    """
    cols = [c for c in CHANNELS if c in table.columns]
    if not cols or len(table) == 0:
        return table, 0, 0
    ok = np.isfinite(table[cols].to_numpy(dtype=float)).all(axis=1)
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return table, 0, 0
    a, b = int(idx[0]), int(idx[-1]) + 1
    if a == 0 and b == len(table):
        return table, 0, 0
    out = table.iloc[a:b].reset_index(drop=True)
    out.attrs = dict(table.attrs)
    return out, a, len(table) - b


#: the largest magnitude of a channel's value in SI (N·m, rad/s, rad) accepted: far beyond
#: any driveline, and far below where the arithmetic overflows
MAX_MAGNITUDE = 1e12


def validate_signal_table(df: pd.DataFrame, required: Sequence[str] = ("torque",),
                          source: str = "signal table", uniform: bool = True) -> float:
    """Check a signal table and return its sample rate, Hz.

    Parameters
    ----------
    df : DataFrame
        The table.
    required : sequence of str
        Canonical channels that must be present and hold at least two finite values.
    source : str
        Name used in messages (the file).
    uniform : bool
        Require a uniform time grid (else only increasing times).

    Raises
    ------
    SignalTableError
        Naming the missing channel (and the columns found) or the grid problem.
    """
    if not isinstance(df, pd.DataFrame):
        raise SignalTableError(f"{source}: expected a pandas DataFrame, found "
                               f"{type(df).__name__}")
    if "time" not in df.columns:
        raise SignalTableError(f"{source}: no 'time' column (seconds); columns found: "
                               f"{', '.join(map(str, df.columns))}")
    for ch in required:
        if ch not in df.columns:
            have = [c for c in df.columns if c in CHANNELS]
            raise SignalTableError(
                f"{source}: channel {ch!r} is missing; channels found: "
                f"{', '.join(have) or 'none'} (map it in signals.toml)")
        col = df[ch]
        if not pd.api.types.is_numeric_dtype(col):
            raise SignalTableError(f"{source}: channel {ch!r} is not numeric "
                                   f"(dtype {col.dtype})")
        if np.count_nonzero(np.isfinite(col.to_numpy(dtype=float))) < 2:
            raise SignalTableError(f"{source}: channel {ch!r} has fewer than two finite "
                                   "values")
    for ch in [c for c in df.columns if c in CHANNELS]:
        v = df[ch].to_numpy(dtype=float) if pd.api.types.is_numeric_dtype(df[ch]) else None
        if v is not None and v.size and np.nanmax(np.abs(v), initial=0.0) > MAX_MAGNITUDE:
            raise SignalTableError(
                f"{source}: channel {ch!r} holds values up to {np.nanmax(np.abs(v)):.3g} "
                f"(SI): not a measurement of a driveline (at most {MAX_MAGNITUDE:g}); check "
                "its unit and scale")
    t = df["time"].to_numpy(dtype=float)
    if t.size < 2:
        raise SignalTableError(f"{source}: needs at least two samples, found {t.size}")
    if not np.all(np.isfinite(t)):
        raise SignalTableError(f"{source}: 'time' contains NaN or inf")
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.argmax(dt <= 0))
        raise SignalTableError(f"{source}: 'time' is not increasing at row {i + 1} "
                               f"({t[i]} s then {t[i + 1]} s)")
    med = float(np.median(dt))
    if uniform and np.max(np.abs(dt - med)) > 1e-6 * med + 1e-9:
        i = int(np.argmax(np.abs(dt - med)))
        raise SignalTableError(f"{source}: 'time' is not a uniform grid (step {dt[i]} s at "
                               f"row {i + 1}, median {med} s); ingest it with `ptoid ingest` "
                               "to resample")
    return 1.0 / med
