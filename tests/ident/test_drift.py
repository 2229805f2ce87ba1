"""The twist-offset spline of :mod:`ident.drift` against scipy's BSpline (an independent
evaluation of the same basis) and the algebra of its correction and projection."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.interpolate import BSpline

from ident.drift import DriftSpline, evaluate_spline, project_out, solve_correction

RATE = 1000.0


def _record() -> tuple[np.ndarray, np.ndarray, list[tuple[float, float]]]:
    t = np.arange(0.0, 100.0, 1.0 / RATE)
    seg = np.zeros(t.size, dtype=np.int64)
    seg[t > 40.0] = 1
    seg[t > 70.0] = 2
    spans = [(float(t[seg == s][0]), float(t[seg == s][-1])) for s in range(3)]
    return t, seg, spans


def test_basis_and_rate_basis_match_scipy_bspline():
    t, seg, spans = _record()
    d = DriftSpline(t, seg, 4.0, spans)
    a = np.random.default_rng(1).normal(size=d.n_coef)
    y, yd = d.basis @ a, d.rate_basis @ a
    m = 0
    for s, (a0, a1) in enumerate(spans):
        nint = int(round((a1 - a0) / 4.0))
        knots = np.r_[[a0] * 3, np.linspace(a0, a1, nint + 1), [a1] * 3]
        mk = knots.size - 4
        spl = BSpline(knots, a[m:m + mk], 3)
        ts = t[seg == s]
        np.testing.assert_allclose(y[seg == s], spl(ts), rtol=0, atol=1e-12)
        np.testing.assert_allclose(yd[seg == s], spl.derivative()(ts), rtol=0, atol=1e-10)
        m += mk
    assert m == d.n_coef
    # and the rate basis is the derivative of the basis (central differences inside)
    num = np.gradient(y, 1.0 / RATE)
    inner = (seg[1:-1] == seg[:-2]) & (seg[1:-1] == seg[2:])
    np.testing.assert_allclose(yd[1:-1][inner], num[1:-1][inner], rtol=0, atol=1e-5)


def test_evaluate_spline_equals_the_sparse_basis():
    t, seg, spans = _record()
    d = DriftSpline(t, seg, 8.0, spans)
    a = np.random.default_rng(2).normal(size=d.n_coef)
    y, yd = evaluate_spline(t, seg, 8.0, spans, a)
    np.testing.assert_allclose(y, d.basis @ a, rtol=0, atol=1e-12)
    np.testing.assert_allclose(yd, d.rate_basis @ a, rtol=0, atol=1e-10)
    # a subsample with the record's spans shares the coefficients
    idx = np.arange(0, t.size, 7)
    ys, yds = evaluate_spline(t[idx], seg[idx], 8.0, spans, a)
    np.testing.assert_allclose(ys, y[idx], rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="coefficients"):
        evaluate_spline(t, seg, 8.0, spans, a[:-1])


def test_short_segments_get_no_spline():
    t = np.arange(0.0, 5.0, 1e-3)
    d = DriftSpline(t, np.zeros(t.size, dtype=np.int64), 4.0)
    assert d.n_coef == 0 and d.basis.shape == (t.size, 0)


def test_solve_correction_recovers_a_spline_offset():
    t, seg, spans = _record()
    d = DriftSpline(t, seg, 4.0, spans)
    a = np.random.default_rng(3).normal(size=d.n_coef)
    k, c = 4000.0, 20.0
    design = d.design(np.full(t.size, k), np.full(t.size, c))
    got = solve_correction(design, design @ a, d.penalty, smooth=0.0)
    np.testing.assert_allclose(got, a, rtol=0, atol=1e-6)


def test_project_out_leaves_the_orthogonal_complement():
    t, seg, spans = _record()
    d = DriftSpline(t, seg, 4.0, spans)
    design = d.design(np.full(t.size, 4000.0), np.full(t.size, 20.0))
    rng = np.random.default_rng(4)
    jac = rng.normal(size=(t.size, 2))
    pj = project_out(jac, design, d.penalty, smooth=0.0)
    gram = np.asarray(design.T @ pj)
    assert np.max(np.abs(gram)) < 1e-6 * np.max(np.abs(np.asarray(design.T @ jac)))


def _stuck_columns(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Stuck-segment labels of a slip record (0, 1, 2... between slips) and the stuck
    mask (a slip of 20 samples before each new segment)."""
    onsets = np.sort(rng.choice(np.arange(500, n - 500), size=6, replace=False))
    seg = np.searchsorted(onsets, np.arange(n), side="right")
    stuck = np.ones(n, bool)
    for a in onsets:
        stuck[a - 20:a] = False
    return seg, stuck


def test_solve_correction_with_free_columns_is_the_profiled_step():
    """Free (unpenalised) columns F solved jointly: the spline step does to the residual
    what the step of the design with F's column space profiled out, ``D_p = (I −
    F(FᵀF)⁻¹Fᵀ)·D``, does, solved by dense numpy algebra (the slip model's stuck-segment
    offsets, which the model re-solves after any step; a constant the spline and the
    offsets share is placed by the small ridge, so the steps are compared as ``D_p·a``)."""
    t = np.arange(0.0, 30.0, 1.0 / 200.0)
    seg0 = np.zeros(t.size, dtype=np.int64)
    d = DriftSpline(t, seg0, 2.0)
    rng = np.random.default_rng(5)
    sseg, stuck = _stuck_columns(t.size, rng)
    k = 4000.0
    gain = np.where(stuck, k, 0.0)
    design = d.design(gain, np.where(stuck, 20.0, 0.0))
    idx = np.flatnonzero(stuck)
    free = sp.csr_matrix((np.full(idx.size, k), (idx, sseg[idx])),
                         shape=(t.size, int(sseg.max()) + 1))
    r = design @ rng.normal(size=d.n_coef) + free @ rng.normal(size=free.shape[1]) \
        + rng.normal(size=t.size)
    for smooth in (0.0, 1e-3):
        got = solve_correction(design, r, d.penalty, smooth=smooth, free=free)
        dd, ff = design.toarray(), free.toarray()
        proj = np.eye(t.size) - ff @ np.linalg.pinv(ff)
        dp = proj @ dd
        scale = float(np.mean(np.sum(dd * dd, axis=0)))
        lhs = dp.T @ dp + smooth * scale * d.penalty.toarray() + 1e-9 * scale * np.eye(d.n_coef)
        want = np.linalg.solve(lhs, dp.T @ r)
        top = np.max(np.abs(dp @ want))
        np.testing.assert_allclose(dp @ got, dp @ want, rtol=0, atol=1e-6 * top)
        # and it is not the step with F held (the case it mends)
        held = solve_correction(design, r, d.penalty, smooth=smooth)
        assert np.max(np.abs(dp @ held - dp @ want)) > 1e-2 * top
    pj = project_out(rng.normal(size=(t.size, 2)), design, d.penalty, smooth=0.0, free=free)
    for cols in (design, free):
        assert np.max(np.abs(np.asarray(cols.T @ pj))) < 1e-6 * np.max(np.abs(cols.T @ r))
