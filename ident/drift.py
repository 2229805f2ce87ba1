"""Twist drift as a smooth nuisance: a cubic B-spline offset per segment (IDENT.md).

A twist integrated from two speed signals, ``∫(ω_in − ω_out)dt``, wanders: the integrated
sensor noise is a random walk (σ_y(t) = σ_ω·√(t·Δt)), slow speed messages add interpolation
error, and a sensor's scale error varies with the mean speed. A constant offset and a line in
time do not absorb that; on a 10-minute record the wander is as large as the twist itself and
biases every parameter of the torque law. The model used here is

    y = y_base + twist_offset[segment] + twist_drift·t + twist_scale·b + s(t),

with ``s`` a cubic B-spline with knots every ``tau`` seconds inside each segment (a segment
shorter than ``2·tau`` gets none: its offset and the drift cover it). The spline removes
content below about ``1/(2·tau)`` Hz, so ``tau`` must keep that well below the excitation and
the first mode (default :data:`DEFAULT_TAU` = 4 s: 0.125 Hz, against p.t.o. modes of 2-8 Hz).

The basis is sparse (4 non-zeros per row). :func:`solve_correction` finds the spline
coefficients for fixed law parameters by one Gauss-Newton step of the linearised residual
(``∂T/∂y·B + ∂T/∂ẏ·B'``, the local tangent stiffness and damping), with a second-difference
penalty that bridges stretches where the law is flat (an open backlash, an overrunning
clutch). :func:`project_out` removes the spline's column space from a parameter Jacobian, so
that the parameters' covariance accounts for the spline (Frisch-Waugh-Lovell). Units: time s,
twist rad, torque N·m.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.interpolate import BSpline

#: default knot spacing of the twist-offset spline, s
DEFAULT_TAU = 4.0
#: weight of the second-difference penalty relative to the mean diagonal of BᵀWB
SMOOTH_PENALTY = 1e-3


class DriftSpline:
    """Cubic B-spline basis of a smooth twist offset, one spline per long-enough segment.

    Parameters
    ----------
    time : ndarray
        Sample times, s.
    segment : ndarray of int
        Segment index of each sample.
    tau : float
        Knot spacing, s.

    Attributes
    ----------
    basis, rate_basis : scipy.sparse.csr_matrix
        ``B`` (n × m, dimensionless) and its time derivative ``B'`` (1/s).
    n_coef : int
        Number of spline coefficients m (0: no segment is long enough).
    """

    def __init__(self, time: np.ndarray, segment: np.ndarray, tau: float = DEFAULT_TAU,
                 spans: list[tuple[float, float]] | None = None):
        self.tau = float(tau)
        n = time.size
        dblocks = []
        rows_all, cols_all, vals_all = [], [], []
        m = 0
        # second differences within each segment's coefficients
        pen_rows: list[np.ndarray] = []
        for _s, idx, t, knots in _segment_knots(time, segment, self.tau, spans):
            mk = knots.size - 4
            b = BSpline.design_matrix(t, knots, 3).tocoo()
            # derivative basis: d/dt of each basis function
            db = _derivative_design(t, knots, mk).tocoo()
            rows_all.append(idx[b.row])
            cols_all.append(b.col + m)
            vals_all.append(b.data)
            dblocks.append((idx[db.row], db.col + m, db.data))
            for j in range(mk - 2):
                pen_rows.append(np.array([m + j, m + j + 1, m + j + 2]))
            m += mk
        self.n_coef = m
        if m == 0:
            self.basis = sp.csr_matrix((n, 0))
            self.rate_basis = sp.csr_matrix((n, 0))
            self.penalty = sp.csr_matrix((0, 0))
            return
        self.basis = sp.csr_matrix((np.concatenate(vals_all),
                                    (np.concatenate(rows_all), np.concatenate(cols_all))),
                                   shape=(n, m))
        r, c, v = (np.concatenate([d[i] for d in dblocks]) for i in range(3))
        self.rate_basis = sp.csr_matrix((v, (r, c)), shape=(n, m))
        if pen_rows:
            pr = np.repeat(np.arange(len(pen_rows)), 3)
            pc = np.concatenate(pen_rows)
            pv = np.tile([1.0, -2.0, 1.0], len(pen_rows))
            d2 = sp.csr_matrix((pv, (pr, pc)), shape=(len(pen_rows), m))
            self.penalty = (d2.T @ d2).tocsr()
        else:
            self.penalty = sp.csr_matrix((m, m))

    def design(self, gain_y: np.ndarray, gain_rate: np.ndarray) -> sp.csr_matrix:
        """The linearised model's spline columns ``diag(gain_y)·B + diag(gain_rate)·B'``.

        Parameters
        ----------
        gain_y : ndarray
            ∂T/∂y at every sample (tangent stiffness, N·m/rad; already scaled by the
            residual weight when used for a weighted residual).
        gain_rate : ndarray
            ∂T/∂ẏ at every sample (N·m·s/rad, scaled alike).
        """
        return (sp.diags(gain_y) @ self.basis + sp.diags(gain_rate) @ self.rate_basis).tocsr()


def _segment_knots(time: np.ndarray, segment: np.ndarray, tau: float,
                   spans: list[tuple[float, float]] | None
                   ) -> list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
    """``(segment, sample indices, clipped times, knots)`` of every segment long enough for
    a spline (≥ 2·tau); the knots come from the segment's own span, or from ``spans`` (the
    full record's, so that a subsample and the full record share one basis)."""
    out = []
    for s in np.unique(segment):
        idx = np.flatnonzero(segment == s)
        t = time[idx]
        a0, a1 = (float(t[0]), float(t[-1])) if spans is None else spans[int(s)]
        span = a1 - a0
        if span < 2.0 * tau:
            continue
        nint = max(int(round(span / tau)), 2)
        inner = np.linspace(a0, a1, nint + 1)
        knots = np.concatenate(([a0] * 3, inner, [a1] * 3))
        out.append((int(s), idx, np.clip(t, a0, a1), knots))
    return out


def evaluate_spline(time: np.ndarray, segment: np.ndarray, tau: float,
                    spans: list[tuple[float, float]] | None, coef: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """The offset ``B·a`` (rad) and its rate ``B'·a`` (rad/s) of :class:`DriftSpline`'s
    basis with coefficients ``coef``, evaluated without building the sparse basis (O(n),
    for a long record that is fitted on a subsample)."""
    off = np.zeros(time.size)
    rate = np.zeros(time.size)
    m = 0
    for _, idx, t, knots in _segment_knots(time, segment, tau, spans):
        mk = knots.size - 4
        spl = BSpline(knots, np.asarray(coef[m:m + mk], dtype=float), 3, extrapolate=False)
        off[idx] = spl(t)
        rate[idx] = spl.derivative()(t)
        m += mk
    if m != coef.size:
        raise ValueError(f"{coef.size} spline coefficients for a basis of {m}")
    return off, rate


def _derivative_design(t: np.ndarray, knots: np.ndarray, m: int) -> sp.csr_matrix:
    """Design matrix of the first derivative of every cubic B-spline basis function."""
    # B'_j(t) = 3/(t_{j+3}-t_j)·B_{j,2}(t) − 3/(t_{j+4}-t_{j+1})·B_{j+1,2}(t), where B_{j,2}
    # on the full knots is column j−1 of the quadratic design on knots[1:-1] (m − 1
    # columns); the clamped ends make the terms without a column vanish (a1[0] = a2[m−1] = 0)
    k2 = knots[1:-1]
    b2 = BSpline.design_matrix(np.clip(t, k2[0], k2[-1]), k2, 2).tocsc()
    n2 = b2.shape[1]  # = m − 1
    den1 = knots[3:3 + m] - knots[0:m]
    den2 = knots[4:4 + m] - knots[1:1 + m]
    a1 = np.where(den1 > 0, 3.0 / np.where(den1 > 0, den1, 1.0), 0.0)
    a2 = np.where(den2 > 0, 3.0 / np.where(den2 > 0, den2, 1.0), 0.0)
    # column j of the result = a1[j]·b2[:, j−1] − a2[j]·b2[:, j]
    t1 = sp.diags(a1[1:], 1, shape=(n2, m))
    t2 = sp.diags(-a2[:n2], 0, shape=(n2, m))
    return (b2 @ (t1 + t2)).tocsr()


def _normal_lhs(design: sp.csr_matrix, penalty: sp.csr_matrix, smooth: float,
                free: sp.csr_matrix | None) -> tuple[sp.csc_matrix, sp.csr_matrix]:
    """``[D F]ᵀ[D F] + λ·blockdiag(P, 0) + ε·I`` (λ, ε relative to the mean diagonal of
    ``DᵀD``) and ``[D F]``."""
    m = design.shape[1]
    full, pen = design, penalty
    if free is not None and free.shape[1]:
        full = sp.hstack([design, free], format="csr")
        pen = sp.block_diag([penalty, sp.csr_matrix((free.shape[1],) * 2)])
    gram = (full.T @ full).tocsc()
    scale = float(gram.diagonal()[:m].mean()) if m else 1.0
    scale = scale if scale > 0 else 1.0
    lhs = gram + smooth * scale * pen + 1e-9 * scale * sp.identity(full.shape[1], format="csc")
    return lhs.tocsc(), full


def solve_correction(design: sp.csr_matrix, residual: np.ndarray, penalty: sp.csr_matrix,
                     smooth: float = SMOOTH_PENALTY, free: sp.csr_matrix | None = None
                     ) -> np.ndarray:
    """Spline coefficients ``a`` minimising ``‖r − D·a − F·b‖² + λ·‖Δ²a‖² + ε‖a‖²``.

    Parameters
    ----------
    design : sparse matrix
        The spline columns of the model's Jacobian with the sign of the prediction
        (``∂T̂/∂a``, weighted like the residual), n × m.
    residual : ndarray
        Weighted residual ``(T − T̂)/σ``.
    penalty : sparse matrix
        ``Δ²ᵀΔ²`` of the coefficients (m × m).
    smooth : float
        λ relative to the mean diagonal of ``DᵀD``.
    free : sparse matrix, optional
        Columns of nuisance parameters the model re-solves for any twist (a slip
        clutch's stuck-segment offsets), n × q, solved jointly without penalty and not
        returned: the spline step is then the one of the profiled problem.

    Returns
    -------
    ndarray
        The coefficients (rad), to be added to the spline.
    """
    m = design.shape[1]
    if m == 0:
        return np.zeros(0)
    lhs, full = _normal_lhs(design, penalty, smooth, free)
    rhs = full.T @ residual
    return np.asarray(spla.spsolve(lhs, rhs), dtype=float)[:m]


def project_out(jac: np.ndarray, design: sp.csr_matrix, penalty: sp.csr_matrix,
                smooth: float = SMOOTH_PENALTY, free: sp.csr_matrix | None = None
                ) -> np.ndarray:
    """The parameter Jacobian with the spline's (penalised) column space removed.

    ``J_p − D·(DᵀD + λP)⁻¹·DᵀJ_p``: the linearised covariance of the parameters computed
    from it is the one of the joint fit with the spline coefficients free (the Frisch-Waugh-
    Lovell theorem; exact without the penalty, which is small). ``free``: columns removed
    with the spline's, unpenalised (see :func:`solve_correction`).
    """
    m = design.shape[1]
    if m == 0 or jac.shape[1] == 0:
        return jac
    lhs, full = _normal_lhs(design, penalty, smooth, free)
    lu = spla.splu(lhs)
    coef = lu.solve(np.asarray(full.T @ jac))
    return np.asarray(jac - full @ coef, order="F")
