"""Rainflow counting of shaft torque: ASTM E1049-85 three-point and the four-point method.

Conventions
-----------
* The signal is shaft torque in N·m; ranges are peak-to-valley, amplitudes half of that.
* Turning points are exact sample values by default. ``levels=K`` or ``resolution=R``
  quantise every sample into load classes first (see *Quantisation*). The first and the
  last sample of every finite segment are turning points; on a plateau the turning point is
  the plateau's last sample (as in the ``rainflow`` package).
* ``method="astm"`` (ASTM E1049-85, 5.4.4, three-point): a range Y that contains the starting
  point is counted as a half cycle at once. ``method="fourpoint"`` (ISO 12110-2, DIN 45667):
  only closed cycles are extracted; the inner range of four consecutive turning points is
  closed when it is ``<=`` both neighbouring ranges. Both leave the same residue and the same
  set of closed cycles; they differ only in the order of the output.
* The residue (the open turning points left at the end) is always returned, and
  ``residue=`` says how it enters the counts: ``"half"`` (default, ASTM) each residue range
  is a half cycle; ``"full"`` each is a full cycle (conservative); ``"repeated"`` the cycles of
  the residue repeated once (ASTM 5.4.5, rainflow of the repeated history); ``"discard"`` the
  residue is not counted.

Hysteresis
----------
``hysteresis=h`` (N·m) accepts a reversal only once the torque has moved back by more than
``h``; this removes the small cycles (range ``<= h``) and keeps the larger ones. With ``h=0``
every change of direction counts.

Quantisation (optional; default exact)
--------------------------------------
``levels=K`` reproduces ``fatpack.find_reversals(y, k=K)`` (same float arithmetic, so the
counts match fatpack's): with ``w = (max - min)/K`` over the finite samples, there are
``K + 1`` classes centred on ``min + j*w`` (``j = 0..K``); class ``j`` holds
``[min + (j - 1/2)*w, min + (j + 1/2)*w)`` — left-closed, so a sample exactly on an edge goes
to the upper class (``numpy.digitize``) — and a turning point carries its class *centre*.
Consecutive samples in one class form a plateau. ``resolution=R`` (with ``origin=O``, default
0) uses classes of width ``R`` centred on ``O + j*R`` with the same rules; it needs no
min/max and works when streaming. ``hysteresis`` applies after quantisation.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ._assemble import (  # noqa: F401  (re-exported)
    RAINFLOW_METHODS,
    RESIDUE_POLICIES,
    check_residue_policy,
    cycles_from_segments,
    repeated_residue_pairs,
)
from ._engine import Quantiser, check_levels, levels_quantiser
from ._validate import as_signal
from .result import Cycles

if TYPE_CHECKING:
    from .stream import RainflowCounter

def rainflow(
    torque: Any,
    time: Any = None,
    *,
    method: str = "astm",
    residue: str = "half",
    hysteresis: float = 0.0,
    nan_policy: str = "raise",
    levels: int | None = None,
    resolution: float | None = None,
    origin: float = 0.0,
) -> Cycles:
    """Rainflow-count a shaft-torque signal.

    Parameters
    ----------
    torque : array_like of float
        Shaft torque samples, N·m.
    time : array_like of float, optional
        Sample times, s (same length); when given, every cycle carries start and end time.
    method : {"astm", "fourpoint"}
        ASTM E1049-85 three-point method or the four-point method (see module docstring).
    residue : {"half", "full", "repeated", "discard"}
        How the residue enters the counts; the residue itself is always in
        ``Cycles.residue``.
    hysteresis : float
        Hysteresis gate h, N·m (default 0: no gate).
    nan_policy : {"raise", "split"}
        ``"raise"`` (default): NaN samples are an error. ``"split"``: each NaN-free run is
        counted as its own history (own endpoints and residue); NaN runs are never bridged.
    levels : int, optional
        Quantise into fatpack's ``k = levels`` classes over [min, max] first (module
        docstring: class ``j`` centred on ``min + j*(max - min)/levels``; a turning point
        carries its class centre). Default ``None``: exact.
    resolution : float, optional
        Quantise into classes of this width, N·m, centred on ``origin + j*resolution``
        (exclusive with ``levels``).
    origin : float
        A class centre, N·m (default 0), with ``resolution``.

    Returns
    -------
    Cycles
        One record per counted cycle (from, to, range, mean, count, indices, times) and the
        residue.

    Raises
    ------
    SignalError
        Non-numeric, multi-dimensional or NaN-laden (with ``nan_policy="raise"``) input.

    Examples
    --------
    >>> c = rainflow([-2, 1, -3, 5, -1, 3, -4, 4, -2])
    >>> sorted(zip(c.range.tolist(), c.count.tolist()))[:3]
    [(3.0, 0.5), (4.0, 0.5), (4.0, 1.0)]
    """
    from .stream import RainflowCounter  # the batch count is the streaming count in one chunk

    quantiser: Quantiser | None = None
    all_finite = False
    if levels is not None:
        check_levels(levels)
        if resolution is not None:
            raise ValueError("give levels=K or resolution=R (N·m), not both")
        torque = as_signal(torque, name="torque chunk")
        quantiser, all_finite = levels_quantiser(levels, torque)
    counter: RainflowCounter = RainflowCounter(
        method=method, residue=residue, hysteresis=hysteresis, nan_policy=nan_policy,
        resolution=resolution, origin=origin, _quantiser=quantiser,
    )
    return counter.process(torque, time, _all_finite=all_finite).result()
