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

import numpy as np

from . import _kernel as K
from ._engine import Quantiser, RawSegment, check_levels, levels_quantiser
from ._validate import as_signal
from .result import Cycles, TurningPoints

if TYPE_CHECKING:
    from .stream import RainflowCounter

RESIDUE_POLICIES = ("half", "full", "repeated", "discard")
RAINFLOW_METHODS = ("astm", "fourpoint")


def check_residue_policy(residue: str) -> None:
    if residue not in RESIDUE_POLICIES:
        raise ValueError(f"residue must be one of {RESIDUE_POLICIES}; got {residue!r}")


def repeated_residue_pairs(
    rv: np.ndarray, ri: np.ndarray, rt: np.ndarray
) -> tuple[np.ndarray, ...]:
    """Closed cycles of the residue repeated once (four-point on ``residue + residue``).

    The join is re-examined for turning points, so a residue that ends where it starts is
    handled like fatpack's ``concatenate_reversals``. Returns from/to value, index and time.
    """
    n = rv.shape[0]
    if n < 2:
        empty = np.empty(0)
        return empty, empty, np.empty(0, np.int64), np.empty(0, np.int64), empty, empty
    doubled = np.concatenate((rv, rv))
    si, sf = K.new_state()
    cap = 2 * n + 4
    sv, sidx, st = np.empty(cap), np.empty(cap, np.int64), np.empty(cap)
    out = (np.empty(cap), np.empty(cap), np.empty(cap, np.int64), np.empty(cap, np.int64),
           np.empty(cap), np.empty(cap), np.empty(cap, np.int8))
    K.scan_exact(doubled, np.zeros(1), False, 0, 2, si, sf, sv, sidx, st, *out,
                 np.empty(cap), np.empty(cap, np.int64), np.empty(1))
    K.finish(2, False, si, sf, sv, sidx, st, *out)
    m = int(si[K.I_NOUT])
    closed = out[6][:m] == K.KIND_CLOSED
    pos_f = out[2][:m][closed] % n
    pos_t = out[3][:m][closed] % n
    return out[0][:m][closed], out[1][:m][closed], ri[pos_f], ri[pos_t], rt[pos_f], rt[pos_t]


def _segment_ids(n: int, sid: int) -> np.ndarray:
    """``n`` copies of segment id ``sid`` (zeros come lazily zeroed from the allocator)."""
    return np.zeros(n, np.int64) if sid == 0 else np.full(n, sid, np.int64)


def cycles_from_segments(
    segments: list[RawSegment],
    *,
    residue: str,
    method: str,
    hysteresis: float,
    n_samples: int,
    has_time: bool,
) -> Cycles:
    """Apply the residue policy to raw detector output and build the :class:`Cycles`."""
    cols: list[list[np.ndarray]] = [[] for _ in range(9)]
    res_parts: list[list[np.ndarray]] = [[] for _ in range(4)]
    for sid, seg in enumerate(segments):
        keep: Any = slice(None)
        if residue in ("discard", "repeated"):
            keep = seg.kind == K.KIND_CLOSED
        kind = seg.kind[keep]
        if residue == "half":
            count = np.where(kind == K.KIND_CLOSED, 1.0, 0.5)
        else:
            count = np.ones(kind.shape[0])
        parts = [seg.fv[keep], seg.tv[keep], seg.fi[keep], seg.ti[keep], seg.ft[keep],
                 seg.tt[keep], kind, count]
        if residue == "repeated":
            extra = repeated_residue_pairs(seg.residue_v, seg.residue_i, seg.residue_t)
            m = extra[0].shape[0]
            parts = [np.concatenate((p, e)) for p, e in zip(parts[:6], extra, strict=True)] + [
                np.concatenate((kind, np.full(m, K.KIND_REPEATED, np.int8))),
                np.concatenate((count, np.ones(m))),
            ]
        parts.append(_segment_ids(parts[0].shape[0], sid))
        for j, p in enumerate(parts):
            cols[j].append(p)
        res_parts[0].append(seg.residue_v)
        res_parts[1].append(seg.residue_i)
        res_parts[2].append(seg.residue_t)
        res_parts[3].append(_segment_ids(seg.residue_v.shape[0], sid))
    dtypes = [float, float, np.int64, np.int64, float, float, np.int8, float, np.int64]
    c = [np.concatenate(p) if len(p) > 1 else (p[0] if p else np.empty(0, d))
         for p, d in zip(cols, dtypes, strict=True)]
    r = [np.concatenate(p) if len(p) > 1 else (p[0] if p else np.empty(0, d))
         for p, d in zip(res_parts, [float, np.int64, float, np.int64], strict=True)]
    res = TurningPoints(value=r[0], index=r[1], time=r[2] if has_time else None,
                        segment=r[3], n_samples=n_samples)
    return Cycles(
        from_value=c[0], to_value=c[1], count=c[7], start_index=c[2], end_index=c[3],
        start_time=c[4] if has_time else None, end_time=c[5] if has_time else None,
        kind=c[6], segment=c[8], residue=res, method=method, residue_policy=residue,
        hysteresis=hysteresis, n_samples=n_samples,
    )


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
