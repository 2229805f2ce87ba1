"""From the detector's raw segments to :class:`~ident.fatigue.result.Cycles`: the residue
policies (half, full, repeated, discard) and the methods' names.

Shared by the batch count (:mod:`.rainflow`) and the streaming count (:mod:`.stream`), which
import it; neither imports the other at module level.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _kernel as K
from ._engine import RawSegment
from .result import Cycles, TurningPoints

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
