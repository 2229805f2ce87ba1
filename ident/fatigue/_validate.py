"""Input checks shared by every fatigue function: clear errors, never a silent wrong number."""

from __future__ import annotations

from typing import Any

import numpy as np

from sim.errors import PtoidError

NAN_POLICIES = ("raise", "split")


class SignalError(PtoidError, ValueError):
    """A torque signal (or its time vector) cannot be counted as given."""


def as_signal(x: Any, name: str = "signal") -> np.ndarray:
    """Return ``x`` as a 1-D float64 array or raise :class:`SignalError` saying why."""
    arr = np.asarray(x)
    if arr.dtype.kind in "OUSV":
        try:
            arr = arr.astype(np.float64)
        except (TypeError, ValueError) as exc:
            raise SignalError(
                f"{name} must be numeric (torque in N·m); found dtype {arr.dtype} with a value "
                f"that is not a number ({exc}). Convert the column with pandas.to_numeric first."
            ) from None
    elif arr.dtype.kind == "b":
        raise SignalError(f"{name} must be numeric (torque in N·m); found a boolean array")
    elif arr.dtype.kind not in "iuf":
        raise SignalError(f"{name} must be numeric (torque in N·m); found dtype {arr.dtype}")
    if arr.ndim != 1:
        raise SignalError(f"{name} must be one-dimensional; found shape {arr.shape}")
    return np.ascontiguousarray(arr, dtype=np.float64)


def check_nan_policy(nan_policy: str) -> None:
    if nan_policy not in NAN_POLICIES:
        raise ValueError(f"nan_policy must be one of {NAN_POLICIES}; got {nan_policy!r}")


def check_hysteresis(h: float) -> float:
    h = float(h)
    if not np.isfinite(h) or h < 0:
        raise ValueError(f"hysteresis must be a finite torque range >= 0 N·m; got {h}")
    return h


def describe_nan(x: np.ndarray, offset: int, time: np.ndarray | None) -> str:
    """One sentence locating the NaN samples of ``x`` (global indices from ``offset``)."""
    bad = np.isnan(x)
    n_bad = int(bad.sum())
    first = int(np.argmax(bad))
    starts = int(np.count_nonzero(bad[1:] & ~bad[:-1])) + int(bad[0])
    where = f"first at sample {offset + first}"
    if time is not None:
        where += f" (t = {time[first]:.6g} s)"
    return f"{n_bad} NaN sample(s) in {starts} run(s), {where}"


def check_time(time: Any, n: int) -> np.ndarray:
    """Return ``time`` (s) as float64 of length ``n``; finite and non-decreasing."""
    t = as_signal(time, name="time")
    if t.shape[0] != n:
        raise SignalError(f"time has {t.shape[0]} samples but the signal has {n}")
    if n and not np.isfinite(t).all():
        raise SignalError("time (s) contains NaN or infinite values")
    if n > 1 and bool((np.diff(t) < 0).any()):
        k = int(np.argmax(np.diff(t) < 0))
        raise SignalError(f"time (s) must be non-decreasing; it goes back at sample {k + 1}")
    return t
