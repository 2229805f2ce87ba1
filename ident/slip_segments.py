"""Slip events of an overload slip clutch, found in a record for the equation-error fit.

While the clutch sticks, ``T = k·(y − s) + c·ẏ`` with ``s`` the slip accumulated so far;
while it slips, ``T = ±T_s`` and ``s`` grows. In equation-error form the accumulated slip is
a *piecewise-constant twist offset*: constant between slip events, shifted by every event.

Detection (:func:`detect_slip`):

1. The plateau level: the sharpest density peak (bins of one noise SD, against a local
   baseline) in the upper half of ``|T|``. A slipping clutch holds the torque at ``T_s``
   while the twist runs, so the samples pile up there; a clutch that never slips has no
   such spike. With a breakaway
   torque ``T_b > T_s`` the stuck torque peaks above the plateau before every slip (the
   torque rises to ``T_b``, then drops to ``T_s``), so the plateau is not at the top of the
   range: the whole upper half is searched.
2. Candidate slip runs: runs of at least ``min_run`` samples with ``|T|`` within 4 noise SDs
   of the plateau. Every run ends a stuck segment.
3. Each candidate is kept only if the twist offset fitted on the stuck samples either side of
   it (stiffness, damping, drift common; one offset per segment, solved linearly) jumps by
   more than :data:`JUMP_UNITS` = 5 twist-noise units (σ_T/k); otherwise the neighbouring
   segments are merged.
   So a torque peak that merely touches the plateau is not taken for a slip.
4. A run with :data:`LOCAL_S` of stuck samples on both sides (no other run, no NaN gap
   there) must also show the jump there: the stuck offset ``(T − c·ẏ)/k − y`` averaged over
   those samples must move across the run by more than the same tolerance. The offsets of
   whole stretches also differ by the twist error's wander between them (integrated speed
   noise, a few mrad over seconds), which the drift spline takes up only later; a true slip
   moves the twist within the run itself. Runs in a burst (closer than :data:`LOCAL_S`)
   are judged by step 3 alone.

The slip samples belong to the segment before them. The fitted law is the physical one given
the detected state (:func:`ident.laws.slip_stick_law`): ``k·(y − s_i) + c·ẏ`` while stuck
(up to the breakaway torque, unclipped), ``±T_s`` while slipping. The breakaway torque is
the stuck torque at the onset of each event (:func:`breakaway_peaks`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ident.char_start import normal_lstsq
from ident.twist import TwistRecord, true_runs

#: a slip run is kept when the twist offset jumps across it by more than this many
#: twist-noise units σ_T/k (σ_T the torque noise SD, N·m; k the stiffness, N·m/rad)
JUMP_UNITS = 5.0

#: stuck samples either side of a slip run, s, over which its local jump is measured
LOCAL_S = 0.02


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
    sign : ndarray
        0 where stuck, ±1 (the slip direction) where slipping.
    onsets : list of int
        First slipping sample of each confirmed event.
    """

    segment: np.ndarray
    slipping: np.ndarray
    level: float
    n_events: int
    events: list[tuple[float, float]]
    sign: np.ndarray
    onsets: list[int]


def plateau_level(torque: np.ndarray, sigma: float) -> float:
    """Level of the sharpest density peak in the upper half of ``|T|``, N·m.

    The histogram (bins of one noise SD) is divided by a local baseline, the median of the
    bins 4 to 25 bins either side: a plateau is a spike a few noise SDs wide standing well
    above the density of the stuck motion around it (whose bulk, e.g. near the mean load,
    is broad and lumpy, but not several times denser than its own neighbourhood). Of the
    bins that stand as sharply (a ratio of at least half the sharpest, and 1.5), the one
    with the largest Poisson excess ``(h − base)/√base`` is taken.
    """
    a = np.abs(torque)
    half = float(np.percentile(a, 50.0))
    top = a[a >= half]
    hi = float(top.max())
    w = max(sigma, (hi - half) / 2000.0, 1e-12)
    # the histogram starts 26 bins below the median, so that the baseline of the lowest
    # searched bins sees the real density there (zeros would make the median's own
    # neighbourhood look like a spike); above the maximum the density is truly zero
    lo = max(half - 26.0 * w, float(a.min()))
    nb = max(int(np.ceil((hi - lo) / w)), 1)
    h, edges = np.histogram(a[a >= lo], bins=nb, range=(lo, lo + nb * w))
    hs = np.convolve(h, np.ones(3) / 3.0, mode="same")
    pad = np.concatenate((np.zeros(25), hs, np.zeros(25)))
    base = np.empty(nb)
    for i in range(nb):
        j = i + 25
        base[i] = np.median(np.concatenate((pad[j - 25:j - 3], pad[j + 4:j + 26])))
    # relative height: the bulk of a random-load record is lumpy on the noise scale, but
    # a plateau stands several times above its neighbourhood
    floor = max(5.0, 0.05 * float(np.median(hs)))
    ratio = hs / np.maximum(base, floor)
    ratio[edges[1:] <= half] = -np.inf  # only the upper half of |T| is searched
    # of the bins that stand as sharply (at least half the sharpest ratio, and 1.5), the
    # one with the most significant excess over its baseline: a breakaway's peaks pile up
    # at one torque too, a few counts a bin where the density above them is nil, so their
    # ratio can equal the slip plateau's (slip-03: 2.07 against 2.08) on a tenth of its
    # samples
    sharp = ratio >= max(0.5 * float(np.max(ratio)), 1.5)
    if np.any(sharp):
        z = np.where(sharp, (hs - base) / np.sqrt(np.maximum(base, floor)), -np.inf)
        i = int(np.argmax(z))
    else:
        i = int(np.argmax(ratio))
    centre = 0.5 * (edges[i] + edges[i + 1])
    near = top[np.abs(top - centre) < 4.0 * sigma + w]
    return float(np.median(near)) if near.size else centre


def segment_offsets(torque: np.ndarray, y: np.ndarray, yd: np.ndarray, seg: np.ndarray,
                    stuck: np.ndarray, k: float, c: float, n_seg: int) -> np.ndarray:
    """Twist offset of every stuck segment for given k and c (linear, closed form).

    ``s_i = mean over the stuck samples of segment i of ((T − c·ẏ)/k − y)``, with ``y`` and
    ``ẏ`` the twist and rate including the nuisance drift (and scale) terms; a segment
    without stuck samples gets 0.
    """
    z = (torque[stuck] - c * yd[stuck]) / k - y[stuck]
    ss = seg[stuck]
    num = np.bincount(ss, weights=z, minlength=n_seg)
    cnt = np.bincount(ss, minlength=n_seg)
    return np.where(cnt > 0, num / np.maximum(cnt, 1), 0.0)


def _fit_stuck(rec: TwistRecord, seg: np.ndarray, stuck: np.ndarray, n_seg: int,
               vary_drift: bool, drift: float, vary_scale: bool
               ) -> tuple[float, float, float, float, np.ndarray]:
    """k, c, drift, scale and segment offsets from the stuck samples (within-segment
    regression)."""
    ss = seg[stuck]
    cnt = np.maximum(np.bincount(ss, minlength=n_seg), 1)

    def demean(v: np.ndarray) -> np.ndarray:
        return v - (np.bincount(ss, weights=v, minlength=n_seg) / cnt)[ss]

    tq = rec.torque[stuck]
    y = rec.twist[stuck] + (0.0 if vary_drift else drift * rec.time[stuck])
    cols = [demean(y), demean(rec.twist_rate[stuck])]
    if vary_drift:
        cols.append(demean(rec.time[stuck]))
    basis = rec.scale_basis if vary_scale else None
    if basis is not None:
        cols.append(demean(basis[stuck]))
    x = normal_lstsq(np.column_stack(cols), demean(tq))
    k, c = float(x[0]), float(x[1])
    d = float(x[2]) / k if vary_drift else drift
    e = float(x[-1]) / k if basis is not None else 0.0
    yy, yyd = _stuck_twist(rec, d, e)
    off = segment_offsets(rec.torque, yy, yyd, seg, stuck, k, c, n_seg)
    return k, c, d, e, off


def _stuck_twist(rec: TwistRecord, d: float, e: float) -> tuple[np.ndarray, np.ndarray]:
    """The twist (rad) and its rate (rad/s) the stuck law sees: the record's with the drift
    ``d`` (rad/s) and the speed-scale term ``e`` (its basis, where the record has one)."""
    yy = rec.twist + d * rec.time
    yyd = rec.twist_rate + d
    if e and rec.scale_basis is not None and rec.scale_rate is not None:
        yy = yy + e * rec.scale_basis
        yyd = yyd + e * rec.scale_rate
    return yy, yyd


def _local_jumps(rec: TwistRecord, runs: list[tuple[int, int]], k: float, c: float,
                 d: float, e: float) -> np.ndarray:
    """The stuck offset's jump across each run, rad, from :data:`LOCAL_S` of samples either
    side (the stuck law with stiffness ``k``, damping ``c``, drift ``d`` and scale ``e``);
    NaN where another run or a NaN segment boundary lies within that span."""
    n = max(2, int(round(LOCAL_S * rec.rate)))
    out = np.full(len(runs), np.nan)
    if not runs or k <= 0:
        return out
    yy, yyd = _stuck_twist(rec, d, e)
    sg = rec.segment
    for i, (a, b) in enumerate(runs):
        lo = runs[i - 1][1] if i else 0
        hi = runs[i + 1][0] if i + 1 < len(runs) else rec.torque.size
        if a - n < lo or b + n > hi or sg[a - n] != sg[a - 1] or sg[b] != sg[b + n - 1]:
            continue
        pre, post = slice(a - n, a), slice(b, b + n)
        s0 = np.mean((rec.torque[pre] - c * yyd[pre]) / k - yy[pre])
        s1 = np.mean((rec.torque[post] - c * yyd[post]) / k - yy[post])
        out[i] = s1 - s0
    return out


def detect_slip(rec: TwistRecord, sigma: float, *, vary_drift: bool = True,
                drift: float = 0.0, vary_scale: bool = False, min_run: int = 5
                ) -> tuple[SlipSegmentation, float, float, float, float, np.ndarray]:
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
    vary_scale : bool
        Estimate the speed-sensor scale term (``rec.scale_basis``) as well.
    min_run : int
        Shortest slip run, samples.

    Returns
    -------
    seg : SlipSegmentation
    k, c, drift, scale : float
        Stuck-law start values (N·m/rad, N·m·s/rad, rad/s, 1).
    offsets : ndarray
        Segment offsets, rad.
    """
    tq = rec.torque
    level = plateau_level(tq, sigma)
    near = np.abs(np.abs(tq) - level) < 4.0 * sigma + 1e-3 * level
    runs = [(a, b) for a, b in true_runs(near) if b - a >= min_run]
    # boundaries: NaN segments always; candidate slip runs until rejected
    nan_start = np.flatnonzero(np.diff(rec.segment) != 0) + 1
    def segmentation(runs: list[tuple[int, int]]) -> tuple[np.ndarray, np.ndarray, int]:
        slipping = np.zeros(tq.size, dtype=bool)
        inc = np.zeros(tq.size, dtype=np.int64)
        for a, b in runs:
            slipping[a:b] = True
            if b < tq.size:
                inc[b] += 1
        inc[nan_start] += 1
        # compact the segment ids
        _, seg = np.unique(np.cumsum(inc), return_inverse=True)
        return slipping, seg, int(seg.max()) + 1

    for it in range(6):
        slipping, seg, n_seg = segmentation(runs)
        stuck = ~slipping
        k, c, d, e, off = _fit_stuck(rec, seg, stuck, n_seg, vary_drift, drift, vary_scale)
        if k <= 0:
            break
        if it == 5:
            break
        tol = JUMP_UNITS * sigma / k
        local = _local_jumps(rec, runs, k, c, d, e)
        keep = []
        for (a, b), jl in zip(runs, local, strict=True):
            if b >= tq.size or a == 0:
                continue
            before, after = seg[a], seg[b] if b < tq.size else seg[a]
            if abs(off[after] - off[before]) > tol and not abs(jl) <= tol:
                keep.append((a, b))
        if keep == runs:
            break
        runs = keep
    if runs and k > 0:
        # trim the edges of every run that the ±4σ band took in while the clutch stuck: at
        # the start, samples whose stuck law (the segment's offset) stays below the plateau
        # (the torque still rising onto it); at the end, samples that fell more than 2σ below
        # it (re-stuck, the torque leaving the plateau) — they would bias T_s low
        yy, yyd = _stuck_twist(rec, d, e)
        lvl = float(np.median(np.abs(tq[slipping])))
        trimmed = []
        for a, b in runs:
            sg = 1.0 if tq[a:b].mean() >= 0 else -1.0
            o = off[seg[a]]
            while a < b - 1 and sg * (k * (yy[a] + o) + c * yyd[a]) < lvl:
                a += 1
            while b > a + 1 and sg * tq[b - 1] < lvl - 2.0 * sigma:
                b -= 1
            trimmed.append((a, b))
        runs = [(a, b) for a, b in trimmed if b - a >= 2]
        slipping, seg, n_seg = segmentation(runs)
        k, c, d, e, off = _fit_stuck(rec, seg, ~slipping, n_seg, vary_drift, drift, vary_scale)
    events = [(float(rec.time[a]), float(rec.time[b - 1])) for a, b in runs]
    sign = np.zeros(tq.size)
    if runs:
        lvl = np.abs(tq[slipping])
        level = float(np.median(lvl))
        sign[slipping] = np.sign(tq[slipping])
    return (SlipSegmentation(segment=seg, slipping=slipping, level=level, n_events=len(runs),
                             events=events, sign=sign, onsets=[a for a, _ in runs]),
            k, c, d, e, off)


def breakaway_peaks(stuck_torque: np.ndarray, onsets: list[int]) -> np.ndarray:
    """The stuck torque the clutch carried when it broke away, per slip event, N·m.

    ``stuck_torque`` is the fitted stuck law ``k·(y − s) + c·ẏ`` on every sample (noise-free,
    unlike the measured torque); the clutch breaks away between the last stuck sample and
    the first slipping one, so each peak is the last stuck value plus half its last increment
    (the crossing lies anywhere within that sample interval).
    """
    out = []
    for a in onsets:
        if a < 2:
            continue
        last, prev = float(stuck_torque[a - 1]), float(stuck_torque[a - 2])
        sg = 1.0 if last >= 0 else -1.0
        out.append(sg * last + 0.5 * max(sg * (last - prev), 0.0))
    return np.asarray(out, dtype=float)
