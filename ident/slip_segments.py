"""Slip events of an overload slip clutch, found in a record for the equation-error fit.

While the clutch sticks, ``T = k·(y − s) + c·ẏ`` with ``s`` the slip accumulated so far;
while it slips, ``T = ±T_s`` and ``s`` grows. In equation-error form the accumulated slip is
a *piecewise-constant twist offset*: constant between slip events, shifted by every event.

Detection (:func:`detect_slip`):

1. The plateau level: the densest bin (width one noise SD) of the upper decile of ``|T|``.
   A slipping clutch holds the torque at ``T_s`` while the twist runs, so the samples pile up
   there; a clutch that never slips has a sparse, decreasing upper tail.
2. Candidate slip runs: runs of at least ``min_run`` samples with ``|T|`` within 4 noise SDs
   of the plateau. Every run ends a stuck segment.
3. Each candidate is kept only if the twist offset fitted on the stuck samples either side of
   it (stiffness, damping, drift common; one offset per segment, solved linearly) jumps by
   more than 5 twist-noise units (σ_T/k); otherwise the neighbouring segments are merged.
   So a torque peak that merely touches the plateau is not taken for a slip.

The slip samples belong to the segment before them; in the clip law
``T = clip(k·(y − s_i) + c·ẏ, −T_s, T_s)`` their unclipped torque exceeds ``T_s`` because
the twist runs on, which is what the clutch does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ident.twist import TwistRecord


@dataclass
class SlipSegmentation:
    """Segmentation of a record by slip events.

    Attributes
    ----------
    segment : ndarray of int
        Stuck-segment index of every sample (slip samples belong to the segment before).
    slipping : ndarray of bool
        Samples classified as slipping (torque on the plateau).
    level : float
        Plateau level, N·m (start value of ``slip_torque``).
    n_events : int
        Confirmed slip events.
    events : list of (float, float)
        Start and end time of each confirmed event, s.
    """

    segment: np.ndarray
    slipping: np.ndarray
    level: float
    n_events: int
    events: list[tuple[float, float]]


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    m = np.concatenate(([0], mask.astype(np.int8), [0]))
    d = np.diff(m)
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(),
                    strict=True))


def plateau_level(torque: np.ndarray, sigma: float) -> float:
    """Level of the densest part of the upper decile of ``|T|``, N·m."""
    a = np.abs(torque)
    top = a[a >= np.percentile(a, 90.0)]
    lo, hi = float(top.min()), float(top.max())
    w = max(sigma, (hi - lo) / 2000.0, 1e-12)
    nb = max(int(np.ceil((hi - lo) / w)), 1)
    h, edges = np.histogram(top, bins=nb, range=(lo, lo + nb * w))
    hs = np.convolve(h, np.ones(5) / 5.0, mode="same")
    i = int(np.argmax(hs))
    centre = 0.5 * (edges[i] + edges[i + 1])
    near = top[np.abs(top - centre) < 4.0 * sigma + w]
    return float(np.median(near)) if near.size else centre


def segment_offsets(rec: TwistRecord, seg: np.ndarray, stuck: np.ndarray, k: float, c: float,
                    drift: float, n_seg: int) -> np.ndarray:
    """Twist offset of every stuck segment for given k, c and drift (linear, closed form).

    ``s_i = mean over the stuck samples of segment i of ((T − c·(ẏ + drift))/k − y_base
    − drift·t)``;
    a segment without stuck samples gets 0.
    """
    z = (rec.torque[stuck] - c * (rec.twist_rate[stuck] + drift)) / k - rec.twist[stuck] \
        - drift * rec.time[stuck]
    ss = seg[stuck]
    num = np.bincount(ss, weights=z, minlength=n_seg)
    cnt = np.bincount(ss, minlength=n_seg)
    return np.where(cnt > 0, num / np.maximum(cnt, 1), 0.0)


def _fit_stuck(rec: TwistRecord, seg: np.ndarray, stuck: np.ndarray, n_seg: int,
               vary_drift: bool, drift: float) -> tuple[float, float, float, np.ndarray]:
    """k, c, drift and segment offsets from the stuck samples (within-segment regression)."""
    ss = seg[stuck]
    cnt = np.maximum(np.bincount(ss, minlength=n_seg), 1)

    def demean(v: np.ndarray) -> np.ndarray:
        return v - (np.bincount(ss, weights=v, minlength=n_seg) / cnt)[ss]

    tq = rec.torque[stuck]
    y = rec.twist[stuck] + (0.0 if vary_drift else drift * rec.time[stuck])
    cols = [demean(y), demean(rec.twist_rate[stuck])]
    if vary_drift:
        cols.append(demean(rec.time[stuck]))
    x = np.linalg.lstsq(np.column_stack(cols), demean(tq), rcond=None)[0]
    k, c = float(x[0]), float(x[1])
    d = float(x[2]) / k if vary_drift else drift
    off = segment_offsets(rec, seg, stuck, k, c, d, n_seg)
    return k, c, d, off


def detect_slip(rec: TwistRecord, sigma: float, *, vary_drift: bool = True,
                drift: float = 0.0, min_run: int = 5) -> tuple[SlipSegmentation, float, float,
                                                                  float, np.ndarray]:
    """Find the slip events and the stuck segments between them.

    Parameters
    ----------
    rec : TwistRecord
        The record (its own NaN segments are kept as segment boundaries).
    sigma : float
        Torque noise SD, N·m.
    vary_drift : bool
        Estimate the twist drift (else use ``drift``, rad/s).
    drift : float
        Fixed drift, rad/s.
    min_run : int
        Shortest slip run, samples.

    Returns
    -------
    seg : SlipSegmentation
    k, c, drift : float
        Stuck-law start values (N·m/rad, N·m·s/rad, rad/s).
    offsets : ndarray
        Segment offsets, rad.
    """
    tq = rec.torque
    level = plateau_level(tq, sigma)
    near = np.abs(np.abs(tq) - level) < 4.0 * sigma + 1e-3 * level
    runs = [(a, b) for a, b in _runs(near) if b - a >= min_run]
    # boundaries: NaN segments always; candidate slip runs until rejected
    nan_start = np.flatnonzero(np.diff(rec.segment) != 0) + 1
    for _ in range(5):
        slipping = np.zeros(tq.size, dtype=bool)
        inc = np.zeros(tq.size, dtype=np.int64)
        for a, b in runs:
            slipping[a:b] = True
            if b < tq.size:
                inc[b] += 1
        inc[nan_start] += 1
        seg = np.cumsum(inc)
        # compact the segment ids
        _, seg = np.unique(seg, return_inverse=True)
        n_seg = int(seg.max()) + 1
        stuck = ~slipping
        k, c, d, off = _fit_stuck(rec, seg, stuck, n_seg, vary_drift, drift)
        if k <= 0:
            break
        tol = 5.0 * sigma / k
        keep = []
        for a, b in runs:
            if b >= tq.size or a == 0:
                continue
            before, after = seg[a], seg[b] if b < tq.size else seg[a]
            if abs(off[after] - off[before]) > tol:
                keep.append((a, b))
        if keep == runs:
            break
        runs = keep
    events = [(float(rec.time[a]), float(rec.time[b - 1])) for a, b in runs]
    if runs:
        lvl = np.abs(tq[slipping])
        level = float(np.median(lvl))
    return (SlipSegmentation(segment=seg, slipping=slipping, level=level, n_events=len(runs),
                             events=events), k, c, d, off)
