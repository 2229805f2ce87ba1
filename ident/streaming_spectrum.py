"""Sliding output-only modal estimate over the last ``window`` seconds of a uniform signal.

:class:`SlidingSpectrum` keeps a ring buffer of the newest ``window · rate`` samples of one
channel (the twist rate ``speed_in − speed_out`` in rad/s, or the shaft torque in N·m) and,
on request, runs :func:`ident.spectral.output_only` (Welch PSD, largest interior resonance
peak, one-mode fit for the natural frequency and damping) on the buffered samples. Memory is
the ring buffer: ``8 · window · rate`` bytes, whatever the length of the stream.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ident.errors import IdentificationError
from ident.spectral import SpectralEstimate, output_only


class SlidingSpectrum:
    """Ring buffer of a uniform signal with an output-only modal estimate on demand.

    Parameters
    ----------
    rate : float
        Sample rate of the pushed samples, Hz.
    window : float
        Length of the sliding window, s.
    quantity : {"twist rate", "torque"}
        What the samples are: the twist rate (rad/s; the PSD of a velocity peaks at ω_n) or
        the shaft torque (N·m).
    fmin, fmax : float, optional
        Band searched for the mode, Hz (``fmax`` default: a quarter of ``rate``).
    resolution : float, optional
        Welch resolution, Hz (default ``2.5 / window``: about seven half-overlapping
        segments in a full window).

    Attributes
    ----------
    n_pushed_ : int
        Samples pushed so far.
    """

    def __init__(self, rate: float, window: float, quantity: str = "twist rate", *,
                 fmin: float = 0.3, fmax: float | None = None,
                 resolution: float | None = None) -> None:
        if not (rate > 0 and window > 0):
            raise ValueError(f"rate (Hz) and window (s) must be > 0; got {rate}, {window}")
        if quantity not in ("twist rate", "torque"):
            raise ValueError(f"quantity must be 'twist rate' or 'torque'; got {quantity!r}")
        self.rate = float(rate)
        self.window = float(window)
        self.quantity = quantity
        self.fmin = fmin
        self.fmax = fmax
        self.resolution = resolution if resolution is not None else 2.5 / self.window
        self._size = max(16, int(round(self.window * self.rate)))
        self._buf = np.full(self._size, np.nan)
        self._pos = 0
        self.n_pushed_ = 0

    def push(self, values: np.ndarray) -> None:
        """Append samples (NaN allowed: the estimate uses the longest finite run)."""
        v = np.asarray(values, dtype=float)
        if v.size >= self._size:
            v = v[-self._size:]
            self._buf[:] = v
            self._pos = 0
        else:
            end = self._pos + v.size
            if end <= self._size:
                self._buf[self._pos:end] = v
            else:
                k = self._size - self._pos
                self._buf[self._pos:] = v[:k]
                self._buf[:end - self._size] = v[k:]
            self._pos = end % self._size
        self.n_pushed_ += int(np.asarray(values).size)

    @property
    def seconds(self) -> float:
        """Length of the buffered data, s (at most ``window``)."""
        return min(self.n_pushed_, self._size) / self.rate

    def samples(self) -> np.ndarray:
        """The buffered samples, oldest first (at most one window)."""
        n = min(self.n_pushed_, self._size)
        ordered = np.concatenate((self._buf[self._pos:], self._buf[:self._pos]))
        return ordered[self._size - n:]

    def estimate(self) -> SpectralEstimate:
        """Natural frequency (Hz) and damping ratio of the buffered window.

        Raises
        ------
        IdentificationError
            When the window holds too few samples or no resonance peak.
        """
        y = self.samples()
        if np.count_nonzero(np.isfinite(y)) < 64:
            raise IdentificationError(
                f"{np.count_nonzero(np.isfinite(y))} finite {self.quantity} sample(s) in the "
                "window; at least 64 are needed for a spectrum")
        time = np.arange(y.size) / self.rate
        resolution = max(self.resolution, 4.0 * self.rate / max(y.size, 1))
        if self.quantity == "twist rate":
            # output_only's own twist-rate path (velocity spectrum model): ω_in − ω_out
            # with the difference already formed
            table = pd.DataFrame({"time": time, "speed_in": y, "speed_out": np.zeros(y.size)})
            return output_only(table, channel="auto", fmin=self.fmin, fmax=self.fmax,
                               resolution=resolution)
        table = pd.DataFrame({"time": time, "torque": y})
        return output_only(table, channel="torque", fmin=self.fmin, fmax=self.fmax,
                           resolution=resolution)
