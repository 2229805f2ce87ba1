"""Streaming rainflow counter: ``process(chunk)`` repeatedly, ``result()`` at any time.

The counter keeps the turning-point gate and the rainflow stack between chunks, so its
counts equal the whole-signal counts *exactly* (same cycles, same order, same indices),
however the signal is split. :func:`ident.fatigue.rainflow` is this counter fed one chunk.
Counters of independent recordings (files) combine with :meth:`RainflowCounter.merge`.
"""

from __future__ import annotations

import warnings
from typing import Any

from ._assemble import RAINFLOW_METHODS, check_residue_policy, cycles_from_segments
from ._engine import Engine, Quantiser
from ._validate import SignalError
from .result import Cycles


class FatigueWarning(UserWarning):
    """The signal was counted but the result deserves attention (e.g. no cycles at all)."""


class RainflowCounter:
    """Stateful rainflow counter of shaft torque (N·m), fed chunk by chunk.

    Parameters
    ----------
    method : {"astm", "fourpoint"}
        ASTM E1049-85 three-point method (default) or the four-point method.
    residue : {"half", "full", "repeated", "discard"}
        Residue policy applied by :meth:`result` (the residue is always returned).
    hysteresis : float
        Hysteresis gate h, N·m (default 0).
    nan_policy : {"raise", "split"}
        ``"raise"`` (default) rejects NaN samples; ``"split"`` ends the current segment at a NaN
        run and starts an independent one at the next finite sample.
    resolution : float, optional
        Quantise every sample first into classes of this width, N·m, centred on
        ``origin + j*resolution`` (class ``j`` holds ``[origin + (j - 1/2)*resolution,
        origin + (j + 1/2)*resolution)``; a turning point carries its class centre). Default
        ``None``: exact values.
    origin : float
        Centre of one class, N·m (default 0), with ``resolution``.
    levels : None
        Not available when streaming: ``levels=K`` classes span the min and max of the whole
        signal, unknown until its end. Use ``resolution`` and ``origin`` (e.g. ``(max - min)/K``
        and ``min`` of a known load range) or :func:`ident.fatigue.rainflow` on the whole signal.

    Attributes
    ----------
    n_samples_ : int
        Samples processed so far.

    Examples
    --------
    >>> counter = RainflowCounter()
    >>> for chunk in ([-2, 1, -3], [5, -1, 3, -4], [4, -2]):
    ...     _ = counter.process(chunk)
    >>> counter.result().total_count
    4.0
    """

    def __init__(
        self,
        method: str = "astm",
        residue: str = "half",
        hysteresis: float = 0.0,
        nan_policy: str = "raise",
        resolution: float | None = None,
        origin: float = 0.0,
        levels: int | None = None,
        *,
        _quantiser: Quantiser | None = None,
    ) -> None:
        if method not in RAINFLOW_METHODS:
            raise ValueError(f"method must be one of {RAINFLOW_METHODS}; got {method!r}")
        check_residue_policy(residue)
        if levels is not None:
            raise ValueError(
                f"levels={levels!r} needs the whole signal: its classes span the signal's min "
                "and max, unknown while streaming. Give the streaming counter a fixed class "
                "width instead, resolution=R (N·m) with origin=O (a class centre, N·m), e.g. "
                "resolution=(max - min)/K, origin=min of the expected load range; or call "
                "rainflow(x, levels=K) on the whole signal"
            )
        self.method = method
        self.residue = residue
        self.hysteresis = float(hysteresis)
        self.nan_policy = nan_policy
        if _quantiser is None and resolution is not None:
            _quantiser = Quantiser.from_resolution(resolution, origin)
        self.quantiser = _quantiser
        self._engine = Engine(method, hysteresis, nan_policy, _quantiser)

    @property
    def n_samples_(self) -> int:
        return self._engine.n_samples

    def process(self, chunk: Any, time: Any = None, *, _all_finite: bool = False
                ) -> RainflowCounter:
        """Count the next chunk of torque samples.

        Parameters
        ----------
        chunk : array_like of float
            Next torque samples, N·m (may be empty).
        time : array_like of float, optional
            Their times, s. Give time with every chunk or with none.

        Returns
        -------
        RainflowCounter
            ``self``, so that calls chain.
        """
        self._engine.feed(chunk, time, _all_finite)
        return self

    def result(self) -> Cycles:
        """Cycles counted so far, as if the signal ended after the last chunk.

        The counter is not changed: more chunks may follow.

        Raises
        ------
        SignalError
            If no sample has been processed yet.
        """
        if self._engine.n_samples == 0:
            raise SignalError(
                "torque signal is empty: this RainflowCounter has not processed any samples; "
                "call process(chunk) with torque samples (N·m) first"
            )
        segments = self._engine.segments()
        if not segments:
            raise SignalError(
                f"torque signal has no finite samples ({self._engine.n_samples} samples, all NaN)"
            )
        cycles = cycles_from_segments(
            segments,
            residue=self.residue,
            method=self.method,
            hysteresis=self.hysteresis,
            n_samples=self._engine.n_samples,
            has_time=bool(self._engine.has_time),
        )
        if len(cycles) == 0 and all(s.residue_v.shape[0] <= 1 for s in segments):
            gate = ""
            if self.hysteresis:
                gate = f" beyond the hysteresis gate of {self.hysteresis:g} N·m"
            warnings.warn(
                f"torque signal is constant{gate} ({self._engine.n_samples} samples): "
                "no load cycles to count",
                FatigueWarning,
                stacklevel=2,
            )
        return cycles

    def merge(self, *others: RainflowCounter) -> RainflowCounter:
        """Combine counters of independent histories (e.g. one per file) into a new counter.

        Each source keeps its own residue (its cycles are counted as if that file were the
        whole history); segment ids are renumbered in order. The returned counter has no live
        segment: further ``process`` calls start another independent history. The inputs are
        not changed.

        Raises
        ------
        ValueError
            If the counters differ in method, residue policy, hysteresis, NaN policy or
        quantisation.
        """
        merged = RainflowCounter(self.method, self.residue, self.hysteresis, self.nan_policy,
                                 _quantiser=self.quantiser)
        mine = (self.method, self.residue, self.hysteresis, self.nan_policy, self.quantiser)
        for c in (self, *others):
            settings = (c.method, c.residue, c.hysteresis, c.nan_policy, c.quantiser)
            if settings != mine:
                raise ValueError(
                    f"cannot merge counters with different settings: {mine} vs {settings}"
                )
            merged._engine.absorb(c._engine)
        return merged


