"""Compiled (numba) hot loops: the turning-point gate fused with the rainflow stack.

One pass over the samples detects turning points (exact values, plateaus, hysteresis gate)
and pushes each confirmed turning point onto the rainflow stack, which closes cycles as they
appear. All state lives in small arrays owned by the caller, so a signal fed in chunks runs
through exactly the same arithmetic as the whole signal: the result cannot depend on the split.

State layout (int64 array ``si`` and float64 array ``sf``) is given by the ``I_*`` and ``F_*``
constants. ``sv``/``sidx``/``st`` are the stack (value in N·m, global sample index, time in s);
for the ASTM method the points popped from the bottom of the stack stay below ``base``, so
``sv[0:top]`` is always the residue sequence. Emitted cycles go to the ``o*`` output arrays:
from/to value, from/to index, from/to time and kind (1: closed cycle, 0: residue pair).

Methods: 0 records turning points only (the stack is never reduced), 1 is the ASTM E1049-85
three-point method, 2 the four-point method (ISO 12110-2, DIN 45667).
"""

from __future__ import annotations

import numpy as np
from numba import njit

I_STARTED = 0  # 1 once the first sample of the segment has been seen
I_DIR = 1  # 0 unknown, +1 rising (candidate is a maximum), -1 falling
I_CAND = 2  # index of the candidate turning point
I_RMAX = 3  # index of the running maximum while the direction is unknown
I_RMIN = 4  # index of the running minimum while the direction is unknown
I_START = 5  # index of the first sample of the segment
I_BASE = 6  # bottom of the live stack (ASTM half-cycle pops move it up)
I_TOP = 7  # one past the top of the stack
I_NOUT = 8  # number of cycles emitted into the output arrays
N_I = 9

F_CAND = 0
F_CAND_T = 1
F_RMAX = 2
F_RMAX_T = 3
F_RMIN = 4
F_RMIN_T = 5
F_QCAND = 6  # quantised path: class number (as float) of the pending sample F_CAND
N_F = 7

# Quantiser parameters (float64 array ``qp``): sample ``x`` is in class
# ``q = floor((x - lo) / step)``, corrected so that ``q*step + lo <= x < (q+1)*step + lo``
# holds in floating point (edges as numpy.linspace computes them), and carries the value
# ``vbase + q*vstep``.
Q_LO = 0
Q_STEP = 1
Q_INV = 2  # 1 / step (first guess only; the edge test makes the class exact)
Q_VBASE = 3
Q_VSTEP = 4
N_Q = 5

KIND_RESIDUE = 0
KIND_CLOSED = 1
KIND_REPEATED = 2


@njit(cache=True, nogil=True, error_model="numpy")
def scan(x, t, has_t, offset, h, method, si, sf, sv, sidx, st,
         ofv, otv, ofi, oti, oft, ott, okind):  # pragma: no cover
    """Feed finite samples ``x`` (global indices start at ``offset``) through the detector.

    The state is held in locals inside the loop (written back at the end); the stack update
    is the same code as :func:`_push`, inlined once for speed.
    """
    n = x.shape[0]
    d = si[I_DIR]
    started = si[I_STARTED]
    i0 = si[I_START]
    cand_v = sf[F_CAND]
    cand_t = sf[F_CAND_T]
    cand_i = si[I_CAND]
    top = si[I_TOP]
    base = si[I_BASE]
    nout = si[I_NOUT]
    for k in range(n):
        xv = x[k]
        gi = offset + k
        tv = t[k] if has_t else 0.0
        push = False
        pv = 0.0
        pi = 0
        pt = 0.0
        if d == 1:
            if xv >= cand_v:  # ties move the turning point to the end of a plateau
                cand_v = xv
                cand_i = gi
                cand_t = tv
            elif cand_v - xv > h:
                push = True
                pv = cand_v
                pi = cand_i
                pt = cand_t
                d = -1
                cand_v = xv
                cand_i = gi
                cand_t = tv
        elif d == -1:
            if xv <= cand_v:
                cand_v = xv
                cand_i = gi
                cand_t = tv
            elif xv - cand_v > h:
                push = True
                pv = cand_v
                pi = cand_i
                pt = cand_t
                d = 1
                cand_v = xv
                cand_i = gi
                cand_t = tv
        elif started == 0:
            started = 1
            i0 = gi
            si[I_RMAX] = gi
            si[I_RMIN] = gi
            sf[F_RMAX] = xv
            sf[F_RMIN] = xv
            sf[F_RMAX_T] = tv
            sf[F_RMIN_T] = tv
            push = True
            pv = xv
            pi = gi
            pt = tv
        else:
            if xv > sf[F_RMAX] or (xv == sf[F_RMAX] and si[I_RMAX] != i0):
                sf[F_RMAX] = xv
                si[I_RMAX] = gi
                sf[F_RMAX_T] = tv
            if xv < sf[F_RMIN] or (xv == sf[F_RMIN] and si[I_RMIN] != i0):
                sf[F_RMIN] = xv
                si[I_RMIN] = gi
                sf[F_RMIN_T] = tv
            if sf[F_RMAX] - sf[F_RMIN] > h:
                if si[I_RMAX] == gi:  # rising now; the running minimum came first
                    if si[I_RMIN] != i0:
                        push = True
                        pv = sf[F_RMIN]
                        pi = si[I_RMIN]
                        pt = sf[F_RMIN_T]
                    d = 1
                else:
                    if si[I_RMAX] != i0:
                        push = True
                        pv = sf[F_RMAX]
                        pi = si[I_RMAX]
                        pt = sf[F_RMAX_T]
                    d = -1
                cand_v = xv
                cand_i = gi
                cand_t = tv
        if not push:
            continue
        sv[top] = pv
        sidx[top] = pi
        st[top] = pt
        top += 1
        if method == 1:
            while top - base >= 3:
                x1 = sv[top - 3]
                x2 = sv[top - 2]
                big_x = abs(sv[top - 1] - x2)
                big_y = abs(x2 - x1)
                if big_x < big_y:
                    break
                if top - base == 3:
                    a = base
                    kind = 0
                    base += 1
                else:
                    a = top - 3
                    kind = 1
                ofv[nout] = sv[a]
                otv[nout] = sv[a + 1]
                ofi[nout] = sidx[a]
                oti[nout] = sidx[a + 1]
                oft[nout] = st[a]
                ott[nout] = st[a + 1]
                okind[nout] = kind
                nout += 1
                if kind == 1:
                    sv[top - 3] = sv[top - 1]
                    sidx[top - 3] = sidx[top - 1]
                    st[top - 3] = st[top - 1]
                    top -= 2
        elif method == 2:
            while top >= 4:
                b = sv[top - 3]
                c = sv[top - 2]
                inner = abs(c - b)
                if inner <= abs(b - sv[top - 4]) and inner <= abs(sv[top - 1] - c):
                    a = top - 3
                    ofv[nout] = b
                    otv[nout] = c
                    ofi[nout] = sidx[a]
                    oti[nout] = sidx[a + 1]
                    oft[nout] = st[a]
                    ott[nout] = st[a + 1]
                    okind[nout] = 1
                    nout += 1
                    sv[top - 3] = sv[top - 1]
                    sidx[top - 3] = sidx[top - 1]
                    st[top - 3] = st[top - 1]
                    top -= 2
                else:
                    break
    si[I_DIR] = d
    si[I_STARTED] = started
    si[I_START] = i0
    sf[F_CAND] = cand_v
    sf[F_CAND_T] = cand_t
    si[I_CAND] = cand_i
    si[I_TOP] = top
    si[I_BASE] = base
    si[I_NOUT] = nout


@njit(cache=True, nogil=True, error_model="numpy")
def _stack(rv, ri, rt, m, has_t, method, si, sv, sidx, st,
           ofv, otv, ofi, oti, oft, ott, okind):  # pragma: no cover
    """Push ``m`` turning points onto the rainflow stack, emitting the cycles they close."""
    top = si[I_TOP]
    base = si[I_BASE]
    nout = si[I_NOUT]
    for j in range(m):
        sv[top] = rv[j]
        sidx[top] = ri[j]
        if has_t:
            st[top] = rt[j]
        top += 1
        if method == 1:
            while top - base >= 3:
                x2 = sv[top - 2]
                if abs(sv[top - 1] - x2) < abs(x2 - sv[top - 3]):
                    break
                if top - base == 3:
                    a = base
                    base += 1
                    okind[nout] = 0
                else:
                    a = top - 3
                    okind[nout] = 1
                ofv[nout] = sv[a]
                otv[nout] = sv[a + 1]
                ofi[nout] = sidx[a]
                oti[nout] = sidx[a + 1]
                if has_t:
                    oft[nout] = st[a]
                    ott[nout] = st[a + 1]
                nout += 1
                if a != base - 1:
                    sv[top - 3] = sv[top - 1]
                    sidx[top - 3] = sidx[top - 1]
                    if has_t:
                        st[top - 3] = st[top - 1]
                    top -= 2
        elif method == 2:
            while top >= 4:
                b = sv[top - 3]
                c = sv[top - 2]
                inner = abs(c - b)
                if inner <= abs(b - sv[top - 4]) and inner <= abs(sv[top - 1] - c):
                    a = top - 3
                    ofv[nout] = b
                    otv[nout] = c
                    ofi[nout] = sidx[a]
                    oti[nout] = sidx[a + 1]
                    if has_t:
                        oft[nout] = st[a]
                        ott[nout] = st[a + 1]
                    okind[nout] = 1
                    nout += 1
                    sv[top - 3] = sv[top - 1]
                    sidx[top - 3] = sidx[top - 1]
                    if has_t:
                        st[top - 3] = st[top - 1]
                    top -= 2
                else:
                    break
    si[I_TOP] = top
    si[I_BASE] = base
    si[I_NOUT] = nout


BLOCK = 4096  # samples per phase-1 block: the turning-point staging buffer stays in L1/L2


@njit(cache=True, nogil=True, error_model="numpy")
def all_finite(x):  # pragma: no cover
    """True if no sample is NaN or infinite (bit test on the exponent; vectorises)."""
    b = x.view(np.int64)
    e = 0x7FF0000000000000
    bad = 0
    for k in range(b.shape[0]):
        bad |= (b[k] & e) == e
    return bad == 0


@njit(cache=True, nogil=True, error_model="numpy")
def min_max(x):  # pragma: no cover
    """``(min, max, any NaN)`` of non-empty ``x`` in one pass (eight independent selects; a
    NaN is never selected, an infinity is: the caller tests ``isfinite(min), isfinite(max)``).
    One read of the signal instead of numpy's two: on 1e7 samples the passes are bound by
    memory bandwidth."""
    n = x.shape[0]
    nan = False
    l0 = l1 = l2 = l3 = h0 = h1 = h2 = h3 = x[0]
    k = 0
    while k + 4 <= n:
        a = x[k]
        b = x[k + 1]
        c = x[k + 2]
        d = x[k + 3]
        nan |= (a != a) | (b != b) | (c != c) | (d != d)
        l0 = a if a < l0 else l0
        l1 = b if b < l1 else l1
        l2 = c if c < l2 else l2
        l3 = d if d < l3 else l3
        h0 = a if a > h0 else h0
        h1 = b if b > h1 else h1
        h2 = c if c > h2 else h2
        h3 = d if d > h3 else h3
        k += 4
    for j in range(k, n):
        a = x[j]
        nan |= a != a
        l0 = a if a < l0 else l0
        h0 = a if a > h0 else h0
    lo = min(min(l0, l1), min(l2, l3))
    hi = max(max(h0, h1), max(h2, h3))
    return lo, hi, nan or lo != lo or hi != hi


@njit(cache=True, nogil=True, error_model="numpy")
def _reversals(x, t, has_t, k, k1, offset, pv, d, rv, ri, rt, m):  # pragma: no cover
    """Stage the reversal candidates of samples ``x[k:k1]`` (previous sample value ``pv``,
    last non-zero slope sign ``d``) into ``rv``/``ri``/``rt`` from position ``m``.

    Sample ``k-1`` is a turning point when the last non-zero slope before it and the slope
    after it have opposite signs (so on a plateau it is the plateau's last sample). Every
    candidate is written and kept only by advancing ``m``: no data-dependent branch. A block
    without a zero slope takes a lighter loop; one with a plateau is redone by the general one.
    Returns the new ``m`` and ``d``.
    """
    m0 = m
    if d != 0:
        up0 = d > 0
        up = up0
        flat = False
        v = pv
        if has_t:
            for j in range(k, k1):
                xv = x[j]
                diff = xv - v
                u = diff > 0.0
                rv[m] = v
                ri[m] = offset + j - 1
                rt[m] = t[j - 1]
                m += u != up
                flat |= diff == 0.0
                up = u
                v = xv
        else:
            for j in range(k, k1):
                xv = x[j]
                diff = xv - v
                u = diff > 0.0
                rv[m] = v
                ri[m] = offset + j - 1
                m += u != up
                flat |= diff == 0.0
                up = u
                v = xv
        if not flat:
            return m, (1 if up else -1)
        m = m0
    v = pv
    for j in range(k, k1):
        xv = x[j]
        diff = xv - v
        dk = (diff > 0.0) - (diff < 0.0)
        rv[m] = v
        ri[m] = offset + j - 1
        if has_t:
            rt[m] = t[j - 1]
        m += d * dk < 0
        d = dk if dk != 0 else d
        v = xv
    return m, d


@njit(cache=True, nogil=True, error_model="numpy")
def _astm(rv, ri, rt, m, has_t, si, sv, sidx, st,
          ofv, otv, ofi, oti, oft, ott, okind):  # pragma: no cover
    """ASTM three-point stack over ``m`` staged turning points (same cycles as :func:`_stack`).

    The new point ``p`` is compared with the top two entries, held in registers (``s1`` on
    top, ``s2`` below); it is pushed once no more cycle closes, so the stack array is written
    once per turning point and read only after a pop.
    """
    top = si[I_TOP]
    base = si[I_BASE]
    nout = si[I_NOUT]
    s1 = sv[top - 1] if top >= 1 else 0.0
    i1 = sidx[top - 1] if top >= 1 else 0
    s2 = sv[top - 2] if top >= 2 else 0.0
    i2 = sidx[top - 2] if top >= 2 else 0
    for j in range(m):
        p = rv[j]
        pi = ri[j]
        while top - base >= 2:
            if abs(p - s1) < abs(s1 - s2):
                break
            ofv[nout] = s2
            otv[nout] = s1
            ofi[nout] = i2
            oti[nout] = i1
            if has_t:
                oft[nout] = st[top - 2]
                ott[nout] = st[top - 1]
            if top - base == 2:  # Y contains the start point: half cycle, drop the start
                okind[nout] = 0
                nout += 1
                base += 1
                break
            okind[nout] = 1
            nout += 1
            top -= 2
            s1 = sv[top - 1]
            i1 = sidx[top - 1]
            if top >= 2:
                s2 = sv[top - 2]
                i2 = sidx[top - 2]
        sv[top] = p
        sidx[top] = pi
        if has_t:
            st[top] = rt[j]
        top += 1
        s2 = s1
        i2 = i1
        s1 = p
        i1 = pi
    si[I_TOP] = top
    si[I_BASE] = base
    si[I_NOUT] = nout


@njit(cache=True, nogil=True, error_model="numpy")
def scan_exact(x, t, has_t, offset, method, si, sf, sv, sidx, st,
               ofv, otv, ofi, oti, oft, ott, okind, rv, ri, rt):  # pragma: no cover
    """Fast path of :func:`scan` for ``h == 0``, with identical results.

    Block by block (at most ``len(rv) - 1`` samples), phase 1 stages the turning points
    branch-free (:func:`_reversals`) and phase 2 runs the rainflow stack over them
    (:func:`_astm` for the ASTM method, :func:`_stack` otherwise). The last sample of a chunk
    stays pending (``F_CAND``) until the next sample or :func:`finish`. ``rv``/``ri``/``rt``
    are staging buffers of at least 2 entries (``rt`` only used with time).
    """
    n = x.shape[0]
    cap = rv.shape[0] - 1
    m = 0
    d = si[I_DIR]
    if si[I_STARTED] == 0:
        si[I_STARTED] = 1
        si[I_START] = offset
        rv[0] = x[0]
        ri[0] = offset
        if has_t:
            rt[0] = t[0]
        m = 1
    else:
        pv = sf[F_CAND]
        diff = x[0] - pv
        dk = (diff > 0) - (diff < 0)
        if d * dk < 0:
            rv[0] = pv
            ri[0] = si[I_CAND]
            if has_t:
                rt[0] = sf[F_CAND_T]
            m = 1
        if dk != 0:
            d = dk
    k = 1
    while True:
        k1 = min(n, k + cap - m)
        if k1 > k:
            m, d = _reversals(x, t, has_t, k, k1, offset, x[k - 1], d, rv, ri, rt, m)
        if method == 1:
            _astm(rv, ri, rt, m, has_t, si, sv, sidx, st, ofv, otv, ofi, oti, oft, ott, okind)
        else:
            _stack(rv, ri, rt, m, has_t, method, si, sv, sidx, st,
                   ofv, otv, ofi, oti, oft, ott, okind)
        m = 0
        k = k1
        if k >= n:
            break
    si[I_DIR] = d
    sf[F_CAND] = x[n - 1]
    si[I_CAND] = offset + n - 1
    if has_t:
        sf[F_CAND_T] = t[n - 1]


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _cls(xv, lo, step, inv):  # pragma: no cover
    """Class number (as float) of sample ``xv``: the ``q`` with
    ``q*step + lo <= xv < (q+1)*step + lo`` in float64 (the first guess is off by one at most,
    and only next to an edge)."""
    q = np.floor((xv - lo) * inv)
    dn = -1.0 if xv < q * step + lo else 0.0
    up = 1.0 if xv >= (q + 1.0) * step + lo else 0.0
    return q + dn + up


@njit(cache=True, nogil=True, error_model="numpy")
def quantise(x, qp):  # pragma: no cover
    """Quantised values of ``x`` (the class value of every sample; hysteresis path)."""
    lo = qp[Q_LO]
    step = qp[Q_STEP]
    inv = qp[Q_INV]
    vb = qp[Q_VBASE]
    vs = qp[Q_VSTEP]
    out = np.empty(x.shape[0])
    for j in range(x.shape[0]):
        out[j] = vb + _cls(x[j], lo, step, inv) * vs
    return out


SUB = 16  # samples tested at once for leaving the current class


@njit(cache=True, nogil=True, error_model="numpy")
def _qstage(x, t, has_t, k, k1, offset, qp, c, d, rv, ri, rt, m, cb):  # pragma: no cover
    """Stage the turning points of the quantised samples ``x[k:k1]`` into ``rv`` (class
    numbers) / ``ri`` / ``rt`` from position ``m``; ``c`` is the class of sample ``k-1`` and
    ``d`` the sign of the last class change.

    A sample changes class only when it leaves ``[c*step + lo, (c+1)*step + lo)``, the edges
    of the current class: groups of :data:`SUB` samples are tested against those two scalars
    (vectorised) and only a group with a leaver is walked, branch-free, sample by sample
    (``cb``: ``SUB + 1`` scratch entries). The sample before a change whose sign differs from
    the previous one is a turning point (the last of its run: plateau rule). Returns the new
    ``m``, ``d`` and ``c``.
    """
    lo = qp[Q_LO]
    step = qp[Q_STEP]
    inv = qp[Q_INV]
    e0 = c * step + lo
    e1 = (c + 1.0) * step + lo
    j = k
    while j < k1:
        j1 = min(k1, j + SUB)
        out = 0
        for i in range(j, j1):
            xv = x[i]
            out |= (xv < e0) | (xv >= e1)
        if out:  # walk the group branch-free: classes first, then the staging
            cb[0] = c
            for i in range(j, j1):
                cb[i - j + 1] = _cls(x[i], lo, step, inv)
            for i in range(j, j1):
                cc = cb[i - j + 1]
                pc = cb[i - j]
                dk = (cc > pc) - (cc < pc)
                rv[m] = pc
                ri[m] = offset + i - 1
                if has_t:
                    rt[m] = t[i - 1]
                m += d * dk < 0
                d += (dk != 0) * (dk - d)
            c = cb[j1 - j]
            e0 = c * step + lo
            e1 = (c + 1.0) * step + lo
        j = j1
    return m, d, c


@njit(cache=True, nogil=True, error_model="numpy")
def scan_quant(x, t, has_t, offset, method, qp, si, sf, sv, sidx, st,
               ofv, otv, ofi, oti, oft, ott, okind, rv, ri, rt):  # pragma: no cover
    """Quantised counterpart of :func:`scan_exact` (``h == 0``): every sample stands for its
    class (``qp``, see ``Q_*``), decided on the fly (:func:`_qstage`); turning points are found
    on the class numbers (a run of samples in one class is a plateau) and only the staged
    turning points are converted to their class values ``vbase + q*vstep`` before the
    rainflow stack. Same state, chunking and outputs as :func:`scan_exact`.
    """
    n = x.shape[0]
    cap = rv.shape[0] - 1
    lo = qp[Q_LO]
    step = qp[Q_STEP]
    inv = qp[Q_INV]
    vb = qp[Q_VBASE]
    vs = qp[Q_VSTEP]
    m = 0
    d = si[I_DIR]
    cb = np.empty(SUB + 1)
    c = _cls(x[0], lo, step, inv)
    if si[I_STARTED] == 0:
        si[I_STARTED] = 1
        si[I_START] = offset
        rv[0] = c
        ri[0] = offset
        if has_t:
            rt[0] = t[0]
        m = 1
    else:
        pc = sf[F_QCAND]
        dk = (c > pc) - (c < pc)
        if d * dk < 0:
            rv[0] = pc
            ri[0] = si[I_CAND]
            if has_t:
                rt[0] = sf[F_CAND_T]
            m = 1
        if dk != 0:
            d = dk
    k = 1
    while True:
        k1 = min(n, k + cap - m)
        if k1 > k:
            m, d, c = _qstage(x, t, has_t, k, k1, offset, qp, c, d, rv, ri, rt, m, cb)
        for j in range(m):
            rv[j] = vb + rv[j] * vs
        if method == 1:
            _astm(rv, ri, rt, m, has_t, si, sv, sidx, st, ofv, otv, ofi, oti, oft, ott, okind)
        else:
            _stack(rv, ri, rt, m, has_t, method, si, sv, sidx, st,
                   ofv, otv, ofi, oti, oft, ott, okind)
        m = 0
        k = k1
        if k >= n:
            break
    si[I_DIR] = d
    sf[F_QCAND] = c
    sf[F_CAND] = vb + c * vs
    si[I_CAND] = offset + n - 1
    if has_t:
        sf[F_CAND_T] = t[n - 1]


@njit(cache=True, nogil=True, error_model="numpy")
def finish(method, has_t, si, sf, sv, sidx, st,
           ofv, otv, ofi, oti, oft, ott, okind):  # pragma: no cover
    """End the segment: push the last extreme and emit the live stack as residue pairs."""
    if si[I_STARTED] == 1 and si[I_DIR] != 0:
        rv = np.empty(1)
        ri = np.empty(1, np.int64)
        rt = np.empty(1)
        rv[0] = sf[F_CAND]
        ri[0] = si[I_CAND]
        rt[0] = sf[F_CAND_T]
        _stack(rv, ri, rt, 1, has_t, method, si, sv, sidx, st,
               ofv, otv, ofi, oti, oft, ott, okind)
    if method != 0:
        nout = si[I_NOUT]
        for a in range(si[I_BASE], si[I_TOP] - 1):
            ofv[nout] = sv[a]
            otv[nout] = sv[a + 1]
            ofi[nout] = sidx[a]
            oti[nout] = sidx[a + 1]
            if has_t:
                oft[nout] = st[a]
                ott[nout] = st[a + 1]
            okind[nout] = 0
            nout += 1
        si[I_NOUT] = nout


@njit(cache=True, nogil=True, error_model="numpy")
def range_pair_pass(v, keep):  # pragma: no cover
    """One ASTM range-pair pass over turning points ``v``.

    Counts Y as one cycle whenever X >= Y (no start-point rule) and removes its two points.
    ``keep`` (bool, len(v)) is cleared for removed points. Returns the positions (into ``v``)
    of the counted pairs as an (n, 2) array.
    """
    n = v.shape[0]
    stack = np.empty(n, np.int64)
    pairs = np.empty((n // 2 + 1, 2), np.int64)
    top = 0
    npairs = 0
    for k in range(n):
        if not keep[k]:
            continue
        stack[top] = k
        top += 1
        while top >= 3:
            big_x = abs(v[stack[top - 1]] - v[stack[top - 2]])
            big_y = abs(v[stack[top - 2]] - v[stack[top - 3]])
            if big_x < big_y:
                break
            pairs[npairs, 0] = stack[top - 3]
            pairs[npairs, 1] = stack[top - 2]
            npairs += 1
            keep[stack[top - 3]] = False
            keep[stack[top - 2]] = False
            stack[top - 3] = stack[top - 1]
            top -= 2
    return pairs[:npairs]


def scratch() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Staging buffers of one block for :func:`scan_exact` (value, index, time)."""
    return np.empty(BLOCK + 1), np.empty(BLOCK + 1, np.int64), np.empty(BLOCK + 1)


def new_state() -> tuple[np.ndarray, np.ndarray]:
    """Fresh detector state for a new segment."""
    return np.zeros(N_I, np.int64), np.zeros(N_F, np.float64)
