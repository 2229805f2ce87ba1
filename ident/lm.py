"""Bounded Levenberg-Marquardt on the normal equations, for tall residual vectors with
multiple-shooting structure.

The dynamic fit has ~10⁵-10⁶ residuals and ~10-30 parameters; a trust-region step by SVD of
the Jacobian (``scipy.optimize.least_squares`` with ``tr_solver="exact"``) costs about 20×
more than forming JᵀJ, so this solver works on JᵀJ and Jᵀr only. Bounds are handled by an
active set: a variable at a bound whose gradient points outwards is frozen for that step,
and every trial point is clipped into the box. Marquardt's diagonal scaling makes the step
invariant to the parameters' units. The step criterion ``xtol`` also applies to a rejected
trial step (as MINPACK's): when even a negligible step does not lower the cost, the point is
converged to the resolution of the finite-difference model, and raising the damping further
would only spend the evaluation budget.

Structure (multiple shooting). The variables are ``x = [g, ν.ravel()]``: a few global
parameters g (n_g of them) and, per shooting segment i, n_ν initial-state nuisances ν_i.
Every residual row belongs to exactly one segment, and ν_i moves only its own segment's
rows, so the Jacobian is ``[J_g | blockdiag(J_ν,1, …, J_ν,S)]``. :class:`BlockJacobian`
stores it compactly: J_g dense (n_res × n_g), the nuisance columns as one n_res × n_ν array
(row r holds the derivatives with respect to the nuisances of its own segment) and the
segment of each row. Dense storage would take n_res × (n_g + S·n_ν) floats, almost all
zeros, and its normal equations (n_g + S·n_ν)² entries solved in O(S³).

:class:`NormalEquations` keeps JᵀJ in blocks: A_gg (n_g × n_g), the couplings
A_gν,i = J_g,iᵀ J_ν,i (S × n_g × n_ν) and the block-diagonal A_νν,i = J_ν,iᵀ J_ν,i
(S × n_ν × n_ν). The damped system is solved by the Schur complement over the nuisances,

    (A_gg − Σ A_gν,i A_νν,i⁻¹ A_νg,i) Δg = −(b_g − Σ A_gν,i A_νν,i⁻¹ b_ν,i),
    Δν_i = −A_νν,i⁻¹ (b_ν,i + A_νg,i Δg),

with one batched solve over the S small blocks: O(n_res·(n_g + n_ν)²) to form, O(S·n_g²·n_ν
+ n_g³) to solve. The inverse of the Schur complement is the global block of (JᵀJ)⁻¹, i.e.
the covariance of g marginalised over the nuisances (:func:`covariance_blocks`).

A plain ndarray Jacobian is accepted too (no nuisances, :meth:`BlockJacobian.from_dense`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np


@dataclass
class BlockJacobian:
    """Jacobian of multiple-shooting residuals in compact block form (see the module doc).

    Attributes
    ----------
    glob : ndarray, shape (n_res, n_g)
        Derivatives of the residuals with respect to the global parameters (residual unit
        per parameter unit).
    nuis : ndarray, shape (n_res, n_nu)
        ``nuis[r, m]``: derivative of residual r with respect to nuisance m of the segment
        of row r (zero derivative with respect to other segments' nuisances).
    row_segment : ndarray of int, shape (n_res,)
        Segment index of each residual row (0 ≤ index < ``n_seg``).
    n_seg : int
        Number of segments S; the variable vector is ``[g, ν.ravel()]`` with ν of shape
        (S, n_nu).
    """

    glob: np.ndarray
    nuis: np.ndarray
    row_segment: np.ndarray
    n_seg: int
    runs: tuple[np.ndarray, np.ndarray, np.ndarray] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        # the rows of one segment form a few contiguous runs (one per output channel):
        # (first row, end row, segment) of each run
        seg = np.asarray(self.row_segment)
        start = np.flatnonzero(np.r_[True, seg[1:] != seg[:-1]]) if seg.size else (
            np.zeros(0, dtype=int))
        self.runs = (start, np.r_[start[1:], seg.size].astype(int), seg[start])

    @classmethod
    def from_dense(cls, jac: np.ndarray) -> BlockJacobian:
        """A Jacobian without nuisances: every column global."""
        n = jac.shape[0]
        return cls(glob=jac, nuis=np.zeros((n, 0)), row_segment=np.zeros(n, dtype=int),
                   n_seg=0)

    @property
    def n_glob(self) -> int:
        """Number of global columns n_g."""
        return int(self.glob.shape[1])

    @property
    def n_nu(self) -> int:
        """Nuisances per segment n_nu."""
        return int(self.nuis.shape[1])

    @property
    def shape(self) -> tuple[int, int]:
        """Shape of the equivalent dense Jacobian, (n_res, n_g + S·n_nu)."""
        return int(self.glob.shape[0]), self.n_glob + self.n_seg * self.n_nu

    def segment_gram(self, v: np.ndarray) -> np.ndarray:
        """Per segment vᵢᵀ·J_ν,i for row-aligned ``v`` (n_res × q) → (S × q × n_nu).

        One matrix product per contiguous run of rows (a Python loop over the n_channels·S
        runs, each product in BLAS): for ~10⁵ rows this is 2-4× faster than the loop-free
        alternatives (row-wise outer products summed by ``np.add.reduceat``, or runs padded
        to equal length for a batched ``matmul``), and it needs no temporary larger than v.
        """
        out = np.zeros((self.n_seg, v.shape[1], self.n_nu))
        if self.n_seg and self.n_nu:
            for a, b, i in zip(*self.runs, strict=True):
                out[i] += v[a:b].T @ self.nuis[a:b]
        return out

    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A variable vector as (globals (n_g,), nuisances (S, n_nu))."""
        return x[:self.n_glob], x[self.n_glob:].reshape(self.n_seg, self.n_nu)

    def matvec(self, x: np.ndarray) -> np.ndarray:
        """J·x for a variable vector x (n_g + S·n_nu,)."""
        xg, xn = self.split(x)
        out = self.glob @ xg
        if self.n_nu and self.n_seg:
            out += np.einsum("rm,rm->r", self.nuis, xn[self.row_segment])
        return np.asarray(out)

    def dense(self) -> np.ndarray:
        """The equivalent dense Jacobian (for checks and small problems only)."""
        n_res, p = self.shape
        out = np.zeros((n_res, p))
        out[:, :self.n_glob] = self.glob
        rows = np.arange(n_res)
        for m in range(self.n_nu):
            out[rows, self.n_glob + self.row_segment * self.n_nu + m] = self.nuis[:, m]
        return out


@dataclass
class NormalEquations:
    """JᵀJ and Jᵀr of a :class:`BlockJacobian` in blocks (see the module doc).

    Attributes
    ----------
    agg : ndarray, shape (n_g, n_g)
        J_gᵀ J_g.
    agn : ndarray, shape (S, n_g, n_nu)
        Per segment J_g,iᵀ J_ν,i.
    ann : ndarray, shape (S, n_nu, n_nu)
        Per segment J_ν,iᵀ J_ν,i.
    bg : ndarray, shape (n_g,)
        J_gᵀ r.
    bn : ndarray, shape (S, n_nu)
        Per segment J_ν,iᵀ r_i.
    """

    agg: np.ndarray
    agn: np.ndarray
    ann: np.ndarray
    bg: np.ndarray
    bn: np.ndarray

    @classmethod
    def from_jacobian(cls, jac: BlockJacobian, r: np.ndarray | None = None,
                      ) -> NormalEquations:
        """Blocks of JᵀJ and Jᵀr (r = 0 when not given)."""
        jg, jn = jac.glob, jac.nuis
        if r is None:
            r = np.zeros(jg.shape[0])
        s = jac.segment_gram(np.concatenate([jg, jn, r[:, None]], axis=1))
        ng, nn = jac.n_glob, jac.n_nu
        return cls(agg=jg.T @ jg, agn=s[:, :ng, :], ann=s[:, ng:ng + nn, :], bg=jg.T @ r,
                   bn=s[:, ng + nn, :])

    @property
    def n_glob(self) -> int:
        """Number of global parameters n_g."""
        return int(self.agg.shape[0])

    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A variable vector as (globals (n_g,), nuisances (S, n_nu))."""
        return x[:self.n_glob], x[self.n_glob:].reshape(self.bn.shape)

    def gradient(self) -> np.ndarray:
        """Jᵀr as a variable vector."""
        return np.concatenate([self.bg, self.bn.ravel()])

    def diagonal(self) -> np.ndarray:
        """diag(JᵀJ) as a variable vector."""
        return np.concatenate([np.diag(self.agg),
                               np.einsum("smm->sm", self.ann).ravel()])

    def quad(self, x: np.ndarray) -> float:
        """xᵀ(JᵀJ)x."""
        xg, xn = self.split(x)
        return float(xg @ self.agg @ xg + 2.0 * np.einsum("g,sgm,sm->", xg, self.agn, xn)
                     + np.einsum("sm,smk,sk->", xn, self.ann, xn))

    def solve(self, shift: np.ndarray, free: np.ndarray) -> np.ndarray:
        """Solve (JᵀJ + diag(shift))·Δ = −Jᵀr over the free variables (Δ = 0 elsewhere).

        Parameters
        ----------
        shift : ndarray
            Diagonal added to JᵀJ (the damping λ·d), one per variable.
        free : ndarray of bool
            Variables that may move.

        Raises
        ------
        numpy.linalg.LinAlgError
            A nuisance block or the Schur complement is singular.
        """
        sg, sn = self.split(shift)
        fg, fn = self.split(free)
        mg, mn = fg.astype(float), fn.astype(float)
        # frozen variables: their rows and columns replaced by the identity, right side 0
        ann = self.ann * mn[:, :, None] * mn[:, None, :]
        idx = np.arange(mn.shape[1])
        ann[:, idx, idx] += np.where(fn, sn, 1.0)
        agn = self.agn * mg[None, :, None] * mn[:, None, :]
        agg = self.agg * np.outer(mg, mg) + np.diag(np.where(fg, sg, 1.0))
        bg, bn = self.bg * mg, self.bn * mn
        ng = self.n_glob
        # A_νν,i⁻¹ [A_νg,i | b_ν,i] for all segments in one batched solve
        x = np.linalg.solve(ann, np.concatenate([agn.transpose(0, 2, 1), bn[:, :, None]],
                                                axis=2))
        schur = agg - np.einsum("sgm,smh->gh", agn, x[:, :, :ng])
        dg = -np.linalg.solve(schur, bg - np.einsum("sgm,sm->g", agn, x[:, :, ng]))
        dn = -(x[:, :, ng] + np.einsum("smg,g->sm", x[:, :, :ng], dg))
        return np.concatenate([dg, dn.ravel()])


def covariance_blocks(ne: NormalEquations, rcond: float = 1e-13,
                      ) -> tuple[np.ndarray, np.ndarray] | None:
    """Blocks of (JᵀJ)⁻¹ without forming it: the global block and the nuisance variances.

    The global block is the inverse of the Schur complement
    S = A_gg − Σ A_gν,i A_νν,i⁻¹ A_νg,i (the covariance of g marginalised over the
    nuisances, up to the factor χ²/(n − p)); the nuisance diagonal blocks are
    A_νν,i⁻¹ + A_νν,i⁻¹ A_νg,i S⁻¹ A_gν,i A_νν,i⁻¹. The system is first scaled to a unit
    diagonal (a zero diagonal entry is left unscaled).

    Parameters
    ----------
    ne : NormalEquations
        The blocks of JᵀJ (the right side is not used).
    rcond : float
        Rank threshold: ``None`` is returned when the smallest eigenvalue of the scaled
        Schur complement or of a scaled nuisance block is at most ``rcond`` times the
        largest eigenvalue of the scaled A_gg and nuisance blocks.

    Returns
    -------
    (cov_g, var_nu) or None
        ``cov_g`` (n_g × n_g), the global block of the inverse; ``var_nu`` (S × n_nu), the
        diagonal of its nuisance blocks. None when rank deficient.
    """
    dg = np.sqrt(np.diag(ne.agg))
    dn = np.sqrt(np.einsum("smm->sm", ne.ann))
    dg[dg == 0] = 1.0
    dn[dn == 0] = 1.0
    agg = ne.agg / np.outer(dg, dg)
    agn = ne.agn / (dg[None, :, None] * dn[:, None, :])
    ann = ne.ann / (dn[:, :, None] * dn[:, None, :])
    wn = np.linalg.eigvalsh(ann)
    wg = np.linalg.eigvalsh(agg)
    top = max(float(wg.max(initial=0.0)), float(wn.max(initial=0.0)))
    if wn.size and float(wn.min()) <= rcond * top:
        return None
    cinv = np.linalg.inv(ann)
    x = cinv @ agn.transpose(0, 2, 1)  # A_νν,i⁻¹ A_νg,i, (S, n_nu, n_g)
    schur = agg - np.einsum("sgm,smh->gh", agn, x)
    w, v = np.linalg.eigh(schur)
    if w.size and float(w[0]) <= rcond * max(top, float(w[-1])):
        return None
    sinv = (v / w) @ v.T
    var_nu = (np.einsum("smm->sm", cinv) + np.einsum("smg,gh,smh->sm", x, sinv, x)) / dn**2
    return sinv / np.outer(dg, dg), var_nu


@dataclass
class LMResult:
    """Outcome of :func:`levenberg_marquardt` (fields as in ``scipy.optimize.OptimizeResult``).

    ``status``: 1 relative cost change below ``ftol``, 2 step (accepted or rejected trial)
    below ``xtol``, 3 scaled
    gradient below ``gtol``, 0 evaluation budget exhausted, −1 no descent possible (damping
    diverged). ``jac`` is the Jacobian at ``x`` as ``jac`` returned it (a
    :class:`BlockJacobian` or a dense ndarray).
    """

    x: np.ndarray
    fun: np.ndarray
    jac: BlockJacobian | np.ndarray
    cost: float
    nfev: int
    njev: int
    status: int
    message: str

    @property
    def success(self) -> bool:
        """True when a convergence criterion was met."""
        return self.status > 0


def levenberg_marquardt(fun: Callable[[np.ndarray], np.ndarray],
                        jac: Callable[[np.ndarray], BlockJacobian | np.ndarray],
                        x0: np.ndarray, lb: np.ndarray, ub: np.ndarray, *,
                        typical: np.ndarray | None = None, max_nfev: int = 100,
                        ftol: float = 1e-9, xtol: float = 1e-8,
                        gtol: float = 1e-10) -> LMResult:
    """Minimise ½‖fun(x)‖² subject to lb ≤ x ≤ ub.

    Parameters
    ----------
    fun : callable
        Residual vector at x.
    jac : callable
        Its Jacobian at x, a :class:`BlockJacobian` (x = [globals, nuisances.ravel()]) or a
        dense ndarray. It is always called right after ``fun`` at the same point, so it may
        reuse a cached residual.
    x0, lb, ub : ndarray
        Start and bounds (may be infinite), one per variable (nuisances included).
    typical : ndarray, optional
        Typical magnitude of each variable, for the step criterion
        ``|Δx_i| ≤ xtol·(|x_i| + typical_i)``.
    max_nfev : int
        Budget of residual evaluations (Jacobians not counted).
    ftol, xtol, gtol : float
        Relative cost change, relative step and scaled gradient tolerances.

    Returns
    -------
    LMResult
    """
    lb = np.asarray(lb, dtype=float)
    ub = np.asarray(ub, dtype=float)
    x = np.clip(np.asarray(x0, dtype=float), lb, ub)
    typ = np.ones_like(x) if typical is None else np.asarray(typical, dtype=float)

    def normal(j: BlockJacobian | np.ndarray, r: np.ndarray) -> NormalEquations:
        bj = j if isinstance(j, BlockJacobian) else BlockJacobian.from_dense(j)
        return NormalEquations.from_jacobian(bj, r)

    r = fun(x)
    cost = float(r @ r)
    nfev, njev = 1, 1
    j = jac(x)
    j_current = True
    lam = 1e-3
    status, message = 0, "evaluation budget exhausted"
    while nfev < max_nfev:
        ne = normal(j, r)
        gr = ne.gradient()
        d = ne.diagonal()
        d[d <= 0] = 1.0
        free = ~(((x <= lb) & (gr > 0)) | ((x >= ub) & (gr < 0)))
        if not np.any(free) or float(np.max(np.abs(gr[free]) / np.sqrt(d[free]))) <= (
                gtol * np.sqrt(max(cost, 1e-300))):
            status, message = 3, "scaled gradient below gtol"
            break
        accepted = False
        while nfev < max_nfev:
            try:
                step = ne.solve(lam * d, free)
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            xn = np.clip(x + step, lb, ub)
            dxs = xn - x
            pred = -float(2.0 * dxs @ gr + ne.quad(dxs))  # predicted decrease of ‖r‖²
            rn = fun(xn)
            nfev += 1
            cn = float(rn @ rn)
            if np.isfinite(cn) and cn < cost:
                accepted = True
                rel = (cost - cn) / cost
                dx = xn - x
                x, r, cost = xn, rn, cn
                j_current = False
                lam = max(lam / 3.0, 1e-12)
                if rel < ftol and pred <= ftol * cn:
                    status, message = 1, "relative cost change below ftol"
                elif np.all(np.abs(dx) <= xtol * (np.abs(x) + typ)):
                    status, message = 2, "step below xtol"
                break
            if np.all(np.abs(dxs) <= xtol * (np.abs(x) + typ)):
                # even a negligible step does not decrease the cost (see the module doc)
                status, message = 2, "step below xtol"
                break
            lam *= 4.0
            if lam > 1e16:
                status, message = -1, "no descent direction (damping diverged)"
                break
        if not accepted or status != 0:
            if status == 0 and not accepted and nfev >= max_nfev:
                message = "evaluation budget exhausted"
            break
        j = jac(x)
        j_current = True
        njev += 1
    if not j_current:
        # the Jacobian at the returned point (the last one was taken before the last step)
        fun(x)
        j = jac(x)
        njev += 1
    return LMResult(x=x, fun=r, jac=j, cost=0.5 * cost, nfev=nfev, njev=njev, status=status,
                    message=message)
