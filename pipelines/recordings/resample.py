"""Gap-aware resampling of irregular recorded samples onto a uniform grid.

Rules (INGEST.md, "resampling pitfalls"): never extrapolate outwards (grid points before a
channel's first or after its last sample are NaN, so a late-starting channel is NaN at the
start), never interpolate across a gap longer than ``max_gap`` (NaN there), linear
interpolation for continuous signals (a cubic spline for a channel slower than the grid)
and hold for states, and an anti-alias low-pass filter (zero-phase Butterworth at 0.4 × the
output rate, run per gap-free segment) before any decimation. Every grid value carries a
``valid`` flag saying it rests on real samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: a step longer than this many median intervals counts as a clock jump
JUMP_FACTOR = 20.0


@dataclass
class TimeCheck:
    """Timestamp problems of one channel (all counts; times in ns)."""

    samples: int
    median_interval_ns: float
    non_monotonic: int
    duplicates: int
    clock_jumps: int
    longest_gap_ns: int
    first_ns: int
    last_ns: int
    #: times the clock was set back: a drop of more than 20 median intervals after which the
    #: samples overlap the earlier ones in time (sorting would interleave two stretches)
    backward_jumps: int = 0
    #: index of the first sample after the first backward jump (-1: none)
    first_backward_at: int = -1
    #: how far the clock went back there, ns
    first_backward_ns: int = 0

    @property
    def rate_hz(self) -> float:
        """Median sample rate, Hz."""
        return 1e9 / self.median_interval_ns if self.median_interval_ns > 0 else float("nan")

    def to_dict(self) -> dict[str, float | int]:
        """JSON-ready form."""
        return {"samples": self.samples, "rate_hz": self.rate_hz,
                "non_monotonic": self.non_monotonic, "duplicates": self.duplicates,
                "clock_jumps": self.clock_jumps, "backward_jumps": self.backward_jumps,
                "longest_gap_s": self.longest_gap_ns / 1e9,
                "first_s": self.first_ns / 1e9, "last_s": self.last_ns / 1e9}


def check_times(t: np.ndarray) -> TimeCheck:
    """Count non-monotonic steps, duplicates, clock jumps and backward clock jumps of
    sample times (ns).

    The rate, the gaps and the forward jumps are measured on the times in order (a table
    whose rows came shuffled has the rate of its sorted times, not of its random steps).
    A backward jump is a drop of more than :data:`JUMP_FACTOR` median intervals in a
    record of long ordered stretches (at most one such drop per 1 000 samples, or three):
    the clock was set back, and the stretches after it overlap the earlier ones in time.
    """
    t = np.asarray(t, dtype=np.int64)
    if t.size < 2:
        first = int(t[0]) if t.size else 0
        return TimeCheck(int(t.size), float("nan"), 0, 0, 0, 0, first, first)
    d = np.diff(t)
    back = int(np.count_nonzero(d < 0))
    ds = d if back == 0 else np.diff(np.sort(t, kind="stable"))
    pos = ds[ds > 0]
    med = float(np.median(pos)) if pos.size else float("nan")
    jumps = int(np.count_nonzero(ds > JUMP_FACTOR * med)) if pos.size else 0
    n_back, at, by = 0, -1, 0
    if back and pos.size:
        drops = np.flatnonzero(d < -JUMP_FACTOR * med)
        if drops.size and drops.size <= max(3, t.size // 1000):
            n_back, at, by = int(drops.size), int(drops[0]) + 1, int(-d[drops[0]])
    return TimeCheck(int(t.size), med, back, int(np.count_nonzero(d == 0)), jumps,
                     int(pos.max()) if pos.size else 0, int(t.min()), int(t.max()),
                     n_back, at, by)


def clean_order(t: np.ndarray, v: np.ndarray, checks: TimeCheck | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
    """Stable time order with duplicate timestamps reduced to their first sample.

    The caller reports what :func:`check_times` found; this only makes the samples usable.
    ``checks``, :func:`check_times` of these ``t`` when known, saves looking again.
    """
    t = np.asarray(t, dtype=np.int64)
    v = np.asarray(v, dtype=float)
    unordered = (checks.non_monotonic or checks.duplicates if checks is not None
                 else np.any(np.diff(t) <= 0))
    if t.size > 1 and unordered:
        order = np.argsort(t, kind="stable")
        t, v = t[order], v[order]
        keep = np.ones(t.size, dtype=bool)
        keep[1:] = np.diff(t) != 0
        t, v = t[keep], v[keep]
    return t, v


def _segments(t: np.ndarray, v: np.ndarray, max_gap: float) -> list[slice]:
    bad = ~np.isfinite(v)
    brk = np.flatnonzero((np.diff(t) > max_gap) | bad[1:] | bad[:-1]) + 1
    edges = np.concatenate([[0], brk, [t.size]])
    return [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True)
            if b > a and np.all(np.isfinite(v[a:b]))]


def anti_alias(t: np.ndarray, v: np.ndarray, out_rate: float, max_gap: float) -> np.ndarray:
    """Low-pass the samples at 0.4 × ``out_rate`` when they are faster than 1.25 × it.

    Zero-phase 4th-order Butterworth on each gap- and NaN-free segment (the samples are
    treated as uniform at their median interval); segments too short to filter are kept as
    they are. Returns the (possibly) filtered values.
    """
    if t.size < 16:
        return v
    med = float(np.median(np.diff(t)))
    if med <= 0:
        return v
    src_rate = 1e9 / med
    if src_rate <= 1.25 * out_rate:
        return v
    from scipy.signal import butter, sosfiltfilt  # 1.3 s to import: only when downsampling

    sos = butter(4, 0.4 * out_rate, fs=src_rate, output="sos")
    out = v.copy()
    for sl in _segments(t, v, max_gap):
        n = sl.stop - sl.start
        if n > 27:  # sosfiltfilt needs padlen < n; 3·(2·sections + 1) = 27 for order 4
            out[sl] = sosfiltfilt(sos, v[sl])
    return out


def _cubic(t: np.ndarray, v: np.ndarray, g: np.ndarray, out: np.ndarray,
           max_gap: float) -> None:
    """Overwrite ``out`` with a not-a-knot cubic spline through every run of finite samples
    whose intervals do not exceed ``max_gap`` (at least 4 samples); grid times outside a run
    are left as they are (NaN or the linear value of a short run)."""
    from scipy.interpolate import CubicSpline

    ok = np.isfinite(v)
    brk = np.flatnonzero((np.diff(t) > max_gap) | ~ok[1:] | ~ok[:-1]) + 1
    starts = np.concatenate(([0], brk))
    stops = np.concatenate((brk, [t.size]))
    for a, b in zip(starts.tolist(), stops.tolist(), strict=True):
        if b - a < 4 or not ok[a]:
            continue
        lo = np.searchsorted(g, t[a], side="left")
        hi = np.searchsorted(g, t[b - 1], side="right")
        if hi <= lo:
            continue
        tt = (t[a:b] - t[a]).astype(float)
        cs = CubicSpline(tt, v[a:b], bc_type="not-a-knot")
        out[lo:hi] = cs((g[lo:hi] - t[a]).astype(float))


@dataclass(frozen=True)
class LinearPlan:
    """Where each grid time falls among the sample times, for linear interpolation.

    It depends on the sample times, the grid and the longest gap only, so the channels of one
    CAN message (the same time array) share it: :func:`linear_plan` once, :func:`resample`
    per channel with ``plan=``.
    """

    exact: np.ndarray      # grid times equal to a sample time
    exact_src: np.ndarray  # ... and that sample's index
    left: np.ndarray       # index of the sample before each grid time (clipped)
    ok: np.ndarray         # grid times interpolated between ``left`` and ``left + 1``
    weight: np.ndarray     # the weight of sample ``left + 1``


def linear_plan(t: np.ndarray, grid: np.ndarray, max_gap: float) -> LinearPlan:
    """The :class:`LinearPlan` of increasing sample times ``t`` (at least one) on ``grid``
    (both int64 ns)."""
    t = np.asarray(t, dtype=np.int64)
    g = np.asarray(grid, dtype=np.int64)
    j = np.searchsorted(t, g, side="right") - 1  # last sample at or before each grid time
    inside = (j >= 0) & (g <= t[-1])
    jj = np.clip(j, 0, t.size - 2) if t.size > 1 else np.zeros_like(j)
    jc = np.clip(j, 0, t.size - 1)
    exact = inside & (t[jc] == g)
    if t.size > 1:
        between = inside & ~exact & (j <= t.size - 2)
        t0 = t[jj]
        t1 = t[jj + 1]
        span = (t1 - t0).astype(float)
        ok = between & (span <= max_gap) & (span > 0)
        w = np.where(ok, (g - t0) / np.where(span > 0, span, 1.0), 0.0)
    else:
        ok = np.zeros(g.size, dtype=bool)
        w = np.zeros(g.size)
    return LinearPlan(exact, jc[exact], jj, ok, w)


def resample(t: np.ndarray, v: np.ndarray, grid: np.ndarray, *, max_gap: float,
             state: bool = False, cubic: bool = False, plan: LinearPlan | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
    """Values and validity of samples ``(t, v)`` on the grid (all times in ns).

    Parameters
    ----------
    t, v : ndarray
        Increasing sample times (ns) and values (NaN allowed: never bridged).
    grid : ndarray of int64
        Output times, ns.
    max_gap : float
        Longest interval between two samples that may be interpolated (or held), ns.
    state : bool
        Hold the last value (states, enumerations) instead of interpolating.
    cubic : bool
        Interpolate with a cubic spline through each gap-free run instead of straight lines
        (for a slow channel put on a faster grid: linear interpolation of a 50 Hz speed
        message loses 3 % of a 4.7 Hz oscillation's amplitude and 17 % at 12 Hz, a cubic
        spline 0.03 % and 1.3 %; the shaft twist integrated from it inherits the loss).
    plan : LinearPlan, optional
        :func:`linear_plan` of these ``t``, ``grid`` and ``max_gap`` (computed here when
        not given; ignored for states).

    Returns
    -------
    values, valid : ndarray
        Resampled values (NaN where not valid) and the validity mask.
    """
    t = np.asarray(t, dtype=np.int64)
    v = np.asarray(v, dtype=float)
    g = np.asarray(grid, dtype=np.int64)
    out = np.full(g.size, np.nan)
    if t.size == 0:
        return out, np.zeros(g.size, dtype=bool)
    if state:
        j = np.searchsorted(t, g, side="right") - 1  # last sample at or before each grid time
        inside = (j >= 0) & (g <= t[-1])
        jj = np.clip(j, 0, t.size - 1)
        ok = inside & ((g - t[jj]) <= max_gap)
        out[ok] = v[jj[ok]]
    else:
        lp = plan if plan is not None else linear_plan(t, g, max_gap)
        out[lp.exact] = v[lp.exact_src]
        if t.size > 1:
            jj = lp.left
            vi = v[jj] + lp.weight * (v[jj + 1] - v[jj])
            out[lp.ok] = vi[lp.ok]
            if cubic and t.size >= 4:
                lin = out.copy()
                _cubic(t, v, g, out, max_gap)
                out[~np.isfinite(lin)] = np.nan  # the spline never bridges what lines do not
    valid = np.isfinite(out)
    return out, valid
