"""Turning points (reversals) of shaft torque: exact values, plateaus, NaN runs, hysteresis.

Rules (shared with the rainflow counter, which uses the same compiled detector):

* Values are the exact samples (N·m) by default. ``levels=K`` / ``resolution=R`` quantise
  every sample into load classes first (conventions in :mod:`ident.fatigue.rainflow`); a run
  of samples in one class is then a plateau and a turning point carries its class centre.
* The first and the last sample of every finite segment are turning points.
* On a plateau the turning point is the plateau's last sample.
* ``hysteresis=h`` (N·m): a reversal is accepted only once the torque has moved back by more
  than ``h`` from it; moves of at most ``h`` are filtered out. With ``h > 0`` a trailing move
  of at most ``h`` after the last extreme is dropped (the last extreme is the endpoint).
* NaN samples: ``nan_policy="raise"`` (default) raises :class:`SignalError`;
  ``nan_policy="split"`` ends the segment at each NaN run and starts a new one after it —
  a NaN run is never bridged. ``TurningPoints.segment`` tells the segments apart.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._engine import Engine, Quantiser, check_levels, levels_quantiser
from ._validate import SignalError, as_signal
from .result import TurningPoints


class TurningPointDetector:
    """Stateful turning-point detector, fed chunk by chunk (result independent of the split).

    Parameters
    ----------
    hysteresis : float
        Hysteresis gate h, N·m (default 0).
    nan_policy : {"raise", "split"}
        See the module docstring.
    resolution : float, optional
        Class width, N·m, of an optional quantisation (classes centred on
        ``origin + j*resolution``); default exact.
    origin : float
        A class centre, N·m (default 0).
    """

    def __init__(self, hysteresis: float = 0.0, nan_policy: str = "raise",
                 resolution: float | None = None, origin: float = 0.0, *,
                 _quantiser: Quantiser | None = None) -> None:
        self.hysteresis = float(hysteresis)
        self.nan_policy = nan_policy
        if _quantiser is None and resolution is not None:
            _quantiser = Quantiser.from_resolution(resolution, origin)
        self._engine = Engine("turning", hysteresis, nan_policy, _quantiser)

    def process(self, chunk: Any, time: Any = None, *, _all_finite: bool = False
                ) -> TurningPointDetector:
        """Examine the next chunk of torque samples (N·m), with optional times (s)."""
        self._engine.feed(chunk, time, _all_finite)
        return self

    def result(self) -> TurningPoints:
        """Turning points so far, as if the signal ended after the last chunk."""
        if self._engine.n_samples == 0:
            raise SignalError(
                "torque signal is empty: no samples processed; call process(chunk) first"
            )
        segs = self._engine.segments()
        if not segs:
            raise SignalError(
                f"torque signal has no finite samples ({self._engine.n_samples} samples, all NaN)"
            )
        has_t = bool(self._engine.has_time)
        return TurningPoints(
            value=np.concatenate([s.residue_v for s in segs]),
            index=np.concatenate([s.residue_i for s in segs]),
            time=np.concatenate([s.residue_t for s in segs]) if has_t else None,
            segment=np.concatenate(
                [np.full(s.residue_v.shape[0], k, np.int64) for k, s in enumerate(segs)]
            ),
            n_samples=self._engine.n_samples,
        )


def turning_points(
    torque: Any, time: Any = None, *, hysteresis: float = 0.0, nan_policy: str = "raise",
    levels: int | None = None, resolution: float | None = None, origin: float = 0.0,
) -> TurningPoints:
    """Turning points of a shaft-torque signal.

    Parameters
    ----------
    torque : array_like of float
        Shaft torque samples, N·m.
    time : array_like of float, optional
        Sample times, s.
    hysteresis : float
        Hysteresis gate h, N·m (default 0: every change of direction).
    nan_policy : {"raise", "split"}
        ``"raise"`` rejects NaN samples; ``"split"`` gives each NaN-free run its own segment.
    levels, resolution, origin
        Optional quantisation, as in :func:`ident.fatigue.rainflow` (default exact).

    Returns
    -------
    TurningPoints
        Value (N·m), index, time (s) and segment of every turning point.

    Examples
    --------
    >>> turning_points([0.0, 1.0, 1.0, 0.5, 2.0]).index.tolist()
    [0, 2, 3, 4]
    """
    quantiser: Quantiser | None = None
    all_finite = False
    if levels is not None:
        check_levels(levels)
        if resolution is not None:
            raise ValueError("give levels=K or resolution=R (N·m), not both")
        torque = as_signal(torque, name="torque chunk")
        quantiser, all_finite = levels_quantiser(levels, torque)
    detector = TurningPointDetector(hysteresis, nan_policy, resolution, origin,
                                    _quantiser=quantiser)
    return detector.process(torque, time, _all_finite=all_finite).result()
