"""Streaming, gap-aware linear resampling onto the ingest grid, chunk by chunk.

:func:`pipelines.recordings.resample.resample` puts a whole channel onto the uniform grid
``t_start + round(k · 1e9/rate)`` ns (``k = 0, 1, …``). :class:`StreamResampler` does the same
for samples that arrive in time order, a few at a time, with bounded memory (it keeps the
last sample only), and gives **the same floats**: grid points on a sample take its value;
between two samples ``t0 < g < t1`` with ``t1 − t0 ≤ max_gap`` the value is
``v0 + w·(v1 − v0)`` with ``w = (g − t0)/(t1 − t0)`` computed as in the batch function; every
other grid point (before the first sample, across a longer gap, after the last sample) is NaN.

A grid point is emitted once it is decided: when a sample at or after it has arrived, or when
the caller's clock (the newest frame time on the bus) is more than ``max_gap`` past the last
sample, so that no later sample can bridge it. :meth:`StreamResampler.finish` emits NaN up to
the end of the record.

Differences from the batch ingest, which the caller must keep away to get equal samples:
samples whose time does not increase are dropped (the batch sorts non-monotonic samples and
keeps the first of equal times, so the two agree when times never step back), and no
anti-alias filter is run (the batch filters only sources faster than 1.25 × the grid rate).
"""

from __future__ import annotations

import numpy as np


class StreamResampler:
    """Linear, gap-aware resampling of one channel onto a uniform grid, fed in time order.

    Parameters
    ----------
    t_start : int
        Grid origin, ns (grid point 0).
    rate : float
        Grid rate, Hz.
    max_gap : float
        Longest interval between two samples that is interpolated, ns.

    Attributes
    ----------
    next_index_ : int
        Index of the next grid point to be emitted.
    dropped_ : int
        Samples dropped because their time did not increase.
    last_time_ : int or None
        Time of the newest accepted sample, ns.
    """

    def __init__(self, t_start: int, rate: float, max_gap: float) -> None:
        if not (rate > 0 and np.isfinite(rate)):
            raise ValueError(f"grid rate must be a finite rate > 0, Hz; got {rate}")
        self.t_start = int(t_start)
        self.rate = float(rate)
        self.max_gap = float(max_gap)
        self._step = 1e9 / self.rate
        self.next_index_ = 0
        self.dropped_ = 0
        self.last_time_: int | None = None
        self._last_value = np.nan

    def grid(self, start: int, stop: int) -> np.ndarray:
        """Grid times of indices ``[start, stop)``, ns (the batch ingest's formula)."""
        return self.t_start + np.round(np.arange(start, stop) * self._step).astype(np.int64)

    def index_at_or_before(self, t_ns: int) -> int:
        """Largest grid index whose time is at most ``t_ns`` (−1 before the origin)."""
        k = int(np.floor((t_ns - self.t_start) / self._step)) + 1
        # the grid is rounded: step the estimate until it is exact
        while k > 0 and int(self.grid(k - 1, k)[0]) > t_ns:
            k -= 1
        while int(self.grid(k, k + 1)[0]) <= t_ns:
            k += 1
        return k - 1

    def push(self, t: np.ndarray, v: np.ndarray, now: int | None = None
             ) -> tuple[int, np.ndarray]:
        """Add samples (times ns, increasing; values SI) and emit the decided grid points.

        Parameters
        ----------
        t, v : ndarray
            New sample times (int64 ns) and values.
        now : int, optional
            Newest time seen on the bus, ns: grid points more than ``max_gap`` after the last
            sample and not after ``now`` are emitted as NaN.

        Returns
        -------
        start, values : int, ndarray
            Grid index of the first emitted value, and the emitted values.
        """
        t = np.asarray(t, dtype=np.int64)
        v = np.asarray(v, dtype=float)
        if t.size:
            prev = self.last_time_ if self.last_time_ is not None else np.iinfo(np.int64).min
            prior = np.concatenate(([prev], t[:-1]))
            keep = t > np.maximum.accumulate(prior)
            if not keep.all():
                self.dropped_ += int(np.count_nonzero(~keep))
                t, v = t[keep], v[keep]
        start = self.next_index_
        if t.size == 0:
            end = self._nan_horizon(now)
            return start, self._emit_nan(end)
        if self.last_time_ is not None:
            ts = np.concatenate(([self.last_time_], t))
            vs = np.concatenate(([self._last_value], v))
        else:
            ts, vs = t, v
        stop = max(self.index_at_or_before(int(ts[-1])) + 1, start)
        g = self.grid(start, stop)
        out = self._interp(ts, vs, g, first_sample=self.last_time_ is None)
        self.next_index_ = stop
        self.last_time_ = int(ts[-1])
        self._last_value = float(vs[-1])
        tail = self._emit_nan(self._nan_horizon(now))
        return start, np.concatenate((out, tail)) if tail.size else out

    def _interp(self, t: np.ndarray, v: np.ndarray, g: np.ndarray, first_sample: bool
                ) -> np.ndarray:
        out = np.full(g.size, np.nan)
        if g.size == 0:
            return out
        j = np.searchsorted(t, g, side="right") - 1
        inside = (j >= 0) & (g <= t[-1])
        jc = np.clip(j, 0, t.size - 1)
        exact = inside & (t[jc] == g)
        out[exact] = v[jc[exact]]
        if t.size > 1:
            jj = np.clip(j, 0, t.size - 2)
            between = inside & ~exact & (j <= t.size - 2)
            t0 = t[jj]
            t1 = t[jj + 1]
            span = (t1 - t0).astype(float)
            ok = between & (span <= self.max_gap) & (span > 0)
            w = np.where(ok, (g - t0) / np.where(span > 0, span, 1.0), 0.0)
            vi = v[jj] + w * (v[jj + 1] - v[jj])
            out[ok] = vi[ok]
        return out

    def _nan_horizon(self, now: int | None) -> int:
        """One past the last grid index that is NaN whatever arrives later.

        Later samples come at or after ``now``. A grid point before ``now`` and after the last
        sample can only lie between the last sample and one at or after ``now``: when that
        span exceeds ``max_gap`` (or there is no sample yet) it is NaN.
        """
        if now is None:
            return self.next_index_
        if self.last_time_ is not None and now - self.last_time_ <= self.max_gap:
            return self.next_index_
        return max(self.next_index_, self.index_at_or_before(int(now) - 1) + 1)

    def _emit_nan(self, end: int) -> np.ndarray:
        n = max(0, end - self.next_index_)
        self.next_index_ += n
        return np.full(n, np.nan)

    def finish(self, n_total: int) -> tuple[int, np.ndarray]:
        """Emit NaN for the grid points left up to index ``n_total`` (exclusive)."""
        start = self.next_index_
        return start, self._emit_nan(n_total)
