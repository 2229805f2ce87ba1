"""Start values from the data and the global stage on the threshold parameters.

Used by :func:`ident.characteristic.fit_characteristic` before any iterative fit, so that the
fit never starts where the threshold parameters (dead band, engagement twist) leave it
without a gradient.

Start values (:func:`data_start`)
    A robust (trimmed) linear regression of the torque on the twist in the *loaded* region
    (``|T|`` above a threshold of a few noise levels), where every model is linear in
    ``k``, ``c`` and the nuisance terms::

        T = k·(y_base + offset + drift·t) − k·γ0·sign(T) + c·ẏ          (backlash)
        T = k·(y_base + offset + drift·t − γ0) + c·ẏ                    (free play + overrun)

    so the dead band comes from the intercepts of the two flanks, the offset from their
    centre, and the drift from the slope in time, in one solve.
Global stage (:func:`grid_thresholds`)
    A coarse grid over the 1-2 threshold parameters (γ0 and the twist offset) around the
    start, with ``k`` and ``c`` solved linearly for every grid point on a subsample (the hard
    contact mask, without the ElastoBacklash correction near contact), then a finer grid
    around the best point. The grid spans a factor of 3 either way, so starts 50 % off are
    inside it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ident.laws import engagement_memory
from ident.models import Candidate, candidate
from ident.noise import noise_scale as noise_scale  # the noise SD, here for the estimators
from ident.twist import TwistRecord


def normal_lstsq(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Least squares ``a·x ≈ b`` for a tall ``a`` through the column-scaled normal equations.

    ``aᵀa`` is one matrix product (fast for millions of rows), where LAPACK's tall QR/SVD
    solvers are slow, especially with threaded BLAS on a busy machine; the column scaling
    keeps the conditioning of the few-column systems met here.
    """
    ata = a.T @ a
    atb = a.T @ b
    s = np.sqrt(np.diag(ata)).copy()
    s[s == 0] = 1.0
    x = np.linalg.lstsq(ata / np.outer(s, s), atb / s, rcond=None)[0]
    return np.asarray(x / s)


def trimmed_lstsq(a: np.ndarray, b: np.ndarray, n_iter: int = 2,
                  cut: float = 4.0) -> np.ndarray:
    """Least squares ``a·x ≈ b`` with outliers beyond ``cut`` robust SDs trimmed and refit."""
    keep = np.ones(b.size, dtype=bool)
    x = normal_lstsq(a, b)
    for _ in range(n_iter):
        r = b - a @ x
        s = 1.4826 * float(np.median(np.abs(r[keep]))) + 1e-300
        new = np.abs(r) < cut * s
        if new.sum() < a.shape[1] + 2 or np.array_equal(new, keep):
            break
        keep = new
        x = normal_lstsq(a[keep], b[keep])
    return x


def engaged_intervals(torque: np.ndarray, threshold: float, min_gap: int = 5,
                      segment: np.ndarray | None = None) -> np.ndarray:
    """Label of the engaged interval of every sample (−1 where disengaged).

    Engaged: ``T > threshold``; disengaged runs shorter than ``min_gap`` samples (noise
    dips) do not split an interval; a new ``segment`` (a gap) always does.
    """
    m = torque > threshold
    lab = np.full(torque.size, -1, dtype=np.int64)
    idx = np.flatnonzero(m)
    if idx.size == 0:
        return lab
    new = np.concatenate(([True], np.diff(idx) > min_gap))
    if segment is not None:
        new[1:] |= np.diff(segment[idx]) != 0
    lab[idx] = np.cumsum(new) - 1
    return lab


def data_start(model: str | Candidate, rec: TwistRecord, threshold: float, offsets: np.ndarray,
               vary_offset: bool, drift: float, vary_drift: bool,
               gap_known: float | None = None, vary_scale: bool = False,
               pitch: float = np.inf) -> dict[str, float | np.ndarray]:
    """Start values of ``k``, ``c``, the nuisance terms and the model's threshold.

    Parameters
    ----------
    model : str
        Candidate model (not ``slip``: see :mod:`ident.slip_segments`).
    rec : TwistRecord
        The record.
    threshold : float
        Torque above which a sample counts as loaded (in contact), N·m.
    offsets : ndarray
        Current twist offsets per segment, rad (used where not varied).
    vary_offset, vary_drift : bool
        Whether the offsets / the drift are estimated.
    drift : float
        Current drift, rad/s (used when not varied).
    gap_known : float, optional
        Value of the threshold parameter held fixed by the caller, rad.
    vary_scale : bool
        Whether the speed-sensor scale term (``rec.scale_basis``) is estimated.
    pitch : float
        Overrun clutch pitch, rad: with a finite pitch the engagement moves after overruns,
        so every engaged interval gets its own intercept; with a sprag (``pitch = 0``) the
        free play and the offset then follow from the intercepts (each re-engagement lies
        the free play above the lowest twist reached before it).

    Returns
    -------
    dict
        ``k``, ``c``, ``offsets`` (array), ``drift``, ``scale``, and ``gap`` (γ0 for backlash
        and free play, else 0), ``k1`` for hardening.
    """
    cand = candidate(model)
    tq, y0, yd, t, seg = rec.torque, rec.twist, rec.twist_rate, rec.time, rec.segment
    nseg = rec.n_segments
    m = cand.loaded(tq, threshold)
    ym = y0[m].copy()
    if not vary_drift:
        ym += drift * t[m]
    if not vary_offset:
        ym += offsets[seg[m]]
    cols = [ym, yd[m]]
    if vary_drift:
        cols.append(t[m])
    basis = rec.scale_basis if vary_scale else None
    if basis is not None:
        cols.append(basis[m])
    memory = cand.overrun and bool(np.isfinite(pitch))
    lab = engaged_intervals(tq, threshold, segment=seg) if memory else None
    n_iv = 0
    if lab is not None:
        # one intercept per engaged interval (the engagement moves after overruns): solved by
        # demeaning within the intervals (hundreds of intervals in a long record)
        n_iv = int(lab.max()) + 1
    elif vary_offset:
        for s in range(nseg):
            cols.append((seg[m] == s).astype(float))
    gap_col = None
    if cand.gap is not None and cand.two_sided and gap_known is None:
        gap_col = len(cols)
        cols.append(np.sign(tq[m]))
    elif cand.gap is not None and gap_known is None and not vary_offset and not memory:
        gap_col = len(cols)
        cols.append(np.ones(int(m.sum())))
    rhs = tq[m].copy()
    if gap_known is not None and cand.two_sided:
        cols[0] = ym - gap_known * np.sign(tq[m])
    elif gap_known is not None and cand.gap is not None:
        cols[0] = ym - gap_known
    a = np.column_stack(cols)
    if lab is not None:
        lm = lab[m]
        cnt = np.maximum(np.bincount(lm, minlength=n_iv), 1)
        amean = np.stack([np.bincount(lm, weights=a[:, q], minlength=n_iv) / cnt
                          for q in range(a.shape[1])], axis=1)
        bmean = np.bincount(lm, weights=rhs, minlength=n_iv) / cnt
        x = trimmed_lstsq(a - amean[lm], rhs - bmean[lm])
        x = np.concatenate((x, bmean - amean @ x))  # the intervals' intercepts
    else:
        x = trimmed_lstsq(a, rhs)
    k = float(x[0])
    c = float(x[1])
    j = 2
    d = drift
    if vary_drift:
        d = float(x[j]) / k
        j += 1
    e = 0.0
    if basis is not None:
        e = float(x[j]) / k
        j += 1
    off = offsets.astype(float).copy()
    gap = 0.0 if gap_known is None else gap_known
    if lab is not None:
        # engagement twist of every interval in the coordinates y_base + drift·t + scale
        eng = -x[j:j + n_iv] / k
        j += n_iv
        yy = y0 + d * t + (0.0 if basis is None else e * basis)
        if not vary_offset:
            yy = yy + offsets[seg]
        # the intervals in time order, and the first one of every segment (the memory
        # restarts with every segment)
        labs, first = np.unique(lab, return_index=True)
        keep = labs >= 0
        labs, first = labs[keep], first[keep]
        iv_seg = seg[first]
        segs, at = np.unique(iv_seg, return_index=True)
        seg_first = dict(zip(segs.tolist(), labs[at].tolist(), strict=True))
        if pitch == 0.0 and n_iv > 1:
            # a sprag re-engages the free play above the lowest twist before the interval
            # (lowest since the segment began)
            run_min = np.empty_like(yy)
            for sg in range(nseg):
                ix = np.flatnonzero(seg == sg)
                if ix.size:
                    run_min[ix] = np.minimum.accumulate(yy[ix])
            later = [(int(lb), int(a)) for lb, a, sg in zip(labs, first, iv_seg, strict=True)
                     if seg_first.get(int(sg)) != int(lb)]
            if later and gap_known is None:
                g = np.median([eng[lb] - run_min[a] for lb, a in later])
                gap = max(float(g), 0.0) if cand.gap is not None else 0.0
        if vary_offset:
            # before a segment's first reset its engagement lies at y = gap − offset
            off = np.full(nseg, gap - float(eng[0]))
            for sg, lb in seg_first.items():
                off[sg] = gap - float(eng[lb])
    elif vary_offset:
        off = x[j:j + nseg] / k
        j += nseg
    if gap_col is not None:
        gap = float(-x[gap_col] / k)
    out: dict[str, float | np.ndarray] = {"k": k, "c": c, "offsets": np.asarray(off),
                                          "drift": d, "gap": max(gap, 0.0), "scale": e}
    if cand.hardening:
        yy = y0 + off[seg] + d * t + (0.0 if basis is None else e * basis)
        a2 = np.column_stack([yy, 0.5 * yy * np.abs(yy), yd])
        x2 = trimmed_lstsq(a2, tq)
        out.update(k=float(x2[0]), k1=float(x2[1]), c=float(x2[2]))
    return out


@njit(cache=True)
def _hard_fit(backlash: bool, u: np.ndarray, yd: np.ndarray, tq: np.ndarray, tt: float,
              gap: float) -> tuple[float, float, float]:
    """Linear (k, c) for a fixed contact geometry and the resulting SSE (normal equations
    in one compiled pass; ``tt`` is Σ T²)."""
    a11 = a12 = a22 = b1 = b2 = 0.0
    for i in range(u.size):
        x = u[i]
        if x > gap:
            d = x - gap
        elif backlash and x < -gap:
            d = x + gap
        else:
            continue
        v = yd[i]
        a11 += d * d
        a12 += d * v
        a22 += v * v
        b1 += d * tq[i]
        b2 += v * tq[i]
    det = a11 * a22 - a12 * a12
    if a11 <= 0.0 or a22 <= 0.0 or det <= 1e-12 * a11 * a22:
        return 0.0, 0.0, tt
    k = (a22 * b1 - a12 * b2) / det
    c = (a11 * b2 - a12 * b1) / det
    return k, c, tt - (k * b1 + c * b2)


def grid_thresholds(model: str | Candidate, rec: TwistRecord, idx: np.ndarray, gap0: float,
                    vary_gap: bool, offset0: float, vary_offset: bool, offsets: np.ndarray,
                    drift: float, scale: float, twist_scale: float = 0.0,
                    pitch: float = np.inf, smooth_twist: np.ndarray | None = None
                    ) -> dict[str, float]:
    """Coarse-then-fine grid over (γ0, offset of segment 0) with k, c solved linearly.

    Parameters
    ----------
    model : {"backlash", "overrun", "freeplay-overrun"}
    rec : TwistRecord
    idx : ndarray of int
        Subsample indices.
    gap0, offset0 : float
        Grid centres, rad.
    vary_gap, vary_offset : bool
        Which of the two is gridded.
    offsets : ndarray
        Offsets of all segments (segment 0 replaced by the grid value), rad.
    drift : float
        Drift, rad/s.
    scale : float
        Twist scale for the offset grid when γ0 is small, rad.
    twist_scale : float
        Speed-sensor scale term (coefficient of ``rec.scale_basis``).
    pitch : float
        Overrun clutch pitch, rad (finite: the engagement memory is tracked on the
        subsample for every offset, :func:`ident.laws.engagement_memory`).
    smooth_twist : ndarray, optional
        Smoothed base twist on which the memory is tracked (all samples; default the twist).

    Returns
    -------
    dict
        ``gap``, ``offset``, ``k``, ``c``, ``sse`` of the best grid point.
    """
    tq = rec.torque[idx]
    yd = rec.twist_rate[idx] + drift
    seg = rec.segment[idx]
    tt = float(tq @ tq)
    base = rec.twist[idx] + drift * rec.time[idx] + offsets[seg]
    if rec.scale_basis is not None and twist_scale != 0.0:
        base = base + twist_scale * rec.scale_basis[idx]
    if rec.scale_rate is not None and twist_scale != 0.0:
        yd = yd + twist_scale * rec.scale_rate[idx]
    cand = candidate(model)
    memory = cand.overrun and bool(np.isfinite(pitch))
    mbase = base
    if memory and smooth_twist is not None:
        mbase = base + (smooth_twist[idx] - rec.twist[idx])
    is0 = seg == 0
    width = max(gap0, scale)
    best = {"gap": gap0, "offset": offset0, "k": 0.0, "c": 0.0, "sse": np.inf}

    def run(gaps: np.ndarray, offs: np.ndarray) -> None:
        for o in offs:
            shift = np.where(is0, o - offsets[0], 0.0)
            u = base + shift
            if memory:
                u = u - engagement_memory(mbase + shift, pitch, segment=seg)
            for g in gaps:
                k, c, sse = _hard_fit(cand.two_sided, u, yd, tq, tt, float(g))
                if k > 0 and sse < best["sse"]:
                    best.update(gap=float(g), offset=float(o), k=k, c=c, sse=sse)

    g_lo = max(gap0, 1e-4 * scale)
    gaps = np.geomspace(g_lo / 3.0, 3.0 * g_lo, 17) if vary_gap else np.array([gap0])
    if vary_gap:
        gaps = cand.grid_gaps(gaps)
    offs = offset0 + np.linspace(-1.5, 1.5, 13) * width if vary_offset else np.array([offset0])
    run(gaps, offs)
    # finer grid around the best point
    if vary_gap:
        g = best["gap"]
        step = g * (3.0 ** (2.0 / 16.0) - 1.0) if g > 0 else g_lo / 3.0
        gaps = np.clip(g + np.linspace(-1.0, 1.0, 9) * step, 0.0, None)
    if vary_offset:
        o = best["offset"]
        offs = o + np.linspace(-1.0, 1.0, 9) * (3.0 * width / 12.0)
    if vary_gap or vary_offset:
        run(gaps, offs)
    return best
